"""Robots at risk: damage from hazard events and spontaneous breakdowns (docs/model.md,
"Robots at risk").

A destroyed robot is gone: it leaves the nest (``nest.leave``: its broadcast stops being
heard and it leaves the belief sums) or its area's visitor list, the opinion counts and
the survivors count; its timer is pushed past every tick, so it never fires again. Robots
that heard it before it was destroyed keep its ballot (a message already received).

Randomness comes from the repetition's risk stream (``gammaswarm/seeding.py``), never from
the robots' stream: breakdown times are drawn up front in plain NumPy
(:func:`breakdown_schedule`), damage draws in the kernel from the ``risk_rng`` xoshiro
state. With both parameters 0 nothing here runs and nothing is drawn.
"""

import numpy as np

from .. import codes
from ..codes import ALIVE, FIRST_LOSS, LOST, NEXT_FAIL, N_FAIL  # noqa: F401
from ..seeding import BREAKDOWNS, risk_generator
from . import nest, paths
from .world import NO_EVENT
from .heap import MEASURING, NESTING, make_key, set_key
from .jit import cold, step
from .measuring import end_visit
from .rng import uniform



def breakdown_schedule(p, seed: int, first_rep: int, reps: int):
    """Breakdowns of each repetition: ticks [R, N] and robots [R, N] sorted by (tick,
    robot), and how many fall before ``max_ticks`` [R]. Robot i breaks down at real time
    tau_i ~ Exp(failure_rate), in tick floor(tau_i), drawn from the BREAKDOWNS part of
    the risk stream of (seed, rep): the same for every design point."""
    R, N = reps, p.n_robots
    ticks = np.full((R, N), NO_EVENT, dtype=np.int64)
    robots = np.zeros((R, N), dtype=np.int64)
    n = np.zeros(R, dtype=np.int64)
    if p.failure_rate > 0:
        for j in range(R):
            tau = risk_generator(seed, first_rep + j, BREAKDOWNS).exponential(1.0 / p.failure_rate, N)
            ids = np.flatnonzero(tau < p.max_ticks)
            tk = np.floor(tau[ids]).astype(np.int64)
            order = np.lexsort((ids, tk))
            m = len(order)
            ticks[j, :m] = tk[order]
            robots[j, :m] = ids[order]
            n[j] = m
    return ticks, robots, n


@cold
def next_breakdown(rk, r):
    """Tick of the next pending breakdown of repetition r (NO_EVENT if none)."""
    j = rk.n[r, NEXT_FAIL]
    if j < rk.n[r, N_FAIL]:
        return rk.fail[r, 0, j]
    return NO_EVENT


@step
def destroy(st, rk, r, i, t, kp):
    """Robot i is destroyed at tick t."""
    ph = st.phase[r, i]
    if ph == NESTING and kp.controller == codes.DMMD:
        nest.leave(st, r, i, t, kp, st.scratch_i[r])
    elif ph == MEASURING:
        end_visit(st, r, i, st.target[r, i], t, kp)
    st.phase[r, i] = LOST
    op = st.opinion[r, i]
    st.cnt[r, op if op >= 0 else paths.count(kp)] -= 1
    rk.n[r, ALIVE] -= 1
    rk.lost_tick[r, i] = t
    if rk.out[r, FIRST_LOSS] < 0:
        rk.out[r, FIRST_LOSS] = t
    set_key(st.heap[r], i, make_key(kp.never_tick, NESTING, i, kp.robot_bits))


@step
def lose(st, rk, r, t, k, kp):
    """Losses at tick t. k = codes.BREAKDOWN: the next scheduled breakdown (its robot is destroyed
    unless damage already did). k >= 0: a real event in area k has just been booked by
    measuring.deliver_event, and each robot measuring there is destroyed with
    probability damage_prob, on its own draw. Returns True if a robot was lost.

    One entry point, so that the run loop inlines the removal code once."""
    lost = False
    m = 0 if k < 0 else st.n_meas[r, k] - 1
    while m >= 0:  # backwards: a swap-remove only moves robots already drawn for
        if k < 0:
            j = rk.n[r, NEXT_FAIL]
            rk.n[r, NEXT_FAIL] = j + 1
            i = rk.fail[r, 1, j]
            hit = rk.lost_tick[r, i] < 0
        else:
            i = st.meas_list[r, k, m]
            hit = uniform(rk.rng[r]) < kp.damage_prob
        if hit:
            destroy(st, rk, r, i, t, kp)
            lost = True
        m -= 1
    return lost
