"""Belief per robot and area: InvGamma(a, b) on the mean interarrival time, its
credible interval, the sliding window, and the opinion rule (docs/model.md, "Belief",
"Opinion")."""

import math

from .. import codes
from .jit import leaf, step

from . import paths
from .choice import separated, widest
from .quantile import credible_interval


@step
def refresh_interval(st, r, i, k, tab, kp):
    """Recompute (lo, hi) of robot i, area k from its (a, b), and (sep_lo, sep_hi) at
    separation_level when that differs from ci_level (``tab`` rows 2-3; otherwise
    sep_lo, sep_hi are lo, hi themselves and no second quantile is computed)."""
    lo, hi = credible_interval(st.a[r, i, k], st.b[r, i, k], tab, kp.p_hi, kp.p_lo)
    st.lo[r, i, k] = lo
    st.hi[r, i, k] = hi
    if kp.sep_distinct:
        lo, hi = credible_interval(st.a[r, i, k], st.b[r, i, k], tab[2:], kp.sep_p_hi, kp.sep_p_lo)
        st.sep_lo[r, i, k] = lo
        st.sep_hi[r, i, k] = hi
    if kp.paths_on:  # paths.py: the intervals of the paths holding segment k
        paths.refresh_segment(st, r, i, k, tab, kp)


@step
def reset_to_prior(st, r, i, tab, kp):
    """Every belief at the prior (all set before any interval: a path's reads them all)."""
    for k in range(kp.n_areas):
        st.a[r, i, k] = kp.prior_a
        st.b[r, i, k] = kp.prior_b
    for k in range(kp.n_areas):
        refresh_interval(st, r, i, k, tab, kp)


@step
def add_to_window(st, r, i, k, a, b, dn, dx, kp):
    """Add one sample (or one exposure visit) contributing (dn, dx) to (a, b).

    With ``forget`` > 0 the belief first decays towards the prior (an extension, not the
    paper). The sample enters first; if the ring was full, the oldest leaves the belief,
    with floors at the prior. Returns the new (a, b)."""
    if kp.forget > 0.0:
        a = kp.prior_a + (1.0 - kp.forget) * (a - kp.prior_a)
        b = kp.prior_b + (1.0 - kp.forget) * (b - kp.prior_b)
    a += dn
    b += dx
    w = kp.ci_window
    if w > 0:
        h = st.ring_head[r, i, k]
        if st.ring_len[r, i, k] == w:
            a = max(a - st.ring_dn[r, i, k, h], kp.prior_a)
            b = max(b - st.ring_dx[r, i, k, h], kp.prior_b)
        else:
            st.ring_len[r, i, k] += 1
        st.ring_dn[r, i, k, h] = dn
        st.ring_dx[r, i, k, h] = dx
        st.ring_head[r, i, k] = (h + 1) % w
    return a, b


@step
def opinion_of(st, r, i, n_areas):
    """The area whose lo exceeds every other area's hi (intervals at separation_level);
    codes.UNDECIDED if none. At most one area can be so separated. (Once separated it is also the area
    with the highest mode b/(a+1) whenever each mode lies inside its interval, which at
    level 0.95 holds for every a > 0.13; below level 0.5 and a < 3.4 it need not.)"""
    return separated(st.sep_lo[r, i], st.sep_hi[r, i], n_areas)


@step
def widest_interval(st, r, i, n_areas):
    return widest(st.lo[r, i], st.hi[r, i], n_areas)


@step
def dissemination_time(st, r, i, kp):
    """t_diss = max(1, ceil(min(c_diss / (w / time_scale + diss_offset), t_diss_max))), w the
    widest interval (diss_width max) or the opinion's (opinion; the widest when undecided)."""
    op = st.opinion[r, i]
    if kp.paths_on:  # paths.py: the opinion path's interval, or the widest path's
        if kp.diss_width == codes.DISS_OPINION and op >= 0:
            width = st.opt_hi[r, i, op] - st.opt_lo[r, i, op]
        else:
            width = paths.widest(st, r, i, kp)
    elif kp.diss_width == codes.DISS_OPINION and op >= 0:
        width = st.hi[r, i, op] - st.lo[r, i, op]
    else:
        width = widest_interval(st, r, i, kp.n_areas)
    return ceil_ticks(min(kp.c_diss / (width / kp.time_scale + kp.diss_offset),
                          float(kp.t_diss_max)), kp.tick_cap)


@step
def set_opinion(st, r, i, new, n_options):
    """Set robot i's opinion, keeping the per-opinion counts (``n_options``: the slot of
    the undecided); True if it changed."""
    old = st.opinion[r, i]
    if new == old:
        return False
    st.cnt[r, old if old >= 0 else n_options] -= 1
    st.cnt[r, new if new >= 0 else n_options] += 1
    st.opinion[r, i] = new
    return True


@leaf
def ceil_ticks(x, cap):
    """max(1, ceil(x)) clamped to ``cap`` (durations past the horizon are all alike)."""
    if not x < cap:
        return cap
    d = int(math.ceil(x))
    return d if d > 1 else 1
