"""Composite options (issue 23): an option whose hazard is a weighted sum of rates, each
rate learned by a belief of its own (docs/model.md, "Composite options").

A belief InvGamma(a, b) on a mean interarrival time mu is a Gamma(a, rate b) belief on
the rate lambda = 1/mu (mean a/b, variance a/b^2). An option's hazard
h = sum_j w_j lambda_j (the cues of an area, weights ``cue_weights``; the segments of a
path, weights 1) is taken as the Gamma with the same mean and variance,

    m = sum_j w_j a_j / b_j,   v = sum_j w_j^2 a_j / b_j^2,   h ~ Gamma(m^2 / v, rate m / v),

so 1/h ~ InvGamma(shape m^2/v, scale m/v), and the option's interval is that
InvGamma's equal-tailed credible interval (quantile.py's ``credible_interval``, which
takes the fractional shape). The shape lies between the smallest a_j and sum_j a_j
(Cauchy-Schwarz), so it is never below the prior's shape.

One term of weight 1 is exactly the term's own belief in exact arithmetic, but not in
floating point (``(a/b)^2 / (a/b^2)`` need not round to ``a``): the engine keeps today's
code path for one cue of weight 1 and one-area options, and calls these only when the
"composite" switch group is on. Twin: ``reference.matched_gamma`` and
``reference.matched_interval``.
"""

from .jit import leaf

from .quantile import credible_interval


@leaf
def matched_gamma(a, b, units, weights, n):
    """(shape, rate) of the Gamma matched to h = sum_{j < n} weights[j] * lambda_{units[j]},
    lambda_u ~ Gamma(a[u], rate b[u]) independently (``a``, ``b``: one robot's beliefs)."""
    m = 0.0
    v = 0.0
    for j in range(n):
        u = units[j]
        lam = a[u] / b[u]
        w = weights[j]
        m += w * lam
        v += w * w * lam / b[u]
    return m * m / v, m / v


@leaf
def matched_interval(a, b, units, weights, n, tab, p_hi, p_lo):
    """(lo, hi): the equal-tailed interval of 1/h under the matched Gamma (see
    matched_gamma) at the level of ``tab``, ``p_hi`` and ``p_lo`` (quantile.py)."""
    shape, rate = matched_gamma(a, b, units, weights, n)
    return credible_interval(shape, rate, tab, p_hi, p_lo)
