"""Result tables of a batch of runs, shared by the engine and the reference twin.

An implementation hands over one :class:`RepRecord` per repetition (plain NumPy arrays);
:func:`build_result` turns them into the pandas tables of SPEC.md section 3. Column
names are documented in ``docs/model.md`` ("What is recorded").
"""

from __future__ import annotations

import json
import os
import tempfile
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from . import codes
from .errors import OutputError
from .outputs import RUN_COLUMNS
from .params import PARAMETERS, Params
from .tables import TABLES

if TYPE_CHECKING:  # pandas is loaded where a DataFrame is built: a sweep builds none
    import pandas as pd

REASON_CODE = codes.REASONS
#: reason names by code (the runs table's ``reason`` column)
REASONS = tuple(sorted(REASON_CODE, key=REASON_CODE.get))
#: the trace's phase column, by code (codes.NESTING .. codes.LOST, codes.EVENT_ROW)
TRACE_PHASES = tuple(sorted(codes.TRACE_PHASES, key=codes.TRACE_PHASES.get))




@dataclass
class RepRecord:
    """What one repetition produced. K = n_areas, N = n_robots."""

    end_tick: int
    reason: int                    # index into REASONS
    counts: np.ndarray             # [O+1] robots per opinion at the end; counts[O] = undecided
    #                                (O = n_options: the areas, or the paths under ``paths``)
    events_observed: int           # events perceived, summed over robots
    visits: np.ndarray             # [K] visits per area, summed over robots
    samples_per_area: np.ndarray   # [K] samples per area, summed over robots
    all_decided_tick: int          # first tick at which no robot was undecided, -1 if never
    sum_t_obs: float
    n_t_obs: int
    sum_t_diss: float
    n_t_diss: int
    ts_tick: np.ndarray            # [T] timeseries ticks
    ts_counts: np.ndarray          # [T, O+1] robots per opinion (last column undecided)
    ts_events: np.ndarray          # [T] events observed so far
    samples: dict | None = None    # robot, area, tick, x, from_arrival: arrays [S]
    robots: dict | None = None     # opinion [N], a, b, events, visits: [N, K], lost_tick [N]
    events_exposed: int = -1       # real events robots were measuring during, summed over robots
    events: dict | None = None     # world events: tick, area, watchers: arrays [E]
    # robots at risk (docs/model.md, "Robots at risk")
    n_lost: int = 0                # robots destroyed by the end
    first_loss_tick: int = -1      # tick of the first loss, -1 if none
    skipped_visits: int = 0        # visits skipped (skip_margin)
    ts_lost: np.ndarray | None = None  # [T] robots lost by each timeseries row (None: zeros)
    trace: dict | None = None      # tick, robot, phase (TRACE_PHASES codes), area, opinion: arrays
    n_changes: int | None = None   # state changes (the engine's unit of work; None: not counted)
    # imperfect feedback (docs/model.md, "Exploration and feedback")
    feedback_lost: int = 0         # measurements lost (feedback_prob)
    feedback_pending: int = 0      # measurements still pending at the end, never applied
    option_visits: np.ndarray | None = None  # [O] visits per option (None: = visits)


def run_id(point: int, rep: int) -> str:
    return f"p{point:05d}r{rep:06d}"


_SHAPES = tuple((name, f.metadata["shape"], f.metadata.get("column") or name) for name, f in PARAMETERS.items())


def param_columns(params: Params) -> dict:
    """Parameter values as flat columns, by each parameter's ``shape`` (params.py): a
    per-area vector is a JSON list plus one ``<column>_<k>`` column per area, a schedule
    is a JSON list of rows."""
    cols = {}
    for name, shape, column in _SHAPES:  # Params.to_dict's values, without its deep copy
        value = getattr(params, name)
        if shape == "per_area":
            cols[name] = json.dumps(list(value))
            for k, x in enumerate(value):
                cols[f"{column}_{k}"] = x
        elif shape in ("schedule", "rows", "paths"):  # as Params.to_dict gives them: lists of lists
            cols[name] = json.dumps([list(row) for row in value])
        elif shape == "list":
            cols[name] = json.dumps(list(value))
        else:
            cols[name] = value
    cols["n_areas"] = params.n_areas
    cols["n_options"] = params.n_options  # the paths under ``paths``, else the areas
    return cols


def last_simulated_tick(params: Params, end_tick: int, reason: str) -> int:
    """The last tick a run simulated: its end tick, or max_ticks - 1 after a timeout."""
    return params.max_ticks - 1 if reason == "timeout" else end_tick


def last_change_tick(params: Params, tick: int) -> int | None:
    """Tick of the last rate change that took effect by ``tick``, None if none did."""
    ticks = [row[0] for row in params.rate_changes if row[0] <= tick]
    return ticks[-1] if ticks else None


def _computed_columns(params: Params, r: RepRecord) -> dict:
    """The runs columns of :data:`outputs.RUN_COLUMNS` without a ``source``."""
    K, O = params.n_areas, params.n_options
    reason = REASONS[r.reason]
    # the answer is the safest option (an area, or a path: the least sum of its segments'
    # rates) under the rates in force at the run's end
    last = last_simulated_tick(params, int(r.end_tick), reason)
    correct = params.correct_option_at(last)
    option_visits = r.visits if r.option_visits is None else r.option_visits
    N = params.n_robots - r.n_lost  # fractions are of the survivors (none: NaN)
    nan = float("nan")
    return {
        "reason": reason, "correct_area": correct, "correct_area_initial": params.correct_option_at(0),
        "last_change_tick": last_change_tick(params, last),
        "accuracy": float(r.counts[correct]) / N if correct >= 0 and N else nan,
        "frac_undecided": float(r.counts[O]) / N if N else nan,
        "frac": [float(r.counts[k]) / N if N else nan for k in range(O)],
        "visits": [int(r.visits[k]) for k in range(K)],
        "samples": [int(r.samples_per_area[k]) for k in range(K)],
        "option_visits": [int(option_visits[k]) for k in range(O)],
        "mean_t_obs": r.sum_t_obs / r.n_t_obs if r.n_t_obs else nan,
        "mean_t_diss": r.sum_t_diss / r.n_t_diss if r.n_t_diss else nan,
    }


def run_column_values(params: Params, recs: list[RepRecord]):
    """(name, dtype, values) of each per-run output column (outputs.RUN_COLUMNS, the
    per-area and per-option ones spread to ``name_k``), in the runs table's order: the one
    source of both table builders, this module's pandas one and sweep/records.py's Arrow
    one. ``values`` is a list, one per repetition; a tick column ("Int64") holds None where
    the tick never came."""
    computed = [_computed_columns(params, r) for r in recs]
    for c in RUN_COLUMNS:
        if not c.source:
            values = [d[c.name] for d in computed]
        elif c.dtype == "Int64":  # a tick, null where it is < 0 (never)
            values = [v if (v := int(getattr(r, c.source))) >= 0 else None for r in recs]
        else:
            values = [int(getattr(r, c.source)) for r in recs]
        if c.per_area or c.per_option:  # per option: the paths under ``paths``, else the areas
            for k in range(params.n_areas if c.per_area else params.n_options):
                yield f"{c.name}_{k}", c.dtype, [v[k] for v in values]
        else:
            yield c.name, c.dtype, values


def _runs_table(params: Params, point: int, seed: int, first_rep: int, recs: list[RepRecord]) -> pd.DataFrame:
    """One row per repetition. Built column by column (a list of each column's values,
    the parameters' repeated): pandas converts each column once, where a list of row
    dicts cost a sweep's small task more than its runs."""
    import pandas as pd

    n = len(recs)
    reps = range(first_rep, first_rep + n)
    cols: dict[str, list] = {"run_id": [run_id(point, rep) for rep in reps], "point": [point] * n,
                             "rep": list(reps), "seed": [seed] * n}
    cols.update({name: [value] * n for name, value in param_columns(params).items()})
    nullable = set()
    for name, dtype, values in run_column_values(params, recs):
        cols[name] = values
        if dtype == "Int64":
            nullable.add(name)
    return pd.DataFrame({name: pd.array(values, dtype="Int64") if name in nullable else values
                         for name, values in cols.items()}, index=pd.RangeIndex(n))


def _stack(point: int, first_rep: int, lengths: list[int], parts: list) -> pd.DataFrame:
    """One DataFrame from per-repetition column arrays (concatenated once, not per rep)."""
    import pandas as pd

    lengths = np.asarray(lengths, dtype=np.int64)
    reps = np.arange(first_rep, first_rep + len(lengths), dtype=np.int64)
    ids = np.array([run_id(point, int(r)) for r in reps], dtype=object)
    cols = {"run_id": np.repeat(ids, lengths), "point": np.full(int(lengths.sum()), point, dtype=np.int64),
            "rep": np.repeat(reps, lengths)}
    for name, dtype, arrays in parts:
        cols[name] = np.concatenate(arrays).astype(dtype, copy=False) if arrays else np.zeros(0, dtype)
    return pd.DataFrame(cols)


def record_parts(params: Params, table: str, recs: list[RepRecord]) -> tuple[list[int], list]:
    """(rows per repetition, [(column, dtype, per-repetition arrays)]) of the record table
    ``table`` (timeseries, samples, events, trace, robots) before run_id, point and rep:
    the one source of this module's pandas tables and sweep/records.py's Arrow ones (each
    then adds what its table has beyond: events' seed, trace's phase names, robots'
    lost_tick)."""
    if table == "timeseries":
        K = params.n_options  # robots per opinion: one column per option
        counts = [np.asarray(r.ts_counts, dtype=np.int64).reshape(len(r.ts_tick), K + 1) for r in recs]
        parts = [("tick", "int64", [r.ts_tick for r in recs]), ("n_undecided", "int64", [c[:, K] for c in counts])]
        parts += [(f"n_{k}", "int64", [c[:, k] for c in counts]) for k in range(K)]
        parts += [("events", "int64", [r.ts_events for r in recs]),
                  ("n_lost", "int64", [r.ts_lost if r.ts_lost is not None else np.zeros(len(r.ts_tick), np.int64)
                                       for r in recs])]
        return [len(r.ts_tick) for r in recs], parts
    if table in ("samples", "events"):
        rows = [getattr(r, table) for r in recs]
        cue = [("cue", "int64")] if rows and "cue" in rows[0] else []  # with cues (cue_rates), after area
        if table == "samples":
            names = [("robot", "int64"), ("area", "int64")] + cue + [("tick", "int64"), ("x", "float64"),
                                                                     ("from_arrival", "bool")]
        else:
            names = [("tick", "int64"), ("area", "int64")] + cue + [("watchers", "int64")]
        return [len(d["tick"]) for d in rows], [(name, dtype, [d[name] for d in rows]) for name, dtype in names]
    if table == "trace":
        names = ("tick", "robot", "phase", "area", "opinion")
        return [len(r.trace["tick"]) for r in recs], [(name, "int64", [r.trace[name] for r in recs]) for name in names]
    if table != "robots":
        raise ValueError(f"unknown record table {table!r}")
    K, N = params.n_areas, params.n_robots
    parts = [("robot", "int64", [np.arange(N)] * len(recs)), ("opinion", "int64", [r.robots["opinion"] for r in recs])]
    C = params.n_cues if params.cues else 1
    for name, dtype in (("a", "float64"), ("b", "float64"), ("events", "int64"), ("visits", "int64")):
        # with cues the belief is per (area, cue): a_<k>_<c>, b_<k>_<c>
        per = C if name in ("a", "b") else 1
        arrs = [np.asarray(r.robots[name]).reshape(N, K * per) for r in recs]
        parts += [(f"{name}_{k}" if per == 1 else f"{name}_{k}_{c}", dtype, [a[:, k * per + c] for a in arrs])
                  for k in range(K) for c in range(per)]
    return [N] * len(recs), parts


def robots_lost_tick(params: Params, recs: list[RepRecord]) -> np.ndarray:
    """The robots table's lost_tick, -1 (null) while the robot lives."""
    N = params.n_robots
    return np.concatenate([np.asarray(r.robots.get("lost_tick", np.full(N, -1)), dtype=np.int64)
                           for r in recs]) if recs else np.zeros(0, np.int64)


def _timeseries_table(params: Params, point: int, first_rep: int, recs: list[RepRecord]) -> pd.DataFrame:
    return _stack(point, first_rep, *record_parts(params, "timeseries", recs))


def _samples_table(params: Params, point: int, first_rep: int, recs: list[RepRecord]) -> pd.DataFrame:
    return _stack(point, first_rep, *record_parts(params, "samples", recs))


def _events_table(params: Params, point: int, seed: int, first_rep: int, recs: list[RepRecord]) -> pd.DataFrame:
    df = _stack(point, first_rep, *record_parts(params, "events", recs))
    df.insert(3, "seed", np.full(len(df), seed, dtype=np.int64))
    return df


def _trace_table(params: Params, point: int, first_rep: int, recs: list[RepRecord]) -> pd.DataFrame:
    import pandas as pd

    df = _stack(point, first_rep, *record_parts(params, "trace", recs))
    df["phase"] = pd.Series(np.asarray(TRACE_PHASES, dtype=object)[df["phase"].to_numpy()], dtype="str",
                            index=df.index)
    return df


def _robots_table(params: Params, point: int, first_rep: int, recs: list[RepRecord]) -> pd.DataFrame:
    import pandas as pd

    df = _stack(point, first_rep, *record_parts(params, "robots", recs))
    lost = robots_lost_tick(params, recs)
    df["lost_tick"] = pd.arrays.IntegerArray(lost, lost < 0)  # null while the robot lives
    return df


@dataclass
class Result:
    """Tables of a batch of runs. ``samples``/``robots`` are None unless requested."""

    params: Params
    runs: pd.DataFrame
    timeseries: pd.DataFrame
    samples: pd.DataFrame | None = None
    robots: pd.DataFrame | None = None
    events: pd.DataFrame | None = None
    trace: pd.DataFrame | None = None
    meta: dict = field(default_factory=dict)

    @classmethod
    def concat(cls, parts: list["Result"]) -> "Result":
        """One Result from blocks of repetitions of the same configuration."""
        import pandas as pd

        def cat(name):
            frames = [getattr(r, name) for r in parts]
            return None if frames[0] is None else pd.concat(frames, ignore_index=True)

        meta = {"wall_s": sum(r.meta.get("wall_s", 0.0) for r in parts)}
        if all("state_changes" in r.meta for r in parts):
            meta["state_changes"] = sum(r.meta["state_changes"] for r in parts)
        return cls(params=parts[0].params, runs=cat("runs"), timeseries=cat("timeseries"),
                   samples=cat("samples"), robots=cat("robots"), events=cat("events"),
                   trace=cat("trace"), meta=parts[0].meta | meta)

    def tables(self) -> dict[str, pd.DataFrame]:
        return {name: getattr(self, name) for name in TABLES if getattr(self, name) is not None}

    def to_parquet(self, out_dir: str | os.PathLike, part: str | None = None) -> Path:
        """Write each table as a file of the Parquet dataset ``out_dir/<table>/``.

        All tables or none: each is written under a temporary name first, and only when
        every one is on disk are they renamed, so a failure (a full disk) leaves nothing
        behind, not even the table directories it created. ``part`` names the files
        (default: a fresh unique name).
        """
        out = Path(out_dir)
        part = part or f"part-{uuid.uuid4().hex[:12]}"
        made = [d for d in (*reversed(out.parents), out, *(out / name for name in self.tables()))
                if not d.exists()]
        staged: list[tuple[Path, Path]] = []
        renamed: list[Path] = []
        try:
            for name, df in self.tables().items():
                final = out / name / f"{part}.parquet"
                staged.append((stage_table(df, final), final))
            for tmp, final in staged:
                os.replace(tmp, final)
                renamed.append(final)
        except BaseException:
            for path in [tmp for tmp, _ in staged] + renamed:
                path.unlink(missing_ok=True)
            for d in reversed(made):
                try:
                    d.rmdir()  # only if empty: what was there before stays
                except OSError:
                    pass
            raise
        return out


def stage_write(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Write a file that will become ``path`` under a temporary dot-name beside it, fsynced,
    and return that name; ``os.replace(tmp, path)`` makes it visible in one step. A crash
    leaves at most a ``.tmp-*.tmp`` file (not ``*.parquet``, so glob readers such as duckdb
    skip it)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".tmp", dir=path.parent)
    except OSError as e:
        raise OutputError(f"cannot write to {path.parent}: {e.strerror or e}") from None
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb") as fh:  # on disk before a rename makes it visible
            os.fsync(fh.fileno())
    except BaseException as e:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise OutputError(f"cannot write {path}: {e.strerror or e}") from None
        raise
    return Path(tmp)


def atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> None:
    """Create ``path`` by ``write(tmp)`` on a temporary name beside it, fsync, then rename:
    a reader never sees a half-written file (:func:`stage_write`)."""
    tmp = stage_write(path, write)
    try:
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


# Key of the footer metadata a sweep task's files carry (sweep/dataset.py verifies it).
METADATA_KEY = b"gammaswarm"


def _write_parquet(df: pd.DataFrame | pa.Table, tmp: str, metadata: dict | None) -> None:
    table = df if isinstance(df, pa.Table) else pa.Table.from_pandas(df, preserve_index=False)
    if metadata is not None:
        table = table.replace_schema_metadata(
            (table.schema.metadata or {}) | {METADATA_KEY: json.dumps(metadata, sort_keys=True).encode()})
    # page checksums: a file damaged after it was written fails to read instead of
    # giving wrong numbers
    pq.write_table(table, tmp, write_page_checksum=True)


def stage_table(df: pd.DataFrame | pa.Table, path: Path, metadata: dict | None = None) -> Path:
    """Write ``df`` (a DataFrame or an Arrow table) as Parquet to a temporary name beside ``path`` (:func:`stage_write`);
    ``metadata`` (a JSON-able dict) goes into the file's footer under ``gammaswarm``."""
    return stage_write(path, lambda tmp: _write_parquet(df, tmp, metadata))


def write_table_atomic(df: pd.DataFrame, path: Path, metadata: dict | None = None) -> None:
    """Write ``df`` to ``path`` as Parquet, atomically (:func:`atomic_write`)."""
    atomic_write(path, lambda tmp: _write_parquet(df, tmp, metadata))


def check_writable(out_dir: str | os.PathLike) -> Path:
    """Raise OutputError unless ``out_dir`` can be created and written, by trying: the
    missing directories and a probe file are created and removed again, so nothing is
    left behind (permission bits alone do not tell, e.g. for root on /sys)."""
    if isinstance(out_dir, str) and not out_dir.strip():
        raise OutputError("the output directory is empty; give a path (use . for this directory)")
    out = Path(out_dir)
    probe = out
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise OutputError(f"cannot write to {out}: {probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write to {out}: {probe} is not writable")
    created = []
    try:
        missing = [d for d in [out, *out.parents] if not d.exists()]
        for d in reversed(missing):
            d.mkdir()
            created.append(d)
        fd, name = tempfile.mkstemp(prefix=".tmp-probe-", dir=out)
        os.close(fd)
        os.unlink(name)
    except OSError as e:
        raise OutputError(f"cannot write to {out}: {e.strerror or e}") from None
    finally:
        for d in reversed(created):
            try:
                d.rmdir()
            except OSError:
                pass
    return out


def build_result(params: Params, recs: list[RepRecord], *, point: int = 0, seed: int = 0,
                 first_rep: int = 0, meta: dict | None = None) -> Result:
    """Assemble the tables of SPEC.md section 3 from per-repetition records."""
    runs = _runs_table(params, point, seed, first_rep, recs)
    ts = _timeseries_table(params, point, first_rep, recs)
    samples = _samples_table(params, point, first_rep, recs) if recs and recs[0].samples is not None else None
    robots = _robots_table(params, point, first_rep, recs) if recs and recs[0].robots is not None else None
    events = _events_table(params, point, seed, first_rep, recs) if recs and recs[0].events is not None else None
    trace = _trace_table(params, point, first_rep, recs) if recs and recs[0].trace is not None else None
    return Result(params=params, runs=runs, timeseries=ts, samples=samples, robots=robots, events=events,
                  trace=trace, meta=meta or {})
