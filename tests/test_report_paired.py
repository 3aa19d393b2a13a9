"""`gammaswarm report`'s paired comparisons (issue 8): each algorithm against dmmd, runs
paired by (seed, rep), numbers checked against a plain computation; only design points
that share their hazard world are paired."""

from __future__ import annotations

import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from typer.testing import CliRunner

import gammaswarm as gs
from gammaswarm.cli import _register_subcommands, app
from gammaswarm.report.paired import paired_comparisons
from gammaswarm.sweep import load_spec, run_sweep

sys.path.insert(0, str(Path(__file__).parent))
from sweep_support import write  # noqa: E402

_register_subcommands()

# 3 algorithms x 2 rate settings, consensus, tiny and fast; detect_prob < 1 so that
# events_observed differs from events_exposed and both are compared.
SPEC = """
description = "paired report test"
reps = 6
seed = 5
max_ticks = 20000
record = []

[base]
n_robots = 6
prior_b = 40.0
travel_ticks = 5
init_wait_max = 50
time_scale = 10.0
t_diss_max = 30
ci_window = 0
estimator = "exposure"
base_t_obs = 20.0
detect_prob = 0.8

[grid]
algorithm = ["baseline", "dmmd", "dmmd_sharing"]
rates = [[0.02, 0.01], [0.02, 0.015]]
"""


def cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("paired")
    data = root / "data"
    run_sweep(load_spec(write(root, SPEC)), data, workers=1)
    out = root / "report"
    result = cli("report", data, "--out", out, "--quiet")
    assert result.exit_code == 0, result.output
    return pd.read_parquet(data / "runs"), out


def by_hand(runs: pd.DataFrame, metric: str, alg: str, rates: str) -> dict:
    sel = runs[runs["rates"] == rates]
    a = sel[sel["algorithm"] == alg].set_index("rep")[metric].astype(float)
    b = sel[sel["algorithm"] == "dmmd"].set_index("rep")[metric].astype(float)
    d = (a - b.reindex(a.index)).dropna()
    n = len(d)
    half = stats.t.ppf(0.975, n - 1) * d.std(ddof=1) / math.sqrt(n)
    with warnings.catch_warnings():  # near-identical accuracies: scipy warns, the numbers stand
        warnings.simplefilter("ignore", RuntimeWarning)
        welch = stats.ttest_ind(a.loc[d.index], b.loc[d.index], equal_var=False)
    half_u = abs(d.mean()) / abs(welch.statistic) * stats.t.ppf(0.975, welch.df) \
        if welch.statistic not in (0, np.inf) and np.isfinite(welch.statistic) else math.nan
    return {"n": n, "diff": d.mean(), "half": half, "half_u": half_u}


def test_paired_csv_matches_a_plain_computation(report):
    runs, out = report
    got = pd.read_csv(out / "paired.csv")
    assert set(got["reference"]) == {"dmmd"}
    assert set(got["algorithm"]) == {"baseline", "dmmd_sharing"}
    assert (runs["events_observed"] < runs["events_exposed"]).any()  # detect_prob 0.8
    assert list(dict.fromkeys(got["metric"])) == ["end_tick", "accuracy", "events_exposed",
                                                   "events_observed"]
    assert len(got) == 2 * 2 * 4
    checked = 0
    for _, row in got.iterrows():
        want = by_hand(runs, row["metric"], row["algorithm"], row["rates"])
        assert row["pairs"] == want["n"] == 6
        assert row["diff"] == pytest.approx(want["diff"], rel=1e-12, abs=1e-12)
        assert row["ci_hi"] - row["diff"] == pytest.approx(want["half"], rel=1e-9, abs=1e-12)
        assert row["diff"] - row["ci_lo"] == pytest.approx(want["half"], rel=1e-9, abs=1e-12)
        if np.isfinite(want["half_u"]) and want["diff"] != 0:  # Welch half width from scipy's test
            assert row["unpaired_hi"] - row["diff"] == pytest.approx(want["half_u"], rel=1e-9)
            assert row["width_ratio"] == pytest.approx(want["half"] / want["half_u"], rel=1e-9)
            checked += 1
    assert checked >= 8


def test_report_md_and_json_show_the_comparisons(report):
    runs, out = report
    text = (out / "report.md").read_text()
    assert "## Paired comparisons against dmmd" in text
    lines = text[text.index("## Paired comparisons"):].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| rates |"))
    header = [c.strip() for c in lines[start].strip("|").split(" | ")]
    body = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        body.append(line)
    assert header[:3] == ["rates", "algorithm", "metric"]
    assert len(body) == 16 and all(line.count(" | ") == len(header) - 1 for line in body)
    got = pd.read_csv(out / "paired.csv")
    first = got.iloc[0]
    cells = [c.strip() for c in body[0].strip("|").split(" | ")]
    assert cells[1] == first["algorithm"] and cells[2] == first["metric"]
    assert cells[header.index("difference")] == (f"{first['diff']:+,.0f}" if round(first["diff"]) else "0")
    index = json.loads((out / "report.json").read_text())
    assert "paired.csv" in index["files"] and len(index["paired"]) == 16


def test_a_single_algorithm_has_no_comparison(tmp_path):
    res = gs.simulate(algorithm="baseline", n_robots=4, rates=[0.02, 0.01], base_t_obs=20.0,
                      travel_ticks=5, init_wait_max=20, max_ticks=5000, reps=3, seed=1)
    res.to_parquet(tmp_path / "run")
    out = tmp_path / "report"
    assert cli("report", tmp_path / "run", "--out", out, "--quiet").exit_code == 0
    assert "Skipped: the design points do not differ in algorithm." in (out / "report.md").read_text()
    assert not (out / "paired.csv").exists()


def _runs(worlds: dict[str, str], reps=range(5), seeds=(1,)) -> pd.DataFrame:
    rows = []
    for i, (alg, rates) in enumerate(worlds.items()):
        for seed in seeds:
            for r in reps:
                rows.append({"algorithm": alg, "point": i, "seed": seed, "rep": r, "rates": rates,
                             "hazard": "poisson", "weibull_shape": 1.0, "rate_changes": "[]",
                             "max_ticks": 100, "end_tick": 10 * r + i + (r * r) % 3, "accuracy": 1.0})
    return pd.DataFrame(rows)


def test_points_with_different_worlds_or_no_common_reps_are_not_paired():
    same = _runs({"dmmd": "[0.1, 0.2]", "baseline": "[0.1, 0.2]"})
    table, why = paired_comparisons(same, ["algorithm"], metrics=["end_tick"])
    assert why is None and table["pairs"].tolist() == [5] and table["diff"].iloc[0] == pytest.approx(1.0)
    table, why = paired_comparisons(_runs({"dmmd": "[0.1, 0.2]", "baseline": "[0.2, 0.1]"}),
                                    ["algorithm"], metrics=["end_tick"])
    assert table is None and "shares its hazard world" in why
    apart = same.copy()
    apart.loc[apart["algorithm"] == "baseline", "rep"] += 5      # no (seed, rep) in common
    table, why = paired_comparisons(apart, ["algorithm"], metrics=["end_tick"])
    assert table is None and "same seed and rep" in why
    # pairs are the common (seed, rep): 3 of 5 reps in common
    part = same[(same["algorithm"] == "dmmd") | (same["rep"] >= 2)]
    table, _ = paired_comparisons(part, ["algorithm"], metrics=["end_tick"])
    assert table["pairs"].tolist() == [3]
    # without dmmd the first algorithm is the reference
    table, _ = paired_comparisons(_runs({"baseline": "[0.1, 0.2]", "dmmd_sharing": "[0.1, 0.2]"}),
                                  ["algorithm"], metrics=["end_tick"])
    assert table["reference"].tolist() == ["baseline"] and table["algorithm"].tolist() == ["dmmd_sharing"]


def test_resimulate_a_run_with_rate_changes(tmp_path):
    """--resimulate rebuilds the parameters from the runs table, JSON columns included:
    the rerun with samples is the same run (same end tick and events)."""
    res = gs.simulate(algorithm="dmmd", n_robots=6, rates=[0.02, 0.01], prior_b=40.0, travel_ticks=5,
                      init_wait_max=50, time_scale=10.0, t_diss_max=30, ci_window=0, estimator="exposure",
                      termination="none", max_ticks=6000, rate_changes=[[3000, 0.01, 0.02]], reps=3, seed=2)
    res.to_parquet(tmp_path / "run")
    out = tmp_path / "report"
    result = cli("report", tmp_path / "run", "--out", out, "--resimulate", "--quiet")
    assert result.exit_code == 0, result.output
    text = (out / "report.md").read_text()
    assert "recomputed by rerunning it" in text and "differs from the stored one" not in text
    assert (out / "interarrival.csv").exists()
