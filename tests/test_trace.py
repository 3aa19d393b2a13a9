"""The trace record (issue 25): every robot state change and every world event of a run.

Known facts it is held to (docs/model.md, "What is recorded"):

* each robot's phases follow the cycle nesting -> leaving -> measuring -> returning ->
  nesting from its first row (every robot starts nesting), with the area it leaves for
  kept until it is back, travel legs of exactly travel_ticks;
* the state-change rows plus the events robots perceived are the engine's state-change
  count (meta["state_changes"]: timer transitions and observations);
* the event rows are the events record, row for row;
* the last opinion of each robot is its final opinion in the robots table; the opinion
  counts at the end are the runs table's fractions;
* recording the trace changes no other table (the switch is a record, not a rule);
* losses are rows of their own at the robots table's lost_tick;
* a run whose trace could exceed the limit is refused in one line, exit 2.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import gammaswarm as gs
from gammaswarm.cli import _register_subcommands, app
from gammaswarm.engine.layout import trace_changes_bound, trace_rows_bound
from gammaswarm.params import ConfigError

_register_subcommands()
runner = CliRunner()

FAST = dict(rates=[0.02, 0.01], prior_b=40, travel_ticks=5, time_scale=10, t_diss_max=30,
            n_robots=8, record_every=1000, max_ticks=30_000, termination="none")
NEXT = {"nesting": "leaving", "leaving": "measuring", "measuring": "returning", "returning": "nesting"}
CASES = {
    "dmmd": dict(algorithm="dmmd"),
    "dmmd_sharing": dict(algorithm="dmmd_sharing"),
    "baseline": dict(algorithm="baseline"),
    "three_areas": dict(algorithm="dmmd", rates=[0.04, 0.005, 0.02], ci_window=0),
}


def _sim(case: str, **kw):
    return gs.simulate(gs.make_params(FAST | CASES[case]), reps=3, seed=7, events=True, robots=True,
                       trace=True, **kw)


@pytest.fixture(scope="module", params=sorted(CASES))
def traced(request):
    return request.param, _sim(request.param)


def test_phases_follow_the_cycle(traced):
    case, res = traced
    tr = res.trace
    travel = FAST["travel_ticks"]
    states = tr[tr.robot >= 0]
    assert set(states.phase) <= set(NEXT)
    for (run, robot), g in states.groupby(["run_id", "robot"], sort=False):
        ph = g.phase.to_numpy()
        assert ph[0] == "leaving", (run, robot)  # every robot starts nesting
        assert all(NEXT[a] == b for a, b in zip(ph[:-1], ph[1:])), (run, robot)
        ticks = g.tick.to_numpy()
        assert (np.diff(ticks) >= 1).all()  # every stay, leg and visit lasts a tick at least
        area = g.area.to_numpy()
        for j in range(len(ph) - 1):
            if ph[j] in ("leaving", "returning"):
                assert ticks[j + 1] - ticks[j] == travel, (run, robot, j)
            if ph[j] in ("leaving", "measuring"):
                assert area[j + 1] == area[j]  # measuring the area it left for, returning from it
        assert (area[ph == "nesting"] == -1).all() and (area[ph != "nesting"] >= 0).all()


def test_rows_count_the_state_changes(traced):
    _, res = traced
    n_states = int((res.trace.robot >= 0).sum())
    assert n_states + int(res.runs.events_observed.sum()) == res.meta["state_changes"]


def test_event_rows_are_the_events_record(traced):
    _, res = traced
    ev = res.trace[res.trace.phase == "event"]
    assert (ev.robot == -1).all() and (ev.opinion == -1).all()
    got = ev[["run_id", "tick", "area"]].reset_index(drop=True)
    want = res.events[["run_id", "tick", "area"]].reset_index(drop=True)
    pd.testing.assert_frame_equal(got, want)
    assert len(ev) > 50  # the fact is tested on many events


def test_trace_is_in_tick_order_with_the_loops_order_within_a_tick(traced):
    _, res = traced
    for _, g in res.trace.groupby("run_id"):
        t = g.tick.to_numpy()
        assert (np.diff(t) >= 0).all()
        # timers come before real events within a tick (docs/model.md, "Order within a tick")
        kind = np.where(g.phase.to_numpy() == "event", 1, 0)
        same = np.diff(t) == 0
        assert not (same & (np.diff(kind) < 0)).any()


def test_last_opinions_are_the_final_state(traced):
    _, res = traced
    K = res.params.n_areas
    states = res.trace[res.trace.robot >= 0]
    last = states.groupby(["run_id", "robot"]).opinion.last()
    robots = res.robots.set_index(["run_id", "robot"]).opinion
    # a robot with no row never left the nest: undecided
    last = last.reindex(robots.index, fill_value=-1)
    pd.testing.assert_series_equal(last, robots, check_names=False)
    for run, ops in last.groupby(level=0):
        row = res.runs.set_index("run_id").loc[run]
        for k in range(K):
            assert (ops == k).mean() == pytest.approx(row[f"frac_{k}"])
    assert (last >= 0).any()  # some robot decided: the opinion column is exercised


def test_trace_changes_no_other_table():
    p = gs.make_params(FAST | CASES["dmmd"])
    on = gs.simulate(p, reps=3, seed=7, trace=True, samples=True)
    off = gs.simulate(p, reps=3, seed=7, samples=True)
    for name in ("runs", "timeseries", "samples"):
        pd.testing.assert_frame_equal(getattr(on, name), getattr(off, name))
    assert off.trace is None and off.events is None and on.events is None


def test_overflowing_the_first_guess_reruns_with_room(monkeypatch):
    from gammaswarm import engine

    p = gs.make_params(FAST | CASES["dmmd"])
    want = gs.simulate(p, reps=2, seed=7, trace=True).trace
    monkeypatch.setattr(engine, "trace_capacity_guess", lambda p: 16)
    got = gs.simulate(p, reps=2, seed=7, trace=True).trace
    pd.testing.assert_frame_equal(got, want)


def test_losses_are_rows_at_the_lost_tick():
    p = gs.make_params(FAST | dict(algorithm="dmmd", failure_rate=2e-5, damage_prob=0.05))
    res = gs.simulate(p, reps=3, seed=7, robots=True, trace=True)
    lost = res.trace[res.trace.phase == "lost"].set_index(["run_id", "robot"]).tick.sort_index()
    want = res.robots.dropna(subset=["lost_tick"]).set_index(["run_id", "robot"]).lost_tick
    assert len(want) >= 3
    pd.testing.assert_series_equal(lost, want.astype("int64").sort_index(), check_names=False)
    # a lost robot has no row after its loss
    for (run, robot), t in lost.items():
        rows = res.trace[(res.trace.run_id == run) & (res.trace.robot == robot)]
        assert rows.tick.max() == t and rows.phase.iloc[-1] == "lost"


def test_bound_holds_and_is_refused_past_the_limit(monkeypatch):
    p = gs.make_params(FAST | CASES["baseline"] | dict(init_wait_max=1))
    res = gs.simulate(p, reps=2, seed=1, trace=True)
    per_run = res.trace.groupby("run_id").size()
    assert (per_run <= trace_rows_bound(p)).all()
    assert int((res.trace.robot >= 0).sum()) <= 2 * trace_changes_bound(p)
    big = p.replace(n_robots=1000, max_ticks=2_000_000)  # inside the work budget (budget.py)
    with pytest.raises(ConfigError, match="more than the trace limit of 10,000,000 rows"):
        gs.simulate(big, trace=True)
    monkeypatch.setenv("GAMMASWARM_TRACE_LIMIT", "100")
    with pytest.raises(ConfigError, match="trace limit of 100 rows .GAMMASWARM_TRACE_LIMIT"):
        gs.simulate(p, trace=True)
    monkeypatch.setenv("GAMMASWARM_TRACE_LIMIT", "lots")
    with pytest.raises(ConfigError, match="GAMMASWARM_TRACE_LIMIT must be a whole number"):
        gs.simulate(p, trace=True)


def test_reference_engine_refuses_the_trace():
    with pytest.raises(ConfigError, match="fast engine only"):
        gs.simulate(gs.make_params(FAST), trace=True, engine="reference")


def test_cli_run_writes_the_trace_and_refuses_a_huge_one(tmp_path):
    out = tmp_path / "out"
    args = [f"--set={k}={v}" for k, v in FAST.items() if k not in ("rates", "max_ticks", "termination")]
    r = runner.invoke(app, ["run", "--reps", "2", "--seed", "7", "--max-ticks", "30000", "--termination", "none",
                            "--set", "rates=[0.02,0.01]", *args, "--trace", "--out", str(out), "--quiet"])
    assert r.exit_code == 0, r.output
    tr = pd.read_parquet(out / "trace")
    want = gs.simulate(gs.make_params(FAST | CASES["dmmd"]), reps=2, seed=7, trace=True).trace
    pd.testing.assert_frame_equal(tr.reset_index(drop=True), want, check_dtype=False)
    r = runner.invoke(app, ["run", "--trace", "--set", "n_robots=1000", "--max-ticks", "100000000",
                            "--out", str(tmp_path / "big")])
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and "trace limit of 10,000,000 rows" in lines[0], r.output
    assert not (tmp_path / "big").exists()


def test_sweep_records_the_trace(tmp_path):
    spec = tmp_path / "s.toml"
    base = "\n".join(f"{k} = {v!r}" if isinstance(v, str) else f"{k} = {v}".replace("'", '"')
                     for k, v in (FAST | {"algorithm": "dmmd"}).items() if k != "max_ticks")
    spec.write_text(f'reps = 2\nseed = 7\nmax_ticks = 30000\nrecord = ["trace"]\n[base]\n{base}\n'
                    f'[grid]\nn_robots = [6, 8]\n')
    r = runner.invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "sw"), "--workers", "1", "--quiet"])
    assert r.exit_code == 0, r.output
    tr = pd.read_parquet(tmp_path / "sw" / "trace")
    assert set(tr.run_id) == set(pd.read_parquet(tmp_path / "sw" / "runs").run_id)
    assert tr.groupby("run_id").robot.max().max() == 7
