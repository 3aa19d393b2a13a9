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

ENGINE = "engine hazard layer (lead)"  # item 4: event ticks that overflow; fixed in events.py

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
    ("negative rate", ["--set", "rates=[-1e-4,1e-4]"], "rates must be > 0"),
    ("zero rate", ["--set", "rates=[0,1e-4]"], "rates must be > 0"),
    ("infinite rate", ["--set", "rates=[inf,1e-4]"], "rates: every entry must be a finite number"),
    ("one area", ["--set", "rates=[1e-4]"], "at least two areas"),
    ("no areas", ["--set", "rates=[]"], "at least two areas"),
    ("rates as text", ["--set", "rates=fast"], "rates must be a list of numbers"),
    ("rates of text", ["--set", 'rates=["a","b"]'], "rates: every entry must be a finite number"),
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
    ("huge swarm", ["--set", "n_robots=1e7"], "one repetition needs about"),
    ("huge window", ["--set", "ci_window=1e9"], "mostly for ci_window=1000000000"),
    ("huge baseline window", ["--set", "base_window=1e9"], "mostly for base_window=1000000000"),
    ("a row every tick of 1e9", ["--set", "record_every=1", "--max-ticks", "1e9"],
     "mostly for record_every=1"),
    ("the tables of 1e12 runs", ["--reps", "1e12"], "the tables of 1000000000000 repetitions need"),
    ("empty --out", ["--out", ""], "--out is empty"),
    ("--out under a file", ["--out", "{file}/x"], "is not a directory"),
    ("--out in /proc", ["--out", "/proc/gammaswarm-fuzz"], "cannot write to /proc/gammaswarm-fuzz"),
]
if Path("/sys/kernel").is_dir():  # writable by its mode bits for root, refused on write
    RUN.append(("--out in /sys", ["--out", "/sys/gammaswarm-fuzz/x"], "cannot write to /sys/gammaswarm-fuzz"))

RUN_ENGINE = [  # item 4 (the lead's): today these run on forever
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
    ("huge swarm in the grid", "[grid]\nn_robots = [5, 10000000]", [],
     "design point 1 (n_robots=10000000): one repetition needs about"),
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


@pytest.mark.xfail(strict=False, reason=ENGINE)
@pytest.mark.parametrize("name", [c[0] for c in RUN_ENGINE])
def test_run_refuses_rates_that_overflow_event_ticks(engine_cases, name):
    code, stdout, stderr, out = engine_cases[("run", name)]
    assert code is not None, f"still running after {HANG_TIMEOUT_S} s"
    assert_refused(code, stdout, stderr, "rates")
    assert not out.exists()


@pytest.mark.xfail(strict=False, reason=ENGINE)
@pytest.mark.parametrize("name", [c[0] for c in SWEEP_ENGINE])
def test_sweep_refuses_rates_that_overflow_event_ticks(engine_cases, name):
    code, stdout, stderr, out = engine_cases[("sweep", name)]
    assert code is not None, f"still running after {HANG_TIMEOUT_S} s"
    assert_refused(code, stdout, stderr, "rates")
    assert not out.exists()
