"""Multi-cue areas (issue 23, part 1): the moment-matched interval of a weighted sum of
rates (engine/composite.py and its twin), ..."""

import math

import numpy as np
import pytest
from scipy import stats

from gammaswarm import reference
from gammaswarm.engine import composite, quantile


def _engine_interval(a, b, w, level):
    tab = quantile.tables(level)
    units = np.arange(len(a), dtype=np.int64)
    return composite.matched_interval(np.asarray(a, float), np.asarray(b, float), units,
                                      np.asarray(w, float), len(a), tab, (1 + level) / 2,
                                      (1 - level) / 2)


@pytest.mark.parametrize("level", [0.5, 0.95])
@pytest.mark.parametrize("a, b, w", [
    ([2.0, 2.0], [10.0, 40.0], [1.0, 2.0]),
    ([12.0, 3.5, 40.25], [500.0, 90.0, 3000.0], [1.0, 0.5, 3.0]),
    ([7.0], [70.0], [2.5]),
])
def test_matched_interval_is_the_invgamma_of_the_matched_gamma(a, b, w, level):
    """The engine's interval is scipy's InvGamma(m^2/v, scale m/v) interval (to the
    quantile tables' 1e-10), and the twin's too; m and v are the exact mean and variance
    of sum w a/b under independent Gamma(a, rate b) rates."""
    m = sum(wc * ac / bc for wc, ac, bc in zip(w, a, b))
    v = sum(wc * wc * ac / bc ** 2 for wc, ac, bc in zip(w, a, b))
    shape, rate = reference.matched_gamma(a, b, w)
    assert shape == pytest.approx(m * m / v, rel=1e-14) and rate == pytest.approx(m / v, rel=1e-14)
    want = stats.invgamma.ppf([(1 - level) / 2, (1 + level) / 2], m * m / v, scale=m / v)
    lo, hi = _engine_interval(a, b, w, level)
    assert lo == pytest.approx(want[0], rel=1e-10) and hi == pytest.approx(want[1], rel=1e-10)
    lo, hi = reference.matched_interval(a, b, w, level)
    assert lo == pytest.approx(want[0], rel=1e-12) and hi == pytest.approx(want[1], rel=1e-12)
    # the shape lies between the smallest a and the sum of the a's
    assert min(a) * (1 - 1e-12) <= shape <= sum(a) * (1 + 1e-12)


def test_matched_interval_is_finite_at_the_priors_extremes():
    """A tiny prior_b (1e-200, accepted) puts a/b near 1e200: m^2 would overflow, the
    scaled computation does not (shape and rate as scipy's InvGamma takes them)."""
    a, b, w = [0.5, 0.5], [1e-200, 3e-200], [1e6, 1e-6]
    shape, rate = reference.matched_gamma(a, b, w)
    assert math.isfinite(shape) and math.isfinite(rate) and shape >= 0.5
    lo, hi = _engine_interval(a, b, w, 0.95)
    want = stats.invgamma.ppf([0.025, 0.975], shape, scale=rate)
    assert lo == pytest.approx(want[0], rel=1e-10) and hi == pytest.approx(want[1], rel=1e-10)


def test_matched_gamma_has_the_sums_mean_and_variance_by_monte_carlo():
    """Monte Carlo of h = sum w lambda, lambda ~ Gamma(a, rate b): its mean and variance
    are the matched Gamma's (4e5 draws: standard errors ~0.2% of the mean, ~0.5% of the
    variance; tolerance 2%), and the matched interval of 1/h covers ~95% of the draws
    (within 1 point: the matching is approximate, not exact, for unequal terms)."""
    rng = np.random.default_rng(12)
    a, b, w = [4.0, 9.0], [2000.0, 30000.0], [1.0, 2.0]
    n = 400_000
    h = sum(wc * rng.gamma(ac, 1.0 / bc, n) for wc, ac, bc in zip(w, a, b))
    shape, rate = reference.matched_gamma(a, b, w)
    assert h.mean() == pytest.approx(shape / rate, rel=0.02)
    assert h.var() == pytest.approx(shape / rate ** 2, rel=0.02)
    lo, hi = _engine_interval(a, b, w, 0.95)
    cover = np.mean((1.0 / h >= lo) & (1.0 / h <= hi))
    assert abs(cover - 0.95) < 0.01


def test_one_cue_of_weight_one_is_the_cue_own_belief():
    """One term of weight 1: shape a and rate b up to rounding, so the interval is the
    belief's own interval (the engine keeps today's code path for it, bit for bit)."""
    a, b = [7.0], [123.0]
    shape, rate = reference.matched_gamma(a, b, [1.0])
    assert shape == pytest.approx(7.0, rel=1e-14) and rate == pytest.approx(123.0, rel=1e-14)
    lo, hi = _engine_interval(a, b, [1.0], 0.95)
    want = reference.credible_interval(7.0, 123.0, 0.95)
    assert lo == pytest.approx(want[0], rel=1e-10) and hi == pytest.approx(want[1], rel=1e-10)


# ----- the parameters, the world and the runs ------------------------------------------

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import pandas as pd  # noqa: E402

import gammaswarm as gs  # noqa: E402
from gammaswarm.engine import loop_key  # noqa: E402
from gammaswarm.params import make_params  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from scenarios import CONFLICT_CUES, SCENARIOS  # noqa: E402


@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("name", ["dmmd_easy", "sharing_easy", "baseline_easy"])
def test_one_cue_of_weight_one_is_today_bit_for_bit(engine, name):
    """cue_rates = [[r0], [r1]] (and cue_weights = [1]) give exactly the runs of
    rates = [r0, r1]: every table, every column but the two new parameters'."""
    sc = SCENARIOS[name]
    cues = {k: v for k, v in sc.items() if k != "rates"} | dict(cue_rates=[[r] for r in sc["rates"]],
                                                                cue_weights=[1.0])
    assert loop_key(make_params(cues)) == loop_key(make_params(sc))
    kw = dict(reps=3, seed=5, engine=engine, samples=True, robots=True, events=True)
    a, b = gs.simulate(sc, **kw), gs.simulate(cues, **kw)
    assert b.runs["cue_rates"].iloc[0] == json_rows(sc["rates"])
    for t in ("runs", "timeseries", "samples", "robots", "events"):
        x, y = getattr(a, t), getattr(b, t)
        cols = [c for c in x.columns if c not in ("cue_rates", "cue_weights")]
        assert list(x.columns) == list(y.columns), t
        pd.testing.assert_frame_equal(x[cols], y[cols])


def json_rows(rates):
    import json
    return json.dumps([[r] for r in rates])


def test_parameters_rates_are_totals_and_the_answer_is_the_weighted_argmin():
    """rates become each area's unweighted total (the runs table's rate_<k>), the correct
    area is argmin_k sum_c w_c rate_kc: here area 0 has the higher total but the lower
    weighted hazard. The composite group is on (its loop is not today's)."""
    p = make_params(cue_rates=[[3e-4, 1e-5], [1e-4, 1e-4]], cue_weights=[1, 5])
    assert p.rates == (3e-4 + 1e-5, 2e-4) and p.n_cues == 2 and p.cues
    assert p.hazards == pytest.approx((3.5e-4, 6e-4)) and p.correct_area == 0
    assert loop_key(p)[-1] is False and loop_key(make_params({}))[-1] is True
    # a runs row, or Params.to_dict, carries both: accepted when rates are the totals
    assert make_params(p.to_dict()) == p and p.replace(n_robots=3).rates == p.rates
    res = gs.simulate(SCENARIOS["cues_agree"] | dict(max_ticks=2000, termination="none"), reps=2, seed=1)
    row = res.runs.iloc[0]
    assert row["rate_0"] == pytest.approx(1 / 50 + 1 / 100) and row["correct_area"] == 0
    assert row["cue_weights"] == "[1.0, 2.0]"


def _cue_counts(engine, reps, T):
    over = dict(SCENARIOS["cues_conflict_sharing"], algorithm="dmmd", n_robots=1, termination="none",
                max_ticks=T, record_every=T)
    ev = gs.simulate(over, reps=reps, seed=8, engine=engine, events=True).events
    counts = ev.groupby(["rep", "area", "cue"]).size().unstack(["area", "cue"], fill_value=0)
    return counts.reindex(columns=pd.MultiIndex.from_product([[0, 1], [0, 1]]), fill_value=0)


@pytest.mark.parametrize("engine, reps", [("fast", 800), ("reference", 200)])
def test_every_cue_is_a_poisson_process_of_its_rate(engine, reps):
    """Each (area, cue) is its own Poisson process: over T ticks its event count has mean
    and variance rate * T (T = 2000: means 80 and 20; a count's mean over R reps is within
    5 standard errors, sqrt(rate T / R); the variance within 4 of its relative sampling
    sd, ~sqrt(2/R): 40% at R = 200, 20% at R = 800), and the four are uncorrelated
    (|r| < 5 / sqrt(R))."""
    T = 2000
    counts = _cue_counts(engine, reps, T)
    assert len(counts) == reps
    for k in range(2):
        for c in range(2):
            lam = CONFLICT_CUES[k][c] * T
            x = counts[(k, c)].to_numpy()
            assert abs(x.mean() - lam) < 5 * math.sqrt(lam / reps), (k, c, x.mean(), lam)
            assert x.var(ddof=1) == pytest.approx(lam, rel=4 * math.sqrt(2 / reps)), (k, c)
    corr = np.corrcoef(counts.to_numpy().T)
    assert np.all(np.abs(corr[np.triu_indices(4, 1)]) < 5 / math.sqrt(reps))


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_each_cue_is_measured_as_a_single_cue(engine):
    """A robot measures each cue as today's single cue: the first sample of cue c in a
    visit runs from the arrival, the next ones are the gaps between events of cue c (so
    every gap is a difference of the cue's own event ticks, never of another cue's)."""
    over = SCENARIOS["cues_agree"] | dict(max_ticks=6000, termination="none")
    s = gs.simulate(over, reps=2, seed=2, engine=engine, samples=True).samples
    assert set(s["cue"]) == {0, 1}
    for _, g in s.groupby(["rep", "robot", "cue"]):
        ticks, x, first = g["tick"].to_numpy(), g["x"].to_numpy(), g["from_arrival"].to_numpy()
        later = ~first[1:]
        assert np.array_equal(x[1:][later], (ticks[1:] - ticks[:-1])[later])
        assert np.all(x[first] >= 0)
    # every visit to an area starts each of its cues from arrival: about as many
    # from-arrival samples of each cue as visits that saw that cue
    n_first = s[s["from_arrival"]].groupby("cue").size()
    assert n_first[0] > 0 and n_first[1] > 0


def test_every_cue_is_its_own_weibull_renewal_process():
    """hazard = weibull: each (area, cue) is a renewal process of its own with mean gap
    1 / rate, so its count over T has mean rate * T up to the renewal constant
    (CV^2 - 1) / 2 = -0.36 at shape 2 (Lorden), and is underdispersed (variance ~ CV^2 rate T
    = 0.27 rate T for a regular process, against rate T for Poisson)."""
    T, reps = 2000, 400
    over = dict(SCENARIOS["cues_agree"], n_robots=1, termination="none", max_ticks=T, record_every=T,
                hazard="weibull", weibull_shape=2.0)
    ev = gs.simulate(over, reps=reps, seed=9, events=True).events
    counts = ev.groupby(["rep", "area", "cue"]).size().unstack(["area", "cue"], fill_value=0)
    from scenarios import AGREE_CUES
    for k in range(2):
        for c in range(2):
            lam = AGREE_CUES[k][c] * T
            x = counts[(k, c)].to_numpy()
            assert abs(x.mean() - (lam - 0.36)) < 5 * math.sqrt(lam / reps), (k, c, x.mean(), lam)
            assert x.var(ddof=1) < 0.5 * lam, (k, c)
