"""What a measuring robot perceives of the world (docs/model.md, "Sensing").

Each real event of its area is noticed with probability ``detect_prob``; on top, while
measuring, a robot perceives spurious events as its own Poisson process of rate
``false_alarm_rate``. The draws come from the repetition's sensing stream
(``State.s_rng``), so noisy sensing never shifts the robots' decision draws, and with the
defaults (1, 0) nothing is drawn at all.

False alarms of all measuring robots are one superposed Poisson process of rate
``false_alarm_rate * n`` (n robots measuring), each alarm going to a uniformly chosen
measuring robot. The clock is redrawn from tick t whenever n changes at tick t (exact by
memorylessness: robots start and stop measuring at whole ticks).
"""

from .. import codes
from .jit import step

from . import feedback
from .belief import add_to_window
from .rng import exponential, randint, uniform
from .world import NO_EVENT, tick_of


@step
def perceive(st, out, r, i, k, tick, kp):
    """Robot i, measuring area k, perceives an event at ``tick``: one sample, x = tick - s
    for the visit's first (s = arrival) and tick - previous perceived event afterwards."""
    x = tick - st.last_ev[r, i]
    first = st.visit_n[r, i] == 0
    st.last_ev[r, i] = tick
    st.visit_n[r, i] += 1
    st.own_samples[r, i, k] += 1
    if kp.controller == codes.DMMD and kp.estimator == codes.INTERARRIVAL:
        if not kp.feedback:
            st.work_a[r, i], st.work_b[r, i] = add_to_window(
                st, r, i, k, st.work_a[r, i], st.work_b[r, i], 1.0, float(x), kp)
        elif st.fb_meta[r, i, feedback.NOW_LOST] == 0:  # feedback.py: lost, delayed or now
            if kp.feedback_delay > 0:
                feedback.push_sample(st, r, i, float(x))
            else:
                st.work_a[r, i], st.work_b[r, i] = add_to_window(
                    st, r, i, k, st.work_a[r, i], st.work_b[r, i], 1.0, float(x), kp)
    book_sample(out, r, i, k, k, tick, x, first, kp)


@step
def book_sample(out, r, i, k, unit, tick, x, first, kp):
    """The outputs of one sample x of robot i in area k at ``tick`` (``first``: the
    visit's, or the cue's, first): its row of the samples record (area column ``unit``:
    the area, or under cues the unit that engine.run_batch splits into area and cue) and
    the counts."""
    if kp.rec_samples:
        s = out.s_len[r]
        if s < out.s_tick.shape[1]:
            out.s_robot[r, s] = i
            out.s_area[r, s] = unit
            out.s_tick[r, s] = tick
            out.s_x[r, s] = x
            out.s_from[r, s] = first
        out.s_len[r] = s + 1
    out.events_observed[r] += 1
    out.samples_area[r, k] += 1
    out.n_changes[r] += 1


@step
def n_measuring(st, r, n_areas):
    n = 0
    for k in range(n_areas):
        n += st.n_meas[r, k]
    return n


@step
def restart_alarms(st, r, t, kp):
    """The set of measuring robots changed at tick t: redraw the next false alarm."""
    n = n_measuring(st, r, kp.n_areas)
    if n == 0:
        st.fa_time[r] = float(NO_EVENT)
        st.fa_tick[r] = NO_EVENT
        return
    st.fa_time[r] = t + exponential(st.s_rng[r], 1.0 / (kp.false_alarm_rate * n))
    st.fa_tick[r] = tick_of(st.fa_time[r])


@step
def false_alarm(st, out, r, t, kp):
    """The false alarm of tick t: a uniformly chosen measuring robot perceives an event."""
    K = kp.n_areas
    n = n_measuring(st, r, K)
    j = randint(st.s_rng[r], n)
    for k in range(K):
        if j < st.n_meas[r, k]:
            perceive(st, out, r, st.meas_list[r, k, j], k, t, kp)
            break
        j -= st.n_meas[r, k]
    st.fa_time[r] += exponential(st.s_rng[r], 1.0 / (kp.false_alarm_rate * n))
    st.fa_tick[r] = tick_of(st.fa_time[r])


@step
def deliver_event(st, out, r, k, tick, kp):
    """A real event at ``tick`` in area k: every robot measuring there is exposed to it and
    notices it with probability detect_prob."""
    n = st.n_meas[r, k]
    out.events_exposed[r] += n
    if kp.detect_prob < 1.0:
        for m in range(n):
            if uniform(st.s_rng[r]) < kp.detect_prob:
                perceive(st, out, r, st.meas_list[r, k, m], k, tick, kp)
    else:
        for m in range(n):
            perceive(st, out, r, st.meas_list[r, k, m], k, tick, kp)
