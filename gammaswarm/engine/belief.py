"""Belief per robot and area: InvGamma(a, b) on the mean interarrival time, its
credible interval, the sliding window, and the opinion rule (docs/model.md, "Belief",
"Opinion")."""

import math

from .jit import step

from .quantile import credible_interval


@step
def refresh_interval(st, r, i, k, tab, kp):
    """Recompute (lo, hi) of robot i, area k from its (a, b)."""
    lo, hi = credible_interval(st.a[r, i, k], st.b[r, i, k], tab, kp.p_hi, kp.p_lo)
    st.lo[r, i, k] = lo
    st.hi[r, i, k] = hi


@step
def reset_to_prior(st, r, i, tab, kp):
    for k in range(kp.n_areas):
        st.a[r, i, k] = kp.prior_a
        st.b[r, i, k] = kp.prior_b
        refresh_interval(st, r, i, k, tab, kp)


@step
def add_to_window(st, r, i, k, a, b, dn, dx, kp):
    """Add one sample (or one exposure visit) contributing (dn, dx) to (a, b).

    The sample enters first; if the ring was full, the oldest leaves the belief, with
    floors at the prior. Returns the new (a, b)."""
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
    """The area with the highest mode b/(a+1) whose lo exceeds every other area's hi; -1 if none."""
    best = 0
    best_mode = st.b[r, i, 0] / (st.a[r, i, 0] + 1.0)
    for k in range(1, n_areas):
        mode = st.b[r, i, k] / (st.a[r, i, k] + 1.0)
        if mode > best_mode:
            best, best_mode = k, mode
    lo = st.lo[r, i, best]
    for k in range(n_areas):
        if k != best and not lo > st.hi[r, i, k]:
            return -1
    return best


@step
def widest_interval(st, r, i, n_areas):
    w = 0.0
    for k in range(n_areas):
        w = max(w, st.hi[r, i, k] - st.lo[r, i, k])
    return w


@step
def dissemination_time(st, r, i, kp):
    """t_diss = max(1, ceil(min(c_diss / (w / time_scale + diss_offset), t_diss_max))), w the
    widest interval (diss_width max) or the opinion's (opinion; the widest when undecided)."""
    op = st.opinion[r, i]
    if kp.diss_width == 1 and op >= 0:
        width = st.hi[r, i, op] - st.lo[r, i, op]
    else:
        width = widest_interval(st, r, i, kp.n_areas)
    return ceil_ticks(min(kp.c_diss / (width / kp.time_scale + kp.diss_offset),
                          float(kp.t_diss_max)), kp.tick_cap)


@step
def set_opinion(st, r, i, new, n_areas):
    """Set robot i's opinion, keeping the per-opinion counts; True if it changed."""
    old = st.opinion[r, i]
    if new == old:
        return False
    st.cnt[r, old if old >= 0 else n_areas] -= 1
    st.cnt[r, new if new >= 0 else n_areas] += 1
    st.opinion[r, i] = new
    return True


@step
def ceil_ticks(x, cap):
    """max(1, ceil(x)) clamped to ``cap`` (durations past the horizon are all alike)."""
    if not x < cap:
        return cap
    d = int(math.ceil(x))
    return d if d > 1 else 1
