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
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.core.datamodel import models
from numba.core.imputils import impl_ret_borrowed, lower_getattr_generic
from numba.core.typing.templates import AttributeTemplate, infer_getattr
from numba.extending import intrinsic, register_model

__all__ = ["ref", "local"]


class TupleRef(types.Type):
    """A pointer to a named tuple (of ``tuple_type``) in the current stack frame."""

    def __init__(self, tuple_type):
        self.tuple_type = tuple_type
        super().__init__(name=f"TupleRef({tuple_type})")

    @property
    def key(self):
        return self.tuple_type


@register_model(TupleRef)
class _TupleRefModel(models.PrimitiveModel):
    def __init__(self, dmm, fe_type):
        pointee = dmm.lookup(fe_type.tuple_type).get_value_type()
        super().__init__(dmm, fe_type, pointee.as_pointer())


@infer_getattr
class _TupleRefAttributes(AttributeTemplate):
    key = TupleRef

    def generic_resolve(self, typ, attr):
        fields = typ.tuple_type.fields
        if attr in fields:
            return typ.tuple_type.types[fields.index(attr)]
        return None


@lower_getattr_generic(TupleRef)
def _tuple_ref_getattr(context, builder, typ, value, attr):
    index = typ.tuple_type.fields.index(attr)
    field = builder.load(cgutils.gep_inbounds(builder, value, 0, index))
    return impl_ret_borrowed(context, builder, typ.tuple_type.types[index], field)


@intrinsic
def ref(typingctx, tup):
    """A reference to the named tuple ``tup``, stored once in this stack frame."""
    if not isinstance(tup, types.BaseNamedTuple):
        return None

    def codegen(context, builder, signature, args):
        return cgutils.alloca_once_value(builder, args[0])

    return TupleRef(tup)(tup), codegen


@intrinsic
def local(typingctx, r):
    """A reference to this stack frame's own copy of the tuple ``r`` refers to. A function
    handed references (the run loop) reads its tuples' fields through its own copies:
    LLVM then knows that no store to an array changes them, and keeps them in registers
    instead of reloading them after every store."""
    if not isinstance(r, TupleRef):
        return None

    def codegen(context, builder, signature, args):
        return cgutils.alloca_once_value(builder, builder.load(args[0]))

    return r(r), codegen
