"""How Python enters the compiled engine (engine/kernel.py ``_enter``, engine/jit.py
leaves): one entry for every loop, called by address; leaves with a Python twin."""

from __future__ import annotations

import gc
import subprocess
import sys
from collections import namedtuple
from pathlib import Path

import numpy as np
import pytest
from numba import njit, typeof
from numba.core.errors import TypingError

import gammaswarm as gs
from gammaswarm.engine import kernel, numba_compat, rng
from gammaswarm.engine.jit import leaf
from gammaswarm.engine.ref import TupleRef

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


# the entry, compiled for this file's tuples without the cache: kernel._enter's cache
# index must list only types every process can import (its docstring)
_enter = njit(nogil=True, _nrt=False)(kernel._enter.py_func)


def _run(todo, kp, tab, st, out, rk):
    sig = (typeof(todo), TupleRef(typeof(kp)), typeof(tab), TupleRef(typeof(st)),
           TupleRef(typeof(out)), TupleRef(typeof(rk)))
    _enter(numba_compat.address_of(_toy_loop, sig), todo, kp, tab, st, out, rk)


def test_a_loop_called_by_address_writes_through_its_references():
    kp, tab, st, out, rk = _toy_args()
    _run(np.array([0, 2], dtype=np.int64), kp, tab, st, out, rk)
    _run(np.array([1], dtype=np.int64), kp, tab, st, out, rk)
    assert st.y.tolist() == [0.5, 3.0, 5.5, 0.0]
    assert out.hits.tolist() == [1, 1, 1, 0] and rk.hits.tolist() == [-1, -1, -1, 0]


def test_an_exception_raised_in_a_loop_reaches_python():
    kp, tab, st, out, rk = _toy_args()
    with pytest.raises(ValueError, match="past the limit"):
        _run(np.array([1, 3], dtype=np.int64), kp, tab, st, out, rk)
    assert out.hits.tolist() == [0, 1, 0, 0]  # what ran before the exception stays


def test_a_strided_todo_is_refused_not_misread():
    kp, tab, st, out, rk = _toy_args()
    with pytest.raises(TypingError):
        _run(np.array([0, 9, 2, 9], dtype=np.int64)[::2], kp, tab, st, out, rk)
    assert out.hits.tolist() == [0, 0, 0, 0]


def test_another_process_loads_the_engine_entry_after_these_tests():
    """This file's toy entry stays out of kernel._enter's cache: a process that cannot
    import this module still loads the engine's entry from the shared cache."""
    gs.simulate(algorithm="dmmd", reps=1, max_ticks=1_000)
    _run(np.array([0], dtype=np.int64), *_toy_args())
    code = "import gammaswarm as gs; print(gs.simulate(algorithm='dmmd', reps=1, max_ticks=1000).runs.shape[0])"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                          cwd=Path(__file__).resolve().parents[1])
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "1"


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
