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
from typing import Callable

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from .params import Params

REASONS = ("consensus", "opinion", "timeout", "extinct")  # engine/recording.py codes
REASON_CODE = {name: i for i, name in enumerate(REASONS)}
TABLES = ("runs", "timeseries", "samples", "robots")


class OutputError(OSError):
    """The output directory cannot be written."""


@dataclass
class RepRecord:
    """What one repetition produced. K = n_areas, N = n_robots."""

    end_tick: int
    reason: int                    # index into REASONS
    counts: np.ndarray             # [K+1] robots per opinion at the end; counts[K] = undecided
    events_observed: int           # summed over robots
    visits: np.ndarray             # [K] visits per area, summed over robots
    samples_per_area: np.ndarray   # [K] samples per area, summed over robots
    all_decided_tick: int          # first tick at which no robot was undecided, -1 if never
    sum_t_obs: float
    n_t_obs: int
    sum_t_diss: float
    n_t_diss: int
    ts_tick: np.ndarray            # [T] timeseries ticks
    ts_counts: np.ndarray          # [T, K+1] robots per opinion (last column undecided)
    ts_events: np.ndarray          # [T] events observed so far
    samples: dict | None = None    # robot, area, tick, x, from_arrival: arrays [S]
    robots: dict | None = None     # opinion [N], a, b, events, visits: [N, K], lost_tick [N]
    # robots at risk (docs/model.md, "Robots at risk")
    n_lost: int = 0                # robots destroyed by the end
    first_loss_tick: int = -1      # tick of the first loss, -1 if none
    skipped_visits: int = 0        # visits skipped (skip_margin)
    ts_lost: np.ndarray | None = None  # [T] robots lost by each timeseries row (None: zeros)


def run_id(point: int, rep: int) -> str:
    return f"p{point:05d}r{rep:06d}"


def param_columns(params: Params) -> dict:
    """Parameter values as flat columns: lists become a JSON string plus one column each."""
    cols = {}
    for name, value in params.to_dict().items():
        if name == "rates":
            cols["rates"] = json.dumps(list(value))
            for k, r in enumerate(value):
                cols[f"rate_{k}"] = r
        else:
            cols[name] = value
    cols["n_areas"] = params.n_areas
    cols["correct_area"] = params.correct_area
    return cols


def _runs_table(params: Params, point: int, seed: int, first_rep: int, recs: list[RepRecord]) -> pd.DataFrame:
    K = params.n_areas
    correct = params.correct_area
    rows = []
    base = param_columns(params)
    for i, r in enumerate(recs):
        rep = first_rep + i
        row = {"run_id": run_id(point, rep), "point": point, "rep": rep, "seed": seed}
        row.update(base)
        row["end_tick"] = int(r.end_tick)
        row["reason"] = REASONS[r.reason]
        N = params.n_robots - r.n_lost  # fractions are of the survivors (none: NaN)
        nan = float("nan")
        row["accuracy"] = float(r.counts[correct]) / N if correct >= 0 and N else nan
        row["frac_undecided"] = float(r.counts[K]) / N if N else nan
        for k in range(K):
            row[f"frac_{k}"] = float(r.counts[k]) / N if N else nan
        row["events_observed"] = int(r.events_observed)
        for k in range(K):
            row[f"visits_{k}"] = int(r.visits[k])
        for k in range(K):
            row[f"samples_{k}"] = int(r.samples_per_area[k])
        row["all_decided_tick"] = int(r.all_decided_tick) if r.all_decided_tick >= 0 else None
        row["mean_t_obs"] = r.sum_t_obs / r.n_t_obs if r.n_t_obs else float("nan")
        row["mean_t_diss"] = r.sum_t_diss / r.n_t_diss if r.n_t_diss else float("nan")
        row["robots_lost"] = int(r.n_lost)
        row["first_loss_tick"] = int(r.first_loss_tick) if r.first_loss_tick >= 0 else None
        row["visits_skipped"] = int(r.skipped_visits)
        rows.append(row)
    df = pd.DataFrame(rows)
    df["all_decided_tick"] = df["all_decided_tick"].astype("Int64")
    df["first_loss_tick"] = df["first_loss_tick"].astype("Int64")
    return df


def _stack(point: int, first_rep: int, lengths: list[int], columns: dict) -> pd.DataFrame:
    """One DataFrame from per-repetition column arrays (concatenated once, not per rep)."""
    lengths = np.asarray(lengths, dtype=np.int64)
    reps = np.arange(first_rep, first_rep + len(lengths), dtype=np.int64)
    ids = np.array([run_id(point, int(r)) for r in reps], dtype=object)
    cols = {"run_id": np.repeat(ids, lengths), "point": np.full(int(lengths.sum()), point, dtype=np.int64),
            "rep": np.repeat(reps, lengths)}
    for name, (parts, dtype) in columns.items():
        cols[name] = np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros(0, dtype)
    return pd.DataFrame(cols)


def _timeseries_table(params: Params, point: int, first_rep: int, recs: list[RepRecord]) -> pd.DataFrame:
    K = params.n_areas
    counts = [np.asarray(r.ts_counts, dtype=np.int64).reshape(len(r.ts_tick), K + 1) for r in recs]
    columns = {"tick": ([r.ts_tick for r in recs], np.int64),
               "n_undecided": ([c[:, K] for c in counts], np.int64)}
    for k in range(K):
        columns[f"n_{k}"] = ([c[:, k] for c in counts], np.int64)
    columns["events"] = ([r.ts_events for r in recs], np.int64)
    columns["n_lost"] = ([r.ts_lost if r.ts_lost is not None else np.zeros(len(r.ts_tick), np.int64)
                          for r in recs], np.int64)
    return _stack(point, first_rep, [len(r.ts_tick) for r in recs], columns)


def _samples_table(point: int, first_rep: int, recs: list[RepRecord]) -> pd.DataFrame:
    columns = {name: ([r.samples[name] for r in recs], dtype) for name, dtype in (
        ("robot", np.int64), ("area", np.int64), ("tick", np.int64), ("x", np.float64),
        ("from_arrival", bool))}
    return _stack(point, first_rep, [len(r.samples["tick"]) for r in recs], columns)


def _robots_table(params: Params, point: int, first_rep: int, recs: list[RepRecord]) -> pd.DataFrame:
    K, N = params.n_areas, params.n_robots
    columns = {"robot": ([np.arange(N)] * len(recs), np.int64),
               "opinion": ([r.robots["opinion"] for r in recs], np.int64)}
    for name, dtype in (("a", np.float64), ("b", np.float64), ("events", np.int64), ("visits", np.int64)):
        arrs = [np.asarray(r.robots[name]).reshape(N, K) for r in recs]
        for k in range(K):
            columns[f"{name}_{k}"] = ([a[:, k] for a in arrs], dtype)
    df = _stack(point, first_rep, [N] * len(recs), columns)
    lost = np.concatenate([np.asarray(r.robots.get("lost_tick", np.full(N, -1)), dtype=np.int64)
                           for r in recs]) if recs else np.zeros(0, np.int64)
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
    meta: dict = field(default_factory=dict)

    @classmethod
    def concat(cls, parts: list["Result"]) -> "Result":
        """One Result from blocks of repetitions of the same configuration."""
        def cat(name):
            frames = [getattr(r, name) for r in parts]
            return None if frames[0] is None else pd.concat(frames, ignore_index=True)

        meta = {"wall_s": sum(r.meta.get("wall_s", 0.0) for r in parts)}
        if all("state_changes" in r.meta for r in parts):
            meta["state_changes"] = sum(r.meta["state_changes"] for r in parts)
        return cls(params=parts[0].params, runs=cat("runs"), timeseries=cat("timeseries"),
                   samples=cat("samples"), robots=cat("robots"), meta=parts[0].meta | meta)

    def tables(self) -> dict[str, pd.DataFrame]:
        return {name: getattr(self, name) for name in TABLES if getattr(self, name) is not None}

    def to_parquet(self, out_dir: str | os.PathLike, part: str | None = None) -> Path:
        """Write each table as a file of the Parquet dataset ``out_dir/<table>/``.

        Files are written under a temporary name and renamed, so a reader never sees a
        half-written file. ``part`` names the file (default: a fresh unique name).
        """
        out = Path(out_dir)
        part = part or f"part-{uuid.uuid4().hex[:12]}"
        for name, df in self.tables().items():
            write_table_atomic(df, out / name / f"{part}.parquet")
        return out


def atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> None:
    """Create ``path`` by ``write(tmp)`` on a temporary name beside it, fsync, then rename:
    a reader never sees a half-written file, and a crash leaves at most a ``.tmp-*`` file
    (not ``*.parquet``, so glob readers such as duckdb skip it)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".tmp", dir=path.parent)
    except OSError as e:
        raise OutputError(f"cannot write to {path.parent}: {e.strerror or e}") from None
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb") as fh:  # on disk before the rename makes it visible
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_table_atomic(df: pd.DataFrame, path: Path) -> None:
    """Write ``df`` to ``path`` as Parquet, atomically (:func:`atomic_write`)."""
    atomic_write(path, lambda tmp: pq.write_table(pa.Table.from_pandas(df, preserve_index=False), tmp))


def check_writable(out_dir: str | os.PathLike) -> Path:
    """Raise OutputError unless ``out_dir`` can be created and written; creates nothing."""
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
    return out


def build_result(params: Params, recs: list[RepRecord], *, point: int = 0, seed: int = 0,
                 first_rep: int = 0, meta: dict | None = None) -> Result:
    """Assemble the tables of SPEC.md section 3 from per-repetition records."""
    runs = _runs_table(params, point, seed, first_rep, recs)
    ts = _timeseries_table(params, point, first_rep, recs)
    samples = _samples_table(point, first_rep, recs) if recs and recs[0].samples is not None else None
    robots = _robots_table(params, point, first_rep, recs) if recs and recs[0].robots is not None else None
    return Result(params=params, runs=runs, timeseries=ts, samples=samples, robots=robots, meta=meta or {})
