"""The exploration phase (``explore_visits``, algorithm ``dmmd_explore``) and imperfect
feedback (``feedback_prob``, ``feedback_delay``): refusals, and the facts that hold
exactly (docs/model.md, "Exploration and feedback"). The twin and the engine are held
to each other on the scenarios ``explore*`` and ``feedback*`` of tests/scenarios.py."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

import gammaswarm as gs
from gammaswarm import reference as ref
from gammaswarm.algorithms import ALGORITHMS
from gammaswarm.params import ConfigError, make_params
from gammaswarm.seeding import rep_generator

SMALL = dict(n_robots=6, travel_ticks=5, init_wait_max=20, prior_b=10.0, time_scale=10.0,
             c_diss=100.0, t_diss_max=50, obs_factor=6.0, record_every=1000, ci_window=30,
             warmup_samples=8)
EASY = [1 / 50, 1 / 25]
THREE = [1 / 20, 1 / 50, 1 / 25]


# --------------------------------------------------------------------------- refusals

@pytest.mark.parametrize("overrides, message", [
    (dict(explore_visits=-1), "explore_visits must be >= 0"),
    (dict(explore_visits=1.5), "explore_visits must be an integer"),
    (dict(algorithm="baseline", explore_visits=2), "explore_visits needs a DMMD algorithm"),
])
def test_bad_values_are_refused(overrides, message):
    with pytest.raises(ConfigError, match=message):
        make_params(overrides)


def test_refusals_are_one_line_and_write_nothing(tmp_path):
    from gammaswarm.cli import _register_subcommands, app

    _register_subcommands()
    out = tmp_path / "o"
    for args in (["--algorithm", "baseline", "--set", "explore_visits=1"],
                 ["--set", "explore_visits=-2"]):
        r = CliRunner().invoke(app, ["run", "--reps", "1", "--max-ticks", "1000", "--out", str(out), *args])
        assert r.exit_code == 2, r.output
        lines = [ln for ln in r.output.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), r.output
        assert "Traceback" not in r.output and not out.exists()


def test_dmmd_explore_is_dmmd_with_the_recommended_phase():
    alg = ALGORITHMS["dmmd_explore"]
    assert alg.controller == "dmmd" and not alg.sharing
    assert alg.defaults.keys() == {"explore_visits"} and alg.defaults["explore_visits"] > 0
    p = make_params(algorithm="dmmd_explore")
    assert p.explore_visits == alg.defaults["explore_visits"]
    # the same run as dmmd with that explore_visits
    a = gs.simulate(SMALL | dict(algorithm="dmmd_explore", rates=EASY, max_ticks=20_000), reps=2, seed=4)
    b = gs.simulate(SMALL | dict(algorithm="dmmd", rates=EASY, max_ticks=20_000,
                                 explore_visits=p.explore_visits), reps=2, seed=4)
    cols = [c for c in a.runs.columns if c != "algorithm"]
    assert a.runs[cols].equals(b.runs[cols])


# --------------------------------------------------------------------------- round-robin

def test_twin_phase_is_round_robin_from_a_uniform_start():
    """Every robot's first explore_visits x K visits go to (s_i + j) mod K, exactly."""
    E, K = 3, 3
    p = make_params(SMALL | dict(rates=THREE, explore_visits=E, termination="none",
                                 max_ticks=30_000, vote_adopt=True, skip_margin=0.1))
    starts = []
    for rep in range(40):
        log: list = []
        ref.run_rep(p, rep_generator(9, 0, rep), visit_log=log)
        for i in range(p.n_robots):
            areas = [v[1] for v in log if v[0] == i]
            assert len(areas) >= E * K      # the phase ends within the run
            s = areas[0]
            assert areas[:E * K] == [(s + j) % K for j in range(E * K)]
            starts.append(s)
    counts = np.bincount(starts, minlength=K)   # 240 robots: uniform starts
    from scipy import stats
    assert stats.chisquare(counts).pvalue > 1e-3, counts


def test_engine_phase_is_round_robin():
    """With a phase longer than the run, each robot's visits per area differ by at most
    one, and its extra visits are on consecutive areas (mod K); the starts are uniform
    (equal rates: how many visits a robot completes then says nothing of its start)."""
    K = 3
    res = gs.simulate(SMALL | dict(rates=[1 / 30] * 3, explore_visits=10**6, termination="none",
                                   max_ticks=40_000, vote_adopt=True, skip_margin=0.1,
                                   target_rule="info_gain"), reps=50, seed=5, robots=True)
    v = res.robots[[f"visits_{k}" for k in range(K)]].to_numpy()
    assert (v.max(axis=1) - v.min(axis=1) <= 1).all()
    starts = []
    for row in v:
        extra = np.flatnonzero(row > row.min())
        if len(extra) == 1:
            starts.append(int(extra[0]))
        elif len(extra) == 2:       # two consecutive areas mod K: s_i and s_i + 1
            a, b = extra
            assert (b - a) % K in (1, K - 1)
            starts.append(int(a) if (b - a) % K == 1 else int(b))
    from scipy import stats
    assert len(starts) > 150
    assert stats.chisquare(np.bincount(starts, minlength=K)).pvalue > 1e-3
    # no skip and no vote adoption while exploring: the skip count stays 0
    assert (res.runs.visits_skipped == 0).all()


def test_explore_changes_the_runs_and_zero_is_dmmd():
    base = SMALL | dict(rates=EASY, max_ticks=30_000)
    a = gs.simulate(base, reps=4, seed=2).runs
    b = gs.simulate(base | dict(explore_visits=0), reps=4, seed=2).runs
    c = gs.simulate(base | dict(explore_visits=4), reps=4, seed=2).runs
    assert a.end_tick.equals(b.end_tick)
    assert not a.end_tick.equals(c.end_tick)


# --------------------------------------------------------------------------- feedback

@pytest.mark.parametrize("overrides, message", [
    (dict(feedback_prob=0.0), "feedback_prob must be > 0"),
    (dict(feedback_prob=1.5), "feedback_prob must be <= 1"),
    (dict(feedback_prob="often"), "feedback_prob must be a number"),
    (dict(feedback_delay=-1), "feedback_delay must be >= 0"),
    (dict(feedback_delay=2.5), "feedback_delay must be an integer"),
    (dict(feedback_delay=2**41), "feedback_delay must be <= "),
])
def test_bad_feedback_values_are_refused(overrides, message):
    with pytest.raises(ConfigError, match=message):
        make_params(overrides)


def test_feedback_refusals_are_one_line_and_write_nothing(tmp_path):
    from gammaswarm.cli import _register_subcommands, app

    _register_subcommands()
    out = tmp_path / "o"
    for args in (["--set", "feedback_prob=0"], ["--set", "feedback_delay=-5"]):
        r = CliRunner().invoke(app, ["run", "--reps", "1", "--max-ticks", "1000", "--out", str(out), *args])
        assert r.exit_code == 2, r.output
        lines = [ln for ln in r.output.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), r.output
        assert "Traceback" not in r.output and not out.exists()


def test_pending_measurements_that_cannot_fit_are_refused(monkeypatch):
    """The pending rings at their bound must fit one repetition (memory.py), else one line."""
    from gammaswarm.memory import batch_reps

    monkeypatch.setenv("GAMMASWARM_WORK_LIMIT", "1e20")   # (budget.py: a run this long)
    p = make_params(max_ticks=2**40, record_every=2**39, travel_ticks=1, feedback_delay=10**11,
                    rates=[1e-6, 2e-6])
    with pytest.raises(ConfigError, match="feedback_delay=100000000000 can keep up to "
                                          "25000000002 measurements pending per robot"):
        batch_reps(p, 1)
    assert batch_reps(make_params(feedback_delay=10**6), 64) == 64   # the paper's size: fits


def test_feedback_stream_is_numpys_seed_sequence():
    from gammaswarm.seeding import feedback_seed_sequence, feedback_states

    want = np.array([feedback_seed_sequence(11, r).generate_state(4, np.uint64) for r in range(5, 9)])
    assert (feedback_states(11, 5, 4) == want).all()


@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("algorithm", ["dmmd", "baseline"])
def test_lost_measurements_are_binomial(engine, algorithm):
    """Each completed visit's measurement is lost with probability 1 - p, independently of
    everything before the visit: over all runs, lost - (1-p) visits is a martingale sum,
    |z| < 4 (p = 0.7, ~10^4 visits)."""
    q = 0.3
    reps = 40 if engine == "fast" else 8
    base = dict(base_t_obs=5.0) if algorithm == "baseline" else {}
    d = gs.simulate(SMALL | base | dict(algorithm=algorithm, rates=EASY, feedback_prob=1 - q,
                                        termination="none", max_ticks=20_000),
                    reps=reps, seed=8, engine=engine).runs
    visits = int((d.visits_0 + d.visits_1).sum())
    lost = int(d.feedback_lost.sum())
    assert visits > 2000
    z = (lost - q * visits) / np.sqrt(q * (1 - q) * visits)
    assert abs(z) < 4, (lost, visits, z)
    assert (d.feedback_pending == 0).all()


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_lost_measurements_change_nothing(engine):
    """Every measurement lost: beliefs stay at the prior and the baseline's timer at its
    start, nobody decides, yet every visit and every event is counted."""
    p = 1e-12   # (0, 1]: in practice, every measurement is lost
    d = gs.simulate(SMALL | dict(rates=EASY, feedback_prob=p, termination="none", max_ticks=8000,
                                 vote_adopt=True), reps=3, seed=1, engine=engine, robots=True)
    runs = d.runs
    assert (runs.feedback_lost == runs.visits_0 + runs.visits_1).all()
    assert (runs.frac_undecided == 1).all() and (runs.events_observed > 0).all()
    assert (d.robots[["a_0", "a_1"]] == SMALL.get("prior_a", 2.0)).all().all()
    assert (d.robots[["b_0", "b_1"]] == SMALL["prior_b"]).all().all()
    b = gs.simulate(SMALL | dict(algorithm="baseline", base_t_obs=5.0, rates=EASY, feedback_prob=p,
                                 termination="none", max_ticks=8000), reps=3, seed=1, engine=engine).runs
    assert (b.mean_t_obs == 5.0).all() and (b.frac_undecided == 1).all()
    assert (b.feedback_lost == b.visits_0 + b.visits_1).all()


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_measurements_due_after_the_run_are_never_applied(engine):
    for alg, extra in (("dmmd", {}), ("baseline", dict(base_t_obs=5.0))):
        d = gs.simulate(SMALL | extra | dict(algorithm=alg, rates=EASY, feedback_delay=10**6,
                                             termination="none", max_ticks=6000),
                        reps=3, seed=2, engine=engine, robots=True)
        runs = d.runs
        assert (runs.feedback_pending == runs.visits_0 + runs.visits_1).all()
        assert (runs.feedback_lost == 0).all() and (runs.frac_undecided == 1).all()
        if alg == "dmmd":
            assert (d.robots[["b_0", "b_1"]] == SMALL["prior_b"]).all().all()
        else:
            assert (runs.mean_t_obs == 5.0).all()


def test_feedback_leaves_the_world_alone():
    """The hazard history (events table) is the same with any feedback, one seed."""
    base = SMALL | dict(rates=EASY, termination="none", max_ticks=5000)
    a = gs.simulate(base, reps=3, seed=6, events=True).events
    b = gs.simulate(base | dict(feedback_prob=0.5, feedback_delay=300), reps=3, seed=6, events=True).events
    cols = ["rep", "tick", "area"]   # (watchers: who measures there changes, of course)
    assert len(a) > 500 and a[cols].equals(b[cols])


def test_rings_that_overflow_are_run_again(monkeypatch):
    """The pending rings start small and a repetition that overflows them is run again
    with more room: the tables do not depend on the first room."""
    import gammaswarm.engine as engine

    base = SMALL | dict(rates=EASY, feedback_delay=3000, feedback_prob=0.9, max_ticks=30_000)
    want = gs.simulate(base, reps=4, seed=3, robots=True)
    monkeypatch.setattr(engine, "feedback_room", lambda p: (1, 1))
    got = gs.simulate(base, reps=4, seed=3, robots=True)
    assert (got.runs.feedback_pending > 0).any() or (got.runs.end_tick > 3000).all()
    assert got.runs.equals(want.runs) and got.robots.equals(want.robots)
