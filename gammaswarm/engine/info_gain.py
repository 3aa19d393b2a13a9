"""Information-driven sampling, ``target_rule = "info_gain"`` (docs/model.md, "Robots at
risk: information-gain sampling").

After warm-up, a robot that is undecided itself, or whose vote has no unique winner,
visits the area whose planned visit is expected to lower most its approximate
probability of being wrong about which area is safest:

* ln(theta_k) is taken as normal with mean ``mu_k = ln(b_k / a_k)`` and variance
  ``1 / a_k`` (the large-sample form of InvGamma(a, b));
* the leader L has the largest ``mu``; ``P_wrong = sum_{j != L} Phi(-(mu_L - mu_j) /
  sqrt(1/a_L + 1/a_j))``;
* a visit to area k lasts ``t_obs_k = max(1, ceil(obs_factor * hi_k))`` and is expected
  to bring ``n_k = t_obs_k * a_k / b_k`` events (the predictive mean); it leaves ``mu_k``
  as it is and raises ``a_k`` to ``a_k + n_k``;
* the gain of area k is ``P_wrong`` now minus ``P_wrong`` after that visit; the target
  is the largest gain, exact ties uniformly at random.
"""

import math

from .. import codes
from .belief import ceil_ticks
from .choice import argmax_random
from .jit import leaf

_SQRT1_2 = 1.0 / math.sqrt(2.0)


@leaf
def choose(a, b, hi, opinion, tally, r, i, K, obs_factor, tick_cap, scratch, rng):
    """The info-gain target of robot i of repetition r (the state's whole arrays; one leaf
    function, cheap to compile), or codes.NO_AREA when the vote decides: the robot is
    decided and its tally (own ballot included) has a unique maximum."""
    if opinion[r, i] >= 0:
        top = tally[0]
        ties = 1
        for k in range(1, K):
            if tally[k] > top:
                top, ties = tally[k], 1
            elif tally[k] == top:
                ties += 1
        if ties == 1:
            return codes.NO_AREA
    lead = 0
    for k in range(1, K):  # the largest mu = ln(b/a); ties: the lowest index
        if math.log(b[r, i, k] / a[r, i, k]) > math.log(b[r, i, lead] / a[r, i, lead]):
            lead = k
    mu_lead = math.log(b[r, i, lead] / a[r, i, lead])
    gains = scratch[r, 0]
    now = 0.0
    for v in range(-1, K):  # v = -1: P_wrong now; v = k: after the planned visit to k
        a_v = 0.0
        if v >= 0:
            n = ceil_ticks(obs_factor * hi[r, i, v], tick_cap) * a[r, i, v] / b[r, i, v]
            a_v = a[r, i, v] + n
        a_lead = a_v if v == lead else a[r, i, lead]
        total = 0.0
        for j in range(K):
            if j != lead:
                a_j = a_v if v == j else a[r, i, j]
                z = (mu_lead - math.log(b[r, i, j] / a[r, i, j])) / math.sqrt(1.0 / a_lead + 1.0 / a_j)
                total += 0.5 * math.erfc(z * _SQRT1_2)
        if v < 0:
            now = total
        else:
            gains[v] = now - total
    return argmax_random(gains, K, rng[r])
