"""Hazard events: a Poisson process per area (docs/model.md, "Hazard events").

Event times are drawn in continuous time with exponential gaps and an event at real
time u belongs to tick floor(u). Only areas with robots measuring need a stream: a
Poisson process is memoryless, so an area's stream is (re)started from the tick the
first robot arrives. A process with memory (Weibull interarrivals, changing rates)
lands as another ``event_process`` code here with its own ``start``/``advance``.
"""

import math

from .jit import step

from .rng import exponential

NO_EVENT = 2**62


@step
def start(st, r, k, t, kp):
    """First robot arrives in area k at tick t: draw the next event from time t."""
    st.ev_time[r, k] = t + exponential(st.rng[r], 1.0 / kp.rates[k])
    st.ev_tick[r, k] = int(math.floor(st.ev_time[r, k]))


@step
def advance(st, r, k, kp):
    """The event at ev_time has been handled: draw the next one."""
    st.ev_time[r, k] += exponential(st.rng[r], 1.0 / kp.rates[k])
    st.ev_tick[r, k] = int(math.floor(st.ev_time[r, k]))


@step
def next_event(st, r, n_areas):
    """(tick, area) of the earliest pending event in a watched area; (NO_EVENT, -1) if none."""
    best_t = NO_EVENT
    best_k = -1
    for k in range(n_areas):
        if st.n_meas[r, k] > 0 and st.ev_tick[r, k] < best_t:
            best_t = st.ev_tick[r, k]
            best_k = k
    return best_t, best_k
