"""Confidence-weighted belief sharing, ``share_rule = "confidence"`` (docs/model.md,
"Robots at risk: confidence-weighted sharing"). ``"mean"`` is ``nest.share``.

The confidence of sender j in area k is its evidence beyond the prior,
``c_jk = a_jk - prior_a`` (its samples in the window, plus what it took in by sharing).
The arriving robot i forms, per area, the evidence-weighted nest mean
``abar = sum c_jk a_jk / sum c_jk`` (``bbar`` likewise) and moves towards it by
``lam = share_weight * min(1, cbar / c_ik)``, ``cbar`` the senders' mean evidence:
as far as mean sharing when the nest knows at least as much as i, proportionally less
when it knows less. An area in which no sender has any evidence is left alone.
"""

from .jit import leaf
from .rng import uniform


@leaf
def share_confidence(a, b, nest_list, n_nest, in_sums, r, i, K, prior_a, weight, loss, rng, scratch):
    """Robot i of repetition r, arriving, moves its belief towards the evidence-weighted
    nest mean (the state's whole arrays: one leaf function, cheap to compile). The
    senders are the robots nesting since before this tick (``in_sums``); with message
    ``loss`` each of their beliefs is lost independently (one draw each, as nest.share).
    Returns True if the belief changed."""
    acc = scratch[r]
    for k in range(K):
        acc[0, k] = 0.0   # sum of c
        acc[1, k] = 0.0   # sum of c a
        acc[2, k] = 0.0   # sum of c b
    got = 0
    for m in range(n_nest[r]):
        j = nest_list[r, m]
        if in_sums[r, j] == 1 and (loss == 0.0 or uniform(rng[r]) >= loss):
            got += 1
            for k in range(K):
                c = a[r, j, k] - prior_a
                acc[0, k] += c
                acc[1, k] += c * a[r, j, k]
                acc[2, k] += c * b[r, j, k]
    changed = False
    for k in range(K):
        if acc[0, k] > 0.0:
            c_bar = acc[0, k] / got
            c_own = a[r, i, k] - prior_a
            lam = weight
            if c_own > c_bar:
                lam *= c_bar / c_own
            a[r, i, k] = (1.0 - lam) * a[r, i, k] + lam * acc[1, k] / acc[0, k]
            b[r, i, k] = (1.0 - lam) * b[r, i, k] + lam * acc[2, k] / acc[0, k]
            changed = True
    return changed
