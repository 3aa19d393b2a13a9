"""The Python entry point: ``gammaswarm.simulate``."""

from __future__ import annotations

import time
from typing import Any

from .params import Params, make_params
from .result import Result, build_result
from .params import ConfigError


def resolve_params(params: Params | dict | None = None, **overrides: Any) -> Params:
    """Params from a Params object, a dict of parameters, or keyword overrides."""
    if params is None:
        return make_params(overrides)
    if isinstance(params, Params):
        return params.replace(**overrides) if overrides else params
    if isinstance(params, dict):
        return make_params(dict(params) | overrides)
    raise ConfigError(f"params must be Params or a dict, got {type(params).__name__}")


def simulate(params: Params | dict | None = None, *, reps: int = 1, seed: int = 0, point: int = 0,
             first_rep: int = 0, samples: bool = False, robots: bool = False,
             events: bool = False, trace: bool = False, engine: str = "fast",
             **overrides: Any) -> Result:
    """Run ``reps`` repetitions of one configuration.

    ``params`` is a :class:`Params` (or dict); keyword ``overrides`` change single
    parameters, e.g. ``simulate(algorithm="dmmd", env="easy", ci_window=0, reps=64)``.
    ``trace=True`` records every robot state change and world event (``.trace``; meant for
    short, small runs: a run whose trace could exceed ``memory.trace_limit()`` rows is
    refused).
    Repetition ``r`` (``first_rep <= r < first_rep + reps``) uses the random stream
    ``SeedSequence(seed, spawn_key=(point, r))``, so any block of repetitions gives the
    same rows as the whole batch. ``engine="reference"`` runs the slow tick-by-tick twin.
    The hazard world of repetition ``r`` is seeded from ``(seed, r)`` alone
    (docs/model.md, "Random streams"), so two configurations with the same seed and world
    parameters face the same hazards. Returns a :class:`Result` with ``.runs``,
    ``.timeseries`` (and ``.samples``, ``.robots``, ``.events``, ``.trace`` when asked for) as
    DataFrames.
    """
    p = resolve_params(params, **overrides)
    parts = [build_result(p, recs, point=point, seed=seed, first_rep=first, meta=meta)
             for first, recs, meta in run_records(p, reps=reps, seed=seed, point=point, first_rep=first_rep,
                                                  samples=samples, robots=robots, events=events,
                                                  trace=trace, engine=engine)]
    return parts[0] if len(parts) == 1 else Result.concat(parts)


def run_records(p: Params, *, reps: int = 1, seed: int = 0, point: int = 0, first_rep: int = 0,
                samples: bool = False, robots: bool = False, events: bool = False, trace: bool = False,
                engine: str = "fast"):
    """:func:`simulate`'s checks and runs, without its tables: yields ``(first_rep,
    records, meta)`` per block of repetitions (one block unless the batch is too large for
    memory at once), the engine's :class:`~gammaswarm.result.RepRecord` list of each. The
    sweep builds its Arrow tables from these (``sweep/records.py``)."""
    for name, value in (("reps", reps), ("seed", seed), ("point", point), ("first_rep", first_rep)):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name} must be an integer, got {value!r}")
    if reps < 1:
        raise ConfigError(f"reps must be >= 1, got {reps}")
    for name, value in (("seed", seed), ("point", point), ("first_rep", first_rep)):
        if value < 0:
            raise ConfigError(f"{name} must be >= 0, got {value}")
    if engine not in ("fast", "reference"):
        raise ConfigError(f"engine must be 'fast' or 'reference', got {engine!r}")
    if trace and engine != "fast":
        raise ConfigError("trace is recorded by the fast engine only (engine='fast')")
    from .memory import batch_reps, check_trace
    if trace:
        check_trace(p)
    chunk = batch_reps(p, reps, samples=samples, robots=robots, events=events, trace=trace)
    # too large for memory at once: blocks of repetitions, same rows (a block of at most
    # chunk repetitions passes batch_reps itself)
    for i in range(0, reps, chunk):
        n = min(chunk, reps - i)
        t0 = time.perf_counter()
        extra = {"trace": True} if trace else {}
        if engine == "fast":
            from .engine import run_batch
            from .memory import check_rerun
            extra["check_rerun"] = check_rerun  # a rerun with more room is checked first
        else:
            from .reference import run_batch
        recs = run_batch(p, reps=n, seed=seed, point=point, first_rep=first_rep + i,
                         samples=samples, robots=robots, events=events, **extra)
        meta = {"engine": engine, "wall_s": time.perf_counter() - t0}
        if all(r.n_changes is not None for r in recs):
            meta["state_changes"] = int(sum(r.n_changes for r in recs))
        yield first_rep + i, recs, meta
