"""The machinery around the engine (issue 24): each figure a ratio of two commands run
alternately (A B A B ...) on the same machine, so that a change in its load hits both.

- ``paper``: ``gammaswarm sweep sweeps/paper.toml --out DIR`` (default workers, warm cache)
  against one Python process that imports gammaswarm and makes the same 16 ``simulate``
  calls (``benchmarks/probe.py direct``), each whole process from start to exit (issue 24's
  target); beside it, the command against those calls alone (``calls_ratio_median``); and
  the sweep's peak memory (largest process).
- ``small``: a sweep of 256 design points of one repetition of 10^4 ticks (a grid over
  ``prior_b``) against the same 256 ``simulate`` calls in one process (whole processes,
  and against the calls alone).
- ``sensitivity``: a reduced-N copy of ``sweeps/sensitivity_dmmd.toml`` (the same ranges
  and repetitions, fewer Saltelli base samples) through ``run_sweep`` against its runs as
  ``simulate`` calls in one process: the sweep's wall time over the engine's
  (``Result.meta['wall_s']`` summed), and the fixed cost per task beyond the engine.
- ``startup``: ``gammaswarm --version`` and ``gammaswarm --help`` against
  ``python -c "import numpy"``.
"""

from __future__ import annotations

import json
import shutil
import statistics
import sys
import tempfile
import tomllib
from pathlib import Path

from .suite import REPO, Config, _shrink, _write_toml, run_tracked

GAMMASWARM = [sys.executable, "-c", "from gammaswarm.cli import main; main()"]
PROBE = [sys.executable, "-m", "benchmarks.probe"]

SIZES = {
    "full": {"rounds": 3, "warmup": 1, "small_points": 256, "small_ticks": 10**4, "sensitivity_n": 4,
             "sensitivity_max_ticks": None, "startup_rounds": 7, "timeout_s": 900},
    "quick": {"rounds": 1, "warmup": 0, "small_points": 8, "small_ticks": 10**3, "sensitivity_n": 2,
              "sensitivity_max_ticks": 10**4, "startup_rounds": 1, "timeout_s": 300},
}

#: limits of issue 24
LIMITS = {"paper_ratio": 1.15, "small_ratio": 1.5, "sensitivity_ratio": 1.3,
          "sensitivity_fixed_ms": 5.0, "startup_ratio": 2.5, "paper_peak_mib": 305.0}


def _pairs(a: list[str], b: list[str], rounds: int, timeout: float, fresh: Path | None = None,
           a_json: bool = False, b_json: bool = False, warmup: int = 1) -> list[dict]:
    """``rounds`` pairs (after ``warmup`` pairs): A's and B's records. ``fresh``: a
    directory deleted before each run (their output); ``*_json``: parse the last line."""
    out = []
    for i in range(rounds + warmup):
        pair = {}
        for name, cmd, parse in (("a", a, a_json), ("b", b, b_json)):
            if fresh is not None:
                shutil.rmtree(fresh, ignore_errors=True)
            r = run_tracked(cmd, timeout=timeout, cwd=REPO)
            if r["returncode"] != 0:
                raise RuntimeError(f"{r['cmd']} exited {r['returncode']}: {r['stderr'][-1500:]}")
            rec = {"wall_s": r["wall_s"], "maxrss_bytes": r["maxrss_bytes"]}
            if parse:  # the probe's own figures (its calls_s: the runs alone, in the process)
                rec = json.loads(r["stdout"].strip().splitlines()[-1]) | rec
            pair[name] = rec
        if i >= warmup:  # the first pairs warm the caches
            out.append(pair)
    return out


def _ratio(pairs: list[dict], key_a: str = "wall_s", key_b: str = "wall_s") -> dict:
    ratios = [p["a"][key_a] / p["b"][key_b] for p in pairs]
    return {"ratio_median": statistics.median(ratios), "ratios": ratios,
            "a_median_s": statistics.median(p["a"][key_a] for p in pairs),
            "b_median_s": statistics.median(p["b"][key_b] for p in pairs)}


def _against_calls(pairs: list[dict]) -> dict:
    """The stricter figure beside a whole-process ratio: the command against the simulate
    calls alone (the direct process's imports, reading the file, start-up and exit left
    out, which the command pays in full)."""
    ratios = [p["a"]["wall_s"] / p["b"]["calls_s"] for p in pairs]
    return {"calls_ratio_median": statistics.median(ratios), "calls_ratios": ratios,
            "b_calls_median_s": statistics.median(p["b"]["calls_s"] for p in pairs)}


def _small_spec(path: Path, points: int, ticks: int) -> None:
    step = 39_000 / max(points - 1, 1)
    values = ", ".join(repr(round(1000.0 + i * step, 6)) for i in range(points))
    path.write_text(f'description = "issue 24: {points} design points of one repetition"\n'
                    f"reps = 1\nseed = 1\nmax_ticks = {ticks}\n\n[base]\npreset = \"paper\"\n"
                    f"n_robots = 50\n\n[grid]\nprior_b = [{values}]\n", encoding="utf-8")


def _sensitivity_spec(path: Path, n: int, max_ticks: int | None) -> None:
    data = tomllib.loads((REPO / "sweeps" / "sensitivity_dmmd.toml").read_text(encoding="utf-8"))
    data["n"] = n
    data["description"] = f"issue 24: sweeps/sensitivity_dmmd.toml with n = {n}"
    if max_ticks is not None:
        data = _shrink(data, reps=data["reps"], ticks=max_ticks)
    _write_toml(data, path)


def measure_throughput(cfg: Config) -> dict:
    s = SIZES[cfg.mode]
    tmp = Path(tempfile.mkdtemp(prefix="gs-bench-throughput-"))
    out = tmp / "out"
    result: dict = {"rounds": s["rounds"], "limits": LIMITS}
    try:
        # paper grid: the command against one process of simulate calls
        paper = REPO / "sweeps" / "paper.toml"
        if cfg.quick:
            paper = tmp / "paper_quick.toml"
            _write_toml(_shrink(tomllib.loads((REPO / "sweeps" / "paper.toml").read_text()), 2, 10_000), paper)
        cfg.log("  throughput: paper grid, sweep against simulate calls")
        pairs = _pairs([*GAMMASWARM, "sweep", str(paper), "--out", str(out), "--quiet"],
                       [*PROBE, "direct", str(paper)], s["rounds"], s["timeout_s"], fresh=out, b_json=True,
                       warmup=s["warmup"])
        peak = max(p["a"]["maxrss_bytes"] or 0 for p in pairs)
        result["paper"] = _ratio(pairs) | _against_calls(pairs) | {
            "peak_rss_bytes": peak, "peak_mib": peak / 2**20,
            "direct_peak_rss_bytes": max(p["b"]["maxrss_bytes"] or 0 for p in pairs),
            "engine_s": statistics.median(p["b"]["engine_s"] for p in pairs),
            "file": str(paper.relative_to(REPO)) if paper.is_relative_to(REPO) else "sweeps/paper.toml (reduced)"}

        # many small tasks
        small = tmp / "small.toml"
        _small_spec(small, s["small_points"], s["small_ticks"])
        cfg.log(f"  throughput: {s['small_points']} one-repetition points, sweep against simulate calls")
        pairs = _pairs([*GAMMASWARM, "sweep", str(small), "--out", str(out), "--quiet"],
                       [*PROBE, "direct", str(small)], s["rounds"], s["timeout_s"], fresh=out, b_json=True,
                       warmup=s["warmup"])
        result["small"] = _ratio(pairs) | _against_calls(pairs) | {"points": s["small_points"], "ticks": s["small_ticks"],
                                           "engine_s": statistics.median(p["b"]["engine_s"] for p in pairs)}

        # a sensitivity study's sweep, inside the processes (imports and design excluded)
        sens = tmp / "sensitivity.toml"
        _sensitivity_spec(sens, s["sensitivity_n"], s["sensitivity_max_ticks"])
        cfg.log(f"  throughput: sensitivity design (n = {s['sensitivity_n']}), run_sweep against simulate calls")
        pairs = _pairs([*PROBE, "sweep", str(sens), str(out)], [*PROBE, "direct", str(sens)],
                       s["rounds"], s["timeout_s"], fresh=out, a_json=True, b_json=True, warmup=s["warmup"])
        ratios = [p["a"]["calls_s"] / p["b"]["engine_s"] for p in pairs]
        fixed = [(p["a"]["calls_s"] - p["b"]["engine_s"]) / p["a"]["tasks"] for p in pairs]
        # gross: the CPU time of each task's thread beyond the engine's records (which run on
        # threads of their own) and of the sweep thread publishing and writing tasks
        # (benchmarks/probe.py), per task
        gross = [(p["a"]["task_cpu_s"] - p["a"]["records_cpu_s"] + p["a"]["sweep_thread_cpu_s"])
                 / p["a"]["tasks"] for p in pairs]
        result["sensitivity"] = {
            "n": s["sensitivity_n"], "tasks": pairs[0]["a"]["tasks"], "runs": pairs[0]["a"]["runs"],
            "ratio_median": statistics.median(ratios), "ratios": ratios,
            "fixed_ms_median": statistics.median(fixed) * 1e3, "fixed_ms": [f * 1e3 for f in fixed],
            "gross_ms_median": statistics.median(gross) * 1e3, "gross_ms": [g * 1e3 for g in gross],
            "sweep_engine_median_s": statistics.median(p["a"]["engine_s"] for p in pairs),
            "sweep_median_s": statistics.median(p["a"]["calls_s"] for p in pairs),
            "engine_median_s": statistics.median(p["b"]["engine_s"] for p in pairs),
            "direct_median_s": statistics.median(p["b"]["calls_s"] for p in pairs),
            "max_ticks": s["sensitivity_max_ticks"]}

        # start-up
        cfg.log("  throughput: start-up against `python -c 'import numpy'`")
        numpy = [sys.executable, "-c", "import numpy"]
        result["startup"] = {}
        for flag in ("--version", "--help"):
            pairs = _pairs([*GAMMASWARM, flag], numpy, s["startup_rounds"], 120, warmup=s["warmup"])
            result["startup"][flag] = _ratio(pairs)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return result
