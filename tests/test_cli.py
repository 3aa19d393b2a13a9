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
#: SMALL as parameters (its --max-ticks and --set values)
SMALL_PARAMS = dict(rates=[0.02, 0.01], prior_b=40, travel_ticks=5, time_scale=10, t_diss_max=30, n_robots=6,
                    record_every=1000, max_ticks=20000)


def invoke(*args):
    return runner.invoke(app, ["run", *args])


def test_run_prints_summary_and_writes_datasets(tmp_path):
    out = tmp_path / "out"
    r = invoke("--reps", "5", "--seed", "3", *SMALL, "--out", str(out), "--samples", "--robots", "--quiet")
    assert r.exit_code == 0, r.output
    assert "5 runs, accuracy" in r.output
    runs = pd.read_parquet(out / "runs")
    expected = gs.simulate(gs.make_params(**SMALL_PARAMS), reps=5, seed=3)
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
    (["--set", "rates=[-1e-4,1e-4]"], "rates must be finite and > 0"),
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


def test_version():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and r.output.strip() == f"gammaswarm {gs.__version__}"


def test_usage_errors_are_one_line_from_the_installed_command():
    for args in (["run", "--reps", "x"], ["sweep"]):  # (more cases in test_fuzz.py)
        r = subprocess.run([sys.executable, "-m", "gammaswarm", *args], capture_output=True, text=True,
                           env=os.environ | {"COLUMNS": "40"})
        assert r.returncode == 2 and r.stdout == "", (args, r.stdout, r.stderr)
        assert r.stderr.startswith("error: ") and r.stderr.count("\n") == 1, (args, r.stderr)


def test_only_the_options_given_override_a_preset(tmp_path, monkeypatch):
    """A preset (or algorithm) layer may set termination and max_ticks; run's options
    override it only when typed."""
    from gammaswarm.cli import run_overrides
    from gammaswarm.params import PRESETS
    assert run_overrides() == {}
    assert run_overrides(termination="none", sets=["ci_window=3"]) == {"termination": "none", "ci_window": 3}
    monkeypatch.setitem(PRESETS, "paper", PRESETS["paper"] | {"termination": "opinion", "max_ticks": 7000})
    small = [a for a in SMALL if a not in ("--max-ticks", "20000")]
    for extra, termination, max_ticks in (([], "opinion", 7000),
                                          (["--termination", "none", "--max-ticks", "5000"], "none", 5000)):
        out = tmp_path / f"out{len(extra)}"
        r = invoke("--preset", "paper", "--reps", "2", *small, *extra, "--out", str(out), "--quiet")
        assert r.exit_code == 0, r.output
        runs = pd.read_parquet(out / "runs")
        assert set(runs["termination"]) == {termination} and set(runs["max_ticks"]) == {max_ticks}
        assert set(runs["ci_window"]) == {0}  # the rest of the preset still applies


def test_one_integer_rule_whole_floats_are_integers(tmp_path):
    """1e1 is the integer 10 wherever an integer is expected; 2.5 is refused (test_fuzz)."""
    r = invoke("--reps", "1e1", "--seed", "2.0", *SMALL, "--set", "n_robots=6.0", "--out", str(tmp_path / "o"),
               "--quiet")
    assert r.exit_code == 0, r.output
    runs = pd.read_parquet(tmp_path / "o" / "runs")
    assert len(runs) == 10 and set(runs["n_robots"]) == {6} and set(runs["seed"]) == {2}


def test_run_out_is_checked_by_writing_before_anything_runs(tmp_path, monkeypatch):
    """The up-front check creates and removes a probe (permission bits alone do not tell,
    e.g. for root on /sys); nothing is left behind, and --out '' is refused."""
    import gammaswarm.cli as cli_module
    calls = []
    monkeypatch.setattr(cli_module, "_simulate_with_progress", lambda *a: calls.append(a))
    for out in ("", str(tmp_path / "f" / "x")):
        (tmp_path / "f").write_text("a file")
        r = invoke(*SMALL, "--out", out)
        assert r.exit_code == 2 and r.output.startswith("error: "), r.output
    assert calls == []
    out = tmp_path / "new" / "deep"
    from gammaswarm.result import check_writable
    check_writable(out)
    assert not (tmp_path / "new").exists()


def test_a_failed_write_leaves_nothing(tmp_path, monkeypatch):
    import gammaswarm.result as result_module
    res = gs.simulate(gs.make_params(max_ticks=2000, n_robots=4), reps=2, samples=True)
    real = result_module._write_parquet
    written = []

    def fail_third(df, tmp, metadata):
        written.append(tmp)
        if len(written) == 3:
            raise OSError(28, "No space left on device")
        real(df, tmp, metadata)

    monkeypatch.setattr(result_module, "_write_parquet", fail_third)
    out = tmp_path / "a" / "out"
    with pytest.raises(gs.OutputError, match="No space left on device"):
        res.to_parquet(out)
    assert not (tmp_path / "a").exists()


def test_output_off_a_terminal_is_not_wrapped(tmp_path, monkeypatch):
    monkeypatch.setenv("COLUMNS", "40")
    out = tmp_path / ("a_rather_long_directory_name_" * 4) / "out"
    r = invoke("--reps", "2", *SMALL, "--out", str(out))
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    assert any(line.startswith("gammaswarm run: dmmd, env custom") and line.endswith("preset literal")
               for line in lines), lines
    assert f"wrote {out}/runs, {out}/timeseries" in lines


def _command_process(probe: str, env: dict | None = None) -> str:
    """``gammaswarm --version`` through ``cli.main`` in a fresh interpreter, then ``probe``."""
    code = ("import sys\nsys.argv = ['gammaswarm', '--version']\nfrom gammaswarm.cli import main\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n" + probe)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       env={k: v for k, v in os.environ.items() if k != "ARROW_DEFAULT_MEMORY_POOL"} | (env or {}))
    assert r.returncode == 0, r.stderr
    return r.stdout.splitlines()[-1]


def test_a_command_process_allocates_arrow_through_malloc_unless_the_user_chose():
    """clitools.command_process: mimalloc's per-thread heaps held ~40 MiB of a sweep's peak."""
    probe = "import pyarrow as pa\nprint(pa.default_memory_pool().backend_name)\n"
    assert _command_process(probe) == "system"
    assert _command_process(probe, {"ARROW_DEFAULT_MEMORY_POOL": "mimalloc"}) == "mimalloc"


def test_a_command_ends_with_the_collector_frozen_and_its_files_whole(tmp_path):
    """clitools.quick_teardown: after the command, the garbage collector neither runs nor
    sees the objects left (the interpreter's exit does not free Numba's cycles one by
    one); what the command wrote is whole once its process has ended."""
    import gc

    assert _command_process("import gc\nprint(gc.isenabled(), gc.get_freeze_count() > 1000)\n") == "False True"
    assert gc.isenabled()  # this process's collector is its own
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "gammaswarm", "run", "--reps", "4", "--seed", "5", *SMALL,
                        "--out", str(out), "--samples", "--quiet"], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    expected = gs.simulate(gs.make_params(**SMALL_PARAMS), reps=4, seed=5, samples=True)
    for table in ("runs", "samples"):
        pd.testing.assert_frame_equal(pd.read_parquet(out / table), getattr(expected, table))
