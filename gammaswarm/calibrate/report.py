"""``DIR/report.md`` and its figures: the marginal and pairwise posteriors (or, for
optimize, the trials coloured by distance), the targets against their simulated values
at the best point and across the posterior, and the tolerance per generation."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..result import atomic_write

__all__ = ["write_report"]


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v).lower() if isinstance(v, bool) else str(v)


def _numeric(p, col):
    """Values to plot: choices as their index."""
    if p.kind == "choice":
        return col.map({c: i for i, c in enumerate(p.choices)}).to_numpy(dtype=float)
    return col.to_numpy(dtype=float)


def _save(fig, path: Path, dpi: int) -> None:
    import matplotlib.pyplot as plt

    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png", metadata={"Software": None}))
    plt.close(fig)


def _axis(ax, p, which="x"):
    set_scale = ax.set_xscale if which == "x" else ax.set_yscale
    set_ticks = ax.set_xticks if which == "x" else ax.set_yticks
    if p.kind == "choice":
        set_ticks(range(len(p.choices)), [_fmt(c) for c in p.choices])
    elif p.log:
        from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

        set_scale("log")
        axis = ax.xaxis if which == "x" else ax.yaxis
        # 1, 2, 5 x 10^k, plainly written: no crowded labels on a short log axis
        axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_formatter(NullFormatter())


def write_report(out: Path, spec, samples, history, summary, dpi: int = 110) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = {}
    abc = spec.method == "abc"
    params = list(spec.parameters)
    best = summary["best"]["values"]
    rows = samples if abc else samples.sort_values("distance", kind="stable").head(
        max(1, int(np.ceil(0.1 * len(samples)))))
    rw = rows["weight"].to_numpy(dtype=float) if abc else np.ones(len(rows))

    # marginals
    n = len(params)
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 2.8), squeeze=False)
    for ax, p in zip(axes[0], params):
        v = _numeric(p, rows[p.name])
        if p.kind == "choice":
            heights = [rw[v == i].sum() / rw.sum() for i in range(len(p.choices))]
            ax.bar(range(len(p.choices)), heights, color="tab:blue", alpha=0.7)
        else:
            lo, hi = p.low, p.high
            bins = (np.geomspace(lo, hi, 25) if p.log else np.linspace(lo, hi, 25))
            ax.hist(v, bins=bins, weights=rw, density=True, color="tab:blue", alpha=0.7)
        bv = best[p.name]
        ax.axvline(p.choices.index(bv) if p.kind == "choice" else bv, color="tab:red", lw=1.5,
                   label="best")
        _axis(ax, p)
        ax.set_xlabel(p.name)
        ax.set_yticks([])
    axes[0][0].legend(fontsize=7)
    fig.suptitle("posterior marginals (weighted), best point in red" if abc
                 else "best 10% of the trials, best point in red", fontsize=9)
    fig.tight_layout()
    _save(fig, out / "marginals.png", dpi)
    paths["marginals"] = out / "marginals.png"

    # pairs
    if n >= 2:
        fig, axes = plt.subplots(n, n, figsize=(2.4 * n, 2.4 * n), squeeze=False)
        pts = samples if abc else history
        col = (samples["weight"].to_numpy(dtype=float) if abc
               else history["distance"].to_numpy(dtype=float))
        for i, pi in enumerate(params):
            for j, pj in enumerate(params):
                ax = axes[i][j]
                if i == j:
                    v = _numeric(pi, rows[pi.name])
                    ax.hist(v, bins=20, weights=rw, color="tab:blue", alpha=0.7)
                    ax.set_yticks([])
                else:
                    x, y = _numeric(pj, pts[pj.name]), _numeric(pi, pts[pi.name])
                    jit = lambda p, a: a + (np.random.default_rng(0).uniform(-0.15, 0.15, len(a))
                                            if p.kind == "choice" else 0)
                    if abc:
                        ax.scatter(jit(pj, x), jit(pi, y), s=6 + 400 * col / col.max(), alpha=0.5,
                                   color="tab:blue")
                    else:
                        fin = np.isfinite(col)
                        ax.scatter(jit(pj, x)[fin], jit(pi, y)[fin], c=-np.log1p(col[fin]), s=8,
                                   cmap="viridis")
                    ax.plot([pj.choices.index(best[pj.name]) if pj.kind == "choice" else best[pj.name]],
                            [pi.choices.index(best[pi.name]) if pi.kind == "choice" else best[pi.name]],
                            "r*", ms=9)
                    _axis(ax, pj, "x")
                    _axis(ax, pi, "y")
                if i == n - 1:
                    ax.set_xlabel(pj.name, fontsize=8)
                if j == 0 and i != j:
                    ax.set_ylabel(pi.name, fontsize=8)
                ax.tick_params(labelsize=6)
        fig.suptitle("pairwise: posterior samples sized by weight" if abc
                     else "pairwise: every trial, brighter = closer", fontsize=9)
        fig.tight_layout()
        _save(fig, out / "pairs.png", dpi)
        paths["pairs"] = out / "pairs.png"

    # targets
    m = len(spec.targets)
    fig, axes = plt.subplots(1, m, figsize=(3.2 * m, 2.8), squeeze=False)
    for ax, t, entry in zip(axes[0], spec.targets, summary["targets"]):
        s = rows[f"sim_{t.name}"].to_numpy(dtype=float)
        ok = np.isfinite(s)
        if ok.any():
            ax.hist(s[ok], bins=20, weights=rw[ok], color="tab:blue", alpha=0.6,
                    label="posterior" if abc else "best 10%")
        ax.axvspan(t.value - t.sd, t.value + t.sd, color="k", alpha=0.12, label="observed ± sd")
        ax.axvline(t.value, color="k", lw=1.5)
        sb = entry["simulated_at_best"]
        if sb == sb:
            ax.axvline(sb, color="tab:red", lw=1.5, ls="--", label="at best")
        ax.set_title(f"{t.name}: {t.label}", fontsize=7)
        ax.set_yticks([])
        ax.tick_params(labelsize=7)
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    _save(fig, out / "targets.png", dpi)
    paths["targets"] = out / "targets.png"

    # progress of the method
    fig, ax = plt.subplots(figsize=(4.5, 2.8))
    if abc:
        g = [x["generation"] for x in summary["generations"]]
        ax.plot(g, [x["eps"] for x in summary["generations"]], "o-", label="tolerance eps")
        ax.plot(g, [x["median_distance"] for x in summary["generations"]], "s--",
                label="median kept distance")
        ax.set_xlabel("generation")
    else:
        d = history["distance"].to_numpy(dtype=float)
        ax.plot(np.arange(len(d)), d, ".", ms=3, alpha=0.5, label="trial")
        ax.plot(np.arange(len(d)), np.minimum.accumulate(np.where(np.isfinite(d), d, np.inf)), "-",
                label="best so far")
        ax.set_xlabel("trial")
    ax.set_yscale("log")
    ax.set_ylabel("distance")
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, out / "progress.png", dpi)
    paths["progress"] = out / "progress.png"

    atomic_write(out / "report.md",
                 lambda tmp: Path(tmp).write_text(_markdown(spec, summary, paths), encoding="utf-8"))
    paths["report"] = out / "report.md"
    return paths


def _markdown(spec, summary, paths) -> str:
    abc = spec.method == "abc"
    lines = [f"# Calibration: {spec.source}", ""]
    if spec.description:
        lines += [spec.description, ""]
    ev = summary.get("evaluations", {})
    method = (f"ABC-SMC, population {spec.population}, {spec.rounds} generations of "
              f"{spec.batch} sets" if abc else
              f"Optuna TPE, {spec.budget} trials in rounds of {spec.batch}")
    lines += [f"{method}; {spec.reps} repetitions per design point, seed {spec.seed}; "
              f"{ev.get('sets', '?')} parameter sets, {ev.get('runs', '?')} runs.", ""]
    lines += ["## Parameters", "",
              "| parameter | range | median | 5% | 95% | best |", "|---|---|---|---|---|---|"]
    for p in spec.parameters:
        e = summary["parameters"][p.name]
        rng = ("{" + ", ".join(_fmt(c) for c in p.choices) + "}" if p.kind == "choice"
               else f"[{_fmt(p.low)}, {_fmt(p.high)}]" + (" log" if p.log else ""))
        lines.append(f"| {p.name} | {rng} | {_fmt(e['median'])} | {_fmt(e['q05'])} | "
                     f"{_fmt(e['q95'])} | {_fmt(e['best'])} |")
        if "probabilities" in e:
            probs = ", ".join(f"{k}: {v:.2f}" for k, v in e["probabilities"].items())
            lines.append(f"|  | ({probs}) | | | | |")
    lines += ["", ("Median, 5% and 95%: weighted quantiles of the final population."
                   if abc else f"Median, 5% and 95%: {summary.get('spread')} (not a posterior)."),
              f"Best: the evaluated set closest to the targets (distance "
              f"{summary['best']['distance']:.3g}).", "",
              "## Targets", "",
              "| target | statistic | observed | sd | at best | median (5%-95%) |",
              "|---|---|---|---|---|---|"]
    for t, e in zip(spec.targets, summary["targets"]):
        spread = (f"{_fmt(e['simulated_median'])} ({_fmt(e['simulated_q05'])}-{_fmt(e['simulated_q95'])})"
                  if "simulated_median" in e else "-")
        lines.append(f"| {t.name} | {t.label} | {_fmt(t.value)} | {_fmt(t.sd)} | "
                     f"{_fmt(e['simulated_at_best'])} | {spread} |")
    if abc:
        lines += ["", "## Generations", "", "| generation | tolerance | median kept distance | ESS |",
                  "|---|---|---|---|"]
        for g in summary["generations"]:
            lines.append(f"| {g['generation']} | {g['eps']:.3g} | {g['median_distance']:.3g} | "
                         f"{g['ess']:.1f} |")
    lines += ["", "## Figures", ""]
    for key in ("marginals", "pairs", "targets", "progress"):
        if key in paths:
            lines.append(f"![{key}]({paths[key].name})")
            lines.append("")
    return "\n".join(lines) + "\n"
