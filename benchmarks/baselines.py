"""Two per-tick implementations of the DMMD model, used only as speed baselines.

They follow ``docs/model.md`` (controller, interarrival/exposure belief with the ring
buffer, equal-tailed credible interval via ``scipy.special.gammaincinv``, opinion,
``t_diss``, well-mixed nest communication, warm-up, majority vote, ``vote_adopt``,
``dmmd_sharing``, termination, timeseries counts) so that the work they do per tick is
the work the model needs. They are not bit-exact twins of the engine (their random
streams differ; ``gammaswarm/reference.py`` is the tested twin) and they skip the
non-Bayesian ``baseline`` algorithm.

- :func:`run_numpy`: the batch ``[reps, robots]`` is advanced one tick at a time with
  whole-array operations: every tick the timers of all robots are decremented and
  compared with zero, and a Poisson count is drawn for every ``[rep, area]``; robots whose
  state ends this tick are updated through masks (``np.flatnonzero``) and the credible
  interval is computed with ``gammaincinv`` on the masked subset only.
- :func:`run_python`: the original simulator's way: robot objects, and every tick a
  Python loop over all robots.

Both count ticks as in ``docs/model.md``: a state entered at tick ``s`` with duration
``d`` ends at tick ``s + d``; within a tick the order is nest ends, measuring ends,
leaving ends, returning ends, hazard events, termination check.
"""

from __future__ import annotations

import math
import random
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.special import gammaincinv

from gammaswarm.algorithms import get_algorithm
from gammaswarm.params import LAYERS, PARAMETERS, Params

__all__ = ["BaselineStats", "run_numpy", "run_python", "NEST", "LEAVE", "MEAS", "RET",
           "IMPLEMENTS", "REFUSES"]

#: the parameters both baselines implement (``algorithm``: the DMMD algorithms only)
IMPLEMENTS = frozenset({
    "algorithm", "rates", "n_robots", "init_wait_max", "travel_ticks", "prior_a", "prior_b",
    "estimator", "ci_window", "ci_level", "c_diss", "diss_offset", "t_diss_max", "time_scale",
    "diss_width", "message_loss", "warmup_samples", "vote_adopt", "obs_factor", "share_weight",
    "termination", "max_ticks", "record_every",
})
#: the parameters they refuse unless at their defaults (a follower: unless it follows):
#: every other one (the hazard worlds, the robots at risk and the proposed rules, the
#: readings they do not implement, the baseline controller's; and a new parameter until
#: it is implemented here), so a benchmark never silently ignores a setting
REFUSES = frozenset(PARAMETERS) - IMPLEMENTS - set(LAYERS)

NEST, LEAVE, MEAS, RET = 0, 1, 2, 3
NOT_HEARD = -2          # heard-matrix code: no overlap with that robot during this stay
UNDECIDED = -1
TERMINATIONS = ("consensus", "opinion", "none")


@dataclass
class BaselineStats:
    """What a baseline run did; counts are summed over repetitions."""

    impl: str
    reps: int
    n_robots: int
    ticks: int                 # ticks simulated (the longest repetition)
    wall_s: float
    transitions: int           # robot state changes Nesting->Leaving->Measuring->Returning->Nesting
    events_observed: int       # robot observations of events (an event seen by 3 robots counts 3)
    visits: np.ndarray         # [K] completed visits per area
    samples: np.ndarray        # [K] belief samples per area
    counts: np.ndarray         # [K+1] robots per opinion at the end (last: undecided)
    end_ticks: np.ndarray      # [reps]
    visit_log: dict | None = None   # area, t_obs, n per completed visit (record_visits=True)
    extra: dict = field(default_factory=dict)

    @property
    def state_changes(self) -> int:
        """Same definition as ``benchmarks.suite.state_changes``: transitions + observations."""
        return int(self.transitions + self.events_observed)

    @property
    def s_per_tick(self) -> float:
        return self.wall_s / max(self.ticks, 1)


def _check(params: Params) -> None:
    # the algorithm registry, not its names (a registered variant is a controller, a sharing
    # flag and parameter defaults)
    if get_algorithm(params.algorithm).controller != "dmmd":
        raise ValueError("the per-tick baselines implement the DMMD algorithms only")
    for name in sorted(REFUSES):
        meta = PARAMETERS[name].metadata
        value = getattr(params, name)
        off = getattr(params, meta["follows"]) if meta["follows"] else PARAMETERS[name].default
        if value != off:
            raise ValueError(f"the per-tick baselines do not implement {name} = {value!r}")
    if params.termination not in TERMINATIONS:
        raise ValueError(f"unknown termination {params.termination!r}")


def _duration(x):
    """``max(1, ceil(x))`` as int64, elementwise."""
    return np.maximum(1, np.ceil(x)).astype(np.int64)


# ----------------------------------------------------------------------------------------
# NumPy, masked updates over [reps, robots]
# ----------------------------------------------------------------------------------------

def _opinion_np(a, b, lo, hi):
    """Opinion per robot from [M, K] beliefs: the area whose ``lo`` exceeds every other
    area's ``hi`` (at most one can), highest mode first; -1 when none."""
    srt = np.sort(hi, axis=1)
    hmax, h2 = srt[:, -1:], srt[:, -2:-1]
    other = np.where(hi == hmax, h2, hmax)          # max hi over the other areas
    sep = lo > other
    mode = np.where(sep, b / (a + 1.0), -np.inf)
    return np.where(sep.any(axis=1), np.argmax(mode, axis=1), UNDECIDED)


def run_numpy(params: Params, reps: int = 64, ticks: int = 20_000, seed: int = 0,
              record_visits: bool = False, skip_idle: bool = True) -> BaselineStats:
    """Advance a ``[reps, n_robots]`` batch tick by tick for ``ticks`` ticks (or until
    every repetition terminated) with NumPy masked updates.

    ``skip_idle`` (default) skips the transition and event code on ticks where no timer
    expires or no event happens; ``False`` runs every masked update every tick (on empty
    masks), the naive way, to show what that costs."""
    p = params
    _check(p)
    ticks = min(int(ticks), p.max_ticks)
    R, N, K = int(reps), p.n_robots, p.n_areas
    W = p.ci_window
    rng = np.random.default_rng(seed)
    rates = np.asarray(p.rates, dtype=np.float64)
    q_lo, q_hi = (1 + p.ci_level) / 2, (1 - p.ci_level) / 2
    sharing = get_algorithm(p.algorithm).sharing
    exposure = p.estimator == "exposure"
    areas = np.arange(K)

    # --- state, [R, N] unless stated --------------------------------------------------
    state = np.zeros((R, N), np.int8)
    # timers are decremented at the start of every tick; a state ends when its timer hits 0
    timer = rng.integers(1, p.init_wait_max + 1, size=(R, N)).astype(np.int64) + 1
    target = np.zeros((R, N), np.int64)
    op = np.full((R, N), UNDECIDED, np.int64)
    bop = np.full((R, N), UNDECIDED, np.int8)        # opinion broadcast during this stay
    a = np.full((R, N, K), p.prior_a)
    b = np.full((R, N, K), p.prior_b)
    lo = b / gammaincinv(a, q_lo)
    hi = b / gammaincinv(a, q_hi)
    own = np.zeros((R, N, K), np.int64)              # own samples per area (whole run)
    Wb = max(W, 1)
    ring_x = np.zeros((R, N, K, Wb))                 # x (interarrival) or t_obs (exposure)
    ring_n = np.zeros((R, N, K, Wb))                 # n per visit (exposure only)
    ring_len = np.zeros((R, N, K), np.int64)
    ring_pos = np.zeros((R, N, K), np.int64)
    visit_n = np.zeros((R, N), np.int64)
    last_ev = np.zeros((R, N), np.int64)
    t_obs = np.zeros((R, N), np.int64)
    heard = np.full((R, N, N), UNDECIDED, np.int8)   # heard[r, i, j]: j's ballot as heard by i
    heard[:, np.arange(N), np.arange(N)] = NOT_HEARD  # (all start nesting together at tick 0)
    # --- per-repetition tallies ----------------------------------------------------------
    visits = np.zeros((R, K), np.int64)
    events_obs = np.zeros(R, np.int64)
    transitions = 0
    active = np.ones(R, bool)
    end_tick = np.full(R, ticks, np.int64)
    ts = []
    log = {"area": [], "t_obs": [], "n": []} if record_visits else None
    sums = {"t_obs": 0.0, "n_t_obs": 0, "t_diss": 0.0, "n_t_diss": 0}

    def push(ri, ni, k, x, n=None):
        """Add one sample per (ri, ni) to area k's belief, evicting from a full ring."""
        if W == 0:
            a[ri, ni, k] += 1.0 if n is None else n
            b[ri, ni, k] += x
            return
        L = ring_len[ri, ni, k]
        pos = ring_pos[ri, ni, k]
        full = L == W
        old_x = ring_x[ri, ni, k, pos]
        old_n = ring_n[ri, ni, k, pos]
        ring_x[ri, ni, k, pos] = x
        if n is not None:
            ring_n[ri, ni, k, pos] = n
        ring_pos[ri, ni, k] = (pos + 1) % W
        ring_len[ri, ni, k] = np.minimum(L + 1, W)
        a_new = a[ri, ni, k] + (1.0 if n is None else n)
        b_new = b[ri, ni, k] + x
        a_ev = np.maximum(a_new - (1.0 if n is None else old_n), p.prior_a)
        b_ev = np.maximum(b_new - old_x, p.prior_b)
        a[ri, ni, k] = np.where(full, a_ev, a_new)
        b[ri, ni, k] = np.where(full, b_ev, b_new)

    def refresh(ri, ni, k=None):
        """Credible interval (area k, or all areas) and opinion of the masked robots;
        returns whether any opinion changed."""
        if k is None:
            aa, bb = a[ri, ni], b[ri, ni]
            lo[ri, ni] = bb / gammaincinv(aa, q_lo)
            hi[ri, ni] = bb / gammaincinv(aa, q_hi)
        else:
            aa, bb = a[ri, ni, k], b[ri, ni, k]
            lo[ri, ni, k] = bb / gammaincinv(aa, q_lo)
            hi[ri, ni, k] = bb / gammaincinv(aa, q_hi)
        new = _opinion_np(a[ri, ni], b[ri, ni], lo[ri, ni], hi[ri, ni])
        changed = bool((new != op[ri, ni]).any())
        op[ri, ni] = new
        return changed

    def nest_end(ri, ni):
        M = len(ri)
        jitter = rng.random((M, K)) * 0.5            # < 1: breaks integer ties uniformly
        own_m = own[ri, ni]
        warm = (own_m < p.warmup_samples).any(axis=1)
        tgt = np.argmin(own_m + jitter, axis=1)
        changed = False
        vote = ~warm
        if vote.any():
            rv, nv = ri[vote], ni[vote]
            h = heard[rv, nv]                        # [Mv, N]
            if p.message_loss > 0:
                h = np.where(rng.random(h.shape) < p.message_loss, NOT_HEARD, h)
            cnt = (h[:, :, None] == areas).sum(axis=1)
            n_ballots = cnt.sum(axis=1)
            cnt = cnt + (op[rv, nv][:, None] == areas)
            win = np.argmax(cnt + jitter[vote], axis=1)
            tgt[vote] = win
            if p.vote_adopt:
                adopt = n_ballots > 0
                if adopt.any():
                    changed = bool((op[rv[adopt], nv[adopt]] != win[adopt]).any())
                    op[rv[adopt], nv[adopt]] = win[adopt]
        target[ri, ni] = tgt
        state[ri, ni] = LEAVE
        timer[ri, ni] = p.travel_ticks
        heard[ri, ni] = NOT_HEARD
        return changed

    def meas_end(ri, ni, t):
        k = target[ri, ni]
        n = visit_n[ri, ni]
        np.add.at(visits, (ri, k), 1)
        if log is not None:
            log["area"].append(k.copy()); log["t_obs"].append(t_obs[ri, ni].copy()); log["n"].append(n.copy())
        if exposure:
            push(ri, ni, k, t_obs[ri, ni].astype(np.float64), n.astype(np.float64))
            upd = np.ones(len(ri), bool)
        else:
            upd = n > 0                              # samples were already added at event time
        state[ri, ni] = RET
        timer[ri, ni] = p.travel_ticks
        if upd.any():
            return refresh(ri[upd], ni[upd], k[upd])
        return False

    def leave_end(ri, ni, t):
        k = target[ri, ni]
        d = _duration(p.obs_factor * hi[ri, ni, k])
        t_obs[ri, ni] = d
        state[ri, ni] = MEAS
        timer[ri, ni] = d
        visit_n[ri, ni] = 0
        last_ev[ri, ni] = t
        sums["t_obs"] += float(d.sum()); sums["n_t_obs"] += len(d)

    def ret_end(ri, ni):
        changed = False
        if sharing:
            old = state[ri] == NEST                 # nesting before this tick and still
            if p.message_loss > 0:
                old &= rng.random(old.shape) >= p.message_loss
            cnt = old.sum(axis=1)
            has = cnt > 0
            if has.any():
                rs, ns, o, c = ri[has], ni[has], old[has], cnt[has][:, None]
                a_bar = np.einsum("mn,mnk->mk", o, a[rs]) / c
                b_bar = np.einsum("mn,mnk->mk", o, b[rs]) / c
                w = p.share_weight
                a[rs, ns] = (1 - w) * a[rs, ns] + w * a_bar
                b[rs, ns] = (1 - w) * b[rs, ns] + w * b_bar
                changed = refresh(rs, ns)
        state[ri, ni] = NEST
        width = hi[ri, ni] - lo[ri, ni]
        if p.diss_width == "max":
            wd = width.max(axis=1)
        else:
            o = op[ri, ni]
            wd = np.where(o >= 0, width[np.arange(len(ri)), np.maximum(o, 0)], width.max(axis=1))
        wd = wd / p.time_scale
        d = _duration(np.minimum(p.c_diss / (wd + p.diss_offset), p.t_diss_max))
        timer[ri, ni] = d
        sums["t_diss"] += float(d.sum()); sums["n_t_diss"] += len(d)
        bop[ri, ni] = op[ri, ni]
        # well-mixed nest: the arriving robots and everyone nesting now hear each other
        rows, inv = np.unique(ri, return_inverse=True)
        ent = np.zeros((len(rows), N), bool)
        ent[inv, ni] = True
        nest = state[rows] == NEST
        pair = (nest[:, :, None] & ent[:, None, :]) | (ent[:, :, None] & nest[:, None, :])
        pair[:, np.arange(N), np.arange(N)] = False
        heard[rows] = np.where(pair, bop[rows][:, None, :], heard[rows])
        return changed

    t0 = time.perf_counter()
    t = 0
    for t in range(ticks):
        if t % p.record_every == 0:
            ts.append(((op[:, :, None] == np.arange(-1, K)).sum(axis=1)))
        timer -= 1
        done = timer == 0
        changed = False
        if not skip_idle or done.any():
            idx = np.flatnonzero(done)
            sd = state.ravel()[idx]
            transitions += len(idx)
            groups = [idx[sd == s] for s in (NEST, MEAS, LEAVE, RET)]   # states before this tick
            if not skip_idle or groups[0].size:
                changed |= nest_end(*np.divmod(groups[0], N))
            if not skip_idle or groups[1].size:
                changed |= meas_end(*np.divmod(groups[1], N), t)
            if not skip_idle or groups[2].size:
                leave_end(*np.divmod(groups[2], N), t)
            if not skip_idle or groups[3].size:
                changed |= ret_end(*np.divmod(groups[3], N))
        ev = rng.poisson(rates, size=(R, K))
        if not skip_idle or ev.any():
            seen = np.take_along_axis(ev, target, axis=1) * (state == MEAS) * active[:, None]
            idx = np.flatnonzero(seen)
            if not skip_idle or idx.size:
                ri, ni = np.divmod(idx, N)
                c = seen.ravel()[idx]
                k = target[ri, ni]
                if not exposure:
                    push(ri, ni, k, (t - last_ev[ri, ni]).astype(np.float64))
                    # several events in one tick: the further samples are x = 0
                    for extra in range(1, int(c.max()) if c.size else 0):
                        more = c > extra
                        push(ri[more], ni[more], k[more], np.zeros(int(more.sum())))
                last_ev[ri, ni] = t
                visit_n[ri, ni] += c
                own[ri, ni, k] += c
                np.add.at(events_obs, ri, c)
        if changed and p.termination != "none":
            if p.termination == "consensus":
                stop = (op == op[:, :1]).all(axis=1) & (op[:, 0] >= 0)
            else:
                stop = (op >= 0).all(axis=1)
            stop &= active
            if stop.any():
                end_tick[stop] = t
                active[stop] = False
                timer[stop] = -1                    # never reaches 0 again
                if not active.any():
                    break
    wall = time.perf_counter() - t0
    counts = np.stack([(op == k).sum(axis=1) for k in range(K)] + [(op < 0).sum(axis=1)], axis=1)
    return BaselineStats(
        impl="numpy", reps=R, n_robots=N, ticks=int(t + 1), wall_s=wall, transitions=int(transitions),
        events_observed=int(events_obs.sum()), visits=visits.sum(axis=0), samples=own.sum(axis=(0, 1)),
        counts=counts.sum(axis=0), end_ticks=end_tick,
        visit_log=({k: np.concatenate(v) if v else np.zeros(0, np.int64) for k, v in log.items()}
                   if log is not None else None),
        extra={"mean_t_obs": sums["t_obs"] / max(sums["n_t_obs"], 1),
               "mean_t_diss": sums["t_diss"] / max(sums["n_t_diss"], 1),
               "n_timeseries_rows": len(ts)})


# ----------------------------------------------------------------------------------------
# Pure Python, a loop over robot objects every tick
# ----------------------------------------------------------------------------------------

class _Robot:
    __slots__ = ("i", "state", "timer", "target", "op", "bop", "a", "b", "lo", "hi", "own",
                 "ring", "visit_n", "last_ev", "t_obs", "heard")

    def __init__(self, i, K, p, lo0, hi0, wait):
        self.i = i
        self.state = NEST
        self.timer = wait + 1
        self.target = 0
        self.op = UNDECIDED
        self.bop = UNDECIDED
        self.a = [p.prior_a] * K
        self.b = [p.prior_b] * K
        self.lo = [lo0] * K
        self.hi = [hi0] * K
        self.own = [0] * K
        self.ring = [deque() for _ in range(K)]
        self.visit_n = 0
        self.last_ev = 0
        self.t_obs = 0
        self.heard = {}


def _poisson(rnd: random.Random, lam: float, p0: float) -> int:
    """Poisson(lam) by inversion; ``p0 = exp(-lam)``."""
    u = rnd.random()
    if u < p0:
        return 0
    c, pk, s = 0, p0, p0
    while u >= s:
        c += 1
        pk *= lam / c
        s += pk
    return c


def run_python(params: Params, ticks: int = 10_000, seed: int = 0, reps: int = 1,
               record_visits: bool = False) -> BaselineStats:
    """Run ``reps`` repetitions one after the other, each a per-tick loop over robot
    objects, for ``ticks`` ticks (or until termination)."""
    p = params
    _check(p)
    ticks = min(int(ticks), p.max_ticks)
    N, K, W = p.n_robots, p.n_areas, p.ci_window
    q_lo, q_hi = (1 + p.ci_level) / 2, (1 - p.ci_level) / 2
    sharing = get_algorithm(p.algorithm).sharing
    exposure = p.estimator == "exposure"
    rates = list(p.rates)
    p0 = [math.exp(-r) for r in rates]
    rnd = random.Random(seed)
    lo0 = p.prior_b / float(gammaincinv(p.prior_a, q_lo))
    hi0 = p.prior_b / float(gammaincinv(p.prior_a, q_hi))

    tot = {"transitions": 0, "events": 0, "ticks": 0}
    visits = [0] * K
    samples = [0] * K
    counts = [0] * (K + 1)
    end_ticks = []
    log = {"area": [], "t_obs": [], "n": []} if record_visits else None

    def ci(rb, k):
        a, b = rb.a[k], rb.b[k]
        rb.lo[k] = b / float(gammaincinv(a, q_lo))
        rb.hi[k] = b / float(gammaincinv(a, q_hi))

    def opinion(rb):
        best, best_mode = UNDECIDED, -math.inf
        for k in range(K):
            lk = rb.lo[k]
            if all(lk > rb.hi[j] for j in range(K) if j != k):
                m = rb.b[k] / (rb.a[k] + 1.0)
                if m > best_mode:
                    best, best_mode = k, m
        changed = best != rb.op
        rb.op = best
        return changed

    def push(rb, k, x, n=1.0):
        ring = rb.ring[k]
        rb.a[k] += n
        rb.b[k] += x
        if W:
            ring.append((x, n))
            if len(ring) > W:
                x_old, n_old = ring.popleft()
                rb.a[k] = max(rb.a[k] - n_old, p.prior_a)
                rb.b[k] = max(rb.b[k] - x_old, p.prior_b)

    t0 = time.perf_counter()
    for rep in range(reps):
        robots = [_Robot(i, K, p, lo0, hi0, rnd.randint(1, p.init_wait_max)) for i in range(N)]
        nesting = list(robots)
        for r in robots:
            r.heard = {j.i: UNDECIDED for j in robots if j is not r}
        t, stopped = 0, False
        for t in range(ticks):
            if t % p.record_every == 0:
                _ = [r.op for r in robots].count(UNDECIDED)
            buckets = ([], [], [], [])
            for r in robots:
                r.timer -= 1
                if r.timer == 0:
                    buckets[r.state].append(r)
            changed = False
            if buckets[0] or buckets[1] or buckets[2] or buckets[3]:
                tot["transitions"] += sum(map(len, buckets))
                for r in buckets[NEST]:                       # end of Nesting: choose, leave
                    nesting.remove(r)
                    if min(r.own) < p.warmup_samples:
                        m = min(r.own)
                        tgt = rnd.choice([k for k in range(K) if r.own[k] == m])
                    else:
                        votes = [0] * K
                        n_ballots = 0
                        for o in r.heard.values():
                            if o >= 0 and (p.message_loss == 0 or rnd.random() >= p.message_loss):
                                votes[o] += 1
                                n_ballots += 1
                        if r.op >= 0:
                            votes[r.op] += 1
                        top = max(votes)
                        tgt = rnd.choice([k for k in range(K) if votes[k] == top])
                        if p.vote_adopt and n_ballots and r.op != tgt:
                            r.op = tgt
                            changed = True
                    r.target = tgt
                    r.heard = {}
                    r.state, r.timer = LEAVE, p.travel_ticks
                for r in buckets[MEAS]:                       # end of Measuring: update belief
                    k = r.target
                    visits[k] += 1
                    if log is not None:
                        log["area"].append(k); log["t_obs"].append(r.t_obs); log["n"].append(r.visit_n)
                    if exposure:
                        push(r, k, float(r.t_obs), float(r.visit_n))
                    if exposure or r.visit_n:
                        ci(r, k)
                        changed |= opinion(r)
                    r.state, r.timer = RET, p.travel_ticks
                for r in buckets[LEAVE]:                      # arrival: fix t_obs
                    r.t_obs = max(1, math.ceil(p.obs_factor * r.hi[r.target]))
                    r.visit_n = 0
                    r.last_ev = t
                    r.state, r.timer = MEAS, r.t_obs
                for r in buckets[RET]:                        # home: share, t_diss, broadcast
                    if sharing:
                        others = [o for o in nesting if o not in buckets[RET]
                                  and (p.message_loss == 0 or rnd.random() >= p.message_loss)]
                        if others:
                            w = p.share_weight
                            for k in range(K):
                                ab = sum(o.a[k] for o in others) / len(others)
                                bb = sum(o.b[k] for o in others) / len(others)
                                r.a[k] = (1 - w) * r.a[k] + w * ab
                                r.b[k] = (1 - w) * r.b[k] + w * bb
                                ci(r, k)
                            changed |= opinion(r)
                    widths = [r.hi[k] - r.lo[k] for k in range(K)]
                    wd = widths[r.op] if (p.diss_width == "opinion" and r.op >= 0) else max(widths)
                    wd /= p.time_scale
                    r.state = NEST
                    r.timer = max(1, math.ceil(min(p.c_diss / (wd + p.diss_offset), p.t_diss_max)))
                    r.bop = r.op
                    for o in nesting:
                        o.heard[r.i] = r.bop
                        r.heard[o.i] = o.bop
                    nesting.append(r)
            for k in range(K):                                # hazard events of this tick
                c = _poisson(rnd, rates[k], p0[k])
                if c:
                    for r in robots:
                        if r.state == MEAS and r.target == k:
                            if not exposure:
                                push(r, k, float(t - r.last_ev))
                                for _ in range(c - 1):
                                    push(r, k, 0.0)
                            samples[k] += c
                            r.last_ev = t
                            r.visit_n += c
                            r.own[k] += c
                            tot["events"] += c
            if changed and p.termination != "none":
                ops = [r.op for r in robots]
                if p.termination == "consensus":
                    stop = ops[0] >= 0 and ops.count(ops[0]) == N
                else:
                    stop = UNDECIDED not in ops
                if stop:
                    stopped = True
                    break
        end_ticks.append(t if stopped else ticks)
        tot["ticks"] = max(tot["ticks"], t + 1)
        for r in robots:
            counts[r.op if r.op >= 0 else K] += 1
    wall = time.perf_counter() - t0
    return BaselineStats(
        impl="python", reps=reps, n_robots=N, ticks=tot["ticks"], wall_s=wall,
        transitions=tot["transitions"], events_observed=tot["events"], visits=np.array(visits),
        samples=np.array(samples), counts=np.array(counts), end_ticks=np.array(end_ticks),
        visit_log=({k: np.asarray(v, np.int64) for k, v in log.items()} if log is not None else None))
