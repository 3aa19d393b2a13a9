"""Running a calibration into its directory, and what it writes.

Layout of ``DIR``::

    calibration.toml      the file as given
    manifest.json         spec hash, package version, complete or not
    evaluations/runs/     the cache: one runs table per evaluation (evaluate.py)
    samples.parquet       abc: the final population; optimize: every trial
    history.parquet       every evaluated parameter set, with its generation or round
    summary.json          per parameter median, q05, q95, best; per target observed and simulated
    report.md, *.png      the report and its figures (report.py)
    .lock                 held while a calibration writes here

Every file is written under a temporary name and renamed. A rerun of the same file
replays the method's draws (they depend on the seed only) and takes every simulation it
finds in the cache, so it finishes an interrupted calibration and its outputs are those
of an uninterrupted one, byte for byte.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..result import OutputError, atomic_write, check_writable, write_table_atomic
from .evaluate import EVAL_DIR, Evaluator, clean_leftovers
from .spec import FORMAT, CalibrationSpec

__all__ = ["run_calibration", "CalibrationOutcome", "SPEC_FILE", "MANIFEST", "OUTPUTS"]

SPEC_FILE = "calibration.toml"
MANIFEST = "manifest.json"
LOCK = ".lock"
OUTPUTS = ("samples.parquet", "history.parquet", "summary.json", "report.md")


@dataclass
class CalibrationOutcome:
    spec: CalibrationSpec
    samples: pd.DataFrame
    history: pd.DataFrame
    summary: dict
    paths: dict


class Progress:
    """What ``run_calibration`` tells (the CLI shows it; this one is silent)."""

    def start(self, *, spec: CalibrationSpec, out, backend: str, notes: list[str]) -> None: ...

    def advance(self, sets: float) -> None: ...

    def round_done(self, r: int, rounds: int, eps: float, ess: float | None) -> None: ...

    def stop(self) -> None: ...


def run_calibration(spec: CalibrationSpec, out: str | os.PathLike, *, workers: int | None = None,
                    scheduler: str | None = None, client=None, overwrite: bool = False,
                    progress: Progress | None = None, dpi: int = 110) -> CalibrationOutcome:
    from ..sweep.execute import default_workers

    progress = progress or Progress()
    out = Path(out)
    workers = default_workers() if workers is None else workers
    if spec.method == "optimize":
        from .optimize import import_optuna
        import_optuna()  # refused before anything is written
    notes = _open(out, spec, overwrite)
    lock = _lock(out)
    evaluator = Evaluator(spec, out, workers=workers, scheduler=scheduler, client=client,
                          progress=progress.advance)
    complete = False
    t0 = time.perf_counter()
    try:
        progress.start(spec=spec, out=out, backend=evaluator.description, notes=notes)
        if spec.method == "abc":
            from .abc import run_abc
            result = run_abc(spec, evaluator.simulate, progress=progress.round_done)
        else:
            from .optimize import run_optimize
            result = run_optimize(spec, evaluator.simulate, progress=progress.round_done)
        complete = True
    finally:
        progress.stop()
        evaluator.close(abort=not complete)
        if not complete:
            os.close(lock)
    wall = time.perf_counter() - t0
    try:
        samples, history, summary = _tables(spec, result)
        summary["evaluations"] = {"sets": spec.n_sets, "runs": spec.n_runs}
        # what this run did (not part of the results, which a resumed run repeats exactly)
        timing = {"wall_s": round(wall, 3), "simulation_s": round(evaluator.sim_seconds, 3),
                  "evaluations_simulated": evaluator.simulated, "evaluations_cached": evaluator.cached}
        paths = _write(out, spec, samples, history, summary, dpi)
        _manifest(out, spec, complete=True, timing=timing)
    finally:
        os.close(lock)
    return CalibrationOutcome(spec, samples, history, summary, paths)


# --- the directory -----------------------------------------------------------------

def _open(out: Path, spec: CalibrationSpec, overwrite: bool) -> list[str]:
    check_writable(out)
    notes = []
    if out.exists():
        entries = [p for p in out.iterdir() if not p.name.startswith(".")]
        if entries:
            try:
                manifest = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
            except (OSError, ValueError):
                manifest = None
            if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
                raise OutputError(f"{out} exists and does not hold a calibration; choose another --out")
            if manifest.get("spec_hash") != spec.hash:
                if not overwrite:
                    raise OutputError(f"{out} holds a different calibration; use --overwrite to replace "
                                      f"its results (the simulations it cached are reused), or another --out")
                for name in OUTPUTS:
                    (out / name).unlink(missing_ok=True)
                for png in out.glob("*.png"):
                    png.unlink()
                notes.append(f"{out}: replacing the results of a different calibration; its "
                             f"cached simulations are kept and reused where they match")
            elif (out / EVAL_DIR).is_dir():
                n = sum(1 for _ in (out / EVAL_DIR / "runs").glob("*.parquet"))
                notes.append(f"resuming in {out}: {n} evaluations cached")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"cannot write to {out}: {e.strerror or e}") from None
    clean_leftovers(out)
    _text(out / SPEC_FILE, spec.text or json.dumps(spec.identity(), indent=2))
    _manifest(out, spec, complete=False)
    return notes


def _lock(out: Path) -> int:
    fd = os.open(out / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        import fcntl
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except ImportError:
        pass
    except OSError:
        os.close(fd)
        raise OutputError(f"another calibration is writing to {out} (its .lock is held)") from None
    return fd


def _manifest(out: Path, spec: CalibrationSpec, complete: bool, timing: dict | None = None) -> None:
    from .. import __version__

    body = {"format": FORMAT, "spec_hash": spec.hash, "gammaswarm_version": __version__,
            "method": spec.method, "complete": complete}
    if timing:
        body["timing"] = timing
    _text(out / MANIFEST, json.dumps(body, indent=2) + "\n")


def _text(path: Path, text: str) -> None:
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


# --- tables and summary ------------------------------------------------------------

def weighted_quantile(values: np.ndarray, weights: np.ndarray, q: float) -> float:
    """The smallest value whose cumulative weight reaches ``q`` (a step function, so a
    posterior's quantile is one of its samples)."""
    order = np.argsort(values, kind="stable")
    v, w = np.asarray(values, dtype=float)[order], np.asarray(weights, dtype=float)[order]
    cw = np.cumsum(w) / w.sum()
    return float(v[min(np.searchsorted(cw, q - 1e-12), len(v) - 1)])


def _tables(spec: CalibrationSpec, result) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    names = list(spec.names)
    sim_cols = [f"sim_{t.name}" for t in spec.targets]
    history = pd.DataFrame(result.history)
    if spec.method == "abc":
        rows = []
        for i, values in enumerate(result.values):
            rows.append({**values, "weight": float(result.weights[i]),
                         "distance": float(result.distances[i]),
                         **{c: float(result.simulated[i, k]) for k, c in enumerate(sim_cols)}})
        samples = pd.DataFrame(rows)
        weights = samples["weight"].to_numpy()
        spread = samples
        best_row = history.loc[history["distance"].idxmin()]
    else:
        samples = history.drop(columns=["seed"]).rename(columns={"generation": "round"})
        samples.insert(len(names), "weight", 0.0)
        samples.loc[result.best, "weight"] = 1.0
        samples = samples[[*names, "weight", "distance", *sim_cols, "round", "index"]]
        k = max(1, int(np.ceil(0.1 * len(samples))))
        spread = samples.sort_values("distance", kind="stable").head(k)
        weights = np.ones(len(spread))
        best_row = samples.iloc[result.best]
    params = {}
    for p in spec.parameters:
        col = spread[p.name]
        entry = {}
        if p.kind == "choice":
            idx = col.map({c: i for i, c in enumerate(p.choices)}).to_numpy(dtype=float)
            probs = {str(c): float(weights[idx == i].sum() / weights.sum()) for i, c in enumerate(p.choices)}
            for key, q in (("median", 0.5), ("q05", 0.05), ("q95", 0.95)):
                entry[key] = _plain(p.choices[int(weighted_quantile(idx, weights, q))])
            entry["probabilities"] = probs
        else:
            v = col.to_numpy(dtype=float)
            for key, q in (("median", 0.5), ("q05", 0.05), ("q95", 0.95)):
                entry[key] = _plain(weighted_quantile(v, weights, q))
            if spec.method == "abc":
                entry["mean"] = float(np.sum(weights * v) / weights.sum())
        entry["best"] = _plain(best_row[p.name])
        params[p.name] = entry
    targets = []
    for t, c in zip(spec.targets, sim_cols):
        s = spread[c].to_numpy(dtype=float)
        ok = np.isfinite(s)
        entry = {**t.to_json(), "label": t.label, "observed": t.value,
                 "simulated_at_best": _plain(best_row[c])}
        if ok.any():
            for key, q in (("simulated_median", 0.5), ("simulated_q05", 0.05), ("simulated_q95", 0.95)):
                entry[key] = weighted_quantile(s[ok], weights[ok], q)
        targets.append(entry)
    summary = {"format": FORMAT, "method": spec.method, "spec_hash": spec.hash,
               "source": spec.source, "reps": spec.reps, "seed": spec.seed, "budget": spec.budget,
               "parameters": params, "targets": targets,
               "best": {"distance": float(best_row["distance"]),
                        "values": {n: _plain(best_row[n]) for n in names}}}
    if spec.method == "abc":
        summary["generations"] = result.generations
        summary["population"] = spec.population
        summary["ess"] = result.generations[-1]["ess"]
    else:
        summary["spread"] = f"median, q05 and q95 of the best {len(spread)} of {len(samples)} trials"
    return samples, history, summary


def _plain(v):
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        return float(v)
    return v


def _write(out: Path, spec, samples, history, summary, dpi) -> dict:
    from .report import write_report

    paths = {"samples": out / "samples.parquet", "history": out / "history.parquet",
             "summary": out / "summary.json"}
    write_table_atomic(samples, paths["samples"])
    write_table_atomic(history, paths["history"])
    _text(paths["summary"], json.dumps(summary, indent=2, allow_nan=True) + "\n")
    paths.update(write_report(out, spec, samples, history, summary, dpi=dpi))
    return paths
