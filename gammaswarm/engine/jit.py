"""Numba flags for the engine, in one place.

Sub-steps are inlined into the run loop at Numba IR level, and compiled without NRT
reference counting: they only index preallocated buffers, and the reference-count
calls Numba would otherwise place around every buffer access cost more than the
model's own arithmetic. A kernel compiled this way must not allocate arrays. The run
loop hands its sub-steps references to its named tuples (ref.py), not copies, and is
compiled for the switches of a run (specialise.py).
"""

from numba import njit, types

#: decorator for sub-steps that take the state buffers (inlined into the run loop, so the
#: buffers are not passed through calls)
step = njit(cache=True, inline="always", _nrt=False)
_leaf = njit(cache=True, _nrt=False)


def leaf(fn):
    """Decorator for small functions of scalars and single arrays (rng, heap, quantiles):
    compiled once, shared by every run loop (LLVM inlines them where it pays).

    Called from compiled code with a constant argument (``make_key(t, NESTING, ..)``),
    Numba would compile a separate version for that constant's literal type: ~0.1 s of a
    first run each. A leaf is compiled for the plain types instead (Literal[int] -> int64);
    the constant still reaches LLVM, which inlines and folds it where that pays."""
    disp = _leaf(fn)
    plain = disp.get_call_template

    def get_call_template(args, kws):
        return plain(tuple(types.unliteral(a) for a in args),
                     {k: types.unliteral(v) for k, v in kws.items()})

    disp.get_call_template = get_call_template
    return disp


def spec_loop(fn):
    """The decorator of the run loop (kernel._build): compiled by specialise.Specialising
    (a run's switches folded in), without the wrappers that would let Python or C call it
    (Python enters it through kernel._enter)."""
    from .specialise import Specialising

    return njit(fn, cache=True, _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True,
                pipeline_class=Specialising)
