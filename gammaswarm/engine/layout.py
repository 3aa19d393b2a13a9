"""Kernel inputs: scalar parameters, state buffers and output buffers.

Everything a kernel sees is a plain scalar or array gathered in named tuples, so the
path of a parameter is short: ``Params`` (validated) -> :func:`kernel_params`
(parameters.py) -> kernel. Shapes use R = repetitions, N = robots, K = areas,
W = ring-buffer length, T = timeseries rows, S = sample capacity; U = K * C units
(area, cue) with C cues per area (``cue_rates``; U = K without cues), where beliefs and
the world's processes are per unit (engine/cues.py); O = options (the areas, or the paths
under ``paths``: what opinions, votes and the baseline's per-option rings are indexed by).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from ..codes import NO_TICK, UNDECIDED
from ..outputs import RUN_OUTPUTS
from ..params import Params
from .heap import slots

# the kernel's parameters are declared in parameters.py (which imports no compiled code,
# so that specialise.py can read the switches); here beside the buffers
from .parameters import (CONTROLLER, GROUPS, IMPLEMENTS, KERNEL, LOOP_FIELDS, REFUSES,  # noqa: F401
                         Derived, KernelParams, kernel_params)

State = namedtuple("State", [
    # per robot [R, N]
    "phase",        # int8   heap.NESTING/MEASURING/LEAVING/RETURNING
    "target",       # int64  area being travelled to / measured
    "opinion",      # int64  -1 undecided
    "op_src",       # int8   where the opinion came from (adoption.py: separation or vote)
    "bcast",        # int64  opinion broadcast during the current/last nest stay
    "heap",         # int64  [R, heap.slots(N)] timer keys, a tournament tree (heap.py)
    "t_obs",        # int64  current visit's observation time
    "last_ev",      # int64  arrival tick, then tick of the last event seen this visit
    "visit_n",      # int64  events seen this visit
    "work_a", "work_b",  # float64 belief of the measured area with this visit's samples applied
    "nest_start", "last_exit",  # int64 ticks of the current/last nest stay (-1: none)
    "list_pos",     # int64  position in the nest list or the area's measuring list
    "in_sums",      # int8   1 if included in the nest belief sums (sharing)
    "base_timer",   # float64 [R, N, O] baseline observation timer (slot 0 when shared)
    "bring_n",      # int64 [R, N, Wb] baseline: events of the last visits (any area)
    "bring_len", "bring_head",  # int64 [R, N]
    # per robot and area [R, N, K] (a, b, own_samples, ring_*: per unit [R, N, U])
    "a", "b", "lo", "hi",        # float64 belief and credible interval
    "sep_lo", "sep_hi",          # float64 interval at separation_level (lo, hi themselves if
                                 # separation_level == ci_level)
    "own_samples", "visits",     # int64 events observed / visits completed
    "ring_len", "ring_head",     # int64 ring-buffer fill and next slot
    "tally_base",                # int64 vote tally offset (nest.py)
    "aring_n", "aring_ticks",    # int64 [R, N, K, Wb] baseline per-area last visits
    "aring_len", "aring_head",   # int64 [R, N, K]
    # ring buffers [R, N, K, W]
    "ring_dn", "ring_dx",        # float64 what each buffered sample added to (a, b)
    # the world, per area [R, K] (world.py; per unit [R, U] with cues)
    "ev_time",      # float64 next event time (continuous, real ticks)
    "ev_tick",      # int64 floor(ev_time), world.NO_EVENT when past any horizon
    "w_rate",       # float64 rate in force
    "w_rng",        # uint64 [R, K, 4] each area's own hazard stream
    "w_seg",        # int64 [R] next rate_changes row to apply
    # sensing (sensing.py)
    "s_rng",        # uint64 [R, 4] detection misses and false alarms
    "fa_time", "fa_tick",  # [R] next false alarm (continuous / tick)
    # per area [R, K]
    "n_meas",       # int64 robots measuring there
    "meas_list",    # int64 [R, K, N] those robots
    "occ",          # int64 [R, O] nesting robots per broadcast opinion
    "entries",      # int64 nest entries per broadcast opinion so far (nest.py)
    "sum_a", "sum_b",  # float64 [R, U] sums of (a, b) over nesting robots (sharing)
    # nest [R, N] and per-rep scalars [R]
    "nest_list", "n_nest", "n_sums",
    "pending", "n_pending", "pending_tick",
    "cnt",          # int64 [R, O+1] robots per opinion (last: undecided)
    "rng",          # uint64 [R, 4]
    "scratch_i",    # int64 [R, max(K, O)] vote tally
    "scratch_f",    # float64 [R, 3, U] shared-belief accumulators
    # imperfect feedback (feedback.py); with feedback off, known is own_samples itself
    "known",        # int64 [R, N, K] samples of the measurements applied (warm-up, skip)
    "fb_rng",       # uint64 [R, 4] the feedback stream (seeding.feedback_states)
    "fb_meta",      # int64 [R, N, feedback.COLUMNS] rings' heads and lengths, losses
    "fb_q",         # int64 [R, N, P, 4] pending measurements (due, area, n, t_obs)
    "fb_x",         # float64 [R, N, S] their interarrival samples
    # multi-cue areas (cues.py; [R, N, 1], [R, N, 1, 1] without cues)
    "cue_last",     # int64 [R, N, C] arrival tick, then tick of the cue's last event this visit
    "cue_n",        # int64 [R, N, C] the cue's events this visit
    "cue_wa", "cue_wb",  # float64 [R, N, C] the cue's belief with this visit's samples applied
    "area_known",   # int64 [R, N, K] samples per area over its cues (warm-up)
    "visit_w",      # float64 [R, N] weighted events sum_c w_c n_c this visit (baseline)
    "aring_w",      # float64 [R, N, K, Wb] baseline: weighted events of the last visits per area
    # paths (paths.py); without paths option is target, and opt_* are the areas' own arrays
    "option",       # int64 [R, N] the option (path) being visited
    "seg_pos",      # int64 [R, N] position on it of the segment travelled to / measured
    "path_n",       # int64 [R, N] events seen on this path visit so far (baseline)
    "opt_lo", "opt_hi", "opt_sep_lo", "opt_sep_hi",  # float64 [R, N, O] each path's interval
    "opt_visits",   # int64 [R, N, O] visits completed per option
])

# Robots at risk (failures.py): state and outputs in a tuple of their own, passed only to
# the few sub-steps that need it. Every field of State or Output is carried by every
# inlined sub-step and adds to the run loop's compile time (7 more fields: +14%).
Risk = namedtuple("Risk", [
    "lost_tick",    # int64 [R, N] tick a robot was destroyed, -1 while it lives
    "rng",          # uint64 [R, 4] the risk stream's DAMAGE draws (seeding.risk_states)
    "fail",         # int64 [R, 2, N] breakdowns sorted by (tick, robot): ticks [0], robots [1]
    "n",            # int64 [R, 3] robots alive (ALIVE), breakdowns before max_ticks (N_FAIL),
                    #   index of the next one (NEXT_FAIL)
    "out",          # int64 [R, 2] first tick a robot was lost (FIRST_LOSS; -1: none), visits
                    #   skipped (SKIPS)
    "ts_lost",      # int64 [R, T] robots lost by each timeseries row
])

Output = namedtuple("Output", [
    *(o.name for o in RUN_OUTPUTS),  # [R]: one number per repetition (outputs.py)
    "samples_area",                  # [R, K]
    "ts_tick", "ts_counts", "ts_events", "ts_len",  # [R, T], [R, T, K+1], [R, T], [R]
    "s_robot", "s_area", "s_tick", "s_x", "s_from", "s_len",  # [R, S] ..., [R]
    "e_tick", "e_area", "e_watch", "e_len",  # world events [R, E] ..., [R]
    "tr", "tr_len",                  # trace [R, C, 5]: tick robot phase area opinion; [R]
])


def feedback_room(p: Params) -> tuple[int, int]:
    """First sizes (P, S) of the pending-measurement rings (feedback.py): P at most
    ``feedback.slots_bound(p)``; S a generous guess of the samples pending. A repetition
    that overflows either is run again with both doubled (engine.run_batch)."""
    if p.feedback_delay == 0:
        return 1, 1
    from .feedback import slots_bound

    slots = min(slots_bound(p), 32)
    from ..algorithms import get_algorithm

    interarrival = p.estimator == "interarrival" and get_algorithm(p.algorithm).controller == "dmmd"
    horizon = min(p.feedback_delay, p.max_ticks) + 2 * p.travel_ticks
    samples = int(min(3 * (_top_rate(p) + p.false_alarm_rate) * horizon + 256, 1 << 20)) if interarrival else 1
    return slots, samples


def allocate_state(p: Params, reps: int, rng_states: np.ndarray, world_states: np.ndarray,
                   sense_states: np.ndarray, feedback_states: np.ndarray | None = None,
                   room: tuple[int, int] | None = None) -> State:
    """``feedback_states``: the feedback streams [R, 4] (zeros when None); ``room``: the
    sizes (P, S) of the pending-measurement rings (default ``feedback_room(p)``)."""
    from .feedback import COLUMNS

    R, N, K = reps, p.n_robots, p.n_areas
    C = p.n_cues
    U = K * C  # units (area, cue): beliefs and the world's processes (cues.py)
    O = p.n_options
    W = max(p.ci_window, 1)
    Wb = p.base_window
    i64, f64 = np.int64, np.float64

    def z(*shape, dtype=i64):
        return np.zeros(shape, dtype=dtype)

    P, S = room or feedback_room(p)
    own_samples = z(R, N, U)
    feedback = p.feedback_prob < 1.0 or p.feedback_delay > 0
    if feedback_states is None:
        feedback_states = np.zeros((R, 4), np.uint64)
    lo, hi = z(R, N, K, dtype=f64), z(R, N, K, dtype=f64)
    if p.separation_level != p.ci_level:
        sep_lo, sep_hi = z(R, N, K, dtype=f64), z(R, N, K, dtype=f64)
    else:  # one interval serves both: the opinion test reads lo, hi themselves
        sep_lo, sep_hi = lo, hi
    visits = z(R, N, K)
    if p.paths:
        opt_lo, opt_hi = z(R, N, O, dtype=f64), z(R, N, O, dtype=f64)
        if p.separation_level != p.ci_level:
            opt_sep_lo, opt_sep_hi = z(R, N, O, dtype=f64), z(R, N, O, dtype=f64)
        else:
            opt_sep_lo, opt_sep_hi = opt_lo, opt_hi
        opt_visits = z(R, N, O)
        option, seg_pos, path_n = z(R, N), z(R, N), z(R, N)
    else:  # the areas are the options: nothing of paths.py runs
        opt_lo, opt_hi, opt_sep_lo, opt_sep_hi, opt_visits = lo, hi, sep_lo, sep_hi, visits
        option = seg_pos = path_n = z(1, 1)
    return State(
        phase=z(R, N, dtype=np.int8), target=z(R, N), opinion=np.full((R, N), UNDECIDED, i64),
        op_src=z(R, N, dtype=np.int8),
        bcast=np.full((R, N), UNDECIDED, i64), heap=z(R, slots(N)), t_obs=z(R, N), last_ev=z(R, N),
        visit_n=z(R, N), work_a=z(R, N, dtype=f64), work_b=z(R, N, dtype=f64),
        nest_start=np.full((R, N), NO_TICK, i64), last_exit=np.full((R, N), NO_TICK, i64),
        list_pos=z(R, N), in_sums=z(R, N, dtype=np.int8), base_timer=z(R, N, O, dtype=f64),
        bring_n=z(R, N, Wb), bring_len=z(R, N), bring_head=z(R, N),
        a=z(R, N, U, dtype=f64), b=z(R, N, U, dtype=f64), lo=lo, hi=hi,
        sep_lo=sep_lo, sep_hi=sep_hi, own_samples=own_samples, visits=visits,
        ring_len=z(R, N, U), ring_head=z(R, N, U), tally_base=z(R, N, O),
        aring_n=z(R, N, O, Wb), aring_ticks=z(R, N, O, Wb), aring_len=z(R, N, O),
        aring_head=z(R, N, O),
        ring_dn=z(R, N, U, W, dtype=f64), ring_dx=z(R, N, U, W, dtype=f64),
        ev_time=z(R, U, dtype=f64), ev_tick=z(R, U), w_rate=z(R, U, dtype=f64),
        w_rng=np.array(world_states, dtype=np.uint64, order="C", copy=True), w_seg=z(R),
        s_rng=np.array(sense_states, dtype=np.uint64, order="C", copy=True),
        fa_time=z(R, dtype=f64), fa_tick=z(R),
        n_meas=z(R, K), meas_list=z(R, K, N),
        occ=z(R, O), entries=z(R, O), sum_a=z(R, U, dtype=f64), sum_b=z(R, U, dtype=f64),
        nest_list=z(R, N), n_nest=z(R), n_sums=z(R), pending=z(R, N), n_pending=z(R),
        pending_tick=np.full(R, NO_TICK, i64), cnt=z(R, O + 1), rng=np.array(rng_states, dtype=np.uint64, order="C", copy=True),
        scratch_i=z(R, max(K, O)), scratch_f=z(R, 3, U, dtype=f64),
        known=z(R, N, U) if feedback else own_samples,
        fb_rng=np.array(feedback_states, dtype=np.uint64, order="C", copy=True),
        fb_meta=z(R, N, COLUMNS), fb_q=z(R, N, P, 4), fb_x=z(R, N, S, dtype=f64),
        cue_last=z(R, N, C), cue_n=z(R, N, C), cue_wa=z(R, N, C, dtype=f64), cue_wb=z(R, N, C, dtype=f64),
        area_known=z(R, N, K if p.cues else 1), visit_w=z(R, N, dtype=f64),
        aring_w=z(R, N, K, Wb, dtype=f64) if p.cues else z(R, N, 1, 1, dtype=f64),
        option=option, seg_pos=seg_pos, path_n=path_n, opt_lo=opt_lo, opt_hi=opt_hi,
        opt_sep_lo=opt_sep_lo, opt_sep_hi=opt_sep_hi, opt_visits=opt_visits,
    )


def allocate_risk(p: Params, reps: int, risk) -> Risk:
    """``risk``: (DAMAGE xoshiro states [R, 4], breakdown ticks [R, N], robots [R, N],
    counts [R]) from ``seeding.risk_states`` and ``failures.breakdown_schedule``."""
    R, N, i64 = reps, p.n_robots, np.int64
    return Risk(
        lost_tick=np.full((R, N), NO_TICK, i64),
        rng=np.array(risk[0], dtype=np.uint64, order="C", copy=True),
        fail=np.ascontiguousarray(np.stack([risk[1], risk[2]], axis=1), dtype=i64),
        n=np.ascontiguousarray(np.stack([np.full(R, N, i64), np.asarray(risk[3], i64),
                                         np.zeros(R, i64)], axis=1)),
        out=np.ascontiguousarray(np.stack([np.full(R, NO_TICK, i64), np.zeros(R, i64)], axis=1)),
        ts_lost=np.zeros((R, timeseries_rows(p)), i64),
    )


def timeseries_rows(p: Params) -> int:
    return p.max_ticks // p.record_every + 2


def allocate_output(p: Params, reps: int, sample_capacity: int, event_capacity: int = 0,
                    trace_capacity: int = 0) -> Output:
    R, K, O = reps, p.n_areas, p.n_options
    T = timeseries_rows(p)
    S = sample_capacity
    E = event_capacity
    i64, f64 = np.int64, np.float64
    return Output(
        **{o.name: np.full(R, o.fill, o.dtype) for o in RUN_OUTPUTS},
        samples_area=np.zeros((R, K), i64),
        ts_tick=np.zeros((R, T), i64), ts_counts=np.zeros((R, T, O + 1), i64),
        ts_events=np.zeros((R, T), i64), ts_len=np.zeros(R, i64),
        s_robot=np.zeros((R, S), i64), s_area=np.zeros((R, S), i64), s_tick=np.zeros((R, S), i64),
        s_x=np.zeros((R, S), f64), s_from=np.zeros((R, S), np.bool_), s_len=np.zeros(R, i64),
        e_tick=np.zeros((R, E), i64), e_area=np.zeros((R, E), i64), e_watch=np.zeros((R, E), i64),
        e_len=np.zeros(R, i64),
        tr=np.zeros((R, trace_capacity, 5), i64), tr_len=np.zeros(R, i64),
    )


def _top_rate(p: Params) -> float:
    return max([max(p.rates)] + [max(row[1:]) for row in p.rate_changes])


def sample_capacity_guess(p: Params) -> int:
    """Samples a run is likely to take; a repetition that takes more is rerun with room."""
    horizon = p.max_ticks
    per_tick = p.n_robots * (_top_rate(p) + p.false_alarm_rate) * 0.5
    return int(min(max(1024, 2 * per_tick * horizon), 5_000_000))


def event_capacity_guess(p: Params) -> int:
    """World events a run is likely to have (every area, watched or not); a repetition
    with more is rerun with room."""
    expected = _top_rate(p) * p.n_areas * p.max_ticks
    return int(min(max(1024, 1.5 * expected + 64), 5_000_000))


def trace_changes_bound(p: Params) -> int:
    """The most robot state changes a run can have: a robot's cycle of four changes lasts
    at least 2 * travel_ticks + 2 ticks (every stay and visit at least a tick), and a
    skipping robot (skip_margin > 0) may change state, staying in the nest, every tick."""
    N, T = p.n_robots, p.max_ticks
    if p.skip_margin > 0:
        return N * T
    return 4 * N * (T // (2 * p.travel_ticks + 2) + 1)


def trace_rows_bound(p: Params) -> int:
    """Rows a run's trace may hold: every state change it can have, the world's events
    (their mean plus six standard deviations of a Poisson count) and a loss per robot."""
    events = _top_rate(p) * p.n_areas * p.max_ticks
    return trace_changes_bound(p) + int(events + 6 * math.sqrt(events) + 64) + p.n_robots


def trace_capacity_guess(p: Params) -> int:
    """State changes a run's trace buffer holds at first; a repetition with more is rerun
    with room. Most runs have far fewer changes than the bound: DMMD's visits last
    thousands of ticks (its runs have about 1% of the bound), the baseline's stays and
    visits hundreds (about 1/7: it is rerun, which a short, small traced run pays
    little for)."""
    bound = trace_changes_bound(p)
    return int(min(bound, 4096 + bound // 32))
