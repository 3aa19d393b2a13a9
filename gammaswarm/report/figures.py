"""The paper's figures (Fig. 2a-c, 3a-c) from DataFrames, as matplotlib Figures.

Each function takes tables of :mod:`gammaswarm.analysis` and returns a
``matplotlib.figure.Figure`` built without pyplot (so nothing here picks a backend:
``gammaswarm report`` saves them with Agg; in a notebook they display as any figure).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pandas as pd
from matplotlib import colors as mcolors
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from ..analysis import WeibullFit, algorithm_order, rate_label

__all__ = ["algorithm_color", "algorithm_label", "interarrival_figure", "events_figure",
           "accuracy_time_figure", "accuracy_over_time_figure", "AREA_COLORS", "SERIES_COLORS"]

ALGORITHM_COLORS = {"dmmd": "#1f77b4", "dmmd_sharing": "#ff7f0e", "dmmd_high_prior": "#2ca02c",
                    "baseline": "#9467bd", "dmmd_sharing_weighted": "#8c564b",
                    "dmmd_info_gain": "#e377c2", "dmmd_skip": "#7f7f7f"}
_SPARE = ["#bcbd22", "#17becf", "#d62728", "#aec7e8", "#ffbb78", "#98df8a"]
ALGORITHM_LABELS = {"dmmd": "DMMD", "dmmd_sharing": "DMMD sharing", "dmmd_high_prior": "DMMD high prior",
                    "baseline": "baseline", "dmmd_sharing_weighted": "DMMD sharing, weighted",
                    "dmmd_info_gain": "DMMD info gain", "dmmd_skip": "DMMD skip"}
SERIES_COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
                 "#7f7f7f", "#bcbd22", "#17becf"]
AREA_COLORS = ["#3b6fb6", "#c8453a", "#4c9a52", "#b58a1b", "#7a4fa0", "#555555"]
AREA_NAMES = {0: "blue", 1: "red"}
TERMINATION_MARKERS = {"consensus": "o", "opinion": "^", "none": "s"}
TERMINATION_LABELS = {"consensus": "con.", "opinion": "op.", "none": "no term."}

_RC = {"font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 9,
       "xtick.labelsize": 9, "ytick.labelsize": 9}


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def algorithm_color(name: str, order: Sequence[str] = ()) -> str:
    """A fixed colour per known algorithm; others take spare colours in ``order``."""
    if name in ALGORITHM_COLORS:
        return ALGORITHM_COLORS[name]
    others = [a for a in order if a not in ALGORITHM_COLORS]
    i = others.index(name) if name in others else abs(hash(name))
    return _SPARE[i % len(_SPARE)]


def algorithm_label(name: str) -> str:
    return ALGORITHM_LABELS.get(name, name)


def _shade(color: str, amount: float) -> tuple:
    """``amount`` > 0 lightens towards white, < 0 darkens towards black."""
    rgb = np.array(mcolors.to_rgb(color))
    if amount >= 0:
        return tuple(rgb + (1 - rgb) * amount)
    return tuple(rgb * (1 + amount))


def _ticks_fmt(x: float, _pos=None) -> str:
    """Ticks as 0, 5k, 2.5M style labels for linear axes."""
    if x == 0:
        return "0"
    ax = abs(x)
    for div, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if ax >= div:
            v = x / div
            return f"{v:.0f}{suffix}" if float(v).is_integer() else f"{v:.3g}{suffix}"
    return f"{x:g}"


# --- Fig. 2a/2b ---------------------------------------------------------------------------

def _plural(n: int, word: str) -> str:
    return f"{n:,} {word}" + ("" if n == 1 else "s")


def interarrival_figure(samples: pd.DataFrame, rates: Sequence[float], fits: dict[int, WeibullFit],
                        title: str, bins: int = 50, quantile: float = 0.995,
                        correct_area: int | None = None) -> Figure:
    """Histograms of measured interarrival times, one panel per area (Fig. 2a, 2b):
    density of ``x`` (ticks) with the true exponential density ``rate * exp(-rate x)``
    (a Weibull of shape 1) and the fitted Weibull of ``fits[area]``.

    Each x axis stops at the ``quantile`` of that area's samples (the count beyond is
    written on the panel; the density is still normalised over all samples). The panel
    of ``correct_area`` (the lowest rate) says so in its title.
    """
    K = len(rates)
    with _rc():
        fig = _figure(4.4 * K, 4.0)
        axes = fig.subplots(1, K, squeeze=False)[0]
        for k, ax in enumerate(axes):
            x = samples.loc[samples["area"] == k, "x"].to_numpy(dtype=float)
            rate = float(rates[k])
            xmax = max(float(np.quantile(x, quantile)) if len(x) else 3 / rate, 1.0)
            # samples are whole ticks: whole-tick bins of equal width avoid aliasing
            width = max(1, math.ceil(xmax / bins))
            edges = np.arange(0, xmax + width, width, dtype=float)
            xmax = float(edges[-1])
            color = AREA_COLORS[k % len(AREA_COLORS)]
            head = f"({'ab'[k]}) " if K == 2 else ""
            tags = [AREA_NAMES[k]] if K == 2 and k in AREA_NAMES else []
            tags += ["correct"] if k == correct_area else []
            name = f"area {k}" + (f" ({', '.join(tags)})" if tags else "")
            ax.set_title(f"{head}{name}, rate {rate_label(rate)} per tick", loc="left")
            if len(x):
                inside = x <= xmax
                w = np.full(int(inside.sum()), 1.0 / (len(x) * (edges[1] - edges[0])))
                ax.hist(x[inside], bins=edges, weights=w, color=color, alpha=0.45,
                        edgecolor=color, linewidth=0.6, label=f"measured (n = {len(x):,})")
            grid = np.linspace(0, xmax, 400)
            ax.plot(grid, rate * np.exp(-rate * grid), color="black", lw=1.6, ls="--",
                    label=f"true distribution\n(exponential, mean {1 / rate:,.0f} ticks)")
            fit = fits.get(k)
            if fit is not None and np.isfinite(fit.shape):
                g = grid[1:]
                ax.plot(g, fit.pdf(g), color=_shade(color, -0.35), lw=2.0,
                        label=f"fitted Weibull\n(shape {fit.shape:.3f}, scale {fit.scale:,.0f} ticks)")
            ax.set_xlim(0, xmax)
            ax.set_ylim(bottom=0)
            ax.xaxis.set_major_formatter(FuncFormatter(_ticks_fmt))
            ax.yaxis.get_major_formatter().set_powerlimits((-3, 3))
            ax.set_xlabel("measured interarrival time (ticks)")
            ax.set_ylabel("density (per tick)")
            ax.legend(loc="upper right", frameon=True, framealpha=0.85, edgecolor="none")
            if len(x):
                beyond = int((x > xmax).sum())
                lines = [f"sample mean {x.mean():,.0f} ticks = {x.mean() * rate:.2f} x true mean"]
                if fit is not None and fit.n_zero:
                    lines.append(f"{_plural(fit.n_zero, 'zero sample')} left out of the fit")
                if beyond:
                    lines.append(f"{_plural(beyond, 'sample')} beyond {_ticks_fmt(xmax)} ticks not drawn")
                ax.text(0.97, 0.50, "\n".join(lines), transform=ax.transAxes, ha="right", va="top",
                        fontsize=8, color="#333333",
                        bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "none", "pad": 2})
            else:
                ax.text(0.5, 0.5, "no samples", transform=ax.transAxes, ha="center")
        fig.suptitle(title, fontsize=10.5)
    return fig


# --- Fig. 2c ------------------------------------------------------------------------------

def events_figure(runs: pd.DataFrame, settings: Sequence[tuple[tuple, str]],
                  algorithms: Sequence[str] | None = None, log: bool | None = None) -> Figure:
    """Box plots of events observed per run (summed over robots), per algorithm and
    environment setting (Fig. 2c): lighter boxes for the first setting (the paper: easy),
    darker for the next (difficult). ``settings`` lists ``((env, rates), label)``.
    ``log``: log y axis (default: when the boxes span more than a factor 30).
    """
    algorithms = list(algorithms or algorithm_order(runs["algorithm"]))
    S = len(settings)
    shades = np.linspace(0.45, -0.3, S) if S > 1 else [0.0]
    width = 0.8 / S if S > 1 else 0.5
    data, pos, cols = [], [], []
    for i, alg in enumerate(algorithms):
        for j, ((env, rates), _label) in enumerate(settings):
            sel = runs[(runs["algorithm"] == alg) & (runs["env"] == env) & (runs["rates"] == rates)]
            data.append(sel["events_observed"].to_numpy(dtype=float))
            pos.append(i + (j - (S - 1) / 2) * width)
            cols.append(_shade(algorithm_color(alg, algorithms), shades[j]))
    nonempty = [d for d in data if len(d)]
    if log is None:
        lo = min((d.min() for d in nonempty), default=1)
        hi = max((d.max() for d in nonempty), default=1)
        log = lo > 0 and hi / lo > 30
    with _rc():
        fig = _figure(max(4.8, 1.35 * len(algorithms) * max(S, 1) ** 0.5 + 1.6), 4.0)
        ax = fig.subplots()
        keep = [i for i, d in enumerate(data) if len(d)]
        bp = ax.boxplot([data[i] for i in keep], positions=[pos[i] for i in keep],
                        widths=width * 0.85, patch_artist=True, showfliers=True,
                        medianprops={"color": "black", "lw": 1.4},
                        flierprops={"marker": "o", "markersize": 3, "alpha": 0.6})
        for patch, i in zip(bp["boxes"], keep):
            patch.set_facecolor(cols[i])
            patch.set_edgecolor("#333333")
        counts = [[len(data[i * S + j]) for j in range(S)] for i in range(len(algorithms))]
        ax.set_xticks(range(len(algorithms)),
                      [f"{algorithm_label(a)}\n(n = {', '.join(str(c) for c in counts[i])})"
                       for i, a in enumerate(algorithms)])
        ax.set_xlim(-0.6, len(algorithms) - 0.4)
        if log:
            ax.set_yscale("log")
            ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 3.0, 5.0)))
            ax.yaxis.set_major_formatter(FuncFormatter(_ticks_fmt))
            ax.yaxis.set_minor_formatter(NullFormatter())
        else:
            ax.set_ylim(bottom=0)
            ax.yaxis.set_major_formatter(FuncFormatter(_ticks_fmt))
        ax.set_ylabel("events observed per run (all robots)" + (", log scale" if log else ""))
        ax.set_title("(c) number of observations" + (f", {settings[0][1]}" if S == 1 else ""), loc="left")
        ax.grid(axis="y", alpha=0.3)
        if S > 1:
            handles = [Patch(facecolor=_shade("#777777", shades[j]), edgecolor="#333333", label=lab)
                       for j, (_s, lab) in enumerate(settings)]
            ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=min(S, 3),
                      frameon=False, fontsize=8.5)
    return fig


# --- Fig. 3a/3b ---------------------------------------------------------------------------

def _log_ticks_axis(ax, lo: float, hi: float) -> None:
    ax.set_xscale("log")
    ax.set_xlim(lo, hi)
    ax.xaxis.set_major_locator(LogLocator(base=10, numticks=20))
    ax.xaxis.set_minor_locator(LogLocator(base=10, subs=np.arange(2, 10), numticks=20))
    ax.xaxis.set_minor_formatter(NullFormatter())


def accuracy_time_figure(runs: pd.DataFrame, title: str, letter: str | None = None,
                         algorithms: Sequence[str] | None = None) -> Figure:
    """Accuracy at termination against termination time, one point per run (Fig. 3a,
    3b): colour = algorithm, marker = termination criterion (filled: consensus, open:
    opinion selection), log time axis up to the cap (``max_ticks``, dashed line). Runs
    that timed out all end at the cap; they are drawn in a strip to the right, one
    column per algorithm and criterion, so that the series stay distinguishable."""
    algorithms = list(algorithms or algorithm_order(runs["algorithm"]))
    terms = list(dict.fromkeys(runs["termination"]))
    cap = float(runs["max_ticks"].max())
    timeout = runs["reason"] == "timeout"
    t = runs.loc[~timeout, "end_tick"].astype(float).clip(lower=1)
    first = min(float(t.min()) if len(t) else cap / 100, cap / 10)
    lo = 10 ** math.floor(math.log10(max(first, 1)))
    hi = cap * 10 ** 0.08
    combos = [(a, m) for a in algorithms for m in terms
              if ((runs["algorithm"] == a) & (runs["termination"] == m)).any()]
    strip_combos = [c for c in combos
                    if (timeout & (runs["algorithm"] == c[0]) & (runs["termination"] == c[1])).any()]
    with _rc():
        fig = _figure(7.6 if strip_combos else 6.8, 4.4)
        if strip_combos:
            ax, axs = fig.subplots(1, 2, sharey=True,
                                   width_ratios=[6, max(1.0, 0.28 * len(strip_combos))])
        else:
            ax, axs = fig.subplots(), None
        handles = []
        for alg, term in combos:
            sel = runs[(runs["algorithm"] == alg) & (runs["termination"] == term)]
            color = algorithm_color(alg, algorithms)
            marker = TERMINATION_MARKERS.get(term, "D")
            filled = term != "opinion"
            style = dict(s=26, marker=marker, facecolors=color if filled else "none", edgecolors=color,
                         linewidths=1.1, alpha=0.7, zorder=3)
            done = sel[sel["reason"] != "timeout"]
            ax.scatter(done["end_tick"].astype(float).clip(lower=1), done["accuracy"].astype(float),
                       **style)
            late = sel[sel["reason"] == "timeout"]
            if axs is not None and len(late):
                i = strip_combos.index((alg, term))
                axs.scatter(np.full(len(late), i, dtype=float), late["accuracy"].astype(float), **style)
            n_to = len(late)
            handles.append(Line2D([], [], ls="", marker=marker, color=color,
                                  markerfacecolor=color if filled else "none", markersize=6,
                                  label=f"{algorithm_label(alg)} {TERMINATION_LABELS.get(term, term)} "
                                        f"({len(sel)} runs" + (f", {n_to} timed out)" if n_to else ")")))
        ax.axvline(cap, color="#666666", ls="--", lw=1, zorder=1)
        if runs["accuracy"].isna().all():
            ax.text(0.5, 0.5, "no correct area (tied rates):\naccuracy undefined", transform=ax.transAxes,
                    ha="center", va="center", color="#555555")
        _log_ticks_axis(ax, lo, hi)
        ax.set_ylim(-0.04, 1.04)
        ax.set_xlabel("termination time (ticks, log scale)")
        ax.set_ylabel("accuracy (fraction of robots correct)")
        head = f"({letter}) " if letter else ""
        ax.set_title(f"{head}{title}", loc="left")
        ax.grid(alpha=0.3, which="major")
        if axs is not None:
            axs.set_xlim(-0.6, len(strip_combos) - 0.4)
            axs.set_xticks([])
            axs.set_xlabel(f"timed out\n(at {_ticks_fmt(cap)})", fontsize=8.5)
            axs.grid(alpha=0.3, axis="y")
            axs.set_facecolor("#f6f6f6")
            axs.tick_params(axis="y", left=False)
        (axs if axs is not None else ax).legend(
            handles=handles, loc="center left", bbox_to_anchor=(1.04, 0.5), frameon=False,
            title="algorithm, termination", title_fontsize=8.5, fontsize=8.5)
    return fig


# --- Fig. 3c ------------------------------------------------------------------------------

_LINESTYLES = ["-", "--", ":", "-.", (0, (5, 1, 1, 1)), (0, (3, 1, 1, 1, 1, 1))]


def accuracy_over_time_figure(table: pd.DataFrame, series: Sequence[tuple[dict, str, str]],
                              title: str, inset_ticks: float | None = 3e6,
                              band: tuple[str, str] = ("q25", "q75"),
                              all_decided: Sequence[np.ndarray] | None = None) -> Figure:
    """Fraction of robots with the correct opinion over time (Fig. 3c) from
    :func:`gammaswarm.analysis.accuracy_over_time`: per series the mean over the runs
    still running (line) and a band between the ``band`` columns (default the
    interquartile range); runs are dropped after they end. When the table has the
    ``decided_*`` columns, a second row shows the fraction of robots decided (any
    opinion; the paper reads "complete opinions" and "all selected an opinion" off its
    Fig. 3c), with a tick mark at the top for every run's first tick at which all its
    robots were decided (``all_decided``: one array of such ticks per series, NaN-free).
    A second column shows the first ``inset_ticks`` ticks (the paper's inset; drawn when
    the data go beyond 1.5 times that). The bottom row: the share of runs still running
    (solid) and, dashed, the share in which every robot has been decided by then.
    ``series`` lists ``(key values, label, colour)``."""
    xmax = float(table["tick"].max()) if len(table) else 1.0
    zoom = inset_ticks is not None and xmax > 1.5 * inset_ticks
    decided = "decided_mean" in table.columns
    rows = 3 if decided else 2
    with _rc():
        fig = _figure(11.0 if zoom else 7.0, 7.6 if decided else 5.4)
        grid = fig.subplots(rows, 2 if zoom else 1, squeeze=False,
                            height_ratios=[3.2, 2.4, 1.3] if decided else [3.2, 1], sharex="col")
        cols = [(0, xmax)] + ([(1, inset_ticks)] if zoom else [])
        handles = []
        for i, (values, label, color) in enumerate(series):
            sel = table
            for k, v in values.items():
                sel = sel[sel[k] == v]
            sel = sel.sort_values("tick")
            if sel.empty:
                continue
            x = sel["tick"].to_numpy(dtype=float)
            total = int(sel["total"].iloc[0])
            # with the decided row the bottom panel uses solid/dashed for its two curves,
            # so series are told apart by colour only
            ls = "-" if decided else _LINESTYLES[i % len(_LINESTYLES)]
            for c, lim in cols:
                ax, axn = grid[0, c], grid[rows - 1, c]
                ax.fill_between(x, sel[band[0]], sel[band[1]], color=color, alpha=0.16, lw=0)
                ax.plot(x, sel["mean"], color=color, lw=1.6)
                axn.plot(x, sel["running"] / total, color=color, lw=1.6, ls=ls, drawstyle="steps-post")
                if decided:
                    axd = grid[1, c]
                    axd.fill_between(x, sel["decided_q25"], sel["decided_q75"], color=color,
                                     alpha=0.16, lw=0)
                    axd.plot(x, sel["decided_mean"], color=color, lw=1.6)
                    axn.plot(x, sel["all_decided"], color=color, lw=1.2, ls="--",
                             drawstyle="steps-post", alpha=0.9)
                    if all_decided is not None and i < len(all_decided) and len(all_decided[i]):
                        ticks = np.asarray(all_decided[i], dtype=float)
                        ticks = ticks[ticks <= lim]
                        axd.plot(ticks, np.full(len(ticks), 1.04 + 0.025 * (i % 3)), ls="",
                                 marker="|", markersize=6, color=color, alpha=0.6)
            handles.append(Line2D([], [], color=color, lw=1.8, ls=ls, label=f"{label} ({total} runs)"))
        for c, lim in cols:
            ax, axn = grid[0, c], grid[rows - 1, c]
            panels = [ax] + ([grid[1, c]] if decided else [])
            for a in panels:
                a.set_ylim(-0.02, 1.13 if (decided and a is not ax) else 1.02)
                a.set_xlim(0, max(lim, 1))  # runs that all ended at tick 0
                a.grid(alpha=0.3)
            axn.set_ylim(-0.03, 1.05)
            axn.yaxis.set_major_formatter(FuncFormatter(lambda v, _p: f"{v:.0%}"))
            axn.set_xlabel("time (ticks)")
            axn.xaxis.set_major_formatter(FuncFormatter(_ticks_fmt))
            axn.grid(alpha=0.3)
            if c == 0:
                ax.set_ylabel("fraction of robots correct")
                if decided:
                    grid[1, 0].set_ylabel("fraction of robots\ndecided (any opinion)")
                axn.set_ylabel("runs: running (solid),\nall decided (dashed)" if decided
                               else "runs still\nrunning", fontsize=9)
                if zoom:
                    ax.set_title("whole run", loc="left", fontsize=9.5)
            else:
                ax.set_title(f"first {_ticks_fmt(lim)} ticks (the paper's inset)", loc="left", fontsize=9.5)
        handles.append(Patch(color="#999999", alpha=0.3,
                             label="interquartile range" if band == ("q25", "q75") else f"{band[0]}-{band[1]}"))
        if decided:
            handles.append(Line2D([], [], ls="", marker="|", markersize=8, color="#555555",
                                  label="a run's first tick with all robots decided"))
        width_in = fig.get_figwidth()
        longest = max(len(h.get_label()) for h in handles)
        ncol = max(1, min(len(handles), int(width_in * 15 // (longest + 6))))
        fig.legend(handles=handles, loc="outside lower center", ncol=ncol, frameon=False)
        fig.suptitle(title, fontsize=11)
    return fig


class _rc:
    """Apply the report's rcParams while a figure is built."""

    def __enter__(self):
        import matplotlib
        self._ctx = matplotlib.rc_context(_RC)
        self._ctx.__enter__()
        return self

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)
