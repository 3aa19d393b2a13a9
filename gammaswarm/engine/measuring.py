"""Visits to an area: arrival, the events a visitor sees, departure."""

from .jit import step

from . import events, lists
from .belief import add_to_window
from .heap import MEASURING

INTERARRIVAL = 0


@step
def start_visit(st, out, r, i, k, t, t_obs, kp):
    """Robot i starts Measuring area k at tick t for t_obs ticks."""
    n = st.n_meas[r, k]
    st.n_meas[r, k] = lists.add(st.meas_list[r, k], st.list_pos[r], n, i)
    if n == 0:
        events.start(st, r, k, t, kp)
    st.phase[r, i] = MEASURING
    st.target[r, i] = k
    st.t_obs[r, i] = t_obs
    st.last_ev[r, i] = t
    st.visit_n[r, i] = 0
    out.sum_t_obs[r] += t_obs
    out.n_t_obs[r] += 1


@step
def end_visit(st, r, i, k):
    st.n_meas[r, k] = lists.remove(st.meas_list[r, k], st.list_pos[r], st.n_meas[r, k], i)


@step
def deliver_event(st, out, r, k, tick, kp):
    """An event at ``tick`` in area k: every robot measuring there takes a sample."""

    bayes = kp.controller == 1 and kp.estimator == INTERARRIVAL
    for m in range(st.n_meas[r, k]):
        i = st.meas_list[r, k, m]
        x = tick - st.last_ev[r, i]
        first = st.visit_n[r, i] == 0
        st.last_ev[r, i] = tick
        st.visit_n[r, i] += 1
        st.own_samples[r, i, k] += 1
        if bayes:
            st.work_a[r, i], st.work_b[r, i] = add_to_window(
                st, r, i, k, st.work_a[r, i], st.work_b[r, i], 1.0, float(x), kp)
        if kp.rec_samples:
            s = out.s_len[r]
            if s < out.s_tick.shape[1]:
                out.s_robot[r, s] = i
                out.s_area[r, s] = k
                out.s_tick[r, s] = tick
                out.s_x[r, s] = x
                out.s_from[r, s] = first
            out.s_len[r] = s + 1
    out.events_observed[r] += st.n_meas[r, k]
    out.samples_area[r, k] += st.n_meas[r, k]
    out.n_changes[r] += st.n_meas[r, k]
