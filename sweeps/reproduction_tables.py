"""Every table of docs/reproduction.md, computed from the sweep datasets under results/.

    python sweeps/reproduction_tables.py [RESULTS_DIR] [FIGURES_DIR]

Reads results/{paper,paper_literal,study_readings,study_timescale,study_levers,exposure,
exposure_timescale,interarrival} (made by sweeps/reproduce.sh), prints Markdown tables to
stdout and draws the estimator comparison figure into FIGURES_DIR/exposure/ (default
docs/figures). Datasets that are missing are skipped with a note.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from gammaswarm import analysis as ga

RESULTS = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results")
FIGURES = Path(sys.argv[2]) if len(sys.argv) > 2 else Path("docs/figures")
ALGS = ["dmmd", "dmmd_sharing", "dmmd_high_prior", "baseline"]


def M(x: float) -> str:
    """Ticks as 1.23M / 456k."""
    if x is None or pd.isna(x):
        return "—"
    x = float(x)
    return f"{x / 1e6:.2f}M" if x >= 1e6 else f"{x / 1e3:.0f}k"


def md(df: pd.DataFrame) -> str:
    """A Markdown table (no dependency on tabulate)."""
    if not len(df):
        return "(empty)"
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in df.itertuples(index=False):
        lines.append("| " + " | ".join(str(v).replace("|", "/") for v in row) + " |")
    return "\n".join(lines)


def open_runs(name: str) -> pd.DataFrame | None:
    path = RESULTS / name
    if not (path / "runs").exists():
        print(f"\n_(results/{name} missing: run sweeps/reproduce.sh)_\n")
        return None
    return ga.open_dataset(path).runs


def cell(g: pd.DataFrame) -> str:
    """accuracy / median end tick (timeouts)"""
    to = int((g["reason"] == "timeout").sum())
    return f"{g['accuracy'].mean():.2f} / {M(g['end_tick'].median())} ({to})"


def join_runs(table: pd.DataFrame, runs: pd.DataFrame, cols: list[str]) -> pd.DataFrame:
    """Add the runs' columns ``cols`` that ``table`` does not carry yet (by run_id)."""
    cols = [c for c in cols if c not in table.columns]
    return table.merge(runs[["run_id", *cols]], on="run_id") if cols else table


def occupancy_row(row: dict, g: pd.DataFrame) -> dict:
    t_obs, t_diss = g["mean_t_obs"].mean(), g["mean_t_diss"].mean()
    travel = g["travel_ticks"].iloc[0]
    row |= {"mean t_obs": f"{t_obs:,.0f}", "mean t_diss": f"{t_diss:,.0f}",
            "robots nesting (approx.)": f"{g['n_robots'].iloc[0] * t_diss / (t_diss + t_obs + 2 * travel):.2f}"}
    return row


def lead(c: pd.DataFrame) -> str:
    """Consensus runs in which every robot was decided strictly before the run ended, and
    the median of end_tick - all_decided_tick over them."""
    gap = (c["end_tick"] - c["all_decided_tick"]).dropna()
    gap = gap[gap > 0]
    return f"{len(gap)}/{len(c)}" + (f" ({M(gap.median())})" if len(gap) else "")


def section(title: str) -> None:
    print(f"\n## {title}\n")


# --- the paper grid under both presets ---------------------------------------------------

def grid_tables() -> None:
    both = {}
    for preset, name in (("paper", "paper"), ("literal", "paper_literal")):
        runs = open_runs(name)
        if runs is not None:
            both[preset] = runs
    if not both:
        return
    section("Paper grid, 64 repetitions per cell (sweeps/paper.toml, sweeps/paper_literal.toml)")
    rows = []
    for preset, runs in both.items():
        s = ga.summarize(runs, ["algorithm", "env", "termination"])
        for _, r in s.iterrows():
            rows.append({"preset": preset, "algorithm": r["algorithm"], "env": r["env"],
                         "termination": r["termination"],
                         "accuracy": f"{r['accuracy_mean']:.3f}",
                         "fully correct": f"{round(r['fully_correct'] * r['runs'])}/{r['runs']}",
                         "end median": M(r["end_tick_median"]), "end mean": M(r["end_tick_mean"]),
                         "timeouts": int(r["timeouts"]),
                         "all decided (median tick, runs)":
                             f"{M(r['all_decided_median'])} ({int(r['all_decided_runs'])})",
                         "events median [IQR]":
                             f"{r['events_median']:,.0f} [{r['events_q25']:,.0f}–{r['events_q75']:,.0f}]"})
    print(md(pd.DataFrame(rows)))

    section("Claim 4: dmmd, easy")
    rows = []
    for preset, runs in both.items():
        d = runs[(runs.algorithm == "dmmd") & (runs.env == "easy")]
        for term in ("consensus", "opinion"):
            g = d[d.termination == term]
            rows.append({"preset": preset, "termination": term, "runs": len(g),
                         "accuracy": f"{g['accuracy'].mean():.3f}",
                         "mean end": M(g["end_tick"].mean()),
                         "median end": M(g["end_tick"].median()),
                         "end < 2e6 (runs)": int((g["end_tick"] < 2_000_000).sum()),
                         "timeouts": int((g["reason"] == "timeout").sum()),
                         "all decided: median tick (runs)":
                             f"{M(g['all_decided_tick'].median())} ({int(g['all_decided_tick'].notna().sum())})"})
    print(md(pd.DataFrame(rows)))

    section("Claims 2 and 3: opinion selection against consensus, and dmmd_sharing")
    rows = []
    for preset, runs in both.items():
        for (alg, env), g in runs.groupby(["algorithm", "env"], sort=False):
            c, o = g[g.termination == "consensus"], g[g.termination == "opinion"]
            rows.append({"preset": preset, "algorithm": alg, "env": env,
                         "consensus: acc / median end (t/o)": cell(c),
                         "opinion: acc / median end (t/o)": cell(o),
                         "wrong-majority runs con. / op.":
                             f"{int((c['accuracy'] < 0.5).sum())} / {int((o['accuracy'] < 0.5).sum())}",
                         # paired: in each consensus run, when an opinion-selection run with the
                         # same random stream would have stopped (first tick all decided)
                         "con. runs all decided before their end (median lead)":
                             lead(c)})
    print(md(pd.DataFrame(rows)))

    section("Nest occupancy: mean t_obs and t_diss per run (averaged over runs), and "
            "N t_diss / (t_diss + t_obs + 2 travel_ticks), about how many robots nest at a time")
    rows = []
    for preset, runs in both.items():
        for (alg, env), g in runs[runs.algorithm != "baseline"].groupby(["algorithm", "env"],
                                                                        sort=False):
            rows.append(occupancy_row({"preset": preset, "algorithm": alg, "env": env}, g))
    print(md(pd.DataFrame(rows)))

    section("Claim 6: events observed per run (median [q25–q75]), both criteria pooled and consensus only")
    rows = []
    for preset, runs in both.items():
        for env in ("easy", "difficult"):
            row = {"preset": preset, "env": env}
            for alg in ("dmmd", "baseline", "dmmd_high_prior"):
                g = runs[(runs.algorithm == alg) & (runs.env == env)]
                q = g["events_observed"].quantile([0.25, 0.5, 0.75])
                gc = g[g.termination == "consensus"]["events_observed"].quantile([0.25, 0.5, 0.75])
                row[f"{alg} pooled"] = f"{q[0.5]:,.0f} [{q[0.25]:,.0f}–{q[0.75]:,.0f}]"
                row[f"{alg} con."] = f"{gc[0.5]:,.0f} [{gc[0.25]:,.0f}–{gc[0.75]:,.0f}]"
            rows.append(row)
    print(md(pd.DataFrame(rows)))


# --- the reading study -------------------------------------------------------------------

def study_tables() -> None:
    runs = open_runs("study_readings")
    if runs is not None:
        section("Reading study (sweeps/study_readings.toml): accuracy / median end tick "
                "(timeouts of 32), consensus")
        keys = ["ci_window", "vote_adopt", "time_scale", "diss_width"]
        rows = []
        for k, g in runs.groupby(keys, sort=False):
            row = dict(zip(keys, k))
            row["time_scale"] = f"{row['time_scale']:g}"
            for alg, env in (("dmmd", "easy"), ("dmmd", "difficult"),
                             ("dmmd_high_prior", "easy"), ("dmmd_high_prior", "difficult")):
                row[f"{alg} {env}"] = cell(g[(g.algorithm == alg) & (g.env == env)])
            row["mean accuracy (4 cells)"] = round(
                float(g.groupby(["algorithm", "env"])["accuracy"].mean().mean()), 3)
            rows.append(row)
        t = pd.DataFrame(rows)
        print(md(t))
        print("\nvote_adopt = false, best mean accuracy over the 4 cells:",
              t[~t.vote_adopt]["mean accuracy (4 cells)"].max())
        print("\nClaim 2, paired: consensus runs in which every robot was decided strictly before "
              "consensus (where opinion selection would have stopped sooner), per reading with "
              "vote_adopt = true:\n")
        ad = runs[runs.vote_adopt]
        rows = []
        for k, g in ad.groupby(keys, sort=False):
            row = dict(zip(keys, k))
            row["time_scale"] = f"{row['time_scale']:g}"
            for alg, env in (("dmmd", "easy"), ("dmmd", "difficult"),
                             ("dmmd_high_prior", "easy"), ("dmmd_high_prior", "difficult")):
                row[f"{alg} {env}"] = lead(g[(g.algorithm == alg) & (g.env == env)])
            rows.append(row)
        print(md(pd.DataFrame(rows)))
        print("\nTop 8 readings by mean accuracy over the 4 cells:\n")
        print(md(t.sort_values("mean accuracy (4 cells)", ascending=False).head(8)))

    runs = open_runs("study_timescale")
    if runs is not None:
        section("Time scale study (sweeps/study_timescale.toml; ci_window 0, vote_adopt true): "
                "accuracy / median end tick (timeouts of 32), consensus")
        keys = ["time_scale", "diss_width"]
        rows = []
        for k, g in runs.groupby(keys, sort=False):
            row = dict(zip(keys, k))
            row["time_scale"] = f"{row['time_scale']:g}"
            for alg in ("dmmd", "dmmd_sharing", "dmmd_high_prior"):
                for env in ("easy", "difficult"):
                    row[f"{alg} {env}"] = cell(g[(g.algorithm == alg) & (g.env == env)])
            rows.append(row)
        print(md(pd.DataFrame(rows)))
        print("\nNest occupancy, dmmd (as in the paper grid table)\n")
        rows = [occupancy_row({"env": env, "time_scale": f"{ts:g}"}, g)
                for (env, ts), g in runs[runs.algorithm == "dmmd"].groupby(["env", "time_scale"],
                                                                           sort=False)]
        print(md(pd.DataFrame(rows)))
        print("\nEasy: mean end tick and median events observed per run\n")
        rows = []
        for k, g in runs[runs.env == "easy"].groupby(keys, sort=False):
            row = {"time_scale": f"{k[0]:g}", "diss_width": k[1]}
            for alg in ("dmmd", "dmmd_sharing", "dmmd_high_prior"):
                a = g[g.algorithm == alg]
                row[f"{alg} mean end"] = M(a["end_tick"].mean())
                row[f"{alg} events"] = f"{a['events_observed'].median():,.0f}"
            rows.append(row)
        print(md(pd.DataFrame(rows)))

    runs = open_runs("study_levers")
    if runs is not None:
        section("Lever study (sweeps/study_levers.toml; preset paper): accuracy / median end tick "
                "(timeouts of 32), consensus")
        rows = []
        runs = runs.copy()
        runs["change"] = np.select(
            [runs.travel_ticks != 100, runs.init_wait_max != 500],
            ["travel_ticks = " + runs.travel_ticks.astype(str),
             "init_wait_max = " + runs.init_wait_max.astype(str)], "preset paper")
        for ch, g in runs.groupby("change", sort=False):
            row = {"change": ch}
            for alg, env in (("dmmd", "easy"), ("dmmd", "difficult"),
                             ("dmmd_high_prior", "easy"), ("dmmd_high_prior", "difficult")):
                row[f"{alg} {env}"] = cell(g[(g.algorithm == alg) & (g.env == env)])
            rows.append(row)
        print(md(pd.DataFrame(rows)))


# --- estimators ----------------------------------------------------------------------------

def exposure_tables() -> None:
    runs = open_runs("exposure")
    if runs is not None:
        section("Estimator comparison (sweeps/exposure.toml; preset paper, 64 repetitions)")
        rows = []
        for (alg, env, term), g in runs.groupby(["algorithm", "env", "termination"], sort=False):
            for est in ("interarrival", "exposure"):
                e = g[g.estimator == est]
                rows.append({"algorithm": alg, "env": env, "termination": term, "estimator": est,
                             "accuracy": f"{e['accuracy'].mean():.3f}",
                             "fully correct": int((e["accuracy"] == 1).sum()),
                             "wrong majority": int((e["accuracy"] < 0.5).sum()),
                             "end median": M(e["end_tick"].median()),
                             "end mean": M(e["end_tick"].mean()),
                             "timeouts": int((e["reason"] == "timeout").sum()),
                             "undecided at timeout (mean)":
                                 (f"{e.loc[e.reason == 'timeout', 'frac_undecided'].mean():.2f}"
                                  if (e.reason == "timeout").any() else "—"),
                             "events median": f"{e['events_observed'].median():,.0f}",
                             "mean t_obs": f"{e['mean_t_obs'].mean():,.0f}",
                             "mean t_diss": f"{e['mean_t_diss'].mean():,.0f}"})
        print(md(pd.DataFrame(rows)))
        exposure_figure(runs)
        ds = ga.open_dataset(RESULTS / "exposure")
        if "robots" in ds.tables:
            beliefs_table(ds, "Final beliefs (sweeps/exposure.toml, consensus runs that ended "
                              "at consensus): mode D = b/(a+1) over robots, relative to the true mean",
                          runs[(runs.termination == "consensus")])

    runs = open_runs("exposure_timescale")
    if runs is not None:
        section("Estimator x time_scale (sweeps/exposure_timescale.toml; preset paper, 32 "
                "repetitions): accuracy / median end tick (timeouts)")
        rows = []
        for (alg, env, ts), g in runs.groupby(["algorithm", "env", "time_scale"], sort=False):
            row = {"algorithm": alg, "env": env, "time_scale": f"{ts:g}"}
            for est in ("interarrival", "exposure"):
                e = g[g.estimator == est]
                row[est] = cell(e)
                row[f"{est} events"] = f"{e['events_observed'].median():,.0f}"
                row[f"{est} mean t_diss"] = f"{e['mean_t_diss'].mean():,.0f}"
            rows.append(row)
        print(md(pd.DataFrame(rows)))


def beliefs_table(ds, title: str, runs: pd.DataFrame) -> None:
    rob = ds.load("robots", run_ids=list(runs["run_id"]))
    rob = join_runs(rob, runs, ["algorithm", "env", "estimator", "preset", "rate_0", "rate_1",
                                "reason"])
    section(title)
    rows = []
    for (alg, env, est), g in rob.groupby(["algorithm", "env", "estimator"], sort=False):
        row = {"algorithm": alg, "env": env, "estimator": est, "robots": len(g)}
        for k in (0, 1):
            d = g[f"b_{k}"] / (g[f"a_{k}"] + 1)
            row[f"area {k}: D / true, median [q25–q75]"] = (
                f"{(d * g[f'rate_{k}']).median():.2f} [{(d * g[f'rate_{k}']).quantile(0.25):.2f}–"
                f"{(d * g[f'rate_{k}']).quantile(0.75):.2f}]")
        rows.append(row)
    print(md(pd.DataFrame(rows)))


def exposure_figure(runs: pd.DataFrame) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from gammaswarm.report.figures import algorithm_color, algorithm_label

    algs = ["dmmd", "dmmd_sharing", "dmmd_high_prior"]
    ests = ["interarrival", "exposure"]
    sel = runs[runs.termination == "consensus"]
    fig = Figure(figsize=(10, 7.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 2, sharex=True)
    for j, env in enumerate(("easy", "difficult")):
        ax = axes[0, j]
        outcomes = (("correct consensus", "#4c9a52"), ("wrong consensus", "#c8453a"),
                    ("timeout, majority correct", "#bbbbbb"),
                    ("timeout, majority wrong", "#6b4a4a"))
        for a, alg in enumerate(algs):
            for e, est in enumerate(ests):
                g = sel[(sel.algorithm == alg) & (sel.env == env) & (sel.estimator == est)]
                done = g["reason"] != "timeout"
                right = g["accuracy"] > 0.5
                counts = [int((done & (g["accuracy"] == 1)).sum()),
                          int((done & (g["accuracy"] < 1)).sum()),
                          int((~done & right).sum()), int((~done & ~right).sum())]
                bottom = 0
                for (name, color), c in zip(outcomes, counts):
                    ax.bar(a + (e - 0.5) * 0.38, c, width=0.32, bottom=bottom, color=color,
                           alpha=0.9 if e == 0 else 0.5, hatch="//" if e else None,
                           edgecolor="#333333", linewidth=0.5,
                           label=name if (a, e, j) == (0, 0, 0) else None)
                    bottom += c
        ax.set_ylabel("runs", fontsize=9)
        ax.set_ylim(0, 64)
        ax.grid(axis="y", alpha=0.3)
        ax.set_title(f"{env}, consensus termination (64 runs per bar/box)", fontsize=10)
        for i, (col, label) in ((1, ("end_tick", "end tick (ticks)")),
                                (2, ("events_observed", "events observed per run"))):
            ax = axes[i, j]
            data, pos, colors = [], [], []
            for a, alg in enumerate(algs):
                for e, est in enumerate(ests):
                    g = sel[(sel.algorithm == alg) & (sel.env == env) & (sel.estimator == est)]
                    data.append(g[col].astype(float).to_numpy())
                    pos.append(a + (e - 0.5) * 0.38)
                    colors.append(algorithm_color(alg))
            bp = ax.boxplot(data, positions=pos, widths=0.32, patch_artist=True,
                            medianprops={"color": "black"},
                            flierprops={"marker": "o", "markersize": 2.5, "alpha": 0.5})
            for k, patch in enumerate(bp["boxes"]):
                patch.set_facecolor(colors[k])
                patch.set_alpha(0.85 if k % 2 == 0 else 0.35)
                if k % 2:
                    patch.set_hatch("//")
            if col == "end_tick":
                ax.axhline(float(sel["max_ticks"].max()), color="#666", ls="--", lw=0.8)
                ax.set_yscale("log")
            if col == "events_observed":
                ax.set_yscale("log")
            ax.set_ylabel(label, fontsize=9)
            ax.grid(axis="y", alpha=0.3)
        axes[2, j].set_xticks(range(len(algs)), [algorithm_label(a) for a in algs])
    fig.legend(handles=[Patch(facecolor="#888", alpha=0.85, label="left: interarrival (paper)"),
                        Patch(facecolor="#888", alpha=0.35, hatch="//", label="right: exposure"),
                        *[Patch(facecolor=c, label=n) for n, c in outcomes]],
               loc="outside lower center", ncol=3, frameon=False, fontsize=9)
    out = FIGURES / "exposure"
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "estimators.png", dpi=90)
    print(f"\n(figure: {out / 'estimators.png'})")


# --- claim 5 --------------------------------------------------------------------------------

def interarrival_tables() -> None:
    path = RESULTS / "interarrival"
    if not (path / "runs").exists():
        print("\n_(results/interarrival missing)_\n")
        return
    ds = ga.open_dataset(path)
    runs = ds.runs
    samples = ds.load("samples", columns=["run_id", "area", "x", "from_arrival"])
    samples = join_runs(samples, runs, ["preset", "env", "estimator", "rate_0", "rate_1"])
    samples["rate"] = np.where(samples["area"] == 0, samples["rate_0"], samples["rate_1"])
    samples["rel"] = samples["x"] * samples["rate"]  # sample / true mean
    section("Claim 5 (sweeps/interarrival.toml; dmmd, consensus, 16 runs per row): interarrival "
            "samples relative to the true mean 1/rate")
    rows = []
    for (preset, env, est, area), g in samples.groupby(["preset", "env", "estimator", "area"],
                                                        sort=False):
        per_run = g.groupby("run_id")["rel"].mean()
        fit = ga.weibull_fit(g["x"].to_numpy(dtype=float))
        fa = g[g.from_arrival]
        be = g[~g.from_arrival]
        rows.append({"preset": preset, "env": env, "estimator": est, "area": int(area),
                     "samples": len(g), "from arrival": f"{len(fa) / len(g):.0%}",
                     "mean / true (pooled)": f"{g['rel'].mean():.3f}",
                     "per-run mean / true, min–max": f"{per_run.min():.3f}–{per_run.max():.3f}",
                     "from arrival: mean / true": f"{fa['rel'].mean():.3f}",
                     "between events: mean / true": f"{be['rel'].mean():.3f}" if len(be) else "—",
                     "Weibull shape (pooled fit)": f"{fit.shape:.3f}",
                     "Weibull scale / true mean": f"{fit.scale * g['rate'].iloc[0]:.3f}"})
    print(md(pd.DataFrame(rows)))
    if "robots" in ds.tables:
        section("Claim 5: final beliefs (sweeps/interarrival.toml), mode D = b/(a+1) relative to "
                "the true mean, median over robots [q25–q75]")
        rob = join_runs(ds.load("robots"), runs, ["preset", "env", "estimator", "rate_0", "rate_1"])
        rows = []
        for (preset, env, est), g in rob.groupby(["preset", "env", "estimator"], sort=False):
            row = {"preset": preset, "env": env, "estimator": est, "robots": len(g)}
            for k in (0, 1):
                r = g[f"b_{k}"] / (g[f"a_{k}"] + 1) * g[f"rate_{k}"]
                row[f"area {k}"] = f"{r.median():.2f} [{r.quantile(0.25):.2f}–{r.quantile(0.75):.2f}]"
            rows.append(row)
        print(md(pd.DataFrame(rows)))


if __name__ == "__main__":
    pd.set_option("display.width", 250)
    grid_tables()
    study_tables()
    exposure_tables()
    interarrival_tables()
