"""Build the report of a dataset: figures (PNG), tables (CSV) and ``report.md``."""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from .. import analysis as ga
from ..params import PARAMETERS
from ..result import OutputError, check_writable
from . import figures as F
from . import markdown as md
from . import paired
from . import scorecard as sc
from .contents import Figure, Report, Setting, Writer as _Writer
from .text import value

__all__ = ["make_report", "Report", "Setting"]

MAX_SERIES = 8          # Fig. 3c curves before other varied parameters are pooled
DEFAULT_INSET = 3e6     # the paper's inset: first 3x10^6 ticks


def _settings(runs: pd.DataFrame) -> list[Setting]:
    pairs = list(dict.fromkeys(zip(runs["env"], runs["rates"])))
    env_count: dict[str, int] = {}
    for env, _ in pairs:
        env_count[env] = env_count.get(env, 0) + 1
    out = []
    for env, rates in pairs:
        rates_list = json.loads(rates)
        if env != "custom" and env_count[env] == 1:
            slug = env
        else:
            slug = "rates-" + "-".join(ga.rate_label(r).replace("/", "_") for r in rates_list)
            if env != "custom":
                slug = f"{env}-{slug}"
        slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", slug)
        out.append(Setting(env, rates, ga.setting_label(env, rates_list), slug))
    return out


def _params_of(row: pd.Series) -> dict:
    """The parameters of a runs row as plain Python values for ``make_params``."""
    params = {}
    for name in PARAMETERS:
        if name not in row.index:
            continue
        v = row[name]
        if name == "rates":
            v = ga.rates_of(row)
        elif PARAMETERS[name].metadata["shape"] != "scalar" and isinstance(v, str):
            v = json.loads(v)  # a JSON column (rate_changes)
        elif isinstance(v, np.generic):
            v = v.item()
        params[name] = v
    return params


def resimulate_samples(row: pd.Series, engine: str = "fast") -> tuple[pd.DataFrame, str | None]:
    """Rerun the run of ``row`` (same parameters, seed, point and repetition, so the same
    random stream) with samples recorded. Returns the samples and a note when the rerun
    does not end as the stored run did (another engine or gammaswarm version)."""
    from ..api import simulate
    from ..params import make_params

    params = make_params(_params_of(row))
    res = simulate(params, reps=1, seed=int(row["seed"]), point=int(row["point"]),
                   first_rep=int(row["rep"]), samples=True, engine=engine)
    again = res.runs.iloc[0]
    note = None
    if (int(again["end_tick"]) != int(row["end_tick"])
            or int(again["events_observed"]) != int(row["events_observed"])):
        note = (f"the resimulated run {row['run_id']} differs from the stored one (end tick "
                f"{int(again['end_tick']):,} vs {int(row['end_tick']):,}): the dataset was made by "
                f"another engine or version")
    return res.samples, note


def _clean_previous(out: Path) -> None:
    """Delete the files a previous report in ``out`` listed in its report.json."""
    index = out / "report.json"
    if not index.is_file():
        return
    try:
        files = json.loads(index.read_text(encoding="utf-8")).get("files", [])
    except (OSError, ValueError, AttributeError):
        return
    for name in files:
        if isinstance(name, str) and "/" not in name and "\\" not in name and not name.startswith("."):
            path = out / name
            if path.is_file():
                path.unlink()


def make_report(dataset: str | Path | ga.Dataset, out: str | Path | None = None, *,
                algorithm: str | None = None, run_id: str | None = None, resimulate: bool = False,
                inset_ticks: float | None = DEFAULT_INSET, dpi: int = 130) -> Report:
    """Write the paper's figures and a Markdown summary of ``dataset`` into ``out``
    (default ``DATASET/report``): ``report.md``, ``fig*.png``, ``summary.csv`` (one row
    per design point, :func:`gammaswarm.analysis.summarize`), ``interarrival.csv`` (the
    fits of Fig. 2a/2b), ``accuracy_over_time_<setting>.csv`` (Fig. 3c) and
    ``report.json`` (the same numbers and the list of files).

    ``algorithm``: the algorithm of the typical run in the histograms (default ``dmmd``
    when present, else the first); ``run_id``: that run instead; ``resimulate``: when
    samples were not recorded, rerun the chosen run with samples (same random stream);
    ``inset_ticks``: span of Fig. 3c's inset (None: no inset).
    """
    ds = dataset if isinstance(dataset, ga.Dataset) else ga.open_dataset(dataset)
    runs = ds.runs
    algorithms = ga.algorithm_order(runs["algorithm"])
    if algorithm is not None and algorithm not in algorithms:
        raise ga.DatasetError(f"algorithm {algorithm!r} is not in the dataset; it has "
                              f"{', '.join(algorithms)}")
    if run_id is not None and run_id not in set(runs["run_id"]):
        raise ga.DatasetError(f"run {run_id!r} is not in the dataset (run ids look like "
                              f"{runs['run_id'].iloc[0]})")
    out = Path(out) if out is not None else ds.path / "report"
    check_writable(out)
    made = [d for d in (*reversed(out.parents), out) if not d.exists()]
    try:
        out.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".tmp-report-", dir=out))
    except OSError as e:
        raise OutputError(f"cannot write to {out}: {e.strerror or e}") from None
    # Everything is made in a hidden staging directory and moved into place only when
    # the whole report is done: an error half-way (a damaged table) leaves nothing new,
    # and the previous report stays as it was.
    try:
        rep = _build(ds, out, stage, algorithm, run_id, resimulate, inset_ticks, dpi)
        _clean_previous(out)
        for name in rep.files:
            os.replace(stage / name, out / name)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        for d in reversed(made):
            try:
                d.rmdir()
            except OSError:
                pass
        raise
    shutil.rmtree(stage, ignore_errors=True)
    return rep


def _build(ds: ga.Dataset, out: Path, stage: Path, algorithm, run_id, resimulate, inset_ticks,
           dpi) -> Report:
    runs = ds.runs
    algorithms = ga.algorithm_order(runs["algorithm"])
    w = _Writer(stage, dpi)

    keys = ds.design_keys
    settings = _settings(runs)
    summary = ga.summarize(runs, keys)
    rep = Report(dataset=ds, out=out, keys=keys, settings=settings, summary=summary,
                 notes=list(ds.notes))
    rep.tables.append(w.csv(summary, "summary.csv"))
    paired.add_to_report(rep, w)

    _interarrival_section(rep, w, algorithm, run_id, resimulate)
    _events_section(rep, w, algorithms)
    _accuracy_time_section(rep, w, algorithms)
    _accuracy_over_time_section(rep, w, keys, algorithms, inset_ticks)
    _scorecard_section(rep, w, algorithms)

    w.text(md.render(rep), "report.md")
    index = {
        "dataset": str(ds.path), "kind": ds.kind, "runs": int(len(runs)), "design_keys": keys,
        "files": rep.files, "notes": rep.notes, "skipped": rep.sections_skipped,
        "summary": json.loads(summary.to_json(orient="records")),
        "interarrival": (json.loads(rep.interarrival.to_json(orient="records"))
                         if rep.interarrival is not None else None),
        "paired": paired.as_json(rep),
        "scorecard": (json.loads(rep.scorecard.to_json(orient="records"))
                      if rep.scorecard is not None else None),
    }
    w.text(json.dumps(index, indent=2) + "\n", "report.json")
    return rep


# --- sections ------------------------------------------------------------------------------

def _pick_typical(setting_runs: pd.DataFrame, algorithm: str | None) -> tuple[str | None, str]:
    algs = ga.algorithm_order(setting_runs["algorithm"])
    alg = algorithm or ("dmmd" if "dmmd" in algs else algs[0])
    cand = setting_runs[setting_runs["algorithm"] == alg]
    if cand.empty:
        return None, alg
    if (cand["termination"] == "consensus").any():
        cand = cand[cand["termination"] == "consensus"]
    cand = cand[cand["point"] == cand["point"].iloc[0]]
    return ga.typical_run(cand), alg


def _interarrival_section(rep: Report, w: _Writer, algorithm, run_id, resimulate) -> None:
    ds, runs = rep.dataset, rep.dataset.runs
    if "samples" not in ds.tables and not resimulate:
        rep.sections_skipped["interarrival"] = (
            "samples were not recorded (`gammaswarm run --samples`, or `record = [\"timeseries\", "
            "\"samples\"]` in the sweep file); `gammaswarm report --resimulate` reruns the "
            "typical run with samples")
        return
    engine = (ds.manifest or {}).get("engine", "fast") or "fast"
    chosen: list[tuple[Setting, str, str]] = []
    if run_id is not None:
        row = runs[runs["run_id"] == run_id].iloc[0]
        setting = next(s for s in rep.settings if s.key == (row["env"], row["rates"]))
        chosen.append((setting, run_id, str(row["algorithm"])))
    else:
        for s in rep.settings:
            rid, alg = _pick_typical(s.select(runs), algorithm)
            if rid is None:
                rep.notes.append(f"Fig. 2a/2b: no {alg} runs in {s.label}")
                continue
            chosen.append((s, rid, alg))
    rows = []
    for setting, rid, alg in chosen:
        row = runs[runs["run_id"] == rid].iloc[0]
        samples = None
        if "samples" in ds.tables:
            samples = ds.load("samples", columns=["run_id", "area", "x", "from_arrival"], run_ids=[rid])
        if (samples is None or samples.empty) and resimulate:
            samples, note = resimulate_samples(row, engine=engine)
            samples = samples[["run_id", "area", "x", "from_arrival"]]
            rep.notes.append(f"Fig. 2a/2b ({setting.label}): samples of run {rid} recomputed by "
                             f"rerunning it with the same seed")
            if note:
                rep.notes.append(note)
        if samples is None or samples.empty:
            rep.notes.append(f"Fig. 2a/2b ({setting.label}): run {rid} has no samples")
            continue
        fits_df = ga.interarrival_fits(samples, runs)
        fits = {int(r.area): ga.WeibullFit(n=int(r.n), n_zero=int(r.n_zero), shape=float(r.weibull_shape),
                                           scale=float(r.weibull_scale), mean=float(r.sample_mean))
                for r in fits_df.itertuples()}
        rates = ga.rates_of(row)
        extra = _point_label(row, rep.keys, skip=("env", "rates", "algorithm"))
        title = (f"Interarrival times measured by the whole swarm, {setting.label}\n"
                 f"typical run {rid}: {F.algorithm_label(alg)}, {row['termination']} termination{extra}, "
                 f"ended at tick {int(row['end_tick']):,} ({row['reason']})")
        fig = F.interarrival_figure(samples, rates, fits, title=title,
                                    correct_area=int(row["correct_area"]))
        name = w.figure(fig, f"fig2ab_interarrival_{setting.slug}.png")
        caption = (f"Histograms of measured interarrival times in each area during a typical run "
                   f"(median end tick among the runs of {alg}"
                   f"{', consensus termination' if row['termination'] == 'consensus' else ''}"
                   f"{extra}), accumulated by the whole swarm, with the true exponential density "
                   f"(rate {', '.join(ga.rate_label(r) for r in rates)} per tick; a Weibull of shape 1) "
                   f"and a Weibull fitted to the positive samples (maximum likelihood, location 0).")
        rep.figures.append(Figure(name, "interarrival", f"Fig. 2a/2b: {setting.label}", caption, setting))
        fits_df.insert(0, "setting", setting.label)
        fits_df.insert(1, "algorithm", alg)
        rows.append(fits_df)
    if rows:
        rep.interarrival = pd.concat(rows, ignore_index=True)
        rep.tables.append(w.csv(rep.interarrival, "interarrival.csv"))


def _events_section(rep: Report, w: _Writer, algorithms: list[str]) -> None:
    fig = F.events_figure(rep.dataset.runs, [(s.key, s.label) for s in rep.settings], algorithms)
    name = w.figure(fig, "fig2c_events.png")
    shade = ("lighter boxes: " + rep.settings[0].label + "; darker: " +
             ", ".join(s.label for s in rep.settings[1:])) if len(rep.settings) > 1 else rep.settings[0].label
    caption = (f"Events observed per run, summed over all robots (an event seen by three robots "
               f"counts three times), per algorithm and environment; {shade}. Boxes: quartiles, "
               f"whiskers 1.5 IQR, circles: outliers; all termination criteria pooled. (The paper "
               f"leaves out DMMD sharing.)")
    pooled = [k for k in rep.keys if k not in ("algorithm", "termination", "env", "rates")]
    if pooled:
        caption += f" Runs of all values of {', '.join(pooled)} are pooled in each box."
    rep.figures.append(Figure(name, "events", "Fig. 2c: events observed", caption))


def _accuracy_time_section(rep: Report, w: _Writer, algorithms: list[str]) -> None:
    letters = "ab" if len(rep.settings) == 2 else ""
    runs = rep.dataset.runs
    pooled = [k for k in rep.keys if k not in ("algorithm", "termination", "env", "rates")]
    for i, s in enumerate(rep.settings):
        sel = s.select(runs)
        fig = F.accuracy_time_figure(sel, title=f"accuracy and termination time, {s.label}",
                                     letter=letters[i] if letters else None, algorithms=algorithms)
        name = w.figure(fig, f"fig3ab_accuracy_{s.slug}.png")
        caption = ("Accuracy (fraction of robots holding the correct area) at termination against "
                   "termination time, one point per run; colour: algorithm, marker: termination "
                   "criterion (con. = consensus, op. = opinion selection); the dashed line is "
                   "the cap (max_ticks); runs that timed out, if any, are drawn in a grey strip "
                   "to its right, one column per algorithm and criterion.")
        if pooled:
            caption += f" Runs of all values of {', '.join(pooled)} are drawn together."
        rep.figures.append(Figure(name, "accuracy_time", f"Fig. 3{letters[i] if letters else ''}: "
                                  f"{s.label}", caption, s))


def _accuracy_over_time_section(rep: Report, w: _Writer, keys: list[str], algorithms: list[str],
                                inset_ticks) -> None:
    ds, runs = rep.dataset, rep.dataset.runs
    if "timeseries" not in ds.tables:
        rep.sections_skipped["accuracy_over_time"] = "the timeseries table was not recorded"
        return
    derived = {"env", "rates", "termination", "n_areas", "n_options", "correct_area"}
    base_keys = [k for k in keys if k not in derived and not re.fullmatch(r"rate_\d+", k)]
    if "algorithm" not in base_keys:
        base_keys.insert(0, "algorithm")
    for s in rep.settings:
        sel = s.select(runs)
        sel = sel[sel["correct_area"] >= 0]
        if sel.empty:
            rep.notes.append(f"Fig. 3c ({s.label}): no correct area (tied rates), no accuracy")
            continue
        terms = list(dict.fromkeys(sel["termination"]))
        term = "consensus" if "consensus" in terms else terms[0]
        sel = sel[sel["termination"] == term]
        series_keys = base_keys
        pooled = []
        if len(sel[series_keys].drop_duplicates()) > MAX_SERIES:
            pooled = [k for k in series_keys if k != "algorithm"]
            series_keys = ["algorithm"]
        # robots per opinion: one column per option (the paths under ``paths``)
        n_options = int(sel["n_options" if "n_options" in sel.columns else "n_areas"].max())
        ts = ds.load("timeseries", columns=["run_id", "tick", "n_undecided",
                                            *(f"n_{k}" for k in range(n_options))],
                     run_ids=list(sel["run_id"]))
        if ts.empty:
            rep.notes.append(f"Fig. 3c ({s.label}): no timeseries rows")
            continue
        table = ga.accuracy_over_time(sel, ts, by=series_keys)
        combos = sel[series_keys].drop_duplicates()
        series = []
        for i, (_, combo) in enumerate(combos.iterrows()):
            values = {k: combo[k] for k in series_keys}
            alg = values["algorithm"]
            others = ", ".join(f"{k}={value(v)}" for k, v in values.items() if k != "algorithm")
            label = F.algorithm_label(alg) + (f" ({others})" if others else "")
            color = (F.algorithm_color(alg, algorithms) if len(series_keys) == 1
                     else F.SERIES_COLORS[i % len(F.SERIES_COLORS)])
            series.append((values, label, color))
        inset = inset_ticks if inset_ticks else None
        firsts = []
        for values, _label, _color in series:
            g = sel
            for k, v in values.items():
                g = g[g[k] == v]
            firsts.append(g["all_decided_tick"].astype("Float64").dropna().to_numpy(dtype=float))
        fig = F.accuracy_over_time_figure(
            table, series, title=f"(c) accuracy over time, {term} termination, {s.label}",
            inset_ticks=inset, all_decided=firsts)
        name = w.figure(fig, f"fig3c_accuracy_over_time_{s.slug}.png")
        rep.tables.append(w.csv(table, f"accuracy_over_time_{s.slug}.csv"))
        drawn_inset = inset is not None and float(table["tick"].max()) > 1.5 * inset
        caption = (f"Top: fraction of robots holding the correct opinion over time ({term} "
                   f"termination): mean over the runs still running (line) and their interquartile "
                   f"range (band); a run is dropped after it ends. Middle: fraction of robots "
                   f"decided (any opinion), same runs; a tick mark at the top for each run's first "
                   f"tick with every robot decided. Bottom: share of runs still running (solid) and "
                   f"of runs in which every robot has been decided by then (dashed).")
        caption += " " + _drops_sentence(sel, ts, series_keys, series)
        if drawn_inset:
            caption += f" Inset: the first {inset:,.0f} ticks."
        if pooled:
            caption += f" Runs of all values of {', '.join(pooled)} are pooled."
        rep.figures.append(Figure(name, "accuracy_over_time", f"Fig. 3c: {s.label}", caption, s))


def _drops_sentence(sel: pd.DataFrame, ts: pd.DataFrame, keys: list[str], series) -> str:
    """What the dips of the correct fraction are, per series (analysis.opinion_drops)."""
    dmmd = [(v, lab) for v, lab, _c in series if v["algorithm"] != "baseline"]
    if not dmmd:
        return ""
    drops = ga.opinion_drops(sel, ts, by=keys)
    parts = []
    for values, label in dmmd:
        row = drops
        for k, v in values.items():
            row = row[row[k] == v]
        if row.empty or not np.isfinite(row["to_undecided"].iloc[0]):
            continue
        r = row.iloc[0]
        parts.append(f"{label} {r['lost_per_run']:,.0f} per run, {r['to_undecided']:.0%} to undecided")
    if not parts:
        return ""
    return ("Dips: robots leaving the correct opinion between consecutive rows, summed over a "
            "run, and the share of them matched by robots becoming undecided at the same time "
            "(which a DMMD robot does only at a belief change: after a visit with events, or a "
            "sharing update; the rest switched opinion): " + "; ".join(parts) + ".")


def _scorecard_section(rep: Report, w: _Writer, algorithms: list[str]) -> None:
    """Every algorithm against dmmd, scenario by scenario (report/scorecard.py)."""

    runs = rep.dataset.runs
    if not sc.applies(runs, rep.keys):
        return
    table = ga.scorecard(runs, rep.keys, reference=sc.REFERENCE)
    rep.scorecard = table
    rep.tables.append(w.csv(table, "scorecard.csv"))
    exposure = ga.exposure_column(runs)
    fig = sc.scorecard_figure(table, algorithms, exposure=exposure)
    name = w.figure(fig, "fig_scorecard.png")
    caption = (f"Top: accuracy (mean over runs with survivors), end tick (median), events exposed "
               f"per run (`{exposure}`, summed over robots; median) and robots lost (mean), per "
               f"scenario (a design point without its algorithm) and algorithm. Bottom: the paired "
               f"difference against {sc.REFERENCE}, the mean over the repetitions both ran of "
               f"(algorithm - {sc.REFERENCE}) paired by `rep`, with its 95% t interval "
               f"(`gammaswarm.analysis.paired_runs`). Runs share their breakdown times and hazard world across "
               f"algorithms by rep (both are seeded by (seed, rep)).")
    rep.figures.append(Figure(name, "scorecard", "Scorecard", caption))


def _point_label(row: pd.Series, keys: list[str], skip=()) -> str:
    parts = [f"{k}={value(row[k])}" for k in keys if k not in skip and k != "termination"
             and not re.fullmatch(r"rate_\d+", k)]
    return (", " + ", ".join(parts)) if parts else ""

