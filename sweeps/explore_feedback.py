"""The studies of docs/extensions.md, "Exploration and feedback" (issue 22).

    PYTHONPATH=. python sweeps/explore_feedback.py [--reps 64] [--out results/explore_feedback]

1. ``explore_visits`` in {0, 1, 2, 4, 8, 16} x dmmd, dmmd_sharing, dmmd_high_prior x easy,
   difficult x consensus, opinion termination; and the Weibull beta = 0.5 world (both
   environments, consensus). Median end tick, median events observed, accuracy, and the
   paired (same rep = same hazard history and robot streams) median changes against
   explore_visits = 0.
2. ``feedback_prob`` in {1, .75, .5, .25} x ``feedback_delay`` in {0, 1e4, 1e5, 1e6} for
   dmmd, dmmd_sharing and baseline in both environments (consensus).

Every point runs with seed 1 and point 0, so repetition r of every point faces the same
hazard history and the same robot streams (paired by seed). Preset ``paper``, 50 robots,
10^7 ticks, as the other studies of docs/extensions.md. Runs tables are kept in
``--out`` (one CSV per study; a rerun with the same reps reuses them); the figures and
tables go to docs/figures/explore/. Progress is printed per point.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

import gammaswarm as gs

BASE = dict(preset="paper", n_robots=50, max_ticks=10_000_000)
EXPLORE = [0, 1, 2, 4, 8, 16]
DMMD = ["dmmd", "dmmd_sharing", "dmmd_high_prior"]
PROBS = [1.0, 0.75, 0.5, 0.25]
DELAYS = [0, 10_000, 100_000, 1_000_000]
FEEDBACK_ALGS = ["dmmd", "dmmd_sharing", "baseline"]
KEEP = ["algorithm", "env", "termination", "hazard", "weibull_shape", "explore_visits",
        "feedback_prob", "feedback_delay", "rep", "end_tick", "reason", "accuracy",
        "events_observed", "events_exposed", "feedback_lost", "feedback_pending",
        "visits_0", "visits_1"]


def points_explore():
    for world in ("poisson", "weibull"):
        for env in ("easy", "difficult"):
            for term in (("consensus", "opinion") if world == "poisson" else ("consensus",)):
                for alg in DMMD:
                    for e in EXPLORE:
                        extra = dict(hazard="weibull", weibull_shape=0.5) if world == "weibull" else {}
                        yield dict(algorithm=alg, env=env, termination=term, explore_visits=e, **extra)


def points_feedback():
    for env in ("easy", "difficult"):
        for alg in FEEDBACK_ALGS:
            for p in PROBS:
                for d in DELAYS:
                    yield dict(algorithm=alg, env=env, termination="consensus", feedback_prob=p,
                               feedback_delay=d)


def run(points, reps: int, path: Path) -> pd.DataFrame:
    if path.exists():
        old = pd.read_csv(path)
        if old.groupby(["algorithm", "env", "termination", "hazard", "explore_visits",
                        "feedback_prob", "feedback_delay"]).size().min() == reps:
            print(f"{path}: reused", flush=True)
            return old
    pts = list(points)
    parts = []
    t0 = time.time()
    for j, pt in enumerate(pts):
        t = time.time()
        res = gs.simulate(BASE | pt, reps=reps, seed=1)
        parts.append(res.runs[KEEP])
        print(f"[{j + 1}/{len(pts)}] {pt} {time.time() - t:.1f}s (total {time.time() - t0:.0f}s)",
              flush=True)
    df = pd.concat(parts, ignore_index=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(path, index=False)
    return df


def world_name(row) -> str:
    return "weibull0.5" if row["hazard"] == "weibull" else "poisson"


def summary_explore(df: pd.DataFrame) -> pd.DataFrame:
    df = df.copy()
    df["world"] = np.where(df.hazard == "weibull", "weibull0.5", "poisson")
    keys = ["world", "env", "termination", "algorithm"]
    zero = df[df.explore_visits == 0].set_index(keys + ["rep"])
    rows = []
    for (w, env, term, alg, e), g in df.groupby(keys + ["explore_visits"]):
        z = zero.loc[(w, env, term, alg)].loc[g.rep]
        rows.append(dict(world=w, env=env, termination=term, algorithm=alg, explore_visits=e,
                         reps=len(g), accuracy=g.accuracy.mean(), timeouts=int((g.reason == "timeout").sum()),
                         median_end_tick=g.end_tick.median(), median_events=g.events_observed.median(),
                         paired_end_ratio=float(np.median(g.end_tick.to_numpy() / z.end_tick.to_numpy())),
                         paired_events_ratio=float(np.median(g.events_observed.to_numpy()
                                                             / z.events_observed.to_numpy())),
                         paired_accuracy_diff=float(np.mean(g.accuracy.to_numpy() - z.accuracy.to_numpy()))))
    return pd.DataFrame(rows)


def summary_feedback(df: pd.DataFrame) -> pd.DataFrame:
    keys = ["env", "algorithm"]
    ref = df[(df.feedback_prob == 1) & (df.feedback_delay == 0)].set_index(keys + ["rep"])
    rows = []
    for (env, alg, p, d), g in df.groupby(keys + ["feedback_prob", "feedback_delay"]):
        z = ref.loc[(env, alg)].loc[g.rep]
        rows.append(dict(env=env, algorithm=alg, feedback_prob=p, feedback_delay=d, reps=len(g),
                         accuracy=g.accuracy.mean(), timeouts=int((g.reason == "timeout").sum()),
                         median_end_tick=g.end_tick.median(), median_events=g.events_observed.median(),
                         paired_end_ratio=float(np.median(g.end_tick.to_numpy() / z.end_tick.to_numpy())),
                         paired_accuracy_diff=float(np.mean(g.accuracy.to_numpy() - z.accuracy.to_numpy())),
                         lost_share=g.feedback_lost.sum() / max(1, (g.visits_0 + g.visits_1).sum()),
                         median_pending=g.feedback_pending.median()))
    return pd.DataFrame(rows)


def plot_explore(s: pd.DataFrame, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("poisson", "easy", "consensus"), ("poisson", "easy", "opinion"),
              ("poisson", "difficult", "consensus"), ("poisson", "difficult", "opinion"),
              ("weibull0.5", "easy", "consensus"), ("weibull0.5", "difficult", "consensus")]
    metrics = [("median_end_tick", "median end tick"), ("median_events", "median events observed"),
               ("accuracy", "accuracy")]
    fig, axes = plt.subplots(len(metrics), len(panels), figsize=(18, 8.5), sharex=True)
    xs = np.arange(len(EXPLORE))
    for c, (w, env, term) in enumerate(panels):
        for alg, marker in zip(DMMD, "osd"):
            g = s[(s.world == w) & (s.env == env) & (s.termination == term) & (s.algorithm == alg)]
            g = g.set_index("explore_visits").loc[EXPLORE]
            for r, (m, label) in enumerate(metrics):
                axes[r, c].plot(xs, g[m], marker=marker, label=alg)
        axes[0, c].set_title(f"{w} {env}, {term}", fontsize=9)
        for r, (m, label) in enumerate(metrics):
            if m != "accuracy":
                axes[r, c].set_yscale("log")
            else:
                axes[r, c].set_ylim(0, 1.05)
            if c == 0:
                axes[r, c].set_ylabel(label)
        axes[-1, c].set_xticks(xs, [str(e) for e in EXPLORE])
        axes[-1, c].set_xlabel("explore_visits")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Exploration phase: time, exposure and accuracy against explore_visits "
                 "(preset paper, 50 robots, same hazard histories for every point)")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def plot_feedback(s: pd.DataFrame, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = [(env, alg) for env in ("easy", "difficult") for alg in FEEDBACK_ALGS]
    fig, axes = plt.subplots(2, len(cols), figsize=(18, 6.5), sharex=True)
    xs = np.arange(len(DELAYS))
    for c, (env, alg) in enumerate(cols):
        for p in PROBS:
            g = s[(s.env == env) & (s.algorithm == alg) & (s.feedback_prob == p)]
            g = g.set_index("feedback_delay").loc[DELAYS]
            axes[0, c].plot(xs, g.accuracy, marker="o", label=f"p = {p:g}")
            axes[1, c].plot(xs, g.median_end_tick, marker="o", label=f"p = {p:g}")
        axes[0, c].set_title(f"{alg}, {env}", fontsize=9)
        axes[0, c].set_ylim(0, 1.05)
        axes[1, c].set_yscale("log")
        axes[1, c].set_xticks(xs, ["0", "1e4", "1e5", "1e6"])
        axes[1, c].set_xlabel("feedback_delay")
    axes[0, 0].set_ylabel("accuracy")
    axes[1, 0].set_ylabel("median end tick")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Sparse and delayed feedback (preset paper, 50 robots, consensus)")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=64)
    ap.add_argument("--out", type=Path, default=Path("results/explore_feedback"))
    ap.add_argument("--figures", type=Path, default=Path("docs/figures/explore"))
    ap.add_argument("--only", choices=["explore", "feedback"], default=None)
    a = ap.parse_args(argv)
    a.figures.mkdir(parents=True, exist_ok=True)
    pd.set_option("display.width", 250)
    if a.only in (None, "explore"):
        s = summary_explore(run(points_explore(), a.reps, a.out / "explore.csv"))
        s.to_csv(a.figures / "explore.csv", index=False, float_format="%.4g")
        plot_explore(s, a.figures / "explore.png")
        print(s.to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    if a.only in (None, "feedback"):
        s = summary_feedback(run(points_feedback(), a.reps, a.out / "feedback.csv"))
        s.to_csv(a.figures / "feedback.csv", index=False, float_format="%.4g")
        plot_feedback(s, a.figures / "feedback.png")
        print(s.to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
