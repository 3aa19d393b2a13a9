"""The nest: who hears whom, and the belief sums used by sharing.

Vote tallies without pair scans. Robot i nesting during [s_i, e_i) hears every robot
whose stay overlaps: those nesting when i arrives (``occ``, counts by broadcast
opinion) and those arriving before i leaves (``entries``, cumulative counts). On
arrival i stores ``tally_base = occ - entries``; on leaving, ``tally_base + entries`` is
one ballot per overlapping stay. A robot heard in two stays (it left and came back while
i stayed) must count once, with its latest opinion: when it returns, every current nester
that overlapped its previous stay gets that previous ballot removed. That scan runs only
when the robot was away for less than the longest possible stay, which almost never
happens with the paper's constants. Cost: O(K) per arrival and departure.
"""

from . import lists, paths
from .jit import step

from .rng import uniform


@step
def enter(st, r, i, t, op, kp):
    """Robot i starts a nest stay at tick t broadcasting opinion ``op``."""
    prev_op = st.bcast[r, i]
    prev_exit = st.last_exit[r, i]
    if prev_op >= 0 and prev_exit >= 0 and t - prev_exit < kp.max_stay:
        for m in range(st.n_nest[r]):
            j = st.nest_list[r, m]
            if st.nest_start[r, j] < prev_exit:
                st.tally_base[r, j, prev_op] -= 1
    if op >= 0:
        st.entries[r, op] += 1
    for k in range(paths.count(kp)):  # per option
        st.tally_base[r, i, k] = st.occ[r, k] - st.entries[r, k]
    if op >= 0:
        st.occ[r, op] += 1
    join(st, r, i, t, op)


@step
def join(st, r, i, t, op):
    """The part of ``enter`` that is all of it at tick 0 (robots undecided, nothing
    broadcast yet, every tally 0): robot i joins the nest list."""
    st.bcast[r, i] = op
    st.nest_start[r, i] = t
    st.n_nest[r] = lists.add(st.nest_list[r], st.list_pos[r], st.n_nest[r], i)


@step
def leave(st, r, i, t, kp, tally):
    """Robot i ends its stay at tick t; ``tally[k]`` gets the distinct ballots it heard."""
    for k in range(paths.count(kp)):  # per option
        tally[k] = st.tally_base[r, i, k] + st.entries[r, k]
    op = st.bcast[r, i]
    if op >= 0:
        st.occ[r, op] -= 1
    st.n_nest[r] = lists.remove(st.nest_list[r], st.list_pos[r], st.n_nest[r], i)
    st.last_exit[r, i] = t
    if kp.sharing:
        _sums_remove(st, r, i, kp.n_units)


# ----- belief sums over nesting robots (dmmd_sharing) ---------------------------------

@step
def defer_sum(st, r, i, t):
    """Robot i arrived at tick t: it joins the sums once tick t's arrivals are done
    (robots arriving in the same tick do not share with each other)."""
    st.pending[r, st.n_pending[r]] = i
    st.n_pending[r] += 1
    st.pending_tick[r] = t


@step
def flush_pending(st, r, n_units):
    for m in range(st.n_pending[r]):
        i = st.pending[r, m]
        for k in range(n_units):
            st.sum_a[r, k] += st.a[r, i, k]
            st.sum_b[r, k] += st.b[r, i, k]
        st.in_sums[r, i] = 1
        st.n_sums[r] += 1
    st.n_pending[r] = 0


@step
def _sums_remove(st, r, i, n_units):
    if st.in_sums[r, i] == 0:
        return
    st.in_sums[r, i] = 0
    st.n_sums[r] -= 1
    for k in range(n_units):
        if st.n_sums[r] == 0:  # empty nest: drop accumulated rounding
            st.sum_a[r, k] = 0.0
            st.sum_b[r, k] = 0.0
        else:
            st.sum_a[r, k] -= st.a[r, i, k]
            st.sum_b[r, k] -= st.b[r, i, k]


@step
def share(st, r, i, kp):
    """dmmd_sharing: robot i, arriving, moves its (a, b) towards the nest mean.

    The mean is over robots nesting since before this tick; with message_loss each of
    their beliefs is lost independently. Returns True if the belief changed."""
    n = st.n_sums[r]
    if n == 0:
        return False
    K = kp.n_units  # the beliefs: per area, or per (area, cue) with cues
    w = kp.share_weight
    if kp.message_loss > 0.0:
        got = 0
        acc_a = st.scratch_f[r, 0]
        acc_b = st.scratch_f[r, 1]
        for k in range(K):
            acc_a[k] = 0.0
            acc_b[k] = 0.0
        for m in range(st.n_nest[r]):
            j = st.nest_list[r, m]
            if st.in_sums[r, j] == 1 and uniform(st.rng[r]) >= kp.message_loss:
                got += 1
                for k in range(K):
                    acc_a[k] += st.a[r, j, k]
                    acc_b[k] += st.b[r, j, k]
        if got == 0:
            return False
        for k in range(K):
            st.a[r, i, k] = (1.0 - w) * st.a[r, i, k] + w * acc_a[k] / got
            st.b[r, i, k] = (1.0 - w) * st.b[r, i, k] + w * acc_b[k] / got
        return True
    for k in range(K):
        st.a[r, i, k] = (1.0 - w) * st.a[r, i, k] + w * st.sum_a[r, k] / n
        st.b[r, i, k] = (1.0 - w) * st.b[r, i, k] + w * st.sum_b[r, k] / n
    return True
