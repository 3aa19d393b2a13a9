"""Two-sample tests holding the fast engine to the reference twin, on every scenario of
tests/scenarios.SCENARIOS.

For each scenario both implementations run a fixed number of repetitions with
different fixed seeds (the twin ``R_REF`` reps, seed ``SEED_REF``; the engine
``FAST_FACTOR`` times as many, seed ``SEED_FAST``: engine reps are cheap, and the
effective sample size of a two-sample test, n1 n2 / (n1 + n2), grows from R/2 to 2R/3).
One repetition gives one value of each run-level metric, so the values are
independent and identically distributed within a side, and each metric is compared
with a test that is valid for that:

* ``end_tick``, ``events_observed``, ``visits_<k>``, ``mean_t_obs``, ``mean_t_diss``
  (DMMD family) and ``mean_x_<k>`` (the mean interarrival sample of a run in area k, one
  number per run from the samples table): two-sample Kolmogorov-Smirnov
  (``scipy.stats.ks_2samp``). These are integer or ratio-of-integer valued; with ties
  the KS p-value is conservative, so ties cost power, never false alarms.
* ``accuracy``: categorical (it is k/N, mostly exactly 1.0): a chi-square test of
  homogeneity on the counts of each accuracy value, adjacent values merged until every
  expected count is >= 5, Fisher's exact test when two classes remain, p = 1 when both
  sides hold a single common value. Skipped with equal rates (accuracy is NaN).
* ``pooled_x_<k>``: the distribution of all interarrival samples x of area k, pooled
  over runs. Samples within a run are correlated (robots share events, beliefs drive
  t_obs), so a KS on pooled samples would be anti-conservative. Instead: bin x at the
  deciles of both sides' pooled samples, and compare the pooled bin proportions
  (ratio estimators sum_r c_rj / sum_r n_r) with a Wald test whose covariance is the
  cluster-robust (sandwich, runs as clusters) one, q = bins - 1 degrees of freedom,
  referred to F(q, G - 1) with G the runs of the smaller side (the usual small-sample
  reference of cluster-robust Wald tests). Runs are independent, so this is valid as
  the number of runs grows (120-400 per side here);
  test_pooled_test_holds_its_level_on_clustered_data checks it on synthetic clustered
  data, where a naive pooled KS rejects a true null far too often.

Significance level. All comparisons of this file form one family: ``N_COMPARISONS``
tests (counted from the metric lists: 446 for the 41 scenarios), family-wise error rate
FAMILY_ALPHA = 0.01 by Bonferroni, so each test rejects at
``ALPHA = 0.01 / N_COMPARISONS`` (2.2e-5). A failure therefore means (with 99%
confidence for the whole file) a real difference in distribution between the engine and
the twin; the seeds are fixed, so a pass is reproducible. Heavy tails (end_tick of
ci_window0, timeouts) do not bias KS, which is rank based; they only cost power.

Repetitions and runtime. The twin costs 2-100 ms per rep; R_REF is 200, and 120 for the
four slowest scenarios (70-100 ms per rep). The file's tests add up to ~330 s on the
shared 2-core machine (twin ~85%), 170 s of wall time on the suite's two workers
(pytest-xdist, pyproject.toml).

Calibration. (1) A/A: the engine against itself (seeds 1000+i vs 2000+i, i < 8, same
R and metrics): 1920 p-values, 4.2% below 0.05, 0.6% below 0.01, none below 0.001
(smallest 0.003); KS and the accuracy test are conservative (ties), the pooled test
near nominal (5.8% / 1.9%), which the F(q, G-1) reference keeps in check.
(2) The twin against the engine with the seeds used here and two other pairs
(303/404, 505/606): smallest p of 251 = 0.0047, 0.0047, 0.0058; 3.6%, 5.2%, 5.6% below
0.05. So the chosen seeds are not on a fluke edge: the margin to ALPHA is ~100x.
(An earlier exploration's KS p = 0.0003 on end_tick of ci_window0 at R = 100 is of the
size expected once in ~200 tests; here that test gives p = 0.44, 0.48, 0.18.)

Hazard-world scenarios (weibull_*, rate_*, detect_half, false_alarms, noisy_baseline,
forget*): with the seeds used here their smallest p of 121 is 0.0011 (rate_swap
events_observed); with the seed pairs 303/404 and 505/606 rate_swap gives 0.17 and 0.12,
weibull_regular 0.29 and 0.14, so no scenario sits near ALPHA. ``events_exposed`` is
compared where sensing is noisy (elsewhere it equals ``events_observed``).

Power check (the issue: "the reference-twin tests would fail if the warm-up rule or the
sliding window were dropped from the engine"), done once on a copy of the package
(PYTHONPATH to the copy, fresh NUMBA_CACHE_DIR; the shared tree was never edited):

* sliding window dropped (belief.add_to_window never evicts): 14 of 23 scenarios fail,
  e.g. high_prior_easy end_tick p = 5e-117, dmmd_easy mean_t_diss p = 1e-31,
  equal_rates mean_t_diss p = 8e-165. Not detected, as expected: the baselines,
  ci_window0 and diss_opinion (ci_window 0), and the runs whose rings rarely fill:
  one_robot, exposure (60 visits), sharing_difficult (200 samples), warmup_rare.
* warm-up dropped (dmmd.leave_nest: warm always False): with the original scenarios
  only 3 marginal failures (ci_window0 visits_1 p = 2e-6, diss_opinion visits_1 1e-5,
  high_prior_difficult mean_t_diss 4e-7): at 2:1 rates warm-up changes little. The
  scenario ``warmup_rare`` (5:1 rates) was added for this; it fails with visits_1
  p = 4e-45 (mean 7.4 on the twin vs 12.8), events_observed 9e-21, end_tick 2e-8.

The seven scenarios of the second reading study (issue 10: ``sticky``,
``sticky_sharing``, ``separation_level``, ``separation_sharing``, ``baseline_timer``,
``baseline_rule``, ``baseline_per_area``): with the seeds here and the pairs 303/404 and
505/606, the smallest of their 74 p-values is 0.018, 0.0085, 0.021. Power: the engine
with the switch set against the engine without it, at these repetitions, gives
smallest p 7e-14 (sticky), 9e-21 (sticky_sharing), 2e-77 (separation_level), 3e-24
(separation_sharing), 2e-131, 2e-128, 1e-134 (the baselines), all far below ALPHA. A
subtler engine bug found while adding them (a robot's own vote, with no ballot heard,
marked its opinion as adopted; visible only under sticky with sharing) gave p = 0.024
here and 4e-6 with 800 twin repetitions; the rule is now also checked exactly in
tests/test_readings.py (test_sticky_needs_a_vote).
"""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import gammaswarm as gs
from gammaswarm.params import make_params

sys.path.insert(0, str(Path(__file__).parent))
from scenarios import SCENARIOS  # noqa: E402

FAMILY_ALPHA = 0.01
R_REF_DEFAULT = 200
# the slowest scenarios on the twin (70-100 ms per rep)
R_REF = {"dmmd_difficult": 120, "opinion_termination": 120, "exposure": 120,
         "high_prior_difficult": 120,
         # hazard-world scenarios that are slow on the twin (false alarms draw per robot
         # and tick; forgetting keeps runs going)
         "forget_exposure": 100, "false_alarms": 100, "forget": 120,
         # multi-cue areas: the twin's moment-matched intervals take scipy quantiles at
         # fractional shapes (300-600 ms per rep)
         "cues_agree": 80, "cues_conflict_sharing": 100}
FAST_FACTOR = 2
SEED_REF = 101
SEED_FAST = 202
POOLED_BINS = 10


def reps_of(name: str) -> tuple[int, int]:
    r = R_REF.get(name, R_REF_DEFAULT)
    return r, FAST_FACTOR * r


def metric_names(name: str) -> list[str]:
    p = make_params(SCENARIOS[name])
    K = p.n_areas
    m = ["end_tick"]
    if p.correct_option_at(0) >= 0:
        m.append("accuracy")
    m.append("events_observed")
    if p.detect_prob < 1 or p.false_alarm_rate > 0:     # else equal to events_observed
        m.append("events_exposed")
    m += [f"visits_{k}" for k in range(K)]
    if p.paths:                  # visits per path (visits_<k>: per segment)
        m += [f"option_visits_{j}" for j in range(p.n_options)]
    m.append("mean_t_obs")
    if p.algorithm != "baseline":
        m.append("mean_t_diss")
    m += [f"mean_x_{k}" for k in range(K)]
    m += [f"pooled_x_{k}" for k in range(K)]
    if p.damage_prob > 0 or p.failure_rate > 0:   # robots at risk: losses, and how runs end
        m += ["robots_lost", "reason"]
    if p.skip_margin > 0:
        m.append("visits_skipped")
    if p.feedback_prob < 1:
        m.append("feedback_lost")
    if p.feedback_delay > 0:
        m.append("feedback_pending")
    return m


N_COMPARISONS = sum(len(metric_names(n)) for n in SCENARIOS)
ALPHA = FAMILY_ALPHA / N_COMPARISONS


# --------------------------------------------------------------------------- tests used

def categorical_p(a: np.ndarray, b: np.ndarray) -> float:
    """Chi-square homogeneity test of two samples of a discrete variable; adjacent values
    are merged until every expected count is >= 5; Fisher's exact test for 2 classes."""
    cats = np.union1d(a, b)
    if len(cats) == 1:
        return 1.0
    table = np.array([[np.sum(a == c) for c in cats], [np.sum(b == c) for c in cats]], float)
    rows = table.sum(axis=1)
    share = rows.min() / rows.sum()
    groups, cur = [], np.zeros(2)
    for j in range(table.shape[1]):
        cur = cur + table[:, j]
        if cur.sum() * share >= 5:
            groups.append(cur)
            cur = np.zeros(2)
    if cur.sum() > 0:
        if groups:
            groups[-1] = groups[-1] + cur
        else:
            groups.append(cur)
    if len(groups) < 2:
        return 1.0
    t = np.array(groups).T
    if t.shape[1] == 2:
        return float(stats.fisher_exact(t.astype(int)).pvalue)
    return float(stats.chi2_contingency(t, correction=False).pvalue)


def _cluster_bin_counts(x: np.ndarray, run: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """[runs, bins] counts of the samples of each run in each bin."""
    codes = np.searchsorted(edges, x, side="left")
    _, rix = np.unique(run, return_inverse=True)
    C = np.zeros((rix.max() + 1, len(edges) + 1))
    np.add.at(C, (rix, codes), 1.0)
    return C


def pooled_cluster_p(xa, runa, xb, runb, bins: int = POOLED_BINS) -> float:
    """Wald test that two pooled distributions of samples (clustered by run) have the
    same bin proportions, with the cluster-robust covariance of the ratio estimator."""
    if len(xa) == 0 or len(xb) == 0:
        return 1.0 if len(xa) == len(xb) else 0.0
    allx = np.concatenate([xa, xb])
    edges = np.unique(np.quantile(allx, np.linspace(0, 1, bins + 1)[1:-1]))
    if len(edges) == 0:
        return 1.0
    props, covs, clusters = [], [], []
    for x, run in ((xa, runa), (xb, runb)):
        C = _cluster_bin_counts(np.asarray(x), np.asarray(run), edges)
        n = C.sum(axis=1)
        tot = n.sum()
        p = C.sum(axis=0) / tot
        resid = C - n[:, None] * p
        m = C.shape[0]
        covs.append(resid.T @ resid / tot ** 2 * m / max(m - 1, 1))
        props.append(p)
        clusters.append(m)
    d = (props[0] - props[1])[:-1]
    V = (covs[0] + covs[1])[:-1, :-1]
    q = len(d)
    stat = float(d @ np.linalg.lstsq(V, d, rcond=None)[0])
    # small-sample reference for a cluster-robust Wald test: F(q, G - 1), G the
    # clusters of the smaller side (Cameron & Miller 2015, sec. VI)
    G = min(clusters)
    if G <= q + 1:
        return 1.0
    return float(stats.f.sf(stat / q, q, G - 1))


# --------------------------------------------------------------------------- data

def per_run(res, K: int) -> pd.DataFrame:
    d = res.runs.set_index("rep")
    out = d[["end_tick", "accuracy", "events_observed", "events_exposed", "mean_t_obs", "mean_t_diss",
             "reason", "robots_lost", "visits_skipped", "feedback_lost", "feedback_pending"]
            + [f"visits_{k}" for k in range(K)]
            + [c for c in d.columns if c.startswith("option_visits_")]].copy()
    mx = res.samples.groupby(["rep", "area"]).x.mean().unstack()
    for k in range(K):
        out[f"mean_x_{k}"] = mx[k] if k in mx.columns else np.nan
    return out


@functools.lru_cache(maxsize=None)
def run_pair(name: str, seed_ref: int = SEED_REF, seed_fast: int = SEED_FAST):
    """(per-run table, samples table) for the twin and the engine."""
    r_ref, r_fast = reps_of(name)
    K = make_params(SCENARIOS[name]).n_areas
    out = []
    for engine, reps, seed in (("reference", r_ref, seed_ref), ("fast", r_fast, seed_fast)):
        res = gs.simulate(SCENARIOS[name], reps=reps, seed=seed, engine=engine, samples=True)
        out.append((per_run(res, K), res.samples[["rep", "area", "x"]]))
    return tuple(out)


def compare_sides(name: str, a, b) -> dict[str, float]:
    """p-value of each metric of ``metric_names(name)`` for two sides (table, samples)."""
    (ta, sa), (tb, sb) = a, b
    pv = {}
    for m in metric_names(name):
        if m in ("accuracy", "reason"):  # accuracy is NaN when no robot survives
            pv[m] = categorical_p(ta[m].dropna().to_numpy(), tb[m].dropna().to_numpy())
        elif m.startswith("pooled_x_"):
            k = int(m.rsplit("_", 1)[1])
            xa, xb = sa[sa.area == k], sb[sb.area == k]
            pv[m] = pooled_cluster_p(xa.x.to_numpy(), xa.rep.to_numpy(), xb.x.to_numpy(),
                                     xb.rep.to_numpy())
        else:
            va, vb = ta[m].dropna().to_numpy(), tb[m].dropna().to_numpy()
            pv[m] = float(stats.ks_2samp(va, vb).pvalue)
    return pv


def compare(name: str, seed_ref: int = SEED_REF, seed_fast: int = SEED_FAST) -> dict[str, float]:
    ref, fast = run_pair(name, seed_ref, seed_fast)
    return compare_sides(name, ref, fast)


# --------------------------------------------------------------------------- tests

def test_family_size():
    assert 150 < N_COMPARISONS < 1000 and ALPHA == FAMILY_ALPHA / N_COMPARISONS


def test_pooled_test_holds_its_level_on_clustered_data():
    """The cluster-robust pooled test on synthetic clustered samples (a run-level random
    scale, so pooled samples are strongly correlated): under the null its p-values are
    roughly uniform, while a naive pooled KS rejects far too often."""
    rng = np.random.default_rng(5)

    def side(n_runs, shift=1.0):
        xs, rs = [], []
        for r in range(n_runs):
            scale = rng.lognormal(0.0, 0.5) * shift
            n = rng.integers(5, 60)
            xs.append(np.floor(rng.exponential(30 * scale, size=n)))
            rs.append(np.full(n, r))
        return np.concatenate(xs), np.concatenate(rs)

    ps, naive = [], []
    for _ in range(200):
        xa, ra = side(100)
        xb, rb = side(100)
        ps.append(pooled_cluster_p(xa, ra, xb, rb))
        naive.append(stats.ks_2samp(xa, xb).pvalue)
    ps = np.array(ps)
    assert 0.02 <= (ps < 0.05).mean() <= 0.10          # binomial(200, .05): 2.5 sigma ~ .03
    assert (np.array(naive) < 0.05).mean() > 0.3       # the naive test is badly off
    xa, ra = side(100)
    xb, rb = side(100, shift=1.3)
    assert pooled_cluster_p(xa, ra, xb, rb) < 1e-3      # and it has power


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_engine_matches_reference(name):
    (ta, sa), (tb, sb) = run_pair(name)
    r_ref, r_fast = reps_of(name)
    assert len(ta) == r_ref and len(tb) == r_fast
    K = make_params(SCENARIOS[name]).n_areas
    for k in range(K):     # every area is sampled in most runs on both sides
        assert ta[f"mean_x_{k}"].notna().mean() > 0.5 and tb[f"mean_x_{k}"].notna().mean() > 0.5
    pv = compare_sides(name, (ta, sa), (tb, sb))
    bad = {m: p for m, p in pv.items() if not p >= ALPHA}
    summary = {m: (round(float(ta[m].mean()), 4), round(float(tb[m].mean()), 4))
               for m in bad if m in ta.columns and m != "reason"}
    assert not bad, f"{name}: p < {ALPHA:.2g} for {bad}; means (reference, fast): {summary}"
