"""Paths (issue 23, part 2; docs/model.md, "Paths"): options that are paths over several
areas (segments).

- One path per area, given explicitly (``paths = [[0], [1]]``), runs the paths code (the
  "composite" loops, the twin's path branches) and gives exactly today's tables, on the
  engine and on the twin, for dmmd and the baseline.
- The moment-matched interval of a path (engine/composite.py) is the twin's scipy one to
  1e-10, one segment of weight 1 gives the area's own interval, and the matched Gamma has
  the exact mean and variance of the sum of the segments' Gamma rates (Monte Carlo).
- Per-segment bookkeeping: a path visit measures each of its segments once, so a
  segment's visits are the visits of the paths holding it, up to the visits in progress.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import gammaswarm as gs
from gammaswarm import reference
from gammaswarm.params import make_params

sys.path.insert(0, str(Path(__file__).parent))
from scenarios import SCENARIOS  # noqa: E402

DIAMOND = [[0, 2], [0, 3], [1, 2], [1, 3]]


def _same(a: pd.DataFrame, b: pd.DataFrame, drop=("paths",)) -> None:
    cols = [c for c in a.columns if c not in drop]
    pd.testing.assert_frame_equal(a[cols], b[cols])


@pytest.mark.parametrize("engine, name", [("fast", "dmmd_easy"), ("fast", "baseline_easy"),
                                          ("reference", "dmmd_easy"), ("reference", "baseline_easy"),
                                          ("reference", "sharing_easy")])
def test_one_path_per_area_is_todays_run(engine, name):
    """paths = [[0], [1]] switches the paths code on and changes nothing."""
    sc = SCENARIOS[name] | dict(max_ticks=20_000)
    reps = 6 if engine == "fast" else 2
    off = gs.simulate(sc, reps=reps, seed=7, engine=engine, samples=True, robots=True)
    on = gs.simulate(sc | dict(paths=[[0], [1]]), reps=reps, seed=7, engine=engine, samples=True,
                     robots=True)
    assert on.params.paths == ((0,), (1,)) and not off.params.paths
    assert (off.runs.reason != "timeout").any()  # some runs decide: opinions are compared too
    _same(off.runs, on.runs)
    assert (on.runs.option_visits_0 == on.runs.visits_0).all()
    for t in ("timeseries", "samples", "robots"):
        _same(getattr(off, t), getattr(on, t))


def test_one_path_per_area_folds_nothing_else():
    """The paths run gets the composite group's loop (switch on); the default the folded one."""
    from gammaswarm.engine.parameters import GROUPS, kernel_params
    from gammaswarm.engine.specialise import switches

    names = list(GROUPS)
    i = 1 + names.index("composite")
    on = switches(kernel_params(make_params(paths=[[0], [1]]), rec_samples=False))
    off = switches(kernel_params(make_params(), rec_samples=False))
    assert off[i] and not on[i] and on[:i] + on[i + 1:] == off[:i] + off[i + 1:]


def _random_beliefs(rng, n):
    a = rng.uniform(1.2, 300.0, n)
    a[::3] = np.round(a[::3])              # integer shapes too
    b = a * rng.uniform(5.0, 5000.0, n)
    return a, b


@pytest.mark.parametrize("level", [0.95, 0.5])
def test_matched_interval_is_the_twins(level):
    """engine/composite.py's interval against the twin's (scipy's gammaincinv at the
    fractional matched shape), to 1e-10 relative."""
    from gammaswarm.engine import run_tables
    from gammaswarm.engine.composite import matched_interval

    tab = run_tables(level, level)
    rng = np.random.default_rng(11)
    for n in (2, 3, 5):
        for _ in range(200):
            a, b = _random_beliefs(rng, n)
            units = rng.permutation(8)[:n].astype(np.int64)
            A, B = np.zeros(8), np.ones(8)
            A[units], B[units] = a, b
            w = np.ones(n)
            lo, hi = matched_interval(A, B, units, w, n, tab, (1 + level) / 2, (1 - level) / 2)
            rlo, rhi = reference.matched_interval(list(a), list(b), [1.0] * n, level)
            assert lo == pytest.approx(rlo, rel=1e-10) and hi == pytest.approx(rhi, rel=1e-10)


def test_one_unit_is_the_areas_interval():
    """A single term of weight 1: shape a and scale b up to rounding, so the interval is the
    area's own (to 1e-12; the engine and the twin take the area's own interval itself)."""
    from gammaswarm.engine import run_tables
    from gammaswarm.engine.composite import matched_interval, matched_gamma
    from gammaswarm.engine.quantile import credible_interval

    tab = run_tables(0.95, 0.95)
    rng = np.random.default_rng(2)
    a, b = _random_beliefs(rng, 300)
    one = np.ones(1)
    for x, y in zip(a, b):
        A, B, u = np.array([x]), np.array([y]), np.zeros(1, np.int64)
        shape, scale = matched_gamma(A, B, u, one, 1)
        assert shape == pytest.approx(x, rel=1e-13) and scale == pytest.approx(y, rel=1e-13)
        lo, hi = matched_interval(A, B, u, one, 1, tab, 0.975, 0.025)
        want = credible_interval(x, y, tab, 0.975, 0.025)
        assert lo == pytest.approx(want[0], rel=1e-12) and hi == pytest.approx(want[1], rel=1e-12)


def test_matched_gamma_has_the_sums_moments():
    """h = sum_s lambda_s, lambda_s ~ Gamma(a_s, rate b_s): the matched Gamma(m^2/v, m/v)
    has h's exact mean and variance (Monte Carlo, 4e5 draws: the standard errors of mean
    and variance are below 0.2% and 0.6% here, tolerance 1.5%), and the interval of 1/h it
    gives covers 1/h with about the nominal 95% (moment matching is an approximation: with
    shapes >= 5 the coverage is within a percentage point)."""
    from gammaswarm.engine.composite import matched_gamma

    rng = np.random.default_rng(5)
    a = np.array([6.0, 15.0, 40.0])
    b = np.array([300.0, 2000.0, 1500.0])
    lam = rng.gamma(a, 1.0 / b, size=(400_000, 3))
    h = lam.sum(axis=1)
    shape, scale = matched_gamma(a, b, np.arange(3, dtype=np.int64), np.ones(3), 3)
    mean, var = shape / scale, shape / scale**2     # Gamma(shape, rate = scale)
    assert mean == pytest.approx(h.mean(), rel=0.015) and var == pytest.approx(h.var(), rel=0.015)
    assert mean == pytest.approx((a / b).sum(), rel=1e-12) and var == pytest.approx((a / b**2).sum(), rel=1e-12)
    lo, hi = reference.matched_interval(list(a), list(b), [1.0] * 3, 0.95)
    cover = ((1 / h > lo) & (1 / h < hi)).mean()
    assert abs(cover - 0.95) < 0.01


@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("name", ["paths_diamond", "paths_baseline"])
def test_segment_visits_are_the_paths_visits(engine, name):
    """Each completed path visit measured each of its segments once: for every segment,
    visits_k - sum of option_visits_p over the paths p holding k is between 0 and the robots
    (at most one visit in progress each); samples are booked per segment."""
    p = make_params(SCENARIOS[name])
    res = gs.simulate(SCENARIOS[name], reps=4, seed=3, engine=engine, samples=True)
    r = res.runs
    assert p.n_options == 4 and [f"frac_{j}" for j in range(4)] <= list(r.columns)
    for k in range(p.n_areas):
        held = sum(r[f"option_visits_{j}"] for j, path in enumerate(p.paths) if k in path)
        extra = r[f"visits_{k}"] - held
        assert ((extra >= 0) & (extra <= p.n_robots)).all()
        per_area = res.samples[res.samples.area == k].groupby("rep").size().reindex(r.rep, fill_value=0)
        assert (per_area.to_numpy() == r[f"samples_{k}"].to_numpy()).all()
    assert (r.correct_area == 0).all()      # the path of the two safe segments
    decided = r[r.reason == "consensus"]
    assert len(decided) and (decided.accuracy == decided.frac_0).all()


def test_correct_option_is_the_least_total_hazard():
    p = make_params(rates=[0.01, 0.03, 0.02, 0.005], paths=DIAMOND)
    assert p.correct_option_at(0) == 1 and p.n_options == 4      # 0.01 + 0.005
    tie = make_params(rates=[0.01, 0.01, 0.02, 0.03], paths=DIAMOND)
    assert tie.correct_option_at(0) == -1                          # [0, 2] and [1, 2]: 0.03
    assert make_params(rates=[0.02, 0.01]).correct_option_at(0) == 1


def test_warm_up_goes_to_the_least_sampled_segment():
    """The twin's warm-up rule: the path whose least-sampled segment has the fewest samples,
    ties at random (only such paths are ever drawn)."""
    p = make_params(SCENARIOS["paths_diamond"])
    s = reference.new_state(p, np.random.default_rng(0), None, None, None)
    r = s.bots[0]
    r.known = [9, 3, 20, 3]       # least per path: [0,2]: 9, [0,3]: 3, [1,2]: 3, [1,3]: 3
    picks = {reference.dmmd_target(s, r) for _ in range(200)}
    assert picks == {1, 2, 3}
    r.known = [9, 30, 20, 7]      # [0,2]: 9, [0,3]: 7, [1,2]: 20, [1,3]: 7
    assert {reference.dmmd_target(s, r) for _ in range(100)} == {1, 3}


def test_animate_refuses_paths():
    """animate draws areas as the options: a run with paths is refused in one line."""
    from gammaswarm.animate.movie import movie_from_run
    from gammaswarm.errors import ConfigError

    with pytest.raises(ConfigError, match="paths cannot be animated"):
        movie_from_run(make_params(paths=[[0], [1]]))
