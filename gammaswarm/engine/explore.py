"""An exploration phase before DMMD's votes: ``explore_visits`` (docs/model.md,
"Exploration and feedback").

Robot i's first ``explore_visits * K`` completed visits go round-robin over the K areas:
the visit after j completed visits goes to area (s_i + j) mod K, s_i uniform, drawn from
the robot's decision stream when it first leaves the nest. Every visit completed before
it leaves went to the area after the previous one, so the target is the last target + 1
(mod K) for j >= 1. While exploring a robot counts no ballot, adopts nothing, does not
skip and ignores ``target_rule``; everything else (broadcast, belief and opinion after
each visit, sharing, t_diss) is dmmd's.
"""

from .. import codes
from .jit import step

from .rng import randint


@step
def target(st, r, i, kp):
    """Robot i's exploration target as it leaves the nest, or NO_AREA once its phase is
    over."""
    K = kp.n_areas
    done = 0
    for k in range(K):
        done += st.visits[r, i, k]
    if done >= kp.explore_visits * K:
        return codes.NO_AREA
    if done == 0:
        return randint(st.rng[r], K)
    return (st.target[r, i] + 1) % K
