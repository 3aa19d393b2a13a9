"""Multi-cue areas: ``cue_rates``, ``cue_weights`` (docs/model.md, "Composite options:
multi-cue areas"; issue 23, part 1).

Each (area k, cue c) is a hazard process of its own, a *unit* u = k * n_cues + c: the
world's streams, and a robot's belief (a, b), window ring, samples and the nest's
sharing sums are per unit. Options are still the areas: area k's interval (lo, hi, and
sep_lo, sep_hi) is the moment-matched interval of its hazard h_k = sum_c w_c / mu_kc
(composite.py), and t_obs uses the same interval with every weight 1. A measuring robot
measures each cue as today's single cue: its first sample of cue c runs from its arrival
to the cue's first event, then come the gaps between that cue's events (``cue_last``,
``cue_n``); the samples go into a working copy of the cue's belief (``cue_wa``,
``cue_wb``) applied at the visit's end, as ``work_a``, ``work_b`` are today.

Called only where the "composite" switch group is on (``kp.cues``): with one cue of
weight 1 the loops fold all of this away and run today's code.
"""

from .. import codes
from .jit import step

from .belief import add_to_window
from .composite import matched_interval
from .sensing import book_sample


@step
def refresh(st, r, i, k, tab, kp):
    """Area k's intervals (lo, hi; sep_lo, sep_hi when separation_level differs) from its
    cues' beliefs, moment-matched with the cue weights."""
    lo, hi = matched_interval(st.a[r, i], st.b[r, i], kp.cue_units[k], kp.cue_w, kp.n_cues, tab,
                              kp.p_hi, kp.p_lo)
    st.lo[r, i, k] = lo
    st.hi[r, i, k] = hi
    if kp.sep_distinct:
        lo, hi = matched_interval(st.a[r, i], st.b[r, i], kp.cue_units[k], kp.cue_w, kp.n_cues,
                                  tab[2:], kp.sep_p_hi, kp.sep_p_lo)
        st.sep_lo[r, i, k] = lo
        st.sep_hi[r, i, k] = hi


@step
def t_obs_end(st, r, i, k, tab, kp):
    """The upper end of area k's interval computed with every weight 1 (t_obs aims at one
    event of any cue)."""
    _, hi = matched_interval(st.a[r, i], st.b[r, i], kp.cue_units[k], kp.cue_ones, kp.n_cues, tab,
                             kp.p_hi, kp.p_lo)
    return hi


@step
def start_visit(st, r, i, k, t, kp):
    """Robot i starts measuring area k at tick t: every cue's first sample runs from t."""
    C = kp.n_cues
    for c in range(C):
        u = k * C + c
        st.cue_last[r, i, c] = t
        st.cue_n[r, i, c] = 0
        st.cue_wa[r, i, c] = st.a[r, i, u]
        st.cue_wb[r, i, c] = st.b[r, i, u]
    st.visit_w[r, i] = 0.0


@step
def perceive(st, out, r, i, k, c, tick, kp):
    """Robot i, measuring area k, perceives an event of cue c at ``tick``: one sample of
    that cue, x = tick - arrival for the cue's first, tick - the cue's previous event after."""
    u = k * kp.n_cues + c
    x = tick - st.cue_last[r, i, c]
    first = st.cue_n[r, i, c] == 0
    st.cue_last[r, i, c] = tick
    st.cue_n[r, i, c] += 1
    st.visit_n[r, i] += 1
    st.visit_w[r, i] += kp.cue_w[c]
    st.own_samples[r, i, u] += 1
    st.area_known[r, i, k] += 1
    if kp.controller == codes.DMMD and kp.estimator == codes.INTERARRIVAL:
        st.cue_wa[r, i, c], st.cue_wb[r, i, c] = add_to_window(
            st, r, i, u, st.cue_wa[r, i, c], st.cue_wb[r, i, c], 1.0, float(x), kp)
    book_sample(out, r, i, k, u, tick, x, first, kp)  # the unit: run_batch splits it into area and cue


@step
def deliver(st, out, r, u, tick, kp):
    """A real event of unit u (area u // n_cues, cue u % n_cues) at ``tick``: every robot
    measuring the area perceives it."""
    k = u // kp.n_cues
    c = u - k * kp.n_cues
    n = st.n_meas[r, k]
    out.events_exposed[r] += n
    for m in range(n):
        perceive(st, out, r, st.meas_list[r, k, m], k, c, tick, kp)


@step
def end_visit(st, r, i, k, tab, kp):
    """The visit's measurement enters area k's cue beliefs (interarrival: each cue's
    samples, no change for a cue without events; exposure: (n_c, t_obs) per cue); the
    area's intervals are recomputed if any belief changed. True if one did."""
    C = kp.n_cues
    updated = False
    for c in range(C):
        u = k * C + c
        if kp.estimator == codes.INTERARRIVAL:
            if st.cue_n[r, i, c] > 0:
                st.a[r, i, u] = st.cue_wa[r, i, c]
                st.b[r, i, u] = st.cue_wb[r, i, c]
                updated = True
        else:
            st.a[r, i, u], st.b[r, i, u] = add_to_window(
                st, r, i, u, st.a[r, i, u], st.b[r, i, u], float(st.cue_n[r, i, c]),
                float(st.t_obs[r, i]), kp)
            updated = True
    if updated:
        refresh(st, r, i, k, tab, kp)
    return updated


@step
def warm(st, r, i, kp):
    """Warm-up: robot i has fewer than warmup_samples samples of some area, counted over
    all its cues."""
    for k in range(kp.n_areas):
        if st.area_known[r, i, k] < kp.warmup_samples:
            return True
    return False


@step
def weighted_events(st, r, i, k):
    """Baseline: the weighted events sum_c w_c n_c of robot i's last visits to area k."""
    e = 0.0
    for m in range(st.aring_len[r, i, k]):
        e += st.aring_w[r, i, k, m]
    return e
