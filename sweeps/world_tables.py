"""Every table and figure of docs/extensions.md, "Hazard worlds", from the sweep datasets.

    python sweeps/world_tables.py [RESULTS_DIR] [FIGURES_DIR]

Reads results/{paper,world_weibull,world_weibull_samples,world_swap,world_noise} (made by
sweeps/worlds.sh), prints the Markdown tables to stdout, and writes the figures (PNG) and
the same tables (CSV, unrounded) into FIGURES_DIR/worlds/ (default docs/figures). A
missing dataset is skipped with a note.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.special import gamma

from gammaswarm import analysis as ga
from gammaswarm.report import figures as F

RESULTS = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results")
OUT = (Path(sys.argv[2]) if len(sys.argv) > 2 else Path("docs/figures")) / "worlds"
ALGS = ["dmmd", "dmmd_sharing", "dmmd_high_prior", "baseline"]
DPI = 110
SWAP = 3_000_000
HOLD = 1_000_000       # a re-decision counts when it holds for at least the last 10^6 ticks


def M(x) -> str:
    """Ticks as 1.23M / 456k."""
    if pd.isna(x):
        return "—"
    x = float(x)
    return f"{x / 1e6:.2f}M" if abs(x) >= 1e6 else f"{x / 1e3:.0f}k"


def md(df: pd.DataFrame) -> str:
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines)


def section(title: str) -> None:
    print(f"\n### {title}\n")


def runs_of(name: str) -> ga.Dataset | None:
    if not (RESULTS / name / "runs").exists():
        print(f"\n_(results/{name} missing: run sweeps/worlds.sh)_\n")
        return None
    return ga.open_dataset(RESULTS / name)


def save(fig, name: str) -> None:
    fig.savefig(OUT / name, dpi=DPI)
    print(f"\n![{name}](figures/worlds/{name})\n")


def figure(w: float, h: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def log_axis(ax, ticks) -> None:
    """A log y axis labelled at ``ticks`` (5k, 1M, ...), no minor labels."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(FixedLocator(ticks))
    ax.yaxis.set_major_formatter(FuncFormatter(F._ticks_fmt))
    ax.yaxis.set_minor_locator(NullLocator())


def world_cv2(beta: float) -> float:
    """Squared coefficient of variation of a Weibull(beta) gap."""
    return gamma(1 + 2 / beta) / gamma(1 + 1 / beta) ** 2 - 1


# --- paired versus unpaired intervals --------------------------------------------------------

def pairing() -> None:
    rows = []

    def add(study: str, runs: pd.DataFrame, label: str, metric: str, a: dict, b: dict) -> None:
        r = ga.paired_difference(runs, metric, a, b)
        rows.append({"study": study, "comparison": label, "metric": metric, "pairs": r["n"],
                     "diff": r["diff"], "ci_lo": r["ci_lo"], "ci_hi": r["ci_hi"],
                     "unpaired_lo": r["unpaired_lo"], "unpaired_hi": r["unpaired_hi"],
                     "width_ratio": r["width_ratio"]})

    ds = runs_of("paper")
    if ds is not None:
        runs = ds.runs
        for env in ("easy", "difficult"):
            for term in ("consensus", "opinion"):
                sel = {"env": env, "termination": term}
                for metric in ("end_tick", "events_exposed", "accuracy"):
                    add("paper", runs, f"dmmd − baseline, {env}, {term}", metric,
                        {"algorithm": "dmmd"} | sel, {"algorithm": "baseline"} | sel)
                for metric in ("end_tick", "events_exposed"):
                    add("paper", runs, f"dmmd_sharing − dmmd, {env}, {term}", metric,
                        {"algorithm": "dmmd_sharing"} | sel, {"algorithm": "dmmd"} | sel)
    ds = runs_of("world_weibull")
    if ds is not None:
        runs = ds.runs
        for env, beta, alg in (("easy", 0.5, "dmmd_sharing"), ("difficult", 2.0, "dmmd_high_prior")):
            sel = {"env": env, "weibull_shape": beta}
            for metric in ("accuracy", "end_tick"):
                add("world_weibull", runs, f"{alg} − dmmd, {env}, Weibull β = {beta:g}", metric,
                    {"algorithm": alg} | sel, {"algorithm": "dmmd"} | sel)
    ds = runs_of("world_swap")
    if ds is not None:
        runs = ds.runs
        pt = lambda **kw: int(runs.loc[np.logical_and.reduce(  # noqa: E731
            [runs[k] == v for k, v in kw.items()]), "point"].iloc[0])
        dmmd = pt(algorithm="dmmd", ci_window=0, forget=0.0)
        for metric in ("events_exposed", "accuracy"):
            add("world_swap", runs, "dmmd − baseline, swap world, 10^7 ticks (no termination)", metric,
                {"point": dmmd}, {"point": pt(algorithm="baseline")})
            add("world_swap", runs, "dmmd forget 0.003 − dmmd, swap world, 10^7 ticks", metric,
                {"point": pt(algorithm="dmmd", forget=0.003)}, {"point": dmmd})
    ds = runs_of("world_noise")
    if ds is not None:
        runs = ds.runs
        for env in ("easy", "difficult"):
            for alg in ("dmmd", "baseline"):
                for f1, f2 in ((0.0, 1e-5), (1e-5, 2.5e-5)):
                    for metric in ("end_tick", "events_exposed"):
                        sel = {"algorithm": alg, "env": env, "detect_prob": 1.0}
                        add("world_noise", runs, f"{alg}, {env}: false_alarm_rate {f1:g} − {f2:g}", metric,
                            sel | {"false_alarm_rate": f1}, sel | {"false_alarm_rate": f2})
    if not rows:
        return
    t = pd.DataFrame(rows)
    t.to_csv(OUT / "pairing.csv", index=False)
    section("Paired against unpaired 95% intervals (gammaswarm.analysis.paired_difference)")

    def fmt(metric, x):
        return f"{x:+.3f}" if metric == "accuracy" else f"{x:+,.0f}"

    show = pd.DataFrame({
        "comparison": t["comparison"], "metric": t["metric"], "pairs": t["pairs"],
        "difference": [fmt(m, x) for m, x in zip(t["metric"], t["diff"])],
        "paired CI": [f"{fmt(m, lo)} … {fmt(m, hi)}" for m, lo, hi in zip(t["metric"], t["ci_lo"], t["ci_hi"])],
        "unpaired CI": [f"{fmt(m, lo)} … {fmt(m, hi)}" for m, lo, hi in
                        zip(t["metric"], t["unpaired_lo"], t["unpaired_hi"])],
        "width ratio": ["—" if math.isnan(x) else f"{x:.2f}" for x in t["width_ratio"]],
        "reps for the same width unpaired": ["—" if math.isnan(x) else f"{1 / x ** 2:.1f}×"
                                             for x in t["width_ratio"]],
    })
    print(md(show))


# --- study 1: Weibull worlds ---------------------------------------------------------------

def weibull() -> None:
    ds = runs_of("world_weibull")
    if ds is None:
        return
    runs = ds.runs
    rows = []
    for (beta, alg, env), g in runs.groupby(["weibull_shape", "algorithm", "env"], sort=False):
        rows.append({"weibull_shape": beta, "algorithm": alg, "env": env, "runs": len(g),
                     "accuracy": g["accuracy"].mean(), "fully_correct": (g["accuracy"] == 1).mean(),
                     "frac_wrong": (1 - g["accuracy"] - g["frac_undecided"]).mean(),
                     "frac_undecided": g["frac_undecided"].mean(),
                     "end_median": g["end_tick"].median(), "timeouts": int((g["reason"] == "timeout").sum()),
                     "events_exposed_median": g["events_exposed"].median()})
    t = pd.DataFrame(rows)
    t.to_csv(OUT / "weibull.csv", index=False)
    for env in ("easy", "difficult"):
        section(f"Study 1: Weibull worlds, {env} (sweeps/world_weibull.toml; accuracy / median end "
                f"tick (timeouts) / median events exposed)")
        e = t[t["env"] == env]
        wide = e.pivot(index="weibull_shape", columns="algorithm", values="accuracy")
        cells = {}
        for _, r in e.iterrows():
            cells[(r["weibull_shape"], r["algorithm"])] = (
                f"{r['accuracy']:.2f} / {M(r['end_median'])} ({r['timeouts']}) / {r['events_exposed_median']:,.0f}")
        out = pd.DataFrame({"β": wide.index, **{a: [cells[(b, a)] for b in wide.index] for a in ALGS}})
        print(md(out))
    section("Study 1: wrong and undecided robots at the end (mean share), dmmd")
    d = t[t["algorithm"] == "dmmd"]
    print(md(pd.DataFrame({"env": d["env"], "β": d["weibull_shape"], "wrong": d["frac_wrong"].round(3),
                           "undecided": d["frac_undecided"].round(3)})))

    fig = figure(11, 6.2)
    axes = fig.subplots(2, 3, sharex=True)
    for i, env in enumerate(("easy", "difficult")):
        e = t[t["env"] == env]
        for alg in ALGS:
            a = e[e["algorithm"] == alg].sort_values("weibull_shape")
            kw = dict(color=F.algorithm_color(alg, ALGS), marker="o", label=F.algorithm_label(alg))
            axes[i, 0].plot(a["weibull_shape"], a["accuracy"], **kw)
            axes[i, 1].plot(a["weibull_shape"], a["end_median"], **kw)
            axes[i, 2].plot(a["weibull_shape"], a["events_exposed_median"], **kw)
        axes[i, 0].set_ylabel(f"{env}\nmean accuracy")
        axes[i, 0].set_ylim(0, 1.03)
        axes[i, 1].set_ylabel("median end tick")
        log_axis(axes[i, 1], [5e5, 1e6, 2e6, 5e6, 1e7])
        axes[i, 1].axhline(1e7, color="grey", ls="--", lw=0.8)
        axes[i, 2].set_ylabel("median events exposed")
        log_axis(axes[i, 2], [1e3, 2e3, 5e3, 1e4, 2e4, 5e4])
    for ax in axes.flat:
        ax.set_xscale("log")
        ax.set_xticks([0.5, 0.75, 1, 1.5, 2], ["0.5", "0.75", "1", "1.5", "2"])
        ax.minorticks_off()
        ax.axvline(1, color="grey", lw=0.6, ls=":")
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("Weibull shape β (1 = Poisson)")
    axes[0, 0].legend(loc="lower right")
    fig.suptitle("Hazard worlds with Weibull interarrival times (mean 1/rate), consensus, 64 runs a point; "
                 "dashed: the 10^7 cap")
    save(fig, "weibull.png")


def weibull_samples() -> None:
    ds = runs_of("world_weibull_samples")
    if ds is None or "samples" not in ds.tables:
        return
    runs = ds.runs
    s = ds.load("samples", columns=["run_id", "area", "x", "from_arrival"])
    s = s.merge(runs[["run_id", "weibull_shape", "env", "rate_0", "rate_1"]], on="run_id")
    s["true"] = np.where(s["area"] == 0, 1 / s["rate_0"], 1 / s["rate_1"])
    s["rel"] = s["x"] / s["true"]
    rows = []
    for (beta, env, area), g in s.groupby(["weibull_shape", "env", "area"], sort=True):
        fa, be = g[g["from_arrival"]], g[~g["from_arrival"]]
        rows.append({"weibull_shape": beta, "env": env, "area": int(area), "samples": len(g),
                     "from_arrival": len(fa) / len(g), "mean_rel": g["rel"].mean(),
                     "from_arrival_rel": fa["rel"].mean(), "between_rel": be["rel"].mean(),
                     "zeros": (g["x"] == 0).mean(), "cv2": g["x"].var() / g["x"].mean() ** 2,
                     "world_cv2": world_cv2(beta), "sample_mean": g["x"].mean(), "true_mean": g["true"].iloc[0]})
    t = pd.DataFrame(rows)
    ratio = (t.pivot_table(index=["weibull_shape", "env"], columns="area", values="sample_mean"))
    true = t.pivot_table(index=["weibull_shape", "env"], columns="area", values="true_mean")
    t.to_csv(OUT / "weibull_samples.csv", index=False)
    section("Study 1, mechanism: dmmd's interarrival samples (sweeps/world_weibull_samples.toml, 8 runs "
            "a cell), relative to the world's mean gap 1/rate")
    print(md(pd.DataFrame({
        "β": t["weibull_shape"], "env": t["env"], "area": t["area"], "samples": t["samples"].map("{:,}".format),
        "from arrival": t["from_arrival"].map("{:.0%}".format),
        "mean / true": t["mean_rel"].map("{:.2f}".format),
        "from arrival: mean / true": t["from_arrival_rel"].map("{:.2f}".format),
        "between events: mean / true": t["between_rel"].map("{:.2f}".format),
        "samples' CV²": t["cv2"].map("{:.2f}".format), "world's CV²": t["world_cv2"].map("{:.2f}".format)})))
    section("Study 1, mechanism: ratio of the two areas' sample means (what the beliefs compare) "
            "against the true ratio")
    r = (ratio[0] / ratio[1]).rename("samples").reset_index()
    r["true"] = (true[0] / true[1]).to_numpy()
    print(md(pd.DataFrame({"β": r["weibull_shape"], "env": r["env"], "sample ratio": r["samples"].round(2),
                           "true ratio": r["true"].round(2)})))

    fig = figure(10, 3.6)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    for env, ls in (("easy", "-"), ("difficult", "--")):
        for area, color in ((0, F.AREA_COLORS[0]), (1, F.AREA_COLORS[1])):
            a = t[(t["env"] == env) & (t["area"] == area)]
            lab = f"{env}, area {area}"
            ax1.plot(a["weibull_shape"], a["from_arrival_rel"], ls=ls, marker="o", color=color, label=lab)
            ax2.plot(a["weibull_shape"], a["between_rel"], ls=ls, marker="o", color=color, label=lab)
            ax3.plot(a["weibull_shape"], a["cv2"], ls=ls, marker="o", color=color, label=lab)
    b = np.linspace(0.5, 2, 50)
    ax3.plot(b, [world_cv2(x) for x in b], color="black", lw=1, label="world's gaps")
    ax3.axhline(1, color="grey", lw=0.8, ls=":", label="the robots' model (exponential)")
    ax1.set_title("first sample of a visit (from arrival)")
    ax2.set_title("later samples (between events)")
    ax3.set_title("spread of the samples (CV²)")
    for ax in (ax1, ax2):
        ax.set_ylabel("sample mean / world's mean gap")
        ax.axhline(1, color="grey", lw=0.8, ls=":")
        ax.set_ylim(0, 1.1)
    log_axis(ax3, [0.3, 0.5, 1, 2, 5])
    ax3.yaxis.set_major_formatter("{x:g}")
    ax1.legend(fontsize=8, loc="lower left", handlelength=3)
    ax3.legend(fontsize=7.5, loc="upper right", handlelength=3)
    for ax in (ax1, ax2, ax3):
        ax.set_xlabel("Weibull shape β")
        ax.grid(alpha=0.3)
    fig.suptitle("dmmd's interarrival samples in Weibull worlds (8 runs a cell, consensus)")
    save(fig, "weibull_samples.png")


# --- study 2: a swap -----------------------------------------------------------------------

def setting_label(r) -> str:
    if r["algorithm"] == "baseline":
        return "baseline"
    if r["forget"] > 0:
        return f"forget {r['forget']:g}"
    if r["ci_window"] > 0:
        return f"ci_window {int(r['ci_window'])}"
    return "full posterior (paper)"


def swap() -> None:
    ds = runs_of("world_swap")
    if ds is None:
        return
    runs = ds.runs.copy()
    runs["setting"] = runs.apply(setting_label, axis=1)
    ts = ds.load("timeseries", columns=["run_id", "tick", "n_0", "n_1", "n_undecided"])
    ts = ts.merge(runs[["run_id", "point", "n_robots"]], on="run_id")
    at = ts[ts["tick"] == SWAP].set_index("run_id")
    runs["old_at_swap"] = runs["run_id"].map(at["n_0"] / at["n_robots"])
    horizon = int(runs["max_ticks"].iloc[0])
    rows = []
    for thr in (0.5, 0.9):
        t = ga.time_to_redecide(runs, ds.load("timeseries", columns=["run_id", "tick", "n_0", "n_1"]),
                                threshold=thr)
        t = t.set_index("run_id")
        ok = t["redecide_tick"].astype("Float64").fillna(np.inf) <= horizon - HOLD
        runs[f"redecided_{thr}"] = runs["run_id"].map(ok)
        runs[f"time_{thr}"] = runs["run_id"].map(t["time_to_redecide"].astype(float).where(ok))
    for (point, alg, setting), g in runs.groupby(["point", "algorithm", "setting"], sort=True):
        rows.append({"point": point, "algorithm": alg, "setting": setting, "runs": len(g),
                     "old_answer_at_swap": g["old_at_swap"].mean(),
                     "accuracy_end": g["accuracy"].mean(), "undecided_end": g["frac_undecided"].mean(),
                     "redecided_majority": g["redecided_0.5"].mean(),
                     "time_majority_median": g["time_0.5"].median(),
                     "redecided_90": g["redecided_0.9"].mean(),
                     "time_90_median": g["time_0.9"].median(),
                     "events_exposed_median": g["events_exposed"].median()})
    t = pd.DataFrame(rows)
    t.to_csv(OUT / "swap.csv", index=False)
    section("Study 2: the rates swap at 3×10^6 ticks (sweeps/world_swap.toml, easy, 64 runs a row, "
            "10^7 ticks)")
    print(md(pd.DataFrame({
        "algorithm": t["algorithm"], "setting": t["setting"],
        "old answer at the swap": t["old_answer_at_swap"].map("{:.2f}".format),
        "new answer at 10^7": t["accuracy_end"].map("{:.2f}".format),
        "undecided at 10^7": t["undecided_end"].map("{:.2f}".format),
        "majority re-decided": t["redecided_majority"].map("{:.0%}".format),
        "median time to majority": t["time_majority_median"].map(M),
        "90% re-decided": t["redecided_90"].map("{:.0%}".format),
        "median time to 90%": t["time_90_median"].map(M)})))

    # accuracy around the swap
    ts["new"] = ts["n_1"] / ts["n_robots"]
    ts["old"] = ts["n_0"] / ts["n_robots"]
    mean = ts.groupby(["point", "tick"])[["new", "old"]].mean().reset_index()
    settings = runs.groupby("point")[["algorithm", "setting"]].first()
    order = ["full posterior (paper)", "ci_window 10", "ci_window 20", "forget 0.003", "forget 0.01",
             "forget 0.03", "forget 0.1"]
    colors = dict(zip(order, ["#000000", "#bcbd22", "#17becf", "#9ecae1", "#4292c6", "#08519c", "#d62728"]))
    fig = figure(12, 6.2)
    axes = fig.subplots(2, 3, sharex=True, sharey=True)
    base_pt = settings.index[settings["algorithm"] == "baseline"][0]
    bm = mean[mean["point"] == base_pt]
    for j, alg in enumerate(["dmmd", "dmmd_sharing", "dmmd_high_prior"]):
        for i, col in enumerate(("old", "new")):
            ax = axes[i, j]
            ax.plot(bm["tick"], bm[col], color="grey", lw=2.2, alpha=0.6, label="baseline")
            for setting in order:
                pts = settings.index[(settings["algorithm"] == alg) & (settings["setting"] == setting)]
                if not len(pts):
                    continue
                m = mean[mean["point"] == pts[0]]
                ax.plot(m["tick"], m[col], color=colors[setting], lw=1.2, label=setting)
            ax.axvline(SWAP, color="red", lw=0.8, ls="--")
            ax.set_ylim(0, 1)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(F.algorithm_label(alg))
            else:
                ax.set_xlabel("tick")
        axes[0, 0].set_ylabel("robots holding the OLD answer\n(area 0; mean over 64 runs)")
        axes[1, 0].set_ylabel("robots holding the NEW answer\n(area 1)")
    axes[0, 0].legend(fontsize=7.5, loc="upper left")
    axes[0, 0].xaxis.set_major_formatter(F._ticks_fmt)
    fig.suptitle("Easy world, rates swapped at tick 3×10^6 (red dashes), no termination")
    save(fig, "swap_accuracy.png")

    fig = figure(7.5, 4.2)
    ax = fig.subplots()
    b = runs[runs["algorithm"] == "baseline"]
    curves = [("baseline", b, "grey", 2.2)] + [
        (f"DMMD, {s}", runs[(runs["algorithm"] == "dmmd") & (runs["setting"] == s)], colors[s], 1.4)
        for s in order]
    for label, g, color, lw in curves:
        x = np.sort(g["time_0.5"].dropna().to_numpy())
        y = np.arange(1, len(x) + 1) / len(g)
        ax.step(np.r_[0, x, horizon - SWAP - HOLD], np.r_[0, y, y[-1] if len(y) else 0], where="post",
                color=color, lw=lw, label=f"{label} ({len(x)}/{len(g)})")
    ax.set_xlabel("ticks after the swap")
    ax.set_xlim(0, horizon - SWAP - HOLD)
    ax.xaxis.set_major_formatter(F._ticks_fmt)
    ax.grid(alpha=0.3)
    ax.set_ylabel("share of runs re-decided\n(majority on the new answer, held to the end)")
    ax.legend(fontsize=7.5, loc="center right")
    fig.suptitle("Time to re-decide after the swap (time_to_redecide, threshold 0.5, held ≥ 10^6 ticks)",
                 fontsize=10)
    save(fig, "swap_redecide.png")


# --- study 3: noisy detection --------------------------------------------------------------

def noise() -> None:
    ds = runs_of("world_noise")
    if ds is None:
        return
    runs = ds.runs.copy()
    d, f = runs["detect_prob"], runs["false_alarm_rate"]
    runs["ratio"] = (d * runs["rate_1"] + f) / (d * runs["rate_0"] + f)
    rows = []
    for (alg, env, dp, fa), g in runs.groupby(["algorithm", "env", "detect_prob", "false_alarm_rate"], sort=False):
        rows.append({"algorithm": alg, "env": env, "detect_prob": dp, "false_alarm_rate": fa,
                     "false_alarm_per_low_rate": fa / g["rate_0"].iloc[0], "perceived_ratio": g["ratio"].iloc[0],
                     "runs": len(g), "accuracy": g["accuracy"].mean(),
                     "frac_wrong": (1 - g["accuracy"] - g["frac_undecided"]).mean(),
                     "frac_undecided": g["frac_undecided"].mean(),
                     "end_median": g["end_tick"].median(), "timeouts": int((g["reason"] == "timeout").sum()),
                     "events_observed_median": g["events_observed"].median(),
                     "events_exposed_median": g["events_exposed"].median(), "mean_t_obs": g["mean_t_obs"].mean()})
    t = pd.DataFrame(rows)
    t.to_csv(OUT / "noise.csv", index=False)
    for alg in ("dmmd", "baseline"):
        for env in ("easy", "difficult"):
            section(f"Study 3: {alg}, {env} (sweeps/world_noise.toml): accuracy / median end tick (timeouts); "
                    f"perceived ratio in brackets")
            e = t[(t["algorithm"] == alg) & (t["env"] == env)]
            out = {"false_alarm_rate (× lower rate)": [f"{x:g} ({x / 5e-5:g}×)" for x in sorted(e["false_alarm_rate"].unique())]}
            for dp in sorted(e["detect_prob"].unique(), reverse=True):
                c = e[e["detect_prob"] == dp].sort_values("false_alarm_rate")
                out[f"detect_prob {dp:g}"] = [f"{a:.2f} / {M(m)} ({to}) [{r:.2f}]" for a, m, to, r in
                                              zip(c["accuracy"], c["end_median"], c["timeouts"], c["perceived_ratio"])]
            print(md(pd.DataFrame(out)))

    # heat maps
    fig = figure(12, 6)
    axes = fig.subplots(2, 4)
    fas = sorted(t["false_alarm_rate"].unique())
    dps = sorted(t["detect_prob"].unique(), reverse=True)
    for i, alg in enumerate(("dmmd", "baseline")):
        for j, (env, what) in enumerate([(e, w) for w in ("accuracy", "end_median") for e in ("easy", "difficult")]):
            ax = axes[i, j]
            e = t[(t["algorithm"] == alg) & (t["env"] == env)]
            grid = e.pivot(index="detect_prob", columns="false_alarm_rate", values=what).loc[dps, fas]
            if what == "accuracy":
                im = ax.imshow(grid.to_numpy(), vmin=0.5, vmax=1, cmap="RdYlGn", aspect="auto")
                text = [[f"{v:.2f}" for v in row] for row in grid.to_numpy()]
            else:
                im = ax.imshow(np.log10(grid.to_numpy()), vmin=5.5, vmax=7, cmap="viridis_r", aspect="auto")
                text = [[M(v).replace(".00M", "M") for v in row] for row in grid.to_numpy()]
            for y, row in enumerate(text):
                for x, s in enumerate(row):
                    ax.text(x, y, s, ha="center", va="center", fontsize=7)
            ax.set_xticks(range(len(fas)), [f"{x / 5e-5:g}" for x in fas])
            ax.set_yticks(range(len(dps)), [f"{x:g}" for x in dps])
            ax.set_title(f"{F.algorithm_label(alg)}, {env}: {'accuracy' if what == 'accuracy' else 'median end tick'}",
                         fontsize=9)
            if i == 1:
                ax.set_xlabel("false_alarm_rate / lower true rate")
            if j == 0:
                ax.set_ylabel("detect_prob")
    fig.suptitle("Noisy detection, consensus, 64 runs a cell (end tick 10.0M: runs at the cap)")
    save(fig, "noise_grid.png")

    fig = figure(10.5, 3.9)
    ax1, ax2 = fig.subplots(1, 2)
    markers = {1.0: "o", 0.5: "s", 0.25: "^"}
    for alg in ("dmmd", "baseline"):
        for env, fill in (("easy", True), ("difficult", False)):
            for dp, mk in markers.items():
                c = t[(t["algorithm"] == alg) & (t["env"] == env) & (t["detect_prob"] == dp)]
                color = F.algorithm_color(alg, ALGS)
                for capped, alpha in ((False, 1.0), (True, 0.3)):
                    sel = c[(c["timeouts"] > c["runs"] / 2) == capped]
                    kw = dict(marker=mk, color=color, s=32, alpha=alpha,
                              facecolors=color if fill else "none")
                    label = None if capped else f"{F.algorithm_label(alg)}, {env}, detect_prob {dp:g}"
                    ax1.scatter(sel["perceived_ratio"] - 1, sel["accuracy"], label=label, **kw)
                    ax2.scatter(sel["perceived_ratio"] - 1, sel["end_median"], **kw)
    for ax in (ax1, ax2):
        ax.set_xscale("log")
        ax.set_xlabel("perceived ratio − 1, ρ − 1 = (d·r₁ + f) / (d·r₀ + f) − 1")
        ticks = [0.02, 0.05, 0.1, 0.2, 0.5, 1]
        ax.set_xticks(ticks, [f"{x:g}" for x in ticks])
        ax.minorticks_off()
        ax.grid(alpha=0.3)
    ax1.set_ylabel("mean accuracy")
    ax2.set_ylabel("median end tick")
    log_axis(ax2, [5e5, 1e6, 2e6, 5e6, 1e7])
    ax2.axhline(1e7, color="grey", ls="--", lw=0.8)
    fig.legend(*ax1.get_legend_handles_labels(), loc="outside right center", fontsize=7)
    fig.suptitle("Noisy detection against the ratio of the perceived rates (filled: easy, open: difficult; "
                 "faded: most runs at the 10^7 cap)", fontsize=10)
    save(fig, "noise_ratio.png")


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    pd.set_option("display.width", 250)
    print("# Hazard worlds: tables (sweeps/world_tables.py)")
    pairing()
    weibull()
    weibull_samples()
    swap()
    noise()
