"""Before/after: the engine of this tree against the engine of a base revision, in one run.

An engine change is judged by its cost per state change against the engine it replaces,
measured on the same machine at the same time: the base revision is extracted with
``git archive`` into a temporary directory, and processes of the two trees alternate
(base, this tree, base, this tree, ...) so that load from other work on a shared machine
hits both alike. Each process has its own ``NUMBA_CACHE_DIR``; the first process of a
tree compiles, so its first call also gives that tree's cold compile time.

Cases are ``(name, overrides)`` for ``gammaswarm.simulate``; the paper's four algorithms
with every extension switched off run on both trees, the extension cases on this tree
only (the base does not know their parameters). Per case a process reports the median
engine time per state change (``meta["wall_s"] / meta["state_changes"]``) of a few
repeats after a warm-up call.

Every process runs its batches on one thread (``sweep.execute.ONE_THREAD``, as a sweep's
workers do). On the shared two-core machine a two-thread process is fast or slow as a
whole, by up to 1.4x (14.3-21.5 ns per state change for one tree in nine processes, each
stable within itself: the two threads' cores contend or not), which three rounds cannot
average away; one-thread processes of one tree agree within 2-4% (e.g. dmmd 25.6-26.5 ns
in six). Cost per state change is a property of the engine's code, so this is what an
engine change is measured by.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

#: the commit before the hazard-world layer (issue 8): the engine that the extensions
#: since then are measured against
BASE_REVISION = "7e520fd"

_PAPER = {"env": "easy", "termination": "none"}
#: run on both trees: the paper's algorithms, every new switch at its default
PAPER_CASES = [(alg, _PAPER | {"algorithm": alg})
               for alg in ("baseline", "dmmd", "dmmd_sharing", "dmmd_high_prior")]
#: run on this tree only: one case per extension, beside its switched-off twin "dmmd"
EXTENSION_CASES = [
    ("dmmd weibull 2", _PAPER | {"algorithm": "dmmd", "hazard": "weibull", "weibull_shape": 2.0}),
    ("dmmd weibull 0.5", _PAPER | {"algorithm": "dmmd", "hazard": "weibull", "weibull_shape": 0.5}),
    ("dmmd rate changes", _PAPER | {"algorithm": "dmmd",
                                    "rate_changes": [[2_000_000, 1e-4, 5e-5], [6_000_000, 5e-5, 1e-4]]}),
    ("dmmd noisy sensing", _PAPER | {"algorithm": "dmmd", "detect_prob": 0.8, "false_alarm_rate": 1e-5}),
    ("dmmd forget", _PAPER | {"algorithm": "dmmd", "forget": 0.01}),
    # exploration and feedback (issue 22: at most 1.5x dmmd each)
    ("dmmd explore 2", _PAPER | {"algorithm": "dmmd", "explore_visits": 2}),
    ("dmmd feedback_prob 0.5", _PAPER | {"algorithm": "dmmd", "feedback_prob": 0.5}),
    ("dmmd feedback_delay 1e5", _PAPER | {"algorithm": "dmmd", "feedback_delay": 100_000}),
    # multi-cue areas (issue 23: within 2x of dmmd): two cues of weights 1 and 2, the easy
    # environment's weighted hazards (benchmarks/cues_speed.py)
    ("dmmd two cues", {"termination": "none", "algorithm": "dmmd", "cue_weights": [1, 2],
                       "cue_rates": [[2.5e-5, 1.25e-5], [5e-5, 2.5e-5]]}),
    # paths (issue 23: a 4-path diamond within 2x of 4 areas of the paths' total rates;
    # benchmarks/paths_speed.py)
    ("dmmd 4 areas", {"algorithm": "dmmd", "termination": "none",
                      "rates": [1 / 40000 + 1 / 40000, 1 / 40000 + 1 / 20000, 1 / 20000 + 1 / 40000,
                                1 / 20000 + 1 / 20000]}),
    ("dmmd paths diamond", {"algorithm": "dmmd", "termination": "none",
                            "rates": [1 / 40000, 1 / 20000, 1 / 40000, 1 / 20000],
                            "paths": [[0, 2], [0, 3], [1, 2], [1, 3]]}),
]

_SCRIPT = textwrap.dedent("""
    import json, statistics, sys, time
    spec = json.loads(sys.argv[1])
    t0 = time.perf_counter()
    from gammaswarm import simulate
    out = {"import_s": time.perf_counter() - t0, "cases": {}}
    first = True
    for name, over in spec["cases"]:
        s = time.perf_counter()
        simulate(over | {"max_ticks": spec["warm_ticks"]}, reps=2, seed=2)   # compile / warm up
        if first:
            out["first_call_s"] = time.perf_counter() - s
            first = False
        ns = []
        for _ in range(spec["repeats"]):
            res = simulate(over | {"max_ticks": spec["ticks"]}, reps=spec["reps"], seed=1)
            ns.append(1e9 * res.meta["wall_s"] / max(res.meta["state_changes"], 1))
        out["cases"][name] = {"ns_per_change": statistics.median(ns), "all_ns": ns,
                              "state_changes": res.meta["state_changes"]}
    print(json.dumps(out))
""")


def extract_revision(repo: Path, rev: str, dest: Path) -> None:
    """The tree of ``rev`` (its gammaswarm package) into ``dest``, via git archive."""
    dest.mkdir(parents=True, exist_ok=True)
    arch = subprocess.run(["git", "-C", str(repo), "archive", "--format=tar", rev, "gammaswarm"],
                          capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=arch.stdout, check=True)


def _run_tree(tree: Path, cache: Path | None, cases: list, sizes: dict, timeout: float) -> dict:
    from gammaswarm.sweep.execute import ONE_THREAD  # a sweep worker's environment too

    env = dict(os.environ, PYTHONPATH=str(tree), **ONE_THREAD)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    spec = {"cases": cases, "reps": sizes["reps"], "ticks": sizes["ticks"], "repeats": sizes["repeats"],
            "warm_ticks": 10_000}
    r = subprocess.run([sys.executable, "-c", _SCRIPT, json.dumps(spec)], env=env, cwd=tree,
                       capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(f"{tree.name} process exited {r.returncode}: {r.stderr[-1500:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def measure_revisions(cfg, repo: Path) -> dict:
    """Alternating processes of the base revision and of this tree; ratios of medians."""
    import statistics

    s = cfg.sizes["revisions"]
    base_rev = os.environ.get("GAMMASWARM_BENCH_BASE", BASE_REVISION)
    work = Path(tempfile.mkdtemp(prefix="gs-bench-rev-"))
    try:
        trees = {"head": repo}
        if s["with_base"]:
            try:
                extract_revision(repo, base_rev, work / "base")
            except (subprocess.CalledProcessError, FileNotFoundError) as e:
                return {"status": "skipped", "reason": f"cannot extract {base_rev} with git archive ({e})"}
            trees = {"base": work / "base", "head": repo}
        cases = {"base": PAPER_CASES, "head": PAPER_CASES + EXTENSION_CASES}
        runs = {name: [] for name in trees}
        for rnd in range(s["rounds"]):
            for name, tree in trees.items():
                cfg.log(f"  revisions: round {rnd + 1}/{s['rounds']}, {name}"
                        + (f" ({base_rev})" if name == "base" else ""))
                cache = work / f"cache-{name}" if s["with_base"] else None   # quick: the default cache
                runs[name].append(_run_tree(tree, cache, cases[name], s, s["timeout_s"]))
        med = {name: {c: statistics.median(r["cases"][c]["ns_per_change"] for r in rr) for c, _ in cases[name]}
               for name, rr in runs.items()}
        out = {"status": "ok", "base_revision": base_rev if "base" in trees else None,
               "reps": s["reps"], "ticks": s["ticks"], "rounds": s["rounds"], "threads": 1,
               "ns_per_change": med,
               "cold_first_call_s": {name: rr[0]["first_call_s"] for name, rr in runs.items()},
               "warm_first_call_s": {name: statistics.median(r["first_call_s"] for r in rr[1:])
                                     if len(rr) > 1 else None for name, rr in runs.items()},
               "runs": runs}
        if "base" in trees:
            out["ratio_vs_base"] = {c: med["head"][c] / med["base"][c] for c, _ in PAPER_CASES}
        out["ratio_vs_dmmd"] = {c: med["head"][c] / med["head"]["dmmd"] for c, _ in EXTENSION_CASES}
        return out
    finally:
        shutil.rmtree(work, ignore_errors=True)
