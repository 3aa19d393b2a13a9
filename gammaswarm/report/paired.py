"""Paired comparisons in the report: every algorithm against a reference algorithm
(``dmmd`` when present), per setting of the other design keys.

Runs with the same seed and repetition face the same hazard world (docs/model.md,
"Random streams"), so two design points are compared by the mean of their per-repetition
differences (:func:`gammaswarm.analysis.paired_difference`), with the unpaired (Welch)
interval of the same runs beside it. Pairs are formed only between design points whose
world parameters are equal and that share at least two (seed, rep).
"""

from __future__ import annotations

import json
import math
from typing import Sequence

import numpy as np
import pandas as pd

from .. import analysis as ga
from . import text as md
from .contents import Report, Writer

__all__ = ["paired_comparisons", "add_to_report", "markdown_section", "METRICS", "WORLD"]

#: compared metrics, in table order (``events_observed`` only where noisy sensing makes it
#: differ from ``events_exposed``)
METRICS = ("end_tick", "accuracy", "events_exposed", "events_observed")
#: the parameters that make the hazard world (docs/model.md, "Random streams")
WORLD = ("rates", "hazard", "weibull_shape", "rate_changes", "max_ticks")
LEVEL = 0.95


def _metrics(runs: pd.DataFrame) -> list[str]:
    have = [m for m in METRICS if m in runs.columns]
    if "events_exposed" in have and "events_observed" in have:
        if (runs["events_exposed"].astype(float) == runs["events_observed"].astype(float)).all():
            have.remove("events_observed")  # no sensing noise: the same numbers twice
    return have


def _world(row: pd.Series) -> tuple:
    return tuple(str(row[c]) for c in WORLD if c in row.index)


def paired_comparisons(runs: pd.DataFrame, keys: Sequence[str], reference: str | None = None,
                       metrics: Sequence[str] | None = None,
                       level: float = LEVEL) -> tuple[pd.DataFrame | None, str | None]:
    """Each algorithm against ``reference`` (default ``dmmd`` if present, else the first
    algorithm), within each combination of the design ``keys`` other than ``algorithm``.

    Returns ``(table, None)``, one row per comparison and metric: the other keys,
    ``algorithm``, ``reference``, ``metric``, ``pairs``, ``mean``, ``mean_reference``,
    ``diff`` (algorithm − reference), ``ci_lo``, ``ci_hi`` (paired), ``unpaired_lo``,
    ``unpaired_hi``, ``width_ratio`` (paired / unpaired width); or ``(None, reason)`` when
    nothing can be paired.
    """
    if "algorithm" not in keys:
        return None, "the design points do not differ in algorithm"
    algorithms = ga.algorithm_order(runs["algorithm"])
    ref = reference or ("dmmd" if "dmmd" in algorithms else algorithms[0])
    if ref not in algorithms:
        raise ga.DatasetError(f"reference algorithm {ref!r} is not in the dataset")
    metrics = list(metrics) if metrics is not None else _metrics(runs)
    others = [k for k in keys if k != "algorithm"]
    rows, unpaired_worlds = [], 0
    groups = runs.groupby(others, sort=False, dropna=False) if others else [((), runs)]
    for values, group in groups:
        values = values if isinstance(values, tuple) else (values,)
        points = group.groupby("algorithm", sort=False)["point"].unique()
        if ref not in points.index or len(points[ref]) != 1:
            continue
        p_ref = int(points[ref][0])
        first = group.groupby("point").first()
        for alg in algorithms:
            if alg == ref or alg not in points.index or len(points[alg]) != 1:
                continue
            p_alg = int(points[alg][0])
            if _world(first.loc[p_alg]) != _world(first.loc[p_ref]):
                unpaired_worlds += 1
                continue
            for metric in metrics:
                try:
                    r = ga.paired_difference(group, metric, {"point": p_alg}, {"point": p_ref}, level=level)
                except ga.DatasetError:  # fewer than 2 pairs with a value (e.g. no correct area)
                    continue
                row = dict(zip(others, values))
                row.update({"algorithm": alg, "reference": ref, "metric": metric, "pairs": r["n"],
                            "mean": r["mean_a"], "mean_reference": r["mean_b"], "diff": r["diff"],
                            "ci_lo": r["ci_lo"], "ci_hi": r["ci_hi"], "unpaired_lo": r["unpaired_lo"],
                            "unpaired_hi": r["unpaired_hi"], "width_ratio": r["width_ratio"]})
                rows.append(row)
    if not rows:
        why = (f"no pair of design points shares its hazard world ({unpaired_worlds} comparisons "
               f"differ in {', '.join(WORLD)})" if unpaired_worlds else
               f"no algorithm has at least 2 runs with the same seed and rep as {ref} in the same setting")
        return None, why
    return pd.DataFrame(rows), None


def add_to_report(rep: Report, w: Writer) -> None:
    """The report's hook: compute the comparisons, write ``paired.csv``, keep the table in
    ``rep.paired`` (or the reason in ``rep.sections_skipped["paired"]``)."""
    table, why = paired_comparisons(rep.dataset.runs, rep.keys)
    if table is None:
        rep.sections_skipped["paired"] = why
        return
    rep.paired = table
    rep.tables.append(w.csv(table, "paired.csv"))


def as_json(rep: Report):
    table = getattr(rep, "paired", None)
    return None if table is None else json.loads(table.to_json(orient="records"))


def _num(metric: str, x: float, sign: bool = False) -> str:
    if x is None or not np.isfinite(x):
        return "–"
    digits = 3 if metric == "accuracy" else 0
    if round(x, digits) == 0:
        x = 0.0  # no "-0"
    return f"{x:{'+' if sign and x else ''},.{digits}f}"


def markdown_section(rep: Report) -> str:
    """The "Paired comparisons" section of report.md ("" when the report has none)."""
    table = getattr(rep, "paired", None)
    if table is None:
        why = rep.sections_skipped.get("paired")
        return "" if why is None else f"## Paired comparisons\n\nSkipped: {why}.\n"
    ref = str(table["reference"].iloc[0])
    others = [k for k in rep.keys if k != "algorithm"]
    pct = f"{LEVEL:.0%}"
    intro = (f"## Paired comparisons against {ref}\n\n"
             f"Runs with the same seed and repetition face the same hazard world, so each "
             f"algorithm is compared with {ref} run by run: difference = mean over repetitions "
             f"of (algorithm − {ref}), with the {pct} Student-t interval of those differences "
             f"(paired) and, for comparison, the Welch interval of the same runs taken as "
             f"independent (unpaired). Width ratio = paired width / unpaired width: below 1 the "
             f"shared world made the comparison sharper; near 1 the robots' own randomness "
             f"dominates. Only design points with the same world parameters "
             f"({', '.join(f'`{c}`' for c in WORLD)}) are paired. Events: events exposed to "
             f"(`events_exposed`; `events_observed` too where sensing noise makes them "
             f"differ). The same numbers, unrounded: `paired.csv`.\n")
    headers = [*others, "algorithm", "metric", "pairs", "mean", f"{ref} mean", "difference",
               f"paired {pct} CI", f"unpaired {pct} CI", "width ratio"]
    rows = []
    for _, r in table.iterrows():
        m = r["metric"]
        rows.append([md.value(r[k]) for k in others] + [
            str(r["algorithm"]), m, str(int(r["pairs"])), _num(m, r["mean"]),
            _num(m, r["mean_reference"]), _num(m, r["diff"], sign=True),
            f"{_num(m, r['ci_lo'], True)} … {_num(m, r['ci_hi'], True)}",
            f"{_num(m, r['unpaired_lo'], True)} … {_num(m, r['unpaired_hi'], True)}",
            "–" if math.isnan(r["width_ratio"]) else f"{r['width_ratio']:.2f}"])
    align = ["l"] * (len(others) + 2) + ["r"] * 7
    return intro + "\n" + md.table(headers, rows, align) + "\n"
