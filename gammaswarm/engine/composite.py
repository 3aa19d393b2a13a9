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
    lambda_u ~ Gamma(a[u], rate b[u]) independently (``a``, ``b``: one robot's beliefs).

    With x_j = w_j a_j / b_j (term j's mean), m = sum x_j and v = sum x_j^2 / a_j, so
    shape = (sum y_j)^2 / sum (y_j^2 / a_j) and rate = shape / m for y = x / max x: the
    same numbers, without squaring m (a prior_b of 1e-200 puts a/b near 1e200)."""
    top = 0.0
    for j in range(n):
        u = units[j]
        top = max(top, weights[j] * (a[u] / b[u]))
    s = 0.0
    q = 0.0
    for j in range(n):
        u = units[j]
        y = weights[j] * (a[u] / b[u]) / top
        s += y
        q += y * y / a[u]
    shape = s * s / q
    return shape, shape / (top * s)


@leaf
def matched_interval(a, b, units, weights, n, tab, p_hi, p_lo):
    """(lo, hi): the equal-tailed interval of 1/h under the matched Gamma (see
    matched_gamma) at the level of ``tab``, ``p_hi`` and ``p_lo`` (quantile.py)."""
    shape, rate = matched_gamma(a, b, units, weights, n)
    return credible_interval(shape, rate, tab, p_hi, p_lo)
