"""The run loop: advance a repetition from one state change to the next.

The next change is the earliest of the robots' timers (heap.py), the world's next hazard
event (engine/world.py, every area, watched or not) and the next false alarm (sensing.py);
at equal ticks timers come first, then real events, then false alarms (docs/model.md,
"Order within a tick"). A 10^7-tick run has ~10^5 changes, so cost scales with changes,
never with ticks. Repetitions are independent and run in parallel (threads, each
entering the loop through the nogil ``_enter``), each with its own random streams and its
own slice of every buffer.

The loop is compiled once per key of ``specialise.switches`` (the controller, and which
groups of switches are all off), with those switches folded in: :func:`loop_for`.

Python enters every loop through one compiled function, :func:`_enter`, which takes
the loop's address. A loop has no Python wrapper of its own: unboxing the named tuples'
~150 arrays is code as large as a small loop's (about 1.2 s of each loop's first
compile), and it is the same for every loop, so it is compiled once. ``_enter`` hands
the loop references to the named tuples (ref.py), so a loop's arguments are six words.

In a plain engine (``PLAIN``: numba_compat's fallback, or its plain copy of these
modules) there is one loop, with every switch a runtime value (``_build(None)``), an
ordinary ``njit`` function that Python calls (:class:`PlainLoop`). :func:`runner` picks
the loop for a batch, and falls back to the plain one if a specialised one fails to
compile.
"""

import gc
import threading
from contextlib import contextmanager

from numba import typeof, types

from . import numba_compat as _compat
from .jit import PLAIN, spec_loop
from .ref import TupleRef, local, ref
from .specialise import folded, switches

from .. import codes
from . import baseline, cues, dmmd, failures, paths, sensing, world
from .heap import LEAVING, MEASURING, NESTING, RETURNING, earliest, key_phase, key_robot, key_tick
from .heap import reset, set_key
from .nest import flush_pending
from .recording import log_change, log_event, terminated, write_row


def _build(SWITCHES):
    """The run loop for the key ``SWITCHES`` (specialise.switches; None: the plain loop,
    nothing folded), not yet compiled."""

    def run_reps(todo, kp_, tab, st_, out_, rk_):
        """Simulate each repetition listed in ``todo`` (indices into the batch's buffers) to
        termination or max_ticks, one after another. ``kp_``, ``st_``, ``out_`` and ``rk_``
        are references (ref.py) made by ``_enter``, which releases the GIL:
        ``gammaswarm.engine.run_batch`` calls it from worker threads with a few repetitions at
        a time (``run_on_threads``). The loop over repetitions is written here, in the one
        compiled function: a separate compiled loop calling a compiled ``run_rep`` would
        compile the whole run loop a second time into its own machine code (~3 s more).

        The rarely run steps (``jit.cold``: a repetition's start, rows, the end-of-tick
        test) are not inlined; they are handed the arguments ``kp_``, ``st_``, ... and never
        the loop's own copies ``kp``, ``st``, ...: a copy handed to a call LLVM does not
        inline escapes, and LLVM then reloads its fields after every store to any array
        (1.1-1.45x per state change when the copies were handed)."""
        SWITCHES  # noqa: B018 -- the closure's cell: Numba's cache keys each loop by it
        kp = local(kp_)  # ref.py: fields kept in registers; specialise.FoldSwitches knows kp by it
        st, out, rk = local(st_), local(out_), local(rk_)
        for j in range(todo.shape[0]):
            r = todo[j]

            N = kp.n_robots
            O = paths.count(kp)  # options: the areas, or the paths (the undecided's slot of cnt)
            B = kp.robot_bits
            tally = st.scratch_i[r]
            h = st.heap[r]
            st.cnt[r, O] = N
            reset(h)
            for i in range(N):
                if kp.controller == codes.BASELINE:
                    set_key(h, i, baseline.start(st_, out_, r, i, kp_, tab))
                else:
                    set_key(h, i, dmmd.start(st_, out_, r, i, kp_, tab))
            world.init(st_, r, kp_)
            st.fa_tick[r] = world.NO_EVENT
            rec = kp.record_every
            next_row = 0
            t_cur = 0
            changed = False
            reason = codes.TIMEOUT
            end = kp.max_ticks
            tb = failures.next_breakdown(rk_, r)
            # the world's next event changes only when one is delivered: asked for then, not at
            # every change of state (next_event applies due rate changes, so it is exact)
            tw, kw = world.NO_EVENT, codes.NO_AREA
            ask = True
            while True:
                if ask:  # one call site: the loop compiles next_event once
                    tw, kw = world.next_event(st, r, kp)
                    ask = False
                key = earliest(h)
                t = key_tick(key, B)
                te, ke = tw, kw
                if kp.false_alarm_rate > 0.0 and st.fa_tick[r] < te:
                    te, ke = st.fa_tick[r], codes.FALSE_ALARM
                is_event = te < t
                if is_event:
                    t = te
                is_loss = tb <= t  # a tick's breakdowns come before its timers and events
                if is_loss:
                    t = tb
                    is_event = False
                if t > t_cur:
                    if changed:
                        if st.cnt[r, O] == 0 and rk.n[r, codes.ALIVE] > 0 and out.all_decided_tick[r] < 0:
                            out.all_decided_tick[r] = t_cur
                        code = terminated(st_, rk_, r, kp_)
                        if code >= 0:  # codes.RUNNING is negative
                            reason = code
                            end = t_cur
                            break
                        changed = False
                    t_cur = t
                if t >= kp.max_ticks:
                    break
                while next_row <= t:
                    write_row(st_, out_, rk_, r, next_row)
                    next_row += rec
                if kp.sharing and st.n_pending[r] > 0 and (is_event or is_loss or t > st.pending_tick[r]
                                            or key_phase(key, B) != RETURNING):
                    flush_pending(st, r, kp.n_units)
                if is_event:
                    if kp.false_alarm_rate > 0.0 and ke == codes.FALSE_ALARM:
                        sensing.false_alarm(st, out, r, t, kp)
                        continue
                    if kp.rec_events:
                        log_event(st_, out_, r, ke, t, kp_)
                    if kp.cues:  # ke is a unit (area, cue): cues.py
                        cues.deliver(st, out, r, ke, t, kp)
                    else:
                        sensing.deliver_event(st, out, r, ke, t, kp)
                    world.advance(st, r, ke, kp)
                    ask = True
                if (kp.failure_rate > 0.0 and is_loss) or (is_event and kp.damage_prob > 0.0):
                    lk = ke
                    if kp.cues and is_event:
                        lk = ke // kp.n_cues  # the event's area
                    changed |= failures.lose(st, rk, r, t, codes.BREAKDOWN if is_loss else lk, kp)
                    tb = failures.next_breakdown(rk_, r)
                if is_event or is_loss:
                    continue
                i = key_robot(key, B)
                phase = key_phase(key, B)
                if kp.feedback_delay > 0:  # feedback.py: measurements due, before the transition
                    if kp.controller == codes.BASELINE:
                        changed |= baseline.apply_due(st, r, i, t, kp, tab)
                    else:
                        changed |= dmmd.apply_due(st, r, i, t, kp, tab)
                # the controller's transition, written out here rather than in a sub-step: every
                # level of inlined calls re-processes all the code below it when compiling
                if kp.controller == codes.BASELINE:
                    if phase == NESTING:
                        new_key, ch = baseline.leave_nest(st, out, r, i, t, kp, tab, tally)
                    elif phase == MEASURING:
                        new_key, ch = baseline.end_measuring(st, out, r, i, t, kp, tab)
                    elif phase == LEAVING:
                        new_key, ch = baseline.arrive(st, out, r, i, t, kp, tab)
                    else:
                        new_key, ch = baseline.enter_nest(st, out, r, i, t, kp, tab)
                elif phase == NESTING:
                    new_key, ch = dmmd.leave_nest(st, out, r, i, t, kp, tab, tally)
                elif phase == MEASURING:
                    new_key, ch = dmmd.end_measuring(st, out, r, i, t, kp, tab)
                elif phase == LEAVING:
                    new_key, ch = dmmd.arrive(st, out, r, i, t, kp, tab)
                else:
                    new_key, ch = dmmd.enter_nest(st, out, r, i, t, kp, tab)
                if kp.skip_margin > 0.0 and phase == NESTING and key_phase(new_key, B) == NESTING:
                    rk.out[r, codes.SKIPS] += 1  # a visit skipped (skip.py)
                out.n_changes[r] += 1
                changed |= ch
                set_key(h, i, new_key)
                if kp.rec_trace:  # a cold call: off, a predicted branch per change
                    log_change(st_, out_, r, i, t, key_phase(new_key, B))
            while next_row < end:
                write_row(st_, out_, rk_, r, next_row)
                next_row += rec
            write_row(st_, out_, rk_, r, end)
            out.end_tick[r] = end
            out.reason[r] = reason

    return spec_loop(run_reps)


#: the type of ``todo`` every loop is compiled for
_TODO = types.int64[::1]


if not PLAIN:
    #: calls a loop by its address (numba_compat.loop_caller)
    _call = _compat.loop_caller(_TODO)


def _enter(addr, todo, kp, tab, st, out, rk):
    """Python's way into a loop (module docstring): without the GIL, run the loop at
    ``addr`` on the repetitions ``todo``. Only for the engine's own tuples (layout.py):
    Numba's cache index lists every type it was compiled for, and a process that cannot
    import one of them cannot load the index."""
    _call(addr, todo, ref(kp), tab, ref(st), ref(out), ref(rk))


if not PLAIN:
    _enter = _compat.entry(_enter)


@contextmanager
def _collector_paused():
    """Python's cyclic garbage collector paused. Numba's compiler makes millions of
    objects in reference cycles (IR variables and their scopes), and each of the
    collector's full passes walks the whole heap: about a fifth of a first compile
    (~5 s of the full set's 25 s), for ~170 MB it frees later instead."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


#: LLVM's optimisation level for ``_enter``: unboxing arguments is straight-line code that
#: level 1 optimises as well as 3 does, in half the time (0.8 s against 1.5-1.8 s)
ENTER_OPT = 1


def _compile_enter(sig: tuple) -> None:
    """Compile ``_enter`` for ``sig`` at LLVM level ENTER_OPT."""
    _compat.compile_at_level(_enter, sig, ENTER_OPT)


class Loop:
    """The run loop for one key: ``loop(todo, kp, tab, st, out, rk)`` runs the
    repetitions ``todo``; ``loop.bind(kp, tab, st, out, rk)`` gives ``run(todo)`` for one
    batch's buffers (their types are looked up once, not at every call)."""

    def __init__(self, key: tuple):
        self.key = key
        self.dispatcher = _build(key)
        self._addr: dict = {}

    def address(self, kp, tab, st, out, rk) -> int:
        """The machine code's address for these arguments' types, compiled (or loaded
        from Numba's cache) at the first request, with ``_enter`` for the same types."""
        args = (kp, tab, st, out, rk)
        # Numba's own fingerprint of the arguments' types: ~10 us, where typeof takes ~1 ms
        seen = tuple((type(v), _compat.fingerprint(v)) for v in args)
        addr = self._addr.get(seen)
        if addr is None:
            arg_types = tuple(typeof(v) for v in args)
            kp_t, tab_t, st_t, out_t, rk_t = arg_types
            sig = (_TODO, TupleRef(kp_t), tab_t, TupleRef(st_t), TupleRef(out_t), TupleRef(rk_t))
            enter_sig = (types.int64, _TODO) + arg_types
            with _LOCK, _collector_paused():
                addr = _compat.address_of(self.dispatcher, sig)
                if enter_sig not in _enter.overloads:
                    _compile_enter(enter_sig)
                self._addr[seen] = addr
        return addr

    def bind(self, kp, tab, st, out, rk):
        addr = self.address(kp, tab, st, out, rk)
        return lambda todo: _enter(addr, todo, kp, tab, st, out, rk)

    def __call__(self, todo, kp, tab, st, out, rk):
        self.bind(kp, tab, st, out, rk)(todo)

    @property
    def compiled(self) -> bool:
        return bool(self.dispatcher.overloads)


class PlainLoop:
    """The plain engine's run loop (module docstring): every switch a runtime value, an
    ordinary njit function without the GIL that Python calls with the named tuples."""

    def __init__(self):
        self.key = None
        self.dispatcher = _build(None)

    def bind(self, kp, tab, st, out, rk):
        sig = (_TODO,) + tuple(typeof(v) for v in (kp, tab, st, out, rk))
        d = self.dispatcher
        if sig not in d.overloads:  # compiled (or loaded) here, in the calling thread
            with _LOCK, _collector_paused():
                if sig not in d.overloads:
                    d.compile(sig)
        return lambda todo: d(todo, kp, tab, st, out, rk)

    def __call__(self, todo, kp, tab, st, out, rk):
        self.bind(kp, tab, st, out, rk)(todo)

    @property
    def compiled(self) -> bool:
        return bool(self.dispatcher.overloads)


_LOOPS: dict = {}
_LOCK = threading.Lock()


def loop_for(kp, key: tuple | None = None) -> Loop:
    """The run loop for ``kp`` (compiled, or loaded from Numba's cache, at its first
    call): ``key`` is ``switches(kp)`` or another key whose folded switches equal kp's,
    which gives the same results (e.g. the controller's loop with every group a runtime
    value); a key folding other values is refused."""
    _compat.ensure_fresh_cache()
    if PLAIN:
        _compat.warn_plain()
        key = None
    else:
        key = switches(kp) if key is None else tuple(key)
        wrong = [f for f, v in folded(key).items() if getattr(kp, f) != v]
        if wrong:
            raise ValueError(f"loop {key} folds {', '.join(wrong)} to values this run does not have")
    with _LOCK:
        loop = _LOOPS.get(key)
        if loop is None:
            loop = _LOOPS[key] = PlainLoop() if PLAIN else Loop(key)
    return loop


def runner(kp, tab, st, out, rk, key: tuple | None = None):
    """``run(todo)``, the loop for ``kp`` (see loop_for) bound to one batch's buffers,
    compiled or loaded first, in the calling thread. A specialised loop that fails to
    compile makes this process plain (numba_compat.fall_back): the plain loop runs it."""
    if not PLAIN and _compat.specialising():
        try:
            return loop_for(kp, key).bind(kp, tab, st, out, rk)
        except Exception as e:  # noqa: BLE001 -- any failure of Numba's internals
            _compat.fall_back(e)
    return _compat.plain_kernel().loop_for(kp).bind(kp, tab, st, out, rk)


def run_reps(todo, kp, tab, st, out, rk):
    """Run the repetitions ``todo`` with the loop for ``kp`` (see ``_build``)."""
    return loop_for(kp)(todo, kp, tab, st, out, rk)
