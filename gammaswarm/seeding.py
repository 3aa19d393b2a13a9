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


# ----- the same states for many keys at once --------------------------------------------
#
# A batch needs a SeedSequence per repetition and stream, ~10 us each in NumPy: for short
# runs that was most of a batch's fixed cost. ``_many_states`` computes
# ``SeedSequence(entropy, spawn_key=key).generate_state(4, np.uint64)`` for a whole column
# of keys with array arithmetic: the entropy pool of O'Neill's seed_seq as NumPy defines
# it (numpy/random/bit_generator.pyx), word for word. tests/test_seeding.py holds it to
# NumPy's own SeedSequence.

_M32 = 0xFFFFFFFF
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
_POOL = 4


def _words(n: int) -> list[int]:
    """A non-negative integer as NumPy's seeding reads it: 32-bit words, lowest first."""
    n = int(n)
    if n < 0:
        raise ValueError(f"seeds and keys must be >= 0, got {n}")
    out = [n & _M32]
    n >>= 32
    while n:
        out.append(n & _M32)
        n >>= 32
    return out


def _many_states(entropy: list[int], keys: np.ndarray) -> np.ndarray:
    """xoshiro256** states [n, 4] uint64 for every row of ``keys`` [n, m]: the 32-bit
    words of a spawn key, as NumPy assembles them (m >= 1)."""
    keys = np.asarray(keys, dtype=np.uint64)
    run = [w for e in entropy for w in _words(e)]
    run += [0] * max(0, _POOL - len(run))          # NumPy pads when there is a spawn key
    n = keys.shape[0]
    cols = [np.full(n, w, np.uint64) for w in run] + [keys[:, c] for c in range(keys.shape[1])]
    h = _INIT_A

    def hashmix(v):
        nonlocal h
        v = v ^ np.uint64(h)
        h = (h * _MULT_A) & _M32
        v = (v * np.uint64(h)) & np.uint64(_M32)
        return v ^ (v >> np.uint64(16))

    def mix(x, y):
        r = (np.uint64(_MIX_L) * x + np.uint64((1 << 32) - _MIX_R) * y) & np.uint64(_M32)
        return r ^ (r >> np.uint64(16))

    pool = [hashmix(cols[i]) for i in range(_POOL)]
    for src in range(_POOL):
        for dst in range(_POOL):
            if src != dst:
                pool[dst] = mix(pool[dst], hashmix(pool[src]))
    for src in range(_POOL, len(cols)):
        for dst in range(_POOL):
            pool[dst] = mix(pool[dst], hashmix(cols[src]))
    g = _INIT_B
    words = []
    for i in range(8):                              # generate_state(4, uint64): 8 words
        v = pool[i % _POOL] ^ np.uint64(g)
        g = (g * _MULT_B) & _M32
        v = (v * np.uint64(g)) & np.uint64(_M32)
        words.append(v ^ (v >> np.uint64(16)))
    out = np.stack([words[2 * j] | (words[2 * j + 1] << np.uint64(32)) for j in range(4)], axis=1)
    out[~out.any(axis=1), 0] = 1                    # xoshiro's one forbidden state
    return out


def _run_states(entropy: list[int], *key) -> np.ndarray:
    """States of ``SeedSequence(entropy, spawn_key=key)``, one row per key, where each
    entry of ``key`` is one integer (the same for every row) or an integer array (one
    per row). Rows whose entries are all below 2**32 (one 32-bit word each, as NumPy
    reads them) are computed together; otherwise NumPy computes each key."""
    n = max(np.size(c) for c in key)
    cols = []
    for c in key:
        if np.ndim(c) == 0:
            cols += [np.full(n, w, np.uint64) for w in _words(c)]
        else:
            c = np.asarray(c, dtype=np.int64)
            if c.size and c.min() < 0:
                raise ValueError(f"spawn-key entries must be >= 0, got {c.min()}")
            if c.size and c.max() > _M32:   # two words in some rows: NumPy, key by key
                rows = zip(*(np.broadcast_to(k, (n,)).tolist() for k in key))
                ent = entropy[0] if len(entropy) == 1 else list(entropy)
                return _states(np.random.SeedSequence(ent, spawn_key=k) for k in rows)
            cols.append(c.astype(np.uint64))
    return _many_states(entropy, np.stack(cols, axis=1))


def rep_states(seed: int, point: int, first_rep: int, reps: int) -> np.ndarray:
    """Initial xoshiro256** states, shape [reps, 4] uint64, for the compiled engine."""
    return _run_states([seed], point, first_rep + np.arange(reps))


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


def world_seed_sequence(seed: int, rep: int, area: int, cue: int | None = None) -> np.random.SeedSequence:
    """Area ``area``'s hazard stream; with several cues per area (``cue_rates``), the
    stream of cue ``cue`` of that area, keyed (WORLD_TAG, rep, area, cue)."""
    key = (WORLD_TAG, int(rep), int(area)) + (() if cue is None else (int(cue),))
    return np.random.SeedSequence(int(seed), spawn_key=key)


def sense_seed_sequence(seed: int, point: int, rep: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(seed), spawn_key=(int(point), int(rep), SENSE_TAG))


def world_states(seed: int, first_rep: int, reps: int, n_areas: int, n_cues: int = 1) -> np.ndarray:
    """xoshiro256** states of every area's hazard stream, shape [reps, K, 4] uint64; with
    ``n_cues`` > 1, of every (area, cue) process, unit k * n_cues + c: [reps, K * n_cues, 4]."""
    if n_cues == 1:
        rep = np.repeat(first_rep + np.arange(reps), n_areas)
        area = np.tile(np.arange(n_areas), reps)
        return _run_states([seed], WORLD_TAG, rep, area).reshape(reps, n_areas, 4)
    U = n_areas * n_cues
    rep = np.repeat(first_rep + np.arange(reps), U)
    unit = np.tile(np.arange(U), reps)
    return _run_states([seed], WORLD_TAG, rep, unit // n_cues, unit % n_cues).reshape(reps, U, 4)


def sense_states(seed: int, point: int, first_rep: int, reps: int) -> np.ndarray:
    """xoshiro256** states of the robots' sensing streams, shape [reps, 4] uint64."""
    return _run_states([seed], point, first_rep + np.arange(reps), SENSE_TAG)


def world_generators(seed: int, rep: int, n_areas: int, n_cues: int = 1) -> list:
    """One NumPy Generator per area's hazard stream (used by the reference twin); with
    ``n_cues`` > 1 one per (area, cue), in the order k * n_cues + c."""
    if n_cues == 1:
        return [np.random.default_rng(world_seed_sequence(seed, rep, k)) for k in range(n_areas)]
    return [np.random.default_rng(world_seed_sequence(seed, rep, k, c))
            for k in range(n_areas) for c in range(n_cues)]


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
    return _run_states([seed, RISK_TAG], first_rep + np.arange(reps), DAMAGE)


# --- the feedback stream (docs/model.md, "Exploration and feedback") -------------------
#
# Whether a visit's measurement reaches its robot (feedback_prob) is drawn from a stream
# of its own, seeded by (seed, rep) alone like the risk stream: the robots' decisions,
# the world and the senses draw exactly what they drew before, and every design point
# run with the same seed draws the same sequence of uniforms. Nothing is drawn from it
# when feedback_prob = 1.

FEEDBACK_TAG = 0x66656564             # "feed"


def feedback_seed_sequence(seed: int, rep: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(seed), FEEDBACK_TAG], spawn_key=(int(rep),))


def feedback_generator(seed: int, rep: int) -> np.random.Generator:
    """NumPy Generator of repetition ``rep``'s feedback stream (the reference twin)."""
    return np.random.default_rng(feedback_seed_sequence(seed, rep))


def feedback_states(seed: int, first_rep: int, reps: int) -> np.ndarray:
    """xoshiro256** states [reps, 4] of the feedback streams, for the compiled engine."""
    return _run_states([seed, FEEDBACK_TAG], first_rep + np.arange(reps))
