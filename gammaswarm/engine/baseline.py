"""The communication-free baseline controller (docs/model.md, "Baseline").

``base_timer``: one observation timer for every area (SHARED, slot 0 of
``st.base_timer``) or one per area (PER_AREA), each adapted by visits to its own area.
``base_rule``: the 8-16 events test over the last ``base_window`` visits to any area
(POOLED) or over each area's own last ``base_window`` visits (PER_AREA)."""

from .. import codes
from .jit import cold, step

from . import cues, feedback, paths

from .belief import ceil_ticks, set_opinion
from .choice import argmin_random
from .heap import LEAVING, MEASURING, NESTING, RETURNING, make_key
from .measuring import end_visit, start_visit
from .rng import randint


@cold
def start(st, out, r, i, kp, tab):
    for u in range(kp.n_units):
        st.a[r, i, u] = float("nan")
        st.b[r, i, u] = float("nan")
    for k in range(paths.count(kp)):  # one per option (slot 0 when shared)
        st.base_timer[r, i, k] = kp.base_t_obs
    st.phase[r, i] = NESTING
    stay = 1 + randint(st.rng[r], kp.init_wait_max)
    return make_key(stay, NESTING, i, kp.robot_bits)


@step
def leave_nest(st, out, r, i, t, kp, tab, tally):
    """Uniform target, unless visit counts are too unbalanced (per option: paths.py)."""
    K = paths.count(kp)
    v = st.opt_visits[r, i] if kp.paths_on else st.visits[r, i]
    lo = v[0]
    hi = v[0]
    for k in range(1, K):
        lo = min(lo, v[k])
        hi = max(hi, v[k])
    if hi - lo > kp.base_balance:
        target = argmin_random(v, K, st.rng[r])
    else:
        target = randint(st.rng[r], K)
    if kp.paths_on:  # the path's first segment; every segment measured for the same timer
        paths.begin(st, r, i, target)
        target = kp.path_segs[target, 0]
    st.target[r, i] = target
    st.phase[r, i] = LEAVING
    return make_key(t + kp.travel_ticks, LEAVING, i, kp.robot_bits), False


@step
def arrive(st, out, r, i, t, kp, tab):
    k = st.target[r, i]
    j = k
    if kp.paths_on:  # a path's timer (per_area: one per path)
        j = st.option[r, i]
    t_obs = ceil_ticks(st.base_timer[r, i, j if kp.base_timer_rule == codes.TIMER_PER_AREA else 0], kp.tick_cap)
    start_visit(st, out, r, i, k, t, t_obs, kp)
    if kp.cues:
        cues.start_visit(st, r, i, k, t, kp)
    return make_key(t + t_obs, MEASURING, i, kp.robot_bits), False


@step
def end_measuring(st, out, r, i, t, kp, tab):
    """Adapt the timer to the events seen; maybe select an opinion."""
    k = st.target[r, i]
    end_visit(st, r, i, k, t, kp)
    st.visits[r, i, k] += 1
    changed = False
    if kp.paths_on:  # paths.py: the path's events so far; its last segment books the visit
        st.path_n[r, i] += st.visit_n[r, i]
        if paths.next_segment(st, r, i, kp):
            st.phase[r, i] = LEAVING
            return make_key(t + kp.travel_ticks, LEAVING, i, kp.robot_bits), False
        return _end_path(st, r, i, t, kp)
    # feedback.py: a lost measurement changes nothing, a delayed one waits
    if not kp.feedback or feedback.at_once(st, r, i, k, t, kp):
        changed = measurement(st, r, i, k, st.visit_n[r, i], st.t_obs[r, i], kp)
    st.phase[r, i] = RETURNING
    return make_key(t + kp.travel_ticks, RETURNING, i, kp.robot_bits), changed


@step
def _end_path(st, r, i, t, kp):
    """The last segment of a path visit is measured: the visit's measurement is the path's
    events over its segments in t_obs ticks of each (feedback is refused with paths)."""
    changed = measurement(st, r, i, st.option[r, i], st.path_n[r, i], st.t_obs[r, i], kp)
    st.phase[r, i] = RETURNING
    return make_key(t + kp.travel_ticks, RETURNING, i, kp.robot_bits), changed


@step
def apply_due(st, r, i, t, kp, tab):
    """feedback_delay: before robot i's transition at tick t, its measurements due by t,
    oldest first (feedback.py). True if the opinion changed."""
    changed = False
    while True:
        j = feedback.next_due(st, r, i, t)
        if j == codes.NO_SLOT:
            break
        q = st.fb_q[r, i, j]
        changed |= measurement(st, r, i, q[feedback.AREA], q[feedback.N], q[feedback.T_OBS], kp)
    return changed


@step
def measurement(st, r, i, k, n, t_obs, kp):
    """A visit's measurement (n events in t_obs ticks in area k) reaches robot i: adapt
    the timer, book the visit in the histories, maybe select an opinion. Under paths k is
    the path and n its events over all its segments (paths.py)."""
    K = paths.count(kp)
    v = st.opt_visits[r, i] if kp.paths_on else st.visits[r, i]
    j = k if kp.base_timer_rule == codes.TIMER_PER_AREA else 0
    timer = st.base_timer[r, i, j]
    if n > 1:
        timer = max(1.0, timer * (1.0 - 0.01 * n))
    elif n == 1:
        timer *= 1.01
    else:
        timer *= 1.05
    st.base_timer[r, i, j] = timer
    w = kp.base_window
    h = st.bring_head[r, i]
    st.bring_n[r, i, h] = n
    st.bring_head[r, i] = (h + 1) % w
    if st.bring_len[r, i] < w:
        st.bring_len[r, i] += 1
    h = st.aring_head[r, i, k]
    st.aring_n[r, i, k, h] = n
    st.aring_ticks[r, i, k, h] = t_obs
    if kp.cues:  # the visit's weighted events sum_c w_c n_c (cues.py; feedback is refused with cues)
        st.aring_w[r, i, k, h] = st.visit_w[r, i]
    st.aring_head[r, i, k] = (h + 1) % w
    if st.aring_len[r, i, k] < w:
        st.aring_len[r, i, k] += 1
    changed = False
    ready = True
    for kk in range(K):
        if v[kk] < kp.base_min_visits:
            ready = False
    if ready:
        if kp.base_rule == codes.RULE_PER_AREA:
            ok = True
            for kk in range(K):
                ev = 0
                for m in range(st.aring_len[r, i, kk]):
                    ev += st.aring_n[r, i, kk, m]
                if not kp.base_events_lo <= ev <= kp.base_events_hi:
                    ok = False
        else:
            ev = 0
            for m in range(st.bring_len[r, i]):
                ev += st.bring_n[r, i, m]
            ok = kp.base_events_lo <= ev <= kp.base_events_hi
        if ok:
            best = codes.UNDECIDED
            best_rate = 0.0
            for kk in range(K):
                e = 0
                ticks = 0
                for m in range(st.aring_len[r, i, kk]):
                    e += st.aring_n[r, i, kk, m]
                    ticks += st.aring_ticks[r, i, kk, m]
                rate = e / ticks
                if kp.cues:  # weighted counts per tick, sum_c w_c n_c / t
                    rate = cues.weighted_events(st, r, i, kk) / ticks
                if best < 0 or rate < best_rate:
                    best, best_rate = kk, rate
            changed = set_opinion(st, r, i, best, K)
    return changed


@step
def enter_nest(st, out, r, i, t, kp, tab):
    st.phase[r, i] = NESTING
    stay = 1 + randint(st.rng[r], kp.init_wait_max)
    return make_key(t + stay, NESTING, i, kp.robot_bits), False
