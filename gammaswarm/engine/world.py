"""The hazard world: every area's event process, from tick 0, watched or not
(docs/model.md, "Hazard events").

Each area k has its own random stream (``State.w_rng[r, k]``, seeded from (seed, rep, k)
alone, gammaswarm/seeding.py), so the world a repetition faces is the same for every
algorithm and design point with the same world parameters. Event times are continuous;
an event at real time u belongs to tick floor(u). Gaps are exponential (``hazard =
poisson``) or Weibull(beta, theta) with theta = 1 / (rate * Gamma(1 + 1/beta)), so the
mean gap is 1/rate (``hazard = weibull``; an ordinary renewal process started at tick 0).

``rate_changes`` rows ``[tick, rates..]`` are applied lazily but exactly: before an
event at or after a change tick is handed out, the change is made and every area's
pending gap is redrawn from the change tick with the new rate (memorylessness makes this
exact for Poisson; for Weibull it restarts the renewal at the change).

The run loop asks :func:`next_event` for the earliest event and calls :func:`advance`
once it has delivered it. Controllers never draw hazard events.
"""

import math

from .. import codes
from .jit import cold, leaf, step
from .rng import uniform

NO_EVENT = 2**62
_NO_EVENT_F = float(2**62)


@leaf
def gap(s, rate, hazard, inv_shape, gamma_factor):
    """One interarrival gap of a process with the given mean rate (real ticks)."""
    e = -math.log1p(-uniform(s))
    if hazard == codes.WEIBULL:
        return e ** inv_shape * (1.0 / (rate * gamma_factor))
    return e * (1.0 / rate)


@leaf
def tick_of(u):
    """floor(u), or NO_EVENT for a time past any possible horizon (no int64 overflow)."""
    if u < _NO_EVENT_F:
        return int(math.floor(u))
    return NO_EVENT


@step
def _draw(st, r, k, origin, kp):
    """Area k's next event: one gap after real time ``origin``."""
    u = origin + gap(st.w_rng[r, k], st.w_rate[r, k], kp.hazard, kp.inv_shape, kp.gamma_factor)
    st.ev_time[r, k] = u
    st.ev_tick[r, k] = tick_of(u)


@cold
def init(st, r, kp):
    """Tick 0: every area's process starts at the initial rates."""
    st.w_seg[r] = 0
    for k in range(kp.n_units):  # with cues, every (area, cue) process (cues.py)
        st.w_rate[r, k] = kp.rates[k]
        _draw(st, r, k, 0.0, kp)


@step
def advance(st, r, k, kp):
    """The event at ev_time of area k has been delivered: draw the next one."""
    _draw(st, r, k, st.ev_time[r, k], kp)


@step
def _earliest(st, r, n_areas):
    best_t = NO_EVENT
    best_k = codes.NO_AREA
    for k in range(n_areas):
        if st.ev_tick[r, k] < best_t:
            best_t = st.ev_tick[r, k]
            best_k = k
    return best_t, best_k


@step
def next_event(st, r, kp):
    """(tick, area) of the world's earliest pending event, ties to the lowest area (with
    cues: (tick, unit), unit k * n_cues + c; rate changes are refused with cues);
    (NO_EVENT, codes.NO_AREA) if none. Rate changes due before it are applied first."""
    best_t, best_k = _earliest(st, r, kp.n_units)
    n_changes = kp.n_rate_changes  # a constant 0 in loops without rate changes (specialise.py),
    # so that the loop below is pruned from them
    while n_changes > 0 and st.w_seg[r] < n_changes and kp.change_ticks[st.w_seg[r]] <= best_t:
        c = st.w_seg[r]
        for k in range(kp.n_areas):
            st.w_rate[r, k] = kp.change_rates[c, k]
            _draw(st, r, k, float(kp.change_ticks[c]), kp)
        st.w_seg[r] = c + 1
        best_t, best_k = _earliest(st, r, kp.n_units)
    return best_t, best_k
