"""Quantiles of InvGamma(a, b), the hot spot of the model.

``lo = b / gammaincinv(a, (1+level)/2)`` and ``hi = b / gammaincinv(a, (1-level)/2)``.
The quantile depends on ``a`` only once ``level`` is fixed, so :func:`tables`
precomputes, per ``ci_level``, scipy's exact ``gammaincinv``:

- at every integer ``a`` below ``TABLE_SIZE``: without belief sharing and with an
  integer ``prior_a``, ``a`` is always one of them, looked up (scipy's value exactly);
- for a fractional ``a`` (belief sharing, a fractional ``prior_a``), a piecewise quintic:
  on ``FINE_MIN <= a < INTERP_MIN`` every octave ``[2^s, 2^(s+1))`` is cut into
  ``FINE_STEPS`` intervals, above ``INTERP_MIN`` the intervals are ``[j, j+1)``; each
  interval stores the coefficients (in ``t``, its position in the interval) of the
  6-point Lagrange polynomial through scipy's values at its nodes ``j-2 .. j+3``, so the
  kernel pays one Horner evaluation per quantile (a few ns; Halley costs ~300).

Every interpolated region is *certified* when its table is built: the polynomials are
compared with scipy at the midpoint of every interval (where the interpolation error
peaks; in the integer region at the first 64 intervals, where it is largest, and every
16th beyond), and a region whose worst error exceeds ``CERTIFY_TOL`` (1e-11, a tenth of
the 1e-10 the engine promises) is flagged off. A fractional ``a`` in a region flagged off,
below ``FINE_MIN`` or beyond the table goes through :func:`gammaincinv`, a Halley
iteration on the regularized incomplete gamma function written here (started from the
cubic interpolation of the integer nodes when ``a >= 2``). tests/test_engine_analytic.py
holds every path to scipy. Calling scipy from a kernel through ``cython_special`` would
cost ~600 ns a call and make kernels that use a ctypes pointer uncacheable.

The table is ``[2, TABLE_COLUMNS]``, row 0 for ``p_hi = (1+level)/2``, row 1 for
``p_lo``: columns ``1 .. TABLE_SIZE-1`` the integer nodes (column 0 unused), then
``6 * N_INTERVALS`` coefficients (interval ``i`` at ``COEF_BASE + 6 i``: the octaves'
intervals first, then those of the integer region), then the certification flags in row
0 (1.0 or 0.0: one per octave, then one for the integer region).
"""

import functools
import math

import numpy as np
from .jit import leaf

TABLE_SIZE = 4096
INTERP_MIN = 64.0              # intervals [j, j+1) from here
INT_MAX = TABLE_SIZE - 3       # the stencil of [j, j+1) reaches node j+3 < TABLE_SIZE
FINE_MIN = 1.0                 # octaves [1, 2), [2, 4), ..., [32, 64)
FINE_OCTAVES = 6
FINE_STEPS = 128               # intervals per octave: step 2^s / 128
FINE_INTERVALS = FINE_OCTAVES * FINE_STEPS
N_INTERVALS = FINE_INTERVALS + INT_MAX - int(INTERP_MIN)
COEF_BASE = TABLE_SIZE
FLAG_BASE = COEF_BASE + 6 * N_INTERVALS
FLAG_INT = FLAG_BASE + FINE_OCTAVES
TABLE_COLUMNS = FLAG_INT + 1
CERTIFY_TOL = 1e-11
#: below this Wilson-Hilferty base (deep lower tail) gammaincinv starts from the small-x form
WH_MIN = 0.2
_EPS = 1e-15

# octave of integer part j < 64, its lower end 2^s and FINE_STEPS / 2^s (exact powers of 2)
_OCTAVE = np.array([0] + [j.bit_length() - 1 for j in range(1, int(INTERP_MIN))], dtype=np.int64)
_OCT_LO = np.array([2.0 ** s for s in _OCTAVE])
_OCT_SCALE = FINE_STEPS / _OCT_LO

# monomial coefficients (in t) of the Lagrange polynomial through nodes at t = -2 .. 3
_FROM_NODES = np.linalg.inv(np.array([[float(o) ** k for k in range(6)] for o in range(-2, 4)]))


def _horner_py(c0, c1, c2, c3, c4, c5, t):
    """The same text serves NumPy arrays (certification) and the kernel (``_horner``)."""
    return c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5))))


_horner = leaf(_horner_py)


def _intervals():
    """Per interval: the columns of its 6 nodes (-2 .. 3 steps from its start) in the
    node list ``a`` (integer nodes first, then every octave's fine grid), its midpoint,
    and its region (octave 0..5, or FINE_OCTAVES for the integer region)."""
    a = [np.arange(TABLE_SIZE, dtype=np.float64)]
    cols, mids, region = [], [], []
    off = np.arange(-2, 4)
    base = TABLE_SIZE
    for s in range(FINE_OCTAVES):          # grid 2^s (1 + n / STEPS), n = -2 .. STEPS + 2
        h = 2.0 ** s / FINE_STEPS
        a.append(2.0 ** s + h * np.arange(-2, FINE_STEPS + 3))
        cols.append(base + 2 + np.arange(FINE_STEPS)[:, None] + off)
        mids.append(2.0 ** s + h * (np.arange(FINE_STEPS) + 0.5))
        region.append(np.full(FINE_STEPS, s))
        base += FINE_STEPS + 5
    start = np.arange(int(INTERP_MIN), INT_MAX)
    cols.append(start[:, None] + off)
    mids.append(start + 0.5)
    region.append(np.full(start.size, FINE_OCTAVES))
    return np.concatenate(a), np.concatenate(cols), np.concatenate(mids), np.concatenate(region)


@functools.lru_cache(maxsize=16)
def tables(level: float, fine: bool = True) -> np.ndarray:
    """The table of ``level`` (module docstring). ``fine=False`` flags every
    interpolated region off, so every fractional a takes the Halley path (the
    benchmarks measure both in one process)."""
    from scipy.special import gammaincinv as ginv

    ps = ((1 + level) / 2, (1 - level) / 2)
    a, cols, mids, region = _intervals()
    # midpoints checked: every fine interval; the integer region's first 64, every 16th after
    j = np.floor(mids)
    check = (region < FINE_OCTAVES) | (j < 128) | ((j - 128) % 16 == 0)
    out = np.full((2, TABLE_COLUMNS), np.nan)
    ok = np.ones(FINE_OCTAVES + 1, dtype=bool)
    for row, p in enumerate(ps):
        y = np.full(a.size, np.nan)
        y[1:] = ginv(a[1:], p)                     # a = 0 is no node
        out[row, 1:TABLE_SIZE] = y[1:TABLE_SIZE]
        coef = y[cols] @ _FROM_NODES.T             # [interval, 6]
        out[row, COEF_BASE:FLAG_BASE] = coef.ravel()
        got = _horner_py(*(coef[check, k] for k in range(6)), 0.5)
        err = np.abs(got / ginv(mids[check], p) - 1.0)
        bad = ~(err < CERTIFY_TOL)                 # a NaN fails too
        ok &= np.bincount(region[check][bad], minlength=FINE_OCTAVES + 1) == 0
    out[:, FLAG_BASE:] = 0.0
    if fine:
        out[0, FLAG_BASE:] = ok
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
        base = 1.0 - g + z * math.sqrt(g)
        if base > WH_MIN:
            x = a * base ** 3
        else:  # deep lower tail, where Wilson-Hilferty is far off: P ~ x^a / Gamma(a+1)
            x = math.exp((math.log(p) + math.lgamma(a + 1.0)) / a)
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
def _poly(tab, c, t):
    """Both rows' quintic of the interval whose coefficients start at column c."""
    return (_horner(tab[0, c], tab[0, c + 1], tab[0, c + 2], tab[0, c + 3], tab[0, c + 4],
                    tab[0, c + 5], t),
            _horner(tab[1, c], tab[1, c + 1], tab[1, c + 2], tab[1, c + 3], tab[1, c + 4],
                    tab[1, c + 5], t))


@leaf
def inv_quantiles(a, tab, p_hi, p_lo):
    """(gammaincinv(a, p_hi), gammaincinv(a, p_lo)).

    Integer a below TABLE_SIZE: scipy's values from the table. Fractional a in a
    certified region (FINE_MIN <= a < INT_MAX): the interval's quintic, within
    CERTIFY_TOL of scipy. Otherwise Halley's method, from the cubic interpolation of the
    integer nodes when 2 <= a < TABLE_SIZE - 2, else from its own start."""
    if a >= 1.0 and a < TABLE_SIZE:
        j = int(a)
        if a == j:
            return tab[0, j], tab[1, j]
        if j < INTERP_MIN:
            s = _OCTAVE[j]
            if tab[0, FLAG_BASE + s] != 0.0:
                u = (a - _OCT_LO[j]) * _OCT_SCALE[j]      # exact: position in the octave
                m = int(u)
                return _poly(tab, COEF_BASE + 6 * (s * FINE_STEPS + m), u - m)
        elif j < INT_MAX and tab[0, FLAG_INT] != 0.0:
            return _poly(tab, COEF_BASE + 6 * (FINE_INTERVALS + j - int(INTERP_MIN)), a - j)
    if a >= 2.0 and a < TABLE_SIZE - 2:  # the interpolation is a close start for Halley
        return halley(a, p_hi, _cubic(tab, 0, a)), halley(a, p_lo, _cubic(tab, 1, a))
    return gammaincinv(a, p_hi), gammaincinv(a, p_lo)


@leaf
def credible_interval(a, b, tab, p_hi, p_lo):
    """Equal-tailed interval (lo, hi) of InvGamma(shape a, scale b)."""
    g_hi, g_lo = inv_quantiles(a, tab, p_hi, p_lo)
    return b / g_hi, b / g_lo
