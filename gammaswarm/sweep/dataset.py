"""The output directory of a sweep: layout, schema, manifest and resume.

Layout of ``OUT``::

    sweep.toml            the spec as run (parses back to the same spec hash)
    manifest.json         spec hash, package version, tasks and runs total/done
    runs/                 one Parquet file per task: task-p<point>-r<first>-r<last>.parquet
    timeseries/           same file names (and samples/, robots/ when recorded)
    .lock                 held while a sweep writes here

Every file is written under a temporary dot-name and renamed, and the readers named in
``docs/sweeps.md`` skip dot-files, so a crash never leaves a half file that is read. A
task writes its other tables first and its ``runs`` file last: a task is done exactly
when its runs file exists. Resuming deletes what a crash can leave behind (temporary
files, other-table files of a task whose runs file is missing, truncated files) and
plans only the repetitions that no runs file holds.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..result import TABLES, OutputError, atomic_write, check_writable, param_columns, write_table_atomic
from .spec import FORMAT, SweepSpec

__all__ = ["Task", "SweepDir", "plan_tasks", "conform_table", "design_columns", "summarize"]

MANIFEST = "manifest.json"
SPEC_FILE = "sweep.toml"
LOCK = ".lock"
_TASK_FILE = re.compile(r"^task-p(\d+)-r(\d+)-r(\d+)\.parquet$")
_FAMILY = re.compile(r"^(.+)_(\d+)$")
STRING = pd.StringDtype("pyarrow")  # one string type in every file, empty or not


@dataclass(frozen=True)
class Task:
    """Repetitions ``first_rep .. first_rep + reps - 1`` of design point ``point``."""

    point: int
    first_rep: int
    reps: int

    @property
    def name(self) -> str:
        return f"task-p{self.point:05d}-r{self.first_rep:06d}-r{self.first_rep + self.reps - 1:06d}"

    @classmethod
    def from_file(cls, filename: str) -> "Task | None":
        m = _TASK_FILE.match(filename)
        if not m:
            return None
        point, first, last = (int(g) for g in m.groups())
        return cls(point, first, last - first + 1) if last >= first else None


def plan_tasks(spec: SweepSpec, done: dict[int, set[int]] | None = None) -> list[Task]:
    """Tasks covering every repetition not in ``done`` (point -> reps done), in blocks of
    at most ``spec.block`` consecutive repetitions, in point order."""
    done = done or {}
    tasks = []
    for point in range(len(spec.points)):
        have = done.get(point, set())
        rep = 0
        while rep < spec.reps:
            if rep in have:
                rep += 1
                continue
            first = rep
            while rep < spec.reps and rep not in have and rep - first < spec.block:
                rep += 1
            tasks.append(Task(point, first, rep - first))
    return tasks


# --- schema ----------------------------------------------------------------------

def design_columns(spec: SweepSpec, point: int) -> dict:
    """The columns every non-runs row carries: the sweep seed and the values of the
    parameters the design varies (the runs table carries every parameter already)."""
    cols = param_columns(spec.points[point].params)
    return {"seed": spec.seed} | {k: cols[k] for k in spec.design_keys}


def conform_table(df: pd.DataFrame, max_areas: int, extra: dict | None = None) -> pd.DataFrame:
    """Give a task's table the sweep's schema: one dtype per column whatever the task,
    per-area columns (``visits_0``, ``visits_1``, ...) padded with nulls to
    ``max_areas``, and ``extra`` constant columns placed after ``rep``.

    Integers of per-area columns are nullable ``Int64`` (a point with fewer areas has
    nulls there), other integers ``int64``, strings one Arrow-backed string dtype, so
    every file of a table has the same Parquet schema.
    """
    n = len(df)
    families = {m.group(1) for c in df.columns
                if (m := _FAMILY.match(c)) and f"{m.group(1)}_0" in df.columns}
    out: dict[str, pd.Series] = {}
    for col in df.columns:
        m = _FAMILY.match(col)
        if m and m.group(1) in families:
            if m.group(2) != "0":
                continue
            kind = df[col].dtype
            for k in range(max_areas):
                name = f"{m.group(1)}_{k}"
                series = df[name] if name in df.columns else pd.Series([None] * n, index=df.index)
                out[name] = _typed(series, kind, nullable=True)
        else:
            out[col] = _typed(df[col], df[col].dtype, nullable=False)
        if col == "rep" and extra:
            for name, value in extra.items():
                if name not in df.columns:
                    out[name] = _typed(pd.Series([value] * n, index=df.index, dtype=object),
                                       _kind_of(value), nullable=False)
    return pd.DataFrame(out, index=pd.RangeIndex(n))


def _kind_of(value) -> np.dtype:
    if isinstance(value, bool):
        return np.dtype(bool)
    if isinstance(value, int):
        return np.dtype(np.int64)
    if isinstance(value, float):
        return np.dtype(np.float64)
    return np.dtype(object)


def _typed(series: pd.Series, kind, nullable: bool) -> pd.Series:
    series = series.reset_index(drop=True)
    if pd.api.types.is_bool_dtype(kind):
        return series.astype(bool)
    if pd.api.types.is_integer_dtype(kind):
        extension = nullable or isinstance(kind, pd.api.extensions.ExtensionDtype)
        return series.astype("Int64" if extension else np.int64)
    if pd.api.types.is_float_dtype(kind):
        return series.astype(np.float64)
    return series.astype(STRING)


# --- the directory -----------------------------------------------------------------

def write_task_files(out: Path, task: Task, tables: dict[str, pd.DataFrame]) -> None:
    """Write one task's tables, runs last: its existence marks the task done."""
    for name, df in tables.items():
        if name != "runs":
            write_table_atomic(df, out / name / f"{task.name}.parquet")
    write_table_atomic(tables["runs"], out / "runs" / f"{task.name}.parquet")


def _atomic_text(path: Path, text: str) -> None:
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def _is_complete_parquet(path: Path) -> bool:
    """A Parquet file ends with the magic bytes PAR1; a file cut short by a machine crash
    (renamed before its data reached the disk) does not."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            if f.tell() < 12:
                return False
            f.seek(-4, os.SEEK_END)
            return f.read(4) == b"PAR1"
    except OSError:
        return False


def _version() -> str:
    from .. import __version__
    return __version__


class SweepDir:
    """The output directory of one sweep spec. ``open`` checks identity, takes the lock,
    cleans what an interrupted run left and returns the repetitions already done."""

    def __init__(self, out: str | os.PathLike, spec: SweepSpec):
        self.out = Path(out)
        self.spec = spec
        self.tables = ("runs",) + tuple(spec.record)
        self.notes: list[str] = []
        self._lock_fd = None
        self._created = None
        self.tasks_done = 0
        self.runs_done = 0
        self.tasks_total = 0
        self._last_manifest = 0.0

    # identity ------------------------------------------------------------------------
    def _read_manifest(self) -> dict | None:
        try:
            return json.loads((self.out / MANIFEST).read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            return {}

    def _ours(self) -> list[Path]:
        return [self.out / n for n in (MANIFEST, SPEC_FILE, *TABLES) if (self.out / n).exists()]

    def _check_identity(self, overwrite: bool) -> bool:
        """True when the directory holds (part of) this very sweep; raise when it holds
        anything else and ``overwrite`` is not set."""
        self.notes = []
        if not self.out.exists():
            return False
        entries = [p for p in self.out.iterdir() if not p.name.startswith(".")]
        if not entries:
            return False
        manifest = self._read_manifest()
        if manifest and manifest.get("spec_hash") == self.spec.hash:
            if manifest.get("gammaswarm_version") != _version():
                self.notes.append(f"{self.out} was started with gammaswarm "
                                  f"{manifest.get('gammaswarm_version')}, resuming with {_version()}")
            self._created = manifest.get("created")
            return True
        if overwrite:
            return False
        if manifest:
            raise OutputError(f"{self.out} holds a different sweep (spec hash "
                              f"{str(manifest.get('spec_hash'))[:12]}, this spec {self.spec.hash[:12]}); "
                              f"use --overwrite to replace it, or another --out")
        raise OutputError(f"{self.out} exists and does not hold this sweep; "
                          f"use --overwrite to replace it, or another --out")

    def open(self, overwrite: bool = False) -> dict[int, set[int]]:
        """Take the directory (creating it) and return the repetitions done per point;
        raise OutputError when it holds something else and ``overwrite`` is not set."""
        check_writable(self.out)
        self._check_identity(overwrite)
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(f"cannot write to {self.out}: {e.strerror or e}") from None
        self._lock()
        resume = self._check_identity(overwrite)  # again, now that no one else can start
        if not resume:
            for path in self._ours():
                shutil.rmtree(path) if path.is_dir() else path.unlink()
        return self._clean_and_scan()

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock
            return
        fd = os.open(self.out / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise OutputError(f"another sweep is writing to {self.out} (its .lock is held)") from None
        self._lock_fd = fd

    def _clean_and_scan(self) -> dict[int, set[int]]:
        done: dict[int, set[int]] = {}
        n_points, reps = len(self.spec.points), self.spec.reps
        runs_dir = self.out / "runs"
        finished = set()
        for path in sorted(runs_dir.glob("*.parquet")) if runs_dir.is_dir() else []:
            if path.name.startswith("."):
                continue
            task = Task.from_file(path.name)
            if task is None:
                continue
            have = done.setdefault(task.point, set())
            reps_of = set(range(task.first_rep, task.first_rep + task.reps))
            if (task.point >= n_points or task.first_rep + task.reps > reps or have & reps_of
                    or not _is_complete_parquet(path)):
                path.unlink()  # foreign, overlapping or truncated: redo those repetitions
                continue
            have |= reps_of
            finished.add(path.name)
        for folder in (self.out, *(self.out / t for t in TABLES)):
            if not folder.is_dir():
                continue
            for path in folder.iterdir():
                leftover = path.name.startswith(".tmp-")
                orphan = (folder.name in TABLES[1:] and Task.from_file(path.name) is not None
                          and path.name not in finished)
                if leftover or orphan:
                    path.unlink()
        self.tasks_done = len(finished)
        self.runs_done = sum(len(v) for v in done.values())
        return done

    def begin(self, tasks_total: int) -> None:
        """Record the spec before any task runs: the manifest first (it carries the
        identity a restart checks), then the spec as run."""
        self.tasks_total = tasks_total
        self._created = self._created or time.strftime("%Y-%m-%dT%H:%M:%S%z")
        self.write_manifest()
        _atomic_text(self.out / SPEC_FILE, self.spec.to_toml())

    # progress ------------------------------------------------------------------------
    def write_manifest(self, complete: bool = False) -> None:
        spec = self.spec
        manifest = {
            "format": FORMAT,
            "spec_hash": spec.hash,
            "gammaswarm_version": _version(),
            "created": self._created,
            "updated": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "engine": spec.engine,
            "points": len(spec.points),
            "reps": spec.reps,
            "seed": spec.seed,
            "block": spec.block,
            "tables": list(self.tables),
            "design_keys": list(spec.design_keys),
            "tasks_total": self.tasks_total,
            "tasks_done": self.tasks_done,
            "runs_total": spec.n_runs,
            "runs_done": self.runs_done,
            "complete": complete,
        }
        _atomic_text(self.out / MANIFEST, json.dumps(manifest, indent=2) + "\n")
        self._last_manifest = time.monotonic()

    def task_done(self, task: Task, tables: dict[str, pd.DataFrame] | None = None) -> None:
        """Count a finished task, writing its ``tables`` first unless the worker did."""
        if tables is not None:
            write_task_files(self.out, task, tables)
        self.tasks_done += 1
        self.runs_done += task.reps
        if time.monotonic() - self._last_manifest > 5.0:
            self.write_manifest()

    def close(self, complete: bool) -> None:
        try:
            if self.out.is_dir():
                self.write_manifest(complete=complete)
        finally:
            if self._lock_fd is not None:
                os.close(self._lock_fd)
                self._lock_fd = None


def summarize(out: str | os.PathLike, spec: SweepSpec) -> pd.DataFrame:
    """One row per design point, from the runs dataset on disk (so a resumed sweep is
    summarised whole): runs, mean accuracy, median end tick, timeouts, median events."""
    import pyarrow.dataset as ds

    from ..analysis import summarize_runs

    runs = ds.dataset(Path(out) / "runs", format="parquet").to_table(
        columns=["point", "accuracy", "end_tick", "reason", "events_observed",
                 "all_decided_tick"]).to_pandas()
    summary = pd.DataFrame([summarize_runs(g) | {"point": p} for p, g in runs.groupby("point")]
                           ).set_index("point")
    for key in reversed(spec.design_keys):
        summary.insert(0, key, [param_columns(spec.points[p].params)[key] for p in summary.index])
    return summary.reset_index()
