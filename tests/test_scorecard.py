"""The scorecard (issue 9): sweeps/scorecard.toml, gammaswarm.analysis.paired_runs and
scorecard, and the scorecard section of `gammaswarm report`."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from typer.testing import CliRunner

from gammaswarm import analysis as ga
from gammaswarm.algorithms import ALGORITHMS
from gammaswarm.cli import _register_subcommands, app
from gammaswarm.sweep import load_spec, run_sweep

sys.path.insert(0, str(Path(__file__).parent))
from sweep_support import ROOT, write  # noqa: E402

_register_subcommands()


def test_scorecard_file_runs_every_algorithm_over_the_named_scenarios():
    spec = load_spec(ROOT / "sweeps" / "scorecard.toml")
    assert spec.reps == 64
    points = [p.params for p in spec.points]
    assert {p.algorithm for p in points} == set(ALGORITHMS)
    scen = {(p.env, p.rates, p.n_robots, p.damage_prob, p.failure_rate, p.message_loss, p.hazard,
             p.weibull_shape, p.rate_changes) for p in points}
    envs = {s[0] for s in scen}
    assert {"easy", "difficult"} <= envs
    assert any(len(s[1]) == 3 for s in scen) and any(s[2] == 200 for s in scen)
    assert any(s[3] == 0.002 for s in scen) and any(s[5] == 0.3 for s in scen)
    assert {0.5, 2.0} <= {s[7] for s in scen if s[6] == "weibull"} and any(s[8] for s in scen)
    assert len(points) == len(ALGORITHMS) * len(scen)


# --------------------------------------------------------------------------- paired_runs

def _sides(rng, n=40, shift=0.3, noise=0.2):
    world = rng.normal(size=n)                  # shared by both sides of a pair
    a = pd.DataFrame({"rep": np.arange(n), "m": world + rng.normal(scale=noise, size=n)})
    b = pd.DataFrame({"rep": np.arange(n), "m": world + shift + rng.normal(scale=noise, size=n)})
    return a, b


def test_paired_runs_is_the_paired_t_interval():
    a, b = _sides(np.random.default_rng(0))
    p = ga.paired_runs(a, b, "m")
    d = b.m - a.m
    t = stats.ttest_rel(b.m, a.m)
    ci = t.confidence_interval(0.95)
    assert p.n == 40 and p.diff == pytest.approx(d.mean())
    assert (p.lo, p.hi) == (pytest.approx(ci.low), pytest.approx(ci.high))
    w = stats.ttest_ind(b.m, a.m, equal_var=False).confidence_interval(0.95)
    assert (p.unpaired_lo, p.unpaired_hi) == (pytest.approx(w.low), pytest.approx(w.high))
    # with a shared world, pairing gives a much narrower interval
    assert (p.hi - p.lo) < 0.5 * (p.unpaired_hi - p.unpaired_lo)
    assert p.lo < 0.3 < p.hi


def test_paired_runs_pairs_by_rep_and_skips_missing():
    a, b = _sides(np.random.default_rng(1), n=10)
    b = b.iloc[::-1].drop(index=[0, 1])              # order does not matter; reps 0, 1 missing
    a.loc[5, "m"] = np.nan                             # an undefined value drops its pair
    p = ga.paired_runs(a, b, "m")
    keep = [r for r in range(10) if r not in (0, 1, 5)]
    want = (b.set_index("rep").m - a.set_index("rep").m).loc[keep]
    assert p.n == 7 and p.diff == pytest.approx(want.mean())
    one = ga.paired_runs(a.iloc[2:3], b, "m")
    assert one.n == 1 and math.isnan(one.lo)
    with pytest.raises(ga.DatasetError, match="repeats rep"):
        ga.paired_runs(pd.concat([a, a]), b, "m")
    with pytest.raises(ga.DatasetError, match="no column"):
        ga.paired_runs(a, b, "nope")


# --------------------------------------------------------------------------- report

SPEC = """
description = "scorecard test"
reps = 6
seed = 2
block = 6
max_ticks = 20000
record = []

[base]
n_robots = 6
rates = [0.02, 0.01]
prior_b = 40.0
travel_ticks = 5
init_wait_max = 20
time_scale = 10.0
t_diss_max = 30
ci_window = 0
record_every = 2000

[grid]
algorithm = ["dmmd", "dmmd_skip", "dmmd_info_gain"]

[[points]]
damage_prob = 0.0
[[points]]
damage_prob = 0.01
"""


@pytest.fixture(scope="module")
def scorecard_report(tmp_path_factory):
    root = tmp_path_factory.mktemp("scorecard")
    out = root / "data"
    run_sweep(load_spec(write(root, SPEC)), out, workers=1)
    figs = root / "report"
    r = CliRunner().invoke(app, ["report", str(out), "--out", str(figs)])
    assert r.exit_code == 0, r.output
    return out, figs


def test_report_draws_the_scorecard(scorecard_report):
    out, figs = scorecard_report
    assert (figs / "fig_scorecard.png").read_bytes()[:4] == b"\x89PNG"
    table = pd.read_csv(figs / "scorecard.csv")
    runs = ga.open_dataset(out).runs
    assert len(table) == 6 and set(table.algorithm) == {"dmmd", "dmmd_skip", "dmmd_info_gain"}
    assert table[table.algorithm == "dmmd"].d_accuracy.isna().all()
    # every difference is paired_difference of the two design points' runs
    for _, row in table[table.algorithm != "dmmd"].iterrows():
        dmg = 0.01 if "damage" in row.scenario else 0.0
        sel = lambda alg: runs[(runs.algorithm == alg) & (runs.damage_prob == dmg)]  # noqa: E731
        for metric, col in (("end_tick", "end_tick"), ("exposed", "events_observed"),
                            ("robots_lost", "robots_lost")):
            p = ga.paired_runs(sel("dmmd"), sel(row.algorithm), col)
            assert row[f"d_{metric}"] == pytest.approx(p.diff)
            assert row[f"d_{metric}_lo"] == pytest.approx(p.lo, nan_ok=True)
        assert row.robots_lost == pytest.approx(sel(row.algorithm).robots_lost.mean())
    assert (table[table.scenario.str.contains("damage")].robots_lost > 0).all()
    md = (figs / "report.md").read_text()
    assert "## Scorecard: every algorithm against dmmd" in md and "fig_scorecard.png" in md


def test_scenario_labels_name_what_differs():
    runs = pd.DataFrame({"algorithm": ["dmmd", "x", "dmmd", "dmmd"],
                         "env": ["easy", "easy", "difficult", "custom"],
                         "rates": ["[5e-05, 0.0001]"] * 3 + ["[5e-05, 0.0001, 6.25e-05]"],
                         "n_robots": [50, 50, 50, 200]})
    labels = ga.scenario_labels(runs, ["algorithm", "env", "rates", "n_robots"])
    assert labels.tolist() == ["easy", "easy", "difficult", "3 areas 1/20000, 1/10000, 1/16000 n_robots=200"]
