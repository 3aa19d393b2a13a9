"""The measurements of the benchmark suite (issue 5).

Every measurement is a function ``measure_<name>(cfg) -> dict`` whose result is plain
JSON; :func:`run_suite` runs the selected ones and returns the ``results.json`` payload
that ``benchmarks/report.py`` renders. Timings are medians of several repeats after a
warm-up (``time_call``); slow measurements get fewer repeats (``budget_s``).

Sizes live in :data:`SIZES`; ``quick`` only checks that the suite still runs.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

REPO = Path(__file__).resolve().parent.parent
from gammaswarm.params import ALGORITHM_NAMES as ALGORITHMS  # noqa: E402  (every registered one)
MEASUREMENTS = ("batch", "quantile", "paper", "throughput", "scaling", "compile", "baselines", "revisions",
                "calibrate")

# SPEC.md section 6 anchors (seconds per 10^7 ticks), shown beside our own baselines.
SPEC_ANCHORS = {"numpy_s_per_1e7_ticks_64x50": 600.0, "python_s_per_1e7_tick_run": 60.0}

# Extra arguments for `gammaswarm sweep` (e.g. ["--workers", "2"]) if its defaults
# do not already use every core.
PAPER_SWEEP_ARGS: list[str] = ["--quiet"]

SIZES: dict[str, dict[str, Any]] = {
    "full": {
        "batch": {"reps": 64, "ticks": 10**7, "repeats": 5, "budget_s": 90},
        "quantile": {"reps": 64, "ticks": 10**7, "repeats": 5, "budget_s": 120},
        "paper": {"repeats": 3, "budget_s": 120, "timeout_s": 900},
        "scaling": {
            "repeats": 3, "budget_s": 40,
            # one axis varies, the others stay at the axis' base point
            "reps": {"values": [1, 4, 16, 64, 256, 1024, 4096], "robots": 50, "ticks": 10**6, "areas": 2},
            # ticks = min(1e7, 1e10 / robots) keeps the 10^4-robot point near 1e10 robot-ticks
            "robots": {"values": [10, 50, 200, 1000, 10_000], "reps": 8, "ticks": "1e10/robots",
                       "areas": 2},
            "ticks": {"values": [10**5, 10**6, 10**7, 10**8], "reps": 8, "robots": 50, "areas": 2},
            "areas": {"values": [2, 4, 8, 16], "reps": 8, "robots": 50, "ticks": 10**7},
        },
        # dmmd first: its first simulate is a new user's first run (issue 12: < 10 s); the
        # process, every algorithm after it, is the full set (< 20 s)
        "compile": {"repeats": 3, "reps": 2, "ticks": 10**5,
                    "algorithms": ["dmmd"] + [a for a in ALGORITHMS if a != "dmmd"],
                    "timeout_s": 600, "fresh_cache": True, "budget_s": 240},
        "baselines": {"repeats": 3, "numpy_reps": 64, "robots": 50, "numpy_ticks": 10**5,
                      "naive_ticks": 2 * 10**4, "python_ticks": 2 * 10**5, "horizon": 10**7,
                      "batch_reps": 64},
        # before/after against benchmarks/revisions.BASE_REVISION, alternating processes
        "revisions": {"with_base": True, "rounds": 3, "reps": 64, "ticks": 10**7, "repeats": 3,
                      "timeout_s": 900},
        # issue 26: ABC-SMC, 2 generations of 200 sets x 32 reps, against a sweep of the same sets
        "calibrate": {"population": 100, "acceptance": 0.5, "budget": 400, "reps": 32, "timeout_s": 1800},
    },
    "quick": {
        "batch": {"reps": 2, "ticks": 10**4, "repeats": 2, "budget_s": 5},
        "quantile": {"reps": 2, "ticks": 10**4, "repeats": 1, "budget_s": 5},
        "paper": {"repeats": 1, "budget_s": 5, "timeout_s": 120},
        "scaling": {
            "repeats": 1, "budget_s": 2,
            "reps": {"values": [1, 4], "robots": 10, "ticks": 10**4, "areas": 2},
            "robots": {"values": [10, 50], "reps": 2, "ticks": 10**4, "areas": 2},
            "ticks": {"values": [10**3, 10**4], "reps": 2, "robots": 10, "areas": 2},
            "areas": {"values": [2, 3], "reps": 2, "robots": 10, "ticks": 10**4},
        },
        # quick: no cold compile (it alone can exceed a minute); one process on the default cache
        "compile": {"repeats": 1, "reps": 1, "ticks": 10**3, "algorithms": ["dmmd"], "timeout_s": 300,
                    "fresh_cache": False, "budget_s": 60},
        "baselines": {"repeats": 1, "numpy_reps": 4, "robots": 10, "numpy_ticks": 2000,
                      "naive_ticks": 500, "python_ticks": 2000, "horizon": 10**7, "batch_reps": 64},
        # quick: this tree only (a base tree would compile from scratch)
        "revisions": {"with_base": False, "rounds": 1, "reps": 2, "ticks": 10**4, "repeats": 1,
                      "timeout_s": 300},
        "calibrate": {"population": 4, "acceptance": 0.5, "budget": 16, "reps": 2, "timeout_s": 300},
    },
}


@dataclass
class Config:
    quick: bool = False
    only: tuple[str, ...] = MEASUREMENTS
    log: Callable[[str], None] = field(default=lambda msg: print(msg, file=sys.stderr, flush=True))

    @property
    def mode(self) -> str:
        return "quick" if self.quick else "full"

    @property
    def sizes(self) -> dict[str, Any]:
        return SIZES[self.mode]


# ----------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------

def state_changes(result) -> int:
    """Robot state changes processed for a Result.

    Uses an exact counter when the engine provides one (a ``state_changes`` column in
    ``result.runs`` or ``result.meta["state_changes"]``); otherwise estimates it as
    4 transitions per completed visit (Nesting->Leaving->Measuring->Returning->Nesting)
    plus one per robot observation of an event.
    """
    runs = result.runs
    if "state_changes" in runs.columns:
        return int(runs["state_changes"].sum())
    if "state_changes" in getattr(result, "meta", {}):
        return int(result.meta["state_changes"])
    visit_cols = [c for c in runs.columns if c.startswith("visits_")]
    return int(4 * runs[visit_cols].to_numpy().sum() + runs["events_observed"].sum())


def state_changes_exact(result) -> bool:
    return "state_changes" in result.runs.columns or "state_changes" in getattr(result, "meta", {})


def engine_status() -> tuple[bool, str]:
    """Whether the compiled engine can be imported (``gammaswarm.engine.run_batch``)."""
    try:
        from gammaswarm.engine import run_batch  # noqa: F401
    except Exception as e:  # ImportError, or an error inside the engine package
        return False, f"gammaswarm.engine.run_batch is not importable ({type(e).__name__}: {e})"
    return True, "ok"


def time_call(fn: Callable[[], Any], repeats: int, warmup: int | Callable[[], Any] = 1,
              budget_s: float | None = None) -> dict:
    """Warm up, then time ``repeats`` calls; returns times, median and the last value.

    ``warmup`` is a number of calls of ``fn`` or a separate (cheaper) warm-up callable.
    When ``budget_s`` is set and the warm-up shows that ``repeats`` calls would exceed
    it, fewer repeats are made (at least 1).
    """
    warm_times = []
    warm_fns = [warmup] if callable(warmup) else [fn] * int(warmup)
    for w in warm_fns:
        t0 = time.perf_counter()
        w()
        warm_times.append(time.perf_counter() - t0)
    times, values = [], []
    for i in range(max(1, repeats)):
        t0 = time.perf_counter()
        values.append(fn())
        times.append(time.perf_counter() - t0)
        if budget_s is not None and sum(times) + (sum(times) / len(times)) > budget_s:
            break
    return {"times_s": times, "median_s": statistics.median(times), "min_s": min(times),
            "warmup_s": warm_times, "values": values}


def _median(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def _simulate_timed(params, reps: int, seed: int = 1):
    """Run simulate; return (wall end-to-end, engine seconds from meta, Result)."""
    from gammaswarm import simulate
    t0 = time.perf_counter()
    res = simulate(params, reps=reps, seed=seed)
    wall = time.perf_counter() - t0
    return wall, res.meta.get("wall_s"), res


def _measure_simulate(params, reps: int, repeats: int, budget_s: float | None, warmup="same") -> dict:
    """Median wall time of ``simulate`` (end-to-end, incl. building the tables) and of
    the engine part (``result.meta['wall_s']``), with the state-change count."""
    from gammaswarm import simulate
    if warmup == "same":
        warm = 1
    else:  # same shapes, few ticks: triggers compilation/allocation paths cheaply
        small = params.replace(max_ticks=min(params.max_ticks, 10_000))
        warm = lambda: simulate(small, reps=reps, seed=2)  # noqa: E731
    box = {}

    def once():
        wall, eng, res = _simulate_timed(params, reps)
        box["res"] = res
        return wall, eng

    tc = time_call(once, repeats, warmup=warm, budget_s=budget_s)
    res = box["res"]
    walls = [v[0] for v in tc["values"]]
    engs = [v[1] for v in tc["values"]]
    n_changes = state_changes(res)
    eng_med = _median(engs)
    wall_med = statistics.median(walls)
    return {
        "reps": reps, "robots": params.n_robots, "ticks": params.max_ticks, "areas": params.n_areas,
        "algorithm": params.algorithm, "repeats": len(walls), "times_s": walls, "median_s": wall_med,
        "engine_times_s": engs, "engine_median_s": eng_med, "warmup_s": tc["warmup_s"],
        "state_changes": n_changes, "state_changes_exact": state_changes_exact(res),
        "ns_per_change": 1e9 * (eng_med if eng_med is not None else wall_med) / max(n_changes, 1),
        "ns_per_change_wall": 1e9 * wall_med / max(n_changes, 1),
        "rep_ticks_per_s": reps * params.max_ticks / wall_med,
        "end_tick_median": float(res.runs["end_tick"].median()),
    }


def _rates_for(areas: int) -> list[float]:
    """``areas`` hazard rates from 1/20000 (the unique safest) to 1/10000."""
    return [float(r) for r in np.linspace(1 / 20000, 1 / 10000, areas)]


# ----------------------------------------------------------------------------------------
# measurements
# ----------------------------------------------------------------------------------------

def measure_batch(cfg: Config) -> dict:
    """A ``reps``-repetition, ``ticks``-tick batch (termination none) of every algorithm."""
    from gammaswarm.params import make_params
    s = cfg.sizes["batch"]
    out = {"reps": s["reps"], "ticks": s["ticks"], "algorithms": {}}
    for alg in ALGORITHMS:
        cfg.log(f"  batch: {alg}, {s['reps']} reps x {s['ticks']:.0e} ticks")
        p = make_params(algorithm=alg, env="easy", termination="none", max_ticks=s["ticks"])
        out["algorithms"][alg] = _measure_simulate(p, s["reps"], s["repeats"], s["budget_s"])
    return out


# the three runs of measure_quantile: (label, algorithm, fractional-shape quintics on)
QUANTILE_CASES = (("dmmd", "dmmd", True), ("dmmd_sharing", "dmmd_sharing", True),
                  ("dmmd_sharing_halley", "dmmd_sharing", False))


def measure_quantile(cfg: Config) -> dict:
    """Issue 12: dmmd_sharing's fractional shapes through the certified quintics of
    ``engine/quantile.py`` against the Halley iteration they replace, beside dmmd, in
    one process and on the same compiled kernel: ``tables(level, fine=False)`` flags
    every quintic off, which sends every fractional shape to Halley (the code path
    before the change; ``engine.run_tables`` is patched). The three batches are timed interleaved (repeat after repeat),
    so a change in the machine's load hits them alike; engine time per state change."""

    import gammaswarm.engine as engine
    from gammaswarm import simulate
    from gammaswarm.engine.quantile import tables
    from gammaswarm.params import make_params

    s = cfg.sizes["quantile"]
    params = {label: make_params(algorithm=alg, env="easy", termination="none", max_ticks=s["ticks"])
              for label, alg, _ in QUANTILE_CASES}
    fine = {label: f for label, _, f in QUANTILE_CASES}
    original = engine.run_tables

    def run_tables(fine_flag):  # engine.run_tables with every quintic flagged on or off
        return lambda ci, sep: np.concatenate([tables(ci, fine=fine_flag), tables(sep, fine=fine_flag)])

    times: dict[str, list] = {label: [] for label in params}
    last: dict[str, Any] = {}
    try:
        def run(label, reps, seed):
            engine.run_tables = run_tables(fine[label])
            return simulate(params[label], reps=reps, seed=seed)

        for label in params:                      # warm-up (compilation, tables)
            run(label, 2, 2)
        t0 = time.perf_counter()
        for i in range(s["repeats"]):
            for label in params:
                cfg.log(f"  quantile: {label} ({'quintic' if fine[label] else 'Halley'}), "
                        f"repeat {i + 1}/{s['repeats']}")
                res = run(label, s["reps"], 1)
                times[label].append(res.meta["wall_s"])
                last[label] = res
            spent = time.perf_counter() - t0
            if spent * (i + 2) / (i + 1) > s["budget_s"]:
                break
    finally:
        engine.run_tables = original
    out = {"reps": s["reps"], "ticks": s["ticks"], "cases": {}}
    for label, res in last.items():
        med = statistics.median(times[label])
        n = state_changes(res)
        out["cases"][label] = {"algorithm": params[label].algorithm, "quintic": fine[label],
                               "times_s": times[label], "median_s": med, "state_changes": n,
                               "ns_per_change": 1e9 * med / max(n, 1)}
    c = out["cases"]
    out["sharing_over_dmmd"] = c["dmmd_sharing"]["ns_per_change"] / c["dmmd"]["ns_per_change"]
    out["halley_over_dmmd"] = c["dmmd_sharing_halley"]["ns_per_change"] / c["dmmd"]["ns_per_change"]
    out["speedup"] = c["dmmd_sharing_halley"]["median_s"] / c["dmmd_sharing"]["median_s"]
    # the two paths agree to 1e-10; the runs differ only where a rounding flips a ceil()
    a, b = last["dmmd_sharing"].runs, last["dmmd_sharing_halley"].runs
    out["same_runs"] = bool(a.equals(b))
    out["runs_differing"] = int((a["end_tick"] != b["end_tick"]).sum()
                                + ((a["end_tick"] == b["end_tick"])
                                   & (a["events_observed"] != b["events_observed"])).sum())
    return out


def measure_scaling(cfg: Config) -> dict:
    """Wall time and cost per state change along four axes, the others held fixed."""
    from gammaswarm.params import make_params
    s = cfg.sizes["scaling"]
    out = {}
    for axis in ("reps", "robots", "ticks", "areas"):
        spec = s[axis]
        points = []
        for v in spec["values"]:
            pt = {k: spec[k] for k in ("reps", "robots", "ticks", "areas") if k in spec}
            pt[axis] = v
            if pt["ticks"] == "1e10/robots":
                pt["ticks"] = int(min(10**7, 10**10 // pt["robots"]))
            cfg.log(f"  scaling {axis}={v}: reps {pt['reps']}, robots {pt['robots']}, "
                    f"ticks {pt['ticks']:.0e}, areas {pt['areas']}")
            p = make_params(algorithm="dmmd", rates=_rates_for(pt["areas"]), termination="none",
                            n_robots=pt["robots"], max_ticks=pt["ticks"])
            m = _measure_simulate(p, pt["reps"], s["repeats"], s["budget_s"], warmup="small")
            m["axis"], m["value"] = axis, v
            points.append(m)
        out[axis] = points
    return out


_COMPILE_SCRIPT = textwrap.dedent("""
    import json, sys, time
    t0 = time.perf_counter()
    from gammaswarm import simulate
    t1 = time.perf_counter()
    calls = {}
    for alg in sys.argv[3].split(","):
        s = time.perf_counter()
        simulate(algorithm=alg, reps=int(sys.argv[1]), max_ticks=int(sys.argv[2]), termination="none", seed=1)
        calls[alg] = time.perf_counter() - s
    print(json.dumps({"import_s": t1 - t0, "calls_s": calls, "total_in_process_s": time.perf_counter() - t0}))
""")


def _cache_files(d: Path) -> int:
    return sum(1 for f in d.rglob("*") if f.suffix in (".nbi", ".nbc"))


def measure_compile(cfg: Config) -> dict:
    """First run in a fresh process with an empty NUMBA_CACHE_DIR (compilation included),
    then a second process with the same cache directory (the warm-cache time).

    Without ``fresh_cache`` (quick mode) only the warm process runs, on the default cache.
    """
    s = cfg.sizes["compile"]
    algs = ",".join(s["algorithms"])
    fresh = s["fresh_cache"]
    pairs = []
    t_start = time.perf_counter()
    for i in range(s["repeats"]):
        spent = time.perf_counter() - t_start
        if pairs and spent + spent / len(pairs) > s["budget_s"]:
            break                                   # fewer pairs when compilation is slow
        cache = Path(tempfile.mkdtemp(prefix="gs-numba-cache-"))
        try:
            env = dict(os.environ, NUMBA_CACHE_DIR=str(cache)) if fresh else None
            pair = {}
            for kind in (("cold", "warm") if fresh else ("warm",)):
                cfg.log(f"  compile: {kind} process {i + 1}/{s['repeats']}")
                cmd = [sys.executable, "-c", _COMPILE_SCRIPT, str(s["reps"]), str(s["ticks"]), algs]
                r = run_tracked(cmd, env=env, timeout=s["timeout_s"])
                if r["returncode"] != 0:
                    return {"status": "failed", "reason": f"{kind} process exited {r['returncode']}",
                            "stderr_tail": r["stderr"][-2000:]}
                info = json.loads(r["stdout"].strip().splitlines()[-1])
                info["process_wall_s"] = r["wall_s"]
                info["first_call_s"] = info["calls_s"][s["algorithms"][0]]
                info["cache_files"] = _cache_files(cache) if fresh else None
                pair[kind] = info
            pairs.append(pair)
        finally:
            shutil.rmtree(cache, ignore_errors=True)
    med = lambda kind, key: _median([p[kind][key] for p in pairs if kind in p])  # noqa: E731
    return {"status": "ok", "reps": s["reps"], "ticks": s["ticks"], "algorithms": s["algorithms"],
            "fresh_cache": fresh, "runs": pairs,
            "cold_process_s": med("cold", "process_wall_s"), "warm_process_s": med("warm", "process_wall_s"),
            "cold_first_call_s": med("cold", "first_call_s"), "warm_first_call_s": med("warm", "first_call_s"),
            "cold_import_s": med("cold", "import_s"), "warm_import_s": med("warm", "import_s"),
            "cache_files": pairs[-1]["cold"]["cache_files"] if (pairs and fresh) else None}


CALIBRATE_SPEC = """method = "abc"
reps = {reps}
seed = 1
budget = {budget}
population = {population}
acceptance = {acceptance}
[base]
preset = "paper"
algorithm = "dmmd"
env = "easy"
termination = "consensus"
[parameters.obs_factor]
low = 1.0
high = 4.0
log = true
[parameters.prior_b]
low = 1000.0
high = 16000.0
log = true
[[targets]]
statistic = "mean"
column = "end_tick"
value = 1.9e6
sd = 1.0e5
"""


def measure_calibrate(cfg: Config) -> dict:
    """Issue 26: ``gammaswarm calibrate`` (ABC-SMC over obs_factor and prior_b, dmmd, paper
    preset, easy) against ``gammaswarm sweep`` of the very parameter sets it simulated,
    same repetitions, runs table only; both subprocesses on all cores, fresh directories.
    The method's own overhead is the calibration's wall time outside the simulations
    (its manifest's timing), and the ratio of the two commands' wall times."""
    import pandas as pd

    s = cfg.sizes["calibrate"]
    tmp = Path(tempfile.mkdtemp(prefix="gs-bench-calibrate-"))
    try:
        spec = tmp / "calibrate.toml"
        spec.write_text(CALIBRATE_SPEC.format(**{k: s[k] for k in ("reps", "budget", "population",
                                                                     "acceptance")}))
        cmd = lambda *a: [sys.executable, "-c", "from gammaswarm.cli import main; main()", *a]
        cfg.log("  calibrate: warm-up (a tiny calibration: compiles or loads the loop)")
        tiny = tmp / "tiny.toml"
        tiny.write_text(CALIBRATE_SPEC.format(reps=2, budget=4, population=2, acceptance=0.5))
        warm = run_tracked(cmd("calibrate", str(tiny), "--out", str(tmp / "tiny"), "--quiet"),
                           timeout=s["timeout_s"], cwd=REPO)
        cfg.log("  calibrate: the calibration")
        out = tmp / "cal"
        r = run_tracked(cmd("calibrate", str(spec), "--out", str(out), "--quiet"), timeout=s["timeout_s"],
                        cwd=REPO)
        if r["returncode"] != 0:
            return {"status": "failed", "reason": f"calibrate exited {r['returncode']}",
                    "stderr_tail": r["stderr"][-2000:]}
        manifest = json.loads((out / "manifest.json").read_text())
        history = pd.read_parquet(out / "history.parquet")
        lines = [f"reps = {s['reps']}", "seed = 1", "record = []", "",
                 "[base]", 'preset = "paper"', 'algorithm = "dmmd"', 'env = "easy"',
                 'termination = "consensus"']
        for _, row in history.iterrows():
            lines += ["", "[[points]]", f"obs_factor = {float(row['obs_factor'])!r}",
                      f"prior_b = {float(row['prior_b'])!r}"]
        sweep = tmp / "same_runs.toml"
        sweep.write_text("\n".join(lines) + "\n")
        cfg.log(f"  calibrate: a sweep of the same {len(history)} sets")
        rs = run_tracked(_sweep_cmd(str(sweep), "--out", str(tmp / "sweep"), "--quiet"),
                         timeout=s["timeout_s"], cwd=REPO)
        if rs["returncode"] != 0:
            return {"status": "failed", "reason": f"sweep exited {rs['returncode']}",
                    "stderr_tail": rs["stderr"][-2000:]}
        timing = manifest["timing"]
        return {"status": "ok", "sets": int(len(history)), "reps": s["reps"],
                "runs": int(len(history)) * s["reps"], "population": s["population"],
                "generations": s["budget"] // round(s["population"] / s["acceptance"]),
                "calibrate_s": r["wall_s"], "sweep_s": rs["wall_s"], "ratio": r["wall_s"] / rs["wall_s"],
                "calibrate_inside_s": timing["wall_s"], "simulation_s": timing["simulation_s"],
                "method_overhead_s": timing["wall_s"] - timing["simulation_s"],
                "warmup_s": warm["wall_s"], "cpu_count": os.cpu_count()}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _sweep_cmd(*args: str) -> list[str]:
    return [sys.executable, "-c", "from gammaswarm.cli import main; main()", "sweep", *args]


def _write_toml(data: dict, path: Path) -> None:
    """Minimal TOML writer (tables, arrays and scalars) for the reduced quick sweep."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (list, tuple)):
            if v and all(isinstance(x, dict) for x in v):
                raise TypeError("array of tables")
            return "[" + ", ".join(val(x) for x in v) + "]"
        raise TypeError(type(v).__name__)

    lines: list[str] = []

    def table(d: dict, prefix: str):
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict)
                   and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
        if prefix and scalars:
            lines.append(f"[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{json.dumps(k)} = {val(v)}")
        for k, v in d.items():
            name = f"{prefix}.{json.dumps(k)}" if prefix else json.dumps(k)
            if isinstance(v, dict):
                table(v, name)
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                for item in v:
                    lines.append(f"[[{name}]]")
                    for kk, vv in item.items():
                        lines.append(f"{json.dumps(kk)} = {val(vv)}")
    table(data, "")
    path.write_text("\n".join(lines) + "\n")


def _shrink(obj, reps: int, ticks: int):
    """Copy of a sweep description with every reps/max_ticks setting made tiny."""
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if k in ("reps", "repetitions") and isinstance(v, int):
                out[k] = min(v, reps)
            elif k == "max_ticks" and isinstance(v, int):
                out[k] = min(v, ticks)
            elif k == "max_ticks" and isinstance(v, list):
                out[k] = sorted({min(x, ticks) for x in v})
            else:
                out[k] = _shrink(v, reps, ticks)
        return out
    if isinstance(obj, list):
        return [_shrink(x, reps, ticks) for x in obj]
    return obj


def measure_paper(cfg: Config) -> dict:
    """Wall time and peak memory of ``gammaswarm sweep sweeps/paper.toml`` (subprocess)."""
    import tomllib
    s = cfg.sizes["paper"]
    toml = REPO / "sweeps" / "paper.toml"
    if not toml.exists():
        return {"status": "skipped", "reason": f"{toml.relative_to(REPO)} does not exist yet"}
    probe = run_tracked(_sweep_cmd("--help"), timeout=120)
    if probe["returncode"] != 0:
        return {"status": "skipped", "reason": "`gammaswarm sweep` is not available "
                f"(exit {probe['returncode']}): {probe['stderr'].strip().splitlines()[-1:] or ''}"}
    tmp = Path(tempfile.mkdtemp(prefix="gs-bench-sweep-"))
    try:
        sweep_file = toml
        if cfg.quick:
            # a reduced copy: the quick mode checks that the sweep runs, not its timing
            data = _shrink(tomllib.loads(toml.read_text()), reps=2, ticks=10_000)
            sweep_file = tmp / "paper_quick.toml"
            _write_toml(data, sweep_file)
        with open(sweep_file, "rb") as f:
            desc = tomllib.load(f)
        runs = []
        for i in range(1 + s["repeats"]):           # the first is the warm-up
            out_dir = tmp / f"out{i}"
            label = "warm-up" if i == 0 else f"run {i}/{s['repeats']}"
            cfg.log(f"  paper grid: {label}")
            r = run_tracked(_sweep_cmd(str(sweep_file), "--out", str(out_dir), *PAPER_SWEEP_ARGS),
                            timeout=s["timeout_s"], cwd=REPO)
            if r["returncode"] != 0:
                return {"status": "failed", "reason": f"sweep exited {r['returncode']}",
                        "stderr_tail": r["stderr"][-2000:], "cmd": r["cmd"]}
            n_runs = _count_rows(out_dir / "runs")
            runs.append({"wall_s": r["wall_s"], "maxrss_bytes": r["maxrss_bytes"],
                         "peak_tree_rss_bytes": r["peak_tree_rss_bytes"], "rows": n_runs})
            shutil.rmtree(out_dir, ignore_errors=True)
            if i >= 1 and sum(x["wall_s"] for x in runs[1:]) > s["budget_s"]:
                break
        timed = runs[1:]
        return {"status": "ok", "file": str(toml.relative_to(REPO)), "reduced_for_quick": cfg.quick,
                "description": _describe_sweep(desc), "runs": runs,
                "median_s": statistics.median(x["wall_s"] for x in timed),
                "warmup_s": runs[0]["wall_s"],
                "peak_rss_bytes": max((x["maxrss_bytes"] or 0) for x in runs),
                "peak_tree_rss_bytes": max((x["peak_tree_rss_bytes"] or 0) for x in runs) or None,
                "rows": timed[-1]["rows"], "cpu_count": os.cpu_count(),
                "sweep_args": PAPER_SWEEP_ARGS}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _describe_sweep(desc: dict) -> str:
    keys = ", ".join(list(desc)[:8])
    return f"top-level keys: {keys}"


def _count_rows(dataset: Path) -> int | None:
    try:
        import pyarrow.parquet as pq
        files = sorted(dataset.rglob("*.parquet"))
        return sum(pq.ParquetFile(f).metadata.num_rows for f in files) if files else None
    except Exception:
        return None


def measure_baselines(cfg: Config) -> dict:
    """The two per-tick baselines on a slice of ticks, extrapolated linearly."""
    from gammaswarm.params import make_params
    from .baselines import run_numpy, run_python
    s = cfg.sizes["baselines"]
    H = s["horizon"]
    p = make_params(algorithm="dmmd", env="easy", termination="none", max_ticks=H, n_robots=s["robots"])
    out = {"horizon": H, "batch_reps": s["batch_reps"], "robots": s["robots"]}
    R = s["numpy_reps"]
    specs = (  # name, run(ticks, seed), reps, slice ticks
        ("numpy", lambda n, sd: run_numpy(p, reps=R, ticks=n, seed=sd), R, s["numpy_ticks"]),
        ("numpy_naive", lambda n, sd: run_numpy(p, reps=R, ticks=n, seed=sd, skip_idle=False), R,
         s["naive_ticks"]),
        ("python", lambda n, sd: run_python(p, ticks=n, seed=sd), 1, s["python_ticks"]))
    for name, run, reps, ticks in specs:
        cfg.log(f"  baseline {name}: {reps} reps x {s['robots']} robots, {ticks:.0e}-tick slice")
        warm_ticks = max(ticks // 10, 100)
        tc = time_call(lambda: run(ticks, 1), s["repeats"], warmup=lambda: run(warm_ticks, 2),
                       budget_s=30)
        st = tc["values"][-1]
        walls = [v.wall_s for v in tc["values"]]          # loop time only, as measured inside
        per_tick = statistics.median(walls) / st.ticks
        per_run = per_tick * H                             # one batch of `reps` reps for H ticks
        batch = per_run * (s["batch_reps"] / reps)         # python: reps run one after another
        if name != "python" and reps != s["batch_reps"]:
            batch = None                                   # a different batch shape is not scaled
        out[name] = {"reps": reps, "robots": s["robots"], "slice_ticks": st.ticks, "times_s": walls,
                     "median_s": statistics.median(walls), "s_per_tick": per_tick,
                     "extrapolated_s_per_horizon": per_run, "extrapolated_batch_s": batch,
                     "state_changes": st.state_changes,
                     "ns_per_change": 1e9 * statistics.median(walls) / max(st.state_changes, 1),
                     "transitions": st.transitions, "events_observed": st.events_observed,
                     "visits": st.visits.tolist()}
    return out


# ----------------------------------------------------------------------------------------
# subprocesses with peak memory
# ----------------------------------------------------------------------------------------

#: The light process that starts a measured command and waits for it (``python -S``, ~10
#: MiB). Linux's ``ru_maxrss`` of a child counts the memory image it had before ``exec``,
#: that is this process's own at the fork: started from the suite, once it has run
#: engine measurements itself (~300 MiB), every child's peak read as at least the suite's.
#: It writes the command's wall time (spawn to reaped) and ``ru_maxrss`` to ``argv[1]``.
_LAUNCH = ("import os, sys, time\n"
           "t0 = time.perf_counter()\n"
           "pid = os.posix_spawnp(sys.argv[2], sys.argv[2:], os.environ)\n"
           "_, status, ru = os.wait4(pid, 0)\n"
           "wall = time.perf_counter() - t0\n"
           "open(sys.argv[1], 'w').write(f'{wall} {ru.ru_maxrss}')\n"
           "sys.exit(os.waitstatus_to_exitcode(status))\n")


def run_tracked(cmd: list[str], env: dict | None = None, timeout: float | None = None,
                cwd: Path | None = None) -> dict:
    """Run ``cmd`` (through ``_LAUNCH``); return its wall time, exit code, output, its
    ``ru_maxrss`` (the largest single process among it and its waited-for children) and,
    with psutil, the peak summed RSS of its whole process tree (sampled every 20 ms)."""
    try:
        import psutil
    except ImportError:
        psutil = None
    with tempfile.TemporaryFile() as fo, tempfile.TemporaryFile() as fe, \
            tempfile.TemporaryDirectory() as tmp:
        figures = Path(tmp) / "figures"
        t0 = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-S", "-c", _LAUNCH, str(figures), *cmd], stdout=fo,
                                stderr=fe, env=env, cwd=cwd or REPO, start_new_session=True)
        peak = [0]
        stop = threading.Event()

        def sample():
            try:
                root = psutil.Process(proc.pid)
            except Exception:
                return
            while not stop.is_set():
                try:
                    procs = root.children(recursive=True)  # the command and its children
                    total = 0
                    for q in procs:
                        try:
                            total += q.memory_info().rss
                        except Exception:
                            pass
                    peak[0] = max(peak[0], total)
                except Exception:
                    pass
                stop.wait(0.02)

        th = threading.Thread(target=sample, daemon=True) if psutil else None
        if th:
            th.start()
        timed_out = False
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)  # the launcher and the command
            proc.wait()
            timed_out = True
        wall = time.perf_counter() - t0
        stop.set()
        if th:
            th.join()
        fo.seek(0)
        fe.seek(0)
        out, err = fo.read().decode(errors="replace"), fe.read().decode(errors="replace")
        maxrss = None
        if figures.exists():
            wall_text, rss_text = figures.read_text().split()
            wall, maxrss = float(wall_text), int(rss_text) * 1024
    return {"cmd": " ".join(cmd[:1] + ["..."] + cmd[3:]) if cmd[1:2] == ["-c"] else " ".join(cmd),
            "returncode": -9 if timed_out else proc.returncode, "wall_s": wall, "stdout": out,
            "stderr": err + ("\n[timed out]" if timed_out else ""),
            "maxrss_bytes": maxrss, "peak_tree_rss_bytes": peak[0] or None}


# ----------------------------------------------------------------------------------------
# machine and driver
# ----------------------------------------------------------------------------------------

def machine_info() -> dict:
    info = {"platform": platform.platform(), "python": platform.python_version(),
            "cpu_count": os.cpu_count(), "cpu_model": platform.processor() or platform.machine()}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu_model"] = line.split(":", 1)[1].strip()
                break
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                info["mem_total_gib"] = round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    try:
        info["loadavg_start"] = list(os.getloadavg())
    except OSError:
        pass
    versions = {}
    for mod in ("numpy", "numba", "scipy", "pandas"):
        try:
            versions[mod] = __import__(mod).__version__
        except Exception:
            versions[mod] = None
    info["versions"] = versions
    try:
        import numba
        info["numba_threads"] = numba.config.NUMBA_NUM_THREADS
    except Exception:
        pass
    try:
        info["git_commit"] = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO,
                                            capture_output=True, text=True).stdout.strip() or None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO,
                               capture_output=True, text=True).stdout.strip()
        info["git_dirty"] = bool(dirty)
    except OSError:
        info["git_commit"] = None
    return info


def run_suite(cfg: Config, previous: dict | None = None, extra: dict | None = None) -> dict:
    """Run the selected measurements; results of others are kept from ``previous``
    (same mode only), so ``--only`` refreshes part of RESULTS.md."""
    results = {"mode": cfg.mode, "measurements": {}}
    if previous and previous.get("mode") == cfg.mode:
        results["measurements"].update(previous.get("measurements", {}))
    results["machine"] = machine_info()
    results["started"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    ok, why = engine_status()
    results["engine"] = {"available": ok, "status": why}
    from .revisions import measure_revisions

    funcs = {"batch": measure_batch, "quantile": measure_quantile, "paper": measure_paper,
             "scaling": measure_scaling, "compile": measure_compile, "baselines": measure_baselines,
             "revisions": lambda c: measure_revisions(c, REPO), "calibrate": measure_calibrate} | (extra or {})
    needs_engine = {"batch", "quantile", "scaling"}
    t_all = time.perf_counter()
    for name in MEASUREMENTS:
        if name not in cfg.only:
            continue
        cfg.log(f"[{name}]")
        t0 = time.perf_counter()
        if name in needs_engine and not ok:
            m = {"status": "skipped", "reason": why}
        else:
            try:
                m = funcs[name](cfg)
                m.setdefault("status", "ok")
            except Exception as e:
                import traceback
                m = {"status": "failed", "reason": f"{type(e).__name__}: {e}",
                     "traceback": traceback.format_exc()[-3000:]}
        m["elapsed_s"] = time.perf_counter() - t0
        m["measured"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
        results["measurements"][name] = m
        cfg.log(f"[{name}] {m['status']} in {m['elapsed_s']:.1f} s"
                + (f": {m.get('reason')}" if m["status"] != "ok" else ""))
    results["elapsed_s"] = time.perf_counter() - t_all
    try:
        results["machine"]["loadavg_end"] = list(os.getloadavg())
    except OSError:
        pass
    return results
