"""Simulating parameter sets on the sweep machinery, with a cache on disk.

An *evaluation* is the ``reps`` repetitions of one design point of one parameter set
with one seed: a sweep task (``gammaswarm.sweep.execute``), run by the same backends as
a sweep (this process, local worker processes, a Dask cluster), which stay up for the
whole calibration. Its runs table is kept in ``DIR/evaluations/runs/<key>.parquet``,
where ``key`` is the SHA-256 of everything that determines its rows (the parameters,
the seed, the point index that seeds the robots, the repetitions, the format): written
under a temporary name and renamed, so an interruption at any moment leaves only whole
files, and a rerun of the same calibration finds every evaluation it already made.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..params import Params
from ..sweep.dataset import Task
from .spec import FORMAT, CalibrationSpec, Target

__all__ = ["Evaluator", "evaluation_key", "statistic", "distance", "EVAL_DIR"]

EVAL_DIR = "evaluations"


@dataclass(frozen=True)
class KeyedTask(Task):
    """A sweep task that carries its evaluation's key back from any backend; its name
    (temporary files, Dask keys) is unique per evaluation."""

    key: str = ""

    @property
    def name(self) -> str:
        return f"eval-{self.key[:32]}"


def evaluation_key(params: Params, seed: int, point: int, reps: int) -> str:
    body = {"format": FORMAT, "engine": "fast", "seed": int(seed), "point": int(point),
            "reps": int(reps), "params": params.to_dict()}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def statistic(target: Target, values: np.ndarray) -> float:
    """The target's statistic of a column's values over the repetitions (missing values
    are left out; NaN when none is left)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not len(v):
        return float("nan")
    s = target.statistic
    if s == "mean":
        return float(v.mean())
    if s == "median":
        return float(np.median(v))
    if s == "quantile":
        return float(np.quantile(v, target.q))
    if s == "fraction_below":
        return float(np.mean(v < target.threshold))
    if s == "std":
        return float(v.std(ddof=1)) if len(v) > 1 else float("nan")
    raise ValueError(s)


def distance(spec: CalibrationSpec, simulated: np.ndarray) -> np.ndarray:
    """Distance of simulated target values [n, n_targets] to the observed ones: the
    Euclidean norm of ``(simulated - value) / sd``; infinite where a statistic is NaN."""
    sim = np.atleast_2d(np.asarray(simulated, dtype=float))
    obs = np.array([t.value for t in spec.targets])
    sd = np.array([t.sd for t in spec.targets])
    d = np.sqrt((((sim - obs) / sd) ** 2).sum(axis=1))
    return np.where(np.isfinite(d), d, np.inf)


class Evaluator:
    """Evaluate batches of parameter sets: ``simulate(sets, seeds)`` returns the targets'
    simulated values [n, n_targets], from the cache where it can, else from the backend
    (started on first need, kept until :meth:`close`)."""

    def __init__(self, spec: CalibrationSpec, out: Path, *, workers: int, scheduler: str | None = None,
                 client=None, progress=None):
        self.spec = spec
        self.root = Path(out) / EVAL_DIR
        self.runs_dir = self.root / "runs"
        self.workers = workers
        self.scheduler = scheduler
        self.client = client
        self.progress = progress
        self.backend = None
        self.columns = sorted({t.column for t in spec.targets})
        self.simulated = 0      # evaluations run (not found in the cache)
        self.cached = 0         # evaluations found in the cache
        self.sim_seconds = 0.0  # wall time inside the backend

    # --- the backend ---------------------------------------------------------------
    def _start(self) -> None:
        from ..memory import worker_share
        from ..sweep.execute import make_backend

        local = self.client is None and (not self.scheduler or self.scheduler == "local")
        share = None
        if local and self.workers > 1:
            spec = self.spec
            corner = {p.name: (p.high if p.kind != "choice" else p.choices[-1]) for p in spec.parameters}
            for params in spec.design(corner):
                share = worker_share(params, spec.reps, self.workers,
                                     what="a design point of the calibration: one repetition")
        self.backend = make_backend(self.workers, self.scheduler, self.client, share)

    def close(self, abort: bool = False) -> None:
        if self.backend is not None:
            self.backend.close(abort=abort)
            self.backend = None

    @property
    def description(self) -> str:
        if self.backend is not None:
            return self.backend.description
        if self.client is not None or self.scheduler:
            return "dask"
        return "this process" if self.workers == 1 else f"{self.workers} threads of this process"

    # --- evaluation ----------------------------------------------------------------
    def simulate(self, sets: list[dict], seeds: list[int], points: list[int] | None = None) -> np.ndarray:
        """Simulated target values [len(sets), n_targets]. ``seeds[i]`` seeds set ``i``;
        ``points`` the robots' stream of each design point (default its index)."""
        from ..sweep.execute import TaskInput

        spec = self.spec
        n_pts = len(spec.where_points)
        points = list(range(n_pts)) if points is None else points
        jobs: dict[str, tuple[Params, int, int]] = {}
        keys = []
        for values, seed in zip(sets, seeds):
            row = []
            for j, params in enumerate(spec.design(values)):
                key = evaluation_key(params, seed, points[j], spec.reps)
                row.append(key)
                jobs.setdefault(key, (params, seed, points[j]))
            keys.append(row)
        tables: dict[str, pd.DataFrame] = {}
        missing = []
        for key in jobs:
            df = self._read(key)
            if df is None:
                missing.append(key)
            else:
                tables[key] = df
                self.cached += 1
                if self.progress:
                    self.progress(1 / n_pts)
        if missing:
            import time

            if self.backend is None:
                self._start()
            target = str(self.root) if self.backend.local_files else None
            inputs = (TaskInput(task=KeyedTask(point=jobs[k][2], first_rep=0, reps=spec.reps, key=k),
                                params=jobs[k][0], seed=jobs[k][1], engine="fast", record=(),
                                max_areas=jobs[k][0].n_areas, extra={}, out=target, spec_hash=k)
                      for k in missing)
            t0 = time.perf_counter()
            for result in self.backend.map_unordered(inputs):
                key = result.task.key
                tables[key] = self._store(key, result)
                self.simulated += 1
                if self.progress:
                    self.progress(1 / n_pts)
            self.sim_seconds += time.perf_counter() - t0
        out = np.full((len(sets), len(spec.targets)), np.nan)
        for i, row in enumerate(keys):
            for k, target in enumerate(spec.targets):
                df = tables[row[target.point]]
                out[i, k] = statistic(target, df[target.column].to_numpy(dtype=float, na_value=np.nan))
        return out

    def _path(self, key: str) -> Path:
        return self.runs_dir / f"{key}.parquet"

    def _read(self, key: str) -> pd.DataFrame | None:
        path = self._path(key)
        if not path.exists():
            return None
        try:
            df = pd.read_parquet(path, columns=self.columns)
        except Exception:  # damaged (a disk fault): run it again
            path.unlink(missing_ok=True)
            return None
        if len(df) != self.spec.reps:
            path.unlink(missing_ok=True)
            return None
        return df

    def _store(self, key: str, result) -> pd.DataFrame:
        from ..result import write_table_atomic

        path = self._path(key)
        if result.staged is not None:
            os.replace(self.runs_dir / result.staged["runs"], path)
        else:
            self.runs_dir.mkdir(parents=True, exist_ok=True)
            write_table_atomic(result.tables["runs"], path, {"evaluation": key})
        return pd.read_parquet(path, columns=self.columns)


def clean_leftovers(out: Path) -> None:
    """Temporary files an interrupted calibration left in its cache."""
    runs = Path(out) / EVAL_DIR / "runs"
    if runs.is_dir():
        for path in runs.iterdir():
            if path.name.startswith(".tmp-"):
                path.unlink(missing_ok=True)

