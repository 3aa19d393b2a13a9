"""The follow-up study of docs/extensions.md, "Composite options: does a longer visit
rescue the interarrival estimator per cue?"

    PYTHONPATH=. python sweeps/cues_tobs_study.py [--reps 64] [--out results/cues_tobs_study]

The worlds, splits and weights of ``sweeps/cues_study.py`` (two cues, weights 1 and 2;
easy and difficult; agreeing and conflicting cues; area 0 correct), per-cue robots only
(``cue_rates``, ``cue_weights``), with the paper's interarrival estimator and with
``exposure``, over ``obs_factor`` (t_obs = obs_factor x the upper end of the all-ones
interval) from 1 to 32. dmmd, preset paper, 50 robots, 10^7 ticks, consensus; every point
with seed 1 (paired by rep).

What is measured per point: accuracy against the weighted answer, the share of robots
wrong, median end tick, timeouts, median events observed, the median of the runs'
``mean_t_obs``, and from the robots table at the end each (area, cue)'s estimated mean gap
b/a against the true 1/lambda (the median over the robots of a run, then over the runs).
Runs and beliefs are kept in ``--out`` (a rerun with the same reps reuses them); the
figure and the tables go to docs/figures/cues/. Progress is printed per point.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from sweeps.cues_study import (
    BASE,
    HAZARDS,
    SPLITS,
    WEIGHTS,
    arguments,
    cue_rates,
    markdown,
    outcomes,
    run_points,
    save,
)

OBS_FACTORS = (1, 2, 4, 8, 16, 32)
ESTIMATORS = ("interarrival", "exposure")
KEYS = ["env_h", "split", "estimator", "obs_factor"]
KEEP = ["rep", "end_tick", "reason", "frac_0", "frac_1", "events_observed", "mean_t_obs"]


def points():
    for env in HAZARDS:
        for split in SPLITS:
            for estimator in ESTIMATORS:
                for factor in OBS_FACTORS:
                    yield (dict(env_h=env, split=split, estimator=estimator, obs_factor=factor),
                           dict(cue_rates=cue_rates(env, split), cue_weights=WEIGHTS,
                                estimator=estimator, obs_factor=float(factor)))


def _collect(tag: dict, over: dict, res) -> tuple[pd.DataFrame, list[dict]]:
    rb = res.robots
    beliefs = []
    for k in range(2):
        for c in range(2):
            per_run = (rb[f"b_{k}_{c}"] / rb[f"a_{k}_{c}"]).groupby(rb["rep"]).median()
            true_gap = 1 / over["cue_rates"][k][c]
            beliefs.append(dict(tag, area=k, cue=c, true_gap=true_gap, est_gap=float(per_run.median()),
                                ratio=float(per_run.median()) / true_gap))
    return res.runs[KEEP].assign(**tag), beliefs


def run(reps: int, out: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    return run_points(list(points()), reps, out, KEYS, _collect)


def summary(runs: pd.DataFrame, beliefs: pd.DataFrame) -> pd.DataFrame:
    """One row per point; ``gap_ratio_*``: estimated / true mean gap over the four
    (area, cue) units (median, and the smallest: the rarest cue's)."""
    g = runs.groupby(KEYS, sort=False)
    s = outcomes(g)
    s["median_t_obs"] = g["mean_t_obs"].median()
    gb = beliefs.groupby(KEYS, sort=False)["ratio"]
    s["gap_ratio_median"] = gb.median()
    s["gap_ratio_min"] = gb.min()
    return s.reset_index()


def figure(s: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(17, 4.2))
    colours = dict(zip([(e, sp) for e in HAZARDS for sp in SPLITS], ("tab:blue", "tab:orange", "tab:green", "tab:red")))
    panels = (("accuracy", "accuracy (weighted answer: area 0)", False),
              ("wrong", "share of robots on the wrong area", False),
              ("median_end", "median end tick", True),
              ("gap_ratio_median", "estimated / true mean gap\n(median of the four (area, cue) units)", True))
    for (env, split), colour in colours.items():
        for est, style in (("interarrival", "-"), ("exposure", "--")):
            sub = s[(s.env_h == env) & (s.split == split) & (s.estimator == est)].sort_values("obs_factor")
            for ax, (col, _, _) in zip(axes, panels):
                ax.plot(sub.obs_factor, sub[col], style, color=colour, marker="o", ms=3,
                        label=f"{env}, {split}, {est}")
    for ax, (_, title, log) in zip(axes, panels):
        ax.set_xscale("log", base=2)
        ax.set_xticks(OBS_FACTORS, [str(f) for f in OBS_FACTORS])
        ax.set_xlabel("obs_factor (paper: 2)")
        ax.set_title(title, fontsize=10)
        if log:
            ax.set_yscale("log")
    axes[2].axhline(BASE["max_ticks"], color="grey", lw=0.8, ls=":")
    axes[3].axhline(1.0, color="k", lw=0.8)
    save(fig, axes[0], path, bottom=0.12)


def main(argv: list[str]) -> int:
    a = arguments(argv, __doc__, "results/cues_tobs_study")
    runs, beliefs = run(a.reps, a.out)
    s = summary(runs, beliefs)
    s.to_csv(a.figures / "tobs_summary.csv", index=False)
    (a.figures / "tobs_summary.md").write_text(markdown(s) + "\n")
    figure(s, a.figures / "cues_tobs_study.png")
    print(markdown(s))
    return 0


if __name__ == "__main__":
    np.seterr(divide="ignore")
    sys.exit(main(sys.argv[1:]))
