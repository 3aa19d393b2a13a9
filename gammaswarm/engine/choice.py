"""Choosing among options (areas, or paths): extremes with uniformly random tie-breaks,
the option whose interval is separated from every other, the widest interval."""

from .. import codes
from .jit import leaf, step
from .rng import randint


@leaf
def _pick(values, n, rng, sign):
    """Index of the largest of sign*values[:n], ties broken uniformly at random."""
    best = sign * values[0]
    ties = 1
    for k in range(1, n):
        v = sign * values[k]
        if v > best:
            best, ties = v, 1
        elif v == best:
            ties += 1
    pick = randint(rng, ties) if ties > 1 else 0
    for k in range(n):
        if sign * values[k] == best:
            if pick == 0:
                return k
            pick -= 1
    return codes.NO_AREA


@leaf
def argmax_random(values, n, rng):
    return _pick(values, n, rng, 1)


@leaf
def argmin_random(values, n, rng):
    return _pick(values, n, rng, -1)


@step
def separated(lo, hi, n):
    """The option k < n whose lo[k] exceeds every other option's hi; codes.UNDECIDED if
    none (at most one can be)."""
    for k in range(n):
        low = lo[k]
        sep = True
        for j in range(n):
            if j != k and not low > hi[j]:
                sep = False
                break
        if sep:
            return k
    return codes.UNDECIDED


@step
def widest(lo, hi, n):
    """The largest hi[k] - lo[k] over k < n."""
    w = 0.0
    for k in range(n):
        w = max(w, hi[k] - lo[k])
    return w
