"""Every use of Numba's internals, in one module, and the plain fallback when they move.

The engine compiles its run loop with a few of Numba's private parts (docs/architecture.md,
"The Numba compatibility layer"):

- :class:`Specialising`, a compiler pipeline whose pass :class:`FoldSwitches` replaces a
  run's switches by their values before Numba's dead-branch prunes, and whose
  :class:`InlineFolding` replaces Numba's ``InlineWorker`` so that inlined sub-steps are
  folded too (and copied once, by swapping ``ir.Block.__class__``);
- :func:`make_leaf`, a ``CPUDispatcher`` subclass compiled without a Python wrapper;
- :class:`TupleRef`, :func:`ref`, :func:`local`: pointers to named tuples (a data model,
  an attribute template and a lowering of Numba's extension layer, with ``cgutils``);
- :func:`loop_caller`, an intrinsic that calls a loop through its address in Numba's
  calling convention, :func:`address_of` and :func:`compile_at_level` (``config.OPT``
  under the global compiler lock), and ``numba._dispatcher.compute_fingerprint``;
- :func:`cache_dirs` and :func:`refresh_cache`: Numba's cache locators
  (``CacheImpl._locator_classes``) and its file names (``<module>.<function>-...nbi``).

Nothing else in gammaswarm imports from ``numba.core`` or ``numba._dispatcher``.

Tested on Numba :data:`TESTED` (pyproject.toml bounds Numba to these minor versions).

**The fallback.** When the internals are missing (an ImportError or AttributeError
importing or probing them here), when ``GAMMASWARM_PLAIN_JIT=1``, or when compiling a
specialised loop fails, the engine runs a *plain* loop instead: the same source, compiled
by plain ``njit(cache=True)`` (sub-steps as plain function calls, every switch a runtime
value, entered from Python as a normal dispatcher; two options that make calls cheap only
where a probe compile accepts them, :func:`_lean_options`). It gives the same tables
bit for bit (tests/test_compat.py), with a slower first compile and ~4x the time per state
change (docs/architecture.md). A one-line warning
(``gammaswarm: ...``, stderr) says so once per process. When the engine itself was
imported specialised, the plain loop's modules are the engine's modules imported a second
time (:func:`plain_kernel`), so that every sub-step there is plain too.
"""

from __future__ import annotations

import copy
import hashlib
import os
import sys
import threading
import types as pytypes
from contextlib import contextmanager
from importlib import import_module
from pathlib import Path

import numba
from numba import njit, types

#: the Numba minor versions the engine is tested on (pyproject.toml: numba>=0.60,<0.69)
TESTED = ("0.60", "0.68")

#: the package the plain copy of the engine's modules is imported as (plain_kernel)
PLAIN_PACKAGE = "gammaswarm._plain_engine"
ENGINE_PACKAGE = __name__.rpartition(".")[0]
ENGINE_DIR = Path(__file__).parent
ENV = "GAMMASWARM_PLAIN_JIT"


def forced() -> bool:
    """Whether $GAMMASWARM_PLAIN_JIT asks for the plain loops."""
    return os.environ.get(ENV, "").strip().lower() not in ("", "0", "false", "no")


_MISSING: str | None = None  # why the internals cannot be used, if they cannot

try:
    from numba._dispatcher import compute_fingerprint
    from numba.core import cgutils, config, ir
    from numba.core import inline_closurecall as _icc
    from numba.core.caching import CacheImpl
    from numba.core.compiler import CompilerBase, DefaultPassBuilder
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.compiler_machinery import FunctionPass, register_pass
    from numba.core.datamodel import models
    from numba.core.imputils import impl_ret_borrowed, lower_getattr_generic
    from numba.core.ir_utils import build_definitions, get_definition, guard
    from numba.core.registry import CPUDispatcher
    from numba.core.typed_passes import NopythonRewrites
    from numba.core.typing.templates import AttributeTemplate, infer_getattr
    from numba.core.untyped_passes import InlineInlinables, RewriteSemanticConstants
    from numba.extending import intrinsic, register_model

    # the probe: what is used later, at compile time, by name
    for _owner, _names in ((_icc.InlineWorker, ("inline_ir", "run_untyped_passes")),
                           (CacheImpl, ("_locator_classes",)), (config, ("OPT",)),
                           (ir, ("Block", "Arg", "Assign", "Const", "Expr", "FreeVar", "Global")),
                           (DefaultPassBuilder, ("define_nopython_pipeline", "define_untyped_pipeline")),
                           (cgutils, ("alloca_once_value", "gep_inbounds", "if_unlikely"))):
        for _name in _names:
            getattr(_owner, _name)
    from numba.core.compiler_machinery import PassManager

    if not isinstance(getattr(PassManager("probe"), "passes", None), list):
        raise AttributeError("PassManager.passes is not a list")
except (ImportError, AttributeError, TypeError) as e:
    _MISSING = f"{type(e).__name__}: {str(e).strip().splitlines()[0] if str(e).strip() else ''}"

AVAILABLE = _MISSING is None

# ----- which engine: specialised or plain ------------------------------------------------

_state = {"fell_back": None, "warned": False}
_lock = threading.RLock()


def plain_reason() -> str | None:
    """Why the run loops are plain in this process, or None while they are specialised."""
    if forced():
        return f"{ENV}=1"
    if not AVAILABLE:
        return f"Numba {numba.__version__}'s internals differ from {'/'.join(TESTED)}'s ({_MISSING})"
    return _state["fell_back"]


def specialising() -> bool:
    return plain_reason() is None


def plain_package(package: str) -> bool:
    """Whether the engine modules of ``package`` (a module's ``__package__``) are plain:
    the plain copy always; the engine itself when it was imported plain."""
    return package == PLAIN_PACKAGE or not specialising()


def warn_plain() -> None:
    """The one-line warning, once per process."""
    with _lock:
        if _state["warned"]:
            return
        _state["warned"] = True
    print(f"gammaswarm: {plain_reason()}: run loops compiled plainly "
          "(the same results, more slowly)", file=sys.stderr, flush=True)


def fall_back(error: BaseException) -> None:
    """A specialised loop failed to compile: every later loop of this process is plain."""
    text = str(error).strip().splitlines()
    with _lock:
        if _state["fell_back"] is None:
            _state["fell_back"] = (f"compiling a specialised run loop failed on Numba "
                                   f"{numba.__version__} ({type(error).__name__}"
                                   f"{': ' + text[0][:200] if text else ''})")
    warn_plain()


def plain_kernel():
    """The kernel module whose loops are plain: the engine's own when it was imported
    plain, else its modules imported a second time as PLAIN_PACKAGE (this module is
    shared, not imported again)."""
    kernel = sys.modules.get(f"{ENGINE_PACKAGE}.kernel") or import_module(f"{ENGINE_PACKAGE}.kernel")
    if kernel.PLAIN:
        return kernel
    with _lock:
        if PLAIN_PACKAGE not in sys.modules:
            pkg = pytypes.ModuleType(PLAIN_PACKAGE, "The engine's modules, compiled plainly (numba_compat).")
            pkg.__path__ = [str(ENGINE_DIR)]
            pkg.__package__ = PLAIN_PACKAGE
            sys.modules[PLAIN_PACKAGE] = pkg
            sys.modules[f"{PLAIN_PACKAGE}.numba_compat"] = sys.modules[__name__]
        return import_module(f"{PLAIN_PACKAGE}.kernel")


# ----- the plain decorators (public Numba only) ---------------------------------------------

def _renamed(fn, suffix: str):
    """A copy of ``fn`` under another qualified name: Numba's cache keys a function by its
    module, name and argument types, not by its options, so a plain and a specialised
    compile of one function must not share entries."""
    twin = pytypes.FunctionType(fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__)
    twin.__qualname__ = f"{fn.__qualname__}{suffix}"
    twin.__doc__ = fn.__doc__
    twin.__kwdefaults__ = fn.__kwdefaults__
    return twin


_LEAN = {"_nrt": False, "no_cpython_wrapper": True}
_lean: dict = {}


def _lean_options() -> dict:
    """Options that make the plain engine's calls cheap, if this Numba takes them (else
    none: the plain engine must not depend on anything that may move): no NRT reference
    counting (the engine allocates nothing in compiled code; with it, every call costs a
    count per array of the named tuples it is passed, ~20x per state change) and no
    Python wrapper for sub-steps that take the tuples (unboxing ~150 arrays, ~1 s of
    compile each). Probed once, on a function of one line."""
    with _lock:
        if "opts" not in _lean:
            try:
                njit(lambda x: x + 1, **_LEAN).compile((types.int64,))
                _lean["opts"] = dict(_LEAN)
            except Exception:  # noqa: BLE001 -- an option this Numba does not know
                _lean["opts"] = {}
        return _lean["opts"]


def plain_step(fn):
    """A sub-step or cold step of the plain engine (it takes the named tuples): a plain
    cached njit function, called, not inlined (Numba's inliner makes a copy of the tuples
    per call site, which took minutes of LLVM's time to compile)."""
    return njit(_renamed(fn, ".plain"), cache=True, **_lean_options())


def plain_function(fn):
    """A leaf of the plain engine (scalars and single arrays): a plain cached njit
    function, also called from Python."""
    opts = {k: v for k, v in _lean_options().items() if k != "no_cpython_wrapper"}
    disp = njit(_renamed(fn, ".plain"), cache=True, **opts)
    disp.python = disp  # the name a leaf's Python twin has in the specialised engine
    return disp


def plain_loop(fn):
    """The plain run loop: njit, cached, released from the GIL, called from Python."""
    opts = {k: v for k, v in _lean_options().items() if k != "no_cpython_wrapper"}
    return njit(_renamed(fn, ".plain"), cache=True, nogil=True, **opts)


@njit(cache=True)
def _same(t):
    return t


# ----- the specialised parts ------------------------------------------------------------

if AVAILABLE:
    #: sub-steps: inlined into the run loop at IR level, without NRT reference counting
    spec_step = njit(cache=True, inline="always", _nrt=False)

    class _Leaf(CPUDispatcher):
        """A leaf's dispatcher: compiled code calls the leaf itself, compiled without a
        Python wrapper; a call from Python goes to ``python``, its twin with a wrapper."""

        def __call__(self, *args, **kwargs):
            ensure_fresh_cache()
            return self.python(*args, **kwargs)

        def get_call_template(self, args, kws):
            # compiled for the plain types of constant arguments (jit.leaf)
            return super().get_call_template(tuple(types.unliteral(a) for a in args),
                                             {k: types.unliteral(v) for k, v in kws.items()})

    def make_leaf(fn):
        """jit.leaf's dispatcher (see there)."""
        disp = _Leaf(py_func=fn, locals={},
                     targetoptions={"_nrt": False, "no_cpython_wrapper": True, "no_cfunc_wrapper": True})
        disp.enable_caching()
        disp.python = njit(_renamed(fn, ".python"), cache=True, _nrt=False)
        return disp

    def spec_loop(fn):
        """The specialised run loop (kernel._build): compiled by :class:`Specialising`,
        without the wrappers that would let Python or C call it (kernel._enter does)."""
        return njit(fn, cache=True, _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True,
                    pipeline_class=Specialising)

    def entry(fn):
        """kernel._enter's decorator: no GIL, no NRT."""
        return njit(fn, cache=True, nogil=True, _nrt=False)

    # --- references to named tuples (ref.py) ---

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
        """A reference to this stack frame's own copy of the tuple ``r`` refers to: LLVM
        then knows that no store to an array changes its fields (ref.py)."""
        if not isinstance(r, TupleRef):
            return None

        def codegen(context, builder, signature, args):
            return cgutils.alloca_once_value(builder, builder.load(args[0]))

        return r(r), codegen

    # --- calling a loop by its address (kernel.py) ---

    def loop_caller(todo_type):
        """An intrinsic ``call(addr, todo, kp, tab, st, out, rk)``: call the compiled loop at
        ``addr`` (Numba's calling convention); an exception it raises is passed on. ``todo``
        must be ``todo_type`` (what loops are compiled for), else it does not type: a
        strided array passed to a loop compiled for a contiguous one would be read wrongly."""

        @intrinsic
        def call(typingctx, addr, todo, kp, tab, st, out, rk):
            if todo != todo_type:
                return None
            args = (todo, kp, tab, st, out, rk)

            def codegen(context, builder, sig, llargs):
                fnty = context.call_conv.get_function_type(types.none, args)
                fn = builder.inttoptr(llargs[0], fnty.as_pointer())
                status, _ = context.call_conv.call_function(builder, fn, types.none, args, llargs[1:])
                with cgutils.if_unlikely(builder, status.is_error):
                    context.call_conv.return_status_propagate(builder, status)
                return context.get_dummy_value()

            return types.none(addr, *args), codegen

        return call

    def address_of(dispatcher, sig: tuple) -> int:
        """The address of ``dispatcher``'s machine code for the argument types ``sig``
        (compiled, or loaded from Numba's cache, first if need be)."""
        if sig not in dispatcher.overloads:
            dispatcher.compile(sig)
        cres = dispatcher.overloads[sig]
        return cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)

    def compile_at_level(dispatcher, sig: tuple, level: int) -> None:
        """Compile ``dispatcher`` for ``sig`` at LLVM optimisation level ``level`` (Numba
        reads its level when it builds each pass manager; its compiler lock keeps other
        compilations out)."""
        with global_compiler_lock:
            old = config.OPT
            config.OPT = type(old)(level)
            try:
                dispatcher.compile(sig)
            finally:
                config.OPT = old

    fingerprint = compute_fingerprint

    # --- folding a run's switches (specialise.py says which) ---

    def _closure_switches(func) -> dict:
        from .specialise import folded

        if func is None:
            return {}
        names = func.__code__.co_freevars
        if "SWITCHES" not in names or func.__closure__ is None:
            return {}
        key = func.__closure__[names.index("SWITCHES")].cell_contents
        return {} if key is None else folded(key)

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
        """Replace reads of the run loop's switch fields by their values (specialise.py)."""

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
                    if isinstance(m, (ir.Global, ir.FreeVar)) and isinstance(m.value, pytypes.ModuleType):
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
        """A block of the sub-step being inlined (inside :func:`_copied_once`): a deep copy
        of it is a :class:`_Copy`."""

        def __deepcopy__(self, memo):
            new = ir.Block.__new__(_Copy)
            memo[id(self)] = new
            new.__dict__.update(copy.deepcopy(self.__dict__, memo))
            _COPIES.append(new)
            return new

    class _Copy(ir.Block):
        """A fresh copy of a block of the sub-step being inlined: the first deep copy of it
        is itself (a plain block from then on)."""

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
            plain = _icc.InlineWorker

            class Worker(plain):
                def __init__(self, *args, **kwargs):
                    super().__init__(*args, **kwargs)
                    self._compiler_pipeline = _untyped_folding

                def inline_ir(self, caller_ir, block, i, callee_ir, callee_freevars, arg_typs=None):
                    # the callee is a prepared sub-step (run_untyped_passes): copied once
                    with _copied_once(callee_ir):
                        return super().inline_ir(caller_ir, block, i, callee_ir, callee_freevars,
                                                 arg_typs)

                def run_untyped_passes(self, func, enable_ssa=False):
                    # a sub-step's folded IR depends only on it and the run loop's switches,
                    # so it is prepared once per loop, not at each of its call sites
                    # (inline_ir copies it before changing anything)
                    memo = _memo(self.pipeline)
                    key = (func, enable_ssa)
                    if key not in memo:
                        memo[key] = super().run_untyped_passes(func, enable_ssa)
                    return memo[key]

            # Numba's pass builds its InlineWorker from this module attribute; compiling
            # holds Numba's global compiler lock, so no other compilation sees the swap
            _icc.InlineWorker = Worker
            try:
                return super().run_pass(state)
            finally:
                _icc.InlineWorker = plain

    class Specialising(CompilerBase):
        """Numba's nopython pipeline with :class:`FoldSwitches` before each dead-branch
        prune of the untyped passes, in the run loop and in every sub-step it inlines."""

        def define_pipelines(self):
            # the run loop's pointer arguments (the references kernel._enter hands it, the
            # data of todo and tab) alias nothing it writes: LLVM may keep what it reads
            # through them in registers
            self.state.flags.noalias = True
            pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
            pm.passes = [(c, d) for c, d in pm.passes if c is not NopythonRewrites]
            pm.add_pass_after(FoldSwitches, RewriteSemanticConstants)
            _replace(pm, InlineInlinables, InlineFolding)
            pm.add_pass_after(FoldSwitches, InlineFolding)
            pm.finalize()
            return [pm]


def tuple_refs(plain: bool):
    """(TupleRef, ref, local) for ref.py: pointers to named tuples, or, plain, the tuples
    themselves (``ref(t)`` and ``local(t)`` are ``t``)."""
    if plain:
        return None, _same, _same
    return TupleRef, ref, local


# ----- Numba's cache: where it is, and files built from other engine sources -------------------

def cache_dirs():
    """The directories where Numba's cache locators would keep the engine's code (every
    engine module lies in one directory), in Numba's order of preference (the first is
    the one it uses). Without the internals: the ``__pycache__`` beside the sources,
    Numba's default."""
    py_func = _same.py_func
    source = __file__
    if not AVAILABLE:
        yield Path(source).parent / "__pycache__"
        return
    for cls in CacheImpl._locator_classes:
        try:
            loc = cls.from_function(py_func, source)
            path = Path(loc.get_cache_path()) if loc is not None else None
        except Exception:  # a locator that does not apply here
            continue
        if path is not None:
            yield path


STAMP = "gammaswarm-engine.hash"
_fresh = {"done": False}


def ensure_fresh_cache() -> None:
    """Drop compiled engine code built from other engine sources, once per process, before
    the first loop is compiled or loaded (kernel.loop_for) or a leaf is called from Python.

    Numba's cache checks only the source file of the cached function, not the files of
    the sub-steps it inlines, so an edit to ``dmmd.py`` would leave ``kernel.run_reps``'s
    cached machine code stale. A hash of all engine sources, stamped beside the cache,
    decides instead. Numba names its files ``<module>.<qualified name>-<line>.pyXY.nbi``
    (and ``.nbc``); gammaswarm's markers end in ``.ok``. Read-only caches are left alone."""
    if _fresh["done"]:
        return
    with _lock:
        if _fresh["done"]:
            return
        sources = sorted(ENGINE_DIR.glob("*.py"))
        digest = hashlib.sha256(b"".join(f.read_bytes() for f in sources)).hexdigest()
        modules = {f.stem for f in sources}
        for path in cache_dirs():
            stamp = path / STAMP
            try:
                if stamp.exists() and stamp.read_text() == digest:
                    continue
                if path.is_dir():
                    for f in path.iterdir():
                        if f.suffix in (".nbi", ".nbc", ".ok") and f.name.split(".")[0] in modules:
                            f.unlink(missing_ok=True)
                path.mkdir(parents=True, exist_ok=True)
                stamp.write_text(digest)
            except OSError:
                continue
        _fresh["done"] = True
