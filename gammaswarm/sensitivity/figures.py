"""Figures of a sensitivity analysis, as matplotlib Figures built without pyplot."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from .spec import SensitivitySpec, setting_label

__all__ = ["sobol_figure", "morris_figure"]

S1_COLOR, ST_COLOR, NOISE_COLOR = "#1f77b4", "#ff7f0e", "#9a9a9a"
XMIN, XMAX = -0.3, 1.3


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _compact(x: float, _pos=None) -> str:
    """Tick labels as 5k, 2.5M."""
    for div, suffix in ((1e6, "M"), (1e3, "k")):
        if abs(x) >= div:
            return f"{x / div:.3g}{suffix}"
    return f"{x:.3g}"


def _range_label(spec: SensitivitySpec, name: str) -> str:
    lo, hi = spec.ranges[name]
    scale = ", log" if name in spec.log else ""
    return f"{name}\n[{lo:g}, {hi:g}{scale}]"


def _noise_text(nz: pd.Series | None) -> str:
    if nz is None or not math.isfinite(nz.get("noise_share", float("nan"))):
        return "noise share n/a"
    return f"noise {100 * nz['noise_share']:.1f}% of var"


def _noise_of(noise: pd.DataFrame, output: str) -> pd.Series | None:
    rows = noise[noise["output"] == output]
    return rows.iloc[0] if len(rows) else None


def sobol_figure(indices: pd.DataFrame, noise: pd.DataFrame, spec: SensitivitySpec,
                 setting: dict) -> Figure:
    """First-order (S1) and total (ST) indices with their bootstrap intervals, one panel
    per output, parameters top to bottom in the file's order; a grey bar: the noise
    share of the variance of the point means."""
    outputs = list(dict.fromkeys(indices["output"]))
    names = spec.names
    d = len(names)
    fig = _figure(1.2 + 3.0 * len(outputs), 1.4 + 0.42 * (d + 1))
    axes = fig.subplots(1, len(outputs), sharey=True, squeeze=False)[0]
    y = np.arange(d + 1)[::-1].astype(float)          # last row: the noise bar
    for ax, output in zip(axes, outputs):
        t = indices[indices["output"] == output].set_index("parameter").loc[names]
        for shift, col, color, label in ((0.18, "S1", S1_COLOR, "S1 (first order)"),
                                         (-0.18, "ST", ST_COLOR, "ST (total)")):
            v = t[col].to_numpy()
            ax.barh(y[:d] + shift, v, height=0.34, color=color, label=label)
            # the percentile interval as it is (it need not contain a skewed estimate)
            lo, hi = t[f"{col}_lo"].to_numpy(), t[f"{col}_hi"].to_numpy()
            ax.hlines(y[:d] + shift, lo, hi, color="black", linewidth=0.8)
            ax.plot(np.r_[lo, hi], np.r_[y[:d], y[:d]] + shift, "|", color="black", markersize=5)
        nz = _noise_of(noise, output)
        share = nz["noise_share"] if nz is not None else float("nan")
        if math.isfinite(share):
            ax.barh(y[d], min(max(share, 0.0), 1.0), height=0.34, color=NOISE_COLOR, label="noise")
        ax.axvline(0, color="black", linewidth=0.6)
        # indices live in [0, 1]; estimates far outside (a tiny or heavy-tailed variance)
        # are clipped and written at the edge
        # (an output constant over the design has only NaN indices: the default span)
        left = max(XMIN, min(-0.05, _finite_min(t["S1_lo"], 0.0) - 0.02))
        right = min(XMAX, max(1.0, _finite_max(t["ST_hi"], 1.0) + 0.02))
        ax.set_xlim(left, right)
        for shift, col in ((0.18, "S1"), (-0.18, "ST")):
            for yi, v in zip(y[:d] + shift, t[col].to_numpy()):
                if v > right or v < left:
                    ax.text(right if v > right else left, yi, f"{v:.2g}", fontsize=7, va="center",
                            ha="right" if v > right else "left", color="white",
                            bbox={"facecolor": "black", "pad": 1, "linewidth": 0})
        ax.set_title(f"{output}\n({_noise_text(nz)})", fontsize=10)
        ax.set_xlabel("Sobol' index")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, [_range_label(spec, n) for n in names] + ["noise\n(between reps)"],
                       fontsize=8)
    axes[-1].legend(loc="lower right", fontsize=8)
    n_runs = spec.n_points * spec.reps
    fig.suptitle(f"Sobol' indices, {setting_label(setting)}: N = {spec.n} ({spec.n_points} points "
                 f"x {spec.reps} reps = {n_runs} runs), {100 * spec.conf_level:.0f}% bootstrap intervals",
                 fontsize=10)
    return fig


def morris_figure(indices: pd.DataFrame, noise: pd.DataFrame, spec: SensitivitySpec,
                  setting: dict) -> Figure:
    """Morris mu* (mean absolute elementary effect, per whole range) against sigma, one
    panel per output, with mu*'s bootstrap interval; the grey band: the spread noise
    alone gives an effect (below it a parameter cannot be told from noise)."""
    outputs = list(dict.fromkeys(indices["output"]))
    fig = _figure(0.6 + 3.8 * len(outputs), 4.0)
    axes = fig.subplots(1, len(outputs), squeeze=False)[0]
    for ax, output in zip(axes, outputs):
        t = indices[indices["output"] == output]
        x, s = t["mu_star"].to_numpy(), t["sigma"].to_numpy()
        top = max(_finite_max(x + t["mu_star_conf"].to_numpy(), 0.0), _finite_max(s, 0.0), 1e-12) * 1.15
        band = float(t["ee_noise_sd"].iloc[0])
        if band > 0:
            ax.axvspan(0, min(band, top), color=NOISE_COLOR, alpha=0.3, label="noise level")
        ax.plot([0, top], [0, top], color="black", linewidth=0.6, linestyle="--", label="sigma = mu*")
        ax.errorbar(x, s, xerr=t["mu_star_conf"].to_numpy(), fmt="o", color=S1_COLOR, ecolor="black",
                    elinewidth=0.8, capsize=2, markersize=5)
        for xi, si, name in zip(x, s, t["parameter"]):
            ax.annotate(name, (xi, si), textcoords="offset points", xytext=(4, 3), fontsize=8)
        ax.set_xlim(0, top)
        ax.set_ylim(0, top)
        ax.xaxis.set_major_formatter(FuncFormatter(_compact))
        ax.yaxis.set_major_formatter(FuncFormatter(_compact))
        ax.set_xlabel(f"mu* ({output} per whole range)")
        ax.set_ylabel("sigma")
        ax.set_title(f"{output} ({_noise_text(_noise_of(noise, output))})", fontsize=10)
        ax.grid(alpha=0.3)
    axes[-1].legend(loc="upper left", fontsize=8)
    fig.suptitle(f"Morris screening, {setting_label(setting)}: {spec.n} trajectories x "
                 f"{len(spec.names) + 1} points x {spec.reps} reps, {spec.levels} levels", fontsize=10)
    return fig


def _finite_min(values, default: float) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.min()) if v.size else default


def _finite_max(values, default: float) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.max()) if v.size else default
