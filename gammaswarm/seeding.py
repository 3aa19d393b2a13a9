"""One random stream per repetition, derived from (seed, design point, repetition).

A repetition's stream never depends on how many repetitions run beside it, on the
block it was run in, or on the order tasks finish: it is
``SeedSequence(seed, spawn_key=(point, rep))``.
"""

from __future__ import annotations

import numpy as np


def rep_seed_sequence(seed: int, point: int, rep: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(seed), spawn_key=(int(point), int(rep)))


def _xoshiro(ss: np.random.SeedSequence) -> np.ndarray:
    s = ss.generate_state(4, np.uint64)
    if not s.any():  # xoshiro's one forbidden state
        s[0] = 1
    return s


def _states(sequences) -> np.ndarray:
    """xoshiro256** states [n, 4] uint64 of an iterable of SeedSequences."""
    return np.array([_xoshiro(ss) for ss in sequences], dtype=np.uint64).reshape(-1, 4)


def rep_states(seed: int, point: int, first_rep: int, reps: int) -> np.ndarray:
    """Initial xoshiro256** states, shape [reps, 4] uint64, for the compiled engine."""
    return _states(rep_seed_sequence(seed, point, first_rep + i) for i in range(reps))


def rep_generator(seed: int, point: int, rep: int) -> np.random.Generator:
    """A NumPy Generator for one repetition (used by the reference twin)."""
    return np.random.default_rng(rep_seed_sequence(seed, point, rep))


# ----- the world's streams and the robots' sensing stream --------------------------------
#
# The hazard world of repetition r depends on (seed, r) alone, never on the design point:
# with one seed every algorithm and every design point with the same world parameters
# face the same hazard history (common random numbers, for paired comparisons). Each area
# has its own stream, so changing one area's rate leaves the other areas' histories alone.
# Keys of length 3 never equal a robot key (point, rep); the tags keep purposes apart.

WORLD_TAG = 0x776F726C64   # "world"
SENSE_TAG = 0x73656E7365   # "sense": detection misses and false alarms of the robots


def world_seed_sequence(seed: int, rep: int, area: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(seed), spawn_key=(WORLD_TAG, int(rep), int(area)))


def sense_seed_sequence(seed: int, point: int, rep: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(seed), spawn_key=(int(point), int(rep), SENSE_TAG))


def world_states(seed: int, first_rep: int, reps: int, n_areas: int) -> np.ndarray:
    """xoshiro256** states of every area's hazard stream, shape [reps, K, 4] uint64."""
    return _states(world_seed_sequence(seed, first_rep + i, k)
                   for i in range(reps) for k in range(n_areas)).reshape(reps, n_areas, 4)


def sense_states(seed: int, point: int, first_rep: int, reps: int) -> np.ndarray:
    """xoshiro256** states of the robots' sensing streams, shape [reps, 4] uint64."""
    return _states(sense_seed_sequence(seed, point, first_rep + i) for i in range(reps))


def world_generators(seed: int, rep: int, n_areas: int) -> list:
    """One NumPy Generator per area's hazard stream (used by the reference twin)."""
    return [np.random.default_rng(world_seed_sequence(seed, rep, k)) for k in range(n_areas)]


def sense_generator(seed: int, point: int, rep: int) -> np.random.Generator:
    return np.random.default_rng(sense_seed_sequence(seed, point, rep))
# --- the risk stream (docs/model.md, "Robots at risk") --------------------------------
#
# Breakdowns and damage draw from a stream of their own, seeded by (seed, rep) alone and
# not by the design point, so that every algorithm and every design point run with the
# same seed faces the same breakdown times (common random numbers), and so that the
# robots' own stream (SeedSequence(seed, spawn_key=(point, rep))) is not touched: with
# both failure parameters 0 nothing is drawn from it and every table is as before. The
# tag in the entropy keeps it apart from the robots' streams for any point.

RISK_TAG = 0x7269736B                 # "risk"
BREAKDOWNS, DAMAGE = 0, 1             # the two uses of a repetition's risk stream


def risk_seed_sequence(seed: int, rep: int, use: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(seed), RISK_TAG], spawn_key=(int(rep), int(use)))


def risk_generator(seed: int, rep: int, use: int) -> np.random.Generator:
    """NumPy Generator of one use (BREAKDOWNS or DAMAGE) of repetition ``rep``'s risk stream."""
    return np.random.default_rng(risk_seed_sequence(seed, rep, use))


def risk_states(seed: int, first_rep: int, reps: int) -> np.ndarray:
    """xoshiro256** states [reps, 4] of the DAMAGE stream, for the compiled engine."""
    return _states(risk_seed_sequence(seed, first_rep + i, DAMAGE) for i in range(reps))
