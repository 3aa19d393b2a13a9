"""gammaswarm calibrate: spec refusals, resume, worker-count independence, and an
identifiability check of ABC-SMC (docs/calibration.md)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import gammaswarm as gs
from gammaswarm import analysis as ga
from gammaswarm.calibrate import parse_calibration_spec
from gammaswarm.calibrate.abc import Space, _kernel_density
from gammaswarm.calibrate.evaluate import statistic
from gammaswarm.calibrate.run import weighted_quantile
from gammaswarm.cli import _register_subcommands, app
from gammaswarm.params import ConfigError

from cli_support import one_line_exit_2

sys.path.insert(0, str(Path(__file__).parent))
from sweep_support import ROOT  # noqa: E402

_register_subcommands()
runner = CliRunner()

try:
    import optuna  # noqa: F401
    HAVE_OPTUNA = True
except ImportError:
    HAVE_OPTUNA = False
needs_optuna = pytest.mark.skipif(not HAVE_OPTUNA, reason='method = "optimize" needs the calibrate '
                                  'extra: pip install -e ".[calibrate]"')

# A tiny, fast configuration (5 robots, rates ~1/50 per tick, the paper's reading): a run
# ends in ~10^4 ticks, so 32 repetitions take a few milliseconds.
BASE = """
[base]
preset = "paper"
n_robots = 5
rates = [0.02, 0.01]
prior_b = 40.0
travel_ticks = 5
time_scale = 10.0
t_diss_max = 30
max_ticks = 50000
"""

ABC = """
method = "abc"
reps = 8
seed = 3
budget = 24
population = 6
acceptance = 0.5
""" + BASE + """
[parameters.obs_factor]
low = 0.5
high = 4.0
log = true
[parameters.vote_adopt]
choices = [true, false]
[[targets]]
name = "end"
statistic = "mean"
column = "end_tick"
value = 6300.0
sd = 600.0
[[targets]]
name = "open"
statistic = "fraction_below"
threshold = 5000
column = "end_tick"
value = 0.5
sd = 0.1
where = { termination = "opinion" }
"""


def spec_of(text: str):
    import tomllib
    return parse_calibration_spec(tomllib.loads(text), source="c.toml", text=text)


# --- refusals ------------------------------------------------------------------------

BAD = [
    ("no_method", ABC.replace('method = "abc"\n', ""), "method is missing"),
    ("bad_method", ABC.replace('"abc"', '"mcmc"'), "method must be one of"),
    ("unknown_top_key", "colour = 1\n" + ABC, "unknown key 'colour'"),
    ("no_budget", ABC.replace("budget = 24\n", ""), "budget is missing"),
    ("budget_below_generation", ABC.replace("budget = 24", "budget = 5"), "less than one generation"),
    ("unknown_parameter", ABC.replace("parameters.obs_factor]", "parameters.obs_factr]"),
     "unknown parameter 'obs_factr'"),
    ("inverted_range", ABC.replace("low = 0.5\nhigh = 4.0", "low = 4.0\nhigh = 0.5"), "low must be < high"),
    ("log_of_zero", ABC.replace("low = 0.5", "low = 0.0"), "log scale needs low > 0"),
    ("out_of_bounds", ABC.replace("low = 0.5\nhigh = 4.0\nlog = true", "low = -1.0\nhigh = 4.0"),
     "parameters.obs_factor.low = -1.0 is not a valid value"),
    ("one_choice", ABC.replace("choices = [true, false]", "choices = [true]"), "at least two values"),
    ("bad_choice", ABC.replace("choices = [true, false]", "choices = [true, 3]"), "is not a valid value"),
    ("list_parameter", ABC + "[parameters.rates]\nlow = 0.1\nhigh = 0.2\n", "only single-valued"),
    ("layer_parameter", ABC + '[parameters.algorithm]\nchoices = ["dmmd", "baseline"]\n', "names a layer"),
    ("no_targets", ABC.split("[[targets]]")[0], "targets is missing or empty"),
    ("bad_statistic", ABC.replace('"mean"', '"mode"'), "statistic must be one of"),
    ("quantile_without_q", ABC.replace('"mean"', '"quantile"'), "needs q"),
    ("q_out_of_range", ABC.replace('"mean"', '"quantile"\nq = 1.5'), "q must be a number in [0, 1]"),
    ("threshold_missing", ABC.replace("threshold = 5000\n", ""), "needs threshold"),
    ("unknown_column", ABC.replace('column = "end_tick"', 'column = "speed"', 1), "unknown runs-table column"),
    ("parameter_column", ABC.replace('column = "end_tick"', 'column = "obs_factor"', 1),
     "unknown runs-table column"),
    ("zero_sd", ABC.replace("sd = 600.0", "sd = 0.0"), "sd must be > 0"),
    ("where_sets_fitted", ABC.replace('where = { termination = "opinion" }', "where = { obs_factor = 2.0 }"),
     "which is fitted"),
    ("where_bad_value", ABC.replace('termination = "opinion"', 'termination = "never"'), "termination must be"),
    ("where_unknown", ABC.replace('termination = "opinion"', 'terminate = "opinion"'), "unknown parameter"),
    ("batch_with_abc", "batch = 4\n" + ABC, "applies to method = optimize only"),
    ("bad_base", ABC.replace("prior_b = 40.0", "prior_b = -1.0"), "base: prior_b must be > 0"),
    ("malformed_toml", "method = abc\n", "invalid TOML"),
]


@pytest.mark.parametrize("name, text, message", BAD, ids=[b[0] for b in BAD])
def test_cli_refuses_bad_specs_in_one_line_and_writes_nothing(name, text, message, tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(text)
    out = tmp_path / "out"
    r = runner.invoke(app, ["calibrate", str(path), "--out", str(out)])
    one_line_exit_2(r, message)
    assert not out.exists()


def test_directory_of_something_else_is_refused(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(ABC)
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    r = runner.invoke(app, ["calibrate", str(path), "--out", str(out)])
    assert r.exit_code == 2 and "does not hold a calibration" in r.output, r.output
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_spec_sizes_and_design_points():
    spec = spec_of(ABC)
    assert spec.batch == 12 and spec.rounds == 2 and spec.n_sets == 24
    assert spec.where_points == ({}, {"termination": "opinion"})
    assert [t.point for t in spec.targets] == [0, 1]
    a, b = spec.design({"obs_factor": 3.0, "vote_adopt": False})
    assert (a.termination, b.termination) == ("consensus", "opinion")
    assert a.obs_factor == b.obs_factor == 3.0 and a.vote_adopt is False and a.ci_window == 0
    # the identity: a comment or the key order does not change it, a value does
    assert spec_of("# x\n" + ABC).hash == spec.hash
    assert spec_of(ABC.replace("seed = 3", "seed = 4")).hash != spec.hash


# --- the pieces ----------------------------------------------------------------------

def test_statistics_of_known_values():
    spec = spec_of(ABC.replace('"fraction_below"', '"quantile"\nq = 0.25').replace("threshold = 5000\n", ""))
    v = np.array([1.0, 2.0, 3.0, 4.0, np.nan])
    t_mean, t_q = spec.targets
    assert statistic(t_mean, v) == 2.5
    assert statistic(t_q, v) == pytest.approx(1.75)
    t_frac = spec_of(ABC).targets[1]
    assert statistic(t_frac, np.array([4999.0, 5000.0, 1.0, 9e9])) == 0.5
    assert np.isnan(statistic(t_mean, np.array([np.nan])))
    assert weighted_quantile(np.array([3.0, 1.0, 2.0]), np.array([0.2, 0.5, 0.3]), 0.5) == 1.0
    assert weighted_quantile(np.array([3.0, 1.0, 2.0]), np.array([0.2, 0.5, 0.3]), 0.9) == 3.0


def test_kernel_density_integrates_to_one():
    """The proposal density of ABC-SMC's weights (truncated normal kernels, choice moves)
    is a density: its integral over the prior's box and the choices is 1."""
    spec = spec_of(ABC)
    space = Space(spec.parameters)
    rng = np.random.default_rng(0)
    X, C = space.prior(rng, 5)
    w = rng.dirichlet(np.ones(5))
    sd = np.array([0.4])
    grid = np.linspace(space.lo[0], space.hi[0], 4001)
    total = 0.0
    for c in range(2):
        dens = _kernel_density(space, grid[:, None], np.full((len(grid), 1), c), X, C, w, sd)
        total += np.trapezoid(dens, grid) / np.sqrt(2 * np.pi) / sd[0]
    assert total == pytest.approx(1.0, abs=1e-3)


# --- running -------------------------------------------------------------------------

OUTPUTS = ("samples.parquet", "history.parquet", "summary.json", "report.md", "marginals.png",
           "pairs.png", "targets.png", "progress.png")


def run_cli(path, out, *extra):
    return runner.invoke(app, ["calibrate", str(path), "--out", str(out), "--quiet", *extra])


def assert_same_outputs(a: Path, b: Path) -> None:
    for name in OUTPUTS:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_abc_outputs_resume_and_worker_count_independence(tmp_path):
    """One worker and two give the same files byte for byte; deleting half the cached
    evaluations and the outputs (what an interruption leaves) and running again runs only
    those and gives the same files again."""
    path = tmp_path / "c.toml"
    path.write_text(ABC)
    one, two = tmp_path / "one", tmp_path / "two"
    r = run_cli(path, one, "--workers", "1")
    assert r.exit_code == 0, r.output
    assert run_cli(path, two, "--workers", "2").exit_code == 0
    assert_same_outputs(one, two)
    cal = ga.calibration(one)
    spec = spec_of(ABC)
    assert len(cal.samples) == spec.population and cal.samples["weight"].sum() == pytest.approx(1.0)
    assert len(cal.history) == spec.n_sets and cal.history["kept"].sum() == 2 * spec.population
    assert set(cal.samples.columns) >= {"obs_factor", "vote_adopt", "weight", "distance", "sim_end", "sim_open"}
    assert cal.samples["obs_factor"].between(0.5, 4.0).all()
    s = cal.summary
    assert set(s["parameters"]["obs_factor"]) >= {"median", "q05", "q95", "best"}
    assert s["parameters"]["obs_factor"]["q05"] <= s["parameters"]["obs_factor"]["median"] <= \
        s["parameters"]["obs_factor"]["q95"]
    assert [t["observed"] for t in s["targets"]] == [6300.0, 0.5]
    best = cal.history.loc[cal.history["distance"].idxmin()]
    assert s["best"]["distance"] == best["distance"]
    assert s["targets"][0]["simulated_at_best"] == best["sim_end"]
    # the simulated values are the statistics of the runs the cache holds
    params = spec.design({"obs_factor": float(best["obs_factor"]), "vote_adopt": bool(best["vote_adopt"])})
    runs = gs.simulate(params[0], reps=spec.reps, seed=int(best["seed"]), point=0).runs
    assert runs["end_tick"].mean() == best["sim_end"]
    assert "![marginals](marginals.png)" in (one / "report.md").read_text()
    evals = sorted((two / "evaluations" / "runs").glob("*.parquet"))
    assert len(evals) == spec.n_sets * 2
    for f in evals[::2]:
        f.unlink()
    for name in OUTPUTS:
        (two / name).unlink()
    r = run_cli(path, two, "--workers", "1")
    assert r.exit_code == 0, r.output
    assert "resuming" in r.output
    manifest = json.loads((two / "manifest.json").read_text())
    assert manifest["timing"]["evaluations_simulated"] == len(evals[::2])
    assert manifest["timing"]["evaluations_cached"] == len(evals) - len(evals[::2])
    assert_same_outputs(one, two)
    # a different calibration is refused here unless --overwrite, which reuses the cache
    path.write_text(ABC.replace("sd = 600.0", "sd = 300.0"))
    r = run_cli(path, two)
    assert r.exit_code == 2 and "holds a different calibration" in r.output, r.output
    r = run_cli(path, two, "--overwrite", "--workers", "1")
    assert r.exit_code == 0, r.output
    assert json.loads((two / "manifest.json").read_text())["timing"]["evaluations_simulated"] == 0


def test_resume_after_kill(tmp_path):
    """kill -9 in the middle of a calibration (local workers), then the same command:
    the outputs equal an uninterrupted run's."""
    text = ABC.replace("budget = 24", "budget = 48").replace("reps = 8", "reps = 16")
    path = tmp_path / "c.toml"
    path.write_text(text)
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert run_cli(path, whole, "--workers", "1").exit_code == 0
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "gammaswarm", "calibrate", str(path), "--out", str(killed),
                             "--workers", "2", "--quiet"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    cache = killed / "evaluations" / "runs"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if cache.is_dir() and len(list(cache.glob("*.parquet"))) >= 4:  # of 96, on two workers
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the calibration ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (killed / "summary.json").exists()
    assert run_cli(path, killed, "--workers", "1").exit_code == 0
    assert_same_outputs(whole, killed)


def test_dask_scheduler_gives_the_same_outputs(tmp_path):
    """--scheduler local (a LocalCluster; this process writes the cache) gives the files
    of a single worker."""
    text = ABC.replace("budget = 24", "budget = 12")
    path = tmp_path / "c.toml"
    path.write_text(text)
    a, b = tmp_path / "local", tmp_path / "dask"
    assert run_cli(path, a, "--workers", "1").exit_code == 0
    r = run_cli(path, b, "--scheduler", "local", "--workers", "1")
    assert r.exit_code == 0, r.output
    assert_same_outputs(a, b)


@needs_optuna
def test_optimize_finds_a_close_point_and_is_reproducible(tmp_path):
    text = ABC.replace('method = "abc"', 'method = "optimize"').replace(
        "population = 6\nacceptance = 0.5\n", "batch = 6\n")
    path = tmp_path / "c.toml"
    path.write_text(text)
    a, b = tmp_path / "a", tmp_path / "b"
    assert run_cli(path, a, "--workers", "1").exit_code == 0
    assert run_cli(path, b, "--workers", "2").exit_code == 0
    assert_same_outputs(a, b)
    cal = ga.calibration(a)
    assert len(cal.samples) == 24 and cal.samples["weight"].sum() == 1.0
    best = cal.samples.loc[cal.samples["weight"] == 1.0].iloc[0]
    assert best["distance"] == cal.samples["distance"].min() == cal.summary["best"]["distance"]
    # every trial has the same seed (common random numbers)
    assert cal.history["seed"].nunique() == 1


def test_missing_optuna_is_one_line(tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_optuna(name, *a, **k):
        if name == "optuna" or name.startswith("optuna."):
            raise ImportError("no optuna")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_optuna)
    monkeypatch.delitem(sys.modules, "optuna", raising=False)
    path = tmp_path / "c.toml"
    path.write_text(ABC.replace('method = "abc"', 'method = "optimize"').replace(
        "population = 6\nacceptance = 0.5\n", ""))
    r = runner.invoke(app, ["calibrate", str(path), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2 and 'pip install -e ".[calibrate]"' in r.output, r.output
    assert len(r.output.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


# --- identifiability -----------------------------------------------------------------

@pytest.mark.slow
def test_identifiability_one_parameter_interval_covers_the_truth(tmp_path):
    """Targets from a 256-repetition run at obs_factor = 2; ABC-SMC over a log-uniform
    prior [0.5, 4] must give a 90% interval that covers 2 and is narrower than half the
    prior's range (on the log scale). The mean observation time grows in proportion to
    obs_factor and the mean end tick depends on it too, so a working sampler pins it down;
    a wrong weight or kernel (or a cache mix-up) shifts or widens the interval. Fixed
    seeds; sd = the spread of each statistic over 32 repetitions (its standard error
    times 1.5), so the tolerance is the noise the simulations themselves have."""
    truth = 2.0
    base = dict(preset="paper", n_robots=5, rates=[0.02, 0.01], prior_b=40.0, travel_ticks=5,
                time_scale=10.0, t_diss_max=30, max_ticks=50000)
    runs = gs.simulate(base | {"obs_factor": truth}, reps=256, seed=11).runs
    se = lambda col: float(1.5 * runs[col].std() / np.sqrt(32))
    text = f"""
method = "abc"
reps = 32
seed = 5
budget = 160
population = 20
acceptance = 0.5
{BASE}
[parameters.obs_factor]
low = 0.5
high = 4.0
log = true
[[targets]]
statistic = "mean"
column = "mean_t_obs"
value = {float(runs['mean_t_obs'].mean())!r}
sd = {se('mean_t_obs')!r}
[[targets]]
statistic = "mean"
column = "end_tick"
value = {float(runs['end_tick'].mean())!r}
sd = {se('end_tick')!r}
"""
    path = tmp_path / "c.toml"
    path.write_text(text)
    r = run_cli(path, tmp_path / "out", "--workers", "1")
    assert r.exit_code == 0, r.output
    s = ga.calibration(tmp_path / "out").summary["parameters"]["obs_factor"]
    assert s["q05"] <= truth <= s["q95"], s
    assert np.log10(s["q95"] / s["q05"]) < 0.5 * np.log10(4.0 / 0.5), s


def test_shipped_calibration_files_parse():
    files = sorted((ROOT / "sweeps").glob("calibrate_*.toml"))
    assert files
    for path in files:
        text = path.read_text()
        import tomllib
        spec = parse_calibration_spec(tomllib.loads(text), source=str(path), text=text)
        assert spec.n_runs > 0


def test_config_error_is_the_refusal_type():
    with pytest.raises(ConfigError, match="method must be one of"):
        spec_of(ABC.replace('"abc"', '"mcmc"'))
