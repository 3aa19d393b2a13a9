"""``report.md``: the Markdown page of a report (tables, figures, notes)."""

from __future__ import annotations

from typing import Sequence

import pandas as pd

from .. import analysis as ga
from ..params import PARAMETERS
from .contents import Report
from .paired import markdown_section
from .scorecard import scorecard_table_md
from .text import _missing, count, frac, table, ticks, value

__all__ = ["render", "table", "value", "ticks", "count"]


def summary_table(summary: pd.DataFrame, keys: Sequence[str]) -> str:
    """The per-design-point table of report.md (numbers as in summary.csv, rounded)."""
    show_point = summary["point"].notna().all() and len(summary) > 1
    headers = (["point"] if show_point else []) + list(keys) + [
        "runs", "accuracy mean", "fully correct", "end tick median", "end tick IQR",
        "end tick mean", "timeouts", "events median", "events IQR"]
    align = (["r"] if show_point else []) + ["l"] * len(keys) + ["r"] * 9
    rows = []
    for _, r in summary.iterrows():
        rows.append(([str(int(r["point"]))] if show_point else []) + [value(r[k]) for k in keys] + [
            str(int(r["runs"])), frac(r["accuracy_mean"]), f"{frac(r['fully_correct'], 2)}",
            ticks(r["end_tick_median"]), f"{ticks(r['end_tick_q25'])} – {ticks(r['end_tick_q75'])}",
            ticks(r["end_tick_mean"]), str(int(r["timeouts"])), count(r["events_median"]),
            f"{count(r['events_q25'])} – {count(r['events_q75'])}"])
    return table(headers, rows, align)


def _interarrival_table(df: pd.DataFrame) -> str:
    headers = ["setting", "run", "area", "rate (1/tick)", "true mean (ticks)", "samples", "zeros",
               "from arrival", "sample mean (ticks)", "mean / true", "Weibull shape",
               "Weibull scale (ticks)"]
    rows = []
    for _, r in df.iterrows():
        rows.append([r["setting"], r["run_id"], str(int(r["area"])), ga.rate_label(r["rate"]),
                     ticks(round(r["true_mean"])), count(r["n"]), count(r["n_zero"]),
                     f"{r['from_arrival']:.0%}", ticks(round(r["sample_mean"])), f"{r['bias']:.3f}",
                     f"{r['weibull_shape']:.3f}", ticks(round(r["weibull_scale"]))
                     if not _missing(r["weibull_scale"]) else "–"])
    return table(headers, rows, ["l", "l", "r"] + ["r"] * 9)


def _constants(runs: pd.DataFrame, keys: Sequence[str]) -> list[list[str]]:
    varying = set(ga.varying_columns(runs))
    rows = []
    for name in PARAMETERS:
        if name in runs.columns and name not in varying:
            rows.append([name, value(runs[name].iloc[0])])
    return rows


def render(rep: Report) -> str:
    """The whole report.md of a :class:`~gammaswarm.report.contents.Report`."""
    ds, runs = rep.dataset, rep.dataset.runs
    out: list[str] = []
    out.append(f"# gammaswarm report: `{ds.path}`\n")
    facts = []
    if ds.kind == "sweep":
        m = ds.manifest or {}
        desc = ds.description
        facts.append(f"- sweep{': ' + desc if desc else ''} (`{ds.path}/sweep.toml`)")
        facts.append(f"- {len(runs):,} runs on disk of {m.get('runs_total', '?')}, "
                     f"{runs['point'].nunique()} design points, seed {m.get('seed', '?')}, "
                     f"engine {m.get('engine', '?')}, gammaswarm {m.get('gammaswarm_version', '?')}"
                     f"{'' if m.get('complete') else ' (not complete)'}")
    else:
        facts.append(f"- `gammaswarm run` output: {len(runs):,} runs, seed {value(runs['seed'].iloc[0])}")
    presets = ", ".join(dict.fromkeys(runs["preset"].astype(str))) if "preset" in runs else "?"
    facts.append(f"- preset: {presets}")
    facts.append(f"- varied across design points: {', '.join(f'`{k}`' for k in rep.keys) or 'nothing'}")
    implied = [c for c in ga.varying_columns(runs) if c not in rep.keys]
    if implied:
        facts.append(f"- also varying, determined by the above: {', '.join(f'`{k}`' for k in implied)}")
    facts.append(f"- tables: {', '.join(ds.tables)}")
    facts.append("- environments: " + "; ".join(s.label for s in rep.settings))
    out.append("\n".join(facts) + "\n")
    if rep.notes:
        out.append("**Notes.**\n\n" + "\n".join(f"- {n}" for n in rep.notes) + "\n")

    out.append("## Summary per design point\n")
    out.append("Accuracy: fraction of robots holding the correct area at the end of a run (mean over "
               "runs); fully correct: share of runs with accuracy 1. End tick: the tick a run "
               "stopped at (median, interquartile range, mean); timeouts: runs stopped at "
               "`max_ticks`. Events: events observed per run, summed over robots. Quartiles by "
               "linear interpolation. The same numbers, unrounded: `summary.csv`.\n")
    out.append(summary_table(rep.summary, rep.keys) + "\n")
    out.append(markdown_section(rep))

    out.append("## Fig. 2a/2b: measured interarrival times\n")
    if "interarrival" in rep.sections_skipped:
        out.append(f"Skipped: {rep.sections_skipped['interarrival']}.\n")
    out += _figures_md(rep, "interarrival")
    if rep.interarrival is not None:
        out.append("Weibull fits (`scipy.stats.weibull_min.fit`, location fixed at 0) to the samples "
                   "x > 0: zero samples (an event in the same tick as the arrival or the previous "
                   "event) are left out of the fit, counted in the table and kept in the histogram "
                   "and sample mean. Shape 1 would be the true exponential distribution; "
                   "mean / true < 1: samples biased short. `interarrival.csv` has these numbers.\n")
        out.append(_interarrival_table(rep.interarrival) + "\n")
    elif "interarrival" not in rep.sections_skipped:
        out.append("No samples to show.\n")

    out.append("## Fig. 2c: events observed\n")
    out += _figures_md(rep, "events")

    out.append("## Fig. 3a/3b: accuracy and termination time\n")
    out += _figures_md(rep, "accuracy_time")

    out.append("## Fig. 3c: accuracy over time\n")
    if "accuracy_over_time" in rep.sections_skipped:
        out.append(f"Skipped: {rep.sections_skipped['accuracy_over_time']}.\n")
    out += _figures_md(rep, "accuracy_over_time")

    if rep.scorecard is not None:
        out.append("## Scorecard: every algorithm against dmmd\n")
        out += _figures_md(rep, "scorecard")
        out.append("Δ: mean paired difference (algorithm − dmmd) over the repetitions both ran, "
                   "with its 95% t interval; exposed: events exposed per run; extinct: runs with "
                   "no survivor. The numbers: `scorecard.csv`.\n")
        out.append(scorecard_table_md(rep.scorecard) + "\n")

    consts = _constants(runs, rep.keys)
    if consts:
        out.append("## Parameters shared by all runs\n")
        out.append("<details><summary>" + f"{len(consts)} parameters" + "</summary>\n\n" +
                   table(["parameter", "value"], consts) + "\n\n</details>\n")
    out.append("---\nMade by `gammaswarm report`; figures and columns: `docs/analysis.md`.\n")
    return "\n".join(out)


def _figures_md(rep: Report, kind: str) -> list[str]:
    figs = [f for f in rep.figures if f.kind == kind]
    head = len(figs) > 1
    return [(f"### {f.title}\n\n" if head else "") + f"![{f.title}]({f.file})\n\n{f.caption}\n"
            for f in figs]
