"""Numba flags for the engine, in one place.

Sub-steps are inlined into the run loop at Numba IR level, and compiled without NRT
reference counting: they only index preallocated buffers, and the reference-count
calls Numba would otherwise place around every buffer access cost more than the
model's own arithmetic. A kernel compiled this way must not allocate arrays. The run
loop hands its sub-steps references to its named tuples (ref.py), not copies, and is
compiled for the switches of a run (specialise.py).
"""

import types as pytypes

from numba import njit, types
from numba.core.registry import CPUDispatcher

#: decorator for sub-steps that take the state buffers (inlined into the run loop, so the
#: buffers are not passed through calls)
step = njit(cache=True, inline="always", _nrt=False)


class _Leaf(CPUDispatcher):
    """A leaf's dispatcher: compiled code calls the leaf itself, compiled without a
    Python wrapper (the wrappers of every leaf together took ~1 s of a first run); a call
    from Python (reference.py, tests) goes to ``python``, its twin with a wrapper."""

    def __call__(self, *args, **kwargs):
        return self.python(*args, **kwargs)

    def get_call_template(self, args, kws):
        # compiled for the plain types of constant arguments (see leaf)
        return super().get_call_template(tuple(types.unliteral(a) for a in args),
                                         {k: types.unliteral(v) for k, v in kws.items()})


def leaf(fn):
    """Decorator for small functions of scalars and single arrays (rng, heap, quantiles):
    compiled once, shared by every run loop (LLVM inlines them where it pays). ``cold``
    steps are leaves too, of the run loop's references.

    Called from compiled code with a constant argument (``make_key(t, NESTING, ..)``),
    Numba would compile a separate version for that constant's literal type: ~0.1 s of a
    first run each. A leaf is compiled for the plain types instead (Literal[int] -> int64);
    the constant still reaches LLVM, which inlines and folds it where that pays."""
    disp = _Leaf(py_func=fn, locals={},
                 targetoptions={"_nrt": False, "no_cpython_wrapper": True, "no_cfunc_wrapper": True})
    disp.enable_caching()
    # the twin is a copy of the function under another name: Numba's cache keys a
    # function by its name, not by its options, and the two must not share entries
    twin = pytypes.FunctionType(fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__,
                                fn.__closure__)
    twin.__qualname__ = f"{fn.__qualname__}.python"
    twin.__doc__ = fn.__doc__
    disp.python = njit(twin, cache=True, _nrt=False)
    return disp


def cold(fn):
    """Decorator for sub-steps that run rarely (a repetition's start, a timeseries row, the
    end-of-tick test): a leaf that takes the run loop's references (ref.py). Inlined, each
    was compiled again, by Numba's slow Python-side passes, into every loop, for code that
    runs once a repetition or once a row; as a leaf it is compiled once for every loop,
    with every switch a runtime value (no switch is folded in a leaf; the results are the
    same)."""
    return leaf(fn)


def spec_loop(fn):
    """The decorator of the run loop (kernel._build): compiled by specialise.Specialising
    (a run's switches folded in), without the wrappers that would let Python or C call it
    (Python enters it through kernel._enter)."""
    from .specialise import Specialising

    return njit(fn, cache=True, _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True,
                pipeline_class=Specialising)
