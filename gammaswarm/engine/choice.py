"""Choosing among areas: extremes with uniformly random tie-breaks."""

from .. import codes
from .jit import leaf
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
