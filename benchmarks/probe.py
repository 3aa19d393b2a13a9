"""One process of the throughput measurements (``benchmarks/throughput.py``), run as

    python -m benchmarks.probe direct FILE          # the runs as simulate calls, one process
    python -m benchmarks.probe sweep FILE OUT       # the same runs through run_sweep

FILE is a sweep file or a sensitivity file. ``direct`` imports gammaswarm and calls
``gammaswarm.simulate`` once per task of the sweep (the same design points and blocks
of repetitions, in order), as a user would in one Python process; ``sweep`` runs the
sweep into OUT with the default backend. Each prints one JSON line: ``calls_s``, the wall
time of its runs (after imports and reading FILE; the process's own wall time, start-up
and exit included, is the measuring side's), the engine's part (``Result.meta['wall_s']``,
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


def _instrumented_sweep(spec, out) -> dict:
    """``run_sweep(spec, out)``, timing the machinery around the engine by CPU time of
    the threads that do it (``time.thread_time``: a thread waiting for the GIL or for the
    engine's own threads, on which the compiled loop runs, counts nothing): each task's
    thread in ``run_task`` less its part in ``api.run_records`` (the engine's: seeding,
    set-up, the records), and the sweep thread publishing and writing tasks
    (``SweepDir.task_done``, ``flush``, ``close``). Their sum over the tasks is the gross
    fixed cost of the tasks beyond the engine."""
    import threading

    import gammaswarm.api as api
    from gammaswarm.sweep import dataset, execute, run_sweep

    lock = threading.Lock()
    acc = {"task_cpu_s": 0.0, "records_cpu_s": 0.0, "engine_s": 0.0, "sweep_thread_cpu_s": 0.0}
    records, run_task = api.run_records, execute.run_task

    def timed_records(*args, **kwargs):  # the engine's part, its set-up in this thread too
        blocks = records(*args, **kwargs)
        while True:
            t0 = time.thread_time()
            block = next(blocks, None)
            with lock:
                acc["records_cpu_s"] += time.thread_time() - t0
                if block is not None:
                    acc["engine_s"] += block[2]["wall_s"]
            if block is None:
                return
            yield block

    def timed_task(inp):
        t0 = time.thread_time()
        try:
            return run_task(inp)
        finally:
            with lock:
                acc["task_cpu_s"] += time.thread_time() - t0

    depth = [0]  # the sweep thread's calls nest (task_done flushes): time the outer one

    def timed(method):
        def wrapper(self, *args, **kwargs):
            depth[0] += 1
            t0 = time.thread_time()
            try:
                return method(self, *args, **kwargs)
            finally:
                depth[0] -= 1
                if not depth[0]:
                    acc["sweep_thread_cpu_s"] += time.thread_time() - t0
        return wrapper

    api.run_records, execute.run_task = timed_records, timed_task
    for name in ("task_done", "flush", "close"):
        setattr(dataset.SweepDir, name, timed(getattr(dataset.SweepDir, name)))
    run_sweep(spec, out)
    return acc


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
        gross = _instrumented_sweep(spec, argv[2])
    else:
        raise SystemExit(f"unknown mode {mode!r}")
    wall = time.perf_counter() - t0
    print(json.dumps({"mode": mode, "calls_s": wall, "engine_s": engine if mode == "direct" else None,
                      "tasks": len(tasks), "runs": spec.n_runs, "points": len(spec.points)}
                     | (gross if mode == "sweep" else {})))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
