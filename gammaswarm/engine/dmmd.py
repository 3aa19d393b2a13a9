"""The DMMD controller (dmmd, dmmd_sharing, dmmd_high_prior): one function per
transition of Nesting -> Leaving -> Measuring -> Returning -> Nesting.

Each returns the robot's next timer key and whether its opinion changed
(docs/model.md: "Communication and the vote", "Observation time", "Belief sharing",
"Dissemination time")."""

from .. import codes
from .jit import cold, step

from . import cues, explore, feedback, info_gain, nest, paths, sharing, skip
from .adoption import adopt_vote, after_belief_change
from .belief import add_to_window, ceil_ticks, dissemination_time, refresh_interval
from .choice import argmax_random, argmin_random
from .heap import LEAVING, MEASURING, NESTING, RETURNING, make_key
from .measuring import end_visit, start_visit
from .rng import randint, uniform


@cold
def start(st, out, r, i, kp, tab):
    """Tick 0: robot i nests, undecided, at the prior, for a uniform first stay."""
    for u in range(kp.n_units):  # a belief per area, or per (area, cue) with cues
        st.a[r, i, u] = kp.prior_a
        st.b[r, i, u] = kp.prior_b
    for k in range(kp.n_areas):
        if kp.cues:
            cues.refresh(st, r, i, k, tab, kp)
        else:
            refresh_interval(st, r, i, k, tab, kp)
    st.phase[r, i] = NESTING
    # nest.enter(st, r, i, 0, UNDECIDED, kp) at tick 0 is nest.join: the run loop then compiles
    # nest.enter once, for enter_nest
    nest.join(st, r, i, 0, codes.UNDECIDED)
    if kp.sharing:
        nest.defer_sum(st, r, i, 0)
    stay = 1 + randint(st.rng[r], kp.init_wait_max)
    return make_key(stay, NESTING, i, kp.robot_bits)


@step
def leave_nest(st, out, r, i, t, kp, tab, tally):
    """End of Nesting: vote (or warm-up choice) for the area (or path) to visit."""
    K = kp.n_areas
    O = paths.count(kp)  # options: what is voted on
    rng = st.rng[r]
    if kp.explore_visits > 0:
        # explore.py: in the exploration phase, round-robin, no ballot, no skip
        target = explore.target(st, r, i, kp)
        if target != codes.NO_AREA:
            nest.leave(st, r, i, t, kp, tally)
            st.target[r, i] = target
            st.phase[r, i] = LEAVING
            return make_key(t + kp.travel_ticks, LEAVING, i, kp.robot_bits), False
    if kp.skip_margin > 0.0 and skip.skips(st.opinion, st.known, st.lo, st.hi, r, i, K,
                                           kp.warmup_samples, kp.skip_margin):
        # the stay goes on for another t_diss (skip.py; the run loop counts the skip)
        return make_key(t + dissemination_time(st, r, i, kp), NESTING, i, kp.robot_bits), False
    nest.leave(st, r, i, t, kp, tally)
    warm = False
    if kp.cues:  # cues.py: an area's samples over all its cues
        warm = cues.warm(st, r, i, kp)
    else:
        for k in range(K):
            if st.known[r, i, k] < kp.warmup_samples:
                warm = True
    changed = False
    if warm and kp.paths_on:
        target = paths.warm_target(st, r, i, kp, tally)
    elif warm:
        if kp.cues:
            target = argmin_random(st.area_known[r, i], K, rng)
        else:
            target = argmin_random(st.known[r, i], K, rng)
    else:
        if kp.message_loss > 0.0:
            for k in range(O):
                kept = 0
                for _ in range(tally[k]):
                    if uniform(rng) >= kp.message_loss:
                        kept += 1
                tally[k] = kept
        heard = 0
        for k in range(O):
            heard += tally[k]
        own = st.opinion[r, i]
        if own >= 0:
            tally[own] += 1
        gain = codes.NO_AREA  # info_gain.py: an undecided robot's, or a tied vote's, target
        if kp.target_rule == codes.INFO_GAIN:
            gain = info_gain.choose(st.a, st.b, st.hi, st.opinion, tally, r, i, K, kp.obs_factor,
                                    kp.tick_cap, st.scratch_f, st.rng)
        if heard == 0 and own < 0:
            target = randint(rng, O)
        else:
            target = argmax_random(tally, O, rng)
            # adoption needs a ballot from another robot: a vote of one's own opinion
            # alone adopts nothing (under adopt_rule = sticky it would mark a separated
            # opinion as a vote's)
            if kp.vote_adopt and heard > 0:
                changed = adopt_vote(st, r, i, target, kp)
        if gain >= 0:
            target = gain
    if kp.paths_on:  # paths.py: the target is the path's first segment
        paths.begin(st, r, i, target)
        target = kp.path_segs[target, 0]
    st.target[r, i] = target
    st.phase[r, i] = LEAVING
    return make_key(t + kp.travel_ticks, LEAVING, i, kp.robot_bits), changed


@step
def arrive(st, out, r, i, t, kp, tab):
    """End of Leaving: measure for t_obs = obs_factor * hi of the target area."""
    k = st.target[r, i]
    if kp.cues:  # cues.py: the interval with every weight 1, and every cue's working belief
        t_obs = ceil_ticks(kp.obs_factor * cues.t_obs_end(st, r, i, k, tab, kp), kp.tick_cap)
        start_visit(st, out, r, i, k, t, t_obs, kp)
        cues.start_visit(st, r, i, k, t, kp)
        return make_key(t + t_obs, MEASURING, i, kp.robot_bits), False
    t_obs = ceil_ticks(kp.obs_factor * st.hi[r, i, k], kp.tick_cap)
    start_visit(st, out, r, i, k, t, t_obs, kp)
    st.work_a[r, i] = st.a[r, i, k]
    st.work_b[r, i] = st.b[r, i, k]
    return make_key(t + t_obs, MEASURING, i, kp.robot_bits), False


@step
def end_measuring(st, out, r, i, t, kp, tab):
    """End of Measuring: apply the visit's samples to the belief and recompute the opinion."""
    k = st.target[r, i]
    end_visit(st, r, i, k, t, kp)
    st.visits[r, i, k] += 1
    changed = False
    if kp.cues:  # cues.py (feedback is refused with cues)
        if cues.end_visit(st, r, i, k, tab, kp):
            changed = after_belief_change(st, r, i, kp)
        st.phase[r, i] = RETURNING
        return make_key(t + kp.travel_ticks, RETURNING, i, kp.robot_bits), changed
    # feedback.py: a lost measurement changes nothing, a delayed one waits
    if not kp.feedback or feedback.at_once(st, r, i, k, t, kp):
        if kp.estimator == codes.INTERARRIVAL:
            updated = st.visit_n[r, i] > 0
            st.a[r, i, k] = st.work_a[r, i]
            st.b[r, i, k] = st.work_b[r, i]
        else:
            st.a[r, i, k], st.b[r, i, k] = add_to_window(
                st, r, i, k, st.a[r, i, k], st.b[r, i, k], float(st.visit_n[r, i]),
                float(st.t_obs[r, i]), kp)
            updated = True
        if kp.feedback:
            st.known[r, i, k] += st.visit_n[r, i]
        if updated:
            refresh_interval(st, r, i, k, tab, kp)
            changed = after_belief_change(st, r, i, kp)
    if kp.paths_on and paths.next_segment(st, r, i, kp):  # on to the path's next segment
        st.phase[r, i] = LEAVING
        return make_key(t + kp.travel_ticks, LEAVING, i, kp.robot_bits), changed
    st.phase[r, i] = RETURNING
    return make_key(t + kp.travel_ticks, RETURNING, i, kp.robot_bits), changed


@step
def enter_nest(st, out, r, i, t, kp, tab):
    """End of Returning: share beliefs (dmmd_sharing), then disseminate for t_diss."""
    K = kp.n_areas
    changed = False
    if kp.sharing:
        if kp.share_rule == codes.CONFIDENCE:
            shared = sharing.share_confidence(st.a, st.b, st.nest_list, st.n_nest, st.in_sums, r, i,
                                              kp.n_units, kp.prior_a, kp.share_weight, kp.message_loss,
                                              st.rng, st.scratch_f)
        else:
            shared = nest.share(st, r, i, kp)
        if shared:
            for k in range(K):
                if kp.cues:
                    cues.refresh(st, r, i, k, tab, kp)
                else:
                    refresh_interval(st, r, i, k, tab, kp)
            changed = after_belief_change(st, r, i, kp)
    op = st.opinion[r, i]
    t_diss = dissemination_time(st, r, i, kp)
    out.sum_t_diss[r] += t_diss
    out.n_t_diss[r] += 1
    st.phase[r, i] = NESTING
    nest.enter(st, r, i, t, op, kp)
    if kp.sharing:
        nest.defer_sum(st, r, i, t)
    return make_key(t + t_diss, NESTING, i, kp.robot_bits), changed


@step
def apply_due(st, r, i, t, kp, tab):
    """feedback_delay: before robot i's transition at tick t, its measurements due by t,
    oldest first, each a belief change with the opinion recomputed (feedback.py). True if
    the opinion changed."""
    changed = False
    while True:
        j = feedback.next_due(st, r, i, t)
        if j == codes.NO_SLOT:
            break
        k = st.fb_q[r, i, j, feedback.AREA]
        n = st.fb_q[r, i, j, feedback.N]
        a = st.a[r, i, k]
        b = st.b[r, i, k]
        if kp.estimator == codes.INTERARRIVAL:
            for _ in range(n):
                a, b = add_to_window(st, r, i, k, a, b, 1.0, feedback.pop_sample(st, r, i), kp)
        else:
            a, b = add_to_window(st, r, i, k, a, b, float(n),
                                 float(st.fb_q[r, i, j, feedback.T_OBS]), kp)
        st.known[r, i, k] += n
        if n > 0 or kp.estimator != codes.INTERARRIVAL:
            if kp.sharing and st.in_sums[r, i] == 1:
                # a nesting robot (end of its stay, or a skip) is in the nest's belief
                # sums (nest.py): they follow its belief, as its neighbours would hear it
                st.sum_a[r, k] += a - st.a[r, i, k]
                st.sum_b[r, k] += b - st.b[r, i, k]
            st.a[r, i, k] = a
            st.b[r, i, k] = b
            refresh_interval(st, r, i, k, tab, kp)
            changed |= after_belief_change(st, r, i, kp)
    return changed
