"""`gammaswarm run`: the summary, the datasets it writes, and one-line exit-2 errors."""

from __future__ import annotations

import os
import subprocess
import sys

import pandas as pd
import pytest
from typer.testing import CliRunner

import gammaswarm as gs
from gammaswarm.cli import _register_subcommands, _simulate_with_progress, app

_register_subcommands()
runner = CliRunner()
SMALL = ["--max-ticks", "20000", "--set", "rates=[0.02,0.01]", "--set", "prior_b=40",
         "--set", "travel_ticks=5", "--set", "time_scale=10", "--set", "t_diss_max=30",
         "--set", "n_robots=6", "--set", "record_every=1000"]


def invoke(*args):
    return runner.invoke(app, ["run", *args])


def test_run_prints_summary_and_writes_datasets(tmp_path):
    out = tmp_path / "out"
    r = invoke("--reps", "5", "--seed", "3", *SMALL, "--out", str(out), "--samples", "--robots", "--quiet")
    assert r.exit_code == 0, r.output
    assert "5 runs, accuracy" in r.output
    runs = pd.read_parquet(out / "runs")
    expected = gs.simulate(gs.make_params(rates=[0.02, 0.01], prior_b=40, travel_ticks=5, time_scale=10,
                                          t_diss_max=30, n_robots=6, record_every=1000, max_ticks=20000),
                           reps=5, seed=3)
    pd.testing.assert_series_equal(runs["end_tick"], expected.runs["end_tick"])
    for table in ("timeseries", "samples", "robots"):
        assert len(pd.read_parquet(out / table)) > 0


def test_set_takes_any_parameter_and_many_areas():
    r = invoke("--reps", "2", *SMALL, "--set", "rates=[0.02,0.01,0.04]", "--set", "ci_window=0",
               "--set", "diss_width=opinion", "--set", "vote_adopt=true", "--quiet")
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize("args, message", [
    (["--set", "foo=1"], "unknown parameter 'foo'; valid parameters: algorithm"),
    (["--set", "n_robots=abc"], "n_robots must be an integer"),
    (["--set", "rates=[-1e-4,1e-4]"], "rates must be > 0"),
    (["--set", "rates=[1e-4]"], "at least two areas"),
    (["--set", "n_robots=0"], "n_robots must be >= 1"),
    (["--reps", "0"], "reps must be >= 1"),
    (["--algorithm", "magic"], "algorithm must be one of"),
    (["--set", "ci_window"], "--set expects key=value"),
])
def test_bad_input_is_one_line_exit_2(args, message, tmp_path):
    out = tmp_path / "out"
    r = invoke(*args, "--out", str(out))
    assert r.exit_code == 2
    lines = [line for line in r.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0], r.output
    assert "Traceback" not in r.output
    assert not out.exists()


def test_unwritable_or_occupied_out_is_refused_and_kept(tmp_path):
    r = invoke("--reps", "1", *SMALL, "--out", "/proc/gammaswarm-test")
    assert r.exit_code == 2 and r.output.startswith("error: cannot write")
    out = tmp_path / "out"
    assert invoke("--reps", "1", *SMALL, "--out", str(out), "--quiet").exit_code == 0
    before = {p: p.read_bytes() for p in out.rglob("*.parquet")}
    r = invoke("--reps", "1", *SMALL, "--out", str(out))
    assert r.exit_code == 2 and "already holds" in r.output
    assert {p: p.read_bytes() for p in out.rglob("*.parquet")} == before


def test_blocks_of_repetitions_equal_one_batch():
    p = gs.make_params(max_ticks=50_000, rates=[0.002, 0.001], prior_b=400, n_robots=8)
    a = _simulate_with_progress(p, 150, 7, dict(samples=True, robots=True, events=True), True)
    b = gs.simulate(p, reps=150, seed=7, samples=True, robots=True, events=True)
    for name in ("runs", "timeseries", "samples", "robots", "events"):
        pd.testing.assert_frame_equal(getattr(a, name), getattr(b, name))


def test_module_entry_point_exit_code():
    r = subprocess.run([sys.executable, "-m", "gammaswarm", "run", "--set", "bogus=1"],
                       capture_output=True, text=True, env=os.environ | {"COLUMNS": "200"})
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "bogus" in r.stderr
