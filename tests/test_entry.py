"""How Python enters the compiled engine (engine/kernel.py ``_enter``, engine/jit.py
leaves): one entry for every loop, called by address; leaves with a Python twin."""

from __future__ import annotations

import gc
from collections import namedtuple

import numpy as np
import pytest
from numba import njit

from gammaswarm.engine import kernel, rng
from gammaswarm.engine.jit import leaf

P = namedtuple("P", ["limit", "scale"])
S = namedtuple("S", ["x", "y"])
O = namedtuple("O", ["hits"])


@njit(_nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _toy_loop(todo, kp_, tab, st_, out_, rk_):
    """A loop as kernel._build makes them: references to the tuples, no wrappers."""
    for j in range(todo.shape[0]):
        r = todo[j]
        if r >= kp_.limit:
            raise ValueError("repetition past the limit")
        st_.y[r] = st_.x[r] * kp_.scale + tab[0, 0]
        out_.hits[r] += 1
        rk_.hits[r] -= 1


def _toy_args(n=4):
    return (P(limit=3, scale=2.5), np.full((1, 1), 0.5), S(x=np.arange(n, dtype=np.float64), y=np.zeros(n)),
            O(hits=np.zeros(n, np.int64)), O(hits=np.zeros(n, np.int64)))


def test_a_loop_called_by_address_writes_through_its_references():
    kp, tab, st, out, rk = _toy_args()
    loop = kernel.Loop(("toy",), dispatcher=_toy_loop)
    run = loop.bind(kp, tab, st, out, rk)
    run(np.array([0, 2], dtype=np.int64))
    run(np.array([1], dtype=np.int64))
    assert st.y.tolist() == [0.5, 3.0, 5.5, 0.0]
    assert out.hits.tolist() == [1, 1, 1, 0] and rk.hits.tolist() == [-1, -1, -1, 0]
    assert loop.compiled


def test_an_exception_raised_in_a_loop_reaches_python():
    kp, tab, st, out, rk = _toy_args()
    loop = kernel.Loop(("toy",), dispatcher=_toy_loop)
    with pytest.raises(ValueError, match="past the limit"):
        loop(np.array([1, 3], dtype=np.int64), kp, tab, st, out, rk)
    assert out.hits.tolist() == [0, 1, 0, 0]  # what ran before the exception stays


def test_compiling_pauses_the_garbage_collector_and_restores_it():
    assert gc.isenabled()
    with kernel._collector_paused():
        assert not gc.isenabled()
    assert gc.isenabled()
    gc.disable()
    try:
        with kernel._collector_paused():
            pass
        assert not gc.isenabled()  # a caller's own choice is kept
    finally:
        gc.enable()


@leaf
def _twice(x):
    return 2 * x


@njit(_nrt=False)
def _call_twice(x, state):
    return _twice(x) + rng.uniform(state)


def test_a_leaf_is_compiled_without_a_wrapper_and_python_calls_its_twin():
    assert _twice.targetoptions["no_cpython_wrapper"]
    assert _twice(21) == 42  # through the twin
    assert _twice.python.overloads and not _twice.overloads
    state = np.array([1, 2, 3, 4], dtype=np.uint64)
    u = rng.uniform(state.copy())
    assert 0.0 <= u < 1.0
    assert _call_twice(1.0, state) == 2.0 + u  # the compiled leaves compute what the twins do
    assert _twice.overloads
    # separate cache entries: the twin is another function to Numba's cache
    assert _twice.python.py_func.__qualname__ == _twice.py_func.__qualname__ + ".python"
