"""The output directory of a sweep: layout, schema, manifest and resume.

Layout of ``OUT``::

    sweep.toml            the spec as run (parses back to the same spec hash)
    manifest.json         spec hash, package version, tasks and runs total/done
    runs/                 one Parquet file per task: task-p<point>-r<first>-r<last>.parquet,
                          or per block of small tasks: tasks-p<point>-r<first>-n<tasks>.parquet
    timeseries/           same file names (and samples/, robots/ when recorded)
    .lock                 held while a sweep writes here

Every file is written under a temporary dot-name and renamed, and the readers named in
``docs/sweeps.md`` skip dot-files, so a crash never leaves a half file that is read. A
worker only stages a task's files (temporary names); the sweep process publishes them by
renaming, the other tables first and ``runs`` last, so a worker that outlives a killed
sweep can never add a task. Each file's footer carries the spec hash, the task and the
table. Small tasks (tables under ``BLOCK_TASK_BYTES``, handed back to the sweep process)
are written together: one file per table for a block of tasks, its footer listing them
(``tasks``), at the latest ``BLOCK_SECONDS`` after the first of them finished, so a
one-repetition task costs no Parquet file and fsync of its own. Resuming keeps a task
(or a block) only when every table it owes is there, readable to the last page (page
checksums) and carries this sweep's hash and its own task keys; anything else, and what
a crash can leave (temporary files, tables of a task whose runs file is missing), is
deleted and run again.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..result import (METADATA_KEY, TABLES, OutputError, atomic_write, check_writable, param_columns,
                      stage_table)
from .spec import FORMAT, SweepSpec

if TYPE_CHECKING:  # loaded by the functions that take or make DataFrames: a sweep's tasks do not
    import pandas as pd

__all__ = ["Task", "SweepDir", "plan_tasks", "iter_tasks", "count_tasks", "conform_table", "conform_arrow",
           "design_columns", "summarize", "summary_rows", "stage_task_files", "publish_task_files",
           "write_task_files", "verify_task_file", "write_block_files", "block_name", "block_tasks", "is_task_file"]

MANIFEST = "manifest.json"
SPEC_FILE = "sweep.toml"
LOCK = ".lock"
_TASK_FILE = re.compile(r"^task-p(\d+)-r(\d+)-r(\d+)\.parquet$")
_BLOCK_FILE = re.compile(r"^tasks-p(\d+)-r(\d+)-n(\d+)\.parquet$")
#: a task whose tables take at most this many bytes is handed back to the sweep process
#: and written in a block with others (threads and this process; worker processes and
#: Dask keep one file per task, or batch what they send back)
BLOCK_TASK_BYTES = 1 << 20
#: a block is written once it holds this many tasks or bytes, or this long after its
#: first task finished
BLOCK_TASKS = 1024
BLOCK_BYTES = 8 << 20
BLOCK_SECONDS = 0.5
_FAMILY = re.compile(r"^(.+)_(\d+)$")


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


Done = dict  # point -> sorted, disjoint [first, end) intervals of repetitions on disk


def _intervals(have) -> list[tuple[int, int]]:
    """Sorted disjoint half-open intervals from a set of repetitions or a list of intervals."""
    if isinstance(have, (set, frozenset)):
        out: list[list[int]] = []
        for rep in sorted(have):
            if out and out[-1][1] == rep:
                out[-1][1] += 1
            else:
                out.append([rep, rep + 1])
        return [tuple(iv) for iv in out]
    return sorted(tuple(iv) for iv in have)


def _gaps(intervals, reps: int):
    """The [first, end) ranges of 0..reps-1 that ``intervals`` do not cover."""
    rep = 0
    for first, end in intervals:
        if first > rep:
            yield rep, min(first, reps)
        rep = max(rep, end)
    if rep < reps:
        yield rep, reps


def iter_tasks(spec: SweepSpec, done: Done | None = None):
    """Tasks covering every repetition not in ``done`` (point -> repetitions on disk, as a
    set or as intervals), in blocks of at most ``spec.block`` consecutive repetitions, in
    point order; lazily, so a sweep of 10^9 repetitions is never held as a list."""
    done = {p: _intervals(v) for p, v in (done or {}).items()}
    for point in range(len(spec.points)):
        for first, end in _gaps(done.get(point, ()), spec.reps):
            for start in range(first, end, spec.block):
                yield Task(point, start, min(spec.block, end - start))


def count_tasks(spec: SweepSpec, done: Done | None = None) -> int:
    """``len(list(iter_tasks(spec, done)))`` without building the tasks."""
    done = {p: _intervals(v) for p, v in (done or {}).items()}
    whole = -(-spec.reps // spec.block)
    n = whole * (len(spec.points) - len(done))
    for point, intervals in done.items():
        n += sum(-(-(end - first) // spec.block) for first, end in _gaps(intervals, spec.reps))
    return n


def plan_tasks(spec: SweepSpec, done: Done | None = None) -> list[Task]:
    """:func:`iter_tasks` as a list (for small sweeps and tests)."""
    return list(iter_tasks(spec, done))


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
    import pandas as pd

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


# --- the same schema, fast --------------------------------------------------------------
#
# conform_table and pyarrow's from_pandas cost ~30 ms a task (per column dtype checks and
# conversions, schema inference), more than the runs of a small task. The Arrow table of
# a task's table is made instead column by column, by a plan that depends only on the
# columns and dtypes it arrives with (the same for every task of a design point, and
# mostly of a sweep). A plan is made from the slow path's own result and kept only when
# it reproduces that result exactly, schema and pandas metadata included.

_PLANS: dict = {}
_MAX_PLANS = 1024


@dataclass(frozen=True)
class _Plan:
    schema: object                        # pa.Schema, with the pandas metadata of the slow path
    fields: tuple                         # (how, name) per column: "col", "extra", "pad", "false"


def _plan_key(df: pd.DataFrame, max_areas: int, extra: dict) -> tuple:
    return (tuple(df.columns), tuple(str(d) for d in df.dtypes), max_areas,
            tuple((k, str(_kind_of(v))) for k, v in extra.items()))


def _apply_plan(plan: _Plan, df: pd.DataFrame, extra: dict):
    import pyarrow as pa

    n = len(df)
    columns = dict(df.items())  # one Series each (df[name] costs several times more)
    arrays = []
    for (how, name), field in zip(plan.fields, plan.schema):
        if how == "col":
            series = columns[name]
            values = series.to_numpy() if isinstance(series.dtype, np.dtype) else series.array
            arrays.append(pa.array(values, type=field.type, from_pandas=True))
        elif how == "extra":
            arrays.append(pa.array([extra[name]] * n, type=field.type, from_pandas=True))
        elif how == "false":  # a padded bool column: conform_table's astype(bool) of None
            arrays.append(pa.array(np.zeros(n, dtype=bool)))
        else:
            arrays.append(pa.nulls(n, field.type))
    return pa.Table.from_arrays(arrays, schema=plan.schema)


def conform_arrow(df: pd.DataFrame, max_areas: int, extra: dict | None = None):
    """``pa.Table.from_pandas(conform_table(df, max_areas, extra), preserve_index=False)``:
    a task's table in the sweep's schema, as the Arrow table that is written, the same
    to the last bit of schema metadata, at a fraction of the cost (see ``_PLANS``)."""
    import pyarrow as pa

    extra = extra or {}
    key = _plan_key(df, max_areas, extra)
    plan = _PLANS.get(key)
    if plan is not None and plan is not False:
        return _apply_plan(plan, df, extra)
    slow = pa.Table.from_pandas(conform_table(df, max_areas, extra), preserve_index=False)
    if plan is None:
        fields = []
        for field in slow.schema:
            if field.name in df.columns:
                fields.append(("col", field.name))
            elif field.name in extra:
                fields.append(("extra", field.name))
            else:
                fields.append(("false" if pa.types.is_boolean(field.type) else "pad", field.name))
        candidate = _Plan(slow.schema, tuple(fields))
        try:
            same = _apply_plan(candidate, df, extra).equals(slow, check_metadata=True)
        except (pa.ArrowException, TypeError, ValueError):
            same = False
        if len(_PLANS) >= _MAX_PLANS:
            _PLANS.clear()
        _PLANS[key] = candidate if same else False
    return slow


def _kind_of(value) -> np.dtype:
    if isinstance(value, bool):
        return np.dtype(bool)
    if isinstance(value, int):
        return np.dtype(np.int64)
    if isinstance(value, float):
        return np.dtype(np.float64)
    return np.dtype(object)


def _typed(series: pd.Series, kind, nullable: bool) -> pd.Series:
    import pandas as pd

    series = series.reset_index(drop=True)
    if pd.api.types.is_bool_dtype(kind):
        return series.astype(bool)
    if pd.api.types.is_integer_dtype(kind):
        extension = nullable or isinstance(kind, pd.api.extensions.ExtensionDtype)
        return series.astype("Int64" if extension else np.int64)
    if pd.api.types.is_float_dtype(kind):
        return series.astype(np.float64)
    return series.astype(pd.StringDtype("pyarrow"))  # one string type in every file, empty or not


# --- the directory -----------------------------------------------------------------

def _file_metadata(spec_hash: str, task: Task, table: str) -> dict:
    return {"spec_hash": spec_hash, "task": task.name, "table": table}


def stage_task_files(out: Path, task: Task, tables: dict, spec_hash: str) -> dict[str, str]:
    """Write one task's tables (DataFrames or Arrow tables in the sweep's schema) to temporary files in their table directories (fsynced, not
    yet visible) and return ``table -> temporary file name``; :func:`publish_task_files`
    makes them the task's files."""
    staged: dict[str, str] = {}
    try:
        for name, df in tables.items():
            tmp = stage_table(df, out / name / f"{task.name}.parquet",
                              _file_metadata(spec_hash, task, name))
            staged[name] = tmp.name
    except BaseException:
        for name, tmp in staged.items():
            (out / name / tmp).unlink(missing_ok=True)
        raise
    return staged


def publish_task_files(out: Path, task: Task, staged: dict[str, str]) -> None:
    """Rename a task's staged files to their names, ``runs`` last: its existence (with
    the others verified) marks the task done."""
    for name in sorted(staged, key=lambda n: n == "runs"):
        os.replace(out / name / staged[name], out / name / f"{task.name}.parquet")


def write_task_files(out: Path, task: Task, tables: dict, spec_hash: str) -> None:
    """Write one task's tables (stage, then publish)."""
    publish_task_files(out, task, stage_task_files(out, task, tables, spec_hash))


def _block_seconds() -> float:
    """BLOCK_SECONDS, or GAMMASWARM_BLOCK_SECONDS when set to a number >= 0 (the tests of
    a killed sweep shorten it)."""
    try:
        value = float(os.environ["GAMMASWARM_BLOCK_SECONDS"])
    except (KeyError, ValueError):
        return BLOCK_SECONDS
    return value if value >= 0 else BLOCK_SECONDS


def block_name(tasks: list[Task]) -> str:
    """The file stem of a block of tasks (sorted): its first task and how many."""
    first = tasks[0]
    return f"tasks-p{first.point:05d}-r{first.first_rep:06d}-n{len(tasks):06d}"


def is_task_file(filename: str) -> bool:
    """A task's or a block's file name."""
    return bool(_TASK_FILE.match(filename) or _BLOCK_FILE.match(filename))


def _block_metadata(spec_hash: str, tasks: list[Task], table: str) -> dict:
    return {"spec_hash": spec_hash, "table": table, "tasks": [[t.point, t.first_rep, t.reps] for t in tasks]}


def write_block_files(out: Path, tasks: list[Task], tables: list[dict], spec_hash: str) -> str:
    """Write the tables of several tasks (sorted, one schema per table) as one file per
    table, each fsynced under a temporary name, then renamed, ``runs`` last; return the
    block's file name."""
    import pyarrow as pa

    name = block_name(tasks)
    staged: dict[str, str] = {}
    try:
        for table in tables[0]:
            joined = pa.concat_tables([t[table] for t in tables])
            tmp = stage_table(joined, out / table / f"{name}.parquet", _block_metadata(spec_hash, tasks, table))
            staged[table] = tmp.name
            del joined
    except BaseException:
        for table, tmp in staged.items():
            (out / table / tmp).unlink(missing_ok=True)
        raise
    for table in sorted(staged, key=lambda n: n == "runs"):
        os.replace(out / table / staged[table], out / table / f"{name}.parquet")
    return f"{name}.parquet"


def block_tasks(path: Path) -> list[Task] | None:
    """The tasks a block's runs file lists in its footer (None: unreadable)."""
    import pyarrow.parquet as pq

    try:
        raw = (pq.read_schema(path).metadata or {}).get(METADATA_KEY)
        tasks = [Task(int(p), int(f), int(r)) for p, f, r in json.loads(raw)["tasks"]]
    except Exception:  # any damage: the block is run again
        return None
    if not tasks or any(t.reps < 1 or t.first_rep < 0 or t.point < 0 for t in tasks) or \
            tasks != sorted(tasks, key=lambda t: (t.point, t.first_rep)) or \
            f"{block_name(tasks)}.parquet" != path.name:
        return None
    return tasks


def verify_task_file(path: Path, spec_hash: str, task: Task | list[Task], table: str) -> str | None:
    """None when ``path`` is a complete, readable ``table`` file of ``task`` (or of the
    block of tasks ``task``, a list) written by the sweep with ``spec_hash``; otherwise
    why not, in a few words."""
    import pyarrow.parquet as pq

    block = isinstance(task, list)
    reps = sum(t.reps for t in task) if block else task.reps

    try:
        with open(path, "rb") as fh:
            pf = pq.ParquetFile(fh, page_checksum_verification=True)
            raw = (pf.schema_arrow.metadata or {}).get(METADATA_KEY)
            if raw is None:
                return "not written by a gammaswarm sweep"
            meta = json.loads(raw)
            if not isinstance(meta, dict) or meta.get("spec_hash") != spec_hash:
                return "from another sweep"
            if block:
                if meta.get("tasks") != _block_metadata(spec_hash, task, table)["tasks"] or \
                        meta.get("table") != table:
                    return "renamed or moved"
            elif meta.get("task") != task.name or meta.get("table") != table:
                return "renamed or moved"
            if table == "runs" and pf.metadata.num_rows != reps:
                return "incomplete"
            for _ in pf.iter_batches(batch_size=65536):  # every page, checksums verified
                pass
    except FileNotFoundError:
        return "missing"
    except (OSError, ValueError, TypeError, KeyError, IndexError):  # ArrowInvalid is a ValueError
        return "unreadable"
    return None


def _atomic_text(path: Path, text: str) -> None:
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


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
        self.block = True           # write small tasks handed back together (BLOCK_*)
        self._pending: list = []    # (task, tables) of finished tasks not yet written
        self._pending_bytes = 0
        self._pending_since = 0.0

    # identity ------------------------------------------------------------------------
    def _read_manifest(self) -> dict | None:
        """The manifest; None when there is none, {} when it is empty or garbled."""
        try:
            manifest = json.loads((self.out / MANIFEST).read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            return {}
        return manifest if isinstance(manifest, dict) and manifest.get("spec_hash") else {}

    def _spec_file_hash(self) -> str | None:
        """The hash of the spec as run (``sweep.toml``), None when missing or invalid."""
        from .spec import load_spec

        if not (self.out / SPEC_FILE).is_file():
            return None
        try:
            return load_spec(self.out / SPEC_FILE).hash
        except Exception:  # any damage: this source of identity is lost
            return None

    def _files_hash(self) -> str | None:
        """The spec hash every task file's footer carries, when they all agree."""
        import pyarrow.parquet as pq

        hashes = set()
        for path in (self.out / "runs").glob("task*.parquet") if (self.out / "runs").is_dir() else ():
            try:
                raw = (pq.read_schema(path).metadata or {}).get(METADATA_KEY)
                hashes.add(json.loads(raw).get("spec_hash") if raw else None)
            except Exception:
                continue
        return hashes.pop() if len(hashes) == 1 else None

    def _ours(self) -> list[Path]:
        return [self.out / n for n in (MANIFEST, SPEC_FILE, *TABLES) if (self.out / n).exists()]

    def _check_identity(self, overwrite: bool) -> bool:
        """True when the directory holds (part of) this very sweep; raise when it holds
        anything else and ``overwrite`` is not set. The identity is the manifest's spec
        hash; when the manifest is lost or garbled, that of ``sweep.toml``, else the one
        the task files carry (the manifest is then rebuilt)."""
        self.notes = []
        if not self.out.exists():
            return False
        entries = [p for p in self.out.iterdir() if not p.name.startswith(".")]
        if not entries:
            return False
        manifest = self._read_manifest()
        if manifest:
            theirs, source = manifest["spec_hash"], None
        else:
            theirs, source = self._spec_file_hash(), "sweep.toml"
            if theirs is None:
                theirs, source = self._files_hash(), "the task files"
        if theirs == self.spec.hash:
            if source is not None:
                state = "missing" if manifest is None else "unreadable"
                self.notes.append(f"{self.out / MANIFEST} was {state}: rebuilt from {source} "
                                  f"and the verified task files")
            elif manifest.get("gammaswarm_version") != _version():
                self.notes.append(f"{self.out} was started with gammaswarm "
                                  f"{manifest.get('gammaswarm_version')}, resuming with {_version()}")
            self._created = (manifest or {}).get("created")
            return True
        if overwrite:
            return False
        if theirs is not None:
            raise OutputError(f"{self.out} holds a different sweep (spec hash {str(theirs)[:12]}, "
                              f"this spec {self.spec.hash[:12]}); use --overwrite to replace it, "
                              f"or another --out")
        raise OutputError(f"{self.out} exists and does not hold this sweep; "
                          f"use --overwrite to replace it, or another --out")

    def open(self, overwrite: bool = False) -> Done:
        """Take the directory (creating it) and return the repetitions done per point (as
        intervals); raise OutputError when it holds something else and ``overwrite`` is
        not set."""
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

    def _clean_and_scan(self) -> Done:
        """Keep the tasks whose every table verifies; delete everything else a task or an
        interruption left; return the repetitions done per point as intervals."""
        import bisect

        n_points, reps = len(self.spec.points), self.spec.reps
        runs_dir = self.out / "runs"
        units: list[tuple[str, list[Task] | None, bool]] = []  # file name, its tasks, a block
        for path in runs_dir.iterdir() if runs_dir.is_dir() else ():
            task = Task.from_file(path.name)
            if task is not None:
                units.append((path.name, [task], False))
            elif _BLOCK_FILE.match(path.name):
                units.append((path.name, block_tasks(path), True))
        units.sort(key=lambda u: ((u[1][0].point, u[1][0].first_rep, u[1][0].reps) if u[1] else (-1, -1, -1), u[0]))
        taken: dict[int, list[tuple[int, int]]] = {}  # point -> sorted [first, end) kept
        finished: set[str] = set()
        rejected: dict[str, int] = {}
        tasks_done = 0
        for name, tasks, block in units:
            reason = None
            if tasks is None:
                reason = "runs file unreadable"
            elif any(t.point >= n_points or t.first_rep + t.reps > reps for t in tasks):
                reason = "outside the design"
            else:
                mine: dict[int, list[tuple[int, int]]] = {}  # sorted, as a block's tasks are
                for t in tasks:
                    iv = (t.first_rep, t.first_rep + t.reps)
                    kept = taken.get(t.point, [])
                    i = bisect.bisect_right(kept, iv)
                    own = mine.get(t.point)
                    if (i > 0 and kept[i - 1][1] > iv[0]) or (i < len(kept) and kept[i][0] < iv[1]) \
                            or (own and own[-1][1] > iv[0]):
                        reason = "overlapping another task"
                        break
                    mine.setdefault(t.point, []).append(iv)
                if reason is None:
                    for table in self.tables:
                        why = verify_task_file(self.out / table / name, self.spec.hash,
                                               tasks if block else tasks[0], table)
                        if why:
                            reason = f"{table} file {why}"
                            break
            if reason:
                for table in TABLES:
                    (self.out / table / name).unlink(missing_ok=True)
                rejected[reason] = rejected.get(reason, 0) + (len(tasks) if tasks else 1)
                continue
            for point, intervals in mine.items():
                merged = taken.setdefault(point, [])
                for iv in intervals:
                    bisect.insort(merged, iv)
            finished.add(name)
            tasks_done += len(tasks)
        done: Done = {}
        for point, intervals in taken.items():
            joined: list[tuple[int, int]] = []
            for first, end in intervals:
                if joined and joined[-1][1] == first:
                    joined[-1] = (joined[-1][0], end)
                else:
                    joined.append((first, end))
            done[point] = joined
        for folder in (self.out, *(self.out / t for t in TABLES)):
            if not folder.is_dir():
                continue
            for path in folder.iterdir():
                leftover = path.name.startswith(".tmp-")
                orphan = (folder.name in TABLES[1:] and is_task_file(path.name)
                          and path.name not in finished)
                if leftover or orphan:
                    path.unlink()
        if rejected:
            n = sum(rejected.values())
            why = ", ".join(f"{count} {reason}" for reason, count in sorted(rejected.items()))
            self.notes.append(f"{n} task{'s' if n > 1 else ''} on disk failed verification and "
                              f"will be run again ({why})")
        self.tasks_done = tasks_done
        self.runs_done = sum(end - first for intervals in done.values() for first, end in intervals)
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

    def task_done(self, task: Task, tables: dict | None = None,
                  staged: dict[str, str] | None = None) -> None:
        """Count a finished task: publish the files a worker ``staged``
        (:func:`stage_task_files`), or write its ``tables``: at once when it is large or
        blocks are off, else with other small tasks in a block (:meth:`flush`). Only this
        process publishes, so a worker of a sweep that died cannot add a task."""
        if staged is not None:
            publish_task_files(self.out, task, staged)
            self._count(task)
        elif tables is not None:
            size = sum(t.nbytes for t in tables.values())
            if not self.block or size > BLOCK_TASK_BYTES:
                write_task_files(self.out, task, tables, self.spec.hash)
                self._count(task)
            else:
                if not self._pending:
                    self._pending_since = time.monotonic()
                self._pending.append((task, tables))
                self._pending_bytes += size
        if self._pending and (len(self._pending) >= BLOCK_TASKS or self._pending_bytes >= BLOCK_BYTES
                              or time.monotonic() - self._pending_since >= _block_seconds()):
            self.flush()
        if time.monotonic() - self._last_manifest > 5.0:
            self.write_manifest()

    def _count(self, task: Task) -> None:
        self.tasks_done += 1
        self.runs_done += task.reps

    def flush(self) -> None:
        """Write the small tasks waiting for a block: one block per set of tasks whose
        tables share their schemas (one task alone: its own file)."""
        pending, self._pending, self._pending_bytes = self._pending, [], 0
        groups: list[tuple[list, list]] = []  # (schemas, [(task, tables)])
        for task, tables in pending:
            schemas = [tables[name].schema for name in self.tables]
            for have, members in groups:  # compared, not hashed (pyarrow 15)
                if all(a.equals(b, check_metadata=True) for a, b in zip(have, schemas)):
                    members.append((task, tables))
                    break
            else:
                groups.append((schemas, [(task, tables)]))
        del pending
        while groups:
            _, members = groups.pop(0)
            members.sort(key=lambda m: (m[0].point, m[0].first_rep))
            if len(members) == 1:
                write_task_files(self.out, members[0][0], members[0][1], self.spec.hash)
            else:
                write_block_files(self.out, [m[0] for m in members], [m[1] for m in members], self.spec.hash)
            for task, _ in members:
                self._count(task)

    def close(self, complete: bool) -> None:
        try:
            if self._pending:
                try:
                    self.flush()
                except Exception:
                    if complete:
                        raise
                    # stopping anyway: what was not written runs again on resume
            if self.out.is_dir():
                self.write_manifest(complete=complete)
        finally:
            self._pending = []
            if self._lock_fd is not None:
                os.close(self._lock_fd)
                self._lock_fd = None


def _numbers(column) -> np.ndarray:
    """An int64 or double Arrow column as float64 NumPy values, NaN where null (read from
    its buffers: ``to_numpy`` loads pandas)."""
    arr = column.combine_chunks() if hasattr(column, "combine_chunks") else column
    n = len(arr)
    if n == 0:
        return np.zeros(0)
    dtype = {"double": np.float64, "int64": np.int64, "int32": np.int32, "int16": np.int16,
             "int8": np.int8}[str(arr.type)]
    values = np.frombuffer(arr.buffers()[1], dtype=dtype, count=arr.offset + n)[arr.offset:].astype(np.float64)
    if arr.null_count:
        bits = np.unpackbits(np.frombuffer(arr.buffers()[0], dtype=np.uint8), bitorder="little")
        values[~bits[arr.offset:arr.offset + n].astype(bool)] = np.nan
    return values


#: the columns of a summary row after ``point`` and the design values
SUMMARY_COLUMNS = ("runs", "accuracy_mean", "end_tick_median", "timeouts", "events_median")


def summary_rows(out: str | os.PathLike, spec: SweepSpec) -> list[dict]:
    """One dict per design point, in point order, from the runs dataset on disk (so a
    resumed sweep is summarised whole): ``point``, its design values, runs, mean accuracy
    (of the runs where it is defined), median end tick, timeouts, median events observed.
    Five columns are read and grouped with Arrow and NumPy: no pandas (whose import
    alone would raise the sweep's peak memory)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..tables import DatasetError, parquet_files

    columns = ["point", "accuracy", "end_tick", "reason", "events_observed"]
    folder = Path(out) / "runs"
    try:
        parts = [pq.ParquetFile(path).read(columns=columns) for path in parquet_files(folder)]
    except (OSError, ValueError) as e:  # pyarrow's ArrowInvalid is a ValueError
        raise DatasetError(f"cannot read {folder}: {str(e).splitlines()[0]}") from None
    if not parts:
        return []
    runs = pa.concat_tables(parts)
    point = _numbers(runs.column("point")).astype(np.int64)
    order = np.argsort(point, kind="stable")
    point = point[order]
    accuracy = _numbers(runs.column("accuracy"))[order]
    end = _numbers(runs.column("end_tick"))[order]
    events = _numbers(runs.column("events_observed"))[order]
    reason = runs.column("reason").combine_chunks().dictionary_encode()
    names = reason.dictionary.to_pylist()
    codes = _numbers(reason.indices).astype(np.int64)
    timeout = (codes == names.index("timeout"))[order] if "timeout" in names else np.zeros(len(point), bool)
    starts = np.flatnonzero(np.r_[True, point[1:] != point[:-1]])
    rows = []
    for i, first in enumerate(starts):
        last = starts[i + 1] if i + 1 < len(starts) else len(point)
        p = int(point[first])
        acc = accuracy[first:last]
        acc = acc[~np.isnan(acc)]
        cols = param_columns(spec.points[p].params)
        rows.append({"point": p} | {k: cols[k] for k in spec.design_keys} | {
            "runs": int(last - first),
            "accuracy_mean": float(acc.mean()) if len(acc) else float("nan"),
            "end_tick_median": float(np.median(end[first:last])),
            "timeouts": int(timeout[first:last].sum()),
            "events_median": float(np.median(events[first:last]))})
    return rows


def summarize(out: str | os.PathLike, spec: SweepSpec) -> pd.DataFrame:
    """:func:`summary_rows` as a DataFrame: one row per design point (a sweep of 10^4
    points is summarised in a blink)."""
    import pandas as pd

    rows = summary_rows(out, spec)
    columns = ["point", *spec.design_keys, *SUMMARY_COLUMNS]
    return pd.DataFrame(rows, columns=columns).astype({"point": np.int64, "runs": np.int64, "timeouts": np.int64})
