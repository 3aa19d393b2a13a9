"""The study of docs/extensions.md, "Composite options: multi-cue areas" (issue 23, part 1).

    PYTHONPATH=. python sweeps/cues_study.py [--reps 64] [--out results/cues_study]

Two cues, weights 1 and 2, so an area's hazard is h_k = lambda_k0 + 2 lambda_k1. The
weighted hazards are the paper's environments: easy h = (1/20000, 1/10000), difficult
h = (1/20000, 1/15000); area 0 is correct. Two splits of each area's hazard into cues:

* agree: lambda_k = (h_k / 2, h_k / 4); both cues rank the areas alike (each 2:1 or 4:3);
* conflict: area 0 = (0.9 h_0, 0.05 h_0), area 1 = (0.1 h_1, 0.45 h_1): cue 0 favours
  area 1 (4.5:1 easy, 3.4:1 difficult), cue 1 area 0 (1:18, 1:12), and the unweighted
  totals (0.95 h_0 against 0.55 h_1) favour area 0 weakly in the easy world and area 1
  in the difficult one.

Each is run with robots that hold a belief per cue and compare moment-matched weighted
intervals (``cue_rates``, ``cue_weights``) and with robots that pool all events as one
cue: ``rates`` = the unweighted totals (the same events, the superposition of the cues;
their accuracy is read against the weighted answer, area 0). Both estimators: the
paper's interarrival (biased short, claim 5) and exposure (the exact update). dmmd,
preset paper, 50 robots, 10^7 ticks, consensus; every point with seed 1 (paired by rep).

What is measured: accuracy against the weighted answer, median end tick, timeouts,
median events observed, and, from the robots table at the end, each (area, cue)'s
estimated mean interarrival b/a against the true 1/lambda (the short bias per cue) and the
estimated weighted hazard ratio h_1 / h_0 (robots' medians). Runs and robots tables are
kept in ``--out`` (a rerun with the same reps reuses them); the figure and the tables go
to docs/figures/cues/. Progress is printed per point.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

import gammaswarm as gs

BASE = dict(algorithm="dmmd", preset="paper", n_robots=50, max_ticks=10_000_000, termination="consensus")
HAZARDS = {"easy": (1 / 20000, 1 / 10000), "difficult": (1 / 20000, 1 / 15000)}
WEIGHTS = [1.0, 2.0]
SPLITS = {"agree": ((0.5, 0.25), (0.5, 0.25)), "conflict": ((0.9, 0.05), (0.1, 0.45))}
KEEP = ["env_h", "split", "belief", "estimator", "rep", "end_tick", "reason", "frac_0", "frac_1",
        "frac_undecided", "events_observed"]


def cue_rates(env: str, split: str) -> list:
    """Area k's cue rates: the split's fractions of h_k, cue 1 divided by its weight 2."""
    return [[f0 * h, f1 * h] for h, (f0, f1) in zip(HAZARDS[env], SPLITS[split])]


def points():
    for env in HAZARDS:
        for split in SPLITS:
            for estimator in ("interarrival", "exposure"):
                rows = cue_rates(env, split)
                yield dict(env_h=env, split=split, belief="cues", estimator=estimator), \
                    dict(cue_rates=rows, cue_weights=WEIGHTS, estimator=estimator)
                yield dict(env_h=env, split=split, belief="pooled", estimator=estimator), \
                    dict(rates=[sum(r) for r in rows], estimator=estimator)


def run_points(pts: list, reps: int, out: Path, keys: list[str], collect) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Run each ``(tag, overrides)`` point (``reps`` repetitions, seed 1, robots table);
    ``collect(tag, overrides, result)`` gives its runs rows and its belief rows. Both
    tables are kept in ``out`` (runs.csv, beliefs.csv) and reused when they hold every
    point with ``reps`` repetitions."""
    runs_path, bias_path = out / "runs.csv", out / "beliefs.csv"
    if runs_path.exists() and bias_path.exists():
        old = pd.read_csv(runs_path)
        sizes = old.groupby(keys).size()
        if len(sizes) == len(pts) and sizes.min() == reps:
            print(f"{runs_path}: reused", flush=True)
            return old, pd.read_csv(bias_path)
    runs, beliefs = [], []
    t0 = time.time()
    for j, (tag, over) in enumerate(pts):
        t = time.time()
        rows, more = collect(tag, over, gs.simulate(BASE | over, reps=reps, seed=1, robots=True))
        runs.append(rows)
        beliefs += more
        print(f"[{j + 1}/{len(pts)}] {tag} {time.time() - t:.1f}s (total {time.time() - t0:.0f}s)",
              flush=True)
    out.mkdir(parents=True, exist_ok=True)
    r, b = pd.concat(runs, ignore_index=True), pd.DataFrame(beliefs)
    r.to_csv(runs_path, index=False)
    b.to_csv(bias_path, index=False)
    return r, b


def _collect(tag: dict, over: dict, res) -> tuple[pd.DataFrame, list[dict]]:
    beliefs = []
    rb = res.robots
    if tag["belief"] == "cues":  # per (area, cue): the robots' estimated mean gap b/a
        for k in range(2):
            for c in range(2):
                est = rb[f"b_{k}_{c}"] / rb[f"a_{k}_{c}"]
                beliefs.append(dict(tag, area=k, cue=c, true_gap=1 / over["cue_rates"][k][c],
                                    est_gap=float(est.median())))
        lam = {(k, c): rb[f"a_{k}_{c}"] / rb[f"b_{k}_{c}"] for k in range(2) for c in range(2)}
        ratio = (lam[1, 0] + 2 * lam[1, 1]) / (lam[0, 0] + 2 * lam[0, 1])
    else:
        for k in range(2):
            est = rb[f"b_{k}"] / rb[f"a_{k}"]
            beliefs.append(dict(tag, area=k, cue=-1, true_gap=1 / over["rates"][k],
                                est_gap=float(est.median())))
        ratio = rb["a_1"] / rb["b_1"] / (rb["a_0"] / rb["b_0"])
    beliefs.append(dict(tag, area=-1, cue=-1, true_gap=np.nan, est_gap=np.nan,
                        hazard_ratio=float(ratio.median())))
    return res.runs.assign(**tag)[KEEP], beliefs


def run(reps: int, out: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    return run_points(list(points()), reps, out, ["env_h", "split", "belief", "estimator"], _collect)


def outcomes(g) -> pd.DataFrame:
    """Per group of runs: accuracy against area 0, the share wrong, median end tick,
    timeouts and median events observed."""
    return pd.DataFrame({
        "accuracy": g["frac_0"].mean(),
        "wrong": g["frac_1"].mean(),
        "median_end": g["end_tick"].median(),
        "timeouts": g["reason"].apply(lambda x: int((x == "timeout").sum())),
        "median_events": g["events_observed"].median(),
    })


def summary(runs: pd.DataFrame, beliefs: pd.DataFrame) -> pd.DataFrame:
    """One row per point: accuracy against the weighted answer (area 0), median end tick,
    timeouts, median events, and the robots' median estimated h_1 / h_0 (true: 2 or 4/3)."""
    keys = ["env_h", "split", "belief", "estimator"]
    s = outcomes(runs.groupby(keys, sort=False))
    ratio = beliefs[beliefs["area"] == -1].set_index(keys)["hazard_ratio"]
    s["est_h1_over_h0"] = ratio
    s["true_h1_over_h0"] = [HAZARDS[e][1] / HAZARDS[e][0] for e, *_ in s.index]
    return s.reset_index()


def markdown(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, row in df.iterrows():
        cells = []
        for c in cols:
            v = row[c]
            if isinstance(v, float):
                cells.append(f"{v:.3g}" if abs(v) < 1e4 else f"{v:.2e}")
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def figure(s: pd.DataFrame, beliefs: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    cases = [(e, sp) for e in HAZARDS for sp in SPLITS]
    x = np.arange(len(cases))
    variants = [("cues", "interarrival"), ("cues", "exposure"), ("pooled", "interarrival"),
                ("pooled", "exposure")]
    width = 0.2
    for j, (belief, est) in enumerate(variants):
        sub = s[(s.belief == belief) & (s.estimator == est)].set_index(["env_h", "split"])
        acc = [sub.loc[c, "accuracy"] for c in cases]
        end = [sub.loc[c, "median_end"] for c in cases]
        label = f"{'per-cue, matched' if belief == 'cues' else 'pooled as one cue'}, {est}"
        axes[0].bar(x + (j - 1.5) * width, acc, width, label=label)
        axes[1].bar(x + (j - 1.5) * width, end, width, label=label)
    for ax, title in ((axes[0], "accuracy (weighted answer: area 0)"), (axes[1], "median end tick")):
        ax.set_xticks(x, [f"{e}\n{sp}" for e, sp in cases])
        ax.set_title(title)
    axes[1].axhline(BASE["max_ticks"], color="grey", lw=0.8, ls=":")
    axes[1].text(0.02, BASE["max_ticks"] * 1.01, "cap (timeouts)", fontsize=7, color="grey",
                 transform=axes[1].get_yaxis_transform())
    # the short bias per cue: estimated / true mean gap, per-cue robots, interarrival vs exposure
    b = beliefs[(beliefs.belief == "cues") & (beliefs.area >= 0)].copy()
    b["ratio"] = b["est_gap"] / b["true_gap"]
    labels = []
    for j, est in enumerate(("interarrival", "exposure")):
        sub = b[b.estimator == est]
        keys = list(zip(sub.env_h, sub.split, sub.area, sub.cue))
        labels = [f"{e[0]} {sp[:4]} k{k}c{c}" for e, sp, k, c in keys]
        axes[2].bar(np.arange(len(sub)) + (j - 0.5) * 0.4, sub["ratio"], 0.4, label=est)
    pooled = beliefs[(beliefs.belief == "pooled") & (beliefs.area >= 0) & (beliefs.estimator == "interarrival")]
    axes[2].axhline(float((pooled.est_gap / pooled.true_gap).median()), color="tab:green", lw=1, ls="--",
                    label="pooled as one cue, interarrival (median)")
    axes[2].set_xticks(np.arange(len(labels)), labels, rotation=90, fontsize=7)
    axes[2].axhline(1.0, color="k", lw=0.8)
    axes[2].set_yscale("log")
    axes[2].set_title("per-cue belief: estimated / true mean gap\n(robots' median at the end; k area, c cue)",
                      fontsize=10)
    axes[2].legend(fontsize=7, loc="lower right")
    save(fig, axes[0], path, bottom=0.07)


def save(fig, legend_of, path: Path, bottom: float) -> None:
    """The figure with ``legend_of``'s legend below its panels, written to ``path``."""
    import matplotlib.pyplot as plt

    handles, names = legend_of.get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, bottom, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def arguments(argv: list[str], doc: str, out: str):
    """A study's options: ``--reps``, ``--out`` (its runs, reused), ``--figures``."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--reps", type=int, default=64)
    ap.add_argument("--out", type=Path, default=Path(out))
    ap.add_argument("--figures", type=Path, default=Path("docs/figures/cues"))
    a = ap.parse_args(argv)
    a.figures.mkdir(parents=True, exist_ok=True)
    return a


def main(argv: list[str]) -> int:
    a = arguments(argv, __doc__, "results/cues_study")
    runs, beliefs = run(a.reps, a.out)
    s = summary(runs, beliefs)
    s.to_csv(a.figures / "summary.csv", index=False)
    b = beliefs[beliefs.area >= 0][["env_h", "split", "belief", "estimator", "area", "cue", "true_gap",
                                    "est_gap"]]
    b = b.assign(ratio=b.est_gap / b.true_gap)
    b.to_csv(a.figures / "beliefs.csv", index=False)
    (a.figures / "summary.md").write_text(markdown(s) + "\n\n" + markdown(b) + "\n")
    figure(s, beliefs, a.figures / "cues_study.png")
    print(markdown(s))
    print()
    print(markdown(b))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
