"""The compiled event-driven engine.

Public entry: :func:`run_batch`, called by ``gammaswarm.simulate``. It validates
nothing (``Params`` is already validated), sizes the buffers, runs the Numba kernel
over all repetitions and hands back one ``RepRecord`` per repetition. Kernels know
nothing of files, the CLI or pandas; importing this package loads NumPy and Numba, not
pandas, and compiles nothing (Numba's cache is checked before the first loop is compiled
or loaded: numba_compat.ensure_fresh_cache).
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import numpy as np

from .. import codes
from ..outputs import RUN_OUTPUTS
from ..params import Params, make_params
from ..seeding import feedback_states, rep_states, risk_states, sense_states, world_states
from ..system import usable_cores
from .failures import breakdown_schedule
from .layout import (LOOP_FIELDS, allocate_output, allocate_risk, allocate_state, event_capacity_guess,
                     feedback_room, kernel_params, sample_capacity_guess, trace_capacity_guess)
from .quantile import run_tables

__all__ = ["run_batch", "kernel_cached", "loop_key"]

# the fields of Params that decide a run's loop (specialise.GROUPS, via kernel_params:
# layout.LOOP_FIELDS, made from the parameters' loop metadata); tests/test_specialise.py
# holds loop_key to switches(kernel_params(p)) for every scenario
_LOOP_FIELDS = LOOP_FIELDS
_LOOP_KEYS: dict = {}


def loop_key(p: Params) -> tuple:
    """The key of the run loop that runs ``p`` (specialise.switches), memoised on the
    few parameters it depends on (a sweep asks for every design point)."""
    from operator import attrgetter

    from .specialise import switches

    fields = attrgetter(*_LOOP_FIELDS)(p)
    key = _LOOP_KEYS.get(fields)
    if key is None:
        key = _LOOP_KEYS[fields] = switches(kernel_params(p, rec_samples=False))
    return key


def _marker(key: tuple | None, cache: Path | None) -> Path | None:
    """A file in Numba's cache directory ``cache`` (the first of numba_compat.cache_dirs:
    the one Numba uses) saying the loop for ``key`` (None: the plain loop) is compiled there."""
    if cache is None:
        return None
    name = "plain" if key is None else "-".join(str(int(v)) for v in key)
    return cache / f"kernel.loop-{name}.ok"


def _plain() -> bool:
    from . import numba_compat

    return not numba_compat.specialising()


def kernel_cached(keys=None) -> bool:
    """Whether the run loops for ``keys`` (loop_key values; default: dmmd's) are
    compiled already: loaded in this process, or in Numba's cache (then a first run
    only loads them). The CLI says so when they are not."""
    from . import kernel, numba_compat

    numba_compat.ensure_fresh_cache()
    if keys is None:
        keys = [loop_key(make_params({}))]
    if _plain():  # one loop for every key
        kernel, keys = numba_compat.plain_kernel(), [None]
    cache = next(numba_compat.cache_dirs(), None)
    for key in keys:
        key = None if key is None else tuple(key)
        loop = kernel._LOOPS.get(key)
        if loop is not None and loop.compiled:
            continue
        marker = _marker(key, cache)
        if marker is None or not marker.exists():
            return False
    return True


def default_threads() -> int:
    """Threads for one batch: $GAMMASWARM_THREADS, else every core."""
    env = os.environ.get("GAMMASWARM_THREADS")
    if env:
        return max(1, int(env))
    return usable_cores()


def _run(p: Params, kp, streams, risk: tuple, capacity: int, event_capacity: int,
         trace_capacity: int = 0, threads: int | None = None, room: tuple | None = None):
    """Run one batch. ``streams`` = (robot [R, 4], world [R, K, 4], sensing [R, 4],
    feedback [R, 4]) states; ``risk`` = the risk buffers' inputs (damage stream, breakdown
    schedule); ``room``: the pending-feedback rings' sizes (layout.feedback_room)."""
    reps = streams[0].shape[0]
    st = allocate_state(p, reps, *streams, room=room)
    out = allocate_output(p, reps, capacity, event_capacity, trace_capacity)
    rk = allocate_risk(p, reps, risk)
    from .kernel import runner
    from .specialise import switches

    tab = run_tables(p.ci_level, p.separation_level)
    threads = min(threads or default_threads(), reps)
    # contiguous blocks, so threads never write neighbouring repetitions' counters
    blocks = np.array_split(np.arange(reps, dtype=np.int64), threads)
    # compiled (or loaded) here, in the calling thread, for these buffers' types: the
    # specialised loop for the run's switches, or the plain one (numba_compat.py)
    run = runner(kp, tab, st, out, rk)
    key = None if _plain() else switches(kp)
    run_on_threads(run, blocks)
    if key not in _MARKED:  # compiled or loaded by now, whoever called it first
        _mark_cached(key)
    return st, out, rk


_MARKED: set = set()   # loops this process has marked (or tried to) as in Numba's cache


def _mark_cached(key: tuple | None) -> None:
    from .numba_compat import cache_dirs

    _MARKED.add(key)  # once per process: a cache that cannot be written stays so
    marker = _marker(key, next(cache_dirs(), None))
    try:
        if marker is not None and marker.parent.is_dir() and any(marker.parent.glob("kernel.*.nbi")):
            marker.touch()
    except OSError:  # a read-only cache: Numba cannot keep the loop there either
        pass


def run_on_threads(run, blocks: list, poll_s: float = 0.1, call_s: float = 0.01) -> None:
    """``run(block[j:j+m])`` over every repetition of every block, a thread per block,
    while the calling thread waits in short, interruptible steps.

    The compiled kernel releases the GIL but cannot be interrupted, so it never runs on
    the calling (main) thread: Ctrl-C and SIGTERM reach Python there within ``poll_s``.
    On any exception in the waiting thread the workers stop after their current call;
    they are daemon threads, so a process that exits does not wait for them. A call
    starts with one repetition and takes more (m doubles at most) while calls are
    shorter than ``call_s``: each call into compiled code costs ~20 us of argument
    unboxing, which short repetitions would otherwise pay one by one. Repetitions are
    independent, so any split gives the same buffers."""
    stop = threading.Event()
    errors: list[BaseException] = []
    finished = [threading.Event() for _ in blocks]

    def work(block, done):
        try:
            j, m = 0, 1
            while j < len(block):
                if stop.is_set():
                    return
                start = time.perf_counter()
                run(block[j:j + m])
                j += m
                if time.perf_counter() - start < call_s / 2:
                    m *= 2
        except BaseException as e:  # handed to the waiting thread
            errors.append(e)
            stop.set()
        finally:
            done.set()

    # (Thread.join with a timeout is not used to wait: on Python 3.11, a signal handler
    # raising inside it marks the still running thread as stopped.)
    for block, done in zip(blocks, finished):
        threading.Thread(target=work, args=(block, done), name="gammaswarm-engine", daemon=True).start()
    try:
        for done in finished:
            while not done.wait(poll_s):
                pass
    except BaseException:
        stop.set()
        raise
    if errors:
        raise errors[0]


_scalar = {"int64": int, "float64": float}   # a RunOutput's number as the record holds it


def run_batch(p: Params, *, reps: int, seed: int, point: int = 0, first_rep: int = 0,
              samples: bool = False, robots: bool = False, events: bool = False,
              trace: bool = False, check_rerun=None) -> list:
    """One ``result.RepRecord`` per repetition. ``check_rerun``: memory.check_rerun, or
    what stands in for it, called before a repetition whose records overflowed their room
    is rerun with more (api.simulate passes it; the engine does not import the memory
    module, which imports it)."""
    kp = kernel_params(p, rec_samples=samples, rec_events=events, rec_trace=trace)
    # the sensing stream is drawn from only by noisy sensing (sensing.py): seeded only then
    noisy = p.detect_prob < 1.0 or p.false_alarm_rate > 0.0
    streams = (rep_states(seed, point, first_rep, reps), world_states(seed, first_rep, reps, p.n_areas, p.n_cues),
               sense_states(seed, point, first_rep, reps) if noisy else np.zeros((reps, 4), np.uint64))
    # the feedback stream (seeding.py): drawn from only when feedback_prob < 1
    streams += (feedback_states(seed, first_rep, reps) if p.feedback_prob < 1.0
                else np.zeros((reps, 4), np.uint64),)
    # the risk stream: seeded by (seed, rep) alone (seeding.py); nothing drawn when off
    risk = ((risk_states(seed, first_rep, reps) if p.damage_prob > 0 else np.zeros((reps, 4), np.uint64)),
            *breakdown_schedule(p, seed, first_rep, reps))
    return _batch(p, kp, streams, risk, samples, robots, events, trace, feedback_room(p), check_rerun)


def _batch(p: Params, kp, streams, risk, samples: bool, robots: bool, events: bool, trace: bool,
           room: tuple, check_rerun=None) -> list[RepRecord]:
    """The records of one batch; repetitions whose pending-feedback rings overflowed
    ``room`` are run again from their seeds with twice the room (the slots never past
    feedback.slots_bound, which no run can overflow)."""
    from ..result import RepRecord  # here, not at import: result loads pandas
    from .feedback import LEN, LOST, OVER, slots_bound

    reps = streams[0].shape[0]
    capacity = sample_capacity_guess(p) if samples else 0
    # the trace's hazard events are the events log's (kernel_params: rec_events)
    e_capacity = event_capacity_guess(p) if kp.rec_events else 0
    t_capacity = trace_capacity_guess(p) if trace else 0
    st, out, rk = _run(p, kp, streams, risk, capacity, e_capacity, t_capacity, room=room)
    # repetitions whose samples, events or trace overflowed the guess are rerun from their
    # seeds with enough room (a repetition's result does not depend on its batch)
    over = np.flatnonzero((out.s_len > capacity) | (out.e_len > e_capacity) | (out.tr_len > t_capacity))
    extra = {}
    if over.size:
        s_room = max(capacity, int(out.s_len[over].max()))
        e_room = max(e_capacity, int(out.e_len[over].max()))
        t_room = max(t_capacity, int(out.tr_len[over].max()))
        # the room a rerun needs is known only now: checked before it is allocated
        if check_rerun is not None:
            check_rerun(p, reps, int(over.size), s_room if samples else 0, e_room if kp.rec_events else 0,
                        held=sum(int(getattr(a, "nbytes", 0)) for part in (st, out, rk) for a in part),
                        trace_rows=t_room if trace else 0)
        _, out2, _ = _run(p, kp, tuple(s[over] for s in streams), tuple(a[over] for a in risk),
                          s_room, e_room, t_room, room=room)
        extra = {j: (out2, m) for m, j in enumerate(over)}
    C = p.n_cues  # with cues, samples and events name a unit k * C + c (cues.py): split here
    recs = []
    for r in range(reps):
        n = int(out.ts_len[r])
        rec = RepRecord(
            **{o.name: _scalar[o.dtype](getattr(out, o.name)[r]) for o in RUN_OUTPUTS},
            counts=st.cnt[r].copy(),
            visits=st.visits[r].sum(axis=0), samples_per_area=out.samples_area[r].copy(),
            ts_tick=out.ts_tick[r, :n].copy(), ts_counts=out.ts_counts[r, :n].copy(),
            ts_events=out.ts_events[r, :n].copy(),
            n_lost=p.n_robots - int(rk.n[r, codes.ALIVE]), first_loss_tick=int(rk.out[r, codes.FIRST_LOSS]),
            skipped_visits=int(rk.out[r, codes.SKIPS]), ts_lost=rk.ts_lost[r, :n].copy(),
            feedback_lost=int(st.fb_meta[r, :, LOST].sum()),
            feedback_pending=int(st.fb_meta[r, :, LEN].sum()),
            option_visits=st.opt_visits[r].sum(axis=0) if p.paths else None,
        )
        o, m = extra.get(r, (out, r))
        if samples:
            s = int(o.s_len[m])
            rec.samples = {"robot": o.s_robot[m, :s].copy(), "area": o.s_area[m, :s] // C,
                           "tick": o.s_tick[m, :s].copy(), "x": o.s_x[m, :s].copy(),
                           "from_arrival": o.s_from[m, :s].copy()}
            if C > 1:
                rec.samples["cue"] = o.s_area[m, :s] % C
        if events:
            e = int(o.e_len[m])
            rec.events = {"tick": o.e_tick[m, :e].copy(), "area": o.e_area[m, :e] // C,
                          "watchers": o.e_watch[m, :e].copy()}
            if C > 1:
                rec.events["cue"] = o.e_area[m, :e] % C
        if trace:
            e = int(o.e_len[m])
            rec.trace = trace_rows(o.tr[m, :int(o.tr_len[m])], o.e_tick[m, :e], o.e_area[m, :e] // C,
                                   rk.lost_tick[r])
        if robots:
            # a, b per unit [N, K * C]; events per area, over its cues
            rec.robots = {"opinion": st.opinion[r].copy(), "a": st.a[r].copy(), "b": st.b[r].copy(),
                          "events": st.own_samples[r].reshape(p.n_robots, p.n_areas, C).sum(axis=2),
                          "visits": st.visits[r].copy(),
                          "lost_tick": rk.lost_tick[r].copy()}
        recs.append(rec)
    over = np.flatnonzero(st.fb_meta[:, :, OVER].any(axis=1))
    if over.size:
        bigger = (min(2 * room[0], slots_bound(p)), 2 * room[1])
        redo = _batch(p, kp, tuple(s[over] for s in streams), tuple(a[over] for a in risk),
                      samples, robots, events, trace, bigger, check_rerun)
        for m, j in enumerate(over):
            recs[j] = redo[m]
    return recs


def trace_rows(changes: np.ndarray, e_tick: np.ndarray, e_area: np.ndarray, lost_tick: np.ndarray) -> dict:
    """One repetition's trace in tick order: its state changes ``changes`` ([C, 5]: tick,
    robot, phase, area, opinion, in the order the run loop made them), the world's events
    (robot codes.NO_ROBOT, phase codes.EVENT_ROW, opinion codes.UNDECIDED) and the robots'
    losses (phase codes.LOST, from ``lost_tick``, area codes.NO_AREA; the robot's opinion is
    not kept: UNDECIDED). Within a tick, the run loop's order (docs/model.md): timers'
    state changes, then real events, then losses."""
    from ..codes import EVENT_ROW, LOST, NO_AREA, NO_ROBOT, UNDECIDED

    lost = np.flatnonzero(lost_tick >= 0)
    E, L = len(e_tick), len(lost)
    fill = lambda n, code: np.full(n, code, np.int64)  # noqa: E731
    tick = np.concatenate([changes[:, 0], e_tick, lost_tick[lost]])
    kind = np.concatenate([np.zeros(len(changes), np.int64), np.ones(E, np.int64), np.full(L, 2, np.int64)])
    order = np.lexsort((kind, tick))  # stable: the loop's order within a tick and kind
    cols = {"tick": tick,
            "robot": np.concatenate([changes[:, 1], fill(E, NO_ROBOT), lost.astype(np.int64)]),
            "phase": np.concatenate([changes[:, 2], np.full(E, EVENT_ROW, np.int64), np.full(L, LOST, np.int64)]),
            "area": np.concatenate([changes[:, 3], e_area, fill(L, NO_AREA)]),
            "opinion": np.concatenate([changes[:, 4], fill(E, UNDECIDED), fill(L, UNDECIDED)])}
    return {name: np.ascontiguousarray(v[order], dtype=np.int64) for name, v in cols.items()}
