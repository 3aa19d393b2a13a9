"""Confident skipping, ``skip_margin > 0`` (docs/model.md, "Robots at risk: confident
skipping").

At the end of a nest stay, a robot past warm-up whose opinion ``op`` is decided and
whose intervals are separated by more than ``skip_margin`` times the wider of the two,
``lo_op - hi_j > skip_margin * max(hi_op - lo_op, hi_j - lo_j)`` with ``j`` the other
area of highest ``hi``, skips its visit: it stays in the nest for another ``t_diss``
(the same stay goes on: it keeps hearing and being heard, and is not a new arrival for
sharing). Its belief cannot change while it nests, so it skips again at the next check.
"""

from .. import codes
from .jit import leaf


@leaf
def skips(opinion, own_samples, lo, hi, r, i, K, warmup, margin):
    """True if robot i of repetition r skips its visit (the state's whole arrays)."""
    op = opinion[r, i]
    if op < 0:
        return False
    for k in range(K):
        if own_samples[r, i, k] < warmup:
            return False
    j = codes.NO_AREA
    hi_j = 0.0
    for k in range(K):
        if k != op and (j < 0 or hi[r, i, k] > hi_j):
            j, hi_j = k, hi[r, i, k]
    wider = max(hi[r, i, op] - lo[r, i, op], hi_j - lo[r, i, j])
    return lo[r, i, op] - hi_j > margin * wider
