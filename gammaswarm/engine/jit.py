"""Numba flags for the engine, in one place.

Sub-steps are inlined into the run loop at Numba IR level, and compiled without NRT
reference counting: they only index preallocated buffers, and the reference-count
calls Numba would otherwise place around every buffer access cost more than the
model's own arithmetic. A kernel compiled this way must not allocate arrays.
"""

from numba import njit

#: decorator for sub-steps (inlined into the run loop)
step = njit(cache=True, inline="always", _nrt=False)
#: decorator for the per-repetition run loop
loop = njit(cache=True, _nrt=False)
