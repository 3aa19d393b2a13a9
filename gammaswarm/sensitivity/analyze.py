"""The analysis of a sensitivity dataset: runs -> point means -> indices, noise, tables.

``DIR`` is the sweep dataset the sensitivity study ran (``DIR/runs/``, ``manifest.json``)
plus ``DIR/sensitivity.toml``, the file as given. :func:`analyze` reads them (the spec
is parsed again and its sweep must be the one in the manifest, so the design matches the
runs), averages every output over the repetitions of each design point, and computes one
analysis per setting (grid combination) and output. :func:`write` puts the tables under
``DIR/sensitivity/`` as Parquet and CSV, and the figures as PNG.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..tables import DatasetError, load_table
from ..result import atomic_write, write_table_atomic
from .indices import NOISE_TARGET, morris_indices, noise, sobol_indices
from .spec import DERIVED_OUTPUTS, SensitivitySpec, parse_sensitivity, setting_label

__all__ = ["SensitivityResult", "analyze", "analyze_runs", "write", "SPEC_FILE", "RESULTS_DIR"]

SPEC_FILE = "sensitivity.toml"
RESULTS_DIR = "sensitivity"


@dataclass
class SensitivityResult:
    """Tables of a sensitivity analysis (one row per setting x output x parameter for
    ``indices``; per setting x output for ``noise``; per design point for ``point_means``).
    Setting columns are the grid's parameters."""

    spec: SensitivitySpec
    indices: pd.DataFrame
    noise: pd.DataFrame
    point_means: pd.DataFrame
    second_order: pd.DataFrame | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def setting_keys(self) -> list[str]:
        return list(self.spec.grid or {})

    def figures(self) -> dict:
        """File name -> matplotlib Figure: per setting, the Sobol' indices (or the Morris
        mu*-sigma plane) of every output."""
        from .figures import morris_figure, sobol_figure

        out = {}
        for g, setting in enumerate(self.spec.settings):
            sel = _select(self.indices, setting)
            nz = _select(self.noise, setting)
            if sel.empty:
                continue
            stem = _slug(setting)
            if self.spec.method == "sobol":
                out[f"sobol_{stem}.png"] = sobol_figure(sel, nz, self.spec, setting)
            else:
                out[f"morris_{stem}.png"] = morris_figure(sel, nz, self.spec, setting)
        return out


def _select(df: pd.DataFrame, setting: dict) -> pd.DataFrame:
    mask = np.ones(len(df), dtype=bool)
    for k, v in setting.items():
        mask &= (df[k] == v).to_numpy()
    return df[mask]


def _slug(setting: dict) -> str:
    if not setting:
        return "base"
    text = "_".join(str(v) for v in setting.values())
    return "".join(c if c.isalnum() or c in "-_." else "-" for c in text)


# --- reading -----------------------------------------------------------------------

def read_spec(path: str | os.PathLike) -> SensitivitySpec:
    """The spec of the study in ``path``, checked against its sweep's manifest."""
    path = Path(path)
    spec_path = path / SPEC_FILE
    try:
        text = spec_path.read_text(encoding="utf-8")
    except OSError:
        raise DatasetError(f"{path} holds no sensitivity study ({spec_path} is missing); "
                           f"run `gammaswarm sensitivity FILE.toml --out {path}`") from None
    spec = parse_sensitivity(text, source=str(spec_path))
    try:
        manifest = json.loads((path / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise DatasetError(f"{path}/manifest.json is missing or unreadable") from None
    if manifest.get("spec_hash") != spec.sweep.hash:
        raise DatasetError(f"{spec_path} does not describe the sweep in {path} (its design differs "
                           f"from the runs'); rerun the study")
    if not manifest.get("complete"):
        raise DatasetError(f"the study in {path} is not complete ({manifest.get('runs_done')} of "
                           f"{manifest.get('runs_total')} runs); run the same command again to finish it")
    return spec


def _output_values(runs: pd.DataFrame, output: str) -> pd.Series:
    if output == "timeout":
        return (runs["reason"] == "timeout").astype(np.float64)
    if output not in runs.columns:
        return pd.Series(np.nan, index=runs.index)
    return pd.to_numeric(runs[output], errors="coerce").astype(np.float64)


def analyze(path: str | os.PathLike, *, outputs=None, bootstrap: int | None = None,
            conf_level: float | None = None) -> SensitivityResult:
    """The analysis of the study in ``path`` (written by ``gammaswarm sensitivity``).
    ``outputs``, ``bootstrap`` and ``conf_level`` override the file's (any output must
    be a column of the runs table, or ``timeout``)."""
    spec = read_spec(path)
    cols = ["point", "rep", "reason"] + [o for o in (outputs or spec.outputs) if o not in DERIVED_OUTPUTS]
    runs = load_table(path, "runs", columns=cols)
    return analyze_runs(spec, runs, outputs=outputs, bootstrap=bootstrap, conf_level=conf_level)


def analyze_runs(spec: SensitivitySpec, runs: pd.DataFrame, *, outputs=None, bootstrap=None,
                 conf_level=None) -> SensitivityResult:
    """The analysis of ``runs`` (a runs table with ``point``, ``rep`` and the outputs)
    for the design of ``spec``."""
    outputs = tuple(outputs or spec.outputs)
    for o in outputs:
        if o not in DERIVED_OUTPUTS and o not in runs.columns:
            raise DatasetError(f"output {o!r} is not a column of the runs table")
    bootstrap = spec.bootstrap if bootstrap is None else int(bootstrap)
    conf_level = spec.conf_level if conf_level is None else float(conf_level)
    n_total = len(spec.settings) * spec.n_points
    have = runs["point"].to_numpy()
    if len(runs) and (have.min() < 0 or have.max() >= n_total):
        raise DatasetError(f"the runs table has points outside the design (0..{n_total - 1})")
    problem = spec.problem()
    index_rows, noise_rows, s2_rows, means_rows, notes = [], [], [], [], []
    reps = spec.reps
    rep_index = runs["rep"].to_numpy()
    if len(runs) and (rep_index.min() < 0 or rep_index.max() >= reps):
        raise DatasetError(f"the runs table has repetitions outside 0..{reps - 1}")
    grid_keys = list(spec.grid or {})
    for o in outputs:
        values = np.full((n_total, reps), np.nan)
        values[have, rep_index] = _output_values(runs, o).to_numpy()
        for g, setting in enumerate(spec.settings):
            v = values[spec.points_of(g).start:spec.points_of(g).stop]
            nz = noise(v)
            label = setting_label(setting)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                y = np.nanmean(v, axis=1)
            head = dict(setting) | {"output": o}
            skipped = constant = None
            if not np.isfinite(y).all():
                skipped = (f"{int((~np.isfinite(y)).sum())} of {len(y)} design points have no value "
                           f"(no run recorded {o})")
            elif np.ptp(y) == 0:
                constant = f"constant over the design ({y[0]:g})"
            noise_rows.append(head | nz | {"noise_target": NOISE_TARGET, "skipped": skipped or constant})
            if skipped:
                notes.append(f"{label}, {o}: not analysed: {skipped}")
                continue
            eta = nz["noise_share"] if math.isfinite(nz["noise_share"]) else 0.0
            if constant:  # no variance to share out: every index is 0/0
                notes.append(f"{label}, {o}: {constant}: its indices are undefined (NaN)")
                table = undefined_indices(spec.method, spec.names)
            elif spec.method == "sobol":
                table, pairs = sobol_indices(problem, y, second_order=spec.second_order,
                                             bootstrap=bootstrap, conf_level=conf_level,
                                             seed=spec.sample_seed, eta=min(eta, 1.0))
                if pairs is not None:
                    s2_rows.append(pairs.assign(**head))
            else:
                table = morris_indices(problem, spec.unit, y, levels=spec.levels, bootstrap=bootstrap,
                                       conf_level=conf_level, seed=spec.sample_seed,
                                       noise_var=nz["noise_var"] if math.isfinite(nz["noise_var"]) else 0.0)
            table.insert(0, "output", o)
            for k in reversed(grid_keys):
                table.insert(0, k, [setting[k]] * len(table))
            index_rows.append(table)
            if not constant and nz["noise_share"] > NOISE_TARGET:
                notes.append(noise_note(f"{label}, {o}", nz))
        with warnings.catch_warnings():   # points without any value stay NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            means_rows.append(pd.Series(np.nanmean(values, axis=1), name=o))
            means_rows.append(pd.Series(np.nanstd(values, axis=1, ddof=1) if reps > 1
                                        else np.full(n_total, np.nan), name=f"{o}_sd"))
    indices = pd.concat(index_rows, ignore_index=True) if index_rows else pd.DataFrame()
    second = pd.concat(s2_rows, ignore_index=True) if s2_rows else None
    if second is not None:
        second = second[grid_keys + ["output"] + [c for c in second.columns
                                                 if c not in grid_keys + ["output"]]]
    noise_df = pd.DataFrame(noise_rows)
    point_means = pd.concat([_point_table(spec), pd.concat(means_rows, axis=1)], axis=1)
    return SensitivityResult(spec=spec, indices=indices, noise=noise_df, point_means=point_means,
                             second_order=second, notes=notes)


#: repetitions beyond which a note says "more than" rather than a number
MAX_REPS_NOTE = 10**6


def noise_note(what: str, nz: dict) -> str:
    """The note on an output whose noise share is above NOISE_TARGET."""
    share = nz["noise_share"]
    need = nz["reps_for_target"]
    if need is None or share >= 1:
        return (f"{what}: the point means vary no more than the noise between repetitions "
                f"predicts (no signal above the noise); its indices measure noise")
    head = f"{what}: the noise between repetitions is {100 * share:.0f}% of the variance of the point means"
    if need > MAX_REPS_NOTE:
        return (f"{head}; more than {MAX_REPS_NOTE:,} repetitions a point would be needed to bring it "
                f"to {100 * NOISE_TARGET:.0f}% (almost no signal above the noise)")
    return f"{head}; about {need} repetitions would bring it to {100 * NOISE_TARGET:.0f}%"


def undefined_indices(method: str, names: list[str]) -> pd.DataFrame:
    """The indices table of an output without variance: every index NaN."""
    cols = (["S1", "S1_conf", "S1_lo", "S1_hi", "ST", "ST_conf", "ST_lo", "ST_hi", "S1_denoised",
             "ST_denoised"] if method == "sobol" else
            ["mu", "mu_star", "mu_star_conf", "sigma", "ee_noise_sd"])
    return pd.DataFrame({"parameter": list(names)} | {c: np.full(len(names), np.nan) for c in cols})


def _point_table(spec: SensitivitySpec) -> pd.DataFrame:
    """One row per sweep point: point, setting columns, the design row and its unit
    coordinates and parameter values."""
    rows = []
    for g, setting in enumerate(spec.settings):
        for i, point in enumerate(spec.points_of(g)):
            row = {"point": point} | dict(setting) | {"sample": i}
            row |= {f"u_{k}": float(spec.unit[i, j]) for j, k in enumerate(spec.names)}
            row |= spec.values[i]
            rows.append(row)
    return pd.DataFrame(rows)


# --- writing -----------------------------------------------------------------------

def write(result: SensitivityResult, out: str | os.PathLike, dpi: int = 110) -> dict[str, Path]:
    """Write the tables (Parquet and CSV) and figures (PNG) to ``out`` (created);
    returns name -> path."""
    out = Path(out)
    paths: dict[str, Path] = {}
    tables = {"indices": result.indices, "noise": result.noise, "point_means": result.point_means}
    if result.second_order is not None:
        tables["second_order"] = result.second_order
    for name, df in tables.items():
        for ext in ("parquet", "csv"):
            p = out / f"{name}.{ext}"
            if ext == "parquet":
                write_table_atomic(df, p)
            else:
                atomic_write(p, lambda tmp, df=df: df.to_csv(tmp, index=False))
            paths[f"{name}.{ext}"] = p
    for name, fig in result.figures().items():
        p = out / name
        atomic_write(p, lambda tmp, fig=fig: fig.savefig(tmp, dpi=dpi, format="png"))
        paths[name] = p
    notes = "\n".join(result.notes) + ("\n" if result.notes else "")
    atomic_write(out / "notes.txt", lambda tmp: Path(tmp).write_text(notes, encoding="utf-8"))
    paths["notes.txt"] = out / "notes.txt"
    return paths
