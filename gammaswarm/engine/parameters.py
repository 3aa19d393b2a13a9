"""The kernel's parameters, declared once: :data:`KERNEL` lists every field of
``KernelParams`` and how it is made from ``Params``; the loop switches (``GROUPS``, the
controller's field) and the parameters a loop key depends on (``LOOP_FIELDS``) are made
from the ``loop`` and ``off`` metadata of params.py.

This module imports no compiled code (specialise.py reads it); layout.py re-exports it
beside the buffers.
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import Any, Callable, NamedTuple

import numpy as np

from ..codes import CONTROLLERS, NO_AREA
from ..params import LAYERS, LOOPS, PARAMETERS, ConfigError, Params, make_params

__all__ = ["KERNEL", "Derived", "KernelParams", "kernel_params", "CONTROLLER", "GROUPS", "LOOP_FIELDS",
           "IMPLEMENTS", "REFUSES"]


class Derived(NamedTuple):
    """A kernel parameter computed from the ``Params`` fields ``sources`` by
    ``value(p, c)`` (``c``: :func:`_context`). ``loop``: the kind of loop switch it is
    (params.LOOPS; "": a value, None: the kind of its sources' ``loop`` metadata)."""

    name: str
    sources: tuple
    value: Callable
    loop: str | None = ""


#: every field of KernelParams, in order: a Params field handed over as it is (a string;
#: a number converted to its default's type, a name of a choice to its code), a pair
#: (kernel name, Params field) for one renamed, or a Derived value. A parameter no entry
#: names or computes from is handed over as it is, after these (_ENTRIES)
KERNEL = (
    Derived("controller", ("algorithm",), lambda p, c: CONTROLLERS[c.alg.controller], loop=None),
    Derived("sharing", ("algorithm",), lambda p, c: c.alg.sharing, loop="rules"),  # dmmd_sharing
    "n_robots",
    Derived("n_areas", ("rates",), lambda p, c: p.n_areas),
    # bits of a robot index in a timer key (heap.py)
    Derived("robot_bits", ("n_robots", "max_ticks", "init_wait_max", "t_diss_max"),
            lambda p, c: c.robot_bits),
    # [U] from tick 0: each area's rate, or with cues each unit's (area k, cue c) at k * C + c
    Derived("rates", ("rates", "cue_rates"), lambda p, c: np.asarray(
        [x for row in p.cue_rates for x in row] if p.cue_rates and p.cues else p.rates, dtype=np.float64),
        loop=""),
    # multi-cue areas (cues.py): the switch, cues per area C, units U = K * C, area k's units
    # [K, C], the weights [C] and all-ones weights [C] (t_obs)
    Derived("cues", ("cue_rates", "cue_weights"), lambda p, c: p.cues, loop="composite"),
    Derived("n_cues", ("cue_rates",), lambda p, c: p.n_cues if p.cues else 1, loop=""),
    Derived("n_units", ("rates", "cue_rates"), lambda p, c: p.n_areas * (p.n_cues if p.cues else 1), loop=""),
    Derived("cue_units", ("rates", "cue_rates"), lambda p, c: np.arange(
        p.n_areas * p.n_cues, dtype=np.int64).reshape(p.n_areas, p.n_cues), loop=""),
    Derived("cue_w", ("cue_rates", "cue_weights"), lambda p, c: np.asarray(p.weights, dtype=np.float64),
            loop=""),
    Derived("cue_ones", ("cue_rates",), lambda p, c: np.ones(p.n_cues, dtype=np.float64), loop=""),
    "hazard",
    Derived("inv_shape", ("weibull_shape",), lambda p, c: 1.0 / p.weibull_shape),
    # Gamma(1 + 1/weibull_shape): Weibull scale = 1 / (rate * gamma_factor)
    Derived("gamma_factor", ("weibull_shape",), lambda p, c: math.gamma(1.0 + 1.0 / p.weibull_shape)),
    # [C] int64 ticks of rate_changes (C may be 0), [C, K] rates from each change tick on
    Derived("change_ticks", ("rate_changes",),
            lambda p, c: np.array([row[0] for row in p.rate_changes], dtype=np.int64)),
    Derived("change_rates", ("rate_changes", "rates"),
            lambda p, c: np.array([row[1:] for row in p.rate_changes], dtype=np.float64).reshape(
                len(p.rate_changes), p.n_areas)),
    "detect_prob", "false_alarm_rate",  # sensing.py
    "forget",          # belief decay towards the prior before each sample (belief.py)
    "init_wait_max", "travel_ticks",
    "prior_a", "prior_b",
    "estimator",
    "ci_window",       # W (0: full posterior)
    # (1+level)/2 and (1-level)/2
    Derived("p_hi", ("ci_level",), lambda p, c: (1 + p.ci_level) / 2),
    Derived("p_lo", ("ci_level",), lambda p, c: (1 - p.ci_level) / 2),
    # separation_level != ci_level: a second interval per area
    Derived("sep_distinct", ("separation_level", "ci_level"),
            lambda p, c: p.separation_level != p.ci_level, loop=None),
    Derived("sep_p_hi", ("separation_level",), lambda p, c: (1 + p.separation_level) / 2),
    Derived("sep_p_lo", ("separation_level",), lambda p, c: (1 - p.separation_level) / 2),
    "c_diss", "diss_offset", "t_diss_max", "time_scale", "diss_width",
    "message_loss",
    "warmup_samples", "vote_adopt", "obs_factor", "share_weight",
    "adopt_rule",
    "base_t_obs", "base_balance", "base_min_visits", "base_window",
    "base_events_lo", "base_events_hi",
    ("base_timer_rule", "base_timer"), "base_rule",
    "termination", "max_ticks", "record_every",
    # longest possible nest stay (bounds the duplicate-ballot scan); a skipping robot's stay
    # has no bound, so the scan always runs
    Derived("max_stay", ("init_wait_max", "t_diss_max", "skip_margin", "max_ticks"),
            lambda p, c: c.tick_cap if p.skip_margin > 0 else c.max_stay),
    # largest timer value (durations are clamped so keys never overflow)
    Derived("tick_cap", ("max_ticks", "init_wait_max", "t_diss_max"), lambda p, c: c.tick_cap),
    Derived("rec_samples", (), lambda p, c: c.rec_samples),
    # log every world event (events table; on for the trace too)
    Derived("rec_events", (), lambda p, c: c.rec_events or c.rec_trace),
    Derived("rec_trace", (), lambda p, c: c.rec_trace),  # log every robot state change (trace table)
    # robots at risk and the proposed rules (failures.py, sharing.py, info_gain.py, skip.py)
    "damage_prob",     # per robot and real event exposed to
    "share_rule",
    "target_rule",
    "skip_margin",     # 0: never skip
    # timer tick of a destroyed robot (past every tick simulated)
    Derived("never_tick", ("max_ticks", "init_wait_max", "t_diss_max"), lambda p, c: 2 * c.tick_cap),
    "failure_rate",    # breakdowns per robot and tick (0: no breakdown is scheduled)
    Derived("n_rate_changes", ("rate_changes",), lambda p, c: len(p.rate_changes), loop=None),
    # exploration and imperfect feedback (explore.py, feedback.py): feedback on at all
    "explore_visits", "feedback_prob", "feedback_delay",
    Derived("feedback", ("feedback_prob", "feedback_delay"),
            lambda p, c: p.feedback_prob < 1.0 or p.feedback_delay > 0, loop=None),
    # composite options (issue 23): paths over the areas (paths.py); the switch, then values
    Derived("paths_on", ("paths",), lambda p, c: bool(p.paths), loop=None),
    Derived("n_options", ("paths",), lambda p, c: p.n_options),
    # [O, L] each path's segments (NO_AREA past its end), [O] their number, [L] weights 1
    Derived("path_segs", ("paths",), lambda p, c: _path_segs(p)),
    Derived("path_len", ("paths",), lambda p, c: np.array([len(o) for o in p.options], dtype=np.int64)),
    Derived("path_w", ("paths",), lambda p, c: np.ones(max(len(o) for o in p.options), dtype=np.float64)),
    # [K, O] the paths holding each segment (NO_AREA past the last), [K] how many
    Derived("seg_opts", ("paths",), lambda p, c: _seg_opts(p)[0]),
    Derived("seg_n_opts", ("paths",), lambda p, c: _seg_opts(p)[1]),
)


def _path_segs(p: Params) -> np.ndarray:
    opts = p.options
    out = np.full((len(opts), max(len(o) for o in opts)), NO_AREA, dtype=np.int64)
    for j, o in enumerate(opts):
        out[j, :len(o)] = o
    return out


def _seg_opts(p: Params) -> tuple[np.ndarray, np.ndarray]:
    opts = p.options
    holders = [[j for j, o in enumerate(opts) if k in o] for k in range(p.n_areas)]
    out = np.full((p.n_areas, len(opts)), NO_AREA, dtype=np.int64)
    for k, h in enumerate(holders):
        out[k, :len(h)] = h
    return out, np.array([len(h) for h in holders], dtype=np.int64)


def _entry(e) -> Derived:
    """Every KERNEL entry as a Derived: a Params field's value converted by its metadata."""
    if isinstance(e, Derived):
        return e
    name, field = (e, e) if isinstance(e, str) else e
    meta = PARAMETERS[field].metadata
    if meta["shape"] != "scalar":
        raise ValueError(f"{field}: a {meta['shape']} parameter reaches the kernel by a Derived entry")
    cmap = meta["codes"]
    if cmap is not None:
        return Derived(name, (field,), lambda p, c: cmap[getattr(p, field)], loop=None)
    convert = type(PARAMETERS[field].default)  # bool, int or float
    return Derived(name, (field,), lambda p, c: convert(getattr(p, field)), loop=None)


_NAMED = tuple(_entry(e) for e in KERNEL)
_ENTRIES = _NAMED + tuple(_entry(n) for n in PARAMETERS
                          if n not in LAYERS and all(n not in e.sources for e in _NAMED))

KernelParams = namedtuple("KernelParams", [e.name for e in _ENTRIES])


def _loop_of(e: Derived) -> str:
    """The kind of loop switch a kernel parameter is ("": none)."""
    if e.loop is not None:
        return e.loop
    kinds = {PARAMETERS[f].metadata["loop"] for f in e.sources} - {None}
    if len(kinds) > 1:
        raise ValueError(f"{e.name}: its sources are switches of {sorted(kinds)}")
    return kinds.pop() if kinds else ""


class _Context(NamedTuple):
    alg: Any
    max_stay: int
    tick_cap: int
    robot_bits: int
    rec_samples: bool
    rec_events: bool
    rec_trace: bool


def _context(p: Params, rec_samples: bool, rec_events: bool, rec_trace: bool) -> _Context:
    """What several kernel parameters are computed from (refused if the keys overflow)."""
    from ..algorithms import get_algorithm

    max_stay = max(p.init_wait_max, p.t_diss_max)
    tick_cap = 2 * p.max_ticks + 2 * max_stay + 8
    robot_bits = max(1, (p.n_robots - 1).bit_length())
    if (3 * tick_cap).bit_length() + robot_bits + 2 > 62:
        raise ConfigError(f"n_robots={p.n_robots} with max_ticks={p.max_ticks} does not fit the "
                          f"engine's 63-bit timer keys; lower one of them")
    return _Context(get_algorithm(p.algorithm), max_stay, tick_cap, robot_bits, bool(rec_samples),
                    bool(rec_events), bool(rec_trace))


def kernel_params(p: Params, rec_samples: bool, rec_events: bool = False,
                  rec_trace: bool = False) -> KernelParams:
    """The kernel's parameters for ``p`` (:data:`KERNEL`)."""
    c = _context(p, rec_samples, rec_events, rec_trace)
    return KernelParams._make([e.value(p, c) for e in _ENTRIES])


def _switches():
    """(kernel parameter of the controller, {kind: ((switch, off value), ..)}, the Params
    fields the switches are computed from), from the ``loop`` metadata of params.py. A
    switch's off value is its value for the Params with every switch off."""
    off = make_params({n: f.metadata["off"] for n, f in PARAMETERS.items()
                       if f.metadata["loop"] and f.metadata["off"] is not None})
    kp_off = kernel_params(off, rec_samples=False)
    controller, groups, fields = None, {kind: [] for kind in LOOPS if kind != "controller"}, []
    for e in _ENTRIES:
        kind = _loop_of(e)
        if not kind:
            continue
        fields += [f for f in e.sources if f not in fields]
        if kind == "controller":
            controller = e.name
        else:
            groups[kind].append((e.name, getattr(kp_off, e.name)))
    order = list(PARAMETERS)
    return controller, {k: tuple(v) for k, v in groups.items()}, tuple(sorted(fields, key=order.index))


#: CONTROLLER: the kernel parameter of the controller (always folded); GROUPS: each kind of
#: switch and its kernel parameters with their off values (specialise.py); LOOP_FIELDS: the
#: Params fields the loop key is computed from (engine.loop_key)
CONTROLLER, GROUPS, LOOP_FIELDS = _switches()

#: the parameters the engine implements (every one a KERNEL entry is computed from), and
#: those it refuses (none; tests/test_implementations.py)
IMPLEMENTS = frozenset(f for e in _ENTRIES for f in e.sources)
REFUSES: frozenset = frozenset()
