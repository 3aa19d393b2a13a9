"""Visits to an area: arrival and departure (what a visitor perceives: sensing.py)."""

from .jit import step

from . import feedback, lists
from .heap import MEASURING
from .sensing import restart_alarms


@step
def start_visit(st, out, r, i, k, t, t_obs, kp):
    """Robot i starts Measuring area k at tick t for t_obs ticks."""
    st.n_meas[r, k] = lists.add(st.meas_list[r, k], st.list_pos[r], st.n_meas[r, k], i)
    st.phase[r, i] = MEASURING
    st.target[r, i] = k
    st.t_obs[r, i] = t_obs
    st.last_ev[r, i] = t
    st.visit_n[r, i] = 0
    out.sum_t_obs[r] += t_obs
    out.n_t_obs[r] += 1
    if kp.false_alarm_rate > 0.0:
        restart_alarms(st, r, t, kp)
    if kp.feedback:
        feedback.start_visit(st, r, i, kp)


@step
def end_visit(st, r, i, k, t, kp):
    """Robot i stops Measuring area k at tick t."""
    st.n_meas[r, k] = lists.remove(st.meas_list[r, k], st.list_pos[r], st.n_meas[r, k], i)
    if kp.false_alarm_rate > 0.0:
        restart_alarms(st, r, t, kp)
