"""Sweep files: TOML -> a validated :class:`SweepSpec` with every design point expanded
into full :class:`~gammaswarm.params.Params`.

Everything a sweep could trip on is checked here, before anything runs or is written:
unknown keys, types, ranges, empty designs, duplicate grid values, and every design point
through ``make_params`` and the engine's own limits, with the memory one repetition of it
needs. Errors are :class:`ConfigError` with one line naming the file and the key. The
file format is documented in ``docs/sweeps.md``.

The design points are not held in memory: :class:`Design` builds point ``i`` from the
parts when asked, so a grid of 10^6 points costs one pass to validate and hash, not
gigabytes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from operator import attrgetter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import as_int, read_toml_file
from ..params import PARAMETERS, ConfigError, Params, make_params, unknown_key_error
from ..result import TABLES
from .design import SAMPLE_METHODS, SampleDesign, check_disjoint, is_power_of_two

__all__ = ["SweepSpec", "DesignPoint", "Design", "load_spec", "parse_spec", "DEFAULT_BLOCK"]

DEFAULT_BLOCK = 64
DEFAULT_SEED = 1
RECORDABLE = tuple(t for t in TABLES if t != "runs")  # runs are always recorded
ENGINES = ("fast", "reference")
TOP_KEYS = ("description", "base", "reps", "seed", "max_ticks", "block", "record", "engine",
            "grid", "points", "sample")
SAMPLE_KEYS = ("method", "n", "seed", "ranges", "log")
FORMAT = "gammaswarm-sweep/1"
# Every design point is validated (and hashed) before anything runs, about 30 us each: a
# larger design would take minutes before the first task, and a sweep of it years.
MAX_POINTS = 10_000_000
#: a dry run validates every point of a design of at most this many (a few seconds);
#: of a larger one only the points it lists, so that it costs what it prints
DRY_RUN_POINTS = 100_000
DRY_RUN_LISTED = 60


@dataclass(frozen=True)
class DesignPoint:
    """One configuration of the design: ``index`` is its position in the expansion,
    ``overrides`` what the design parts set on top of the base, ``params`` the result."""

    index: int
    overrides: dict
    params: Params

    @property
    def label(self) -> str:
        return design_label(self.overrides)


def design_label(overrides: dict) -> str:
    return ", ".join(f"{k}={format_value(v)}" for k, v in overrides.items()) or "base"


class Design(Sequence):
    """The design points in index order, built on demand: the cartesian product
    grid x points x sample (grid outermost, its last key fastest), each point the base
    parameters with its overrides. ``design[i]`` is a :class:`DesignPoint`; slices give
    lists. Only the parts are stored (and the sampler's unit points), never the product."""

    def __init__(self, fixed: dict, grid: dict | None, points_list: list | None,
                 sample: SampleDesign | None):
        self.fixed = fixed
        self._names = list(grid) if grid else []
        self._values = [grid[n] for n in self._names] if grid else []
        self._points = points_list if points_list is not None else [{}]
        self._sample = sample
        self._unit = sample.unit_points() if sample is not None else None
        self._n_sample = sample.n if sample is not None else 1
        self._n_grid = math.prod(len(v) for v in self._values)
        self._len = self._n_grid * len(self._points) * self._n_sample
        self._recent: dict[int, DesignPoint] = {}

    def __len__(self) -> int:
        return self._len

    def overrides(self, index: int) -> dict:
        """What the design parts set for point ``index``."""
        g, rest = divmod(index, len(self._points) * self._n_sample)
        q, u = divmod(rest, self._n_sample)
        out = {}
        digits = []
        for values in reversed(self._values):  # the last grid key varies fastest
            g, d = divmod(g, len(values))
            digits.append(d)
        for name, values, d in zip(self._names, self._values, reversed(digits)):
            out[name] = values[d]
        out.update(self._points[q])
        if self._sample is not None:
            out.update(self._sample.point(self._unit[u]))
        return out

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(self._len))]
        if index < 0:
            index += self._len
        if not 0 <= index < self._len:
            raise IndexError(f"design point {index} out of range (0..{self._len - 1})")
        hit = self._recent.get(index)
        if hit is None:
            overrides = self.overrides(index)
            hit = DesignPoint(index, overrides, make_params(self.fixed | overrides))
            if len(self._recent) >= 256:
                self._recent.pop(next(iter(self._recent)))
            self._recent[index] = hit
        return hit

    def keys(self) -> tuple:
        """The parameters the design varies, in file order: grid, points, sample."""
        keys: dict[str, None] = dict.fromkeys(self._names)
        for point in self._points:
            keys.update(dict.fromkeys(point))
        if self._sample is not None:
            keys.update(dict.fromkeys(self._sample.ranges))
        return tuple(keys)


@dataclass(frozen=True)
class SweepSpec:
    source: str
    base: dict
    reps: int
    seed: int
    block: int
    record: tuple
    engine: str
    max_ticks: int | None
    grid: dict | None
    points_list: list | None
    sample: SampleDesign | None
    description: str
    points: Design           # DesignPoint, in index order (built on demand)
    design_keys: tuple       # parameters the design varies, in file order
    hash: str = ""           # of the identity (below), computed as the points are validated
    max_areas: int = 2       # the most areas (or options: paths) of any point
    rep_peak: int = 0        # bytes one repetition of the hungriest point needs (memory.py)
    rep_peak_point: int = 0  # that point
    rep_tables: int = 0      # bytes of the largest repetition's result tables
    loops: tuple = ()        # keys of the run loops the points need (engine.loop_key)
    validated: int | None = None  # points validated, when not all (a dry run of a large design)

    @property
    def n_runs(self) -> int:
        return len(self.points) * self.reps

    def with_block(self, block: int | None) -> "SweepSpec":
        if block is None:
            return self
        return dataclasses.replace(self, block=as_int(block, "block", 1))

    def identity(self) -> dict:
        """What determines the results: two specs with the same identity produce the
        same dataset (the block size and the file's formatting do not matter). ``hash``
        is the SHA-256 of this, as JSON with sorted keys, computed point by point."""
        return {"format": FORMAT, "engine": self.engine, "reps": self.reps, "seed": self.seed,
                "record": sorted(self.record),
                "points": [p.params.to_dict() for p in self.points]}

    def to_toml(self) -> str:
        """The spec as run, as a sweep file that parses back to the same identity."""
        lines = [f"# gammaswarm sweep, as run (from {self.source})"]
        if self.description:
            lines.append(f"description = {_toml(self.description)}")
        lines += [f"reps = {self.reps}", f"seed = {self.seed}", f"block = {self.block}",
                  f"record = {_toml(list(self.record))}", f"engine = {_toml(self.engine)}"]
        if self.max_ticks is not None:
            lines.append(f"max_ticks = {self.max_ticks}")
        lines += _toml_table("base", self.base)
        if self.grid is not None:
            lines += _toml_table("grid", self.grid)
        for point in self.points_list or []:
            lines += _toml_table("points", point, array=True)
        if self.sample is not None:
            s = self.sample
            head = {"method": s.method, "n": s.n, "seed": s.seed}
            if s.log:
                head["log"] = [k for k in s.ranges if k in s.log]
            lines += _toml_table("sample", head)
            lines += _toml_table("sample.ranges", {k: list(v) for k, v in s.ranges.items()})
        return "\n".join(lines) + "\n"


# --- loading ---------------------------------------------------------------------

def load_spec(path: str | Path, *, dry_run: bool = False) -> SweepSpec:
    data, _ = read_toml_file(path, "sweep")
    return parse_spec(data, source=str(path), dry_run=dry_run)


def parse_spec(data: dict, source: str = "<sweep>", *, dry_run: bool = False) -> SweepSpec:
    """``dry_run``: validate only the points a dry run lists when the design has more
    than DRY_RUN_POINTS (``validated`` says how many); such a spec must not be run."""
    try:
        return _parse(data, source, dry_run)
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}") from None


def _parse(data: dict, source: str, dry_run: bool = False) -> SweepSpec:
    _check_keys(data, TOP_KEYS, "key", "in the sweep file")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"description must be a string, got {description!r}")
    base = _param_table(data.get("base", {}), "base")
    reps = as_int(data.get("reps", 1), "reps", 1)
    seed = as_int(data.get("seed", DEFAULT_SEED), "seed", 0)
    block = as_int(data.get("block", DEFAULT_BLOCK), "block", 1)
    record = _record(data.get("record", ["timeseries"]))
    engine = data.get("engine", "fast")
    if engine not in ENGINES:
        raise ConfigError(f"engine must be one of {', '.join(ENGINES)}; got {engine!r}")
    max_ticks = data.get("max_ticks")
    fixed = dict(base)
    if max_ticks is not None:
        if "max_ticks" in base:
            raise ConfigError("max_ticks is given both at the top level and in [base]; keep one")
        max_ticks = as_int(max_ticks, "max_ticks", 1)
        fixed["max_ticks"] = max_ticks
    try:
        make_params(fixed)
    except ConfigError as e:
        raise ConfigError(f"base: {e}") from None

    grid = _grid(data["grid"]) if "grid" in data else None
    points_list = _points(data["points"]) if "points" in data else None
    sample = _sample(data["sample"]) if "sample" in data else None

    n_points = (math.prod(len(v) for v in grid.values()) if grid else 1) * \
        (len(points_list) if points_list else 1) * (sample.n if sample else 1)
    if n_points > MAX_POINTS:
        raise ConfigError(f"the design has {n_points:,} points, more than {MAX_POINTS:,} (each is "
                          f"validated before anything runs); split the sweep into several files")
    check_disjoint({"grid": [dict.fromkeys(grid)] if grid else [],
                    "points": points_list or [],
                    "sample": [dict.fromkeys(sample.ranges)] if sample else []})
    design = Design(fixed, grid, points_list, sample)
    spec = SweepSpec(source=source, base=base, reps=reps, seed=seed, block=block, record=record,
                     engine=engine, max_ticks=max_ticks, grid=grid, points_list=points_list,
                     sample=sample, description=description, points=design,
                     design_keys=design.keys())
    limit = DRY_RUN_LISTED if dry_run and len(design) > DRY_RUN_POINTS else None
    return dataclasses.replace(spec, **_validate_points(spec, limit))


def _validate_points(spec: SweepSpec, limit: int | None = None) -> dict:
    """One pass over every design point (none is kept): its parameters through
    ``make_params`` and the engine's limits, the spec hash, the most areas and the
    memory of the hungriest repetition."""
    from ..engine import loop_key
    from ..engine.layout import kernel_params
    from ..memory import _signature, rep_memory

    design = spec.points
    samples, robots, events = ("samples" in spec.record, "robots" in spec.record,
                               "events" in spec.record)
    trace = "trace" in spec.record
    if trace and spec.engine != "fast":
        raise ConfigError("record = [\"trace\"] needs engine = \"fast\" (the reference twin does not trace)")
    if trace:
        from ..memory import check_trace
    head = json.dumps({"engine": spec.engine, "format": FORMAT}, sort_keys=True, separators=(",", ":"))
    tail = json.dumps({"record": sorted(spec.record), "reps": spec.reps, "seed": spec.seed},
                      sort_keys=True, separators=(",", ":"))
    digest = hashlib.sha256()
    digest.update((head[:-1] + ',"points":[').encode())
    names = tuple(PARAMETERS)
    get_all = attrgetter(*names)
    max_areas, peak, peak_point, tables = 0, -1, 0, 0
    seen: set = set()
    loops: set = set()
    for index in range(len(design) if limit is None else min(limit, len(design))):
        overrides = design.overrides(index)
        try:
            params = make_params(design.fixed | overrides)
            signature = _signature(params, samples, robots, events, trace)
            if signature not in seen:
                if spec.engine == "fast":
                    kernel_params(params, rec_samples=samples, rec_events=events)  # 63-bit timer keys
                if trace:
                    check_trace(params)
                seen.add(signature)
            if spec.engine == "fast":
                loops.add(loop_key(params))
        except ConfigError as e:
            raise ConfigError(f"design point {index} ({design_label(overrides)}): {e}") from None
        values = dict(zip(names, get_all(params)))
        values["rates"] = list(params.rates)
        digest.update(((b"," if index else b"")
                       + json.dumps(values, sort_keys=True, separators=(",", ":")).encode()))
        max_areas = max(max_areas, params.n_areas, params.n_options)  # per-option columns too (paths)
        m = rep_memory(params, samples=samples, robots=robots, events=events, trace=trace,
                       signature=signature)
        if m.peak > peak:
            peak, peak_point = m.peak, index
        tables = max(tables, m.tables)
    digest.update(("]," + tail[1:]).encode())
    return {"hash": digest.hexdigest() if limit is None else "", "max_areas": max_areas,
            "rep_peak": peak, "rep_peak_point": peak_point, "rep_tables": tables,
            "loops": tuple(sorted(loops)), "validated": None if limit is None else index + 1}


# --- parts -------------------------------------------------------------------------

def _check_keys(table: dict, valid, what: str, where: str) -> None:
    for key in table:
        if key not in valid:
            raise ConfigError(f"unknown {what} {key!r} {where}; valid keys: {', '.join(valid)}")


def _param_table(table: Any, where: str) -> dict:
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table of parameters, got {table!r}")
    for key, value in table.items():
        if key not in PARAMETERS:
            raise ConfigError(f"{where}: {unknown_key_error(key)}")
        if isinstance(value, dict):
            raise ConfigError(f"{where}.{key} must be a value, not a table")
    return dict(table)


def _grid(grid: Any) -> dict:
    grid = _param_table(grid, "grid")
    if not grid:
        raise ConfigError("grid is empty: give at least one parameter and its list of values")
    for key, values in grid.items():
        if not isinstance(values, list):
            raise ConfigError(f"grid.{key} must be a list of values, got {values!r}")
        if not values:
            raise ConfigError(f"grid.{key} is empty: give at least one value")
        meta = PARAMETERS[key].metadata
        if meta["shape"] != "scalar" and not all(isinstance(v, list) for v in values):
            example = "[[5e-5, 1e-4], [5e-5, 6.67e-5]]" if meta["shape"] == "per_area" else \
                "[[], [[3000000, 1e-4, 5e-5]]]"
            raise ConfigError(f"grid.{key} must be a list of {meta['column'] or key} lists, e.g. {example}")
        seen: dict = {}
        for v in values:
            norm = _normalized(key, v)
            if norm in seen:
                raise ConfigError(f"grid.{key} lists {format_value(v)} twice; give each value once "
                              f"(every value is a design point of its own)")
            seen[norm] = v
    return grid


def _normalized(key: str, value: Any) -> Any:
    """A grid value as the parameter takes it (1 and 1.0 are one float value), hashable."""
    from ..params import coerce_value

    try:
        value = coerce_value(key, value)
    except ConfigError:  # reported, with its design point, when the points are validated
        pass
    return json.dumps(value, sort_keys=True)


def _points(points: Any) -> list:
    if not isinstance(points, list) or not all(isinstance(p, dict) for p in points):
        raise ConfigError("points must be an array of tables ([[points]] sections)")
    if not points:
        raise ConfigError("points is empty: give at least one [[points]] table")
    return [_param_table(p, f"points[{i}]") for i, p in enumerate(points)]


def _sample(sample: Any) -> SampleDesign:
    if not isinstance(sample, dict):
        raise ConfigError("sample must be a table ([sample])")
    _check_keys(sample, SAMPLE_KEYS, "key", "in [sample]")
    method = sample.get("method")
    if method not in SAMPLE_METHODS:
        raise ConfigError(f"sample.method must be one of {', '.join(SAMPLE_METHODS)}; got {method!r}")
    if "n" not in sample:
        raise ConfigError("sample.n is missing: how many points to draw")
    n = as_int(sample["n"], "sample.n", 1)
    if method == "sobol" and not is_power_of_two(n):
        raise ConfigError(f"sample.n must be a power of 2 for sobol (its balance needs it), got {n}")
    seed = as_int(sample.get("seed", 0), "sample.seed", 0)
    ranges_in = sample.get("ranges")
    if not isinstance(ranges_in, dict) or not ranges_in:
        raise ConfigError("sample.ranges must be a non-empty table: parameter = [lo, hi]")
    ranges, integer = {}, set()
    for key, rng in ranges_in.items():
        if key not in PARAMETERS:
            raise ConfigError(f"sample.ranges: {unknown_key_error(key)}")
        kind = PARAMETERS[key].type
        if kind not in ("int", "float"):
            raise ConfigError(f"sample.ranges.{key}: only numeric parameters can be sampled; "
                              f"vary {key} with grid or points")
        if (not isinstance(rng, list) or len(rng) != 2
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rng)
                or not all(math.isfinite(v) for v in rng)):
            raise ConfigError(f"sample.ranges.{key} must be [lo, hi] with two finite numbers, got {rng!r}")
        lo, hi = rng
        if kind == "int":
            if not all(float(v).is_integer() for v in rng):
                raise ConfigError(f"sample.ranges.{key}: {key} is an integer, so lo and hi must be "
                                  f"integers, got {rng!r}")
            lo, hi = int(lo), int(hi)
            integer.add(key)
        else:
            lo, hi = float(lo), float(hi)
        if not lo < hi:
            raise ConfigError(f"sample.ranges.{key}: lo must be < hi, got {rng!r}")
        _check_end(key, "lo", lo)
        _check_end(key, "hi", hi)
        ranges[key] = (lo, hi)
    log = sample.get("log", [])
    if not isinstance(log, list) or not all(isinstance(k, str) for k in log):
        raise ConfigError(f"sample.log must be a list of parameter names, got {log!r}")
    for key in log:
        if key not in ranges:
            raise ConfigError(f"sample.log: {key!r} has no range in [sample.ranges]")
        if ranges[key][0] <= 0:
            raise ConfigError(f"sample.log: {key} needs lo > 0 for a log scale, got {ranges[key][0]}")
    return SampleDesign(method=method, n=n, seed=seed, ranges=ranges, integer=frozenset(integer),
                        log=frozenset(log))


def _check_end(key: str, end: str, value: Any) -> None:
    """A range end must be a valid value of its parameter: the sampler takes values up to
    it (random and Sobol' points never quite reach hi, so it would otherwise go unseen)."""
    from ..params import coerce_value

    try:
        coerce_value(key, value)
    except ConfigError as e:
        raise ConfigError(f"sample.ranges.{key}: {end} = {value} is not a valid value: {e}") from None


def _record(record: Any) -> tuple:
    if not isinstance(record, list) or not all(isinstance(name, str) for name in record):
        raise ConfigError(f"record must be a list of table names, e.g. record = [\"timeseries\"], "
                          f"got {record!r}")
    for name in record:
        if name not in RECORDABLE:
            raise ConfigError(f"record: unknown table {name!r}; valid: {', '.join(RECORDABLE)} "
                              f"(runs are always recorded)")
    return tuple(t for t in RECORDABLE if t in record)


# --- formatting ------------------------------------------------------------------

def format_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(format_value(x) for x in v) + "]"
    return str(v).lower() if isinstance(v, bool) else str(v)


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON string escapes are valid TOML basic strings
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def _toml_table(name: str, table: dict, array: bool = False) -> list[str]:
    head = f"[[{name}]]" if array else f"[{name}]"
    return ["", head] + [f"{k} = {_toml(v)}" for k, v in table.items()]
