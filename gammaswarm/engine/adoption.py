"""Where a DMMD robot's opinion comes from, and when it is dropped (docs/model.md,
"Opinion" and "Communication and the vote"; ``adopt_rule``).

An opinion comes from the robot's own intervals separating (``opinion_of``) or, with
``vote_adopt``, from a vote it adopted. ``adopt_rule`` says what a belief change does to
an adopted one:

* ``belief_change`` (BELIEF_CHANGE): every belief change sets the opinion to what the
  intervals say, so an adopted opinion is dropped at the next one unless they separate;
* ``sticky`` (STICKY): a belief change that leaves the intervals unseparated keeps an
  opinion that came from a vote, and retracts only one that came from separation.

``st.op_src`` remembers the source (FROM_SEPARATION or FROM_VOTE); only ``sticky``
reads it.
"""

from .. import codes
from .jit import step

from . import paths
from .belief import opinion_of, set_opinion


@step
def adopt_vote(st, r, i, winner, kp):
    """vote_adopt: the vote's winner becomes robot i's opinion. True if it changed."""
    st.op_src[r, i] = codes.FROM_VOTE
    return set_opinion(st, r, i, winner, paths.count(kp))


@step
def after_belief_change(st, r, i, kp):
    """Robot i's belief changed: set its opinion from the separation test, except that
    under ``sticky`` an opinion from a vote survives unseparated intervals. True if the
    opinion changed."""
    if kp.paths_on:  # paths.py: the separation test over the paths' intervals
        new = paths.opinion(st, r, i, kp)
    else:
        new = opinion_of(st, r, i, kp.n_areas)
    if kp.adopt_rule == codes.STICKY:
        if new < 0 and st.op_src[r, i] == codes.FROM_VOTE:
            return False
        st.op_src[r, i] = codes.FROM_SEPARATION
    return set_opinion(st, r, i, new, paths.count(kp))
