"""The cost of a sensitivity study on this machine, on local processes and on a Dask
LocalCluster (docs/extensions.md, "Cost of a sensitivity study").

    python sweeps/sensitivity_cost.py [--rounds R] [--workers W] [--file sweeps/sensitivity_cost.toml]

Runs ``gammaswarm sensitivity FILE --out TMP --quiet`` R times with each backend,
alternating (processes, dask, processes, dask, ...) so that a change in the machine's
load hits both alike, each into a fresh directory; prints a Markdown table of wall
time, CPU time of the command and its children, runs per second and the load average,
the 10^5-run wall time extrapolated from the median, and whether every backend gave the
same runs and indices (it must).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent


def run_once(gs: list[str], spec: Path, extra: list[str]) -> dict:
    out = Path(tempfile.mkdtemp(prefix="gs-sens-cost-")) / "study"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run([*gs, "sensitivity", str(spec), "--out", str(out), "--quiet", *extra],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"failed ({' '.join(extra)}):\n{proc.stderr[-3000:]}")
    runs = pd.read_parquet(out / "runs").sort_values("run_id").reset_index(drop=True)
    indices = pd.read_parquet(out / "sensitivity" / "indices.parquet")
    shutil.rmtree(out.parent, ignore_errors=True)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "runs": len(runs), "load": (load0 + os.getloadavg()[0]) / 2,
            "table": runs, "indices": indices}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--file", type=Path, default=ROOT / "sweeps" / "sensitivity_cost.toml")
    args = ap.parse_args()
    gs = [sys.executable, "-c", "from gammaswarm.cli import main; main()"]
    backends = {"local processes (--workers {w})": ["--workers", str(args.workers)],
                "Dask LocalCluster (--scheduler local --workers {w})":
                    ["--scheduler", "local", "--workers", str(args.workers)]}
    results: dict[str, list[dict]] = {name: [] for name in backends}
    for r in range(args.rounds):
        for name, extra in backends.items():
            print(f"round {r + 1}/{args.rounds}: {name.format(w=args.workers)}", file=sys.stderr, flush=True)
            results[name].append(run_once(gs, args.file, extra))
    first = next(iter(results.values()))[0]
    same_runs = all(x["table"].equals(first["table"]) for v in results.values() for x in v)
    same_idx = all(x["indices"].equals(first["indices"]) for v in results.values() for x in v)
    n = first["runs"]
    print(f"`{args.file.relative_to(ROOT) if args.file.is_relative_to(ROOT) else args.file}`: {n} runs; "
          f"{args.rounds} rounds, alternating\n")
    print("| backend | wall (each round) | median wall | CPU (median) | runs / s | load avg | 10^5 runs (extrapolated) |")
    print("|---|---|---|---|---|---|---|")
    for name, rs in results.items():
        walls = [x["wall_s"] for x in rs]
        med = statistics.median(walls)
        cpu = statistics.median(x["cpu_s"] for x in rs)
        load = statistics.mean(x["load"] for x in rs)
        print(f"| {name.format(w=args.workers)} | {', '.join(f'{w:.0f} s' for w in walls)} | {med:.0f} s | "
              f"{cpu:.0f} s | {n / med:.1f} | {load:.1f} | {med * 1e5 / n / 60:.0f} min |")
    print(f"\nSame runs table from every backend and round: {same_runs}; same indices: {same_idx}.")


if __name__ == "__main__":
    main()
