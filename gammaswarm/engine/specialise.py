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
sweep needs at most 2 x 2**len(GROUPS) = 32 loops (four groups) however many values it tries, and the
paper's algorithms with nothing else switched on need two (baseline; every DMMD variant
without the proposed rules: dmmd, dmmd_high_prior) plus one for the rules.

How: ``kernel._build(SWITCHES)`` makes the run loop a closure over its key, and
``numba_compat.Specialising`` compiles it with ``numba_compat.FoldSwitches``, a pass that
replaces every read of a folded field of the run loop's ``kp`` by its value, before each
of Numba's dead-branch prunes: once in the run loop before its sub-steps are inlined
(the other controller's sub-steps are then never inlined), and in every sub-step before
it inlines its own (``numba_compat.InlineFolding``). Numba's pruning does the rest. Only
values equal to the run's are folded, so a specialised loop computes exactly what the
general one does: tables are bit for bit the same (tests/test_specialise.py, and the golden tables).

Numba's cache keys a closure by its cell contents, so each loop is cached on disk beside
the others, and a later process loads the one it needs in a fraction of a second.

This module says which switches a loop folds; numba_compat.py holds the passes that fold
them (they use Numba's internals). A plain engine (its fallback) folds nothing.
"""

from __future__ import annotations

__all__ = ["GROUPS", "switches", "folded"]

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
