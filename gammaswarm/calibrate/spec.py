"""Calibration files: TOML -> a validated :class:`CalibrationSpec`.

Everything a calibration could trip on is refused here, in one line naming the file and
the key, before anything runs or is written: unknown keys, types, ranges, a fitted
parameter that cannot be fitted, a target whose statistic, column or design point is
wrong, a budget too small for the method. The format is documented in
``docs/calibration.md``.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import as_int, check_head, read_toml_file
from ..params import PARAMETERS, ConfigError, make_params, unknown_key_error

__all__ = ["CalibrationSpec", "FittedParameter", "Target", "load_calibration_spec",
           "parse_calibration_spec", "METHODS", "STATISTICS", "FORMAT"]

FORMAT = "gammaswarm-calibration/1"
METHODS = ("abc", "optimize")
STATISTICS = ("mean", "median", "quantile", "fraction_below", "std")
TOP_KEYS = ("description", "method", "reps", "seed", "budget", "max_ticks", "base",
            "parameters", "targets", "population", "acceptance", "batch")
PARAM_KEYS = ("low", "high", "log", "choices")
TARGET_KEYS = ("name", "statistic", "column", "value", "sd", "q", "threshold", "where")
DEFAULT_POPULATION = 50
DEFAULT_ACCEPTANCE = 0.5
DEFAULT_BATCH = 16
_ID_COLUMNS = ("run_id", "point", "rep", "seed")


@dataclass(frozen=True)
class FittedParameter:
    """A prior (abc) or search range (optimize): uniform on [low, high] (log-uniform with
    ``log``), or uniform over ``choices``. ``kind`` is float, int or choice."""

    name: str
    kind: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple = ()

    def to_json(self) -> dict:
        if self.kind == "choice":
            return {"name": self.name, "choices": list(self.choices)}
        return {"name": self.name, "kind": self.kind, "low": self.low, "high": self.high,
                "log": self.log}

    @property
    def width(self) -> float:
        """The range's width on the parameter's own scale (log10 units when ``log``)."""
        if self.kind == "choice":
            return float("nan")
        if self.log:
            return math.log10(self.high) - math.log10(self.low)
        return float(self.high - self.low)


@dataclass(frozen=True)
class Target:
    """An observed statistic of a runs-table column at design point ``point`` (the base
    with ``where``, index into :attr:`CalibrationSpec.where_points`)."""

    index: int
    name: str
    statistic: str
    column: str
    value: float
    sd: float
    q: float | None = None
    threshold: float | None = None
    where: dict = field(default_factory=dict)
    point: int = 0

    @property
    def label(self) -> str:
        if self.statistic == "quantile":
            stat = f"quantile({self.q:g})"
        elif self.statistic == "fraction_below":
            stat = f"fraction_below({self.threshold:g})"
        else:
            stat = self.statistic
        where = ", ".join(f"{k}={v}" for k, v in self.where.items())
        return f"{stat} of {self.column}" + (f" [{where}]" if where else "")

    def to_json(self) -> dict:
        out = {"name": self.name, "statistic": self.statistic, "column": self.column,
               "value": self.value, "sd": self.sd}
        if self.q is not None:
            out["q"] = self.q
        if self.threshold is not None:
            out["threshold"] = self.threshold
        if self.where:
            out["where"] = dict(self.where)
        return out


@dataclass(frozen=True)
class CalibrationSpec:
    source: str
    text: str
    method: str
    reps: int
    seed: int
    budget: int
    base: dict
    parameters: tuple          # FittedParameter, file order
    targets: tuple             # Target, file order
    where_points: tuple        # distinct `where` tables, in order of first use
    population: int            # abc: particles kept per generation
    acceptance: float          # abc: share of a generation's proposals kept
    batch: int                 # sets simulated per generation (abc) or per round (optimize)
    description: str = ""
    max_ticks: int | None = None
    hash: str = ""

    @property
    def names(self) -> tuple:
        return tuple(p.name for p in self.parameters)

    @property
    def rounds(self) -> int:
        """Generations (abc) or rounds of asks (optimize): the budget in whole batches,
        the last round of optimize possibly smaller."""
        if self.method == "abc":
            return self.budget // self.batch
        return -(-self.budget // self.batch)

    @property
    def n_sets(self) -> int:
        """Parameter sets simulated."""
        return self.rounds * self.batch if self.method == "abc" else self.budget

    @property
    def n_runs(self) -> int:
        return self.n_sets * len(self.where_points) * self.reps

    def fixed(self) -> dict:
        fixed = dict(self.base)
        if self.max_ticks is not None:
            fixed["max_ticks"] = self.max_ticks
        return fixed

    def design(self, values: dict) -> list:
        """The parameters of every design point of one parameter set: the base, then a
        point's ``where``, then the fitted values."""
        fixed = self.fixed()
        return [make_params(fixed | where | values) for where in self.where_points]

    def identity(self) -> dict:
        return {"format": FORMAT, "method": self.method, "reps": self.reps, "seed": self.seed,
                "budget": self.budget, "base": make_params(self.fixed()).to_dict(),
                "parameters": [p.to_json() for p in self.parameters],
                "targets": [t.to_json() for t in self.targets], "population": self.population,
                "acceptance": self.acceptance, "batch": self.batch}


# --- loading ---------------------------------------------------------------------

def load_calibration_spec(path: str | Path) -> CalibrationSpec:
    data, text = read_toml_file(path, "calibration")
    return parse_calibration_spec(data, source=str(path), text=text)


def parse_calibration_spec(data: dict, source: str = "<calibration>", text: str = "") -> CalibrationSpec:
    try:
        return _parse(data, source, text)
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}") from None


def _parse(data: dict, source: str, text: str) -> CalibrationSpec:
    description, method = check_head(data, TOP_KEYS, "calibration", METHODS)
    reps = as_int(data.get("reps", 32), "reps", 1)
    seed = as_int(data.get("seed", 1), "seed", 0)
    if "budget" not in data:
        raise ConfigError("budget is missing: the most parameter sets to simulate, e.g. budget = 400")
    budget = as_int(data["budget"], "budget", 1)
    from ..sweep.spec import _param_table  # here: sweep.spec loads pandas, and --help reads this module

    base = _param_table(data.get("base", {}), "base")
    max_ticks = data.get("max_ticks")
    if max_ticks is not None:
        if "max_ticks" in base:
            raise ConfigError("max_ticks is given both at the top level and in [base]; keep one")
        max_ticks = as_int(max_ticks, "max_ticks", 1)
    fixed = dict(base) | ({"max_ticks": max_ticks} if max_ticks is not None else {})
    try:
        make_params(fixed)
    except ConfigError as e:
        raise ConfigError(f"base: {e}") from None

    parameters = _parameters(data.get("parameters"), fixed)
    names = {p.name for p in parameters}
    targets, where_points = _targets(data.get("targets"), fixed, names)

    for key in ("population", "acceptance") if method == "optimize" else ("batch",):
        if key in data:
            raise ConfigError(f"{key} applies to method = "
                              f"{'abc' if method == 'optimize' else 'optimize'} only; remove it")
    population = as_int(data.get("population", DEFAULT_POPULATION), "population", 2)
    acceptance = data.get("acceptance", DEFAULT_ACCEPTANCE)
    if (isinstance(acceptance, bool) or not isinstance(acceptance, (int, float))
            or not 0 < acceptance <= 1):
        raise ConfigError(f"acceptance must be a number in (0, 1], got {acceptance!r}")
    acceptance = float(acceptance)
    if method == "abc":
        batch = max(population, round(population / acceptance))
        if budget < batch:
            raise ConfigError(f"budget = {budget} is less than one generation of ABC-SMC "
                              f"(population / acceptance = {batch} parameter sets); raise the "
                              f"budget or lower the population")
    else:
        batch = min(as_int(data.get("batch", DEFAULT_BATCH), "batch", 1), budget)
    spec = CalibrationSpec(source=source, text=text, method=method, reps=reps, seed=seed,
                           budget=budget, base=base, parameters=parameters, targets=targets,
                           where_points=where_points, population=population,
                           acceptance=acceptance, batch=batch, description=description,
                           max_ticks=max_ticks)
    digest = hashlib.sha256(json.dumps(spec.identity(), sort_keys=True).encode()).hexdigest()
    return _replace(spec, hash=digest)


def _replace(spec: CalibrationSpec, **kw) -> CalibrationSpec:
    import dataclasses
    return dataclasses.replace(spec, **kw)


def _parameters(table: Any, fixed: dict) -> tuple:
    if not isinstance(table, dict) or not table:
        raise ConfigError("parameters is missing or empty: give at least one [parameters.NAME] "
                          "table with low and high, or choices")
    out = []
    for name, entry in table.items():
        where = f"parameters.{name}"
        if name not in PARAMETERS:
            raise ConfigError(f"{where}: {unknown_key_error(name)}")
        f = PARAMETERS[name]
        if f.metadata["shape"] != "scalar":
            raise ConfigError(f"{where}: {name} is a list; only single-valued parameters can be fitted")
        if name in ("algorithm", "env", "preset"):
            raise ConfigError(f"{where}: {name} names a layer of parameters; fit the parameters "
                              f"themselves, or calibrate each {name} in its own file")
        if not isinstance(entry, dict):
            raise ConfigError(f"{where} must be a table with low and high, or choices")
        for key in entry:
            if key not in PARAM_KEYS:
                raise ConfigError(f"unknown key {key!r} in [{where}]; valid keys: {', '.join(PARAM_KEYS)}")
        default = f.default
        if "choices" in entry:
            if any(k in entry for k in ("low", "high", "log")):
                raise ConfigError(f"{where}: give either choices or low/high, not both")
            choices = entry["choices"]
            if not isinstance(choices, list) or len(choices) < 2:
                raise ConfigError(f"{where}.choices must be a list of at least two values, got {choices!r}")
            seen = []
            for value in choices:
                try:
                    coerced = make_params(fixed | {name: value}).to_dict()[name]
                except ConfigError as e:
                    raise ConfigError(f"{where}.choices: {value!r} is not a valid value: {e}") from None
                if coerced in seen:
                    raise ConfigError(f"{where}.choices lists {value!r} twice")
                seen.append(coerced)
            out.append(FittedParameter(name, "choice", choices=tuple(seen)))
            continue
        if isinstance(default, (bool, str)):
            raise ConfigError(f"{where}: {name} is not numeric; give choices = [...]")
        for key in ("low", "high"):
            if key not in entry:
                raise ConfigError(f"{where}.{key} is missing")
            v = entry[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"{where}.{key} must be a finite number, got {v!r}")
        lo, hi = entry["low"], entry["high"]
        kind = "int" if isinstance(default, int) else "float"
        if kind == "int":
            if not (float(lo).is_integer() and float(hi).is_integer()):
                raise ConfigError(f"{where}: {name} is an integer, so low and high must be "
                                  f"integers, got {lo!r} and {hi!r}")
            lo, hi = int(lo), int(hi)
        else:
            lo, hi = float(lo), float(hi)
        if not lo < hi:
            raise ConfigError(f"{where}: low must be < high, got {lo!r} and {hi!r}")
        log = entry.get("log", False)
        if not isinstance(log, bool):
            raise ConfigError(f"{where}.log must be true or false, got {log!r}")
        if log and lo <= 0:
            raise ConfigError(f"{where}: a log scale needs low > 0, got {lo!r}")
        for end, value in (("low", lo), ("high", hi)):
            try:
                make_params(fixed | {name: value})
            except ConfigError as e:
                raise ConfigError(f"{where}.{end} = {value!r} is not a valid value: {e}") from None
        out.append(FittedParameter(name, kind, lo, hi, log))
    return tuple(out)


def _targets(targets: Any, fixed: dict, fitted: set) -> tuple[tuple, tuple]:
    if not isinstance(targets, list) or not targets or not all(isinstance(t, dict) for t in targets):
        raise ConfigError("targets is missing or empty: give at least one [[targets]] table "
                          "with statistic, column, value and sd")
    where_points: list[dict] = []
    keys: list[str] = []
    columns_at: dict[str, list] = {}
    out = []
    for i, t in enumerate(targets):
        at = f"targets[{i}]"
        for key in t:
            if key not in TARGET_KEYS:
                raise ConfigError(f"unknown key {key!r} in {at}; valid keys: {', '.join(TARGET_KEYS)}")
        statistic = t.get("statistic")
        if statistic not in STATISTICS:
            raise ConfigError(f"{at}.statistic must be one of {', '.join(STATISTICS)}; got {statistic!r}")
        q = threshold = None
        if statistic == "quantile":
            if "q" not in t:
                raise ConfigError(f"{at}: statistic = quantile needs q (e.g. q = 0.9)")
            q = t["q"]
            if isinstance(q, bool) or not isinstance(q, (int, float)) or not 0 <= q <= 1:
                raise ConfigError(f"{at}.q must be a number in [0, 1], got {q!r}")
            q = float(q)
        elif "q" in t:
            raise ConfigError(f"{at}: q applies to statistic = quantile only")
        if statistic == "fraction_below":
            if "threshold" not in t:
                raise ConfigError(f"{at}: statistic = fraction_below needs threshold (e.g. threshold = 2e6)")
            threshold = t["threshold"]
            if (isinstance(threshold, bool) or not isinstance(threshold, (int, float))
                    or not math.isfinite(threshold)):
                raise ConfigError(f"{at}.threshold must be a finite number, got {threshold!r}")
            threshold = float(threshold)
        elif "threshold" in t:
            raise ConfigError(f"{at}: threshold applies to statistic = fraction_below only")
        for key in ("value", "sd"):
            if key not in t:
                raise ConfigError(f"{at}.{key} is missing")
            v = t[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"{at}.{key} must be a finite number, got {v!r}")
        if not t["sd"] > 0:
            raise ConfigError(f"{at}.sd must be > 0, got {t['sd']!r}")
        where = t.get("where", {})
        if not isinstance(where, dict):
            raise ConfigError(f"{at}.where must be a table of parameters, e.g. "
                              f"where = {{ termination = \"opinion\" }}")
        for key, value in where.items():
            if key not in PARAMETERS:
                raise ConfigError(f"{at}.where: {unknown_key_error(key)}")
            if key in fitted:
                raise ConfigError(f"{at}.where sets {key}, which is fitted; a fitted parameter "
                                  f"takes its fitted value at every design point")
        try:
            params = make_params(fixed | where)
        except ConfigError as e:
            raise ConfigError(f"{at}.where: {e}") from None
        key = json.dumps(where, sort_keys=True)
        if key not in keys:
            keys.append(key)
            where_points.append(dict(where))
        point = keys.index(key)
        column = t.get("column")
        if not isinstance(column, str):
            raise ConfigError(f"{at}.column must be a runs-table column name, e.g. \"end_tick\"")
        if key not in columns_at:
            columns_at[key] = output_columns(params)
        if column not in columns_at[key]:
            raise ConfigError(f"{at}.column: unknown runs-table column {column!r}; valid columns: "
                              f"{', '.join(columns_at[key])}")
        name = t.get("name", "")
        if not isinstance(name, str):
            raise ConfigError(f"{at}.name must be a string, got {name!r}")
        out.append(Target(index=i, name=name or f"t{i}", statistic=statistic, column=column,
                          value=float(t["value"]), sd=float(t["sd"]), q=q, threshold=threshold,
                          where=dict(where), point=point))
    names = [t.name for t in out]
    for n in names:
        if names.count(n) > 1:
            raise ConfigError(f"targets: the name {n!r} is used twice")
    return tuple(out), tuple(where_points)


def output_columns(params) -> list[str]:
    """The numeric runs-table columns a configuration produces (from a one-tick run of
    the reference twin: cheap, and any column a new version records is available)."""
    import pandas as pd

    from ..api import simulate
    from ..result import param_columns

    runs = simulate(params.replace(max_ticks=1), reps=1, engine="reference").runs
    skip = set(_ID_COLUMNS) | set(param_columns(params))
    return [c for c in runs.columns if c not in skip and pd.api.types.is_numeric_dtype(runs[c].dtype)
            and not pd.api.types.is_bool_dtype(runs[c].dtype)]


