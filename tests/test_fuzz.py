"""Bad input, tried as a new user would (issue 11): every case below, given to
`gammaswarm run` or `gammaswarm sweep`, must exit with code 2 and print exactly one line
(on stderr, starting with ``error:``), no traceback, and write nothing.

The cases go through the command group itself (typer's CliRunner calls the same
``main`` as the installed command), so click's usage errors are covered too. Memory cases
set ``GAMMASWARM_MEMORY_LIMIT`` so that they do not depend on the machine.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gammaswarm.cli import _register_subcommands, app

sys.path.insert(0, str(Path(__file__).parent))
from sweep_support import BASE  # noqa: E402

_register_subcommands()

# A small, fast configuration, so that a case that is wrongly accepted ends quickly.
SMALL = ["--reps", "1", "--max-ticks", "20000", "--set", "n_robots=5",
         "--set", "prior_b=40", "--quiet"]



# --- gammaswarm run: (id, arguments, a piece of the message) --------------------------------
RUN = [
    ("unknown parameter", ["--set", "foo=1"], "unknown parameter 'foo'"),
    ("--set without =", ["--set", "ci_window"], "--set expects key=value"),
    ("--set empty key", ["--set", "=5"], "unknown parameter ''"),
    ("int as text", ["--set", "n_robots=abc"], "n_robots must be an integer"),
    ("int with a fraction", ["--set", "n_robots=2.5"], "n_robots must be an integer"),
    ("int as bool", ["--set", "n_robots=true"], "n_robots must be an integer"),
    ("int below range", ["--set", "n_robots=0"], "n_robots must be >= 1"),
    ("negative window", ["--set", "ci_window=-1"], "ci_window must be >= 0"),
    ("bool as int", ["--set", "vote_adopt=1"], "vote_adopt must be true or false"),
    ("float as text", ["--set", "prior_b=big"], "prior_b must be a number"),
    ("float infinite", ["--set", "c_diss=inf"], "c_diss must be finite"),
    ("float nan", ["--set", "prior_a=nan"], "prior_a must be finite"),
    ("prior_a zero", ["--set", "prior_a=0"], "prior_a must be > 0"),
    ("ci_level one", ["--set", "ci_level=1"], "ci_level must be < 1"),
    ("message_loss one", ["--set", "message_loss=1"], "message_loss must be < 1"),
    ("negative rate", ["--set", "rates=[-1e-4,1e-4]"], "rates must be finite and > 0"),
    ("zero rate", ["--set", "rates=[0,1e-4]"], "rates must be finite and > 0"),
    ("infinite rate", ["--set", "rates=[inf,1e-4]"], "rates must be finite and > 0"),
    ("one area", ["--set", "rates=[1e-4]"], "at least two areas"),
    ("no areas", ["--set", "rates=[]"], "at least two areas"),
    ("rates as text", ["--set", "rates=fast"], "rates must be a list of numbers"),
    ("rates of text", ["--set", 'rates=["a","b"]'], "rates must be a list of numbers"),
    ("custom env without rates", ["--env", "custom"], "env = custom needs explicit rates"),
    ("unknown algorithm", ["--algorithm", "magic"], "algorithm must be one of"),
    ("unknown env", ["--env", "hard"], "env must be one of"),
    ("unknown preset", ["--preset", "mine"], "preset must be one of"),
    ("unknown termination", ["--termination", "never"], "termination must be one of"),
    ("unknown choice", ["--set", "diss_width=wide"], "diss_width must be one of"),
    ("events lo above hi", ["--set", "base_events_lo=20"], "must not exceed base_events_hi"),
    ("max_ticks zero", ["--max-ticks", "0"], "max_ticks must be >= 1"),
    ("max_ticks beyond the engine", ["--max-ticks", "1e13"], "max_ticks must be <= 1099511627776"),
    ("max_ticks with a fraction", ["--max-ticks", "2.5"], "--max-ticks must be a whole number"),
    ("reps zero", ["--reps", "0"], "--reps must be >= 1"),
    ("reps negative", ["--reps", "-3"], "--reps must be >= 1"),
    ("reps with a fraction", ["--reps", "2.5"], "--reps must be a whole number"),
    ("reps as text", ["--reps", "x"], "--reps must be an integer"),
    ("seed negative", ["--seed", "-1"], "--seed must be >= 0"),
    ("seed with a fraction", ["--seed", "1.5"], "--seed must be a whole number"),
    ("unknown option", ["--bogus"], "No such option: --bogus"),
    ("extra argument", ["extra"], "unexpected extra argument"),
    ("option without value", ["--out", "{tmp}/out", "--reps"], "requires an argument"),
    ("timer keys overflow", ["--set", "t_diss_max=1e17"], "does not fit the engine's 63-bit timer keys"),
    ("stay beyond the keys", ["--set", "init_wait_max=4e18"], "does not fit the engine's 63-bit timer keys"),
    ("huge swarm", ["--set", "n_robots=1e7", "--set", "travel_ticks=1e6"], "one repetition needs about"),
    ("huge window", ["--set", "ci_window=1e9"], "mostly for ci_window=1000000000"),
    ("huge baseline window", ["--set", "base_window=1e9"], "mostly for base_window=1000000000"),
    ("a row every tick of 1e9", ["--set", "record_every=1", "--max-ticks", "1e9"],
     "mostly for record_every=1"),
    ("the tables of 1e12 runs", ["--reps", "1e12"], "the tables of 1000000000000 repetitions need"),
    ("empty --out", ["--out", ""], "--out is empty"),
    ("--out under a file", ["--out", "{file}/x"], "is not a directory"),
    ("--out in /proc", ["--out", "/proc/gammaswarm-fuzz"], "cannot write to /proc/gammaswarm-fuzz"),
    # multi-cue areas (issue 23)
    ("ragged cue_rates", ["--set", "cue_rates=[[1e-4, 2e-4], [1e-4]]"], "cue_rates is ragged"),
    ("a zero cue rate", ["--set", "cue_rates=[[1e-4, 0], [1e-4, 1e-4]]"], "cue_rates: rates must be finite numbers > 0"),
    ("a negative weight", ["--set", "cue_rates=[[1e-4, 2e-4], [1e-4, 1e-4]]", "--set", "cue_weights=[1, -2]"],
     "cue_weights: weights must be finite numbers > 0"),
    ("weights of the wrong length", ["--set", "cue_rates=[[1e-4, 2e-4], [1e-4, 1e-4]]", "--set",
                                     "cue_weights=[1, 2, 3]"], "cue_weights has 3 weights; give one per cue (2"),
    ("rates and cue_rates", ["--set", "rates=[1e-4, 2e-4]", "--set", "cue_rates=[[1e-4, 1e-4], [1e-4, 2e-4]]"],
     "give rates or cue_rates, not both"),
    ("one area of cues", ["--set", "cue_rates=[[1e-4, 2e-4]]"], "cue_rates needs at least two areas"),
    ("a weight beyond 1e6", ["--set", "cue_weights=[1e7]"], "cue_weights: weights must be in [1e-06, 1e+06]"),
    ("cues with rate_changes", ["--set", "cue_rates=[[1e-4, 2e-4], [1e-4, 1e-4]]", "--set",
                                "rate_changes=[[100, 1e-4, 2e-4]]"], "rate_changes is not supported with multi-cue"),
    ("cues with detect_prob", ["--set", "cue_weights=[2]", "--set", "detect_prob=0.5"],
     "detect_prob < 1 is not supported with multi-cue"),
    ("cues with info_gain", ["--set", "cue_rates=[[1e-4, 2e-4], [1e-4, 1e-4]]", "--set", "algorithm=dmmd_info_gain"],
     "target_rule = info_gain is not supported with multi-cue"),
    ("cues with feedback", ["--set", "cue_rates=[[1e-4, 2e-4], [1e-4, 1e-4]]", "--set", "feedback_delay=10"],
     "feedback_delay > 0 is not supported with multi-cue"),
    # paths (issue 23, docs/model.md "Paths")
    ("paths: unknown segment", ["--set", "paths=[[0],[2]]"], "path 1 [2] has area 2; rates has 2 areas"),
    ("paths: repeated segment", ["--set", "rates=[0.01,0.02,0.03]", "--set", "paths=[[0,1,0],[2]]"],
     "path 0 [0, 1, 0] holds an area more than once"),
    ("paths: duplicate", ["--set", "rates=[0.01,0.02,0.03]", "--set", "paths=[[0,1],[2],[1,0]]"],
     "paths 0 and 2 are over the same areas [0, 1] (a duplicate path)"),
    ("paths: one path", ["--set", "paths=[[0,1]]"], "paths: needs at least two paths, got 1"),
    ("paths with cues", ["--set", "cue_rates=[[1e-4, 2e-4], [1e-4, 1e-4]]", "--set", "paths=[[0],[1]]"],
     "paths: multi-cue areas (cue_rates, cue_weights) is not supported with paths"),
    ("paths: empty path", ["--set", "paths=[[0],[]]"], "a path needs at least one area"),
    ("paths: fractional index", ["--set", "paths=[[0],[1.5]]"], "area indices must be whole numbers >= 0, got 1.5"),
    ("paths: negative index", ["--set", "paths=[[0],[-1]]"], "area indices must be whole numbers >= 0, got -1"),
    ("paths: not a list of lists", ["--set", "paths=[0,1]"], "paths must be a list of paths"),
    ("paths: an unused area", ["--set", "rates=[0.01,0.02,0.03]", "--set", "paths=[[0],[1]]"],
     "paths: area 2 is on no path"),
    ("paths with rate_changes", ["--set", "paths=[[0],[1]]", "--set", "rate_changes=[[5,0.01,0.02]]"],
     "paths: rate_changes is not supported with paths"),
    ("paths with info_gain", ["--set", "paths=[[0],[1]]", "--algorithm", "dmmd_info_gain"],
     "paths: target_rule = info_gain is not supported with paths"),
    ("paths with skip_margin", ["--set", "paths=[[0],[1]]", "--set", "skip_margin=0.2"],
     "paths: skip_margin is not supported with paths"),
    ("paths with explore_visits", ["--set", "paths=[[0],[1]]", "--set", "explore_visits=1"],
     "paths: explore_visits is not supported with paths"),
    ("paths with baseline feedback", ["--set", "paths=[[0],[1]]", "--algorithm", "baseline",
                                      "--set", "feedback_prob=0.5"],
     "paths: feedback_prob/feedback_delay with the baseline is not supported with paths"),
]
if Path("/sys/kernel").is_dir():  # writable by its mode bits for root, refused on write
    RUN.append(("--out in /sys", ["--out", "/sys/gammaswarm-fuzz/x"], "cannot write to /sys/gammaswarm-fuzz"))

RUN_ENGINE = [  # item 4: event ticks past any horizon (engine/world.py), absurd rates refused
    ("rates below 1e-19", ["--set", "rates=[1e-20,1e-21]"]),
    ("a rate of 1e300", ["--set", "rates=[1e300,0.01]"]),
]

# --- gammaswarm sweep: (id, sweep file, extra arguments, a piece of the message) ----------
# The file is the case's text; top-level keys come first, then a small [base] (unless the
# case has its own), then the case's tables; `reps = 1` and `max_ticks = 20000` are added
# when the case does not set them.
SWEEP = [
    ("record as a string", 'record = "timeseries"', [], "record must be a list of table names"),
    ("record unknown", 'record = ["histograms"]', [], "record: unknown table 'histograms'"),
    ("duplicate grid value", '[grid]\nalgorithm = ["dmmd", "baseline", "dmmd"]', [],
     "grid.algorithm lists dmmd twice"),
    ("duplicate grid number", "[grid]\nprior_b = [40.0, 80, 40]", [], "grid.prior_b lists 40 twice"),
    ("duplicate grid rates", "[grid]\nrates = [[0.02, 0.01], [0.02, 0.01]]", [],
     "grid.rates lists [0.02, 0.01] twice"),
    ("reps with a fraction", "reps = 2.5", [], "reps must be an integer"),
    ("reps as bool", "reps = true", [], "reps must be an integer"),
    ("reps as text", 'reps = "3"', [], "reps must be an integer"),
    ("seed negative", "seed = -1", [], "seed must be >= 0"),
    ("block zero", "block = 0", [], "block must be >= 1"),
    ("max_ticks beyond the engine", "max_ticks = 1e20", [], "max_ticks must be <= 1099511627776"),
    ("unknown top key", "repetitions = 3", [], "unknown key 'repetitions'"),
    ("malformed TOML", "reps = [", [], "invalid TOML"),
    ("not UTF-8", b"reps = 1\n\xff\xfe\n", [], "not a UTF-8 text file"),
    ("base not a table", "base = 3", [], "base must be a table of parameters"),
    ("base bad type", "[base]\nalgorithm = 5", [], "algorithm must be a string"),
    ("grid empty list", "[grid]\nalgorithm = []", [], "grid.algorithm is empty"),
    ("too many points", "[grid]\nprior_b = [%s]\nc_diss = [%s]" % (
        ", ".join(f"{i + 1}.0" for i in range(4000)), ", ".join(f"{i + 1}.0" for i in range(4000))),
     [], "the design has 16,000,000 points, more than 10,000,000"),
    ("sample n with a fraction", "[sample]\nmethod = 'lhs'\nn = 1.5\n[sample.ranges]\nprior_b = [1.0, 2.0]",
     [], "sample.n must be an integer"),
    ("timer keys overflow", "[base]\nt_diss_max = 1e17", [],
     "design point 0 (base): n_robots=50 with max_ticks=20000 does not fit"),
    ("huge swarm in the grid", "[grid]\nn_robots = [5, 10000000]\n[[points]]\ntravel_ticks = 1000000\n"
     "rates = [2e-4, 1e-4]", [],
     "design point 1 (n_robots=10000000, travel_ticks=1000000, rates=[0.0002, 0.0001]): one repetition needs about"),
    ("huge window", "[base]\nci_window = 1e9", [], "mostly for ci_window=1000000000"),
    ("huge baseline window", "[base]\nbase_window = 1e9", [], "mostly for base_window=1000000000"),
    ("a row every tick", "max_ticks = 1e9\n[base]\nrecord_every = 1", [], "mostly for record_every=1"),
    ("--workers zero", "", ["--workers", "0"], "--workers must be >= 1"),
    ("--workers as text", "", ["--workers", "x"], "--workers must be an integer"),
    ("--block zero", "", ["--block", "0"], "--block must be >= 1"),
    ("--block with a fraction", "", ["--block", "2.5"], "--block must be a whole number"),
    ("unknown option", "", ["--bogus"], "No such option: --bogus"),
    ("extra argument", "", ["more.toml"], "unexpected extra argument"),
    ("empty --out", "", ["--out", ""], "--out is empty"),
    ("--out under a file", "", ["--out", "{file}/x"], "is not a directory"),
    ("--out in /proc", "", ["--out", "/proc/gammaswarm-fuzz"], "cannot write to /proc/gammaswarm-fuzz"),
]


def sweep_file(text) -> bytes:
    """A whole sweep file around a case's text (see above)."""
    if isinstance(text, bytes):
        return text
    lines = text.splitlines()
    cut = next((i for i, line in enumerate(lines) if line.startswith("[")), len(lines))
    top, tables = lines[:cut], lines[cut:]
    head = [f"{k} = {v}" for k, v in (("reps", 1), ("max_ticks", 20000))
            if not any(line.startswith(f"{k} ") for line in top)]
    own = any(line == "[base]" for line in tables) or any(line.startswith("base ") for line in top)
    base = [] if own else BASE.strip().splitlines()
    return ("\n".join(top + head + base + tables) + "\n").encode()


SWEEP_ENGINE = [
    ("rates below 1e-19", "[base]\nrates = [1e-20, 1e-21]"),
    ("a rate of 1e300", "[base]\nrates = [1e300, 0.01]"),
]


def _substitute(args: list[str], tmp_path: Path) -> list[str]:
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    return [a.replace("{file}", str(a_file)).replace("{tmp}", str(tmp_path)) for a in args]


def _snapshot(tmp_path: Path) -> set[Path]:
    return {p for p in tmp_path.rglob("*")}


def assert_refused(code: int, stdout: str, stderr: str, message: str) -> None:
    lines = [line for line in (stdout + stderr).splitlines() if line.strip()]
    assert code == 2, (code, stdout, stderr)
    assert len(lines) == 1, lines
    assert stderr.startswith("error: ") and stdout == "", (stdout, stderr)
    assert "Traceback" not in stderr
    assert message in lines[0], lines[0]


@pytest.fixture(autouse=True)
def memory_limit(monkeypatch):
    monkeypatch.setenv("GAMMASWARM_MEMORY_LIMIT", "2G")
    monkeypatch.setenv("COLUMNS", "40")


def invoke(*args: str):
    return CliRunner().invoke(app, list(args))


@pytest.mark.parametrize("args, message", [c[1:] for c in RUN], ids=[c[0] for c in RUN])
def test_run_refuses(tmp_path, args, message):
    args = _substitute(args, tmp_path)
    if "--out" not in args:
        args += ["--out", str(tmp_path / "out")]
    before = _snapshot(tmp_path)
    result = invoke("run", *SMALL, *args)
    assert_refused(result.exit_code, result.stdout, result.stderr, message)
    assert _snapshot(tmp_path) == before  # nothing written, no directory created


@pytest.mark.parametrize("text, args, message", [c[1:] for c in SWEEP], ids=[c[0] for c in SWEEP])
def test_sweep_refuses(tmp_path, text, args, message):
    spec = tmp_path / "bad.toml"
    spec.write_bytes(sweep_file(text))
    args = _substitute(args, tmp_path)
    out = ["--out", str(tmp_path / "out")] if "--out" not in args else []
    before = _snapshot(tmp_path)
    result = invoke("sweep", str(spec), *out, *args)
    assert_refused(result.exit_code, result.stdout, result.stderr, message)
    assert _snapshot(tmp_path) == before


# --- the cases that still hang (issue 11, item 4): each in a process of its own, all at once,
# so that a hang costs one timeout, not one per case --------------------------------------

HANG_TIMEOUT_S = 15.0


@pytest.fixture(scope="module")
def engine_cases(tmp_path_factory):
    """case id -> (exit code or None when still running after HANG_TIMEOUT_S, stdout,
    stderr, output directory)."""
    import time

    # compile (or load) the kernels here first: the hang timeout is for the runs, not
    # for a cold Numba cache
    import gammaswarm as gs
    gs.simulate(n_robots=5, max_ticks=1000, reps=1)
    root = tmp_path_factory.mktemp("engine")
    commands = {}
    for name, args in RUN_ENGINE:
        out = root / f"run-{len(commands)}"
        commands[("run", name)] = (["run", *SMALL, *args, "--out", str(out)], out)
    for name, text in SWEEP_ENGINE:
        spec = root / f"sweep-{len(commands)}.toml"
        spec.write_bytes(sweep_file(text))
        out = root / f"out-{len(commands)}"
        commands[("sweep", name)] = (["sweep", str(spec), "--out", str(out), "--workers", "1"], out)
    procs = {key: subprocess.Popen([sys.executable, "-m", "gammaswarm", *argv], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True, start_new_session=True,
                                   env=os.environ | {"COLUMNS": "40"})
             for key, (argv, _) in commands.items()}
    deadline = time.monotonic() + HANG_TIMEOUT_S
    results = {}
    for key, proc in procs.items():
        try:
            out, err = proc.communicate(timeout=max(0.1, deadline - time.monotonic()))
            results[key] = (proc.returncode, out, err, commands[key][1])
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate()
            results[key] = (None, out, err, commands[key][1])
    return results


@pytest.mark.parametrize("command", ["run", "sweep"])
@pytest.mark.parametrize("name", [c[0] for c in RUN_ENGINE])
def test_rates_that_would_overflow_event_ticks_neither_hang_nor_crash(engine_cases, command, name):
    """A rate so low that its first event lies past any horizon simply gives no event
    (the run ends at max_ticks, exit 0); a rate so high that a run would draw ~10^300
    events is refused up front in one line (docs/model.md, "Work budget")."""
    code, stdout, stderr, out = engine_cases[(command, name)]
    assert code is not None, f"still running after {HANG_TIMEOUT_S} s"
    if name == "a rate of 1e300":
        assert_refused(code, stdout, stderr, "more than the work limit")
        assert not out.exists()
    else:
        assert code == 0 and "Traceback" not in stderr, stderr
        assert out.exists()


# ===========================================================================================
# issue 21: the newer features. Every kind of the issue, with cases chosen apart from the
# issue's own examples. Refusals: exit 2, one line, nothing written; accepted extremes: a
# clean end within a time limit.
# ===========================================================================================

import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

BIG = "1" + "0" * 400  # an integer beyond any float

# --- bounds where a value is meaningless or out of numerical reach (docs/model.md) ----------
RUN_BOUNDS = [
    ("weibull shape of 0.05", ["--set", "hazard=weibull", "--set", "weibull_shape=0.05"],
     "weibull_shape must be >= 0.1"),
    ("weibull shape of 0.003", ["--set", "hazard=weibull", "--set", "weibull_shape=0.003"],
     "weibull_shape must be >= 0.1"),
    ("change tick 1e19", ["--set", "rate_changes=[[1e19,0.01,0.02]]"], "change ticks must be whole, >= 0 and <= 1099511627776"),
    ("change tick 2^62", ["--set", "rate_changes=[[4611686018427387904,0.01,0.02]]"], "got 4611686018427387904"),
    ("change tick just past 2^40", ["--set", "rate_changes=[[1099511627777,0.01,0.02]]"], "<= 1099511627776"),
    ("change tick of 400 digits", ["--set", f"rate_changes=[[{BIG},0.01,0.02]]"], "got ~1e400"),
    ("change rate of 400 digits", ["--set", f"rate_changes=[[5,{BIG},0.02]]"], "a rate must be a finite number, got ~1e400"),
    ("prior_a 0.002", ["--set", "prior_a=0.002"], "prior_a must be >= 0.00"),
    ("prior_a 0.012 at ci_level 0.9999", ["--set", "prior_a=0.012", "--set", "ci_level=0.9999"],
     "prior_a=0.012 with ci_level=0.9999"),
    ("prior_a 0.02 at a high separation level", ["--set", "prior_a=0.02", "--set", "separation_level=0.9999999"],
     "with separation_level=0.9999999"),
    ("prior_a 0.1 with prior_b 1e290", ["--set", "prior_a=0.1", "--set", "prior_b=1e290"],
     "beyond double precision"),
    ("prior_a above 1e6", ["--set", "prior_a=3e7"], "prior_a must be <= 1000000"),
    ("float of 400 digits", ["--set", f"c_diss={BIG}"], "c_diss must be finite, got ~1e400"),
    ("integer of 400 digits", ["--set", f"travel_ticks={BIG}"], "travel_ticks must be <= 9223372036854775807"),
    ("integer of 30 digits", ["--set", "warmup_samples=100000000000000000000000000000"],
     "warmup_samples must be <= 9223372036854775807"),
]

# --- the work budget (docs/model.md, "Work budget") ------------------------------------------
RUN_BUDGET = [
    ("rates of 30 and 60 per tick for 10^8 ticks", ["--set", "rates=[30,60]", "--max-ticks", "1e8"],
     "(samples ~3e+10, from n_robots and the rates; max_ticks=100000000)"),
    ("a change to 2000 per tick", ["--set", "rate_changes=[[50,2000,3]]", "--max-ticks", "2e6"],
     "more than the work limit of 2e+09 steps"),
    ("false alarms of 40 robots", ["--set", "false_alarm_rate=5", "--set", "n_robots=40", "--max-ticks", "2e7"],
     "more than the work limit of 2e+09 steps; lower max_ticks or raise GAMMASWARM_WORK_LIMIT"),
    ("a busy swarm", ["--set", "n_robots=30000", "--set", "travel_ticks=1", "--max-ticks", "1e6"],
     "state changes ~3e+10"),
]

SWEEP_NEW = [
    ("grid change tick past int64", "[grid]\nrate_changes = [[], [[1e20, 0.01, 0.02]]]",
     "design point 1 (rate_changes=[[1e+20, 0.01, 0.02]]): rate_changes: change ticks must be whole"),
    ("grid change tick 2^63 - 1", "[grid]\nrate_changes = [[[9223372036854775807, 0.01, 0.02]]]",
     "design point 0"),
    ("grid prior_a too small", "[grid]\nprior_a = [2.0, 0.001]", "design point 1 (prior_a=0.001)"),
    ("grid beyond the budget", "[grid]\nmax_ticks = [20000, 1e11]\n[[points]]\nrates = [0.05, 0.1]",
     "design point 1 (max_ticks=1e+11, rates=[0.05, 0.1]): one repetition may take"),
    ("random range beyond the budget",
     "[sample]\nmethod = 'random'\nn = 16\n[sample.ranges]\nfalse_alarm_rate = [0.0, 1e6]",
     "more than the work limit"),
    ("sobol range beyond the budget",
     "max_ticks = 1e9\n[sample]\nmethod = 'sobol'\nn = 8\n[sample.ranges]\nn_robots = [5, 100000]",
     "more than the work limit"),
    # a sweep range whose end is invalid: random and Sobol' points never reach hi
    ("range end at ci_level 1", "[sample]\nmethod = 'random'\nn = 4\n[sample.ranges]\nci_level = [0.5, 1.0]",
     "sample.ranges.ci_level: hi = 1.0 is not a valid value: ci_level must be < 1"),
    ("range end at message_loss 1", "[sample]\nmethod = 'sobol'\nn = 4\n[sample.ranges]\nmessage_loss = [0.0, 1.0]",
     "sample.ranges.message_loss: hi = 1.0 is not a valid value"),
    ("range start below weibull's bound",
     "[base]\nn_robots = 5\nhazard = 'weibull'\n[sample]\nmethod = 'lhs'\nn = 4\n[sample.ranges]\nweibull_shape = [0.01, 2.0]",
     "sample.ranges.weibull_shape: lo = 0.01 is not a valid value"),
    ("range end of forget 1", "[sample]\nmethod = 'random'\nn = 3\nlog = ['forget']\n[sample.ranges]\nforget = [0.01, 1.0]",
     "sample.ranges.forget: hi = 1.0 is not a valid value"),
]


@pytest.mark.parametrize("args, message", [c[1:] for c in RUN_BOUNDS + RUN_BUDGET],
                         ids=[c[0] for c in RUN_BOUNDS + RUN_BUDGET])
def test_run_refuses_bounds_and_budget(tmp_path, args, message):
    test_run_refuses(tmp_path, args, message)


@pytest.mark.parametrize("text, message", [c[1:] for c in SWEEP_NEW], ids=[c[0] for c in SWEEP_NEW])
def test_sweep_refuses_bounds_budget_and_range_ends(tmp_path, text, message):
    test_sweep_refuses(tmp_path, text, [], message)
    # a dry run refuses the same, as fast
    test_sweep_refuses(tmp_path, text, ["--dry-run"], message)


def test_the_work_limit_can_be_raised_and_is_itself_checked(tmp_path, monkeypatch):
    from gammaswarm.params import ConfigError, make_params

    heavy = dict(rates=[30, 60], max_ticks=10**8)
    with pytest.raises(ConfigError, match="raise GAMMASWARM_WORK_LIMIT"):
        make_params(heavy)
    monkeypatch.setenv("GAMMASWARM_WORK_LIMIT", "1e12")
    make_params(heavy)
    monkeypatch.setenv("GAMMASWARM_WORK_LIMIT", "inf")
    make_params(heavy)
    for bad in ("lots", "0", "-5", "nan"):
        monkeypatch.setenv("GAMMASWARM_WORK_LIMIT", bad)
        result = invoke("run", *SMALL, "--out", str(tmp_path / "out"))
        assert_refused(result.exit_code, result.stdout, result.stderr, "GAMMASWARM_WORK_LIMIT must be")
        assert not (tmp_path / "out").exists()


def test_every_shipped_study_is_far_inside_the_work_budget():
    """The paper's grid and every sweep file in sweeps/ (the studies docs/ report) need at
    most a tenth of the work limit per repetition (the grids alone; the sensitivity files'
    designs lie inside their ranges' corners, checked by drawing them below)."""
    from gammaswarm.budget import WORK_LIMIT, work_steps
    from gammaswarm.sweep.spec import load_spec

    root = Path(__file__).resolve().parents[1] / "sweeps"
    worst = {}
    for f in sorted(root.glob("*.toml")):
        if f.name.startswith(("sensitivity", "calibrate")):  # not sweep files
            continue
        spec = load_spec(f)
        worst[f.name] = max(sum(work_steps(spec.points[i].params).values()) for i in range(len(spec.points)))
    assert "paper.toml" in worst and len(worst) >= 15
    assert max(worst.values()) < WORK_LIMIT / 10, worst


def test_sensitivity_studies_are_far_inside_the_work_budget():
    from gammaswarm.budget import WORK_LIMIT, work_steps
    from gammaswarm.params import make_params
    from gammaswarm.sensitivity.spec import load_sensitivity
    import itertools
    import tomllib

    root = Path(__file__).resolve().parents[1] / "sweeps"
    files = sorted(root.glob("sensitivity*.toml"))
    assert files
    for f in files:
        data = tomllib.loads(f.read_text())
        base = dict(data.get("base", {})) | ({"max_ticks": data["max_ticks"]} if "max_ticks" in data else {})
        grid = data.get("grid", {})
        ranges = data["ranges"]
        for setting in itertools.product(*grid.values()):
            for corner in itertools.product(*ranges.values()):  # the work grows monotonically
                p = make_params(base | dict(zip(grid, setting)) | dict(zip(ranges, corner)))
                assert sum(work_steps(p).values()) < WORK_LIMIT / 10, (f.name, corner)


# --- accepted extremes: a clean end within a time limit ---------------------------------------
ACCEPTED = [
    ("weibull at its lower bound", ["--set", "hazard=weibull", "--set", "weibull_shape=0.1",
                                    "--set", "rates=[0.02,0.01]"]),
    ("prior_a just above its bound", ["--set", "prior_a=0.0056"]),
    ("prior_a at its bound with sharing", ["--algorithm", "dmmd_sharing", "--set", "prior_a=0.00545",
                                           "--set", "prior_b=0.9"]),
    ("prior_a near its bound, weighted sharing", ["--algorithm", "dmmd_sharing_weighted",
                                                  "--set", "prior_a=0.0079", "--set", "ci_level=0.99"]),
    ("prior_a near its bound, info gain", ["--algorithm", "dmmd_info_gain", "--set", "prior_a=0.006"]),
    ("prior_a near its bound, skipping", ["--algorithm", "dmmd_skip", "--set", "prior_a=0.022",
                                          "--set", "ci_level=0.999999"]),
    ("prior_a at its top", ["--algorithm", "dmmd_info_gain", "--set", "prior_a=1e6", "--set", "prior_b=2e10"]),
    ("a tiny prior_b", ["--algorithm", "dmmd_skip", "--set", "prior_b=1e-200", "--set", "prior_a=0.5"]),
    ("a change late in an int64 tick range", ["--set", "rate_changes=[[1099511627776,0.01,0.02]]"]),
    ("a busy world inside the budget", ["--set", "rates=[3,5]", "--max-ticks", "3e5", "--set", "n_robots=3"]),
]
ACCEPT_S = 120.0  # a fresh Numba cache compiles each algorithm's loop once (5-20 s idle, more when shared)


@pytest.mark.parametrize("args", [c[1] for c in ACCEPTED], ids=[c[0] for c in ACCEPTED])
def test_accepted_extremes_end_cleanly(tmp_path, args):
    t0 = time.monotonic()
    result = invoke("run", *SMALL, *args, "--out", str(tmp_path / "out"))
    assert result.exit_code == 0, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr and (tmp_path / "out" / "runs").is_dir()
    assert time.monotonic() - t0 < ACCEPT_S


@pytest.mark.parametrize("level", [0.01, 0.5, 0.9, 0.95, 0.99, 0.9999, 0.999999, 1 - 1e-12])
def test_quantiles_stay_accurate_down_to_the_prior_bound(level):
    """Every belief keeps a >= prior_a: at and above the smallest prior_a accepted at this
    level (docs/model.md, "Numerical notes") the engine's quantiles are scipy's to 1e-11,
    and just below it the configuration is refused."""
    from scipy.special import gammaincinv

    from gammaswarm.engine.quantile import inv_quantiles, run_tables
    from gammaswarm.params import TINY_QUANTILE, ConfigError, _prior_a_min, make_params

    a_min = _prior_a_min(level, math.log(TINY_QUANTILE))
    tab = run_tables(level, level)
    p_hi, p_lo = (1 + level) / 2, (1 - level) / 2
    for a in a_min * np.array([1.0, 1.003, 1.2, 3.0, 40.0]):
        got = inv_quantiles(float(a), tab, p_hi, p_lo)
        want = (gammaincinv(a, p_hi), gammaincinv(a, p_lo))
        assert all(g > 0 and abs(g / w - 1) < 1e-11 for g, w in zip(got, want)), (a, got, want)
    make_params(prior_a=a_min * 1.001, prior_b=1.0, ci_level=level, max_ticks=1000)
    with pytest.raises(ConfigError, match="beyond double precision"):
        make_params(prior_a=a_min * 0.99, prior_b=1.0, ci_level=level, max_ticks=1000)


# --- dense recording, refused up front by the memory check ------------------------------------
RECORDS = [
    ("samples of a fixed-horizon run", ["--samples", "--termination", "none", "--set", "rates=[0.2,0.3]",
                                        "--set", "n_robots=20", "--max-ticks", "5e6"],
     "mostly for recording samples"),
    ("events of a fixed-horizon run", ["--events", "--termination", "none", "--set", "rates=[1,2]",
                                       "--max-ticks", "1e8"], "one repetition needs about 107.3 GB of memory"),
    ("samples and events together", ["--samples", "--events", "--termination", "opinion", "--set",
                                     "rates=[0.4,0.4]", "--set", "termination=none", "--max-ticks", "2e7"],
     "of memory"),
]


@pytest.mark.parametrize("args, message", [c[1:] for c in RECORDS], ids=[c[0] for c in RECORDS])
def test_dense_records_are_refused_up_front(tmp_path, args, message):
    test_run_refuses(tmp_path, args, message)


def test_records_beyond_a_parquet_table_are_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("GAMMASWARM_MEMORY_LIMIT", "1000T")
    result = invoke("run", "--reps", "64", "--samples", "--termination", "none", "--set", "rates=[0.5,1]",
                    "--max-ticks", "1e6", "--quiet", "--out", str(tmp_path / "out"))
    assert_refused(result.exit_code, result.stdout, result.stderr, "rows one Parquet table takes")
    assert not (tmp_path / "out").exists()


def test_the_rerun_with_more_room_is_checked_before_it_allocates(tmp_path, monkeypatch):
    """A run that stops at consensus is sized for its likely records; one that takes more
    is rerun with room only when the memory check allows it (memory.check_rerun)."""
    from gammaswarm import engine
    from gammaswarm.memory import check_rerun
    from gammaswarm.params import ConfigError, make_params

    p = make_params(n_robots=5, max_ticks=10**6, rates=[0.5, 1.0])
    for rows, message in ((10**9, "of memory, more than the 2.0 GB available"),
                          (10**8, "of memory"), (3 * 10**9, "rows one Parquet table takes")):
        with pytest.raises(ConfigError, match=message):
            check_rerun(p, 1, 1, rows, 0, held=0)
    check_rerun(p, 4, 2, 10**5, 10**5, held=10**6)  # fits: no error

    # through the CLI: room for 16 samples, far too little (equal rates: no consensus, the run
    # goes on to max_ticks); the up-front check passes, the rerun is refused in one line
    from gammaswarm.engine import layout
    monkeypatch.setattr(layout, "sample_capacity_guess", lambda params: 16)
    monkeypatch.setattr(engine, "sample_capacity_guess", lambda params: 16)
    monkeypatch.setenv("GAMMASWARM_MEMORY_LIMIT", "1M")
    result = invoke("run", *SMALL, "--samples", "--set", "rates=[1,1]", "--max-ticks", "60000",
                    "--out", str(tmp_path / "out"))
    assert_refused(result.exit_code, result.stdout, result.stderr, "more than sized for")
    assert not (tmp_path / "out").exists()


# --- proportionate dry runs --------------------------------------------------------------------

def test_a_dry_run_of_a_huge_grid_costs_what_it_prints(tmp_path):
    spec = tmp_path / "huge.toml"
    spec.write_bytes(sweep_file("[grid]\nprior_b = [%s]\nc_diss = [%s]" % (
        ", ".join(f"{i + 1}.5" for i in range(2500)), ", ".join(f"{i + 1}.5" for i in range(1200)))))
    t0 = time.monotonic()
    result = invoke("sweep", str(spec), "--out", str(tmp_path / "out"), "--dry-run")
    assert result.exit_code == 0, result.stderr
    assert time.monotonic() - t0 < 20
    assert "3000000 design points" in result.stdout
    assert "only the 60 listed points were validated" in result.stdout
    assert not (tmp_path / "out").exists()


def test_a_dry_run_of_a_large_sample_costs_what_it_prints(tmp_path):
    spec = tmp_path / "big.toml"
    spec.write_bytes(sweep_file("[sample]\nmethod = 'random'\nn = 2000000\n[sample.ranges]\n"
                                "prior_b = [10.0, 100.0]\nobs_factor = [1.0, 3.0]"))
    t0 = time.monotonic()
    result = invoke("sweep", str(spec), "--out", str(tmp_path / "out"), "--dry-run")
    assert result.exit_code == 0, result.stderr
    assert time.monotonic() - t0 < 20 and "only the 60 listed points" in result.stdout


SENSITIVITY = """
method = "{method}"
n = {n}
reps = 2
max_ticks = 20000
outputs = {outputs}
[base]
n_robots = 5
rates = [0.02, 0.01]
prior_b = 40.0
[ranges]
{ranges}
"""
TWO = "obs_factor = [1.0, 3.0]\nc_diss = [50.0, 500.0]"


def _sensitivity(tmp_path, *, method="sobol", n=4, outputs='["accuracy"]', ranges=TWO):
    path = tmp_path / "study.toml"
    path.write_text(SENSITIVITY.format(method=method, n=n, outputs=outputs, ranges=ranges))
    return path


@pytest.mark.parametrize("method, n, ranges", [
    ("sobol", 2**22, TWO),                   # 2^22 x 4 points
    ("sobol", 2**30, TWO),
    ("sobol", 2**18, TWO + "\nshare_weight = [0.1, 0.8]\nwarmup_samples = [0, 9]"),  # 2^18 x 6
    ("morris", 400_000, TWO + "\nshare_weight = [0.1, 0.8]"),
])
def test_sensitivity_refuses_a_huge_design_before_drawing_it(tmp_path, method, n, ranges):
    path = _sensitivity(tmp_path, method=method, n=n, ranges=ranges)
    for extra in (["--dry-run"], []):
        t0 = time.monotonic()
        result = invoke("sensitivity", str(path), "--out", str(tmp_path / "out"), *extra)
        assert_refused(result.exit_code, result.stdout, result.stderr, "more than 1,000,000 per setting")
        assert time.monotonic() - t0 < 15
        assert not (tmp_path / "out").exists()


def test_sensitivity_dry_run_of_a_large_design_is_quick(tmp_path):
    path = _sensitivity(tmp_path, n=2**17)  # 524288 points: drawn, 60 validated
    t0 = time.monotonic()
    result = invoke("sensitivity", str(path), "--out", str(tmp_path / "out"), "--dry-run")
    assert result.exit_code == 0, result.stderr
    assert time.monotonic() - t0 < 45
    assert "524288 design points" in result.stdout and "only the first 60 design points" in result.stdout
    assert not (tmp_path / "out").exists()


# --- sensitivity: bad specs and outputs --------------------------------------------------------
@pytest.mark.parametrize("outputs, ranges, message", [
    ('["correct_area"]', TWO, "outputs: correct_area is an area index"),
    ('["correct_area_initial", "accuracy"]', TWO, "correct_area_initial is an area index"),
    ('["n_areas"]', TWO, "n_areas is the number of areas"),
    ('["reason"]', TWO, "unknown output 'reason'"),
    ('["accuracy"]', TWO + "\nfalse_alarm_rate = [0.0, 1e5]", "more than the work limit"),
    ('["accuracy"]', TWO + "\nprior_a = [0.001, 2.0]", "ranges.prior_a: lo = 0.001 is not a valid value"),
])
def test_sensitivity_refuses_bad_outputs_and_ranges(tmp_path, outputs, ranges, message):
    path = _sensitivity(tmp_path, outputs=outputs, ranges=ranges)
    result = invoke("sensitivity", str(path), "--out", str(tmp_path / "out"))
    assert_refused(result.exit_code, result.stdout, result.stderr, message)
    assert not (tmp_path / "out").exists()


# --- report: bad options and damaged datasets ---------------------------------------------------
@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("dataset") / "d"
    result = CliRunner().invoke(app, ["run", "--reps", "2", "--max-ticks", "20000", "--set", "n_robots=5",
                                      "--set", "prior_b=40", "--events", "--quiet", "--out", str(out)])
    assert result.exit_code == 0, result.stderr
    return out


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e400", "-1"])
def test_report_refuses_inset_ticks_that_are_not_finite(small_dataset, tmp_path, value):
    result = invoke("report", str(small_dataset), "--out", str(tmp_path / "fig"), "--inset-ticks", value)
    assert_refused(result.exit_code, result.stdout, result.stderr, "--inset-ticks must be a finite number >= 0")
    assert not (tmp_path / "fig").exists()


@pytest.mark.parametrize("table", ["events", "timeseries", "runs"])
def test_report_refuses_a_zero_length_table_file(small_dataset, tmp_path, table):
    import shutil

    d = tmp_path / "d"
    shutil.copytree(small_dataset, d)
    (d / table / "zz-empty.parquet").write_bytes(b"")
    result = invoke("report", str(d), "--out", str(tmp_path / "fig"))
    assert_refused(result.exit_code, result.stdout, result.stderr, "is empty (0 bytes)")
    assert not (tmp_path / "fig").exists()


def test_report_names_a_foreign_file_in_runs(small_dataset, tmp_path):
    import shutil

    import pandas as pd

    d = tmp_path / "d"
    shutil.copytree(small_dataset, d)
    pd.DataFrame({"x": [1, 2], "y": ["a", "b"]}).to_parquet(d / "runs" / "notes.parquet")
    result = invoke("report", str(d), "--out", str(tmp_path / "fig"))
    assert_refused(result.exit_code, result.stdout, result.stderr, "notes.parquet is not a gammaswarm runs file")
    (d / "runs" / "notes.parquet").unlink()
    first = next((d / "runs").glob("*.parquet"))
    shutil.copy(first, d / "runs" / "copy-of-another.parquet")  # the same runs twice
    result = invoke("report", str(d), "--out", str(tmp_path / "fig"))
    assert_refused(result.exit_code, result.stdout, result.stderr, "twice")
    assert "files of another dataset or a copy" in result.stderr
    assert not (tmp_path / "fig").exists()


# --- sensitivity: noise, notes and constant outputs ---------------------------------------------

def test_noise_share_never_exceeds_one_and_notes_stay_sensible():
    from gammaswarm.sensitivity.analyze import noise_note
    from gammaswarm.sensitivity.indices import noise

    rng = np.random.default_rng(7)
    pure = rng.standard_normal((40, 3))           # no signal: the means' variance is noise
    nz = noise(pure)
    assert nz["noise_share"] <= 1.0
    assert "no signal above the noise" in noise_note("x", nz) or nz["noise_share"] < 1
    # a signal of 1e-9 of the noise: two repetitions m_i -+ 1 (noise variance of a mean 1),
    # means of variance 1 + 1e-9
    m = np.sqrt(39 / 40 * (1 + 1e-9)) * np.where(np.arange(40) % 2, 1.0, -1.0)
    nz = noise(np.stack([m - 1, m + 1], axis=1))
    assert nz["reps_for_target"] > 10**9
    note = noise_note("base, accuracy", nz)
    assert "more than 1,000,000 repetitions" in note, note
    assert len(note) < 200 and not any(len(w) > 12 for w in note.split()), note
    exact = np.tile(np.linspace(0, 1, 30)[:, None], (1, 4)) + 1e-9 * rng.standard_normal((30, 4))
    nz = noise(exact)
    assert 0 <= nz["noise_share"] < 1e-6 and nz["reps_for_target"] == 1


def test_a_constant_output_has_undefined_indices_and_the_study_goes_on(tmp_path):
    import pandas as pd

    from gammaswarm.sensitivity import analyze_runs, parse_sensitivity

    for method, n in (("sobol", 8), ("morris", 6)):
        spec = parse_sensitivity(SENSITIVITY.format(method=method, n=n, outputs='["accuracy", "end_tick"]',
                                                    ranges=TWO))
        points = len(spec.unit)
        point, rep = np.repeat(np.arange(points), 2), np.tile(np.arange(2), points)
        runs = pd.DataFrame({"point": point, "rep": rep, "reason": "consensus", "accuracy": 1.0,
                             "end_tick": 1000.0 * spec.unit[point, 0] + rep})
        res = analyze_runs(spec, runs)
        acc = res.indices[res.indices["output"] == "accuracy"]
        end = res.indices[res.indices["output"] == "end_tick"]
        assert len(acc) == 2 and acc.drop(columns=["output", "parameter"]).isna().all().all()
        assert len(end) == 2 and end.drop(columns=["output", "parameter"]).notna().any().any()
        assert any("accuracy: constant over the design (1): its indices are undefined (NaN)" in note
                   for note in res.notes)


def test_sensitivity_end_to_end_prints_no_warnings_and_a_constant_output(tmp_path):
    path = _sensitivity(tmp_path, n=2, outputs='["accuracy", "robots_lost", "end_tick"]')
    result = invoke("sensitivity", str(path), "--out", str(tmp_path / "out"), "--quiet", "--workers", "1")
    assert result.exit_code == 0, result.stderr
    assert "Warning" not in result.stderr and "warn" not in result.stderr.lower(), result.stderr
    assert "robots_lost: constant over the design (0): its indices are undefined" in result.stdout
    assert "undefined" in result.stdout


# --- sensitivity stops like run and sweep: exit 128 + signal, "stopped by SIGTERM" --------------

@pytest.mark.parametrize("sig, code, line", [(signal.SIGTERM, 143, "stopped by SIGTERM"),
                                             (signal.SIGHUP, 129, "stopped by SIGHUP")])
def test_sensitivity_stops_on_sigterm_and_sighup_like_run_and_sweep(tmp_path, sig, code, line):
    long = SENSITIVITY.format(method="sobol", n=4, outputs='["accuracy"]', ranges=TWO).replace(
        "max_ticks = 20000", "max_ticks = 10000000").replace("n_robots = 5", "n_robots = 2000\ntermination = 'none'")
    path = tmp_path / "long.toml"
    path.write_text(long)
    proc = subprocess.Popen([sys.executable, "-m", "gammaswarm", "sensitivity", str(path), "--out",
                             str(tmp_path / "out"), "--quiet", "--workers", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env=os.environ | {"COLUMNS": "40", "GAMMASWARM_WORK_LIMIT": "inf"})
    try:
        deadline = time.monotonic() + 120
        while not (tmp_path / "out" / "manifest.json").exists() and time.monotonic() < deadline:
            time.sleep(0.2)  # the sweep has started (its manifest is written before the first task)
        time.sleep(1.0)
        os.killpg(proc.pid, sig)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == code, (proc.returncode, err)
    lines = [x for x in err.splitlines() if x.strip() and not x.startswith("[")]
    assert lines and lines[-1].startswith(line), err
    assert "Traceback" not in err


def test_help_states_the_bounds():
    """--help is driven by the parameters' metadata: every bound is in it."""
    from gammaswarm.params import parameter_help

    meaning = {name: text for name, _, _, text in parameter_help()}
    assert meaning["weibull_shape"].endswith("in [0.1, 1000]")
    assert "0.0054 at ci_level 0.95" in meaning["prior_a"] and meaning["prior_a"].endswith("in (0, 1e+06]")
    assert "<= 2^40" in meaning["rate_changes"]
    assert meaning["max_ticks"].endswith("in [1, 1099511627776]")
    result = invoke("run", "--help")
    assert result.exit_code == 0 and "in [0.1, 1000]" in result.stdout.replace("\n", " ")
