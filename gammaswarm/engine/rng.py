"""xoshiro256** random stream, one per repetition, inside compiled kernels.

The state is a ``uint64[4]`` view (one row of ``rng_states[reps, 4]``), seeded from
``numpy.random.SeedSequence`` (``gammaswarm/seeding.py``). Numba's own ``np.random`` is
one stream per thread, which would make a repetition's result depend on scheduling.
"""

import math

import numpy as np
from .jit import leaf, step

_U = np.uint64
_TWO53_INV = 1.0 / 9007199254740992.0


@step
def _rotl(x, k):
    return (x << _U(k)) | (x >> _U(64 - k))


@leaf
def next_u64(s):
    s0, s1, s2, s3 = s[0], s[1], s[2], s[3]
    result = _rotl(s1 * _U(5), 7) * _U(9)
    t = s1 << _U(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    s[0], s[1], s[2], s[3] = s0, s1, s2, s3
    return result


@leaf
def uniform(s):
    """Uniform double on [0, 1) with 53 random bits."""
    return float(next_u64(s) >> _U(11)) * _TWO53_INV


@leaf
def exponential(s, mean):
    """Exponential variate with the given mean."""
    return -math.log1p(-uniform(s)) * mean


@leaf
def randint(s, n):
    """Uniform integer on [0, n)."""
    j = int(uniform(s) * n)
    return j if j < n else n - 1


@leaf
def bernoulli(s, p):
    return uniform(s) < p
