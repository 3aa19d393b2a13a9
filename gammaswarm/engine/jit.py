"""Numba flags for the engine, in one place.

Sub-steps are inlined into the run loop at Numba IR level, and compiled without NRT
reference counting: they only index preallocated buffers, and the reference-count
calls Numba would otherwise place around every buffer access cost more than the
model's own arithmetic. A kernel compiled this way must not allocate arrays. The run
loop hands its sub-steps references to its named tuples (ref.py), not copies, and is
compiled for the switches of a run (specialise.py).

What these decorators build uses Numba's internals, all in numba_compat.py. In a plain
engine (``PLAIN``: numba_compat's fallback, or its second, plain copy of these modules)
every decorator gives a plain cached ``njit`` function instead: sub-steps, leaves and cold
steps are plain calls, the run loop has every switch a runtime value, and the results
are the same.
"""

from . import numba_compat as _compat

#: whether this copy of the engine's modules is compiled plainly (numba_compat.py)
PLAIN = _compat.plain_package(__package__)

if PLAIN:
    step = cold = _compat.plain_step
    leaf = _compat.plain_function
    spec_loop = _compat.plain_loop
else:
    #: decorator for sub-steps that take the state buffers (inlined into the run loop, so
    #: the buffers are not passed through calls)
    step = _compat.spec_step

    def leaf(fn):
        """Decorator for small functions of scalars and single arrays (rng, heap,
        quantiles): compiled once, shared by every run loop (LLVM inlines them where it
        pays), without a Python wrapper (the wrappers of every leaf together took ~1 s of
        a first run); a call from Python (reference.py, tests) goes to ``fn.python``, its
        twin with a wrapper (a copy of the function under another name: Numba's cache keys
        a function by its name, not by its options, and the two must not share entries).

        Called from compiled code with a constant argument (``make_key(t, NESTING, ..)``),
        Numba would compile a separate version for that constant's literal type: ~0.1 s of
        a first run each. A leaf is compiled for the plain types instead (Literal[int] ->
        int64); the constant still reaches LLVM, which inlines and folds it where that pays."""
        return _compat.make_leaf(fn)

    def cold(fn):
        """Decorator for sub-steps that run rarely (a repetition's start, a timeseries row,
        the end-of-tick test): a leaf that takes the run loop's references (ref.py).
        Inlined, each was compiled again, by Numba's slow Python-side passes, into every
        loop, for code that runs once a repetition or once a row; as a leaf it is compiled
        once for every loop, with every switch a runtime value (no switch is folded in a
        leaf; the results are the same)."""
        return _compat.make_leaf(fn)

    def spec_loop(fn):
        """The decorator of the run loop (kernel._build): compiled by
        numba_compat.Specialising (a run's switches folded in), without the wrappers that
        would let Python or C call it (Python enters it through kernel._enter)."""
        return _compat.spec_loop(fn)
