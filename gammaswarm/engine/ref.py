"""Pass the kernel's named tuples by reference inside the run loop.

``State``, ``Output`` and ``KernelParams`` are named tuples of dozens of arrays and
scalars. Every sub-step inlined into the run loop binds them to new variables, and
Numba stores each such variable as a copy of the whole tuple: thousands of copies of
a several-kilobyte struct, which LLVM's SROA pass then spends most of the first
compile splitting apart again. ``ref(t)`` stores the tuple once and hands out a pointer
to it; reading a field through the pointer (``st.heap``) compiles to one load, so the
sub-steps' source code does not change and the optimised machine code is the same, but
every copy is one word.

``kernel._enter`` makes the references and passes them to the run loop, which reads its
tuples through its own copies (``local``): LLVM then knows no store to an array changes
a field, and keeps the fields in registers.

A reference lives in the stack frame of the function that made it: make it in the
function that uses it (or one that calls it) and never return it.

In a plain engine (jit.PLAIN, numba_compat's fallback) ``ref(t)`` and ``local(t)`` are
``t`` itself, and TupleRef is None. The machinery is in numba_compat.py (it uses Numba's
internals).
"""

from . import numba_compat as _compat
from .jit import PLAIN

__all__ = ["ref", "local", "TupleRef"]

TupleRef, ref, local = _compat.tuple_refs(PLAIN)
