"""gammaswarm.analysis helpers for hazard worlds: paired differences and re-decision
times, on synthetic tables with known answers and on simulated runs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import gammaswarm as gs
from gammaswarm import analysis as ga
from gammaswarm.analysis import DatasetError


def _runs(n=200, seed=0):
    """Two design points sharing a world effect w (sd 10) per rep, true difference 1.5,
    own noise sd 1: the paired interval is ~10x narrower than the unpaired one."""
    rng = np.random.default_rng(seed)
    w = rng.normal(0, 10, n)
    rows = []
    for alg, shift in (("x", 1.5), ("y", 0.0)):
        for r in range(n):
            rows.append({"algorithm": alg, "seed": 1, "rep": r, "m": w[r] + shift + rng.normal(0, 1)})
    return pd.DataFrame(rows)


def test_paired_difference_known_answer():
    out = ga.paired_difference(_runs(), "m", {"algorithm": "x"}, {"algorithm": "y"})
    assert out["n"] == 200
    d = _runs().pivot(index="rep", columns="algorithm", values="m")
    diff = (d.x - d.y).to_numpy()
    assert out["diff"] == pytest.approx(diff.mean())
    half = stats.t.ppf(0.975, 199) * diff.std(ddof=1) / np.sqrt(200)
    assert out["ci_hi"] - out["diff"] == pytest.approx(half)
    assert out["ci_lo"] < 1.5 < out["ci_hi"]
    assert 0.05 < out["width_ratio"] < 0.2          # sqrt(2) / sqrt(200 + 2) ~ 0.1
    assert out["unpaired_lo"] < out["ci_lo"] and out["unpaired_hi"] > out["ci_hi"]


def test_paired_difference_pairs_by_rep_not_by_row_order():
    runs = _runs(50)
    shuffled = runs.sample(frac=1.0, random_state=3)
    a = ga.paired_difference(runs, "m", {"algorithm": "x"}, {"algorithm": "y"})
    b = ga.paired_difference(shuffled, "m", {"algorithm": "x"}, {"algorithm": "y"})
    assert a == pytest.approx(b)


def test_paired_difference_refuses_ambiguous_or_empty_selections():
    runs = _runs(10)
    with pytest.raises(DatasetError, match="no runs match"):
        ga.paired_difference(runs, "m", {"algorithm": "z"}, {"algorithm": "y"})
    with pytest.raises(DatasetError, match="more than one design point"):
        ga.paired_difference(pd.concat([runs, runs]), "m", {"algorithm": "x"}, {"algorithm": "y"})


def test_same_world_makes_pairs_of_simulated_runs():
    """Two algorithms with one seed face the same world: events_exposed of a fixed-horizon
    baseline run with N robots correlates with its twin run at another N (the same hazard
    history drives both)."""
    base = dict(algorithm="baseline", termination="none", max_ticks=200_000, rates=[1 / 2000, 1 / 4000],
                base_t_obs=2000.0, init_wait_max=50)
    a = gs.simulate(base | {"n_robots": 20}, reps=60, seed=3, point=0).runs
    b = gs.simulate(base | {"n_robots": 21}, reps=60, seed=3, point=1).runs
    runs = pd.concat([a, b])
    out = ga.paired_difference(runs, "events_exposed", {"n_robots": 20}, {"n_robots": 21})
    assert out["width_ratio"] < 0.8


def test_time_to_redecide_on_a_hand_made_timeseries():
    runs = pd.DataFrame({"run_id": ["a", "b", "c"], "correct_area": [1, 1, 1], "n_robots": [10] * 3,
                         "end_tick": [50] * 3, "record_every": [10] * 3,
                         "last_change_tick": pd.array([20, 20, 20], dtype="Int64")})
    ticks = [0, 10, 20, 30, 40, 50]
    n1 = {"a": [0, 0, 0, 9, 10, 10],     # holds from 30 on
          "b": [0, 0, 0, 9, 5, 10],      # dips at 40: sustained from 50, first from 30
          "c": [10, 10, 0, 0, 0, 0]}     # was right before the change only: never after
    ts = pd.DataFrame([{"run_id": r, "tick": t, "n_0": 10 - n, "n_1": n}
                       for r in n1 for t, n in zip(ticks, n1[r])])
    out = ga.time_to_redecide(runs, ts, threshold=0.9).set_index("run_id")
    assert out.time_to_redecide["a"] == 10 and out.time_to_redecide["b"] == 30
    assert pd.isna(out.time_to_redecide["c"]) and not out.redecided["c"]
    first = ga.time_to_redecide(runs, ts, threshold=0.9, sustained=False).set_index("run_id")
    assert first.time_to_redecide["b"] == 10


def test_time_to_redecide_on_a_swapped_world():
    p = dict(algorithm="baseline", n_robots=10, rates=[1 / 50, 1 / 25], base_t_obs=5.0, travel_ticks=5,
             init_wait_max=20, termination="none", max_ticks=30_000, record_every=200,
             rate_changes=[[10_000, 1 / 25, 1 / 50]])
    res = gs.simulate(p, reps=8, seed=2)
    out = ga.time_to_redecide(res.runs, res.timeseries, threshold=0.5, sustained=False)
    assert (out.last_change_tick == 10_000).all() and out.redecided.mean() > 0.5
    assert (out.time_to_redecide.dropna() > 0).all()
