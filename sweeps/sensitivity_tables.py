"""Every table and figure of the "Sensitivity" sections of docs/extensions.md, from the
study datasets under results/ (made by sweeps/sensitivity_studies.sh).

    python sweeps/sensitivity_tables.py [RESULTS_DIR] [FIGURES_DIR]
    python sweeps/sensitivity_tables.py --write-prior-sweep   # regenerate sweeps/prior_selection.toml

Reads results/sensitivity_dmmd (gammaswarm sensitivity), results/obs_factor and
results/prior_selection (gammaswarm sweep); prints Markdown to stdout and draws
FIGURES_DIR/sensitivity/{obs_factor,prior_selection}.png (default docs/figures); the
Sobol' figures are copied there by the shell script. Missing datasets are skipped with
a note.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent

# the prior grid of sweeps/prior_selection.toml: prior means m (ticks) and shapes prior_a
PRIOR_MEANS = [1000, 2000, 5000, 10000, 15000, 20000, 50000, 100000, 200000]
PRIOR_SHAPES = [1.25, 2.0, 4.0, 8.0, 16.0, 32.0]
TRUE_MEANS = {"easy": (20000, 10000), "difficult": (20000, 15000)}
ENVS = ["easy", "difficult"]


def M(x: float) -> str:
    """Ticks as 1.23M / 456k."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    x = float(x)
    return f"{x / 1e6:.2f}M" if x >= 1e6 else f"{x / 1e3:.0f}k"


def md(df: pd.DataFrame) -> str:
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in df.itertuples(index=False):
        lines.append("| " + " | ".join(str(v) for v in row) + " |")
    return "\n".join(lines)


# --- study 1: Sobol' indices of DMMD's constants ------------------------------------------

def sobol_section(results: Path) -> None:
    from gammaswarm import analysis as ga

    path = results / "sensitivity_dmmd"
    if not (path / "sensitivity.toml").exists():
        print("\n_(results/sensitivity_dmmd missing: run sweeps/sensitivity_studies.sh)_\n")
        return
    res = ga.sensitivity(path)
    spec = res.spec
    print(f"\n### Sobol' indices ({spec.n_points} points x {spec.reps} reps per environment)\n")
    ind = res.indices
    for env in ENVS:
        sel = ind[ind["env"] == env]
        rows = []
        for name in spec.names:
            row = {"parameter": f"`{name}`"}
            for o in spec.outputs:
                r = sel[(sel["output"] == o) & (sel["parameter"] == name)]
                if not len(r):
                    row[o] = "—"
                    continue
                r = r.iloc[0]
                row[o] = (f"{r['S1']:.2f} / {r['ST']:.2f} [{max(r['ST_lo'], 0):.2f}, {r['ST_hi']:.2f}]")
            rows.append(row)
        nz = res.noise[res.noise["env"] == env].set_index("output")
        rows.append({"parameter": "noise share"} |
                    {o: f"{100 * nz.loc[o, 'noise_share']:.1f}% (x{nz.loc[o, 'reps']} reps; "
                        f"{nz.loc[o, 'reps_for_target'] or '—'} for 5%)" for o in spec.outputs})
        print(f"**{env}** — S1 / ST [95% interval of ST]\n")
        print(md(pd.DataFrame(rows)))
        print()
        den = []
        for name in spec.names:
            row = {"parameter": f"`{name}`"}
            for o in spec.outputs:
                r = sel[(sel["output"] == o) & (sel["parameter"] == name)]
                row[o] = (f"{r.iloc[0]['S1_denoised']:.2f} / {r.iloc[0]['ST_denoised']:.2f}"
                          if len(r) else "—")
            den.append(row)
        print(f"**{env}**, with the repetitions' noise taken out (S1 / ST denoised)\n")
        print(md(pd.DataFrame(den)))
        print()
    # which matter: total index clearly above 0.05 / clearly below it
    print("Constants by total index (ST 95% interval above 0.05: matters; below 0.05: does not):\n")
    for env in ENVS:
        for o in spec.outputs:
            sel = ind[(ind["env"] == env) & (ind["output"] == o)].sort_values("ST", ascending=False)
            if not len(sel):
                continue
            big = [f"{p} ({st:.2f})" for p, st, lo in zip(sel["parameter"], sel["ST"], sel["ST_lo"]) if lo > 0.05]
            small = [p for p, hi in zip(sel["parameter"], sel["ST_hi"]) if hi < 0.05]
            print(f"- {env}, {o}: matters: {', '.join(big) or 'none'}; does not: {', '.join(small) or 'none'}")
    # the design's spread of the outputs
    pm = res.point_means
    print("\nSpread of the point means over the design (min / median / max):\n")
    rows = []
    for env in ENVS:
        g = pm[pm["env"] == env]
        rows.append({"env": env, **{o: (f"{M(g[o].min())} / {M(g[o].median())} / {M(g[o].max())}"
                                       if o in ("end_tick",) else
                                       f"{g[o].min():.3g} / {g[o].median():.3g} / {g[o].max():.3g}")
                                    for o in spec.outputs}})
    print(md(pd.DataFrame(rows)))


# --- study 1b: obs_factor ------------------------------------------------------------------

def obs_factor_section(results: Path, figures: Path) -> None:
    from gammaswarm import analysis as ga

    path = results / "obs_factor"
    if not (path / "runs").exists():
        print("\n_(results/obs_factor missing: run sweeps/sensitivity_studies.sh)_\n")
        return
    runs = ga.open_dataset(path).runs
    s = ga.summarize(runs, by=["env", "obs_factor"])
    print("\n### obs_factor (64 runs per cell; mean accuracy, runs fully correct, median / mean "
          "end tick, timeouts, median events)\n")
    rows = []
    for _, r in s.iterrows():
        rows.append({"env": r["env"], "obs_factor": f"{r['obs_factor']:g}",
                     "accuracy": f"{r['accuracy_mean']:.3f}", "fully correct": f"{r['fully_correct']:.2f}",
                     "end tick (median / mean)": f"{M(r['end_tick_median'])} / {M(r['end_tick_mean'])}",
                     "timeouts": int(r["timeouts"]), "events (median)": f"{r['events_median']:,.0f}"})
    print(md(pd.DataFrame(rows)))
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    fig = Figure(figsize=(11, 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3)
    colors = {"easy": "#1f77b4", "difficult": "#d62728"}
    for env in ENVS:
        g = s[s["env"] == env].sort_values("obs_factor")
        x = g["obs_factor"].to_numpy(float)
        acc = g["accuracy_mean"].to_numpy(float)
        se = np.sqrt(np.maximum(acc * (1 - acc), 1e-12) / g["runs"].to_numpy(float))
        axes[0].errorbar(x, acc, yerr=se, marker="o", color=colors[env], label=env, capsize=2)
        axes[1].plot(x, g["end_tick_median"], marker="o", color=colors[env], label=f"{env} median")
        axes[1].fill_between(x, g["end_tick_q25"], g["end_tick_q75"], color=colors[env], alpha=0.15)
        axes[1].plot(x, g["end_tick_mean"], marker="x", linestyle="--", color=colors[env], label=f"{env} mean")
        axes[2].plot(x, g["events_median"], marker="o", color=colors[env], label=env)
        axes[2].fill_between(x, g["events_q25"], g["events_q75"], color=colors[env], alpha=0.15)
    for ax, title in zip(axes, ["mean accuracy (± s.e.)", "end tick (median, IQR; mean dashed)",
                                "events observed (median, IQR)"]):
        ax.set_xscale("log")
        ax.set_xticks([0.5, 1, 2, 4, 8], ["0.5", "1", "2", "4", "8"])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.axvline(2.0, color="grey", linewidth=0.8, linestyle=":")
        ax.set_xlabel("obs_factor (paper: 2, dotted)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=7)
    axes[1].set_yscale("log")
    fig.suptitle("DMMD (preset paper, consensus): t_obs = obs_factor x hi; 64 runs per point, cap 10^7",
                 fontsize=10)
    out = figures / "sensitivity" / "obs_factor.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    print(f"\n(figure: {out})")


# --- study 2: prior selection --------------------------------------------------------------

def prior_section(results: Path, figures: Path) -> None:
    from gammaswarm import analysis as ga

    path = results / "prior_selection"
    if not (path / "runs").exists():
        print("\n_(results/prior_selection missing: run sweeps/sensitivity_studies.sh)_\n")
        return
    runs = ga.open_dataset(path).runs
    s = ga.summarize(runs, by=["env", "prior_a", "prior_b"])
    s["m"] = (s["prior_b"] / (s["prior_a"] - 1)).round().astype(int)
    print("\n### Prior selection (64 runs per cell)\n")
    for env in ENVS:
        g = s[s["env"] == env]
        mu0, mu1 = TRUE_MEANS[env]
        print(f"**{env}** (true means {mu0} and {mu1}): mean accuracy / median end tick "
              f"(timeouts) / median events\n")
        rows = []
        for a in PRIOR_SHAPES:
            row = {"prior_a": f"{a:g}"}
            for m in PRIOR_MEANS:
                r = g[(g["prior_a"] == a) & (g["m"] == m)]
                if not len(r):
                    row[f"{m // 1000}k"] = "—"
                    continue
                r = r.iloc[0]
                row[f"{m // 1000}k"] = (f"{r['accuracy_mean']:.2f} / {M(r['end_tick_median'])} "
                                        f"({int(r['timeouts'])}) / {r['events_median'] / 1e3:.1f}k")
            rows.append(row)
        print(md(pd.DataFrame(rows)))
        print()
        # the good region: accuracy >= 0.95 and no more than 1.25 x the fastest such cell
        ok = g[g["accuracy_mean"] >= 0.95]
        if len(ok):
            best = ok.loc[ok["end_tick_median"].idxmin()]
            near = ok[ok["end_tick_median"] <= 1.25 * best["end_tick_median"]]
            cells = ", ".join(f"({r.prior_a:g}, {r.m // 1000}k)" for r in near.itertuples())
            print(f"- {env}: fastest cell with accuracy >= 0.95: prior_a {best['prior_a']:g}, mean "
                  f"{best['m']} ({best['m'] / mu0:.2g}x / {best['m'] / mu1:.2g}x the true means), median "
                  f"end {M(best['end_tick_median'])}; within 1.25x of it: {cells}\n")
    _prior_figure(s, figures)


def _prior_figure(s: pd.DataFrame, figures: Path) -> None:
    from matplotlib import colors as mcolors
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    panels = [("accuracy_mean", "mean accuracy", "RdYlGn", mcolors.Normalize(0.5, 1.0), lambda v: f"{v:.2f}"),
              ("end_tick_median", "median end tick", "viridis_r", mcolors.LogNorm(5e5, 1e7), M),
              ("events_median", "median events observed", "magma_r", mcolors.LogNorm(1e3, 1e5),
               lambda v: f"{v / 1e3:.0f}k" if v >= 1e4 else f"{v / 1e3:.1f}k")]
    fig = Figure(figsize=(15, 7.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 3)
    for i, env in enumerate(ENVS):
        g = s[s["env"] == env]
        mu0, mu1 = TRUE_MEANS[env]
        for j, (col, title, cmap, norm, fmt) in enumerate(panels):
            ax = axes[i, j]
            z = np.full((len(PRIOR_SHAPES), len(PRIOR_MEANS)), np.nan)
            for a_i, a in enumerate(PRIOR_SHAPES):
                for m_i, m in enumerate(PRIOR_MEANS):
                    r = g[(g["prior_a"] == a) & (g["m"] == m)]
                    if len(r):
                        z[a_i, m_i] = r.iloc[0][col]
            im = ax.imshow(z, cmap=cmap, norm=norm, aspect="auto", origin="lower")
            for a_i in range(z.shape[0]):
                for m_i in range(z.shape[1]):
                    if np.isfinite(z[a_i, m_i]):
                        r, g_, b, _ = im.cmap(im.norm(z[a_i, m_i]))
                        ink = "white" if 0.299 * r + 0.587 * g_ + 0.114 * b < 0.5 else "black"
                        ax.text(m_i, a_i, fmt(z[a_i, m_i]), ha="center", va="center", fontsize=7,
                                color=ink)
            ax.set_xticks(range(len(PRIOR_MEANS)), [f"{m // 1000}k" for m in PRIOR_MEANS], fontsize=8)
            ax.set_yticks(range(len(PRIOR_SHAPES)), [f"{a:g}" for a in PRIOR_SHAPES], fontsize=8)
            for mu in (mu0, mu1):  # the true means, between grid columns where they fall
                ax.axvline(np.interp(np.log(mu), np.log(PRIOR_MEANS), np.arange(len(PRIOR_MEANS))),
                           color="black", linewidth=0.8, linestyle="--")
            ax.set_xlabel("prior mean m = prior_b / (prior_a - 1) (dashed: true means)")
            ax.set_ylabel("prior_a (strength)")
            ax.set_title(f"{env}: {title}", fontsize=10)
            fig.colorbar(im, ax=ax, shrink=0.85)
    fig.suptitle("Prior selection: DMMD (preset paper, consensus), 64 runs per cell, cap 10^7 ticks",
                 fontsize=11)
    out = figures / "sensitivity" / "prior_selection.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    print(f"(figure: {out})")


def write_prior_sweep(path: Path) -> None:
    head = (path.read_text().split("\n[[points]]")[0]).rstrip() + "\n"
    body = "".join(f"\n[[points]]\nprior_a = {a!r}\nprior_b = {float(m * (a - 1))!r}\n"
                   for a in PRIOR_SHAPES for m in PRIOR_MEANS)
    path.write_text(head + body)


def main(argv: list[str]) -> None:
    if argv and argv[0] == "--write-prior-sweep":
        write_prior_sweep(ROOT / "sweeps" / "prior_selection.toml")
        return
    results = Path(argv[0]) if argv else Path("results")
    figures = Path(argv[1]) if len(argv) > 1 else Path("docs/figures")
    sobol_section(results)
    obs_factor_section(results, figures)
    prior_section(results, figures)


if __name__ == "__main__":
    main(sys.argv[1:])
