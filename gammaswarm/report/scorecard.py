"""The scorecard of a report: every algorithm against ``dmmd``, scenario by scenario.

A *scenario* is a design point without its algorithm (``gammaswarm.analysis.scorecard``).
For each scenario and algorithm: accuracy, median end tick, median events exposed and
robots lost, and, for every algorithm but the reference, the paired difference against it
(mean over the repetitions both ran, by ``rep``; a t interval). ``sweeps/scorecard.toml``
is made for it; any dataset with several algorithms, ``dmmd`` among them, gets one.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd

from .. import analysis as ga
from . import text as md
from .figures import _figure, _rc, _ticks_fmt, algorithm_color, algorithm_label

__all__ = ["applies", "scorecard_figure", "scorecard_table_md", "REFERENCE"]

REFERENCE = "dmmd"
_PANELS = (("accuracy", "accuracy (mean)", "Δ accuracy"),
           ("end_tick", "end tick (median)", "Δ end tick (mean)"),
           ("exposed", "events exposed (median)", "Δ events exposed (mean)"),
           ("robots_lost", "robots lost (mean)", "Δ robots lost"))


def applies(runs: pd.DataFrame, keys: Sequence[str]) -> bool:
    algs = set(runs["algorithm"])
    return "algorithm" in keys and REFERENCE in algs and len(algs) > 1


def scorecard_figure(table: pd.DataFrame, algorithms: Sequence[str], level: float = 0.95,
                     exposure: str = "events_observed"):
    """Top row: each metric per scenario (rows) and algorithm (markers). Bottom row: the
    paired difference against dmmd with its interval (dmmd itself is the zero line)."""
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FuncFormatter, NullFormatter

    scen = list(dict.fromkeys(table["scenario"]))
    algs = [a for a in algorithms if a in set(table["algorithm"])]
    others = [a for a in algs if a != REFERENCE]
    S = len(scen)
    with _rc():
        fig = _figure(15.0, 2.4 + 0.62 * S * 2)
        axes = fig.subplots(2, len(_PANELS), sharey="row")
        y0 = np.arange(S)[::-1].astype(float)
        for c, (name, top_title, bottom_title) in enumerate(_PANELS):
            ax, bx = axes[0, c], axes[1, c]
            for j, alg in enumerate(algs):
                off = (j - (len(algs) - 1) / 2) * 0.8 / max(len(algs), 1)
                sub = table[table["algorithm"] == alg].set_index("scenario").reindex(scen)
                ax.plot(sub[name], y0 + off, "o", ms=5, color=algorithm_color(alg, algs),
                        label=algorithm_label(alg))
                if alg == REFERENCE:
                    continue
                k = others.index(alg)
                off2 = (k - (len(others) - 1) / 2) * 0.8 / max(len(others), 1)
                d, lo, hi = sub[f"d_{name}"], sub[f"d_{name}_lo"], sub[f"d_{name}_hi"]
                err = np.vstack([(d - lo).to_numpy(), (hi - d).to_numpy()])
                bx.errorbar(d, y0 + off2, xerr=np.where(np.isfinite(err), err, 0), fmt="o", ms=4,
                            capsize=2, lw=1, color=algorithm_color(alg, algs))
            bx.axvline(0, color="0.3", lw=0.8, ls="--")
            ax.set_title(top_title if name != "exposed" else f"{top_title}\n({exposure})")
            bx.set_title(f"{bottom_title} vs {algorithm_label(REFERENCE)}")
            for a in (ax, bx):
                a.grid(axis="x", alpha=0.3)
                a.set_yticks(y0)
                for yy in y0[:-1] - 0.5:
                    a.axhline(yy, color="0.85", lw=0.6)
            if name in ("end_tick", "exposed"):
                ax.set_xscale("log")
                ax.xaxis.set_major_formatter(FuncFormatter(_ticks_fmt))
                ax.xaxis.set_minor_formatter(NullFormatter())
                bx.xaxis.set_major_formatter(FuncFormatter(_ticks_fmt))
            if name == "accuracy":
                ax.set_xlim(-0.03, 1.03)
        axes[0, 0].set_yticklabels(scen)
        axes[1, 0].set_yticklabels(scen)
        handles = [Line2D([], [], marker="o", ls="", color=algorithm_color(a, algs),
                          label=algorithm_label(a)) for a in algs]
        fig.legend(handles=handles, loc="outside lower center", ncol=min(len(algs), 7), frameon=False)
        fig.suptitle(f"Scorecard: every algorithm against {algorithm_label(REFERENCE)} "
                     f"(bottom: paired differences by repetition, {level:.0%} t intervals)")
    return fig


def _ci(r: pd.Series, name: str, fmt) -> str:
    d, lo, hi = r[f"d_{name}"], r[f"d_{name}_lo"], r[f"d_{name}_hi"]
    if md._missing(d):
        return "–"
    if md._missing(lo):
        return fmt(d)
    return f"{fmt(d)} [{fmt(lo)}, {fmt(hi)}]"


def _signed(digits: int):
    return lambda x: f"{x:+.{digits}f}"


def _signed_count(x: float) -> str:
    return f"{x:+,.0f}"


def scorecard_table_md(table: pd.DataFrame) -> str:
    headers = ["scenario", "algorithm", "runs", "accuracy", "Δ accuracy", "end tick (median)",
               "Δ end tick", "exposed (median)", "Δ exposed", "lost (mean)", "Δ lost", "extinct"]
    rows = []
    for _, r in table.iterrows():
        rows.append([r["scenario"], r["algorithm"], str(int(r["runs"])), md.frac(r["accuracy"]),
                     _ci(r, "accuracy", _signed(3)), md.ticks(r["end_tick"]),
                     _ci(r, "end_tick", _signed_count), md.count(r["exposed"]),
                     _ci(r, "exposed", _signed_count), f"{r['robots_lost']:.2f}",
                     _ci(r, "robots_lost", _signed(2)), str(int(r["extinct"]))])
    return md.table(headers, rows, ["l", "l"] + ["r"] * 10)
