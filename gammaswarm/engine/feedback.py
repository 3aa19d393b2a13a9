"""Imperfect feedback: ``feedback_prob`` and ``feedback_delay`` (docs/model.md,
"Exploration and feedback").

A visit's measurement (DMMD's samples, the baseline's count) reaches its robot with
probability ``feedback_prob``, drawn when the visit begins from the repetition's
feedback stream (``State.fb_rng``, seeding.feedback_states). A lost one changes nothing
of the robot's belief, opinion, timer or history; the visit and its exposure still count.

A measurement that reaches the robot is applied ``feedback_delay`` ticks after its
visit's end, at the robot's first state transition at or after then, before that
transition's own logic (the run loop calls the controller's ``apply_due``). Pending
measurements wait in a ring per robot, ``fb_q[r, i, slot] = (due, area, n, t_obs)``, in
the order of their visits; an interarrival measurement's samples wait in a ring of
their own, ``fb_x[r, i]``, in the order they were perceived. With delay 0 a measurement
is applied at the end of its own visit exactly as without this module.

Per robot, ``fb_meta[r, i]`` holds the rings' heads and lengths, the measurements lost,
whether the current visit's is lost, and whether a ring overflowed (the repetition is
then run again with more room: engine.run_batch).
"""

from .. import codes
from .jit import step

from .rng import uniform

#: columns of State.fb_meta
HEAD, LEN, XHEAD, XLEN, LOST, NOW_LOST, OVER = 0, 1, 2, 3, 4, 5, 6
COLUMNS = 7
#: fields of a pending measurement (State.fb_q)
DUE, AREA, N, T_OBS = 0, 1, 2, 3


def slots_bound(p) -> int:
    """Most measurements one robot can have pending: those whose visits ended within the
    last feedback_delay ticks (a visit cycle is at least two journeys, one tick of
    measuring and one of nesting), and the one just ending."""
    horizon = min(p.feedback_delay, p.max_ticks)
    # under paths each segment is a measurement: one journey and a tick of measuring apart
    cycle = p.travel_ticks + 1 if p.paths else 2 * p.travel_ticks + 2
    return horizon // cycle + 2


@step
def start_visit(st, r, i, kp):
    """A visit begins: draw whether its measurement will be lost."""
    lost = 0
    if kp.feedback_prob < 1.0:
        if uniform(st.fb_rng[r]) >= kp.feedback_prob:
            lost = 1
    st.fb_meta[r, i, NOW_LOST] = lost


@step
def push_sample(st, r, i, x):
    """An interarrival sample of a visit whose measurement is delayed."""
    m = st.fb_meta[r, i]
    cap = st.fb_x.shape[2]
    if m[XLEN] == cap:
        m[OVER] = 1
        return
    st.fb_x[r, i, (m[XHEAD] + m[XLEN]) % cap] = x
    m[XLEN] += 1


@step
def pop_sample(st, r, i):
    m = st.fb_meta[r, i]
    if m[XLEN] == 0:  # only after an overflow, whose repetition is run again
        return 0.0
    x = st.fb_x[r, i, m[XHEAD]]
    m[XHEAD] = (m[XHEAD] + 1) % st.fb_x.shape[2]
    m[XLEN] -= 1
    return x


@step
def at_once(st, r, i, k, t, kp):
    """A visit to area k ends at tick t: True when its measurement is applied now (as
    without feedback); a lost one is counted, a delayed one queued (due t + delay)."""
    m = st.fb_meta[r, i]
    if m[NOW_LOST] != 0:
        m[LOST] += 1
        return False
    if kp.feedback_delay == 0:
        return True
    cap = st.fb_q.shape[2]
    if m[LEN] == cap:
        m[OVER] = 1
        return False
    j = (m[HEAD] + m[LEN]) % cap
    q = st.fb_q[r, i, j]
    q[DUE] = t + kp.feedback_delay
    q[AREA] = k
    q[N] = st.visit_n[r, i]
    q[T_OBS] = st.t_obs[r, i]
    m[LEN] += 1
    return False


@step
def next_due(st, r, i, t):
    """The slot of robot i's oldest pending measurement if it is due at tick t (taken
    off the ring), else NO_SLOT."""
    m = st.fb_meta[r, i]
    if m[LEN] == 0:
        return codes.NO_SLOT
    j = m[HEAD]
    if st.fb_q[r, i, j, DUE] > t:
        return codes.NO_SLOT
    m[HEAD] = (j + 1) % st.fb_q.shape[2]
    m[LEN] -= 1
    return j
