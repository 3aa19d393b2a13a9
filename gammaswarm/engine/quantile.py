"""Quantiles of InvGamma(a, b), the hot spot of the model.

``lo = b / gammaincinv(a, (1+level)/2)`` and ``hi = b / gammaincinv(a, (1-level)/2)``.
The quantile depends on ``a`` only once ``level`` is fixed, and without belief sharing
``a`` is an integer (prior + samples). So :func:`tables` precomputes scipy's exact
``gammaincinv`` for integer ``a`` below ``TABLE_SIZE``; a fractional ``a`` (belief
sharing) is interpolated between them when large, and otherwise goes through
:func:`gammaincinv`, a Halley iteration on the regularized incomplete gamma function
written here (both held to scipy by tests/test_engine_analytic.py). Calling scipy
from a kernel through ``cython_special`` would cost ~600 ns a call and make kernels that
use a ctypes pointer uncacheable.
"""

import functools
import math

import numpy as np
from .jit import leaf

TABLE_SIZE = 4096
INTERP_MIN = 64.0
_EPS = 1e-15


@functools.lru_cache(maxsize=16)
def tables(level: float) -> np.ndarray:
    """[2, TABLE_SIZE]: gammaincinv(a, (1+level)/2) and gammaincinv(a, (1-level)/2) for a = 0..TABLE_SIZE-1."""
    from scipy.special import gammaincinv as ginv

    a = np.arange(TABLE_SIZE, dtype=np.float64)
    out = np.full((2, TABLE_SIZE), np.nan)
    out[0, 1:] = ginv(a[1:], (1 + level) / 2)
    out[1, 1:] = ginv(a[1:], (1 - level) / 2)
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=16)
def run_tables(ci_level: float, separation_level: float) -> np.ndarray:
    """[4, TABLE_SIZE], what a run's kernel gets: rows 0-1 ``tables(ci_level)`` (t_obs,
    t_diss and, by default, the opinion test), rows 2-3 ``tables(separation_level)`` (the
    opinion test when the two levels differ; a copy of rows 0-1, never read, otherwise)."""
    out = np.concatenate([tables(ci_level), tables(separation_level)])
    out.setflags(write=False)
    return out


@leaf
def _log_prefactor(a, x):
    # log(x^a e^-x / Gamma(a))
    return a * math.log(x) - x - math.lgamma(a)


@leaf
def gammainc_pq(a, x):
    """Regularized lower and upper incomplete gamma (P, Q) for a > 0, x >= 0."""
    if x <= 0.0:
        return 0.0, 1.0
    lp = _log_prefactor(a, x)
    if x < a + 1.0:
        # series: P = x^a e^-x / Gamma(a+1) * sum x^n / ((a+1)...(a+n))
        term = 1.0 / a
        total = term
        ap = a
        for _ in range(100000):
            ap += 1.0
            term *= x / ap
            total += term
            if abs(term) < abs(total) * _EPS:
                break
        p = math.exp(lp) * total
        return p, 1.0 - p
    # continued fraction for Q (modified Lentz)
    tiny = 1e-300
    b = x + 1.0 - a
    c = 1.0 / tiny
    d = 1.0 / b
    h = d
    for i in range(1, 100000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        if abs(d) < tiny:
            d = tiny
        c = b + an / c
        if abs(c) < tiny:
            c = tiny
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < _EPS:
            break
    q = math.exp(lp) * h
    return 1.0 - q, q


@leaf
def gammaincinv(a, p):
    """x with P(a, x) = p, for a > 0 and 0 < p < 1 (Halley's method)."""
    # initial guess: Wilson-Hilferty for a >= 1, small-x expansion otherwise
    if a >= 1.0:
        # normal quantile by a rational approximation (only a starting point)
        pp = p if p < 0.5 else 1.0 - p
        t = math.sqrt(-2.0 * math.log(pp))
        z = t - (2.515517 + 0.802853 * t + 0.010328 * t * t) / (
            1.0 + 1.432788 * t + 0.189269 * t * t + 0.001308 * t * t * t)
        if p < 0.5:
            z = -z
        g = 1.0 / (9.0 * a)
        x = a * (1.0 - g + z * math.sqrt(g)) ** 3
        if x <= 0.0:
            x = 0.5 * a * p
    else:
        x = math.exp((math.log(p) + math.lgamma(a + 1.0)) / a)
        if x > 10.0 * (a + 1.0):
            x = a + 1.0
    return halley(a, p, x)


@leaf
def halley(a, p, x):
    """Refine x towards P(a, x) = p by Halley steps. Halley converges cubically, so once
    a step is below 1e-5 x the error left is far below double precision."""
    lga = math.lgamma(a)
    upper = p > 0.5
    target = 1.0 - p if upper else p
    for _ in range(200):
        P, Q = gammainc_pq(a, x)
        f = (target - Q) if upper else (P - target)  # both increasing in x
        dens = math.exp((a - 1.0) * math.log(x) - x - lga)
        if dens == 0.0:
            break
        r = f / dens
        # Halley correction with f''/f' = (a-1)/x - 1
        step = r / (1.0 - 0.5 * min(max(r * ((a - 1.0) / x - 1.0), -1.0), 1.0))
        xn = x - step
        if xn <= 0.0:
            xn = 0.5 * x
        done = abs(xn - x) <= 1e-5 * x
        x = xn
        if done:
            break
    return x


@leaf
def _cubic(tab, row, a):
    """Cubic Lagrange interpolation of tab[row] at non-integer a (nodes floor(a)-1 .. +2)."""
    j = int(math.floor(a))
    t = a - j
    y0, y1, y2, y3 = tab[row, j - 1], tab[row, j], tab[row, j + 1], tab[row, j + 2]
    return (-t * (t - 1.0) * (t - 2.0) / 6.0 * y0 + (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0 * y1
            - (t + 1.0) * t * (t - 2.0) / 2.0 * y2 + (t + 1.0) * t * (t - 1.0) / 6.0 * y3)


@leaf
def inv_quantiles(a, tab, p_hi, p_lo):
    """(gammaincinv(a, p_hi), gammaincinv(a, p_lo)).

    Integer a below TABLE_SIZE: scipy's values from the table. Non-integer a in
    [INTERP_MIN, TABLE_SIZE - 2): cubic interpolation between the table's integers
    (within 1e-9 relative of scipy there: the error falls as a^-3.5; tested). Otherwise
    Halley's method from the interpolated value (one or two steps), or from its own
    start below a = 2 and above the table (belief sharing makes a fractional)."""
    if a >= 1.0 and a < TABLE_SIZE and a == math.floor(a):
        j = int(a)
        return tab[0, j], tab[1, j]
    if a >= INTERP_MIN and a < TABLE_SIZE - 2:
        return _cubic(tab, 0, a), _cubic(tab, 1, a)
    if a >= 2.0 and a < TABLE_SIZE - 2:  # the interpolation is a close start for Halley
        return halley(a, p_hi, _cubic(tab, 0, a)), halley(a, p_lo, _cubic(tab, 1, a))
    return gammaincinv(a, p_hi), gammaincinv(a, p_lo)


@leaf
def credible_interval(a, b, tab, p_hi, p_lo):
    """Equal-tailed interval (lo, hi) of InvGamma(shape a, scale b)."""
    g_hi, g_lo = inv_quantiles(a, tab, p_hi, p_lo)
    return b / g_hi, b / g_lo
