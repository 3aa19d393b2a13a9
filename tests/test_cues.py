"""Multi-cue areas (issue 23, part 1): the moment-matched interval of a weighted sum of
rates (engine/composite.py and its twin), ..."""

import math

import numpy as np
import pytest
from scipy import stats

from gammaswarm import reference
from gammaswarm.engine import composite, quantile


def _engine_interval(a, b, w, level):
    tab = quantile.tables(level)
    units = np.arange(len(a), dtype=np.int64)
    return composite.matched_interval(np.asarray(a, float), np.asarray(b, float), units,
                                      np.asarray(w, float), len(a), tab, (1 + level) / 2,
                                      (1 - level) / 2)


@pytest.mark.parametrize("level", [0.5, 0.95])
@pytest.mark.parametrize("a, b, w", [
    ([2.0, 2.0], [10.0, 40.0], [1.0, 2.0]),
    ([12.0, 3.5, 40.25], [500.0, 90.0, 3000.0], [1.0, 0.5, 3.0]),
    ([7.0], [70.0], [2.5]),
])
def test_matched_interval_is_the_invgamma_of_the_matched_gamma(a, b, w, level):
    """The engine's interval is scipy's InvGamma(m^2/v, scale m/v) interval (to the
    quantile tables' 1e-10), and the twin's too; m and v are the exact mean and variance
    of sum w a/b under independent Gamma(a, rate b) rates."""
    m = sum(wc * ac / bc for wc, ac, bc in zip(w, a, b))
    v = sum(wc * wc * ac / bc ** 2 for wc, ac, bc in zip(w, a, b))
    shape, rate = reference.matched_gamma(a, b, w)
    assert shape == pytest.approx(m * m / v, rel=1e-14) and rate == pytest.approx(m / v, rel=1e-14)
    want = stats.invgamma.ppf([(1 - level) / 2, (1 + level) / 2], m * m / v, scale=m / v)
    lo, hi = _engine_interval(a, b, w, level)
    assert lo == pytest.approx(want[0], rel=1e-10) and hi == pytest.approx(want[1], rel=1e-10)
    lo, hi = reference.matched_interval(a, b, w, level)
    assert lo == pytest.approx(want[0], rel=1e-12) and hi == pytest.approx(want[1], rel=1e-12)
    # the shape lies between the smallest a and the sum of the a's
    assert min(a) * (1 - 1e-12) <= shape <= sum(a) * (1 + 1e-12)


def test_matched_gamma_has_the_sums_mean_and_variance_by_monte_carlo():
    """Monte Carlo of h = sum w lambda, lambda ~ Gamma(a, rate b): its mean and variance
    are the matched Gamma's (4e5 draws: standard errors ~0.2% of the mean, ~0.5% of the
    variance; tolerance 2%), and the matched interval of 1/h covers ~95% of the draws
    (within 1 point: the matching is approximate, not exact, for unequal terms)."""
    rng = np.random.default_rng(12)
    a, b, w = [4.0, 9.0], [2000.0, 30000.0], [1.0, 2.0]
    n = 400_000
    h = sum(wc * rng.gamma(ac, 1.0 / bc, n) for wc, ac, bc in zip(w, a, b))
    shape, rate = reference.matched_gamma(a, b, w)
    assert h.mean() == pytest.approx(shape / rate, rel=0.02)
    assert h.var() == pytest.approx(shape / rate ** 2, rel=0.02)
    lo, hi = _engine_interval(a, b, w, 0.95)
    cover = np.mean((1.0 / h >= lo) & (1.0 / h <= hi))
    assert abs(cover - 0.95) < 0.01


def test_one_cue_of_weight_one_is_the_cue_own_belief():
    """One term of weight 1: shape a and rate b up to rounding, so the interval is the
    belief's own interval (the engine keeps today's code path for it, bit for bit)."""
    a, b = [7.0], [123.0]
    shape, rate = reference.matched_gamma(a, b, [1.0])
    assert shape == pytest.approx(7.0, rel=1e-14) and rate == pytest.approx(123.0, rel=1e-14)
    lo, hi = _engine_interval(a, b, [1.0], 0.95)
    want = reference.credible_interval(7.0, 123.0, 0.95)
    assert lo == pytest.approx(want[0], rel=1e-10) and hi == pytest.approx(want[1], rel=1e-10)
