"""Numba flags for the engine, in one place.

Sub-steps are inlined into the run loop at Numba IR level, and compiled without NRT
reference counting: they only index preallocated buffers, and the reference-count
calls Numba would otherwise place around every buffer access cost more than the
model's own arithmetic. A kernel compiled this way must not allocate arrays. The run
loop hands its sub-steps references to its named tuples (ref.py), not copies.
"""

from numba import njit

#: decorator for sub-steps that take the state buffers (inlined into the run loop, so the
#: buffers are not passed through calls)
step = njit(cache=True, inline="always", _nrt=False)
#: decorator for small leaf functions of scalars and single arrays (rng, heap, quantiles);
#: LLVM inlines them where it pays, and Numba types them once instead of per call site
leaf = njit(cache=True, _nrt=False)
#: decorator for the per-repetition run loop; nogil lets threads run repetitions in parallel
loop = njit(cache=True, nogil=True, _nrt=False)
