"""Sensitivity indices of one output over one design, and the noise between repetitions.

Plain functions of arrays, knowing nothing of runs or files (``analyze.py`` feeds them):

- :func:`sobol_indices`: first-order and total Sobol' indices (Saltelli 2010 and Jansen
  estimators, SALib's ``sobol.analyze``) with bootstrap intervals over the design's base
  samples: SALib's normal half-width ``conf`` and the percentile interval ``lo``-``hi``
  of the same resamples;
- :func:`morris_indices`: Morris elementary effects (``mu``, ``mu_star``, ``sigma``),
  ``mu_star`` with a bootstrap half-width, effects per whole range of each parameter;
- :func:`noise`: how much of the variance of the point means is left-over noise of the
  repetitions, and how many repetitions would bring it to ``target``.

A simulation is noisy: each design point's output ``y = f(x) + e`` has a noise ``e``
with variance ``s2`` per run, ``s2 / R`` in the mean of ``R`` repetitions. Noise
independent between points (every point has its own seeds) leaves the Saltelli
estimators' numerators of S1 unbiased but adds ``s2 / R`` to the variance they divide by,
and adds ``s2 / R`` to the numerator of every total index. With ``eta`` the noise share
of the variance of the means: ``S1_est = (1 - eta) S1`` and ``ST_est = (1 - eta) ST + eta``.
The ``*_denoised`` columns invert that with the measured ``eta``; the bootstrap intervals
cover the sampling error of the estimates (noise included) but not this bias, which is
why ``eta`` should be small (docs/sensitivity.md).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

__all__ = ["sobol_indices", "morris_indices", "noise", "NOISE_TARGET"]

#: noise share of the variance of the point means below which a study's intervals are
#: called honest (docs/sensitivity.md, "How many repetitions")
NOISE_TARGET = 0.05
#: repetitions beyond which ``reps_for_target`` is empty (no signal worth the name)
MAX_REPS = 10**12


def _percentile(resamples: np.ndarray, conf_level: float) -> tuple[np.ndarray, np.ndarray]:
    q = (1 - conf_level) / 2
    return np.nanquantile(resamples, q, axis=0), np.nanquantile(resamples, 1 - q, axis=0)


def sobol_indices(problem: dict, y: np.ndarray, *, second_order: bool = False, bootstrap: int = 1000,
                  conf_level: float = 0.95, seed: int = 0, eta: float = 0.0) -> tuple[pd.DataFrame,
                                                                                         pd.DataFrame | None]:
    """Sobol' indices of ``y`` (one value per row of SALib's Saltelli design for
    ``problem``, in its order). Returns (one row per parameter: S1, S1_conf, S1_lo,
    S1_hi, ST, ST_conf, ST_lo, ST_hi, S1_denoised, ST_denoised; second-order pairs or
    None). ``eta``: the noise share of ``var(y)`` (:func:`noise`) for the denoised
    columns."""
    from SALib.analyze import sobol

    y = np.asarray(y, dtype=np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", UserWarning)
        res = sobol.analyze(problem, y, calc_second_order=second_order, num_resamples=bootstrap,
                            conf_level=conf_level, keep_resamples=True, seed=seed + 1)
    s1_lo, s1_hi = _percentile(np.asarray(res["S1_conf_all"]), conf_level)
    st_lo, st_hi = _percentile(np.asarray(res["ST_conf_all"]), conf_level)
    keep = 1.0 - eta if eta < 1 else float("nan")
    table = pd.DataFrame({
        "parameter": problem["names"],
        "S1": res["S1"], "S1_conf": res["S1_conf"], "S1_lo": s1_lo, "S1_hi": s1_hi,
        "ST": res["ST"], "ST_conf": res["ST_conf"], "ST_lo": st_lo, "ST_hi": st_hi,
        "S1_denoised": np.asarray(res["S1"]) / keep,
        "ST_denoised": (np.asarray(res["ST"]) - eta) / keep,
    })
    pairs = None
    if second_order:
        names = problem["names"]
        rows = [{"parameter": names[j], "parameter_2": names[k], "S2": res["S2"][j, k],
                 "S2_conf": res["S2_conf"][j, k]}
                for j in range(len(names)) for k in range(j + 1, len(names))]
        pairs = pd.DataFrame(rows)
    return table, pairs


def morris_indices(problem: dict, x: np.ndarray, y: np.ndarray, *, levels: int = 4,
                   bootstrap: int = 1000, conf_level: float = 0.95, seed: int = 0,
                   noise_var: float = 0.0) -> pd.DataFrame:
    """Morris screening of ``y`` over the trajectories ``x`` (SALib's Morris design in
    the unit cube). One row per parameter: mu, mu_star, mu_star_conf, sigma, and
    ``ee_noise_sd``, the spread an elementary effect gets from the noise of the means
    alone (``sqrt(2 noise_var) / delta``): a mu_star near it is indistinguishable from
    noise."""
    from SALib.analyze import morris

    y = np.asarray(y, dtype=np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", UserWarning)
        res = morris.analyze(problem, np.asarray(x, dtype=np.float64), y, num_resamples=bootstrap,
                             conf_level=conf_level, num_levels=levels, seed=seed + 1)
    delta = levels / (2.0 * (levels - 1))
    return pd.DataFrame({
        "parameter": problem["names"], "mu": np.asarray(res["mu"], dtype=float),
        "mu_star": np.asarray(res["mu_star"], dtype=float),
        "mu_star_conf": np.asarray(res["mu_star_conf"], dtype=float),
        "sigma": np.asarray(res["sigma"], dtype=float),
        "ee_noise_sd": math.sqrt(2.0 * max(noise_var, 0.0)) / delta,
    })


def noise(values: np.ndarray, target: float = NOISE_TARGET) -> dict:
    """Noise between repetitions, from ``values`` [points, reps] (NaN: missing runs).

    ``var_means``: variance of the point means over the design; ``run_var``: the mean
    within-point variance of single runs; ``noise_var = run_var / reps``, what of it is
    left in a point mean; ``noise_share`` (eta) = noise_var / var_means;
    ``noise_share_single_run``: the share of one run's variance that is noise (what
    ``reps = 1`` would give); ``reps_for_target``: repetitions that would bring eta down
    to ``target`` (the signal variance ``var_means - noise_var`` held fixed)."""
    v = np.asarray(values, dtype=np.float64)
    points, reps = v.shape
    counts = np.sum(~np.isnan(v), axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        means = np.nanmean(v, axis=1)
        within = np.nanvar(v, axis=1, ddof=1) if reps > 1 else np.full(points, np.nan)
    out = {"points": points, "reps": reps, "missing_runs": int(points * reps - counts.sum()),
           "mean": float(np.nanmean(means)) if np.isfinite(means).any() else float("nan"),
           "var_means": float(np.var(means, ddof=1)) if points > 1 else float("nan")}
    ok = counts > 1
    if reps < 2 or not ok.any():
        out.update(run_var=float("nan"), noise_var=float("nan"), noise_share=float("nan"),
                   noise_share_single_run=float("nan"), reps_for_target=None)
        return out
    run_var = float(np.mean(within[ok]))
    noise_var = float(np.mean(within[ok] / counts[ok]))
    var_means = out["var_means"]
    signal = var_means - noise_var
    # the sample variance of the means can fall below the noise it holds (no signal, or
    # few points): the share of the variance that is noise is then all of it, not 188%
    share = min(noise_var / var_means, 1.0) if var_means > 0 else float("nan")
    single = run_var / (signal + run_var) if signal + run_var > 0 else float("nan")
    ratio = run_var * (1 - target) / (target * signal) if signal > 0 else math.inf
    if ratio <= MAX_REPS:
        need = int(math.ceil(ratio))
    else:
        need = None  # no signal above the noise: no number of repetitions is enough to tell
    out.update(run_var=run_var, noise_var=noise_var, noise_share=share,
               noise_share_single_run=single, reps_for_target=need)
    return out
