"""Robots at risk (issue 9): failures and the proposed decision rules, on both engines.

Analytic facts (docs/model.md, "Robots at risk"):

* with every new switch off, every table is bit for bit what it was (golden fingerprints,
  tests/golden.py), and switching on the failure machinery without a
  loss (rates so small that nothing breaks) changes nothing: the risk stream is separate;
* with ``failure_rate = f`` alone the number lost by tick t is Binomial(N, 1 - e^(-f t));
* with ``damage_prob = 1`` a robot never survives its first exposed event;
* a registered variant is nothing but its defaults: dmmd_sharing_weighted with
  share_rule = mean is dmmd_sharing, and so on, on both engines;
* the rule functions of the engine and of the twin compute the same numbers.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import gammaswarm as gs
from gammaswarm import reference as ref
from gammaswarm.params import ConfigError, make_params

sys.path.insert(0, str(Path(__file__).parent))
import golden  # noqa: E402
from scenarios import SCENARIOS  # noqa: E402

NEW_PARAMS = ("damage_prob", "failure_rate", "share_rule", "target_rule", "skip_margin")
NEW_RUN_COLUMNS = ("robots_lost", "first_loss_tick", "visits_skipped")


def _old_columns(df: pd.DataFrame) -> list[str]:
    return [c for c in df.columns if c not in NEW_PARAMS + NEW_RUN_COLUMNS + ("n_lost", "lost_tick")]


# --------------------------------------------------------------------------- defaults

GOLDEN = json.loads(golden.GOLDEN.read_text())


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_defaults_reproduce_golden_tables(name):
    overrides, engine, reps = golden.configs()[name]
    want = GOLDEN[name]
    got = golden.fingerprint(overrides, engine, reps, columns={t: v["columns"] for t, v in want.items()})
    assert {t: v["sha256"] for t, v in got.items()} == {t: v["sha256"] for t, v in want.items()}


@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("name", ["dmmd_easy", "sharing_easy", "baseline_easy", "message_loss"])
def test_risk_stream_leaves_the_robots_alone(engine, name):
    """Failures switched on but too rare to strike (damage draws are made, breakdown
    times are drawn): every table is the same as with them off."""
    off = gs.simulate(SCENARIOS[name], reps=3, seed=4, engine=engine, samples=True, robots=True)
    on = gs.simulate(SCENARIOS[name] | dict(damage_prob=1e-300, failure_rate=1e-300), reps=3, seed=4,
                     engine=engine, samples=True, robots=True)
    assert (on.runs.robots_lost == 0).all()
    for t in ("runs", "timeseries", "samples", "robots"):
        a, b = getattr(off, t), getattr(on, t)
        pd.testing.assert_frame_equal(a[_old_columns(a)], b[_old_columns(b)])


# --------------------------------------------------------------------------- failures

def _lost_by(ts: pd.DataFrame, tick: int) -> np.ndarray:
    """n_lost at the start of ``tick`` in every run: its row at that tick, or, for a run
    that died out before, its last row (nothing changes after extinction)."""
    rows = ts[ts.tick <= tick].groupby("run_id").tail(1)
    assert rows.run_id.nunique() == ts.run_id.nunique()
    return rows.n_lost.to_numpy()


@pytest.mark.parametrize("engine,reps", [("fast", 2000), ("reference", 150)])
def test_breakdowns_are_a_poisson_process(engine, reps):
    """failure_rate = f alone: n_lost at tick t ~ Binomial(N, 1 - e^(-f t)), independently
    over reps. The sum over reps is Binomial(reps N, p) (exact two-sided test), and the
    spread over reps is binomial (dispersion statistic ~ chi2(reps - 1)); each of the 8
    tests at 1e-3, so the file fails by chance with probability < 1%."""
    f, N = 1e-4, 20
    p = SCENARIOS["dmmd_easy"] | dict(n_robots=N, failure_rate=f, termination="none",
                                      max_ticks=20_000, record_every=5_000)
    res = gs.simulate(p, reps=reps, seed=11, engine=engine)
    for t in (5_000, 10_000, 15_000, 20_000):
        lost = _lost_by(res.timeseries, t)
        q = -math.expm1(-f * t)
        assert stats.binomtest(int(lost.sum()), reps * N, q).pvalue > 1e-3, (t, lost.mean(), N * q)
        disp = ((lost - N * q) ** 2).sum() / (N * q * (1 - q))
        assert stats.chi2.sf(disp, reps) > 1e-3 and stats.chi2.cdf(disp, reps) > 1e-3, (t, disp)
    assert (res.runs.robots_lost == _lost_by(res.timeseries, 20_000)).all()


def test_breakdown_times_are_shared_across_algorithms_and_points():
    """The risk stream depends on (seed, rep) alone: with failures only, every robot of
    rep r breaks down at the same tick whatever the algorithm or design point."""
    base = SCENARIOS["dmmd_easy"] | dict(failure_rate=2e-4, termination="none", max_ticks=30_000)
    a = gs.simulate(base, reps=4, seed=5, robots=True).robots
    b = gs.simulate(base | dict(algorithm="baseline", base_t_obs=5.0), reps=4, seed=5, point=3,
                    robots=True).robots
    c = gs.simulate(base, reps=4, seed=6, robots=True).robots
    assert a.lost_tick.notna().mean() > 0.5
    assert a.lost_tick.equals(b.lost_tick) and not a.lost_tick.equals(c.lost_tick)


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_damage_one_never_survives_the_first_exposed_event(engine):
    p = SCENARIOS["sharing_easy"] | dict(damage_prob=1.0, termination="none", max_ticks=5_000)
    res = gs.simulate(p, reps=20, seed=2, engine=engine, samples=True, robots=True)
    rob, smp = res.robots, res.samples
    events = rob[["events_0", "events_1"]].sum(axis=1)
    assert events.max() == 1 and (events == 1).mean() > 0.5
    assert (rob.lost_tick.notna() == (events == 1)).all()
    first = smp.groupby(["rep", "robot"]).tick.min()
    hit = rob[events == 1].set_index(["rep", "robot"]).lost_tick
    assert (hit.astype(int) == first.loc[hit.index]).all()
    assert (res.runs.robots_lost == (events == 1).groupby(rob.rep).sum().to_numpy()).all()


def _loss_runs(engine: str, name: str, **kw):
    p = SCENARIOS[name] | dict(damage_prob=0.01, failure_rate=2e-5) | kw
    return gs.simulate(p, reps=40, seed=9, engine=engine, robots=True)


@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("name", ["dmmd_easy", "sharing_easy", "baseline_easy", "vote_adopt"])
def test_losses_keep_the_tables_consistent(engine, name):
    res = _loss_runs(engine, name)
    runs, ts, rob = res.runs, res.timeseries, res.robots
    N, K = res.params.n_robots, res.params.n_areas
    counts = ts[[f"n_{k}" for k in range(K)] + ["n_undecided", "n_lost"]].sum(axis=1)
    assert (counts == N).all()
    assert (runs.robots_lost > 0).mean() > 0.3
    assert ((runs.reason == "extinct") == (runs.robots_lost == N)).all()
    assert runs.accuracy[runs.reason == "extinct"].isna().all()
    alive = runs.reason != "extinct"
    fr = runs.loc[alive, [f"frac_{k}" for k in range(K)] + ["frac_undecided"]].sum(axis=1)
    assert np.allclose(fr, 1.0)
    lost = rob[rob.lost_tick.notna()]
    assert (lost.groupby("rep").size().reindex(runs.rep, fill_value=0).to_numpy() == runs.robots_lost).all()
    first = lost.groupby("rep").lost_tick.min()
    assert (runs.set_index("rep").first_loss_tick.dropna().astype(int) == first.astype(int)).all()
    assert (lost.lost_tick.astype(int).to_numpy()
            <= runs.set_index("rep").end_tick.loc[lost.rep].to_numpy()).all()
    # consensus over the survivors
    for _, run in runs[runs.reason == "consensus"].iterrows():
        alive_ops = rob[(rob.rep == run.rep) & rob.lost_tick.isna()].opinion
        assert alive_ops.nunique() == 1 and alive_ops.iloc[0] >= 0


def test_a_loss_can_complete_a_consensus():
    """The termination test runs after losses: some runs end in the very tick a robot
    (the last dissenter) is destroyed, on both engines."""
    for engine in ("fast", "reference"):
        res = _loss_runs(engine, "dmmd_easy", damage_prob=0.003, failure_rate=1e-4)
        rob, runs = res.robots, res.runs
        ended = runs[runs.reason == "consensus"].set_index("rep").end_tick
        lost = rob[rob.lost_tick.notna()]
        by_loss = [rep for rep, t in ended.items() if (lost[lost.rep == rep].lost_tick == t).any()]
        assert by_loss, engine


def test_engine_bookkeeping_after_losses():
    """Inside the engine after runs with losses: the nest counts by opinion (the ballots a
    new arrival would hear), the visitor lists, the belief sums and the timer tree hold
    exactly the survivors; a destroyed robot's timer is past every tick."""
    from gammaswarm.engine import _run, kernel_params
    from gammaswarm.engine.failures import LOST, breakdown_schedule
    from gammaswarm.engine.heap import EMPTY
    from gammaswarm.seeding import rep_states, risk_states, sense_states, world_states

    for name in ("sharing_easy", "dmmd_easy"):
        p = make_params(SCENARIOS[name] | dict(damage_prob=0.01, failure_rate=5e-5,
                                               termination="none", max_ticks=8_000))
        kp = kernel_params(p, rec_samples=False)
        R = 16
        risk = (risk_states(1, 0, R), *breakdown_schedule(p, 1, 0, R))
        streams = (rep_states(1, 0, 0, R), world_states(1, 0, R, p.n_areas), sense_states(1, 0, 0, R))
        st, out, rk = _run(p, kp, streams, risk, 0, 0, threads=1)
        assert (rk.n[:, 0] < p.n_robots).mean() > 0.5
        for r in range(R):
            dead = rk.lost_tick[r] >= 0
            assert rk.n[r, 0] == (~dead).sum() and (st.phase[r][dead] == LOST).all()
            nesting = np.flatnonzero((st.phase[r] == 0) & ~dead)
            assert sorted(st.nest_list[r, :st.n_nest[r]]) == sorted(nesting)
            for k in range(p.n_areas):
                assert st.occ[r, k] == (st.bcast[r, nesting] == k).sum()
                meas = np.flatnonzero((st.phase[r] == 1) & (st.target[r] == k) & ~dead)
                assert sorted(st.meas_list[r, k, :st.n_meas[r, k]]) == sorted(meas)
            if kp.sharing:
                ins = np.flatnonzero(st.in_sums[r])
                assert not dead[ins].any() and st.n_sums[r] == len(ins)
                assert np.allclose(st.sum_a[r], st.a[r, ins].sum(axis=0), rtol=1e-9)
            tree = st.heap[r]                                   # heap.py's tournament tree
            P = tree.size // 2
            assert (tree[1:P] == np.minimum(tree[2:2 * P:2], tree[3:2 * P:2])).all()
            assert (tree[P + p.n_robots:] == EMPTY).all()
            keys = tree[P:P + p.n_robots]
            ticks = keys >> (kp.robot_bits + 2)                 # heap.py's key packing
            robots = keys & ((1 << kp.robot_bits) - 1)
            assert (robots == np.arange(p.n_robots)).all()      # robot i's key at leaf P + i
            assert sorted(robots) == list(range(p.n_robots))
            assert (ticks[dead[robots]] == kp.never_tick).all()
            assert (ticks[~dead[robots]] < kp.never_tick).all()
            assert st.cnt[r].sum() == rk.n[r, 0]


# --------------------------------------------------------------------------- registry

@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("variant,plain,switch_off", [
    ("dmmd_sharing_weighted", "dmmd_sharing", dict(share_rule="mean")),
    ("dmmd_info_gain", "dmmd", dict(target_rule="vote")),
    ("dmmd_skip", "dmmd", dict(skip_margin=0.0)),
])
def test_a_variant_is_its_registry_defaults(engine, variant, plain, switch_off):
    """Both engines take an algorithm's behaviour from the registry and Params, never from
    its name: a variant with its rule switched off is its plain algorithm, bit for bit."""
    sc = SCENARIOS["dmmd_easy"]
    a = gs.simulate(sc | dict(algorithm=variant) | switch_off, reps=3, seed=3, engine=engine, robots=True)
    b = gs.simulate(sc | dict(algorithm=plain), reps=3, seed=3, engine=engine, robots=True)
    cols = [c for c in a.runs.columns if c != "algorithm"]
    pd.testing.assert_frame_equal(a.runs[cols], b.runs[cols])
    pd.testing.assert_frame_equal(a.robots, b.robots)
    long = dict(termination="none", max_ticks=30_000)   # time for every rule to act
    on = gs.simulate(sc | dict(algorithm=variant) | long, reps=3, seed=3, engine=engine)
    off = gs.simulate(sc | dict(algorithm=plain) | long, reps=3, seed=3, engine=engine)
    assert not on.runs.events_observed.equals(off.runs.events_observed)


@pytest.mark.parametrize("overrides, message", [
    (dict(damage_prob=1.5), "damage_prob must be <= 1"),
    (dict(damage_prob=-0.1), "damage_prob must be >= 0"),
    (dict(failure_rate=-1e-6), "failure_rate must be >= 0"),
    (dict(failure_rate=float("inf")), "failure_rate must be finite"),
    (dict(share_rule="median", algorithm="dmmd_sharing"), "share_rule must be one of mean, confidence"),
    (dict(target_rule="greedy"), "target_rule must be one of vote, info_gain"),
    (dict(skip_margin=-0.5), "skip_margin must be >= 0"),
    (dict(share_rule="confidence"), "share_rule = confidence needs an algorithm that shares beliefs"),
    (dict(algorithm="dmmd_sharing_weighted", share_rule="confidence", target_rule="info_gain"), None),
    (dict(algorithm="baseline", target_rule="info_gain"), "target_rule = info_gain needs a DMMD"),
    (dict(algorithm="baseline", skip_margin=0.2), "skip_margin needs a DMMD algorithm"),
    (dict(algorithm="baseline", share_rule="confidence"), "share_rule = confidence needs"),
])
def test_bad_rule_values_are_refused(overrides, message):
    if message is None:
        make_params(overrides)
        return
    with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
        make_params(overrides)


def test_share_rule_on_dmmd_is_a_one_line_error_and_writes_nothing(tmp_path):
    from typer.testing import CliRunner
    from gammaswarm.cli import _register_subcommands, app

    _register_subcommands()
    out = tmp_path / "o"
    for args in (["--set", "share_rule=confidence"], ["--set", "damage_prob=2"],
                 ["--algorithm", "baseline", "--set", "skip_margin=0.1"],
                 ["--set", "target_rule=best"], ["--set", "failure_rate=-1"]):
        r = CliRunner().invoke(app, ["run", "--reps", "1", "--max-ticks", "1000", "--out", str(out), *args])
        assert r.exit_code == 2, r.output
        lines = [ln for ln in r.output.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), r.output
        assert "Traceback" not in r.output and not out.exists()


# --------------------------------------------------------------------------- the rules

def test_confidence_share_by_hand():
    # senders with evidence 8 and 2 (prior_a 2): weighted mean of a = (8*10 + 2*4) / 10
    a, b, ch = ref.confidence_share(5.0, 50.0, [(10.0, 100.0), (4.0, 80.0)], 2.0, 0.5)
    a_bar, b_bar = (8 * 10 + 2 * 4) / 10, (8 * 100 + 2 * 80) / 10
    assert ch and a == pytest.approx(0.5 * 5 + 0.5 * a_bar) and b == pytest.approx(0.5 * 50 + 0.5 * b_bar)
    # the receiver knows 4x more than the senders' mean (evidence 20 vs 5): moves a quarter as far
    a, b, _ = ref.confidence_share(22.0, 200.0, [(10.0, 100.0), (4.0, 80.0)], 2.0, 0.5)
    lam = 0.5 * 5 / 20
    assert a == pytest.approx((1 - lam) * 22 + lam * a_bar)
    # senders at the prior move nobody
    assert ref.confidence_share(9.0, 90.0, [(2.0, 10.0), (2.0, 30.0)], 2.0, 0.5) == (9.0, 90.0, False)


def test_engine_confidence_share_is_the_twins():
    from gammaswarm.engine.sharing import share_confidence

    rng = np.random.default_rng(0)
    for _ in range(200):
        N, K = 7, int(rng.integers(2, 4))
        a = 2.0 + rng.exponential(10.0, size=(N, K)) * (rng.random((N, K)) < 0.8)
        b = 10.0 + rng.exponential(300.0, size=(N, K))
        in_sums = (rng.random(N) < 0.7).astype(np.int8)
        in_sums[0] = 0
        nest = np.arange(1, N, dtype=np.int64)
        a2, b2 = a.copy(), b.copy()
        ch = share_confidence(a2[None], b2[None], nest[None], np.array([len(nest)]), in_sums[None], 0,
                              0, K, 2.0, 0.5, 0.0, np.array([[1, 2, 3, 4]], np.uint64),
                              np.zeros((1, 3, K)))
        senders = [j for j in nest if in_sums[j]]
        want_ch = False
        for k in range(K):
            ea, eb, c = ref.confidence_share(a[0, k], b[0, k], [(a[j, k], b[j, k]) for j in senders],
                                             2.0, 0.5) if senders else (a[0, k], b[0, k], False)
            want_ch |= c
            assert a2[0, k] == pytest.approx(ea, rel=1e-12) and b2[0, k] == pytest.approx(eb, rel=1e-12)
        assert ch == want_ch
        assert (a2[1:] == a[1:]).all()


def test_wrong_probability_by_hand():
    # two areas, means 200 and 100 ticks, 10 samples each: z = ln 2 / sqrt(0.2)
    p = ref.wrong_probability([10.0, 10.0], [2000.0, 1000.0])
    assert p == pytest.approx(stats.norm.sf(math.log(2) / math.sqrt(0.2)))
    # three areas: the union bound over the two others
    p3 = ref.wrong_probability([10.0, 10.0, 20.0], [2000.0, 1000.0, 2000.0])
    assert p3 == pytest.approx(stats.norm.sf(math.log(2) / math.sqrt(0.2))
                               + stats.norm.sf(math.log(2) / math.sqrt(0.1 + 0.05)))


def test_info_gain_visits_where_evidence_is_thin():
    # the same point estimates, area 1 known from 3 samples, area 0 from 30: go to 1
    choose = lambda opts: opts[0]  # noqa: E731
    a, b = [30.0, 3.0], [30 * 150.0, 3 * 100.0]
    hi = [b[k] / stats.gamma.ppf(0.025, a[k]) for k in range(2)]
    assert ref.info_gain_target(a, b, hi, 2.0, choose) == 1
    assert ref.info_gain_target(a[::-1], b[::-1], hi[::-1], 2.0, choose) == 0


def test_engine_info_gain_is_the_twins():
    from gammaswarm.engine import info_gain as ig

    rng = np.random.default_rng(1)
    picks = []
    for _ in range(300):
        K = int(rng.integers(2, 5))
        a = 2.0 + rng.exponential(15.0, size=K)
        b = a * rng.uniform(50.0, 200.0, size=K)
        hi = b / stats.gamma.ppf(0.025, a)
        k_e = ig.choose(a[None, None], b[None, None], hi[None, None], np.array([[-1]]),
                        np.zeros(K, np.int64), 0, 0, K, 2.0, 10**12, np.zeros((1, 3, K)),
                        np.array([[5, 6, 7, 8]], np.uint64))
        k_r = ref.info_gain_target(list(a), list(b), list(hi), 2.0, lambda opts: opts[0])
        assert k_e == k_r
        picks.append(k_e)
    assert len(set(picks)) > 1


def test_skip_rule_by_hand():
    lo, hi = [300.0, 80.0], [500.0, 200.0]   # gap 100, wider interval 200
    assert ref.skips_visit(0, lo, hi, 0.49) and not ref.skips_visit(0, lo, hi, 0.5)
    assert not ref.skips_visit(1, lo, hi, 0.1) and not ref.skips_visit(-1, lo, hi, 0.1)
    # three areas: the nearest competitor (highest hi) counts
    assert not ref.skips_visit(0, lo + [250.0], hi + [290.0], 0.49)


def test_skipping_robots_stop_visiting():
    """dmmd_skip: visits are skipped, and fewer visits are made than by dmmd over the same
    horizon (termination none)."""
    sc = SCENARIOS["dmmd_easy"] | dict(termination="none", max_ticks=40_000)
    skip = gs.simulate(sc | dict(algorithm="dmmd_skip"), reps=20, seed=1).runs
    plain = gs.simulate(sc, reps=20, seed=1).runs
    assert (skip.visits_skipped > 0).all() and (plain.visits_skipped == 0).all()
    v = lambda r: r.visits_0 + r.visits_1  # noqa: E731
    assert v(skip).mean() < 0.8 * v(plain).mean()


@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("termination", ["consensus", "opinion", "none"])
def test_a_run_without_survivors_ends_extinct(engine, termination):
    """failure_rate 0.01 per tick: every robot is gone within a few hundred ticks; the run
    ends in the tick of the last loss with reason extinct, whatever termination says."""
    p = SCENARIOS["dmmd_easy"] | dict(failure_rate=0.01, termination=termination)
    res = gs.simulate(p, reps=5, seed=1, engine=engine, robots=True)
    runs, rob = res.runs, res.robots
    assert (runs.reason == "extinct").all() and (runs.robots_lost == p["n_robots"]).all()
    assert runs.accuracy.isna().all() and runs.frac_undecided.isna().all()
    last = rob.groupby("rep").lost_tick.max().astype(int)
    assert (runs.set_index("rep").end_tick == last).all()
    final = res.timeseries.groupby("rep").tail(1)
    assert (final.n_lost == p["n_robots"]).all() and (final.tick.to_numpy() == runs.end_tick.to_numpy()).all()
