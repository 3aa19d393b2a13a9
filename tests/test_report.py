"""`gammaswarm report` and gammaswarm.analysis (issue 4, parts 1-2): figures and
report.md of a sweep and of a `run` output; numbers checked against plain pandas."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import weibull_min
from typer.testing import CliRunner

from gammaswarm import analysis as ga
from gammaswarm.cli import _register_subcommands, app
from gammaswarm.sweep import load_spec, run_sweep

sys.path.insert(0, str(Path(__file__).parent))
from sweep_support import write  # noqa: E402

_register_subcommands()

PNG = b"\x89PNG\r\n\x1a\n"

# 2 algorithms x 2 rate settings x 2 terminations, tiny and fast: most runs end well
# before the cap (ci_window 0 with the exposure update), some time out.
SPEC = """
description = "report test grid"
reps = 4
seed = 5
block = 4
max_ticks = 20000
record = ["timeseries", "samples"]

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
record_every = 500

[grid]
algorithm = ["dmmd", "baseline"]
rates = [[0.02, 0.01], [0.02, 0.015]]
termination = ["consensus", "opinion"]
"""

RUN_ARGS = ["--algorithm", "dmmd", "--reps", "6", "--seed", "3", "--max-ticks", "20000",
            "--set", "n_robots=6", "--set", "rates=[0.02,0.01]", "--set", "prior_b=40",
            "--set", "travel_ticks=5", "--set", "time_scale=10", "--set", "t_diss_max=30",
            "--set", "ci_window=0", "--set", "estimator=exposure", "--set", "record_every=500",
            "--quiet"]


def cli(*args: str):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    out = root / "data"
    run_sweep(load_spec(write(root, SPEC)), out, workers=1, blocks=False)  # a file per task
    return out


@pytest.fixture(scope="module")
def sweep_report(sweep_dir, tmp_path_factory):
    figdir = tmp_path_factory.mktemp("figs") / "report"
    result = cli("report", sweep_dir, "--out", figdir)
    assert result.exit_code == 0, result.output
    return figdir


@pytest.fixture(scope="module")
def run_dirs(tmp_path_factory):
    """The same `gammaswarm run` twice: with --samples and without."""
    root = tmp_path_factory.mktemp("run")
    with_s, without = root / "with", root / "without"
    for out, extra in ((with_s, ["--samples"]), (without, [])):
        result = cli("run", *RUN_ARGS, "--out", out, *extra)
        assert result.exit_code == 0, result.output
    return with_s, without


def assert_png(path: Path) -> None:
    import matplotlib.image as mpimg
    assert path.is_file(), path
    assert path.read_bytes()[:8] == PNG, path
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300


def md_table(text: str, first_header: str) -> pd.DataFrame:
    """The Markdown pipe table of report.md whose first header cell is ``first_header``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_header} |"))
    rows = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split(" | ")])
    return pd.DataFrame(rows[2:], columns=rows[0])


def num(text: str) -> float:
    return float(text.replace(",", ""))


# --- a sweep -------------------------------------------------------------------------

def expected_summary(runs: pd.DataFrame) -> pd.DataFrame:
    """The summary computed here with plain pandas."""
    g = runs.groupby(["algorithm", "termination", "rates"], sort=False)
    return pd.DataFrame({
        "runs": g.size(),
        "accuracy_mean": g["accuracy"].mean(),
        "fully_correct": g["accuracy"].apply(lambda s: (s == 1.0).mean()),
        "end_tick_q25": g["end_tick"].quantile(0.25),
        "end_tick_median": g["end_tick"].median(),
        "end_tick_q75": g["end_tick"].quantile(0.75),
        "end_tick_mean": g["end_tick"].mean(),
        "timeouts": g["reason"].apply(lambda s: int((s == "timeout").sum())),
        "events_q25": g["events_observed"].quantile(0.25),
        "events_median": g["events_observed"].median(),
        "events_q75": g["events_observed"].quantile(0.75),
    }).reset_index()


def test_sweep_report_writes_every_figure_as_png(sweep_report):
    settings = ["rates-1_50-1_100", "rates-1_50-0.015"]
    names = ["fig2c_events.png"]
    for s in settings:
        names += [f"fig2ab_interarrival_{s}.png", f"fig3ab_accuracy_{s}.png",
                  f"fig3c_accuracy_over_time_{s}.png"]
    for name in names:
        assert_png(sweep_report / name)
    text = (sweep_report / "report.md").read_text()
    for name in names:
        assert f"]({name})" in text
    index = json.loads((sweep_report / "report.json").read_text())
    assert set(names) <= set(index["files"])
    assert index["design_keys"] == ["algorithm", "rates", "termination"]  # the sweep file's order


def test_sweep_summary_matches_pandas(sweep_dir, sweep_report):
    runs = pd.read_parquet(sweep_dir / "runs")
    assert 0 < (runs["reason"] == "timeout").sum() < len(runs)  # the test grid has both
    want = expected_summary(runs)
    got = pd.read_csv(sweep_report / "summary.csv")
    assert len(got) == 8
    merged = want.merge(got, on=["algorithm", "termination", "rates"], suffixes=("", "_got"))
    assert len(merged) == 8
    for col in want.columns[3:]:
        np.testing.assert_allclose(merged[f"{col}_got"], merged[col], rtol=1e-12, err_msg=col)
    # ... and report.md shows the same numbers, rounded
    table = md_table((sweep_report / "report.md").read_text(), "point")
    assert len(table) == 8
    points = runs.groupby("point").first()
    for _, row in table.iterrows():
        p = points.loc[int(row["point"])]
        w = want[(want["algorithm"] == p["algorithm"]) & (want["termination"] == p["termination"])
                 & (want["rates"] == p["rates"])].iloc[0]
        assert row["algorithm"] == p["algorithm"] and row["termination"] == p["termination"]
        assert int(row["runs"]) == w["runs"]
        assert num(row["accuracy mean"]) == pytest.approx(w["accuracy_mean"], abs=5e-4)
        assert num(row["fully correct"]) == pytest.approx(w["fully_correct"], abs=5e-3)
        assert num(row["end tick median"]) == pytest.approx(w["end_tick_median"], abs=0.5)
        assert int(row["timeouts"]) == w["timeouts"]
        assert num(row["events median"]) == pytest.approx(w["events_median"], abs=0.5)
        lo, hi = (num(x) for x in row["events IQR"].split(" – "))
        assert (lo, hi) == (pytest.approx(w["events_q25"], abs=0.5), pytest.approx(w["events_q75"], abs=0.5))


def test_accuracy_over_time_drops_runs_after_they_end(sweep_dir, sweep_report):
    runs = pd.read_parquet(sweep_dir / "runs")
    ts = pd.read_parquet(sweep_dir / "timeseries")
    got = pd.read_csv(sweep_report / "accuracy_over_time_rates-1_50-1_100.csv")
    sel = runs[(runs["rates"] == "[0.02, 0.01]") & (runs["termination"] == "consensus")]
    # by hand: n_<correct>/n_robots at multiples of record_every, over the runs whose
    # end_tick is at or after the tick (a run's timeseries stops at its end_tick)
    m = ts.merge(sel[["run_id", "correct_area", "n_robots", "end_tick"]], on="run_id")
    m = m[m["tick"] % 500 == 0]
    assert (m["tick"] <= m["end_tick"]).all()
    m["frac"] = [row[f"n_{int(row['correct_area'])}"] / row["n_robots"] for _, row in m.iterrows()]
    want = m.groupby(["algorithm", "tick"])["frac"].agg(["mean", "size"]).reset_index()
    merged = want.merge(got, on=["algorithm", "tick"], how="outer", indicator=True)
    assert (merged["_merge"] == "both").all()
    np.testing.assert_allclose(merged["mean_y"], merged["mean_x"], rtol=1e-12)
    assert (merged["running"] == merged["size"]).all()
    for alg, g in got.groupby("algorithm"):
        ends = sel.loc[sel["algorithm"] == alg, "end_tick"]
        for t in (0, 2000, 5000, 12000):
            if t in set(g["tick"]):
                assert int(g.loc[g["tick"] == t, "running"].iloc[0]) == int((ends >= t).sum())
        assert g["running"].is_monotonic_decreasing
    assert got["running"].min() < got["total"].max()  # some runs did end early


def test_weibull_fit_of_the_typical_run(sweep_dir, sweep_report):
    runs = pd.read_parquet(sweep_dir / "runs").sort_values(["point", "rep"])
    fits = pd.read_csv(sweep_report / "interarrival.csv")
    assert set(fits["algorithm"]) == {"dmmd"}
    assert fits["run_id"].nunique() == 2  # one typical run per rate setting
    for run_id in fits["run_id"].unique():
        run = runs[runs["run_id"] == run_id].iloc[0]
        assert run["algorithm"] == "dmmd" and run["termination"] == "consensus"
        point = runs[runs["point"] == run["point"]].sort_values(["end_tick", "rep"])
        assert point["run_id"].iloc[(len(point) - 1) // 2] == run["run_id"]  # median end tick
    samples = pd.read_parquet(sweep_dir / "samples", filters=[("run_id", "in", list(fits["run_id"]))])
    for _, f in fits.iterrows():
        x = samples.loc[(samples["run_id"] == f["run_id"]) & (samples["area"] == f["area"]), "x"].to_numpy()
        shape, _, scale = weibull_min.fit(x[x > 0], floc=0)
        assert f["n"] == len(x) and f["n_zero"] == int((x == 0).sum())
        assert f["weibull_shape"] == pytest.approx(shape, rel=1e-9)
        assert f["weibull_scale"] == pytest.approx(scale, rel=1e-9)
        run = runs[runs["run_id"] == f["run_id"]].iloc[0]
        assert f["true_mean"] == pytest.approx(1 / run[f"rate_{int(f['area'])}"], rel=1e-12)
    text = (sweep_report / "report.md").read_text()
    for _, f in fits.iterrows():
        assert f"{f['weibull_shape']:.3f}" in text


def test_a_second_report_replaces_the_first(sweep_dir, sweep_report, tmp_path):
    out = tmp_path / "r"
    assert cli("report", sweep_dir, "--out", out, "--quiet").exit_code == 0
    (out / "fig2ab_interarrival_rates-1_50-1_100.png").rename(out / "keep.png")
    result = cli("report", sweep_dir, "--out", out, "--algorithm", "baseline", "--inset-ticks", "0")
    assert result.exit_code == 0, result.output
    fits = pd.read_csv(out / "interarrival.csv")
    assert set(fits["algorithm"]) == {"baseline"}
    assert (out / "keep.png").exists()  # files the report did not write are left alone


# --- a `gammaswarm run` output -----------------------------------------------------------

def test_run_output_report(run_dirs, tmp_path):
    with_s, _ = run_dirs
    out = tmp_path / "figs"
    result = cli("report", with_s, "--out", out)
    assert result.exit_code == 0, result.output
    names = ["fig2ab_interarrival_rates-1_50-1_100.png", "fig2c_events.png",
             "fig3ab_accuracy_rates-1_50-1_100.png", "fig3c_accuracy_over_time_rates-1_50-1_100.png"]
    assert sorted(p.name for p in out.glob("*.png")) == sorted(names)
    for name in names:
        assert_png(out / name)
    runs = pd.read_parquet(with_s / "runs")
    got = pd.read_csv(out / "summary.csv")
    assert len(got) == 1
    row = got.iloc[0]
    assert row["runs"] == 6
    assert row["accuracy_mean"] == pytest.approx(runs["accuracy"].mean(), rel=1e-12)
    assert row["end_tick_median"] == pytest.approx(runs["end_tick"].median(), rel=1e-12)
    assert row["events_q75"] == pytest.approx(runs["events_observed"].quantile(0.75), rel=1e-12)
    assert row["timeouts"] == (runs["reason"] == "timeout").sum()
    text = (out / "report.md").read_text()
    assert "`gammaswarm run` output: 6 runs" in text
    assert md_table(text, "runs").iloc[0]["accuracy mean"] == f"{runs['accuracy'].mean():.3f}"


def test_without_samples_the_histograms_are_skipped_or_resimulated(run_dirs, tmp_path):
    with_s, without = run_dirs
    out = tmp_path / "skip"
    result = cli("report", without, "--out", out)
    assert result.exit_code == 0, result.output
    text = (out / "report.md").read_text()
    assert "Skipped: samples were not recorded" in text
    assert not list(out.glob("fig2ab_*.png")) and not (out / "interarrival.csv").exists()
    assert_png(out / "fig2c_events.png")
    # --resimulate reruns the typical run with the same random stream: the same samples
    a, b = tmp_path / "a", tmp_path / "b"
    assert cli("report", without, "--out", a, "--resimulate", "--quiet").exit_code == 0
    assert cli("report", with_s, "--out", b, "--quiet").exit_code == 0
    fa, fb = pd.read_csv(a / "interarrival.csv"), pd.read_csv(b / "interarrival.csv")
    pd.testing.assert_frame_equal(fa, fb)
    assert "recomputed by rerunning it" in (a / "report.md").read_text()


# --- bad input --------------------------------------------------------------------------

def one_line_error(result, pattern: str) -> None:
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert re.search(pattern, lines[0]), lines[0]


def test_bad_input_is_one_line_and_exit_code_2(run_dirs, tmp_path):
    with_s, _ = run_dirs
    one_line_error(cli("report", tmp_path / "nope"), "does not exist")
    empty = tmp_path / "empty"
    empty.mkdir()
    one_line_error(cli("report", empty), "not a gammaswarm dataset")
    (tmp_path / "file").write_text("x")
    one_line_error(cli("report", tmp_path / "file"), "not a directory")
    broken = tmp_path / "broken"
    (broken / "runs").mkdir(parents=True)
    (broken / "runs" / "part-0.parquet").write_bytes(b"not parquet")
    one_line_error(cli("report", broken), "cannot read")
    one_line_error(cli("report", with_s, "--out", tmp_path / "file" / "figs"), "cannot write")
    one_line_error(cli("report", with_s, "--out", tmp_path / "x", "--algorithm", "magic"),
                   "not in the dataset")
    one_line_error(cli("report", with_s, "--out", tmp_path / "x", "--run", "p9r9"), "not in the dataset")
    assert not (tmp_path / "x").exists() or not any((tmp_path / "x").iterdir())


def test_a_damaged_table_writes_nothing_and_keeps_the_previous_report(sweep_dir, tmp_path):
    import shutil
    data = tmp_path / "data"
    shutil.copytree(sweep_dir, data)
    figdir = tmp_path / "figs"
    assert cli("report", data, "--out", figdir, "--quiet", "--dpi", "20").exit_code == 0
    before = {p.name: p.read_bytes() for p in figdir.iterdir()}
    victim = sorted((data / "timeseries").iterdir())[-1]  # read after the first figures
    victim.write_bytes(victim.read_bytes()[:-300] + b"PAR1")
    one_line_error(cli("report", data, "--out", figdir, "--dpi", "20"), "cannot read")
    assert {p.name: p.read_bytes() for p in figdir.iterdir()} == before
    fresh = tmp_path / "new" / "figs"
    one_line_error(cli("report", data, "--out", fresh, "--dpi", "20"), "cannot read")
    assert not (tmp_path / "new").exists()


def test_a_partial_sweep_is_reported_with_a_warning_on_the_console(sweep_dir, tmp_path):
    import shutil
    data = tmp_path / "data"
    shutil.copytree(sweep_dir, data)
    manifest = json.loads((data / "manifest.json").read_text())
    (data / "manifest.json").write_text(json.dumps(manifest | {"complete": False}))
    first = sorted((data / "runs").iterdir())[0]
    import pyarrow.parquet as pq
    lost = pq.read_metadata(first).num_rows  # a task's runs, or a block of small tasks'
    assert 0 < lost < 32
    first.unlink()
    for quiet in ([], ["--quiet"]):
        result = cli("report", data, "--out", tmp_path / "figs", "--dpi", "20", *quiet)
        assert result.exit_code == 0, result.output
        assert f"warning: the sweep is not complete: {32 - lost} of 32 runs are on disk" in result.stderr


# --- analysis ---------------------------------------------------------------------------

def test_design_keys_drop_what_the_others_determine():
    runs = pd.DataFrame({
        "algorithm": ["dmmd", "dmmd_high_prior", "dmmd", "dmmd_high_prior"],
        "prior_b": [4000.0, 80000.0, 4000.0, 80000.0],
        "env": ["easy", "easy", "difficult", "difficult"],
        "rates": ["[5e-05, 0.0001]"] * 2 + ["[5e-05, 6.666666666666667e-05]"] * 2,
        "rate_0": [5e-5] * 4, "rate_1": [1e-4, 1e-4, 1 / 15000, 1 / 15000],
        "c_diss": [500.0] * 4,
    })
    assert ga.varying_columns(runs) == ["algorithm", "env", "rates", "prior_b", "rate_1"]
    assert ga.design_keys(runs) == ["algorithm", "env"]
    assert ga.design_keys(runs.iloc[:1]) == []
    # a sweep's declared keys win when they tell the points apart
    assert ga.design_keys(runs, ["env", "algorithm"]) == ["env", "algorithm"]
    assert ga.design_keys(runs, ["env"]) == ["algorithm", "env"]


def test_weibull_fit_recovers_known_parameters():
    rng = np.random.default_rng(0)
    x = np.round(weibull_min.rvs(0.8, scale=5000, size=20000, random_state=rng))
    fit = ga.weibull_fit(np.concatenate([x, np.zeros(7)]))
    assert fit.n_zero >= 7 and fit.n == 20007
    assert fit.shape == pytest.approx(0.8, rel=0.03) and fit.scale == pytest.approx(5000, rel=0.03)
    assert np.isnan(ga.weibull_fit([0.0, 0.0, 3.0]).shape)
