"""Compile the run loop for what a run uses.

Most of ``KernelParams`` are values (rates, priors, constants), but some are switches:
the controller, sharing on or off, an extension at its off value (``message_loss = 0``).
One loop for every setting of every switch carries the code of both controllers and of
every extension, and took 25-30 s to compile on a fresh cache. A loop compiled for one
controller, with the switches it does not use folded away, carries only the code a run
executes: dmmd's first run compiles in under 10 s.

Which loops (:func:`switches`): one per controller and per on/off state of each group of
:data:`GROUPS`. A group whose switches are all off is folded to those constants; a group
with any switch on stays runtime values (exactly the general loop's code for it). So a
sweep needs at most 2 x 2**len(GROUPS) = 16 loops however many values it tries, and the
paper's algorithms with nothing else switched on need two (baseline; every DMMD variant
without the proposed rules: dmmd, dmmd_high_prior) plus one for the rules.

How: ``kernel._build(SWITCHES)`` makes the run loop a closure over its key, and
:class:`Specialising` compiles it with :class:`FoldSwitches`, a pass that replaces every
read of a folded field of the run loop's ``kp`` by its value, before each of Numba's
dead-branch prunes: once in the run loop before its sub-steps are inlined (the other
controller's sub-steps are then never inlined), and in every sub-step before it inlines
its own (:class:`InlineFolding`). Numba's pruning does the rest. Only values equal to
the run's are folded, so a specialised loop computes exactly what the general one does:
tables are bit for bit the same (tests/test_specialise.py, and the golden tables).

Numba's cache keys a closure by its cell contents, so each loop is cached on disk beside
the others, and a later process loads the one it needs in a fraction of a second.
"""

from __future__ import annotations

import copy
import types
from contextlib import contextmanager

from numba.core import ir
from numba.core.compiler import CompilerBase, DefaultPassBuilder
from numba.core.compiler_machinery import FunctionPass, register_pass
from numba.core.ir_utils import build_definitions, get_definition, guard
from numba.core.typed_passes import NopythonRewrites
from numba.core.untyped_passes import InlineInlinables, RewriteSemanticConstants

__all__ = ["GROUPS", "switches", "folded", "FoldSwitches", "Specialising"]

#: CONTROLLER: the controller's field of KernelParams, always folded (kernel.run_reps
#: writes out both controllers' steps). GROUPS: groups of switches folded together, at
#: their off values, when every switch of the group is off; when any is on, the whole
#: group stays runtime values. A group is code that is large when on and often off
#: together; grouping bounds the loops a sweep needs to 2 x 2 ** len(GROUPS). Both are
#: made by parameters.py from the ``loop`` and ``off`` metadata of params.py
from .parameters import CONTROLLER, GROUPS  # noqa: E402 -- documented here, made there


def switches(kp) -> tuple:
    """What the run loop for ``kp`` is compiled for: (controller, one bool per group:
    all its switches off)."""
    return (int(kp.controller),) + tuple(
        all(getattr(kp, name) == off for name, off in fields) for fields in GROUPS.values())


def folded(key: tuple) -> dict:
    """field -> constant for the run loop compiled for ``key`` (see switches)."""
    out = {CONTROLLER: key[0]}
    for off, fields in zip(key[1:], GROUPS.values()):
        if off:
            out.update(fields)
    return out


def _closure_switches(func) -> dict:
    if func is None:
        return {}
    names = func.__code__.co_freevars
    if "SWITCHES" not in names or func.__closure__ is None:
        return {}
    return folded(func.__closure__[names.index("SWITCHES")].cell_contents)


def _is_params_ref(func_ir, var) -> bool:
    """Whether ``var`` is the run loop's ``kp = local(kp_)``, or a sub-step's argument
    ``kp`` before it is inlined (through any plain copies, as the inliner binds it)."""
    d = guard(get_definition, func_ir, var)
    if isinstance(d, ir.Arg) and d.name == "kp":  # a sub-step, before it is inlined
        return True
    if not (isinstance(d, ir.Expr) and d.op == "call" and len(d.args) == 1):
        return False
    f = guard(get_definition, func_ir, d.func)
    a = guard(get_definition, func_ir, d.args[0])
    return (isinstance(f, (ir.Global, ir.FreeVar)) and getattr(f.value, "__name__", "") == "local"
            and isinstance(a, ir.Arg) and a.name == "kp_")


@register_pass(mutates_CFG=False, analysis_only=False)
class FoldSwitches(FunctionPass):
    """Replace reads of the run loop's switch fields by their values (module docstring)."""

    _name = "gammaswarm_fold_switches"

    def __init__(self):
        FunctionPass.__init__(self)

    def run_pass(self, state):
        top = state.pipeline  # in a sub-step's passes: the run loop's compiler
        consts = _closure_switches(top.state.func_id.func if top is not None else None)
        if not consts:
            return False
        func_ir = state.func_ir
        func_ir._definitions = build_definitions(func_ir.blocks)
        changed = False
        for block in func_ir.blocks.values():
            for stmt in block.body:
                if not (isinstance(stmt, ir.Assign) and isinstance(stmt.value, ir.Expr)):
                    continue
                e = stmt.value
                if e.op != "getattr":
                    continue
                if e.attr in consts and _is_params_ref(func_ir, e.value):
                    stmt.value = ir.Const(consts[e.attr], e.loc)
                    changed = True
                    continue
                # a module's constant (``codes.INFO_GAIN``): Numba freezes it anyway,
                # but prunes a branch on it only once it is a constant of the IR
                m = guard(get_definition, func_ir, e.value)
                if isinstance(m, (ir.Global, ir.FreeVar)) and isinstance(m.value, types.ModuleType):
                    v = getattr(m.value, e.attr, None)
                    if type(v) in (int, float, bool):
                        stmt.value = ir.Const(v, e.loc)
                        changed = True
        if changed:
            func_ir._definitions = build_definitions(func_ir.blocks)
        return changed


def _replace(pm, old, new):
    """Put pass ``new`` in the place of ``old`` in PassManager ``pm``."""
    pm.passes = [(new if cls is old else cls, desc) for cls, desc in pm.passes]


def _untyped_folding(state):
    """Numba's untyped passes for an inlined sub-step, switches folded before its
    dead-branch prune (so a sub-step never inlines the code of a setting not taken)."""
    pm = DefaultPassBuilder.define_untyped_pipeline(state)
    pm.add_pass_after(FoldSwitches, RewriteSemanticConstants)
    _replace(pm, InlineInlinables, InlineFolding)
    return pm


def _memo(pipeline) -> dict:
    """The run loop's compiler's store of prepared sub-step IR (one per loop compiled)."""
    memo = getattr(pipeline, "_gammaswarm_steps", None)
    if memo is None:
        memo = pipeline._gammaswarm_steps = {}
    return memo


class _Prepared(ir.Block):
    """A block of the sub-step being inlined (inside :func:`_copied_once`): a deep copy of
    it is a :class:`_Copy`."""

    def __deepcopy__(self, memo):
        new = ir.Block.__new__(_Copy)
        memo[id(self)] = new
        new.__dict__.update(copy.deepcopy(self.__dict__, memo))
        _COPIES.append(new)
        return new


class _Copy(ir.Block):
    """A fresh copy of a block of the sub-step being inlined: the first deep copy of it is
    itself (a plain block from then on)."""

    def __deepcopy__(self, memo):
        self.__class__ = ir.Block
        memo[id(self)] = self
        return self


#: the _Copy blocks made while inlining one call (Numba's compiler lock serialises inlining)
_COPIES: list = []


@contextmanager
def _copied_once(callee_ir):
    """While Numba's ``InlineWorker.inline_ir`` inlines ``callee_ir`` (a prepared
    sub-step, which it must not change), its blocks are copied once, not twice.

    ``inline_ir`` deep-copies the callee to change it, then deep-copies that copy to
    return it unchanged; ``InlineInlinables``, the pass that calls it here, drops the
    second copy. Each block's copy copies the callee's whole scope, so the copies are
    most of the inliner's Python time in a profile (0.1-0.3 s of each loop's compile in
    wall time); here the first copy of a block is a real one and the second is the same
    block. Afterwards every block is a plain ``ir.Block`` again, whatever Numba
    copied: nothing outside this call sees a block that does not copy."""
    blocks = list(callee_ir.blocks.values())
    for b in blocks:
        b.__class__ = _Prepared
    try:
        yield
    finally:
        for b in blocks + _COPIES:
            b.__class__ = ir.Block
        _COPIES.clear()


@register_pass(mutates_CFG=True, analysis_only=False)
class InlineFolding(InlineInlinables):
    """Numba's inlining, with sub-steps prepared by :func:`_untyped_folding`."""

    _name = "gammaswarm_inline_folding"

    def run_pass(self, state):
        from numba.core import inline_closurecall as icc

        plain = icc.InlineWorker

        class Worker(plain):
            def __init__(self, *args, **kwargs):
                super().__init__(*args, **kwargs)
                self._compiler_pipeline = _untyped_folding

            def inline_ir(self, caller_ir, block, i, callee_ir, callee_freevars, arg_typs=None):
                # the callee is a prepared sub-step (run_untyped_passes): copied once, not twice
                with _copied_once(callee_ir):
                    return super().inline_ir(caller_ir, block, i, callee_ir, callee_freevars,
                                             arg_typs)

            def run_untyped_passes(self, func, enable_ssa=False):
                # a sub-step's folded IR depends only on it and the run loop's switches, so
                # it is prepared once per loop, not at each of its call sites (inline_ir
                # copies it before changing anything)
                memo = _memo(self.pipeline)
                key = (func, enable_ssa)
                if key not in memo:
                    memo[key] = super().run_untyped_passes(func, enable_ssa)
                return memo[key]

        # Numba's pass builds its InlineWorker from this module attribute; compiling holds
        # Numba's global compiler lock, so no other compilation sees the swap
        icc.InlineWorker = Worker
        try:
            return super().run_pass(state)
        finally:
            icc.InlineWorker = plain


class Specialising(CompilerBase):
    """Numba's nopython pipeline with :class:`FoldSwitches` before each dead-branch prune
    of the untyped passes, in the run loop and in every sub-step it inlines."""

    def define_pipelines(self):
        # the run loop's pointer arguments (the references kernel._enter hands it, the data
        # of todo and tab) alias nothing it writes: LLVM may keep what it reads through them
        # in registers
        self.state.flags.noalias = True
        pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
        pm.passes = [(c, d) for c, d in pm.passes if c is not NopythonRewrites]
        pm.add_pass_after(FoldSwitches, RewriteSemanticConstants)
        _replace(pm, InlineInlinables, InlineFolding)
        pm.add_pass_after(FoldSwitches, InlineFolding)
        pm.finalize()
        return [pm]
