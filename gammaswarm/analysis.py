"""Reading and summarising a gammaswarm dataset with pandas.

A *dataset* is a directory written by ``gammaswarm run --out DIR`` or ``gammaswarm sweep
FILE --out DIR``: Parquet datasets ``DIR/runs/`` (always), ``DIR/timeseries/``,
``DIR/samples/``, ``DIR/robots/`` (when recorded), and for a sweep ``DIR/sweep.toml`` and
``DIR/manifest.json``. Columns are documented in ``docs/model.md`` ("What is recorded").

These are the functions ``gammaswarm report`` uses; they are meant for notebooks too
(``docs/analysis.md`` has an example)::

    from gammaswarm import analysis as ga
    ds = ga.open_dataset("results/paper")
    keys = ga.design_keys(ds.runs)             # e.g. ['algorithm', 'env', 'termination']
    ga.summarize(ds.runs)                       # one row per design point
    ts = ds.load("timeseries")
    ga.accuracy_over_time(ds.runs, ts, by=["algorithm"])

Nothing here assumes two areas or that area 0 is the correct one.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

from .params import PARAMETERS, ConfigError
from .tables import TABLES, DatasetError, load_table, parquet_files as _parquet_files

__all__ = [
    "DatasetError", "Dataset", "open_dataset", "load_dataset", "load_table",
    "parameter_columns", "varying_columns", "design_keys", "design_points", "summarize",
    "correct_fraction", "accuracy_over_time", "typical_run", "weibull_fit",
    "interarrival_fits", "WeibullFit", "rate_label", "rates_of", "setting_label", "algorithm_order",
    "paired_difference", "time_to_redecide", "TABLES", "sensitivity", "PairedDifference",
    "paired_runs", "exposure_column", "scenario_labels", "scorecard", "SCORECARD_METRICS",
    "Calibration", "calibration",
]

# functions of `rates` (correct_area is not: with rate_changes it depends on when a run ended)
DERIVED = ("n_areas", "correct_area_initial")
# Parameters listed first are kept when several varying columns say the same thing
# (algorithm=dmmd_high_prior also changes prior_b; env=easy also sets rates).
_PRIORITY = ("algorithm", "env", "termination", "preset")


@dataclass
class Dataset:
    """A dataset directory: its ``runs`` table (loaded), which other tables exist, and
    the sweep's manifest and spec text when it is a sweep.

    ``load(table, ...)`` reads another table (see :func:`load_table`).
    """

    path: Path
    runs: pd.DataFrame
    tables: tuple[str, ...]
    manifest: dict | None = None
    spec_text: str | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def kind(self) -> str:
        """``"sweep"`` (has a manifest) or ``"run"`` (written by ``gammaswarm run``)."""
        return "sweep" if self.manifest is not None else "run"

    @property
    def description(self) -> str | None:
        """The sweep file's ``description``, if any."""
        if not self.spec_text:
            return None
        import tomllib
        try:
            return tomllib.loads(self.spec_text).get("description")
        except tomllib.TOMLDecodeError:
            return None

    @property
    def complete(self) -> bool | None:
        """Whether a sweep finished (None for a ``run`` dataset)."""
        return None if self.manifest is None else bool(self.manifest.get("complete"))

    @property
    def design_keys(self) -> list[str]:
        """The parameters the design points differ in (:func:`design_keys`, using the
        sweep manifest's ``design_keys`` when there is one)."""
        declared = (self.manifest or {}).get("design_keys")
        return design_keys(self.runs, declared if isinstance(declared, list) else None)

    def has(self, table: str) -> bool:
        return table in self.tables

    def load(self, table: str, columns: Sequence[str] | None = None,
             run_ids: Iterable[str] | None = None, filters=None) -> pd.DataFrame:
        if table == "runs" and columns is None and run_ids is None and filters is None:
            return self.runs
        return load_table(self.path, table, columns=columns, run_ids=run_ids, filters=filters)


_RUNS_COLUMNS = ("run_id", "point", "rep", "end_tick", "reason", "accuracy", "algorithm", "env",
                 "rates", "termination")


def _check_files(path: Path) -> None:
    """Refuse a dataset with an empty (0-byte) table file: a damaged copy, not a table."""
    for table in TABLES:
        for f in _parquet_files(path / table):
            try:
                empty = f.stat().st_size == 0
            except OSError:
                continue
            if empty:
                raise DatasetError(f"{f} is empty (0 bytes), not a Parquet file: the dataset is "
                                   f"damaged; remove the file or write the dataset again")


def _foreign_runs(folder: Path, missing: list[str]) -> str:
    """The message for a runs table whose rows lack gammaswarm's columns: which file."""
    import pyarrow.parquet as pq

    for f in _parquet_files(folder):
        try:
            names = set(pq.read_schema(f).names)
        except (OSError, ValueError):
            return f"{f} is not a readable Parquet file; remove it from {folder}"
        lacks = [c for c in _RUNS_COLUMNS if c not in names]
        if lacks:
            return (f"{f} is not a gammaswarm runs file (it has no {', '.join(lacks[:3])} column"
                    f"{'s' if len(lacks) > 1 else ''}); move it out of {folder}")
    return f"{folder} is not a gammaswarm runs table (no {', '.join(missing) or 'run_id values'})"


def _repeated_runs(folder: Path, runs: pd.DataFrame) -> str:
    """The message for a runs table that holds a run twice: the files of another dataset
    (or a copy) side by side."""
    import pyarrow.parquet as pq

    twice = runs.loc[runs["run_id"].duplicated(), "run_id"].iloc[0]
    files = []
    for f in _parquet_files(folder):
        try:
            ids = pq.read_table(f, columns=["run_id"]).column("run_id").to_pylist()
        except (OSError, ValueError, KeyError):
            continue
        if twice in ids:
            files.append(f.name)
    where = f" ({' and '.join(files[:2])})" if len(files) > 1 else ""
    return (f"{folder} holds run {twice} twice{where}: files of another dataset or a copy are mixed "
            f"in; move them out")


def open_dataset(path: str | Path) -> Dataset:
    """Open the dataset directory ``path``: read its runs table (sorted by ``point``,
    ``rep``), list the other tables, read ``manifest.json``/``sweep.toml`` if present.
    Raises :class:`DatasetError` when ``path`` is missing or holds no runs table."""
    path = Path(path)
    if not path.exists():
        raise DatasetError(f"{path} does not exist")
    if not path.is_dir():
        raise DatasetError(f"{path} is not a directory")
    if not _parquet_files(path / "runs"):
        raise DatasetError(f"{path} is not a gammaswarm dataset: no runs/*.parquet "
                           f"(write one with `gammaswarm run --out` or `gammaswarm sweep`)")
    _check_files(path)
    runs = load_table(path, "runs")
    if runs.empty:
        raise DatasetError(f"{path}/runs holds no runs")
    missing = [c for c in _RUNS_COLUMNS if c not in runs.columns]
    if missing or runs[["run_id", "point", "rep"]].isna().any().any():
        raise DatasetError(_foreign_runs(path / "runs", missing))
    if runs["run_id"].duplicated().any():
        raise DatasetError(_repeated_runs(path / "runs", runs))
    runs = runs.sort_values(["point", "rep"], kind="stable").reset_index(drop=True)
    tables = tuple(t for t in TABLES if _parquet_files(path / t))
    manifest = spec_text = None
    notes: list[str] = []
    if (path / "manifest.json").is_file():
        try:
            manifest = json.loads((path / "manifest.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            manifest = {}
            notes.append("manifest.json is unreadable")
    if (path / "sweep.toml").is_file():
        try:
            spec_text = (path / "sweep.toml").read_text(encoding="utf-8")
        except OSError:
            pass
    if manifest:
        total, done = manifest.get("runs_total"), len(runs)
        if not manifest.get("complete") or (total and done < total):
            notes.append(f"the sweep is not complete: {done} of {total} runs are on disk")
    return Dataset(path=path, runs=runs, tables=tables, manifest=manifest, spec_text=spec_text,
                   notes=notes)


def load_dataset(path: str | Path, tables: Sequence[str] | None = None) -> dict[str, pd.DataFrame]:
    """Every table of the dataset at ``path`` (or those named in ``tables``) as a dict
    ``{"runs": DataFrame, "timeseries": DataFrame, ...}``. Tables that were not recorded
    are absent. For large ``samples`` tables prefer :func:`load_table` with ``run_ids``."""
    ds = open_dataset(path)
    wanted = ds.tables if tables is None else [t for t in tables if t in ds.tables]
    return {t: ds.load(t) for t in wanted}


# --- design ----------------------------------------------------------------------------

def parameter_columns(runs: pd.DataFrame) -> list[str]:
    """The columns of ``runs`` that are run parameters (every name of ``docs/model.md``,
    the per-area ``rate_<k>``, and the derived ``n_areas``, ``correct_area``)."""
    names = [c for c in PARAMETERS if c in runs.columns]
    rates = sorted((c for c in runs.columns if c.startswith("rate_") and c[5:].isdigit()),
                   key=lambda c: int(c[5:]))
    return names + rates + [c for c in DERIVED if c in runs.columns]


def varying_columns(runs: pd.DataFrame) -> list[str]:
    """Parameter columns that take more than one value across the runs (nulls count as
    a value: a point with fewer areas has a null ``rate_2``)."""
    return [c for c in parameter_columns(runs) if runs[c].nunique(dropna=False) > 1]


def _n_groups(runs: pd.DataFrame, keys: list[str]) -> int:
    return len(runs[keys].drop_duplicates()) if keys else 1


def design_keys(runs: pd.DataFrame, declared: Sequence[str] | None = None) -> list[str]:
    """The parameters that tell the design points apart.

    ``declared``: the parameters the design says it varies (a sweep's manifest
    ``design_keys``, which :attr:`Dataset.design_keys` passes); those that vary in
    ``runs`` are used, in their order, when they tell apart every combination of the
    varying columns. Otherwise (``gammaswarm run`` output, several datasets put
    together) the smallest set of varying parameters that does: a column that is a function of the others is dropped, preferring to keep
    ``algorithm``, ``env``, ``termination``, ``preset``, then the other parameters in
    the order of ``docs/model.md``, then ``rates``, then ``rate_<k>`` and the derived
    columns: ``prior_b`` goes when it only changes with ``algorithm``
    (``dmmd_high_prior``), ``rates`` when it only changes with ``env``. Empty when every
    run has the same parameters.
    """
    varying = varying_columns(runs)
    n_all = _n_groups(runs, varying)
    if declared:
        keys = [k for k in declared if k in varying]
        if _n_groups(runs, keys) == n_all:
            return keys
    params = [c for c in PARAMETERS if c != "rates"]

    def rank(c: str) -> tuple:
        if c in _PRIORITY:
            return (0, _PRIORITY.index(c))
        if c in params:
            return (1, params.index(c))
        if c == "rates":
            return (2, 0)
        return (3, c)

    keys = sorted(varying, key=rank)
    n = n_all
    for k in reversed(list(keys)):
        rest = [c for c in keys if c != k]
        if _n_groups(runs, rest) == n:
            keys = rest
    return keys


def algorithm_order(values: Iterable[str]) -> list[str]:
    """Algorithms in order of first appearance (the design order of a sweep)."""
    return list(dict.fromkeys(values))


def design_points(runs: pd.DataFrame, keys: Sequence[str] | None = None) -> pd.DataFrame:
    """One row per design point: the ``keys`` (default :func:`design_keys`) in order of
    first appearance, with ``runs`` (count) and ``point`` (the sweep's point index, when
    the keys identify one point)."""
    keys = list(design_keys(runs) if keys is None else keys)
    if not keys:
        return pd.DataFrame({"point": [int(runs["point"].iloc[0])] if runs["point"].nunique() == 1
                             else [pd.NA], "runs": [len(runs)]})
    g = runs.groupby(keys, sort=False, dropna=False)
    out = g.size().rename("runs").reset_index()
    points = g["point"].agg(lambda s: int(s.iloc[0]) if s.nunique() == 1 else pd.NA).reset_index(drop=True)
    out.insert(0, "point", points.astype("Int64"))
    return out


# --- summaries -------------------------------------------------------------------------

SUMMARY_COLUMNS = ("runs", "accuracy_mean", "fully_correct", "end_tick_q25", "end_tick_median",
                   "end_tick_q75", "end_tick_mean", "timeouts", "events_q25", "events_median",
                   "events_q75", "all_decided_runs", "all_decided_median")


def summarize_runs(group: pd.DataFrame) -> dict:
    """The SUMMARY_COLUMNS of one set of runs (see :func:`summarize`)."""
    acc = group["accuracy"].astype(float)
    end = group["end_tick"].astype(float)
    ev = group["events_observed"].astype(float)
    decided = group["all_decided_tick"].astype("Float64").dropna().astype(float) \
        if "all_decided_tick" in group else pd.Series(dtype=float)
    defined = acc.dropna()
    return {
        "runs": len(group),
        "accuracy_mean": float(defined.mean()) if len(defined) else math.nan,
        "fully_correct": float((defined == 1.0).mean()) if len(defined) else math.nan,
        "end_tick_q25": float(end.quantile(0.25)),
        "end_tick_median": float(end.median()),
        "end_tick_q75": float(end.quantile(0.75)),
        "end_tick_mean": float(end.mean()),
        "timeouts": int((group["reason"] == "timeout").sum()),
        "events_q25": float(ev.quantile(0.25)),
        "events_median": float(ev.median()),
        "events_q75": float(ev.quantile(0.75)),
        "all_decided_runs": int(len(decided)),
        "all_decided_median": float(decided.median()) if len(decided) else math.nan,
    }


def summarize(runs: pd.DataFrame, by: Sequence[str] | None = None) -> pd.DataFrame:
    """One row per design point (the groups of ``by``, default :func:`design_keys`), in
    order of first appearance, with:

    - ``point``: the sweep's point index when the group is one point, else null;
    - ``runs``; ``accuracy_mean`` (mean over runs of the fraction of robots holding the
      correct area at the end; runs without a correct area are left out);
    - ``fully_correct``: share of runs whose accuracy is 1;
    - ``end_tick_q25``, ``end_tick_median``, ``end_tick_q75``, ``end_tick_mean`` (ticks);
    - ``timeouts``: runs stopped at ``max_ticks``;
    - ``events_q25``, ``events_median``, ``events_q75``: events observed per run (summed
      over robots);
    - ``all_decided_runs``: runs in which every robot was decided at some tick, and
      ``all_decided_median``, the median of that first tick over those runs.

    Quantiles are pandas' default (linear interpolation).
    """
    keys = list(design_keys(runs) if by is None else by)
    if not keys:
        row = {"point": int(runs["point"].iloc[0]) if runs["point"].nunique() == 1 else pd.NA}
        row.update(summarize_runs(runs))
        out = pd.DataFrame([row])
    else:
        rows = []
        for values, group in runs.groupby(keys, sort=False, dropna=False):
            values = values if isinstance(values, tuple) else (values,)
            row = dict(zip(keys, values))
            row["point"] = int(group["point"].iloc[0]) if group["point"].nunique() == 1 else pd.NA
            row.update(summarize_runs(group))
            rows.append(row)
        out = pd.DataFrame(rows)[["point", *keys, *SUMMARY_COLUMNS]]
    out["point"] = out["point"].astype("Int64")
    return out


# --- accuracy over time ------------------------------------------------------------------

def correct_fraction(runs: pd.DataFrame, timeseries: pd.DataFrame,
                     keys: Sequence[str] = ()) -> pd.DataFrame:
    """Per timeseries row, the fraction of robots holding the correct area,
    ``frac_correct = n_<correct_area> / n_robots`` (NaN when the run has no correct
    area), with ``run_id``, ``tick``, ``end_tick``, ``on_grid`` (tick is a multiple of
    ``record_every``), ``final`` (the row at ``end_tick``, the run's final state) and the
    ``keys`` columns taken from ``runs``; and, when ``timeseries`` has ``n_undecided``,
    ``frac_decided = 1 - n_undecided / n_robots``.

    A run's timeseries stops at its ``end_tick``: there are no rows after a run ended.
    """
    meta_cols = ["run_id", "correct_area", "n_robots", "end_tick", "record_every"]
    extra = [k for k in keys if k not in meta_cols]
    meta = runs[meta_cols + extra]
    n_cols = sorted((c for c in timeseries.columns if c.startswith("n_") and c[2:].isdigit()),
                    key=lambda c: int(c[2:]))
    und = ["n_undecided"] if "n_undecided" in timeseries.columns else []
    ts = timeseries[["run_id", "tick", *n_cols, *und]].merge(meta, on="run_id", how="inner")
    counts = np.column_stack([ts[c].astype("Float64").fillna(0).to_numpy(dtype=float)
                              for c in n_cols]) if n_cols else np.zeros((len(ts), 0))
    correct = ts["correct_area"].to_numpy(dtype=np.int64)
    ok = (correct >= 0) & (correct < counts.shape[1])
    picked = np.full(len(ts), np.nan)
    rows = np.nonzero(ok)[0]
    picked[rows] = counts[rows, correct[rows]]
    out = ts[["run_id", "tick", *extra]].copy()
    out["frac_correct"] = picked / ts["n_robots"].to_numpy(dtype=float)
    if "n_undecided" in ts.columns:
        out["frac_decided"] = 1.0 - (ts["n_undecided"].to_numpy(dtype=float)
                                     / ts["n_robots"].to_numpy(dtype=float))
    out["end_tick"] = ts["end_tick"].to_numpy()
    out["on_grid"] = (ts["tick"] % ts["record_every"]).to_numpy() == 0
    out["final"] = (ts["tick"] == ts["end_tick"]).to_numpy()
    return out.sort_values(["run_id", "tick"], kind="stable").reset_index(drop=True)


def accuracy_over_time(runs: pd.DataFrame, timeseries: pd.DataFrame,
                       by: Sequence[str] = ("algorithm",)) -> pd.DataFrame:
    """Fraction of robots with the correct opinion over time, across runs, per group
    of ``by`` (default per algorithm; filter ``runs`` first, e.g. to consensus
    termination in the easy environment, as the paper's Fig. 3c).

    At each recorded tick ``t`` (the multiples of ``record_every``) the statistics are
    over the runs still running, those with ``end_tick >= t``: a run is dropped after it
    ends, as in the paper ("converged runs are excluded after their termination").
    Columns: the ``by`` keys, ``tick``, ``running`` (runs included), ``total`` (runs in
    the group), ``mean``, ``q25``, ``median``, ``q75``, ``min``, ``max`` of the fraction;
    when ``timeseries`` has ``n_undecided``, also ``decided_mean``, ``decided_q25``,
    ``decided_q75`` of the fraction of robots decided (any opinion), over the same runs,
    and ``all_decided``: the share of the group's runs in which every robot had been
    decided at some tick up to ``tick`` (from ``runs.all_decided_tick``; runs that ended
    stay counted). Runs without a correct area are left out.
    """
    by = list(by)
    frac = correct_fraction(runs, timeseries, keys=by)
    frac = frac[frac["on_grid"] & frac["frac_correct"].notna()]
    sel = runs[runs["correct_area"] >= 0]
    totals = (sel.groupby(by, sort=False, dropna=False).size().rename("total").reset_index()
              if by else pd.DataFrame({"total": [len(sel)]}))
    keys = [*by, "tick"]
    g = frac.groupby(keys, sort=True, dropna=False)["frac_correct"]
    out = pd.DataFrame({
        "running": g.size(), "mean": g.mean(), "q25": g.quantile(0.25), "median": g.median(),
        "q75": g.quantile(0.75), "min": g.min(), "max": g.max(),
    }).reset_index()
    out = out.merge(totals, on=by, how="left") if by else out.assign(total=len(sel))
    cols = [*keys, "running", "total", "mean", "q25", "median", "q75", "min", "max"]
    if "frac_decided" in frac.columns:
        d = frac.groupby(keys, sort=True, dropna=False)["frac_decided"]
        dec = pd.DataFrame({"decided_mean": d.mean(), "decided_q25": d.quantile(0.25),
                            "decided_q75": d.quantile(0.75)}).reset_index()
        out = out.merge(dec, on=keys, how="left")
        first = sel[[*by, "all_decided_tick"]] if by else sel[["all_decided_tick"]]
        ticks = out["tick"].to_numpy()
        share = np.zeros(len(out))
        groups = first.groupby(by, sort=False, dropna=False) if by else [((), first)]
        for key, g in groups:
            key = key if isinstance(key, tuple) else (key,)
            mask = np.ones(len(out), bool)
            for k, v in zip(by, key):
                mask &= (out[k] == v).to_numpy()
            t_all = np.sort(g["all_decided_tick"].astype("Float64").dropna().to_numpy(dtype=float))
            share[mask] = np.searchsorted(t_all, ticks[mask], side="right") / len(g)
        out["all_decided"] = share
        cols += ["decided_mean", "decided_q25", "decided_q75", "all_decided"]
    return out[cols]


def opinion_drops(runs: pd.DataFrame, timeseries: pd.DataFrame,
                  by: Sequence[str] = ("algorithm",)) -> pd.DataFrame:
    """Where the dips of Fig. 3c come from, per group of ``by``, from the timeseries rows
    (consecutive rows of a run, ``record_every`` apart; the last row, at ``end_tick``,
    is included).

    Between two rows, ``lost = max(0, -(change in n_<correct>))`` robots left the correct
    opinion (at least; moves in both directions within one interval cancel), and
    ``min(lost, max(0, change in n_undecided))`` of them can be accounted for by robots
    becoming undecided (a DMMD robot becomes undecided only at a belief change: the end
    of a visit with a sample, or a sharing update). Columns: the ``by`` keys, ``runs``,
    ``lost_per_run`` (mean over runs of the summed ``lost``), ``lost_per_million_ticks``
    (all ``lost`` over all ticks simulated, times 10^6), ``to_undecided`` (the
    share of ``lost`` matched by robots becoming undecided), ``undecided_rises_per_run``
    (mean over runs of the summed rises of ``n_undecided``). Runs without a correct area
    are left out."""
    by = list(by)
    sel = runs[runs["correct_area"] >= 0]
    n_cols = {int(c[2:]): c for c in timeseries.columns if c.startswith("n_") and c[2:].isdigit()}
    ts = timeseries[["run_id", "tick", "n_undecided", *n_cols.values()]].merge(
        sel[["run_id", "correct_area", "end_tick", *by]], on="run_id", how="inner")
    ts = ts.sort_values(["run_id", "tick"], kind="stable")
    correct = np.full(len(ts), np.nan)
    for k, c in n_cols.items():
        m = (ts["correct_area"] == k).to_numpy()
        correct[m] = ts.loc[m, c].astype(float).to_numpy()
    ts = ts.assign(_c=correct, _u=ts["n_undecided"].astype(float))
    d = ts.groupby("run_id", sort=False)[["_c", "_u"]].diff()
    lost = (-d["_c"]).clip(lower=0).fillna(0)
    rise = d["_u"].clip(lower=0).fillna(0)
    ts = ts.assign(_lost=lost, _match=np.minimum(lost, rise), _rise=rise)
    per_run = ts.groupby(["run_id", *by], sort=False, dropna=False).agg(
        _lost=("_lost", "sum"), _match=("_match", "sum"), _rise=("_rise", "sum"),
        _ticks=("end_tick", "first")).reset_index()
    keys = by if by else (lambda _i: 0)
    g = per_run.groupby(keys, sort=False, dropna=False)
    out = pd.DataFrame({"runs": g.size(), "lost_per_run": g["_lost"].mean(),
                        "lost_per_million_ticks": g["_lost"].sum() / g["_ticks"].sum() * 1e6,
                        "to_undecided": g["_match"].sum() / g["_lost"].sum().replace(0, np.nan),
                        "undecided_rises_per_run": g["_rise"].mean()})
    return out.reset_index(drop=not by)


def time_to_redecide(runs: pd.DataFrame, timeseries: pd.DataFrame, threshold: float = 0.9,
                     sustained: bool = True) -> pd.DataFrame:
    """After a world change, how long until the swarm holds the new answer.

    Per run with a ``last_change_tick`` c (the last rate change in force by its end):
    ``redecide_tick``, the first recorded tick t >= c at which at least ``threshold`` of the
    robots hold the run's ``correct_area`` (the answer under the rates in force at the end)
    and, when ``sustained``, keep holding it at every later recorded tick to the end; and
    ``time_to_redecide = redecide_tick - c`` (NaN when it never happens). Resolution is the
    timeseries' ``record_every``. Columns: ``run_id``, ``last_change_tick``,
    ``redecide_tick``, ``time_to_redecide``, ``redecided`` (bool).
    """
    if "last_change_tick" not in runs.columns:
        raise DatasetError("runs have no last_change_tick column (no rate_changes)")
    changed = runs[runs["last_change_tick"].notna()]
    frac = correct_fraction(changed, timeseries)
    frac = frac.merge(changed[["run_id", "last_change_tick"]], on="run_id")
    frac = frac[frac["tick"] >= frac["last_change_tick"].astype(float)]
    rows = []
    for run_id, d in frac.groupby("run_id", sort=False):
        ok = (d["frac_correct"] >= threshold).to_numpy()
        if sustained:  # ok from here to the end: a reversed running "all"
            ok = np.logical_and.accumulate(ok[::-1])[::-1]
        hit = np.flatnonzero(ok)
        rows.append((run_id, int(d["tick"].to_numpy()[hit[0]]) if hit.size else None))
    got = dict(rows)
    out = changed[["run_id", "last_change_tick"]].copy()
    out["redecide_tick"] = pd.array([got.get(r) for r in out["run_id"]], dtype="Int64")
    out["time_to_redecide"] = (out["redecide_tick"] - out["last_change_tick"].astype("Int64")).astype("Float64")
    out["redecided"] = out["redecide_tick"].notna().to_numpy()
    return out.reset_index(drop=True)


def paired_difference(runs: pd.DataFrame, metric: str, a: dict, b: dict,
                      level: float = 0.95) -> dict:
    """Mean difference of ``metric`` between two design points, pairing runs by ``rep``.

    ``a`` and ``b`` select the two design points (``{"algorithm": "dmmd"}``; every key
    must match). Runs with the same ``rep`` and seed face the same hazard world (the world
    is seeded from (seed, rep) alone), so the difference of a pair removes the world's
    share of the variance. Returns ``n`` (pairs), ``mean_a``, ``mean_b``, ``diff`` (mean of
    a - b), its Student-t interval ``ci_lo``, ``ci_hi`` at ``level``, and for comparison
    the unpaired (Welch) interval ``unpaired_lo``, ``unpaired_hi`` of the same runs;
    ``width_ratio`` = paired width / unpaired width. Pairs with a missing value are
    dropped. (:func:`paired_runs` does the same for two DataFrames.)
    """
    def pick(sel: dict) -> pd.DataFrame:
        mask = np.ones(len(runs), dtype=bool)
        for k, v in sel.items():
            if k not in runs.columns:
                raise DatasetError(f"runs have no column {k!r}")
            mask &= (runs[k] == v).to_numpy()
        d = runs[mask]
        if d.empty:
            raise DatasetError(f"no runs match {sel}")
        if d.duplicated(["seed", "rep"]).any():
            raise DatasetError(f"{sel} selects more than one design point (a seed and rep occur twice); "
                               f"add keys")
        return d.assign(_pair=d["seed"].astype(str) + ":" + d["rep"].astype(str))

    # paired_runs gives (second - first): pass (b, a) for a - b
    p = paired_runs(pick(b), pick(a), metric, on="_pair", level=level)
    if p.n < 2:
        raise DatasetError(f"paired_difference needs at least 2 pairs of runs with the same seed and rep, "
                           f"got {p.n}")
    half, half_u = p.hi - p.diff, p.unpaired_hi - p.diff
    return {"metric": metric, "n": p.n, "mean_a": p.mean_b, "mean_b": p.mean_a, "diff": p.diff,
            "ci_lo": p.lo, "ci_hi": p.hi, "unpaired_lo": p.unpaired_lo, "unpaired_hi": p.unpaired_hi,
            "width_ratio": float(half / half_u) if half_u > 0 else math.nan}


# --- samples ---------------------------------------------------------------------------

def typical_run(runs: pd.DataFrame) -> str:
    """The ``run_id`` of a typical run of ``runs`` (filter them first): the run with the
    median ``end_tick`` (the lower middle one for an even count; ties by ``rep``)."""
    if runs.empty:
        raise DatasetError("no runs to choose a typical run from")
    order = runs.sort_values(["end_tick", "point", "rep"], kind="stable")
    return str(order["run_id"].iloc[(len(order) - 1) // 2])


@dataclass(frozen=True)
class WeibullFit:
    """Maximum-likelihood Weibull fit (location fixed at 0) of the positive samples.

    ``n`` samples in all, ``n_zero`` of them 0 (events in the same tick as the previous
    event or as the arrival), left out of the fit since a Weibull with shape < 1 has
    infinite density at 0 and the likelihood of an exact 0 is degenerate. ``shape`` and
    ``scale`` (ticks) are NaN when fewer than two distinct positive samples exist.
    """

    n: int
    n_zero: int
    shape: float
    scale: float
    mean: float  # mean of all samples, zeros included (ticks)

    @property
    def n_fit(self) -> int:
        return self.n - self.n_zero

    def pdf(self, x: np.ndarray) -> np.ndarray:
        from scipy.stats import weibull_min
        return weibull_min.pdf(x, self.shape, loc=0, scale=self.scale)


def weibull_fit(x: Sequence[float] | np.ndarray) -> WeibullFit:
    """Fit ``scipy.stats.weibull_min`` with ``floc=0`` to the samples ``x > 0`` (see
    :class:`WeibullFit`). A Weibull of shape 1 is the exponential distribution of true
    interarrival times; shape < 1 means an excess of short samples."""
    from scipy.stats import weibull_min

    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    pos = x[x > 0]
    shape = scale = math.nan
    if len(pos) >= 2 and np.ptp(pos) > 0:
        shape, _, scale = weibull_min.fit(pos, floc=0)
    return WeibullFit(n=int(len(x)), n_zero=int((x == 0).sum()), shape=float(shape),
                      scale=float(scale), mean=float(x.mean()) if len(x) else math.nan)


def interarrival_fits(samples: pd.DataFrame, runs: pd.DataFrame,
                      by: Sequence[str] = ("run_id",)) -> pd.DataFrame:
    """Per group of ``by`` (default per run) and area: sample count, zeros, share
    measured from arrival, sample mean, the true mean interarrival time ``1/rate_<k>``,
    their ratio (``bias`` < 1: samples biased short) and the Weibull fit of
    :func:`weibull_fit`. ``samples`` rows are joined to ``runs`` on ``run_id`` for the
    rates (and for ``by`` keys that only ``runs`` has)."""
    by = list(by)
    rate_cols = [c for c in runs.columns if c.startswith("rate_") and c[5:].isdigit()]
    need = ["run_id", *rate_cols, *(k for k in by if k not in samples.columns and k != "run_id")]
    s = samples.merge(runs[list(dict.fromkeys(need))], on="run_id", how="left")
    rows = []
    for values, g in s.groupby([*by, "area"], sort=True, dropna=False):
        values = values if isinstance(values, tuple) else (values,)
        area = int(values[-1])
        rate = g[f"rate_{area}"].astype(float).iloc[0] if f"rate_{area}" in g else math.nan
        fit = weibull_fit(g["x"].to_numpy())
        true_mean = 1.0 / rate if rate and rate > 0 else math.nan
        row = dict(zip([*by, "area"], values))
        row.update({
            "area": area, "rate": rate, "true_mean": true_mean, "n": fit.n, "n_zero": fit.n_zero,
            "from_arrival": float(g["from_arrival"].mean()) if "from_arrival" in g else math.nan,
            "sample_mean": fit.mean, "bias": fit.mean / true_mean if true_mean else math.nan,
            "weibull_shape": fit.shape, "weibull_scale": fit.scale,
        })
        rows.append(row)
    return pd.DataFrame(rows)


# --- labels ----------------------------------------------------------------------------

def rate_label(rate: float) -> str:
    """``1/20000`` for a rate whose inverse is a whole number, else ``%.3g``."""
    if rate is None or not np.isfinite(rate) or rate <= 0:
        return "n/a"
    inv = 1.0 / rate
    if abs(inv - round(inv)) < 1e-6 * inv:
        return f"1/{round(inv)}"
    return f"{rate:.3g}"


def rates_of(row: pd.Series | dict) -> list[float]:
    """The rates of a runs row (from its ``rates`` JSON column)."""
    value = row["rates"]
    if isinstance(value, str):
        return [float(r) for r in json.loads(value)]
    return [float(r) for r in value]


def setting_label(env: str, rates: Sequence[float] | str) -> str:
    """``easy (rates 1/20000, 1/10000 per tick)``; a custom environment shows its rates."""
    if isinstance(rates, str):
        rates = json.loads(rates)
    text = ", ".join(rate_label(r) for r in rates)
    return f"{env} (rates {text} per tick)" if env != "custom" else f"rates {text} per tick"


# --- sensitivity studies -----------------------------------------------------------------

def sensitivity(path: str | Path, *, outputs: Sequence[str] | None = None, bootstrap: int | None = None,
                conf_level: float | None = None):
    """The analysis of a study written by ``gammaswarm sensitivity FILE --out path``: a
    :class:`gammaswarm.sensitivity.SensitivityResult` with ``indices`` (Sobol' S1/ST with
    bootstrap intervals, or Morris mu*/sigma, per setting, output and parameter),
    ``noise`` (the share of the variance of the point means that is noise between
    repetitions), ``point_means`` and ``figures()``. ``outputs``, ``bootstrap`` and
    ``conf_level`` override the study file's (docs/sensitivity.md)."""
    from .sensitivity.analyze import analyze

    return analyze(path, outputs=outputs, bootstrap=bootstrap, conf_level=conf_level)


@dataclass
class Calibration:
    """A calibration written by ``gammaswarm calibrate FILE --out DIR`` (docs/calibration.md):
    ``samples`` (abc: the weighted posterior population; optimize: every trial, weight 1
    at the best), ``history`` (every evaluated parameter set, its generation or round,
    distance and simulated target values), ``summary`` (summary.json as a dict),
    ``spec_text`` (the calibration file as run) and ``path``."""

    path: Path
    samples: pd.DataFrame
    history: pd.DataFrame
    summary: dict
    spec_text: str

    @property
    def parameters(self) -> list[str]:
        return list(self.summary["parameters"])

    @property
    def best(self) -> dict:
        """The evaluated parameter set closest to the targets."""
        return dict(self.summary["best"]["values"])

    def targets(self) -> pd.DataFrame:
        """One row per target: observed, sd, simulated at the best point and across the
        posterior (median, q05, q95)."""
        return pd.DataFrame(self.summary["targets"]).set_index("name")

    def posterior_mean(self) -> pd.Series:
        """Weighted means of the numeric parameters over ``samples``."""
        w = self.samples["weight"].to_numpy(dtype=float)
        out = {}
        for name in self.parameters:
            col = self.samples[name]
            if pd.api.types.is_numeric_dtype(col.dtype) and not pd.api.types.is_bool_dtype(col.dtype):
                out[name] = float(np.sum(w * col.to_numpy(dtype=float)) / w.sum())
        return pd.Series(out)


def calibration(path: str | Path) -> Calibration:
    """Read a calibration's outputs back (``DIR/samples.parquet``, ``history.parquet``,
    ``summary.json``, ``calibration.toml``); a directory without them is a DatasetError."""
    path = Path(path)
    try:
        summary = json.loads((path / "summary.json").read_text(encoding="utf-8"))
        samples = pd.read_parquet(path / "samples.parquet")
        history = pd.read_parquet(path / "history.parquet")
        spec_text = (path / "calibration.toml").read_text(encoding="utf-8")
    except FileNotFoundError as e:
        raise DatasetError(f"{path} holds no finished calibration ({Path(e.filename).name} is missing)") from None
    except (OSError, ValueError) as e:
        raise DatasetError(f"cannot read the calibration in {path}: {str(e).splitlines()[0]}") from None
    return Calibration(path=path, samples=samples, history=history, summary=summary, spec_text=spec_text)


# --- paired comparisons ------------------------------------------------------------------

@dataclass(frozen=True)
class PairedDifference:
    """Mean difference ``b - a`` of a metric between two design points, over the
    repetitions both have (paired by ``rep``: with common random numbers, the same world).

    ``lo``, ``hi``: the t interval at ``level`` of the mean of the n paired differences,
    ``diff ± t(n-1) sd/sqrt(n)``; ``se``: sd/sqrt(n). ``unpaired_lo``, ``unpaired_hi``:
    Welch's interval for the same two sets of values taken as independent samples, to
    show what pairing gains. NaN when n < 2 (a zero spread gives a zero-width interval).
    """

    metric: str
    n: int
    mean_a: float
    mean_b: float
    diff: float
    se: float
    lo: float
    hi: float
    level: float
    unpaired_lo: float
    unpaired_hi: float

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def paired_runs(a: pd.DataFrame, b: pd.DataFrame, metric: str, *, on: str = "rep",
                level: float = 0.95) -> PairedDifference:
    """Pair the runs of ``a`` and ``b`` (two design points, e.g. the runs of two
    algorithms in the same environment) by ``on`` and return the mean difference
    ``b - a`` of ``metric`` with a t-based confidence interval (:class:`PairedDifference`).

    Runs whose ``on`` value is in one side only, or whose metric is missing (NaN) on
    either side, are left out. Each side must hold each ``on`` value at most once.
    """
    from scipy import stats

    for side, name in ((a, "first"), (b, "second")):
        for col in (on, metric):
            if col not in side.columns:
                raise DatasetError(f"paired_runs: the {name} set of runs has no column {col!r}")
        if side[on].duplicated().any():
            raise DatasetError(f"paired_runs: the {name} set of runs repeats {on} values; "
                               f"select one design point per side")
    if not 0 < level < 1:
        raise ConfigError(f"level must be in (0, 1), got {level}")
    m = a[[on, metric]].merge(b[[on, metric]], on=on, suffixes=("_a", "_b"))
    x = m[f"{metric}_a"].astype("Float64").astype(float).to_numpy()
    y = m[f"{metric}_b"].astype("Float64").astype(float).to_numpy()
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = int(len(x))
    nan = math.nan
    if n == 0:
        return PairedDifference(metric, 0, nan, nan, nan, nan, nan, nan, level, nan, nan)
    d = y - x
    diff = float(d.mean())
    if n < 2:
        return PairedDifference(metric, n, float(x.mean()), float(y.mean()), diff, nan, nan, nan,
                                level, nan, nan)
    q = (1 + level) / 2
    se = float(d.std(ddof=1) / math.sqrt(n))
    half = float(stats.t.ppf(q, n - 1)) * se
    va, vb = x.var(ddof=1) / n, y.var(ddof=1) / n
    se_u = math.sqrt(va + vb)
    if se_u > 0:
        dof = (va + vb) ** 2 / ((va ** 2 if va else 0.0) / (n - 1) + (vb ** 2 if vb else 0.0) / (n - 1))
        half_u = float(stats.t.ppf(q, dof)) * se_u
    else:
        half_u = 0.0
    return PairedDifference(metric, n, float(x.mean()), float(y.mean()), diff, se, diff - half,
                            diff + half, level, diff - half_u, diff + half_u)


def exposure_column(runs: pd.DataFrame) -> str:
    """``events_exposed`` (real events robots were exposed to) when the runs have it, else
    ``events_observed`` (the same thing when every event is perceived)."""
    return "events_exposed" if "events_exposed" in runs.columns else "events_observed"


# --- the scorecard: every algorithm against a reference, scenario by scenario ---------------

#: (column of the scorecard, what it summarises, the runs column it pairs)
SCORECARD_METRICS = (("accuracy", "accuracy (mean)", "accuracy"),
                     ("end_tick", "end tick (median)", "end_tick"),
                     ("exposed", "events exposed (median)", None),     # exposure_column
                     ("robots_lost", "robots lost (mean)", "robots_lost"))


def scenario_labels(runs: pd.DataFrame, keys: Sequence[str]) -> pd.Series:
    """A short label per run for its scenario (the design ``keys`` other than the
    algorithm): the environment's name, or its rates when it is custom, then
    ``name=value`` for each other key whose value differs from the first scenario's."""
    keys = [k for k in keys if k != "algorithm"]
    if not keys:
        return pd.Series(str(runs["env"].iloc[0]) if "env" in runs else "base", index=runs.index)
    shown = [k for k in keys if k not in ("env", "rates", *DERIVED) and not
             (k.startswith("rate_") and k[5:].isdigit())]
    groups = runs.groupby(keys, sort=False, dropna=False)
    first = runs.iloc[0]
    labels = pd.Series("", index=runs.index, dtype=object)
    for _, g in groups:
        row = g.iloc[0]
        env = str(row["env"]) if "env" in row.index else "custom"
        parts = [env] if env != "custom" else [
            f"{len(rates_of(row))} areas " + ", ".join(rate_label(r) for r in rates_of(row))]
        for k in shown:
            same = (row[k] == first[k]) if not (pd.isna(row[k]) or pd.isna(first[k])) else \
                (pd.isna(row[k]) and pd.isna(first[k]))
            if not same:
                parts.append(f"{k}={_short(row[k])}")
        labels[g.index] = " ".join(parts)
    return labels


def _short(v) -> str:
    if isinstance(v, (float, np.floating)):
        return f"{float(v):g}"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    return str(v)


def scorecard(runs: pd.DataFrame, keys: Sequence[str] | None = None, reference: str = "dmmd",
              level: float = 0.95) -> pd.DataFrame:
    """One row per scenario and algorithm: ``runs``, ``accuracy`` (mean over runs with
    survivors), ``end_tick`` (median), ``exposed`` (median events exposed,
    :func:`exposure_column`), ``robots_lost`` (mean), ``extinct`` (runs with no survivor),
    and for every algorithm but ``reference`` the paired difference against it in the
    same scenario (:func:`paired_runs`, by rep): ``d_<metric>``, ``d_<metric>_lo``,
    ``d_<metric>_hi`` (means of the differences; for end tick and exposure too).

    The scenario is the design point without the algorithm (``keys``: the design keys,
    default :func:`design_keys`); ``scenario`` holds its :func:`scenario_labels` label.
    """
    keys = list(design_keys(runs) if keys is None else keys)
    if "algorithm" not in keys:
        keys = ["algorithm", *keys]
    scen_keys = [k for k in keys if k != "algorithm"]
    runs = runs.assign(scenario=scenario_labels(runs, scen_keys).to_numpy(),
                       exposed=runs[exposure_column(runs)].to_numpy())
    if "robots_lost" not in runs.columns:
        runs = runs.assign(robots_lost=0)
    rows = []
    for scen, g in runs.groupby("scenario", sort=False):
        ref = g[g["algorithm"] == reference]
        for alg, h in g.groupby("algorithm", sort=False):
            row = {"scenario": scen, "algorithm": alg, "runs": len(h),
                   "accuracy": float(h["accuracy"].astype(float).mean()),
                   "end_tick": float(h["end_tick"].median()),
                   "exposed": float(h["exposed"].median()),
                   "robots_lost": float(h["robots_lost"].mean()),
                   "extinct": int((h["reason"] == "extinct").sum())}
            for name, _, col in SCORECARD_METRICS:
                col = col or "exposed"
                if alg != reference and len(ref) and h["point"].nunique() == 1 and ref["point"].nunique() == 1:
                    pdiff = paired_runs(ref, h, col, level=level)
                    row.update({f"d_{name}": pdiff.diff, f"d_{name}_lo": pdiff.lo, f"d_{name}_hi": pdiff.hi})
                else:
                    row.update({f"d_{name}": math.nan, f"d_{name}_lo": math.nan, f"d_{name}_hi": math.nan})
            rows.append(row)
    return pd.DataFrame(rows)
