"""Contract test: every algorithm registered in gammaswarm.algorithms.ALGORITHMS runs
through ``gammaswarm.simulate`` on both engines and gives the tables of docs/model.md
("What is recorded") with exactly the documented columns and sane values.

A new algorithm is picked up here automatically; it needs a reference-twin version too
(test_every_algorithm_has_a_twin)."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

import gammaswarm as gs
from gammaswarm import reference
from gammaswarm.algorithms import ALGORITHMS, get_algorithm
from gammaswarm.outputs import RUN_COLUMNS, run_column_names
from gammaswarm.params import PARAMETERS, make_params
from gammaswarm.result import REASONS

# time shrunk ~400x from the paper's (as tests/scenarios.py), short horizon
SMALL = dict(n_robots=3, travel_ticks=5, init_wait_max=20, time_scale=10.0, c_diss=100.0,
             t_diss_max=50, obs_factor=6.0, max_ticks=6_000, record_every=500,
             termination="opinion")
RATES = {2: [1 / 50, 1 / 25], 3: [1 / 25, 1 / 50, 1 / 20]}
REPS = 3


def small_params(algorithm: str, K: int):
    # the algorithm's own prior_b (dmmd_high_prior: 20 x the default), scaled like time
    prior_b = make_params(algorithm=algorithm).prior_b / 400
    return make_params(SMALL | dict(algorithm=algorithm, rates=RATES[K], prior_b=prior_b))


def expected_columns(K: int) -> dict[str, list[str]]:
    per_k = lambda *names: [f"{n}_{k}" for n in names for k in range(K)]  # noqa: E731
    params = list(PARAMETERS) + [f"rate_{k}" for k in range(K)] + ["n_areas", "n_options"]
    ids = ["run_id", "point", "rep"]
    return {
        "runs": ids + ["seed"] + params + run_column_names(K),  # outputs.RUN_COLUMNS
        "timeseries": ids + ["tick", "n_undecided"] + per_k("n") + ["events", "n_lost"],
        "samples": ids + ["robot", "area", "tick", "x", "from_arrival"],
        "robots": ids + ["robot", "opinion"] + [f"{n}_{k}" for n in ("a", "b", "events", "visits")
                                                for k in range(K)] + ["lost_tick"],
        "events": ids + ["seed", "tick", "area", "watchers"],
    }


def check_result(res, p, engine: str):
    K, N = p.n_areas, p.n_robots
    cols = expected_columns(K)
    for name, want in cols.items():
        t = getattr(res, name)
        assert t is not None, name
        assert sorted(t.columns) == sorted(want), (name, set(t.columns) ^ set(want))
    runs, ts, s, rob, ev = res.runs, res.timeseries, res.samples, res.robots, res.events
    assert res.meta["engine"] == engine and res.meta["wall_s"] >= 0
    # runs
    assert len(runs) == REPS and runs.rep.tolist() == list(range(REPS))
    assert all(re.fullmatch(r"p\d{5}r\d{6}", r) for r in runs.run_id)
    assert (runs.algorithm == p.algorithm).all() and (runs.n_areas == K).all()
    assert (runs.correct_area == p.correct_area).all() and (runs.seed == 1).all()
    for k in range(K):
        assert (runs[f"rate_{k}"] == p.rates[k]).all()
    assert runs.reason.isin(REASONS).all()
    assert (runs.end_tick >= 0).all() and (runs.end_tick <= p.max_ticks).all()
    assert ((runs.reason == "timeout") == (runs.end_tick == p.max_ticks)).all()
    alive = runs.reason != "extinct"   # fractions are of the survivors (NaN: none)
    assert ((runs.robots_lost == N) == ~alive).all() and (runs.robots_lost.between(0, N)).all()
    fr = runs.loc[alive, [f"frac_{k}" for k in range(K)] + ["frac_undecided"]]
    assert ((fr >= 0) & (fr <= 1)).all().all() and np.allclose(fr.sum(axis=1), 1)
    assert runs.loc[~alive, "accuracy"].isna().all()
    assert np.allclose(runs.accuracy, runs[f"frac_{p.correct_area}"], equal_nan=True)
    assert str(runs.first_loss_tick.dtype) == "Int64"
    assert ((runs.robots_lost > 0) == runs.first_loss_tick.notna()).all()
    assert (runs.events_observed == runs[[f"samples_{k}" for k in range(K)]].sum(axis=1)).all()
    # perfect sensing: robots perceive exactly the real events they are exposed to
    assert (runs.events_exposed == runs.events_observed).all()
    assert (runs.correct_area_initial == p.correct_area).all() and runs.last_change_tick.isna().all()
    assert (runs[[f"visits_{k}" for k in range(K)]] >= 0).all().all()
    assert ((runs[[f"visits_{k}" for k in range(K)]].sum(axis=1) > 0) | (runs.robots_lost > 0)).all()
    assert str(runs.all_decided_tick.dtype) == "Int64"
    dec = runs.all_decided_tick.dropna()
    assert (dec <= runs.end_tick[dec.index]).all()
    assert (runs.mean_t_obs >= 1).all()
    if get_algorithm(p.algorithm).controller == "baseline":
        assert runs.mean_t_diss.isna().all()
    else:
        td = runs.mean_t_diss[runs.mean_t_diss.notna() | (runs.robots_lost == 0)]  # all lost first: NaN
        assert (td >= 1).all() and (td <= p.t_diss_max).all()
    for c in ("point", "rep"):
        assert pd.api.types.is_integer_dtype(runs[c]), c
    for c in RUN_COLUMNS:  # each column of the declared dtype
        for name in ([f"{c.name}_{k}" for k in range(K)] if c.per_area or c.per_option else [c.name]):
            if c.dtype == "str":
                assert pd.api.types.is_string_dtype(runs[name]), name
            else:
                assert str(runs[name].dtype) == c.dtype, (name, runs[name].dtype)
    # timeseries
    for rep, g in ts.groupby("rep"):
        assert g.tick.iloc[0] == 0 and g.tick.iloc[-1] == runs.end_tick[rep]
        assert (g[[f"n_{k}" for k in range(K)] + ["n_undecided", "n_lost"]].sum(axis=1) == N).all()
        assert g.events.iloc[-1] == runs.events_observed[rep]
    # samples
    assert len(s) == runs.events_observed.sum()
    assert s.robot.between(0, N - 1).all() and s.area.between(0, K - 1).all()
    assert (s.x >= 0).all() and s.from_arrival.dtype == bool
    assert pd.api.types.is_integer_dtype(s.tick) and pd.api.types.is_float_dtype(s.x)
    # world events: every event of every area up to the end, with its watchers
    assert ev.area.between(0, K - 1).all() and (ev.watchers.between(0, N)).all()
    for rep, g in ev.groupby("rep"):
        assert g.tick.is_monotonic_increasing and g.tick.iloc[-1] <= runs.end_tick[rep]
        assert g.watchers.sum() == runs.events_exposed[rep]
    assert set(ev.rep) == set(runs.rep) and (ev.seed == 1).all()
    # robots
    assert len(rob) == REPS * N and rob.opinion.between(-1, K - 1).all()
    for k in range(K):
        if get_algorithm(p.algorithm).controller == "baseline":
            assert rob[f"a_{k}"].isna().all() and rob[f"b_{k}"].isna().all()
        else:
            assert (rob[f"a_{k}"] >= p.prior_a).all() and (rob[f"b_{k}"] >= p.prior_b).all()
        assert (rob[f"events_{k}"] >= 0).all() and (rob[f"visits_{k}"] >= 0).all()


@pytest.mark.parametrize("K", [2, 3])
@pytest.mark.parametrize("algorithm", sorted(ALGORITHMS))
@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("risk", [False, True], ids=["safe", "risk"])
def test_algorithm_contract(engine, algorithm, K, risk):
    p = small_params(algorithm, K)
    if risk:  # robots at risk: damage and breakdowns, most runs lose robots, some all
        p = p.replace(damage_prob=0.02, failure_rate=1e-4)
    res = gs.simulate(p, reps=REPS, seed=1, engine=engine, samples=True, robots=True, events=True)
    check_result(res, p, engine)


def test_every_algorithm_has_a_twin():
    # the twin reads the registry: an algorithm is a controller it implements, a sharing
    # flag and parameter defaults (so no registered variant can run differently there)
    assert {a.controller for a in ALGORITHMS.values()} <= set(reference.CONTROLLERS)


def test_engines_give_the_same_columns_and_dtypes():
    for algorithm in ALGORITHMS:
        p = small_params(algorithm, 2)
        a = gs.simulate(p, reps=2, seed=1, engine="fast", samples=True, robots=True, events=True)
        b = gs.simulate(p, reps=2, seed=1, engine="reference", samples=True, robots=True, events=True)
        for name in ("runs", "timeseries", "samples", "robots", "events"):
            ta, tb = getattr(a, name), getattr(b, name)
            assert list(ta.columns) == list(tb.columns), (algorithm, name)
            assert ta.dtypes.to_dict() == tb.dtypes.to_dict(), (algorithm, name)
