"""Running a sweep: tasks, where they run, and the loop that writes their results.

A task is one design point and a block of repetitions. It runs anywhere (a thread of
this process, a local worker process, a Dask worker) and calls :func:`gammaswarm.simulate`
with the sweep seed and the point index, so its rows do not depend on where or when it
ran. Its tables, in the sweep's schema, are written as soon as it finishes: by the thread
or worker itself on this machine, by this process for Dask tasks (a cluster needs no
shared filesystem). A bounded number of tasks is in flight, so memory stays flat whatever
the sweep's size.

Local tasks run on threads of this process by default (:class:`ThreadBackend`): the
engine releases the GIL, so two tasks on two threads use two cores, while the Python
part of one task (its tables, their schema, the Parquet write) overlaps the other's
engine; the packages are imported and the compiled loops loaded once, and the
credible-interval tables of a ``ci_level`` are computed once for the sweep. With
``processes=True`` (``--processes``) they run in worker processes instead.

Threads and workers write their own files, under temporary names, and hand back only
those names. The sweep process renames the files into place, so only a live sweep adds
a task. Worker processes send nothing but those names through the pool's pipe (a write
that small is atomic, so a worker killed at any moment never leaves half a message there,
on which ``ProcessPoolExecutor`` would wait forever), and exit by themselves within a
second of the sweep process's death, however it died (``kill -9`` included): they watch
a pipe whose write end only the sweep process holds
(``multiprocessing.parent_process().sentinel``) and the parent's pid.

As a library: :func:`run_tasks` runs any list of :class:`TaskInput` on the same backends
and yields each :class:`TaskOutput` (tables in memory, or files staged in a directory);
:func:`run_sweep` runs a whole :class:`~gammaswarm.sweep.spec.SweepSpec` into its
directory, resumably.
"""

from __future__ import annotations

import os
import queue
import shutil
import signal
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

from ..params import ConfigError, Params
from ..system import usable_cores
from . import dataset
from .dataset import SweepDir, Task, count_tasks, design_columns, iter_tasks, stage_task_files
from .spec import SweepSpec

__all__ = ["TaskInput", "TaskOutput", "run_task", "run_tasks", "run_sweep", "task_inputs", "Reporter",
           "SweepAborted", "default_workers"]

DASK_RETRIES = 3
STOP_SIGNALS = {getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)}


class SweepAborted(RuntimeError):
    """The sweep stopped before the end (a worker died); what was written is kept."""


@dataclass(frozen=True)
class TaskInput:
    task: Task
    params: Params
    seed: int
    engine: str
    record: tuple
    max_areas: int
    extra: dict          # constant columns for the non-runs tables
    out: str | None      # the worker stages the task's files there; None: send them back
    spec_hash: str = ""  # written into every file's footer
    hand_back: int = 0   # tables of at most this many bytes are returned, not staged in out


@dataclass
class TaskOutput:
    task: Task
    tables: dict | None   # table name -> pyarrow.Table in the sweep's schema; None: staged
    wall_s: float
    staged: dict | None = None  # table name -> temporary file name, for the sweep to publish


def run_task(inp: TaskInput) -> TaskOutput:
    """Run one task; write its files to ``inp.out`` or return its tables. The tables are
    built as Arrow straight from the engine's records (``records.task_tables``: the
    sweep's schema, no pandas), the same rows ``gammaswarm.simulate`` gives."""
    import pyarrow as pa

    from ..api import run_records
    from .records import task_tables

    t0 = time.perf_counter()
    t = inp.task
    parts = []
    for first, recs, _ in run_records(inp.params, reps=t.reps, seed=inp.seed, point=t.point,
                                      first_rep=t.first_rep, samples="samples" in inp.record,
                                      robots="robots" in inp.record, events="events" in inp.record,
                                      trace="trace" in inp.record, engine=inp.engine):
        parts.append(task_tables(inp.params, recs, point=t.point, seed=inp.seed, first_rep=first,
                                 record=inp.record, max_areas=inp.max_areas, extra=inp.extra))
        del recs  # the records: only the Arrow tables are kept (memory with tasks on threads)
    tables = parts[0] if len(parts) == 1 else {
        name: pa.concat_tables([part[name] for part in parts]) for name in parts[0]}
    del parts
    if inp.out is not None and sum(t.nbytes for t in tables.values()) > inp.hand_back:
        staged = stage_task_files(Path(inp.out), t, tables, inp.spec_hash)
        return TaskOutput(t, None, time.perf_counter() - t0, staged)
    return TaskOutput(t, tables, time.perf_counter() - t0)


ONE_THREAD = {"GAMMASWARM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}


def limit_threads() -> None:
    """One engine thread per worker: the parallelism is across tasks. The engine reads
    GAMMASWARM_THREADS at every batch (NUMBA_NUM_THREADS, read when Numba is imported,
    covers any parallel Numba code)."""
    os.environ.update(ONE_THREAD)


def _worker_task(inp: TaskInput) -> TaskOutput:
    limit_threads()
    return run_task(inp)


def _init_process_worker(parent_pid: int, memory_limit: int | None = None) -> None:
    # Ctrl-C and a batch scheduler's SIGTERM reach the whole process group; the sweep
    # process alone handles them (and stops us).
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):  # started with them blocked (_stop_signals_blocked)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    limit_threads()
    if memory_limit is not None:  # this worker's share of the machine (gammaswarm/memory.py)
        os.environ["GAMMASWARM_MEMORY_LIMIT"] = str(memory_limit)
    watch_parent(parent_pid)


def watch_parent(parent_pid: int, poll_s: float = 0.5) -> threading.Thread:
    """End this process as soon as the process that started it is gone, even when that
    one had no chance to clean up (``kill -9``, out-of-memory killer). A daemon thread
    waits on the multiprocessing parent sentinel (a pipe whose write end only the parent
    holds: it reads end-of-file once the parent is dead) and also checks the parent pid."""
    import multiprocessing
    from multiprocessing.connection import wait as wait_ready

    parent = multiprocessing.parent_process()
    sentinel = parent.sentinel if parent is not None else None

    def watch():
        while True:
            if sentinel is not None:
                try:
                    if wait_ready([sentinel], timeout=poll_s):
                        break
                except OSError:
                    time.sleep(poll_s)
            else:
                time.sleep(poll_s)
            if os.getppid() != parent_pid:
                break
        os._exit(70)  # no cleanup: nothing of ours is published, the sweep is gone

    thread = threading.Thread(target=watch, name="gammaswarm-watch-parent", daemon=True)
    thread.start()
    return thread


def default_workers() -> int:
    return usable_cores()


# --- backends: run a function over items, yield results as they complete --------------

class SerialBackend:
    """In this process, one task after the other (``--workers 1``)."""

    description = "this process"
    local_files = True

    def map_unordered(self, items: Iterable[TaskInput]) -> Iterator[TaskOutput]:
        for item in items:
            yield run_task(item)

    def close(self, abort: bool = False) -> None:
        pass


class ThreadBackend:
    """``workers`` threads of this process, each running one task at a time; each task's
    engine runs on ``cores // workers`` threads of its own (GAMMASWARM_THREADS, set for
    the backend's life and restored after). The threads are daemons: a process that
    stops does not wait for a task inside compiled code. What a task stages after the
    sweep stopped is deleted, never published."""

    local_files = True

    def __init__(self, workers: int, memory_limit: int | None = None):
        self.workers = workers
        self.description = f"{workers} threads of this process"
        env = {"GAMMASWARM_THREADS": str(max(1, usable_cores() // workers))}
        if memory_limit is not None:  # each task's share of the machine (gammaswarm/memory.py)
            env["GAMMASWARM_MEMORY_LIMIT"] = str(memory_limit)
        self._saved = {name: os.environ.get(name) for name in env}
        os.environ.update(env)
        self._todo: queue.Queue = queue.Queue()
        self._done: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._work, name="gammaswarm-task", daemon=True)
                         for _ in range(workers)]
        with _stop_signals_blocked():  # only the main thread takes Ctrl-C
            for thread in self._threads:
                thread.start()

    def _work(self) -> None:
        while not self._stop.is_set():
            item = self._todo.get()
            if item is None:
                return
            try:
                result = run_task(item)
            except BaseException as e:  # handed to the sweep's thread
                self._done.put((None, e))
                continue
            if self._stop.is_set() and result.staged and item.out is not None:
                for name, tmp in result.staged.items():
                    (Path(item.out) / name / tmp).unlink(missing_ok=True)
                return
            self._done.put((result, None))

    def map_unordered(self, items: Iterable[TaskInput]) -> Iterator[TaskOutput]:
        items = iter(items)
        window = 2 * self.workers
        pending = 0
        for item in items:
            self._todo.put(item)
            pending += 1
            if pending >= window:
                break
        while pending:
            try:
                result, error = self._done.get(timeout=0.1)  # short waits: Ctrl-C is seen at once
            except queue.Empty:
                continue
            pending -= 1
            if error is not None:
                raise error
            yield result
            nxt = next(items, None)
            if nxt is not None:
                self._todo.put(nxt)
                pending += 1

    def close(self, abort: bool = False) -> None:
        self._stop.set()
        for _ in self._threads:
            self._todo.put(None)
        if not abort:
            for thread in self._threads:
                thread.join()
        for name, value in self._saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


class ProcessBackend:
    """Local worker processes (spawned: no state inherited from this process)."""

    local_files = True

    def __init__(self, workers: int, memory_limit: int | None = None):
        import multiprocessing

        # checks the compiled-kernel cache against the engine sources once, here,
        # before the workers start and load it (gammaswarm/engine/__init__.py)
        import gammaswarm.engine  # noqa: F401

        self.workers = workers
        self.description = f"{workers} local processes"
        self.executor = ProcessPoolExecutor(max_workers=workers,
                                            mp_context=multiprocessing.get_context("spawn"),
                                            initializer=_init_process_worker,
                                            initargs=(os.getpid(), memory_limit))

    def map_unordered(self, items: Iterable[TaskInput]) -> Iterator[TaskOutput]:
        items = iter(items)
        pending: set = set()
        window = 2 * self.workers

        def fill():
            for item in items:
                with _stop_signals_blocked():  # a worker it starts inherits them blocked
                    pending.add(self.executor.submit(_worker_task, item))
                if len(pending) >= window:
                    break

        fill()
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    pending.discard(future)
                    yield future.result()
                fill()
        except BrokenProcessPool:
            raise SweepAborted("a worker process died (out of memory or killed?)") from None

    def close(self, abort: bool = False) -> None:
        if abort:
            # shutdown() alone would wait for the running tasks: kill the workers, then
            # do not wait on the pool's queues (a worker may have died holding a lock).
            processes = list((getattr(self.executor, "_processes", None) or {}).values())
            for proc in processes:
                proc.kill()
            for proc in processes:
                proc.join(timeout=5)
            self.executor.shutdown(wait=False, cancel_futures=True)
        else:
            self.executor.shutdown(wait=True)


class DaskBackend:
    """A ``dask.distributed`` cluster: ``address`` of a running scheduler, or ``"local"``
    for a :class:`LocalCluster` of ``workers`` single-threaded processes. Dask reruns
    tasks of lost workers by itself; ``retries`` also covers tasks that raised."""

    local_files = False

    def __init__(self, address: str | None = None, workers: int = 1, client=None,
                 memory_limit: int | None = None):
        import logging
        import multiprocessing
        from distributed import Client, LocalCluster

        self.cluster = None
        self._before: set = set()
        self.own_client = client is None
        if client is not None:
            self.client = client
        elif address == "local":
            env = dict(ONE_THREAD) | ({"GAMMASWARM_MEMORY_LIMIT": str(memory_limit)} if memory_limit else {})
            # The worker processes (and Dask's event-loop thread, which starts them) begin
            # with stop signals blocked and never take them: Ctrl-C reaches the whole
            # process group, and only this process should answer it (by closing the
            # cluster) instead of every worker printing its tracebacks.
            before = set(multiprocessing.active_children())
            with _stop_signals_blocked():
                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                            dashboard_address=None, silence_logs=logging.CRITICAL,
                                            env=env)
            self.client = Client(self.cluster)
            self._before = before
        else:
            try:
                self.client = Client(address, timeout="20s")
            except (OSError, TimeoutError, ValueError) as e:
                raise ConfigError(f"cannot connect to the dask scheduler at {address}: {e}") from None
        self.description = f"dask scheduler {self.client.scheduler.address}"

    def map_unordered(self, items: Iterable[TaskInput]) -> Iterator[TaskOutput]:
        from distributed import KilledWorker, as_completed

        items = iter(items)
        threads = sum(self.client.nthreads().values()) or 1
        window = max(2, 2 * threads)
        queue = as_completed()
        token = os.urandom(4).hex()

        def submit(item) -> None:
            queue.add(self.client.submit(_worker_task, item, key=f"gammaswarm-{item.task.name}-{token}",
                                         pure=False, retries=DASK_RETRIES))

        for item in items:
            submit(item)
            if queue.count() >= window:
                break
        for future in queue:
            try:
                result = future.result()
            except KilledWorker as e:
                raise SweepAborted(f"dask workers died running a task ({e})") from None
            future.release()
            yield result
            nxt = next(items, None)
            if nxt is not None:
                submit(nxt)

    def close(self, abort: bool = False) -> None:
        if not abort:
            if self.own_client:
                self.client.close()
            if self.cluster is not None:
                self.cluster.close()
            return
        # Stopped mid-sweep: the running tasks are inside compiled code and would hold up a
        # graceful close for as long as they run. Kill our cluster's worker processes, then
        # close what is left without waiting, and without tracebacks about the lost workers.
        import logging
        import multiprocessing

        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        if self.cluster is not None:
            for proc in set(multiprocessing.active_children()) - self._before:
                proc.kill()
        for closing in ((self.client,) if self.own_client else ()) + ((self.cluster,) if self.cluster else ()):
            try:
                closing.close(timeout=2)
            except Exception:  # a timeout or a connection already gone: nothing left to save
                pass


class _stop_signals_blocked:
    """Block SIGINT, SIGTERM and SIGHUP in this thread while processes (and threads) are
    started: they inherit the blocked mask, so a Ctrl-C to the process group cannot
    reach a worker before it has set itself to ignore it. Here the signals are only
    deferred: one that arrives meanwhile is delivered when the block ends."""

    def __enter__(self):
        self.saved = None
        if hasattr(signal, "pthread_sigmask"):
            self.saved = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        return self

    def __exit__(self, *exc):
        if self.saved is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, self.saved)


def _check_workers(workers) -> int:
    workers = default_workers() if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}")
    return workers


def make_backend(workers: int, scheduler: str | None, client=None, memory_limit: int | None = None,
                 processes: bool = False):
    """Where tasks run: Dask (``scheduler`` or ``client``), else this process (one task
    at a time on every core for ``workers == 1``, else ``workers`` threads), or
    ``workers`` local processes with ``processes``."""
    if client is not None or scheduler:
        return DaskBackend(scheduler, workers, client, memory_limit=memory_limit)
    if workers == 1:
        return SerialBackend()
    return ProcessBackend(workers, memory_limit) if processes else ThreadBackend(workers, memory_limit)


def memory_plan(spec: SweepSpec, workers: int, scheduler: str | None = None,
                client=None) -> int | None:
    """Each local worker's share of the machine's memory (None for a remote cluster,
    whose workers check their own); raise ConfigError, before anything is written, when
    a task of the hungriest design point cannot run in it."""
    from ..memory import worker_share

    if client is not None or (scheduler and scheduler != "local"):
        return None
    point = spec.points[spec.rep_peak_point]
    return worker_share(point.params, min(spec.block, spec.reps), workers,
                        samples="samples" in spec.record, robots="robots" in spec.record,
                        events="events" in spec.record, trace="trace" in spec.record, what=f"{spec.source}: design point {point.index} ({point.label}): one repetition")


# --- the sweep ----------------------------------------------------------------------

class Reporter:
    """What ``run_sweep`` tells about its progress (the CLI shows it; this one is silent)."""

    def start(self, *, spec: SweepSpec, out, backend: str, tasks_total: int, tasks_done: int,
              runs_done: int, notes: list[str]) -> None: ...

    def task_done(self, task: Task, wall_s: float) -> None: ...

    def stop(self) -> None: ...


def task_inputs(spec: SweepSpec, tasks: Iterable[Task], out: str | os.PathLike | None = None,
                hand_back: int = 0) -> Iterator[TaskInput]:
    """The :class:`TaskInput` of each of ``tasks`` of ``spec``: files staged in ``out``
    (a sweep directory; tables of at most ``hand_back`` bytes handed back all the same),
    or tables handed back when ``out`` is None."""
    target = None if out is None else str(out)
    for task in tasks:
        yield TaskInput(task=task, params=spec.points[task.point].params, seed=spec.seed,
                        engine=spec.engine, record=spec.record, max_areas=spec.max_areas,
                        extra=design_columns(spec, task.point), out=target, spec_hash=spec.hash,
                        hand_back=hand_back)


def run_tasks(inputs: Iterable[TaskInput], *, workers: int | None = None, scheduler: str | None = None,
              client=None, processes: bool = False) -> Iterator[TaskOutput]:
    """Run tasks and yield each :class:`TaskOutput` as it finishes (in any order): the
    sweep's execution as a library, for callers that want the tables rather than a sweep
    directory (``TaskInput.out=None``: ``TaskOutput.tables`` holds one ``pyarrow.Table``
    per table, in the sweep's schema; ``.to_pandas()`` gives DataFrames). ``workers``,
    ``scheduler``, ``client`` and ``processes`` choose the backend as for
    :func:`run_sweep`. A task's rows depend only on its input, never on the backend.
    Closing the generator early (or an exception) stops the backend."""
    backend = make_backend(_check_workers(workers), scheduler, client, processes=processes)
    complete = False
    try:
        yield from backend.map_unordered(inputs)
        complete = True
    finally:
        backend.close(abort=not complete)


def run_sweep(spec: SweepSpec, out: str | os.PathLike, *, workers: int | None = None,
              scheduler: str | None = None, client=None, overwrite: bool = False,
              reporter: Reporter | None = None, processes: bool = False, blocks: bool = True) -> SweepDir:
    """Run (or finish) ``spec`` into ``out``; returns the directory once every task is on
    disk. Rerunning after any interruption completes only the missing tasks. Local tasks
    run on ``workers`` threads of this process (default: one per core), or on as many
    worker processes with ``processes``; ``scheduler``/``client``: on Dask. ``blocks``:
    small tasks on threads, in this process or on Dask are written together, a file per
    block of tasks (``dataset.BLOCK_*``); False: one file per task."""
    reporter = reporter or Reporter()
    workers = _check_workers(workers)
    local_workers = min(workers, count_tasks(spec))
    share = memory_plan(spec, local_workers, scheduler, client)
    sweep_dir = SweepDir(out, spec)
    sweep_dir.block = blocks
    fresh = not sweep_dir.out.exists()
    done = sweep_dir.open(overwrite=overwrite)
    n_tasks = count_tasks(spec, done)
    sweep_dir.begin(tasks_total=sweep_dir.tasks_done + n_tasks)
    complete = False
    backend = None
    try:
        try:
            backend = (make_backend(min(workers, n_tasks), scheduler, client,
                                    share if local_workers > 1 else None, processes=processes)
                       if n_tasks else None)
        except BaseException:
            if fresh:  # e.g. no scheduler at that address: leave nothing behind
                sweep_dir.close(complete=False)
                shutil.rmtree(sweep_dir.out, ignore_errors=True)
            raise
        reporter.start(spec=spec, out=out, backend=backend.description if backend else "nothing to run",
                       tasks_total=sweep_dir.tasks_total, tasks_done=sweep_dir.tasks_done,
                       runs_done=sweep_dir.runs_done, notes=sweep_dir.notes)
        if backend is not None:
            # worker processes stage every task (nothing but file names in their pipe)
            hand_back = dataset.BLOCK_TASK_BYTES if blocks and not isinstance(backend, ProcessBackend) else 0
            inputs = task_inputs(spec, iter_tasks(spec, done), sweep_dir.out if backend.local_files else None,
                                 hand_back=hand_back)
            for result in backend.map_unordered(inputs):
                sweep_dir.task_done(result.task, result.tables, result.staged)
                reporter.task_done(result.task, result.wall_s)
        sweep_dir.flush()
        complete = True
    finally:
        reporter.stop()
        if backend is not None:
            backend.close(abort=not complete)
        sweep_dir.close(complete=complete)
    return sweep_dir
