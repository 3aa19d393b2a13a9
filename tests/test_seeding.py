"""gammaswarm/seeding.py computes a batch's xoshiro states with array arithmetic; they
must be NumPy's SeedSequence states word for word, or every table would change."""

import numpy as np
import pytest

from gammaswarm import seeding


def _numpy_states(entropy, keys):
    return seeding._states(np.random.SeedSequence(entropy, spawn_key=k) for k in keys)


@pytest.mark.parametrize("seed", [0, 1, 7, 2**31 + 3, 2**32 - 1, 2**32, 2**40 + 12345, 2**63 + 9])
def test_every_stream_matches_numpy_seed_sequence(seed):
    point, first, reps, K = 3, 5, 40, 3
    rep = range(first, first + reps)
    np.testing.assert_array_equal(seeding.rep_states(seed, point, first, reps),
                                  _numpy_states(seed, [(point, r) for r in rep]))
    np.testing.assert_array_equal(
        seeding.world_states(seed, first, reps, K).reshape(-1, 4),
        _numpy_states(seed, [(seeding.WORLD_TAG, r, k) for r in rep for k in range(K)]))
    np.testing.assert_array_equal(seeding.sense_states(seed, point, first, reps),
                                  _numpy_states(seed, [(point, r, seeding.SENSE_TAG) for r in rep]))
    np.testing.assert_array_equal(seeding.risk_states(seed, first, reps),
                                  _numpy_states([seed, seeding.RISK_TAG],
                                                [(r, seeding.DAMAGE) for r in rep]))


def test_large_points_and_reps_match_too():
    for point, first in ((2**32 - 1, 2**32 - 3), (0, 0), (123456789, 987654321)):
        np.testing.assert_array_equal(seeding.rep_states(11, point, first, 3),
                                      _numpy_states(11, [(point, first + i) for i in range(3)]))


def test_repetitions_past_one_word_still_match():
    first = 2**32 - 2          # the batch crosses 2**32: NumPy computes those keys itself
    np.testing.assert_array_equal(seeding.rep_states(4, 1, first, 4),
                                  _numpy_states(4, [(1, first + i) for i in range(4)]))
