"""How much work one repetition can take, known before it starts (docs/model.md, "Work
budget"). The memory check (memory.py) is for space; this is for time.

A repetition's cost is the number of steps its run loop takes, and every step is one of:

- a hazard event of the world (every area, watched or not). For Poisson gaps the
  expected count over a segment of ``L`` ticks at rate ``r`` is ``r L``; for a renewal
  process (Weibull gaps) Lorden's bound ``E N(L) <= L / mu + E[X^2] / mu^2`` holds, with
  ``E[X^2] / mu^2 = Gamma(1 + 2/beta) / Gamma(1 + 1/beta)^2`` (2 for Poisson). Every
  ``rate_changes`` row restarts every area's process, so each segment counts once;
- a false alarm (``false_alarm_rate`` per measuring robot and tick);
- a sample taken by a measuring robot: at most every robot watches the busiest area
  all the time, ``n_robots * (top rate + false_alarm_rate) * max_ticks``;
- a robot's state change: a cycle Nesting, Leaving, Measuring, Returning lasts at least
  ``2 travel_ticks + 2`` ticks and makes 4 changes.

The sum is an upper bound of what a run can take within ``max_ticks`` (runs that reach
consensus take less). A configuration beyond :data:`WORK_LIMIT` steps per repetition
(``$GAMMASWARM_WORK_LIMIT`` when set) is refused in one line by ``make_params``, so
``run``, every design point of a sweep (before the first task) and every point of a
sensitivity study are checked alike. The engine takes about 10^7 steps a second on one
core: the default limit is a few minutes per repetition; the paper's grid and every
study in docs/ need at most ~10^8 (tests/test_fuzz.py holds them to a tenth of it).
"""

from __future__ import annotations

import functools
import math
import os

from .errors import ConfigError  # not from params, which calls check_work

__all__ = ["WORK_LIMIT", "ENV_WORK_LIMIT", "work_steps", "work_limit", "check_work"]

#: steps (hazard events, false alarms, samples and state changes) one repetition may be
#: expected to take at most, unless $GAMMASWARM_WORK_LIMIT says otherwise
WORK_LIMIT = 2e9
ENV_WORK_LIMIT = "GAMMASWARM_WORK_LIMIT"


@functools.lru_cache(maxsize=256)
def renewal_excess(shape: float) -> float:
    """``E[X^2] / E[X]^2`` of Weibull(shape) gaps (Lorden's constant; 2 for shape 1)."""
    lg = math.lgamma(1.0 + 2.0 / shape) - 2.0 * math.lgamma(1.0 + 1.0 / shape)
    return math.exp(lg) if lg < 700 else math.inf


def work_steps(p) -> dict[str, float]:
    """Upper bound of the expected steps of one repetition of ``p``, by kind."""
    T = float(p.max_ticks)
    excess = renewal_excess(p.weibull_shape) if p.hazard == "weibull" else 0.0
    starts = [0] + [row[0] for row in p.rate_changes if row[0] < p.max_ticks]
    segments = [p.rates] + [row[1:] for row in p.rate_changes if row[0] < p.max_ticks]
    events = 0.0
    for j, rates in enumerate(segments):
        length = (starts[j + 1] if j + 1 < len(starts) else T) - starts[j]
        events += sum(rates) * length + excess * len(rates) * p.n_cues  # a process per cue
    top = max(max(rates) for rates in segments)
    robots = float(p.n_robots)
    return {"hazard events": events,
            "false alarms": p.false_alarm_rate * robots * T,
            "samples": robots * (top + p.false_alarm_rate) * T,
            "state changes": 4.0 * robots * T / (2.0 * p.travel_ticks + 2.0)}


def work_limit() -> float:
    """The limit in force: $GAMMASWARM_WORK_LIMIT (a number of steps) or WORK_LIMIT."""
    env = os.environ.get(ENV_WORK_LIMIT)
    if not env:
        return WORK_LIMIT
    try:
        value = float(env.replace("_", ""))
    except ValueError:
        value = math.nan
    if not value > 0:  # NaN too; inf means no limit
        raise ConfigError(f"{ENV_WORK_LIMIT} must be a positive number of steps such as 1e10, got {env!r}")
    return value


_CAUSE = {"hazard events": "the rates over max_ticks", "false alarms": "false_alarm_rate",
          "samples": "n_robots and the rates", "state changes": "n_robots over max_ticks"}


def check_work(p) -> None:
    """Refuse ``p`` when one repetition may take more steps than the limit (ConfigError)."""
    steps = work_steps(p)
    total = sum(steps.values())
    limit = work_limit()
    if total <= limit:
        return
    kind = max(steps, key=steps.get)
    why = f"{kind} ~{steps[kind]:.2g}"
    if kind == "hazard events" and p.hazard == "weibull" and renewal_excess(p.weibull_shape) * p.n_areas * p.n_cues > steps[kind] / 2:
        why += f", mostly the bursts of weibull_shape={p.weibull_shape:g}"
    else:
        why += f", from {_CAUSE[kind]}"
    raise ConfigError(f"one repetition may take ~{total:.2g} steps ({why}; max_ticks={p.max_ticks}), "
                      f"more than the work limit of {limit:.2g} steps; lower max_ticks or raise "
                      f"{ENV_WORK_LIMIT}")
