"""Fast tests of the compiled engine (gammaswarm/engine/) against analytic facts and the
conventions of docs/model.md.

Every random test uses a fixed seed. Tolerances are stated in sigmas of the exact (or
asymptotically exact) null distribution, or as a p-value floor: a statistical check
passes when its statistic is within 4 sigma (two-sided p ~ 6e-5) or its p-value is
above P_MIN = 1e-4. There are ~40 such checks in this file, so the chance that a correct
engine fails any of them is below ~4e-3 (Bonferroni); a failure means a real defect,
and, the seeds being fixed, a pass is reproducible. Checks that hold exactly (integer
sums, table look-ups, identical tables) are asserted exactly.
"""

from __future__ import annotations

import math
import sys
from collections import namedtuple
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import special, stats

import gammaswarm as gs
import gammaswarm.engine as engine
from gammaswarm.engine import belief
from gammaswarm.engine import quantile
from gammaswarm.engine.quantile import (FLAG_BASE, TABLE_SIZE, credible_interval, gammaincinv,
                                       inv_quantiles, tables)
from gammaswarm.params import make_params

sys.path.insert(0, str(Path(__file__).parent))
from scenarios import SCENARIOS  # noqa: E402

P_MIN = 1e-4
SIGMA = 4.0
SMALL = dict(n_robots=4, travel_ticks=5, init_wait_max=20, prior_b=10.0, time_scale=10.0,
             c_diss=100.0, t_diss_max=50, obs_factor=6.0, record_every=1000)
EASY = [1 / 50, 1 / 25]


def small(**kw):
    return make_params(SMALL | kw)


def sim(p, **kw):
    return gs.simulate(p, engine="fast", **kw)


def visits_of(samples: pd.DataFrame) -> list[dict]:
    """Split one robot's samples into visits, in order. Only valid when every visit sees
    at least one event (each visit then starts with a from_arrival sample)."""
    s = samples.reset_index(drop=True)
    gid = np.cumsum(s.from_arrival.to_numpy()) - 1
    assert gid[0] == 0
    out = []
    for g in range(gid[-1] + 1):
        v = s[gid == g]
        assert v.area.nunique() == 1
        first = v.iloc[0]
        out.append(dict(area=int(first.area), start=int(first.tick - first.x),
                        ticks=v.tick.to_numpy(), x=v.x.to_numpy()))
    return out


# ============================================================================ timers

@pytest.mark.parametrize("n", [1, 2, 3, 7, 50, 64, 65, 1000])
def test_timer_tree_gives_every_timer_in_order(n):
    """heap.py: after any sequence of set_key, ``earliest`` is the smallest key set, the
    robot's leaf holds its own key, and taking the earliest and setting its robot's next
    key (the run loop's step) hands out every robot's timers in key order."""
    from gammaswarm.engine import heap

    rng = np.random.default_rng(n)
    h = np.empty(heap.slots(n), dtype=np.int64)
    assert h.size == 2 * max(1, 1 << (n - 1).bit_length()) and h.size >= 2 * n
    bits = max(1, (n - 1).bit_length())
    heap.reset(h)
    keys = {}
    for i in rng.permutation(n):
        keys[i] = heap.make_key(int(rng.integers(0, 1000)), int(rng.integers(0, 4)), i, bits)
        heap.set_key(h, i, keys[i])
        assert heap.earliest(h) == min(keys.values())
    taken = []
    for _ in range(20 * n):
        key = heap.earliest(h)
        assert key == min(keys.values())
        i = heap.key_robot(key, bits)
        assert h[h.size // 2 + i] == key  # robot i's leaf
        taken.append(key)
        # the robot's next timer, at or after this one (a state lasts at least a tick)
        nxt = heap.make_key(heap.key_tick(key, bits) + int(rng.integers(1, 500)),
                            int(rng.integers(0, 4)), i, bits)
        keys[i] = nxt
        heap.set_key(h, i, nxt)
        if n > 1 and rng.random() < 0.1:  # another robot's timer pushed back (failures.py)
            j = int(rng.integers(0, n))
            keys[j] = max(keys[j], heap.make_key(5000, 0, j, bits))
            heap.set_key(h, j, keys[j])
    assert taken == sorted(taken)
    assert (h[h.size // 2 + n:] == heap.EMPTY).all()


# ============================================================================ (a) events

def test_events_per_visit_are_poisson():
    """One robot, exposure estimator, full posterior: each visit's t_obs is a known
    function of the earlier visits to that area (t_obs = ceil(obs_factor * hi(a, b)),
    a += n, b += t_obs), so the whole visit sequence can be rebuilt from the samples
    table. obs_factor 40 makes every visit see ~40 events (P(no event) ~ e^-40), so every
    visit shows up in the samples. Then, given t_obs (fixed on arrival, so the counts
    form a martingale sequence):

    * n ~ Poisson(rate * t_obs): the total within 4 sigma, the Pearson dispersion
      statistic (mean V, variance 2V + sum 1/mu) within 4 sigma;
    * a visit [s, s+t_obs) sees ticks s .. s+t_obs-1: an event at its first tick with
      probability 1-exp(-rate), at its last tick likewise, never at s+t_obs;
    * the first interarrival (from arrival) is geometric on {0, 1, ...} with
      q = exp(-rate): mean q/(1-q);
    * the final belief equals prior + sum of (n, t_obs) over the completed visits.
    """
    p = small(n_robots=1, rates=EASY, estimator="exposure", ci_window=0, obs_factor=40.0,
              termination="none", max_ticks=150_000)
    res = sim(p, reps=12, seed=21, samples=True, robots=True)
    tab = tables(p.ci_level)
    p_hi, p_lo = (1 + p.ci_level) / 2, (1 - p.ci_level) / 2
    rows = []   # (area, t_obs, n, event at first tick, event at last tick, x_first)
    for rep, s in res.samples.groupby("rep"):
        rob = res.robots[res.robots.rep == rep].iloc[0]
        vis = visits_of(s)
        ab = {k: [p.prior_a, p.prior_b] for k in range(2)}
        done = {k: 0 for k in range(2)}
        for j, v in enumerate(vis):
            k = v["area"]
            a, b = ab[k]
            _, hi = credible_interval(a, b, tab, p_hi, p_lo)
            t_obs = max(1, math.ceil(p.obs_factor * hi))
            s0 = v["start"]
            assert (v["ticks"] >= s0).all() and (v["ticks"] < s0 + t_obs).all()
            if j > 0:   # Returning, Nesting (>= 1 tick) and Leaving in between
                prev = vis[j - 1]
                assert s0 >= prev["start"] + prev["t_obs"] + 2 * p.travel_ticks + 1
            v["t_obs"] = t_obs
            if done[k] == rob[f"visits_{k}"]:
                assert j == len(vis) - 1     # only the last visit may be cut off by the end
                assert s0 + t_obs >= p.max_ticks
                continue
            done[k] += 1
            n = len(v["ticks"])
            ab[k] = [a + n, b + t_obs]
            rows.append((k, t_obs, n, v["ticks"][0] == s0, v["ticks"][-1] == s0 + t_obs - 1,
                         v["x"][0]))
        for k in range(2):
            assert done[k] == rob[f"visits_{k}"]
            assert rob[f"a_{k}"] == ab[k][0] and rob[f"b_{k}"] == ab[k][1]
    d = pd.DataFrame(rows, columns=["area", "t_obs", "n", "at_first", "at_last", "x_first"])
    V = len(d)
    assert V > 500 and set(d.area) == {0, 1}
    lam = np.asarray(p.rates)[d.area.to_numpy()]
    mu = lam * d.t_obs.to_numpy()
    n = d.n.to_numpy()
    z = (n.sum() - mu.sum()) / math.sqrt(mu.sum())
    assert abs(z) < SIGMA, z
    pearson = ((n - mu) ** 2 / mu).sum()
    assert abs(pearson - V) < SIGMA * math.sqrt(2 * V + (1 / mu).sum()), (pearson, V)
    pe = 1 - np.exp(-lam)
    for col in ("at_first", "at_last"):
        hits = d[col].to_numpy().sum()
        assert abs(hits - pe.sum()) < SIGMA * math.sqrt((pe * (1 - pe)).sum()), (col, hits, pe.sum())
    for k in range(2):
        xf = d.x_first[d.area == k].to_numpy()
        q = math.exp(-p.rates[k])
        mean, var = q / (1 - q), q / (1 - q) ** 2
        assert abs(xf.mean() - mean) < SIGMA * math.sqrt(var / len(xf)), (k, xf.mean(), mean)


def test_robots_in_one_area_see_the_same_events():
    """Visits start and end at tick boundaries, so two robots that both saw events of
    area k at tick t saw all of them: the same number of samples at (k, t)."""
    res = sim(make_params(SCENARIOS["dmmd_easy"] | dict(termination="none", max_ticks=30_000)),
              reps=4, seed=3, samples=True)
    s = res.samples
    m = s.groupby(["rep", "area", "tick", "robot"]).size().rename("m").reset_index()
    per = m.groupby(["rep", "area", "tick"]).m.agg(["min", "max", "size"])
    assert (per["min"] == per["max"]).all()
    assert (per["size"] > 1).sum() > 200          # many events seen by several robots
    assert (per["max"] > 1).sum() > 10            # and several events in one tick


# ===================================================================== (b) belief update

@pytest.mark.parametrize("W", [0, 5])
def test_interarrival_belief_is_prior_plus_window(W):
    """N=1 (no sharing): a = prior_a + (samples in the window), b = prior_b + their sum,
    exactly (the x are integers). The belief holds completed visits only: a visit cut off
    by the end of the run has samples in the table that are not in the belief; the
    robots table's visits_k says how many visits were completed."""
    p = small(n_robots=1, rates=EASY, ci_window=W, obs_factor=40.0, termination="none",
              max_ticks=40_000)
    res = sim(p, reps=6, seed=4, samples=True, robots=True)
    cut = 0
    for rep, s in res.samples.groupby("rep"):
        rob = res.robots[res.robots.rep == rep].iloc[0]
        vis = visits_of(s)
        for k in range(2):
            vk = [v for v in vis if v["area"] == k]
            done = int(rob[f"visits_{k}"])
            assert len(vk) in (done, done + 1)
            if len(vk) == done + 1:          # the cut-off visit is the robot's last one
                assert vk[-1] is vis[-1]
                cut += 1
            x = np.concatenate([v["x"] for v in vk[:done]])
            assert len(x) > 3 * W + 10
            kept = x if W == 0 else x[-W:]
            assert rob[f"a_{k}"] == p.prior_a + len(kept)
            assert rob[f"b_{k}"] == p.prior_b + kept.sum()
            assert rob[f"events_{k}"] == sum(len(v["x"]) for v in vk)
    assert cut > 0                           # the cut-off case did occur


@pytest.mark.parametrize("warmup", [8, 100, 0])
def test_warmup_goes_to_the_area_with_fewest_own_samples(warmup):
    """One robot, every visit sees ~40 events: while some area has fewer than
    warmup_samples own samples, each visit goes to an area with the fewest (the own
    samples at the decision are those of all earlier visits). Without warm-up the lone
    robot follows its own opinion or chance, and the second visit often repeats the first."""
    p = small(n_robots=1, rates=EASY, obs_factor=40.0, warmup_samples=warmup,
              termination="none", max_ticks=30_000)
    res = sim(p, reps=20, seed=15, samples=True)
    warm_visits = repeats = 0
    for _, s in res.samples.groupby("rep"):
        vis = visits_of(s)
        own = np.zeros(2)
        for j, v in enumerate(vis):
            if own.min() < warmup:
                assert own[v["area"]] == own.min(), (j, own, v["area"])
                warm_visits += 1
            own[v["area"]] += len(v["x"])
        repeats += vis[1]["area"] == vis[0]["area"]
    if warmup == 0:
        assert warm_visits == 0 and repeats >= 5
    else:
        assert repeats == 0 and warm_visits >= (40 if warmup == 8 else 80)


Ring = namedtuple("Ring", ["ring_len", "ring_head", "ring_dn", "ring_dx"])
RingKp = namedtuple("RingKp", ["ci_window", "prior_a", "prior_b", "forget"])


def _ring(W, prior_a, prior_b, forget=0.0):
    w = max(W, 1)
    st = Ring(np.zeros((1, 1, 1), np.int64), np.zeros((1, 1, 1), np.int64),
              np.zeros((1, 1, 1, w)), np.zeros((1, 1, 1, w)))
    return st, RingKp(W, float(prior_a), float(prior_b), float(forget))


def test_add_to_window_add_then_evict_and_floors():
    """The engine's ring buffer, called directly, on the hand-worked sequences of
    tests/test_reference.py (add first, then evict the oldest; floors at the prior)."""
    st, kp = _ring(3, 2.0, 40.0)
    a, b = 2.0, 40.0
    seq = []
    for x in (2, 3, 0, 5, 7):
        a, b = belief.add_to_window(st, 0, 0, 0, a, b, 1.0, float(x), kp)
        seq.append((a, b))
    assert seq == [(3, 42), (4, 45), (5, 45), (5, 48), (5, 52)]
    # full posterior: nothing leaves
    st, kp = _ring(0, 2.0, 40.0)
    a, b = 2.0, 40.0
    for x in (2, 3, 0, 5):
        a, b = belief.add_to_window(st, 0, 0, 0, a, b, 1.0, float(x), kp)
    assert (a, b) == (6.0, 50.0)
    # interarrival floor: b lowered by sharing, then the old sample leaves
    st, kp = _ring(1, 2.0, 40.0)
    a, b = belief.add_to_window(st, 0, 0, 0, 2.0, 40.0, 1.0, 100.0, kp)
    assert (a, b) == (3.0, 140.0)
    a, b = belief.add_to_window(st, 0, 0, 0, a, 60.0, 1.0, 1.0, kp)
    assert (a, b) == (3.0, 40.0)
    # exposure: both floors bind
    st, kp = _ring(1, 2.0, 40.0)
    a, b = belief.add_to_window(st, 0, 0, 0, 2.0, 40.0, 5.0, 100.0, kp)
    assert (a, b) == (7.0, 140.0)
    a, b = belief.add_to_window(st, 0, 0, 0, 3.0, 60.0, 0.0, 10.0, kp)
    assert (a, b) == (2.0, 40.0)


@pytest.mark.parametrize("estimator,W", [("interarrival", 2), ("exposure", 1)])
def test_belief_never_below_prior_with_sharing(estimator, W):
    """Sharing lowers (a, b) towards the nest mean, after which an eviction could take
    them below the prior; the floors keep every robot's belief >= the prior."""
    p = make_params(SCENARIOS["sharing_easy"] | dict(ci_window=W, estimator=estimator,
                                                     termination="none", max_ticks=20_000))
    rob = sim(p, reps=30, seed=5, robots=True).robots
    for k in range(2):
        assert (rob[f"a_{k}"] >= p.prior_a).all() and (rob[f"b_{k}"] >= p.prior_b).all()
        assert (rob[f"a_{k}"] % 1 != 0).any()      # sharing did act (a not an integer)


# ================================================================ (c) credible intervals

A_GRID = [0.05, 0.1, 0.3, 0.5, 0.77, 1.0, 1.5, 2.0, 2.5, 3.0, 7.3, 10.0, 33.3, 100.0, 250.5,
          1000.0, 4095.0, 4096.0, 4097.5, 1e4, 3.3e4, 1e5]
P_GRID = [1e-4, 5e-4, 0.005, 0.025, 0.05, 0.1, 0.25, 0.5, 0.75, 0.9, 0.95, 0.975, 0.995, 0.9995]
LEVELS = [0.5, 0.8, 0.9, 0.95, 0.99, 0.999]


def test_gammaincinv_matches_scipy():
    worst = 0.0
    for a in A_GRID:
        for q in P_GRID:
            want = special.gammaincinv(a, q)
            got = gammaincinv(a, q)
            worst = max(worst, abs(got - want) / want)
    assert worst < 1e-10, worst


def test_gammaincinv_deep_tails():
    """The Halley iteration on a dense (a, p) grid reaching p = 1e-9 and 1 - 1e-9: its
    Wilson-Hilferty start is far off in the deep lower tail (a ~ 2-4, p < 1e-5 once gave
    errors of 10^6 relative); the small-x start covers it."""
    a = np.geomspace(0.05, 1e5, 240)
    p = np.concatenate([np.geomspace(1e-9, 0.5, 50), 1 - np.geomspace(1e-9, 0.5, 50)])
    got = np.array([[gammaincinv(x, q) for q in p] for x in a])
    want = special.gammaincinv(a[:, None], p[None, :])
    rel = np.abs(got / want - 1)
    assert rel.max() < 1e-10, np.unravel_index(rel.argmax(), rel.shape)


@pytest.mark.parametrize("level", LEVELS)
def test_credible_interval_is_invgamma_ppf(level):
    tab = tables(level)
    p_hi, p_lo = (1 + level) / 2, (1 - level) / 2
    for a in A_GRID + [float(j) for j in (1, 2, 3, 17, 500, 4095)]:
        for b in (1.0, 4000.0, 1e6):
            lo, hi = credible_interval(a, b, tab, p_hi, p_lo)
            d = stats.invgamma(a, scale=b)
            assert lo == pytest.approx(d.ppf(p_lo), rel=1e-10), (a, b)
            assert hi == pytest.approx(d.ppf(p_hi), rel=1e-10), (a, b)


DENSE_LEVELS = [0.01, 0.3, 0.5, 0.8, 0.9, 0.95, 0.99, 0.999, 0.9999]


@pytest.mark.parametrize("fine", [True, False], ids=["quintic", "halley"])
def test_fractional_a_quantiles_dense(fine):
    """Every path a fractional a can take (belief sharing, a fractional prior_a), on a
    dense grid of a and of levels, to 1e-10 relative of scipy: the certified quintics
    (fine=True; where certification fails, 0.9999 below a = 2, Halley), and the Halley
    path alone (fine=False, the path the quintics replace)."""
    a = np.concatenate([np.arange(0.05, 1.0, 0.0137), np.arange(1.0, 64.0, 0.00731),
                        np.arange(64.0, 4200.0, 0.377)])
    a = a[a != np.floor(a)]
    for level in DENSE_LEVELS:
        tab = tables(level, fine=fine)
        p_hi, p_lo = (1 + level) / 2, (1 - level) / 2
        got = np.array([inv_quantiles(x, tab, p_hi, p_lo) for x in a])
        want = np.stack([special.gammaincinv(a, p_hi), special.gammaincinv(a, p_lo)], axis=1)
        rel = np.abs(got / want - 1).max(axis=1)
        assert rel.max() < 1e-10, (level, a[rel.argmax()], rel.max())


def test_quintics_are_certified_and_certification_bites():
    """The quintic regions are on for the levels one uses (so the dense test above tests
    them, not Halley), off when not asked for, and off when the polynomials are wrong:
    a one-part-in-10^9 error in the node-to-coefficient matrix fails certification."""
    for level in (0.5, 0.8, 0.9, 0.95, 0.99, 0.999):
        assert (tables(level)[0, FLAG_BASE:] == 1.0).all(), level
        assert (tables(level, fine=False)[0, FLAG_BASE:] == 0.0).all(), level
    good = quantile._FROM_NODES
    try:
        quantile._FROM_NODES = good * (1 + 1e-9)
        assert (tables.__wrapped__(0.95)[0, FLAG_BASE:] == 0.0).all()
    finally:
        quantile._FROM_NODES = good
    assert (tables.__wrapped__(0.95)[0, FLAG_BASE:] == 1.0).all()


@pytest.mark.parametrize("level", [0.95, 0.8])
def test_table_path_equals_scipy(level):
    """Integer a below TABLE_SIZE is looked up: the table is scipy's gammaincinv, and
    credible_interval returns exactly b / that."""
    tab = tables(level)
    p_hi, p_lo = (1 + level) / 2, (1 - level) / 2
    j = np.arange(1, TABLE_SIZE)
    assert np.array_equal(tab[0, 1:TABLE_SIZE], special.gammaincinv(j.astype(float), p_hi))
    assert np.array_equal(tab[1, 1:TABLE_SIZE], special.gammaincinv(j.astype(float), p_lo))
    for a in (1, 2, 3, 10, 123, 4095):
        g_hi, g_lo = inv_quantiles(float(a), tab, p_hi, p_lo)
        assert (g_hi, g_lo) == (special.gammaincinv(a, p_hi), special.gammaincinv(a, p_lo))
        lo, hi = credible_interval(float(a), 4000.0, tab, p_hi, p_lo)
        assert (lo, hi) == (4000.0 / g_hi, 4000.0 / g_lo)


def test_engine_intervals_in_runs_are_scipy():
    """The (a, b) a run ends with give the interval scipy gives (non-integer a from
    sharing goes through the certified quintic): t_obs of a lone robot's next visit."""
    p = make_params(SCENARIOS["sharing_easy"] | dict(termination="none", max_ticks=10_000))
    rob = sim(p, reps=3, seed=2, robots=True).robots
    tab = tables(p.ci_level)
    for _, r in rob.iterrows():
        for k in range(2):
            lo, hi = credible_interval(r[f"a_{k}"], r[f"b_{k}"], tab, 0.975, 0.025)
            d = stats.invgamma(r[f"a_{k}"], scale=r[f"b_{k}"])
            assert lo == pytest.approx(d.ppf(0.025), rel=1e-10)
            assert hi == pytest.approx(d.ppf(0.975), rel=1e-10)


# ===================================================================== (d) equal rates

def _winner(runs: pd.DataFrame, K: int) -> np.ndarray:
    return np.argmax(runs[[f"frac_{k}" for k in range(K)]].to_numpy(), axis=1)


@pytest.mark.parametrize("K", [2, 3])
def test_equal_rates_baseline_winner_is_uniform(K):
    p = make_params(SCENARIOS["equal_rates_baseline"] | dict(rates=[1 / 40] * K,
                                                             termination="consensus",
                                                             max_ticks=60_000))
    d = sim(p, reps=600, seed=7).runs
    assert d.accuracy.isna().all()
    done = d[d.reason == "consensus"]
    assert len(done) > 550
    counts = np.bincount(_winner(done, K), minlength=K)
    assert stats.chisquare(counts).pvalue > P_MIN, counts


@pytest.mark.parametrize("K", [2, 3])
def test_equal_rates_dmmd_favours_no_area(K):
    """Fixed horizon: which area got the most visits, and which the most robots' final
    opinions (runs with a unique majority), are uniform over the areas. (A short window,
    3, makes chance separations of the intervals, hence opinions, frequent.)"""
    p = make_params(SCENARIOS["equal_rates"] | dict(rates=[1 / 40] * K, ci_window=3,
                                                    max_ticks=15_000))
    d = sim(p, reps=800 if K == 2 else 2400, seed=8).runs
    v = d[[f"visits_{k}" for k in range(K)]].to_numpy()
    uniq = (v == v.max(axis=1, keepdims=True)).sum(axis=1) == 1
    counts = np.bincount(v[uniq].argmax(axis=1), minlength=K)
    assert uniq.sum() > 0.75 * len(d) and stats.chisquare(counts).pvalue > P_MIN, counts
    f = d[[f"frac_{k}" for k in range(K)]].to_numpy()
    uniq = ((f == f.max(axis=1, keepdims=True)).sum(axis=1) == 1) & (f.max(axis=1) > 0)
    counts = np.bincount(f[uniq].argmax(axis=1), minlength=K)
    # ~40 of 2400 runs (1.7%) end with a unique opinion majority at K = 3 (seeds 8, 9 of
    # the pre-world engine: 52, 38); 20 is more than 3 sd below that
    assert uniq.sum() > (50 if K == 2 else 20) and stats.chisquare(counts).pvalue > P_MIN, counts
    # visits differences are symmetric about 0 (Wilcoxon signed-rank, per run)
    diff = v[:, 0] - v[:, K - 1]
    assert stats.wilcoxon(diff[diff != 0]).pvalue > P_MIN


# ================================================================ (e) area 0 is not special

def _ks(a, b):
    return stats.ks_2samp(np.asarray(a), np.asarray(b), method="asymp").pvalue


@pytest.mark.parametrize("name,swapped", [("dmmd_easy", "swapped"),
                                          ("sharing_easy", "swapped_sharing"),
                                          ("baseline_easy", None)])
def test_swapped_rates_mirror_the_results(name, swapped):
    sc = SCENARIOS[name]
    sw = SCENARIOS[swapped] if swapped else sc | dict(rates=list(reversed(sc["rates"])))
    assert list(sw["rates"]) == list(reversed(sc["rates"]))
    a = sim(sc, reps=300, seed=10).runs
    b = sim(sw, reps=300, seed=11).runs
    assert (a.correct_area == 0).all() and (b.correct_area == 1).all()
    assert a.accuracy.mean() > 0.8 and b.accuracy.mean() > 0.8
    assert stats.fisher_exact([[(a.accuracy == 1).sum(), (a.accuracy < 1).sum()],
                               [(b.accuracy == 1).sum(), (b.accuracy < 1).sum()]]).pvalue > P_MIN
    for ma, mb in (("end_tick", "end_tick"), ("visits_0", "visits_1"), ("visits_1", "visits_0"),
                   ("frac_0", "frac_1"), ("events_observed", "events_observed")):
        assert _ks(a[ma], b[mb]) > P_MIN, (ma, mb)


def test_three_areas_safest_anywhere():
    """The safest area first, in the middle (the scenario) or last: the swarm finds it,
    and the runs are the same up to relabelling of the areas."""
    base = SCENARIOS["three_areas"]          # rates [1/20, 1/50, 1/25]: area 1 is safest
    r = base["rates"]
    orders = {"middle": [0, 1, 2], "first": [1, 0, 2], "last": [0, 2, 1]}
    out = {}
    for i, (label, order) in enumerate(orders.items()):
        rates = [r[j] for j in order]              # new area m has old area order[m]'s rate
        d = sim(base | dict(rates=rates), reps=200, seed=20 + i).runs
        safe = int(np.argmin(rates))
        assert (d.correct_area == safe).all()
        ok = d[d.reason == "consensus"]
        assert len(ok) > 190 and (ok[f"frac_{safe}"] == 1).mean() > 0.95, label
        # relabel back to the original areas
        out[label] = pd.DataFrame({f"visits_{order[m]}": d[f"visits_{m}"] for m in range(3)}
                                  | {"end_tick": d.end_tick, "accuracy": d.accuracy})
    for label in ("first", "last"):
        for m in ("end_tick", "visits_0", "visits_1", "visits_2"):
            assert _ks(out["middle"][m], out[label][m]) > P_MIN, (label, m)


# ===================================================================== (f) reproducibility

def _assert_results_equal(r1, r2):
    for name in ("runs", "timeseries", "samples", "robots"):
        t1, t2 = getattr(r1, name), getattr(r2, name)
        assert (t1 is None) == (t2 is None), name
        if t1 is not None:
            pd.testing.assert_frame_equal(t1.reset_index(drop=True), t2.reset_index(drop=True),
                                          check_exact=True)


REPRO = SCENARIOS["sharing_easy"] | dict(message_loss=0.2, max_ticks=20_000)


def test_same_seed_same_tables():
    a = sim(REPRO, reps=6, seed=7, point=3, samples=True, robots=True)
    b = sim(REPRO, reps=6, seed=7, point=3, samples=True, robots=True)
    _assert_results_equal(a, b)
    c = sim(REPRO, reps=6, seed=8, point=3, samples=True, robots=True)
    assert not a.runs.end_tick.equals(c.runs.end_tick)
    d = sim(REPRO, reps=6, seed=7, point=4, samples=True, robots=True)
    assert not a.runs.end_tick.equals(d.runs.end_tick)
    assert a.runs.end_tick.nunique() > 1       # repetitions differ from each other


def test_block_of_reps_equals_same_reps_in_batch():
    whole = sim(REPRO, reps=7, seed=7, point=3, samples=True, robots=True)
    part = sim(REPRO, reps=3, seed=7, point=3, first_rep=2, samples=True, robots=True)
    for name in ("runs", "timeseries", "samples", "robots"):
        w = getattr(whole, name)
        w = w[w.rep.between(2, 4)].reset_index(drop=True)
        pd.testing.assert_frame_equal(w, getattr(part, name).reset_index(drop=True),
                                      check_exact=True)


def test_threads_do_not_change_results(monkeypatch):
    out = []
    for n in ("1", "2", "3"):
        monkeypatch.setenv("GAMMASWARM_THREADS", n)
        assert engine.default_threads() == int(n)
        out.append(sim(REPRO, reps=7, seed=9, samples=True, robots=True))
    _assert_results_equal(out[0], out[1])
    _assert_results_equal(out[0], out[2])


def test_sample_buffer_overflow_rerun_is_identical(monkeypatch):
    """Repetitions that outgrow the sample buffer are rerun from their seeds with room."""
    full = sim(REPRO, reps=4, seed=9, samples=True, robots=True)
    monkeypatch.setattr(engine, "sample_capacity_guess", lambda p: 50)
    tight = sim(REPRO, reps=4, seed=9, samples=True, robots=True)
    assert (full.runs.events_observed > 50).all()
    _assert_results_equal(full, tight)


# ============================================================ (g) termination, timeseries

def test_termination_semantics():
    # consensus: every robot holds one decided opinion
    d = sim(SCENARIOS["dmmd_easy"], reps=100, seed=12).runs
    c = d[d.reason == "consensus"]
    assert len(c) > 90
    assert (c[["frac_0", "frac_1"]].max(axis=1) == 1).all() and (c.frac_undecided == 0).all()
    assert (c.all_decided_tick <= c.end_tick).all() and (c.end_tick < c.max_ticks).all()
    t = d[d.reason == "timeout"]
    assert (t.end_tick == t.max_ticks).all()
    assert (t[["frac_0", "frac_1"]].max(axis=1) < 1).all()
    # opinion: nobody undecided, and the run ends the tick that first happens
    d = sim(SCENARIOS["opinion_termination"], reps=60, seed=12).runs
    o = d[d.reason == "opinion"]
    assert len(o) > 50 and (o.frac_undecided == 0).all()
    assert (o.all_decided_tick == o.end_tick).all()
    # none: always to max_ticks, even when the swarm agrees early
    d = sim(SCENARIOS["dmmd_easy"] | dict(termination="none", max_ticks=30_000), reps=40,
            seed=12).runs
    assert (d.reason == "timeout").all() and (d.end_tick == 30_000).all()
    assert d.all_decided_tick.notna().sum() > 10


@pytest.mark.parametrize("name", ["dmmd_easy", "baseline_easy", "sharing_easy"])
def test_run_ends_in_the_tick_of_the_decision(name):
    """end_tick = t when the condition first holds at the end of tick t: capping the same
    run at max_ticks = t (ticks < t simulated) gives a timeout without it; at t + 1 the
    identical consensus run. (The random stream does not depend on max_ticks.)"""
    p = make_params(SCENARIOS[name])
    d = sim(p, reps=5, seed=13).runs
    assert (d.reason == "consensus").sum() >= 3
    for _, row in d[d.reason == "consensus"].iterrows():
        rep, e = int(row.rep), int(row.end_tick)
        before = sim(p.replace(max_ticks=e), reps=1, seed=13, first_rep=rep).runs.iloc[0]
        assert before.reason == "timeout" and before.end_tick == e
        assert max(before.frac_0, before.frac_1) < 1
        at = sim(p.replace(max_ticks=e + 1), reps=1, seed=13, first_rep=rep).runs.iloc[0]
        assert at.reason == "consensus" and at.end_tick == e
        for col in ("frac_0", "frac_1", "events_observed", "visits_0", "visits_1"):
            assert at[col] == row[col]


def test_timeseries_rows():
    base = SCENARIOS["dmmd_easy"] | dict(record_every=1000)
    N = base["n_robots"]
    for p, seed in ((make_params(base), 5), (make_params(base | dict(termination="none",
                                                                    max_ticks=5_500)), 5),
                    (make_params(base | dict(termination="none", max_ticks=5_000)), 5),
                    (make_params(SCENARIOS["baseline_easy"] | dict(record_every=700)), 6)):
        res = sim(p, reps=6, seed=seed)
        for rep, ts in res.timeseries.groupby("rep"):
            run = res.runs[res.runs.rep == rep].iloc[0]
            tick = ts.tick.to_numpy()
            assert tick[0] == 0 and ts.n_undecided.iloc[0] == N and ts.events.iloc[0] == 0
            assert tick[-1] == run.end_tick
            assert (tick[:-1] % p.record_every == 0).all()
            assert (np.diff(tick[:-1]) == p.record_every).all() and len(set(tick)) == len(tick)
            assert tick[-1] - tick[-2] <= p.record_every
            cnt = ts[[f"n_{k}" for k in range(2)] + ["n_undecided"]].to_numpy()
            assert (cnt.sum(axis=1) == N).all()
            last = ts.iloc[-1]
            assert last.n_0 == round(run.frac_0 * N) and last.n_1 == round(run.frac_1 * N)
            assert last.events == run.events_observed
            assert (np.diff(ts.events.to_numpy()) >= 0).all()
    # a row holds the state at the START of its tick: the final state of a run capped there
    p = make_params(base | dict(termination="none", max_ticks=5_500))
    res = sim(p, reps=3, seed=5)
    for cap in (2000, 3000, 5000):
        rc = sim(p.replace(max_ticks=cap), reps=3, seed=5)
        row = res.timeseries[res.timeseries.tick == cap].reset_index(drop=True)
        assert (row.events.to_numpy() == rc.runs.events_observed.to_numpy()).all()
        assert (row.n_0.to_numpy() == np.round(rc.runs.frac_0.to_numpy() * N)).all()
        assert (row.n_undecided.to_numpy() == np.round(rc.runs.frac_undecided.to_numpy() * N)).all()


# ======================================================== (h) samples and robots vs runs

@pytest.mark.parametrize("name", ["dmmd_easy", "sharing_easy", "baseline_easy", "exposure",
                                  "three_areas", "one_robot"])
def test_samples_and_robots_consistent_with_runs(name):
    p = make_params(SCENARIOS[name])
    K, N = p.n_areas, p.n_robots
    res = sim(p, reps=10, seed=14, samples=True, robots=True)
    runs, s, rob = res.runs.set_index("rep"), res.samples, res.robots
    n_rows = s.groupby("rep").size().reindex(runs.index, fill_value=0)
    assert (n_rows == runs.events_observed).all()
    per_area = s.groupby(["rep", "area"]).size().unstack(fill_value=0).reindex(runs.index, fill_value=0)
    for k in range(K):
        assert (per_area.get(k, 0) == runs[f"samples_{k}"]).all()
        assert (rob.groupby("rep")[f"events_{k}"].sum() == runs[f"samples_{k}"]).all()
        assert (rob.groupby("rep")[f"visits_{k}"].sum() == runs[f"visits_{k}"]).all()
    assert (runs[[f"samples_{k}" for k in range(K)]].sum(axis=1) == runs.events_observed).all()
    assert (s.x >= 0).all() and s.area.between(0, K - 1).all() and s.robot.between(0, N - 1).all()
    end = runs.end_tick.reindex(s.rep).to_numpy()
    assert (s.tick.to_numpy() <= end).all() and (s.tick < p.max_ticks).all()
    # per robot: time order, x = gap to the previous sample of the visit
    for (rep, r), g in s.groupby(["rep", "robot"]):
        t, x, fa, ar = (g.tick.to_numpy(), g.x.to_numpy(), g.from_arrival.to_numpy(),
                        g.area.to_numpy())
        assert (np.diff(t) >= 0).all()
        inner = ~fa[1:]
        assert (x[1:][inner] == np.diff(t)[inner]).all() and (ar[1:][inner] == ar[:-1][inner]).all()
        assert fa[0]
        vis = rob[(rob.rep == rep) & (rob.robot == r)][[f"visits_{k}" for k in range(K)]].to_numpy().sum()
        assert fa.sum() <= vis + 1          # + 1: a visit cut off by the end of the run
    # final opinions
    for k in range(K):
        assert np.allclose(rob.groupby("rep").opinion.apply(lambda o: (o == k).mean()),
                           runs[f"frac_{k}"])
    assert np.allclose(rob.groupby("rep").opinion.apply(lambda o: (o == -1).mean()),
                       runs.frac_undecided)
