"""The compiled event-driven engine.

Public entry: :func:`run_batch`, called by ``gammaswarm.simulate``. It validates
nothing (``Params`` is already validated), sizes the buffers, runs the Numba kernel
over all repetitions and hands back one ``RepRecord`` per repetition. Kernels know
nothing of files, the CLI or pandas.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import hashlib
import inspect
from pathlib import Path

from ..params import Params
from ..result import RepRecord
from ..seeding import rep_states, risk_states
from ..system import usable_cores
from .failures import breakdown_schedule
from .layout import allocate_output, allocate_risk, allocate_state, kernel_params, sample_capacity_guess
from .quantile import tables

__all__ = ["run_batch"]

_STAMP = "gammaswarm-engine.hash"


def _refresh_numba_cache() -> None:
    """Drop compiled kernels built from other engine sources.

    Numba's cache checks only the source file of the cached function, not the files of
    the sub-steps it inlines, so an edit to ``dmmd.py`` would leave ``kernel.run_rep``'s
    cached machine code stale. A hash of all engine sources, stamped beside the cache,
    decides instead. Read-only caches are left alone."""
    from numba.core.caching import CacheImpl

    here = Path(__file__).parent
    sources = sorted(here.glob("*.py"))
    digest = hashlib.sha256(b"".join(f.read_bytes() for f in sources)).hexdigest()
    modules = {f.stem for f in sources}
    from . import kernel

    py_func = kernel.run_rep.py_func
    for cls in CacheImpl._locator_classes:
        try:
            loc = cls.from_function(py_func, inspect.getfile(py_func))
            path = Path(loc.get_cache_path()) if loc is not None else None
        except Exception:  # a locator that does not apply here
            continue
        if path is None:
            continue
        stamp = path / _STAMP
        try:
            if stamp.exists() and stamp.read_text() == digest:
                continue
            if path.is_dir():
                for f in path.iterdir():
                    if f.suffix in (".nbi", ".nbc") and f.name.split(".")[0] in modules:
                        f.unlink(missing_ok=True)
            path.mkdir(parents=True, exist_ok=True)
            stamp.write_text(digest)
        except OSError:
            continue


_refresh_numba_cache()


def default_threads() -> int:
    """Threads for one batch: $GAMMASWARM_THREADS, else every core."""
    env = os.environ.get("GAMMASWARM_THREADS")
    if env:
        return max(1, int(env))
    return usable_cores()


def _run(p: Params, kp, reps: int, states: np.ndarray, risk: tuple, capacity: int,
         threads: int | None = None):
    st = allocate_state(p, reps, states)
    out = allocate_output(p, reps, capacity)
    rk = allocate_risk(p, reps, risk)
    from .kernel import run_reps

    tab = tables(p.ci_level)
    threads = min(threads or default_threads(), reps)
    # contiguous blocks, so threads never write neighbouring repetitions' counters
    blocks = np.array_split(np.arange(reps, dtype=np.int64), threads)
    if threads == 1:
        run_reps(kp, tab, st, out, rk, blocks[0])
    else:
        with ThreadPoolExecutor(threads) as pool:
            for f in [pool.submit(run_reps, kp, tab, st, out, rk, b) for b in blocks]:
                f.result()
    return st, out, rk


def run_batch(p: Params, *, reps: int, seed: int, point: int = 0, first_rep: int = 0,
              samples: bool = False, robots: bool = False) -> list[RepRecord]:
    kp = kernel_params(p, rec_samples=samples)
    states = rep_states(seed, point, first_rep, reps)
    # the risk stream: seeded by (seed, rep) alone (seeding.py); nothing drawn when off
    risk = ((risk_states(seed, first_rep, reps) if p.damage_prob > 0 else np.zeros((reps, 4), np.uint64)),
            *breakdown_schedule(p, seed, first_rep, reps))
    capacity = sample_capacity_guess(p) if samples else 0
    st, out, rk = _run(p, kp, reps, states, risk, capacity)
    if samples:
        over = np.flatnonzero(out.s_len > capacity)
        if over.size:  # rerun those repetitions from their seeds with enough room
            _, out2, _ = _run(p, kp, over.size, states[over], tuple(a[over] for a in risk),
                           int(out.s_len[over].max()))
            extra = {j: (out2, m) for m, j in enumerate(over)}
        else:
            extra = {}
    recs = []
    for r in range(reps):
        n = int(out.ts_len[r])
        rec = RepRecord(
            end_tick=int(out.end_tick[r]), reason=int(out.reason[r]),
            counts=st.cnt[r].copy(), events_observed=int(out.events_observed[r]),
            visits=st.visits[r].sum(axis=0), samples_per_area=out.samples_area[r].copy(),
            all_decided_tick=int(out.all_decided_tick[r]),
            sum_t_obs=float(out.sum_t_obs[r]), n_t_obs=int(out.n_t_obs[r]),
            sum_t_diss=float(out.sum_t_diss[r]), n_t_diss=int(out.n_t_diss[r]),
            ts_tick=out.ts_tick[r, :n].copy(), ts_counts=out.ts_counts[r, :n].copy(),
            ts_events=out.ts_events[r, :n].copy(),
            n_lost=p.n_robots - int(rk.n[r, 0]), first_loss_tick=int(rk.out[r, 0]),
            skipped_visits=int(rk.out[r, 1]), ts_lost=rk.ts_lost[r, :n].copy(),
        )
        rec.n_changes = int(out.n_changes[r])
        if samples:
            o, m = extra.get(r, (out, r))
            s = int(o.s_len[m])
            rec.samples = {"robot": o.s_robot[m, :s].copy(), "area": o.s_area[m, :s].copy(),
                           "tick": o.s_tick[m, :s].copy(), "x": o.s_x[m, :s].copy(),
                           "from_arrival": o.s_from[m, :s].copy()}
        if robots:
            rec.robots = {"opinion": st.opinion[r].copy(), "a": st.a[r].copy(), "b": st.b[r].copy(),
                          "events": st.own_samples[r].copy(), "visits": st.visits[r].copy(),
                          "lost_tick": rk.lost_tick[r].copy()}
        recs.append(rec)
    return recs
