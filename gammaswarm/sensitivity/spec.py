"""Sensitivity files: TOML -> a validated :class:`SensitivitySpec`, with its design
drawn and expanded into the sweep that runs it.

Everything is checked before anything runs or is written: unknown keys, the method and
its sample size, every range (known numeric parameter, two finite numbers, lo < hi,
lo > 0 on a log scale, both ends valid values of the parameter), the outputs (columns
of the runs table), and every design point through the sweep's own validation. Errors
are :class:`ConfigError`, one line naming the file and the key. The format is
documented in ``docs/sensitivity.md``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import as_int, check_head, read_text_file
from ..params import PARAMETERS, ConfigError, make_params, unknown_key_error
from ..sweep.design import grid_points, is_power_of_two, scale_unit
from ..sweep.spec import (DEFAULT_BLOCK, ENGINES, MAX_POINTS, SweepSpec, _grid, _param_table,
                          format_value, parse_spec)

__all__ = ["SensitivitySpec", "load_sensitivity", "parse_sensitivity", "METHODS", "DERIVED_OUTPUTS",
           "output_columns", "setting_label"]

METHODS = ("sobol", "morris")
TOP_KEYS = ("description", "method", "n", "reps", "seed", "sample_seed", "max_ticks", "block",
            "engine", "outputs", "log", "second_order", "levels", "bootstrap", "conf_level",
            "base", "grid", "ranges")
#: outputs computed from the runs table rather than read from one column
DERIVED_OUTPUTS = {"timeout": "1 if the run hit max_ticks, else 0 (its mean: the share of timeouts)"}
_ID_COLUMNS = ("run_id", "point", "rep", "seed")
#: integer columns of the runs table that name something rather than measure it
LABEL_COLUMNS = {"correct_area": "an area index", "correct_area_initial": "an area index",
                 "n_areas": "the number of areas (fixed by rates)"}
#: most design points per setting: the design is drawn and held (as unit points and
#: parameter values) before anything runs (docs/sensitivity.md, "Validation")
MAX_DESIGN_POINTS = 1_000_000


@dataclass(frozen=True)
class SensitivitySpec:
    """A validated sensitivity file. ``unit`` is the design in the unit cube
    ``[n_points, d]`` (SALib's sample, in its order), ``values`` the parameter values it
    maps to (one dict per row); ``settings`` the grid combinations (one analysis each);
    ``sweep`` the sweep that runs it: point ``g * n_points + i`` is row ``i`` under
    setting ``g``."""

    source: str
    text: str
    description: str
    method: str
    n: int
    reps: int
    seed: int
    sample_seed: int
    outputs: tuple
    ranges: dict            # name -> (lo, hi)
    integer: frozenset
    log: frozenset
    second_order: bool
    levels: int
    bootstrap: int
    conf_level: float
    base: dict
    grid: dict | None
    settings: tuple         # dicts, grid order (last key fastest); ({},) without a grid
    unit: np.ndarray
    values: tuple
    sweep: SweepSpec

    @property
    def names(self) -> list[str]:
        return list(self.ranges)

    @property
    def n_points(self) -> int:
        """Design points per setting."""
        return len(self.unit)

    @property
    def n_runs(self) -> int:
        return self.sweep.n_runs

    def points_of(self, setting: int) -> range:
        """Sweep point indices of setting ``setting``, in the design's row order."""
        return range(setting * self.n_points, (setting + 1) * self.n_points)

    def problem(self) -> dict:
        """The SALib problem: every parameter on [0, 1] (the design is drawn in the unit
        cube and mapped to the ranges afterwards, so log scales and integers need nothing
        from SALib, and Morris effects are per whole range)."""
        return {"num_vars": len(self.ranges), "names": self.names,
                "bounds": [[0.0, 1.0]] * len(self.ranges)}


def setting_label(setting: dict) -> str:
    return ", ".join(f"{k}={format_value(v)}" for k, v in setting.items()) or "base"


# --- loading -------------------------------------------------------------------------

def load_sensitivity(path: str | Path, *, dry_run: bool = False) -> SensitivitySpec:
    text = read_text_file(path, "sensitivity")
    return parse_sensitivity(text, source=str(path), dry_run=dry_run)


def parse_sensitivity(text: str, source: str = "<sensitivity>", *, dry_run: bool = False) -> SensitivitySpec:
    """``dry_run``: of a large design validate only what a dry run shows (sweep.spec)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{source}: invalid TOML: {e}") from None
    try:
        return _parse(data, text, source, dry_run)
    except ConfigError as e:
        message = str(e)
        raise ConfigError(message if message.startswith(f"{source}:") else f"{source}: {message}") from None


def _parse(data: dict, text: str, source: str, dry_run: bool = False) -> SensitivitySpec:
    description, method = check_head(data, TOP_KEYS, "sensitivity", METHODS)
    if "n" not in data:
        what = ("the base sample size N, a power of 2 (N (d + 2) design points)" if method == "sobol"
                else "the number of trajectories (n (d + 1) design points)")
        raise ConfigError(f"n is missing: method {method} needs {what}")
    n = as_int(data["n"], "n", 2 if method == "morris" else 1)
    if method == "sobol" and not is_power_of_two(n):
        raise ConfigError(f"n must be a power of 2 for sobol (Saltelli's design needs it), got {n}")
    if "reps" not in data:
        raise ConfigError("reps is missing: repetitions per design point (averaged; >= 2 to "
                          "measure the noise between repetitions)")
    reps = as_int(data["reps"], "reps", 1)
    seed = as_int(data.get("seed", 1), "seed", 0)
    sample_seed = as_int(data.get("sample_seed", 0), "sample_seed", 0)
    block = as_int(data.get("block", DEFAULT_BLOCK), "block", 1)
    engine = data.get("engine", "fast")
    if engine not in ENGINES:
        raise ConfigError(f"engine must be one of {', '.join(ENGINES)}; got {engine!r}")
    second_order = data.get("second_order", False)
    if not isinstance(second_order, bool):
        raise ConfigError(f"second_order must be true or false, got {second_order!r}")
    if second_order and method != "sobol":
        raise ConfigError("second_order applies to method sobol only")
    if "levels" in data and method != "morris":
        raise ConfigError("levels applies to method morris only")
    levels = as_int(data.get("levels", 4), "levels", 2)
    if levels % 2:
        raise ConfigError(f"levels must be even (Morris steps of levels / (2 (levels - 1)) "
                          f"need it), got {levels}")
    bootstrap = as_int(data.get("bootstrap", 1000), "bootstrap", 10)
    conf_level = data.get("conf_level", 0.95)
    if (isinstance(conf_level, bool) or not isinstance(conf_level, (int, float))
            or not 0 < conf_level < 1):
        raise ConfigError(f"conf_level must be a number in (0, 1), got {conf_level!r}")

    base = _param_table(data.get("base", {}), "base")
    max_ticks = data.get("max_ticks")
    if max_ticks is not None:
        if "max_ticks" in base:
            raise ConfigError("max_ticks is given both at the top level and in [base]; keep one")
        max_ticks = as_int(max_ticks, "max_ticks", 1)
    fixed = base | ({"max_ticks": max_ticks} if max_ticks is not None else {})
    try:
        make_params(fixed)
    except ConfigError as e:
        raise ConfigError(f"base: {e}") from None
    grid = _grid(data["grid"]) if "grid" in data else None
    settings = tuple(grid_points(grid)) if grid is not None else ({},)

    ranges, integer = _ranges(data.get("ranges"), base, grid)
    log = _log(data.get("log", []), ranges)
    for setting in settings:
        _check_ends(ranges, fixed | setting, setting)
    outputs = _outputs(data.get("outputs"), settings, fixed)

    d = len(ranges)
    per_setting = n * (d + 1 if method == "morris" else 2 * d + 2 if second_order else d + 2)
    if per_setting > MAX_DESIGN_POINTS or per_setting * len(settings) > MAX_POINTS:
        raise ConfigError(f"the design has {per_setting:,} points per setting x {len(settings)} "
                          f"settings, more than {MAX_DESIGN_POINTS:,} per setting or {MAX_POINTS:,} "
                          f"in all (each is drawn and validated before anything runs); lower n")
    unit = _draw(method, n, d, second_order, levels, sample_seed)
    names = list(ranges)
    values = tuple({name: scale_unit(float(row[j]), *ranges[name], integer=name in integer,
                                     log=name in log) for j, name in enumerate(names)}
                   for row in unit)
    sweep_data = {"description": description or f"sensitivity ({method}) from {source}",
                  "reps": reps, "seed": seed, "block": block, "record": [], "engine": engine,
                  "base": base, "points": [dict(v) for v in values]}
    if max_ticks is not None:
        sweep_data["max_ticks"] = max_ticks
    if grid is not None:
        sweep_data["grid"] = grid
    sweep = parse_spec(sweep_data, source=source, dry_run=dry_run)
    return SensitivitySpec(
        source=source, text=text, description=description, method=method, n=n, reps=reps,
        seed=seed, sample_seed=sample_seed, outputs=outputs, ranges=ranges,
        integer=frozenset(integer), log=frozenset(log), second_order=second_order, levels=levels,
        bootstrap=bootstrap, conf_level=float(conf_level), base=base, grid=grid, settings=settings,
        unit=unit, values=values, sweep=sweep)


# --- parts -------------------------------------------------------------------------

def _draw(method: str, n: int, d: int, second_order: bool, levels: int, seed: int) -> np.ndarray:
    """SALib's design in the unit cube: Saltelli's (Sobol' sequence, scrambled) or Morris
    trajectories on ``levels`` levels."""
    import warnings

    problem = {"num_vars": d, "names": [f"x{j}" for j in range(d)], "bounds": [[0.0, 1.0]] * d}
    with warnings.catch_warnings():  # SALib's and scipy's advice is for other designs than ours
        warnings.simplefilter("ignore", UserWarning)
        warnings.simplefilter("ignore", FutureWarning)
        if method == "sobol":
            from SALib.sample import sobol
            return sobol.sample(problem, n, calc_second_order=second_order, scramble=True, seed=seed)
        from SALib.sample import morris
        # SALib up to 1.5.1 draws Morris trajectories from NumPy's global generator and
        # seeds it only for a true seed (``if seed:``): seed 0, the default sample_seed,
        # was not seeded at all. Seeded here for every seed (newer SALib draws from its
        # own Generator and ignores the global one), and the global generator restored.
        state = np.random.get_state()
        np.random.seed(seed)
        try:
            return morris.sample(problem, n, num_levels=levels, seed=seed)
        finally:
            np.random.set_state(state)


def _ranges(table: Any, base: dict, grid: dict | None) -> tuple[dict, set]:
    if not isinstance(table, dict) or not table:
        raise ConfigError("ranges must be a non-empty table: parameter = [lo, hi]")
    ranges, integer = {}, set()
    for key, rng in table.items():
        if key not in PARAMETERS:
            raise ConfigError(f"ranges: {unknown_key_error(key)}")
        kind = type(PARAMETERS[key].default)
        if kind not in (int, float):
            raise ConfigError(f"ranges.{key}: only numeric parameters have ranges; "
                              f"vary {key} with [grid]")
        if key in base:
            raise ConfigError(f"{key} is fixed in [base] and varied in [ranges]; keep one")
        if grid is not None and key in grid:
            raise ConfigError(f"{key} is in both [grid] and [ranges]; vary it in one")
        if (not isinstance(rng, list) or len(rng) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rng)
                or not all(math.isfinite(v) for v in rng)):
            raise ConfigError(f"ranges.{key} must be [lo, hi] with two finite numbers, got {rng!r}")
        lo, hi = rng
        if kind is int:
            if not all(float(v).is_integer() for v in rng):
                raise ConfigError(f"ranges.{key}: {key} is an integer, so lo and hi must be "
                                  f"integers, got {rng!r}")
            lo, hi = int(lo), int(hi)
            integer.add(key)
        else:
            lo, hi = float(lo), float(hi)
        if lo == hi:
            raise ConfigError(f"ranges.{key}: empty range [{lo}, {hi}]: lo must be < hi "
                              f"(fix {key} in [base] instead)")
        if lo > hi:
            raise ConfigError(f"ranges.{key}: inverted range [{lo}, {hi}]: lo must be < hi")
        ranges[key] = (lo, hi)
    return ranges, integer


def _log(log: Any, ranges: dict) -> set:
    if not isinstance(log, list) or not all(isinstance(k, str) for k in log):
        raise ConfigError(f"log must be a list of parameter names, got {log!r}")
    for key in log:
        if key not in ranges:
            raise ConfigError(f"log: {key!r} has no range in [ranges]")
        if ranges[key][0] <= 0:
            raise ConfigError(f"log: {key} needs lo > 0 for a log scale, got {ranges[key][0]}")
    return set(log)


def _check_ends(ranges: dict, fixed: dict, setting: dict) -> None:
    """Both ends of every range must be valid values of the parameter (the design only
    takes values between them)."""
    where = f" (with {setting_label(setting)})" if setting else ""
    for key, (lo, hi) in ranges.items():
        for end, value in (("lo", lo), ("hi", hi)):
            try:
                make_params(fixed | {key: value})
            except ConfigError as e:
                raise ConfigError(f"ranges.{key}: {end} = {value} is not a valid value{where}: {e}") from None


def output_columns(params) -> list[str]:
    """The numeric columns of the runs table a configuration produces (what
    ``outputs`` may name, with :data:`DERIVED_OUTPUTS`): from a one-tick run of the
    reference twin, so a metric a new engine version records is available at once."""
    from ..api import simulate
    from ..result import param_columns

    runs = simulate(params.replace(max_ticks=1), reps=1, engine="reference").runs
    skip = set(_ID_COLUMNS) | set(param_columns(params))
    numeric = pd.api.types.is_numeric_dtype
    return [c for c in runs.columns if c not in skip and c not in LABEL_COLUMNS
            and numeric(runs[c].dtype) and not pd.api.types.is_bool_dtype(runs[c].dtype)]


def _outputs(outputs: Any, settings: tuple, fixed: dict) -> tuple:
    if outputs is None:
        raise ConfigError("outputs is missing: the runs-table metrics to analyse, e.g. "
                          "[\"accuracy\", \"end_tick\", \"events_observed\"]")
    if isinstance(outputs, str):
        outputs = [outputs]
    if not isinstance(outputs, list) or not outputs or not all(isinstance(o, str) for o in outputs):
        raise ConfigError(f"outputs must be a non-empty list of runs-table columns, got {outputs!r}")
    if len(set(outputs)) != len(outputs):
        raise ConfigError(f"outputs lists a column twice: {outputs!r}")
    valid: list[str] = []
    for setting in settings:  # per-area columns depend on the number of areas
        for c in output_columns(make_params(fixed | setting)):
            if c not in valid:
                valid.append(c)
    valid += list(DERIVED_OUTPUTS)
    for o in outputs:
        if o in LABEL_COLUMNS:
            raise ConfigError(f"outputs: {o} is {LABEL_COLUMNS[o]}, a label rather than a numeric "
                              f"measure (its mean means nothing); use accuracy or frac_<k>")
        if o not in valid:
            raise ConfigError(f"outputs: unknown output {o!r}; valid outputs: {', '.join(valid)}")
    return tuple(outputs)


