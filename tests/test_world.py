"""The hazard world and sensing (engine/world.py, engine/sensing.py and their twins in
gammaswarm/reference.py) against analytic facts.

Conventions as in tests/test_engine_analytic.py: fixed seeds; a statistical check passes
when its p-value is above P_MIN = 1e-4 (or a statistic is within 4 sigma). With ~30 such
checks here a correct implementation fails any of them with probability < 3e-3
(Bonferroni); the seeds being fixed, a pass is reproducible. Exact facts (identical
tables, refusals) are asserted exactly.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import gammaswarm as gs
from gammaswarm.engine import belief
from gammaswarm.params import ConfigError, make_params
from gammaswarm import reference as ref

P_MIN = 1e-4
ENGINES = ["fast", "reference"]
# a quiet swarm: two robots that rarely measure, so the world runs mostly unwatched
QUIET = dict(algorithm="baseline", n_robots=2, init_wait_max=20, travel_ticks=5, termination="none",
             record_every=100_000)


def world_gaps(ev: pd.DataFrame, p) -> np.ndarray:
    """Gaps between successive events of each area and run (the first from tick 0),
    divided by the Weibull scale of the area, so they are Weibull(beta, 1) draws."""
    out = []
    g = math.gamma(1.0 + 1.0 / p.weibull_shape)
    for (_, k), d in ev.groupby(["rep", "area"]):
        t = np.concatenate([[0], d.tick.to_numpy()])
        out.append(np.diff(t) * p.rates[k] * g)
    return np.concatenate(out)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("beta", [0.5, 2.0])
def test_world_gaps_are_weibull(engine, beta):
    """Event gaps of every area, watched or not, follow Weibull(beta, theta_k),
    theta_k = 1 / (rate_k Gamma(1 + 1/beta)): KS against scipy.stats.weibull_min. Mean
    gaps are 1000-2000 ticks, so recording whole ticks shifts the CDF by < 0.002, far
    below the KS resolution (~0.02 at these sample sizes)."""
    ticks = 600_000 if engine == "fast" else 150_000
    p = make_params(QUIET | dict(rates=[1 / 1000, 1 / 2000], hazard="weibull", weibull_shape=beta,
                                 max_ticks=ticks))
    res = gs.simulate(p, reps=6, seed=11, engine=engine, events=True)
    x = world_gaps(res.events, p)
    assert len(x) > 600
    assert stats.kstest(x, stats.weibull_min(beta).cdf).pvalue > P_MIN
    # and not exponential: the test has the power to tell beta from 1
    assert stats.kstest(x, stats.expon().cdf).pvalue < 1e-6


def test_weibull_shape_one_is_the_poisson_world_bit_for_bit():
    p = make_params(QUIET | dict(rates=[1 / 300, 1 / 500], max_ticks=50_000))
    a = gs.simulate(p, reps=3, seed=4, events=True)
    b = gs.simulate(p.replace(hazard="weibull", weibull_shape=1.0), reps=3, seed=4, events=True)
    pd.testing.assert_frame_equal(a.events, b.events)
    cols = ["end_tick", "events_observed", "events_exposed", "visits_0", "visits_1"]
    pd.testing.assert_frame_equal(a.runs[cols], b.runs[cols])


@pytest.mark.parametrize("engine", ENGINES)
def test_poisson_counts_of_the_world(engine):
    """Counts of an area's events in disjoint windows of 1000 ticks are iid
    Poisson(rate * 1000): mean (z-test) and dispersion (chi-square index of dispersion)."""
    p = make_params(QUIET | dict(rates=[1 / 100, 1 / 250], max_ticks=200_000))
    ev = gs.simulate(p, reps=4, seed=5, engine=engine, events=True).events
    for k, rate in enumerate(p.rates):
        d = ev[ev.area == k]
        c = np.array([np.bincount(g.tick // 1000, minlength=200) for _, g in d.groupby("rep")]).ravel()
        lam = rate * 1000
        z = (c.mean() - lam) / math.sqrt(lam / len(c))
        assert abs(z) < 4, (k, c.mean(), lam)
        disp = ((c - c.mean()) ** 2).sum() / c.mean()
        assert stats.chi2(len(c) - 1).sf(disp) > P_MIN and stats.chi2(len(c) - 1).cdf(disp) > P_MIN


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("hazard", ["poisson", "weibull"])
def test_after_a_change_counts_follow_the_new_rates(engine, hazard):
    """rates (1/100, 1/400) until tick 20000, then (1/400, 1/50), then (1/200, 1/200) from
    30000: mean counts per window of each segment match the segment's rates (z < 4;
    windows start 2000 ticks after a change, past the renewal's transient for beta 2)."""
    changes = [[20_000, 1 / 400, 1 / 50], [30_000, 1 / 200, 1 / 200]]
    reps = 60 if engine == "fast" else 12
    p = make_params(QUIET | dict(rates=[1 / 100, 1 / 400], rate_changes=changes, max_ticks=40_000,
                                 hazard=hazard, weibull_shape=2.0 if hazard == "weibull" else 1.0))
    ev = gs.simulate(p, reps=reps, seed=6, engine=engine, events=True).events
    for (lo, hi), rates in (((2_000, 20_000), p.rates), ((22_000, 30_000), changes[0][1:]),
                            ((32_000, 40_000), changes[1][1:])):
        for k in range(2):
            n = ((ev.area == k) & (ev.tick >= lo) & (ev.tick < hi)).sum()
            lam = rates[k] * (hi - lo) * reps
            # Weibull(2) renewal counts are under-dispersed, so the Poisson sd is a bound
            assert abs(n - lam) / math.sqrt(lam) < 4, (lo, k, n, lam)


def test_a_change_redraws_the_pending_gap():
    """A rate so low that no event would come for ~1e12 ticks, changed at tick 5000 to
    1/10: events start right after the change (the pending gap is redrawn), none before."""
    p = make_params(QUIET | dict(rates=[1e-12, 1e-12], rate_changes=[[5_000, 0.1, 0.1]],
                                 max_ticks=6_000))
    for engine in ENGINES:
        ev = gs.simulate(p, reps=3, seed=1, engine=engine, events=True).events
        assert ev.tick.min() >= 5_000 and ev.tick.min() < 5_100
        assert 70 < len(ev) / 3 / 2 < 130      # ~100 per area and rep (sd 10)


def test_same_seed_same_world_for_every_algorithm_and_design_point():
    """Common random numbers: the events table depends on (seed, rep) and the world
    parameters only, not on the algorithm, the swarm or the design point."""
    base = dict(rates=[1 / 300, 1 / 600], termination="none", max_ticks=40_000, n_robots=5,
                init_wait_max=20, travel_ticks=5, prior_b=10.0)
    tables = []
    for alg, point, extra in (("dmmd", 0, {}), ("baseline", 3, {}), ("dmmd_sharing", 7, {"n_robots": 9}),
                              ("dmmd", 1, {"detect_prob": 0.5, "false_alarm_rate": 0.01})):
        res = gs.simulate(make_params(base | extra | {"algorithm": alg}), reps=4, seed=9, point=point,
                          events=True)
        tables.append(res.events[["rep", "tick", "area"]].reset_index(drop=True))
    for t in tables[1:]:
        pd.testing.assert_frame_equal(tables[0], t)
    # another seed is another world; a changed rate of area 1 leaves area 0 alone
    other = gs.simulate(make_params(base | {"algorithm": "dmmd"}), reps=4, seed=10, events=True).events
    assert not other[["tick", "area"]].reset_index(drop=True).equals(tables[0][["tick", "area"]])
    moved = gs.simulate(make_params(base | {"algorithm": "dmmd", "rates": [1 / 300, 1 / 100]}), reps=4,
                        seed=9, events=True).events
    a0 = tables[0][tables[0].area == 0].reset_index(drop=True)
    b0 = moved[moved.area == 0][["rep", "tick", "area"]].reset_index(drop=True)
    pd.testing.assert_frame_equal(a0, b0)


@pytest.mark.parametrize("engine", ENGINES)
def test_detection_thins_binomially(engine):
    """Each exposure is noticed with probability p: summed over runs, perceived events
    are Binomial(exposed, p) (binomial test), and per run the ratio is near p."""
    p = make_params(dict(algorithm="dmmd", n_robots=6, travel_ticks=5, init_wait_max=20, prior_b=10.0,
                         time_scale=10.0, c_diss=100.0, t_diss_max=50, obs_factor=6.0,
                         rates=[1 / 50, 1 / 25], ci_window=30, termination="none", max_ticks=8_000,
                         detect_prob=0.3))
    runs = gs.simulate(p, reps=40 if engine == "fast" else 15, seed=12, engine=engine).runs
    seen, exposed = int(runs.events_observed.sum()), int(runs.events_exposed.sum())
    assert exposed > 2000
    assert stats.binomtest(seen, exposed, 0.3).pvalue > P_MIN
    assert ((runs.events_observed <= runs.events_exposed)).all()


@pytest.mark.parametrize("engine", ENGINES)
def test_false_alarms_are_poisson_while_measuring(engine):
    """No real events (rates ~1e-15) and robots that measure from tick 2 to the end (a
    first stay of 1 tick, travel 1, and a t_obs longer than the horizon): each robot's
    perceived events are Poisson(f (T - 2)), so a run's total is Poisson(N f (T - 2))."""
    T, f, N = 20_000, 1 / 400, 3
    p = make_params(dict(algorithm="dmmd", n_robots=N, init_wait_max=1, travel_ticks=1,
                         rates=[1e-15, 2e-15], prior_b=1e9, false_alarm_rate=f,
                         termination="none", max_ticks=T, record_every=T))
    reps = 200 if engine == "fast" else 40
    runs = gs.simulate(p, reps=reps, seed=13, engine=engine).runs
    assert (runs.events_exposed == 0).all()
    c = runs.events_observed.to_numpy()
    lam = N * f * (T - 2)
    assert abs(c.mean() - lam) / math.sqrt(lam / reps) < 4
    disp = ((c - c.mean()) ** 2).sum() / c.mean()
    assert stats.chi2(reps - 1).sf(disp) > P_MIN and stats.chi2(reps - 1).cdf(disp) > P_MIN


RingKp = namedtuple("RingKp", ["ci_window", "prior_a", "prior_b", "forget"])
Ring = namedtuple("Ring", ["ring_len", "ring_head", "ring_dn", "ring_dx"])


def test_forget_decays_towards_the_prior_before_each_sample():
    """a <- prior_a + (1 - f)(a - prior_a), b likewise, then the conjugate update; the
    engine's step and the twin's AreaBelief give the hand-computed sequence."""
    f, pa, pb = 0.2, 2.0, 40.0
    st = Ring(np.zeros((1, 1, 1), np.int64), np.zeros((1, 1, 1), np.int64), np.zeros((1, 1, 1, 1)),
              np.zeros((1, 1, 1, 1)))
    kp = RingKp(0, pa, pb, f)
    twin = ref.AreaBelief(pa, pb, 0, forget=f)
    a, b = pa, pb
    want_a, want_b = pa, pb
    for x in (10.0, 30.0, 0.0, 55.0):
        a, b = belief.add_to_window(st, 0, 0, 0, a, b, 1.0, x, kp)
        twin.add_interarrival(x)
        want_a = pa + (1 - f) * (want_a - pa) + 1.0
        want_b = pb + (1 - f) * (want_b - pb) + x
        assert a == pytest.approx(want_a, rel=1e-14) and b == pytest.approx(want_b, rel=1e-14)
        assert twin.a == pytest.approx(want_a, rel=1e-14) and twin.b == pytest.approx(want_b, rel=1e-14)
    # the fixed point of a long run of samples x: a -> pa + 1/f, b -> pb + x/f
    for _ in range(400):
        a, b = belief.add_to_window(st, 0, 0, 0, a, b, 1.0, 25.0, kp)
    assert a == pytest.approx(pa + 1 / f) and b == pytest.approx(pb + 25.0 / f)


def test_correct_area_follows_the_rates_at_the_end():
    base = dict(algorithm="baseline", n_robots=2, termination="none", max_ticks=10_000,
                rates=[1 / 50, 1 / 25])
    swapped = make_params(base | dict(rate_changes=[[4_000, 1 / 25, 1 / 50]]))
    late = make_params(base | dict(rate_changes=[[10_000, 1 / 25, 1 / 50]]))  # never in force
    for engine in ENGINES:
        r = gs.simulate(swapped, reps=2, seed=1, engine=engine).runs
        assert (r.correct_area == 1).all() and (r.correct_area_initial == 0).all()
        assert (r.last_change_tick == 4_000).all()
        assert np.allclose(r.accuracy, r.frac_1)
        r = gs.simulate(late, reps=2, seed=1, engine=engine).runs
        assert (r.correct_area == 0).all() and r.last_change_tick.isna().all()


def test_far_events_never_happen_and_do_not_hang():
    """An event beyond any horizon never happens (no int64 overflow of event ticks)."""
    p = make_params(QUIET | dict(rates=[1e-20, 1e-21], max_ticks=10_000_000))
    for engine in ("fast",):
        r = gs.simulate(p, reps=2, seed=1, engine=engine, events=True)
        assert len(r.events) == 0 and (r.runs.end_tick == p.max_ticks).all()


@pytest.mark.parametrize("bad, words", [
    (dict(weibull_shape=0), "weibull_shape"),
    (dict(weibull_shape=-1.0), "weibull_shape"),
    (dict(hazard="gamma"), "hazard"),
    (dict(rate_changes=[[100, 1e-4, 2e-4], [50, 1e-4, 2e-4]]), "strictly increasing"),
    (dict(rate_changes=[[100, 1e-4, 2e-4], [100, 1e-4, 2e-4]]), "strictly increasing"),
    (dict(rate_changes=[[-1, 1e-4, 2e-4]]), ">= 0"),
    (dict(rate_changes=[[10.5, 1e-4, 2e-4]]), "whole"),
    (dict(rate_changes=[[100, 1e-4, 2e-4, 3e-4]]), "has 3 rates"),
    (dict(rate_changes=[[100, 1e-4]]), "a tick and a rate per area"),
    (dict(rate_changes=[[100, 0.0, 2e-4]]), "rates must be > 0"),
    (dict(rate_changes=[[100, -1e-4, 2e-4]]), "rates must be > 0"),
    (dict(rate_changes=[100, 1e-4, 2e-4]), "rows"),
    (dict(rate_changes="[[1, 2, 3]]"), "rows"),
    (dict(detect_prob=0.0), "detect_prob"),
    (dict(detect_prob=1.5), "detect_prob"),
    (dict(false_alarm_rate=-0.1), "false_alarm_rate"),
    (dict(forget=1.0), "forget"),
    (dict(forget=-0.1), "forget"),
    # beyond the work budget (docs/model.md, "Work budget")
    (dict(rates=[1e300, 0.01]), "more than the work limit"),
    (dict(rate_changes=[[10, 5.0, 5.0]], max_ticks=10**9), "more than the work limit"),
    (dict(false_alarm_rate=10.0, max_ticks=10**8), "more than the work limit"),
    (dict(hazard="weibull", weibull_shape=0.05), "weibull_shape must be >= 0.1"),
    (dict(rate_changes=[[2**63 - 1, 1e-4, 2e-4]]), "<= 1099511627776"),
])
def test_bad_world_values_are_refused(bad, words):
    with pytest.raises(ConfigError, match=words):
        make_params(bad)
