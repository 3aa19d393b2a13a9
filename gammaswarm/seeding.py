"""One random stream per repetition, derived from (seed, design point, repetition).

A repetition's stream never depends on how many repetitions run beside it, on the
block it was run in, or on the order tasks finish: it is
``SeedSequence(seed, spawn_key=(point, rep))``.
"""

from __future__ import annotations

import numpy as np


def rep_seed_sequence(seed: int, point: int, rep: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(seed), spawn_key=(int(point), int(rep)))


def rep_states(seed: int, point: int, first_rep: int, reps: int) -> np.ndarray:
    """Initial xoshiro256** states, shape [reps, 4] uint64, for the compiled engine."""
    out = np.empty((reps, 4), dtype=np.uint64)
    for i in range(reps):
        s = rep_seed_sequence(seed, point, first_rep + i).generate_state(4, np.uint64)
        if not s.any():  # xoshiro's one forbidden state
            s[0] = 1
        out[i] = s
    return out


def rep_generator(seed: int, point: int, rep: int) -> np.random.Generator:
    """A NumPy Generator for one repetition (used by the reference twin)."""
    return np.random.default_rng(rep_seed_sequence(seed, point, rep))
