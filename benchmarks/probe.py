"""One process of the throughput measurements (``benchmarks/throughput.py``), run as

    python -m benchmarks.probe direct FILE          # the runs as simulate calls, one process
    python -m benchmarks.probe sweep FILE OUT       # the same runs through run_sweep

FILE is a sweep file or a sensitivity file. ``direct`` imports gammaswarm and calls
``gammaswarm.simulate`` once per task of the sweep (the same design points and blocks
of repetitions, in order), as a user would in one Python process; ``sweep`` runs the
sweep into OUT with the default backend. Each prints one JSON line: the wall time of its
runs (after imports and reading FILE), the engine's part (``Result.meta['wall_s']``,
summed; direct only) and the number of tasks and runs.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path


def _spec(path: Path):
    import tomllib

    text = tomllib.loads(path.read_text(encoding="utf-8"))
    if "method" in text:  # a sensitivity file: its design as a sweep
        from gammaswarm.sensitivity import load_sensitivity

        return load_sensitivity(path).sweep
    from gammaswarm.sweep import load_spec

    return load_spec(path)


def main(argv: list[str]) -> int:
    mode, path = argv[0], Path(argv[1])
    import gammaswarm as gs
    from gammaswarm.sweep.dataset import plan_tasks

    spec = _spec(path)
    tasks = plan_tasks(spec)
    record = {name: name in spec.record for name in ("samples", "robots", "events", "trace")}
    t0 = time.perf_counter()
    engine = 0.0
    if mode == "direct":
        for task in tasks:
            res = gs.simulate(spec.points[task.point].params, reps=task.reps, seed=spec.seed,
                              point=task.point, first_rep=task.first_rep, engine=spec.engine, **record)
            engine += res.meta["wall_s"]
    elif mode == "sweep":
        from gammaswarm.sweep import run_sweep

        run_sweep(spec, argv[2])
    else:
        raise SystemExit(f"unknown mode {mode!r}")
    wall = time.perf_counter() - t0
    print(json.dumps({"mode": mode, "wall_s": wall, "engine_s": engine if mode == "direct" else None,
                      "tasks": len(tasks), "runs": spec.n_runs, "points": len(spec.points)}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
