"""The study of docs/extensions.md, "Composite options", "Bandits over paths" (issue 23).

    PYTHONPATH=. python sweeps/paths_study.py [--reps 48] [--out results/paths_study]

Layered graphs of two layers of n segments (n = 2: the diamond, 4 paths; n = 3: the
3 x 3 graph, 9 paths; n = 4 and 5: 16 and 25 paths): a path takes one segment of each
layer, so it has two segments and its hazard is the sum of their rates. Each layer has
one safe segment (rate 1/100) and riskier ones: the second 1/40 (``easy``: the correct
path [0, n] has hazard 0.02, the runners-up 0.035) or 1/60 (``difficult``: 0.0267), the
others 1/25, 1/20, 1/16.

Each graph runs twice for each algorithm (dmmd, baseline):

* ``shared``: ``paths``, beliefs per segment shared by every path holding it;
* ``independent``: the n-area problem, one area per path with the path's total rate (the
  engine's ordinary areas), so nothing learned about one path says anything of another.

Time is the scaled-down one of tests/scenarios.py (rates ~1/50 per tick, prior (2, 10),
time_scale 10, obs_factor 6) with 20 robots, the ``paper`` reading (full posterior,
vote adoption, t_diss from the opinion's interval) and consensus termination within
400,000 ticks. Every point runs with seed 1 and point 0, so repetition r of every point
draws the same robot streams. Runs tables go to ``--out`` (a rerun with the same reps
reuses them); the table and the figure to docs/figures/paths/. Progress per point.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import pandas as pd

import gammaswarm as gs

SAFE, SECOND, OTHERS = 1 / 100, {"easy": 1 / 40, "difficult": 1 / 60}, [1 / 25, 1 / 20, 1 / 16]
BASE = dict(n_robots=20, travel_ticks=5, init_wait_max=20, prior_a=2.0, prior_b=10.0, time_scale=10.0,
            c_diss=100.0, t_diss_max=50, obs_factor=6.0, warmup_samples=8, record_every=10_000,
            termination="consensus", max_ticks=400_000, ci_window=0, vote_adopt=True,
            diss_width="opinion")
SIZES = [2, 3, 4, 5]
ALGS = ["dmmd", "baseline"]
KEEP = ["rep", "end_tick", "reason", "accuracy", "events_observed", "mean_t_obs", "n_options", "n_areas"]
FIG = Path(__file__).resolve().parent.parent / "docs" / "figures" / "paths"


def layered(n: int, env: str) -> tuple[list, list]:
    """(segment rates, paths) of two layers of n segments: segment j of layer L is L*n + j."""
    layer = [SAFE, SECOND[env]] + OTHERS[:n - 2]
    rates = layer + layer
    paths = [[a, n + b] for a in range(n) for b in range(n)]
    return rates, paths


def points():
    for env in SECOND:
        for n in SIZES:
            rates, paths = layered(n, env)
            totals = [sum(rates[k] for k in p) for p in paths]
            for alg in ALGS:
                extra = dict(base_t_obs=5.0) if alg == "baseline" else {}
                label = dict(env=env, n=n, alg=alg)
                yield label | dict(mode="shared"), BASE | extra | dict(algorithm=alg, rates=rates, paths=paths)
                yield label | dict(mode="independent"), BASE | extra | dict(algorithm=alg, rates=totals)


def run(reps: int, path: Path) -> pd.DataFrame:
    if path.exists():
        old = pd.read_csv(path)
        if old.groupby(["env", "n", "mode", "alg"]).size().min() == reps:
            print(f"{path}: reused", flush=True)
            return old
    pts = list(points())
    parts, t0 = [], time.time()
    for j, (label, cfg) in enumerate(pts):
        t = time.time()
        res = gs.simulate(cfg, reps=reps, seed=1)
        df = res.runs[KEEP].copy()
        for k, v in label.items():
            df[k] = v
        parts.append(df)
        print(f"[{j + 1}/{len(pts)}] {label} {time.time() - t:.1f}s (total {time.time() - t0:.0f}s)", flush=True)
    df = pd.concat(parts, ignore_index=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(path, index=False)
    return df


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (env, alg, n, mode), g in df.groupby(["env", "alg", "n", "mode"], sort=False):
        rows.append(dict(env=env, algorithm=alg, paths=n * n, segments=2 * n, mode=mode, reps=len(g),
                         median_end_tick=float(g.end_tick.median()),
                         timeouts=int((g.reason == "timeout").sum()),
                         accuracy=round(float(g.accuracy.mean()), 3),
                         median_events=float(g.events_observed.median()),
                         # a path visit measures each segment for its own t_obs
                         mean_t_obs=round(float(g.mean_t_obs.mean()), 1)))
    out = pd.DataFrame(rows)
    # what sharing buys: the independent problem's median time and events over the shared one's
    for key in ("median_end_tick", "median_events"):
        ratio = []
        for _, r in out.iterrows():
            other = out[(out.env == r.env) & (out.algorithm == r.algorithm) & (out.paths == r.paths)
                        & (out["mode"] == "shared")]
            ratio.append(round(r[key] / float(other[key].iloc[0]), 2) if r["mode"] == "independent" else 1.0)
        out[f"{key.split('_')[1]}_vs_shared"] = ratio
    return out.sort_values(["env", "algorithm", "paths", "mode"], ascending=[False, False, True, False])


def figure(tab: pd.DataFrame, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = list(dict.fromkeys(tab.env))
    fig, grid = plt.subplots(len(envs), 3, figsize=(11, 3.2 * len(envs)), squeeze=False)
    for axes, env in zip(grid, envs):
        for alg, ls in (("dmmd", "-"), ("baseline", "--")):
            for mode, colour in (("shared", "tab:blue"), ("independent", "tab:orange")):
                t = tab[(tab.env == env) & (tab.algorithm == alg) & (tab["mode"] == mode)].sort_values("paths")
                kw = dict(color=colour, ls=ls, marker="o", label=f"{alg}, {mode}")
                axes[0].plot(t.paths, t.median_end_tick, **kw)
                axes[1].plot(t.paths, t.median_events, **kw)
                axes[2].plot(t.paths, t.accuracy, **kw)
        for ax, title in zip(axes, ("median end tick", "median events observed", "mean accuracy")):
            ax.set_xlabel("paths (two layers of n segments)")
            ax.set_xticks(sorted(tab.paths.unique()))
            ax.set_title(f"{env}: {title}", fontsize=9)
        axes[0].set_yscale("log")
        axes[1].set_yscale("log")
        axes[2].set_ylim(0, 1.05)
    grid[0][2].legend(fontsize=7, loc="lower left")
    fig.suptitle("Paths: segment beliefs shared across paths vs every path an independent option",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=48)
    ap.add_argument("--out", type=Path, default=Path("results/paths_study"))
    a = ap.parse_args(argv)
    df = run(a.reps, a.out / "runs.csv")
    tab = summarise(df)
    FIG.mkdir(parents=True, exist_ok=True)
    tab.to_csv(FIG / "paths.csv", index=False)
    figure(tab, FIG / "paths.png")
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(tab.to_string(index=False))
    print(f"wrote {FIG / 'paths.csv'} and {FIG / 'paths.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
