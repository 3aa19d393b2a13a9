"""Fast tests of the reference twin (gammaswarm/reference.py) against analytic facts and
the conventions of docs/model.md. Every random test uses a fixed seed; tolerances are
stated in sigmas of the exact null distribution, so a failure means a real defect."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import gammaswarm as gs
from gammaswarm import reference as ref
from gammaswarm.params import make_params
from gammaswarm.result import REASON_CODE
from gammaswarm.seeding import rep_generator

sys.path.insert(0, str(Path(__file__).parent))
from scenarios import SCENARIOS  # noqa: E402

SMALL = dict(n_robots=4, travel_ticks=5, init_wait_max=20, prior_b=10.0, time_scale=10.0,
             c_diss=100.0, t_diss_max=50, obs_factor=6.0, record_every=1000)
EASY = [1 / 50, 1 / 25]


def small(**kw):
    return make_params(SMALL | kw)


def rec_of(p, seed=0, rep=0, **kw):
    return ref.run_rep(p, rep_generator(seed, 0, rep), **kw)


def records_equal(r1, r2) -> bool:
    for name in r1.__dataclass_fields__:
        v1, v2 = getattr(r1, name), getattr(r2, name)
        if isinstance(v1, dict) or isinstance(v2, dict):
            if (v1 is None) != (v2 is None):
                return False
            if v1 is not None:
                if set(v1) != set(v2):
                    return False
                for k in v1:
                    if not np.array_equal(np.asarray(v1[k]), np.asarray(v2[k]), equal_nan=True):
                        return False
        elif isinstance(v1, np.ndarray):
            if not np.array_equal(v1, v2):
                return False
        elif v1 != v2:
            return False
    return True


# --------------------------------------------------------------------------- pieces

def test_visit_samples_by_hand():
    # visit from tick 10; one event at 12, two at 15, one at 20
    got = ref.visit_samples(10, [(12, 1), (15, 2), (20, 1)])
    assert got == [(2, 12, True), (3, 15, False), (0, 15, False), (5, 20, False)]
    assert ref.visit_samples(7, []) == []


def test_conjugate_update_by_hand():
    bl = ref.AreaBelief(2.0, 40.0, 0)           # full posterior
    for x in (2, 3, 0, 5):
        bl.add_interarrival(x)
    assert (bl.a, bl.b) == (6.0, 50.0)
    bl = ref.AreaBelief(2.0, 40.0, 0)
    bl.add_exposure(3, 120)
    bl.add_exposure(0, 80)
    assert (bl.a, bl.b) == (5.0, 240.0)


def test_ring_buffer_add_then_evict():
    bl = ref.AreaBelief(2.0, 40.0, 3)
    seq = []
    for x in (2, 3, 0, 5, 7):
        bl.add_interarrival(x)
        seq.append((bl.a, bl.b, list(bl.buf)))
    assert seq == [(3, 42, [2]), (4, 45, [2, 3]), (5, 45, [2, 3, 0]),
                   (5, 48, [3, 0, 5]),        # 5 added (a 6, b 50), then 2 evicted
                   (5, 52, [0, 5, 7])]        # 7 added (a 6, b 55), then 3 evicted


def test_ring_buffer_floors_at_prior():
    # interarrival: b would drop below prior_b after a sharing update lowered it
    bl = ref.AreaBelief(2.0, 40.0, 1)
    bl.add_interarrival(100)                  # a 3, b 140, buf [100]
    bl.b = 60.0                               # as after a sharing update
    bl.add_interarrival(1)                    # b 61, then 100 leaves: max(-39, 40)
    assert (bl.a, bl.b) == (3.0, 40.0)
    # exposure: both floors bind
    bl = ref.AreaBelief(2.0, 40.0, 1)
    bl.add_exposure(5, 100)                   # a 7, b 140
    bl.a, bl.b = 3.0, 60.0                    # as after sharing
    bl.add_exposure(0, 10)                    # a 3, b 70; (5, 100) leaves
    assert (bl.a, bl.b) == (2.0, 40.0)
    assert list(bl.buf) == [(0, 10)]


@pytest.mark.parametrize("a,b,level", [(2.0, 40.0, 0.95), (12.0, 530.0, 0.95), (3.7, 1e4, 0.8),
                                       (250.0, 5000.0, 0.99), (0.6, 3.0, 0.5)])
def test_credible_interval_is_invgamma_ppf(a, b, level):
    lo, hi = ref.credible_interval(a, b, level)
    d = stats.invgamma(a, scale=b)
    assert lo == pytest.approx(d.ppf((1 - level) / 2), rel=1e-9)
    assert hi == pytest.approx(d.ppf((1 + level) / 2), rel=1e-9)


def test_opinion_rule():
    level = 0.95
    # well separated: area 0 has the long interarrival time
    assert ref.opinion_from_belief([200.0, 200.0], [10000.0, 5000.0], level) == 0
    assert ref.opinion_from_belief([200.0, 200.0], [5000.0, 10000.0], level) == 1
    # overlapping intervals: undecided
    assert ref.opinion_from_belief([12.0, 12.0], [500.0, 300.0], level) == -1
    # three areas: must beat every other one
    assert ref.opinion_from_belief([200.0] * 3, [10000.0, 5000.0, 4000.0], level) == 0
    assert ref.opinion_from_belief([200.0] * 3, [10000.0, 9800.0, 4000.0], level) == -1


def test_majority_vote():
    first = lambda opts: opts[0]   # noqa: E731
    last = lambda opts: opts[-1]   # noqa: E731
    assert ref.majority_vote(0, [1, 1], 2, first) == 1
    assert ref.majority_vote(1, [0], 2, first) == 0 and ref.majority_vote(1, [0], 2, last) == 1
    assert ref.majority_vote(-1, [], 3, last) == 2          # no ballots: all areas
    assert ref.majority_vote(-1, [2, 0, 2], 3, first) == 2
    assert ref.majority_vote(0, [], 2, last) == 0           # own opinion alone


# --------------------------------------------------------------------------- events

def test_events_per_visit_are_poisson_and_shared():
    p = small(n_robots=3, rates=EASY, termination="none", max_ticks=30_000, ci_window=0)
    log = []
    rec = rec_of(p, seed=11, samples=True, visit_log=log)
    n = np.array([v[4] for v in log], dtype=float)
    mu = np.array([p.rates[v[1]] * v[3] for v in log])
    V = len(log)
    assert V > 150
    # total count: sum of independent Poissons, z within 4 sigma
    z = (n.sum() - mu.sum()) / math.sqrt(mu.sum())
    assert abs(z) < 4, z
    # dispersion: Pearson statistic ~ chi2(V) (mean V, var ~ 2V + sum 1/mu)
    pearson = ((n - mu) ** 2 / mu).sum()
    sd = math.sqrt(2 * V + (1 / mu).sum())
    assert abs(pearson - V) < 5 * sd, (pearson, V, sd)
    # robots measuring the same area at the same tick see the same events
    s = rec.samples
    seen = {}
    for r, k, t in zip(s["robot"], s["area"], s["tick"]):
        seen.setdefault((int(r), int(k)), []).append(int(t))
    checked = 0
    for (r, k, start, t_obs, _) in log:
        for (r2, k2), ticks in seen.items():
            if k2 != k or r2 == r:
                continue
            for e in ticks:
                if start <= e < start + t_obs:
                    mine = seen.get((r, k), [])
                    assert mine.count(e) == ticks.count(e)
                    checked += 1
    assert checked > 20
    # a visit [start, start+t_obs) sees the events of ticks start .. start+t_obs-1,
    # including its first and its last tick
    at_first = at_last = 0
    by_robot = {}
    for r, k, t, x, fa in zip(s["robot"], s["area"], s["tick"], s["x"], s["from_arrival"]):
        by_robot.setdefault(int(r), []).append((int(k), int(t), float(x), bool(fa)))
    for r, lst in by_robot.items():
        visits = [v for v in log if v[0] == r]
        i = 0
        for (_, k, start, t_obs, nv) in visits:
            for (k2, t, x, fa) in lst[i:i + nv]:
                assert k2 == k and start <= t < start + t_obs
                at_first += t == start
                at_last += t == start + t_obs - 1
                if fa:
                    assert x == t - start
            i += nv
    assert at_first > 0 and at_last > 0
    # samples, visits, events are consistent with the record
    # events are booked when they happen: a visit cut off by the end of the run adds some
    assert rec.events_observed == len(s["tick"]) >= int(n.sum())
    assert rec.visits.sum() == V


def test_hearing_is_stay_overlap():
    """Ballots heard at the end of a stay == for every other robot with a stay that
    overlaps it (s_j < e_i and s_i < e_j), the broadcast of its latest such stay."""
    p = make_params(SCENARIOS["dmmd_easy"] | dict(termination="none", max_ticks=15_000))
    log = {}
    rec_of(p, seed=8, nest_log=log)
    stays, votes = log["stays"], log["votes"]
    assert len(votes) > 100
    nonempty = 0
    for i, s_i, e_i, heard in votes:
        want = {}
        for j, s_j, e_j, op in sorted(stays, key=lambda x: x[1]):
            if j != i and s_j < e_i and s_i < e_j:
                want[j] = op            # later stays overwrite: the latest one wins
        assert heard == want, (i, s_i, e_i)
        nonempty += bool(want)
    assert nonempty > 30
    decided = sum(op >= 0 for _, _, _, h in votes for op in h.values())
    assert decided > 10


def test_belief_equals_prior_plus_own_samples():
    """N=1 (no sharing): a = prior_a + (samples in window), b = prior_b + their sum."""
    for W in (0, 5):
        p = small(n_robots=1, rates=EASY, termination="none", max_ticks=8_000, ci_window=W)
        log = []
        rec = rec_of(p, seed=4, samples=True, robots=True, visit_log=log)
        s = rec.samples
        for k in range(2):
            seen = s["x"][s["area"] == k]
            # the belief holds completed visits only; a visit cut off at the end does not count
            x = seen[:sum(v[4] for v in log if v[1] == k)]
            assert len(x) > W
            kept = x if W == 0 else x[-W:]
            assert rec.robots["a"][0, k] == pytest.approx(p.prior_a + len(kept))
            assert rec.robots["b"][0, k] == pytest.approx(p.prior_b + kept.sum())
            assert rec.robots["events"][0, k] == len(seen) == rec.samples_per_area[k]
        first = s["from_arrival"]
        assert first.sum() <= rec.visits.sum() + 1 and (s["x"] >= 0).all()  # +1: a cut-off visit


def test_exposure_belief_equals_prior_plus_visits():
    p = small(n_robots=1, rates=EASY, termination="none", max_ticks=6_000, ci_window=0,
              estimator="exposure")
    log = []
    rec = rec_of(p, seed=2, robots=True, visit_log=log)
    for k in range(2):
        vk = [v for v in log if v[1] == k]
        assert rec.robots["a"][0, k] == pytest.approx(p.prior_a + sum(v[4] for v in vk))
        assert rec.robots["b"][0, k] == pytest.approx(p.prior_b + sum(v[3] for v in vk))


def test_warmup_alternates_areas():
    """warm-up 8: after a first visit with events, the robot goes to the other area."""
    def second_differs(warmup):
        out = []
        for rep in range(6):
            p = small(n_robots=6, rates=EASY, termination="none", max_ticks=3_000,
                      warmup_samples=warmup)
            log = []
            rec_of(p, seed=9, rep=rep, visit_log=log)
            for r in range(6):
                v = [x for x in log if x[0] == r]
                if len(v) >= 2 and v[0][4] > 0 and v[0][4] < 8:
                    out.append(v[1][1] != v[0][1])
        return out
    with_w = second_differs(8)
    assert len(with_w) > 10 and all(with_w)
    without = second_differs(0)
    assert len(without) > 10 and not all(without)


# --------------------------------------------------------------------------- runs

def _runs(name, reps, seed=1, **kw):
    return gs.simulate(SCENARIOS[name] | kw, reps=reps, seed=seed, engine="reference").runs


def test_equal_rates_favour_no_area():
    # baseline always reaches consensus; with equal rates the winner is a fair coin
    d = _runs("equal_rates_baseline", 80, termination="consensus", max_ticks=40_000)
    assert (d.reason == "consensus").all()
    assert d.accuracy.isna().all()
    n0 = int((d.frac_0 == 1).sum())
    assert abs(n0 - 40) < 4 * math.sqrt(80 * 0.25), n0          # binomial, 4 sigma
    # dmmd: visits split evenly over a fixed horizon
    d = _runs("equal_rates", 6)
    diff = (d.visits_0 - d.visits_1).to_numpy()
    tot = (d.visits_0 + d.visits_1).to_numpy()
    assert abs(diff.sum()) < 4 * math.sqrt(tot.sum())   # as if each visit were a fair coin


def test_swapped_rates_give_swapped_answer():
    a = _runs("dmmd_easy", 6)
    b = _runs("swapped", 6)
    assert (a.reason == "consensus").all() and (b.reason == "consensus").all()
    assert (a.frac_0 == 1).all() and (b.frac_1 == 1).all()
    assert (a.visits_0 > a.visits_1).mean() >= 0.8
    assert (b.visits_1 > b.visits_0).mean() >= 0.8


def test_three_areas():
    res = gs.simulate(SCENARIOS["three_areas"], reps=3, seed=1, engine="reference", robots=True,
                      samples=True)
    d = res.runs
    assert {"frac_2", "visits_2", "samples_2"} <= set(d.columns)
    assert (d.reason == "consensus").all() and (d.accuracy == 1).all()
    assert (res.robots.opinion == 1).all() and {"a_2", "b_2"} <= set(res.robots.columns)
    assert set(res.samples.area) == {0, 1, 2}
    assert set(res.timeseries.columns) >= {"n_0", "n_1", "n_2", "n_undecided"}


def test_termination_reasons():
    K = 2
    # consensus: every robot holds the correct area
    p = make_params(SCENARIOS["dmmd_easy"])
    r = rec_of(p, seed=3)
    assert r.reason == REASON_CODE["consensus"] and r.counts[0] == p.n_robots
    assert 0 <= r.all_decided_tick <= r.end_tick < p.max_ticks
    # opinion: nobody undecided, and the run ends the tick that first happens
    p = make_params(SCENARIOS["dmmd_easy"] | dict(termination="opinion"))
    r = rec_of(p, seed=3)
    assert r.reason == REASON_CODE["opinion"] and r.counts[K] == 0
    assert r.all_decided_tick == r.end_tick
    # none: runs to the cap
    p = make_params(SCENARIOS["dmmd_easy"] | dict(termination="none", max_ticks=7_000))
    r = rec_of(p, seed=3)
    assert r.reason == REASON_CODE["timeout"] and r.end_tick == 7_000
    # cap reached before any decision: timeout, all_decided_tick -1
    p = make_params(SCENARIOS["dmmd_easy"] | dict(max_ticks=300))
    r = rec_of(p, seed=3)
    assert r.reason == REASON_CODE["timeout"] and r.end_tick == 300
    assert r.all_decided_tick == -1 and r.counts[K] == p.n_robots
    # baseline: no belief, no t_diss
    p = make_params(SCENARIOS["baseline_easy"])
    r = rec_of(p, seed=3, robots=True)
    assert r.reason == REASON_CODE["consensus"] and r.n_t_diss == 0 and r.n_t_obs > 0
    assert np.isnan(r.robots["a"]).all() and np.isnan(r.robots["b"]).all()


def test_timeseries_rows():
    base = SCENARIOS["dmmd_easy"] | dict(termination="none", record_every=1000)
    # end_tick a multiple of record_every: a single row for it, holding the final state
    r = rec_of(make_params(base | dict(max_ticks=5_000)), seed=5)
    assert r.ts_tick.tolist() == [0, 1000, 2000, 3000, 4000, 5000]
    assert r.ts_counts[-1].tolist() == r.counts.tolist() and r.ts_events[-1] == r.events_observed
    assert r.ts_counts[0].tolist() == [0, 0, base["n_robots"]] and r.ts_events[0] == 0
    assert (np.diff(r.ts_events) >= 0).all() and (r.ts_counts.sum(axis=1) == base["n_robots"]).all()
    # otherwise an extra last row at end_tick
    r2 = rec_of(make_params(base | dict(max_ticks=5_500)), seed=5)
    assert r2.ts_tick.tolist() == [0, 1000, 2000, 3000, 4000, 5000, 5500]
    # a row holds the state at the START of its tick: the same as the final state of a
    # run capped at that tick (the random streams do not depend on max_ticks)
    for cap in (2000, 3000, 5000):
        rc = rec_of(make_params(base | dict(max_ticks=cap)), seed=5)
        i = r2.ts_tick.tolist().index(cap)
        assert rc.counts.tolist() == r2.ts_counts[i].tolist()
        assert rc.events_observed == r2.ts_events[i]
    # a terminated run: last row at end_tick
    r3 = rec_of(make_params(SCENARIOS["dmmd_easy"]), seed=3)
    assert r3.ts_tick[-1] == r3.end_tick and r3.ts_counts[-1].tolist() == r3.counts.tolist()
    assert len(set(r3.ts_tick.tolist())) == len(r3.ts_tick)
    assert (r3.ts_tick[:-1] % SCENARIOS["dmmd_easy"]["record_every"] == 0).all()


def test_reproducible_and_block_independent():
    p = make_params(SCENARIOS["sharing_easy"] | dict(message_loss=0.2, max_ticks=20_000))
    a = ref.run_batch(p, reps=5, seed=7, point=3, first_rep=0, samples=True, robots=True)
    b = ref.run_batch(p, reps=5, seed=7, point=3, first_rep=0, samples=True, robots=True)
    assert all(records_equal(x, y) for x, y in zip(a, b))
    for r in (0, 3):
        one = ref.run_batch(p, reps=1, seed=7, point=3, first_rep=r, samples=True, robots=True)
        assert records_equal(one[0], a[r])
    assert not records_equal(a[0], a[1])
    other = ref.run_batch(p, reps=1, seed=8, point=3, first_rep=0, samples=True, robots=True)
    assert not records_equal(other[0], a[0])


def test_one_robot_has_no_communication():
    """With one robot there are no ballots and nobody to share with: sharing, vote_adopt
    and message_loss change nothing (same random draws, identical records)."""
    p = make_params(SCENARIOS["one_robot"])
    r0 = rec_of(p, seed=6, samples=True, robots=True)
    assert r0.reason == REASON_CODE["consensus"]
    for kw in (dict(algorithm="dmmd_sharing"), dict(vote_adopt=True), dict(message_loss=0.5)):
        r1 = rec_of(make_params(SCENARIOS["one_robot"] | kw), seed=6, samples=True, robots=True)
        assert records_equal(r0, r1), kw


def test_communication_changes_behaviour():
    """With 6 robots the vote and sharing do act (records differ from no-ballot runs)."""
    for name in ("dmmd_easy", "sharing_easy"):
        p = make_params(SCENARIOS[name])
        q = make_params(SCENARIOS[name] | dict(message_loss=0.999))
        assert not records_equal(rec_of(p, seed=2), rec_of(q, seed=2))


def test_simulate_tables():
    res = gs.simulate(SCENARIOS["dmmd_easy"], reps=2, seed=1, engine="reference", samples=True,
                      robots=True)
    d = res.runs
    assert len(d) == 2 and res.meta["engine"] == "reference"
    assert (d.mean_t_diss > 0).all() and (d.mean_t_obs > 0).all()
    assert (d.events_observed == d.samples_0 + d.samples_1).all()
    assert len(res.samples) == d.events_observed.sum()
    assert len(res.robots) == 2 * SCENARIOS["dmmd_easy"]["n_robots"]


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_scenarios_run(name):
    res = gs.simulate(SCENARIOS[name], reps=1, seed=0, engine="reference")
    d = res.runs.iloc[0]
    assert d.end_tick <= SCENARIOS[name]["max_ticks"]


def test_twin_functions_are_short():
    """Issue 20: the twin is small functions over one RefState, one per transition; none
    is longer than 120 lines (checked on the source, so a new monolith fails here)."""
    import ast

    tree = ast.parse(Path(ref.__file__).read_text())
    long = [(node.name, node.end_lineno - node.lineno + 1) for node in ast.walk(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > 120]
    assert not long, f"functions of reference.py longer than 120 lines: {long}"
    # no closures over shared state: run_rep defines no function of its own
    run_rep = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "run_rep")
    assert not [n for n in ast.walk(run_rep) if isinstance(n, ast.FunctionDef) and n is not run_rep]
    assert not [n for n in ast.walk(tree) if isinstance(n, ast.Nonlocal)]
