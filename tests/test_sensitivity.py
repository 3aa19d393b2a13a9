"""`gammaswarm sensitivity` (issue 12): spec validation (one line, exit 2, nothing
written), the index computation against functions with known indices through the same
code path the datasets take, the noise between repetitions, and end-to-end runs
through the CLI with resume."""

from __future__ import annotations

import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from gammaswarm import analysis as ga
from gammaswarm.cli import _register_subcommands, app
from gammaswarm.params import ConfigError
from gammaswarm.sensitivity import analyze_runs, parse_sensitivity
from gammaswarm.sensitivity.indices import noise

from cli_support import one_line_exit_2

sys.path.insert(0, str(Path(__file__).parent))
from sweep_support import BASE, ROOT, tasks_on_disk  # noqa: E402

_register_subcommands()
runner = CliRunner()

# three real parameters whose ranges are only labels here: the analytic tests compute
# their outputs from the design's unit coordinates
THREE = """
[ranges]
obs_factor = [1.0, 4.0]
c_diss = [100.0, 1000.0]
share_weight = [0.1, 0.9]
"""


def spec_text(head: str, ranges: str = THREE, base: str = BASE) -> str:
    return head + base + ranges


def synthetic_runs(spec, f, sigma: float = 0.0, output: str = "end_tick", seed: int = 0) -> pd.DataFrame:
    """A runs table for ``spec``: each repetition of point p gives f(unit row) + N(0, sigma)."""
    rng = np.random.default_rng(seed)
    n = spec.n_points * len(spec.settings)
    y = np.tile(f(spec.unit), len(spec.settings))
    point = np.repeat(np.arange(n), spec.reps)
    rep = np.tile(np.arange(spec.reps), n)
    values = y[point] + sigma * rng.standard_normal(point.size)
    return pd.DataFrame({"point": point, "rep": rep, "reason": "consensus", output: values})


# ======================================================================= validation

GOOD = """
method = "sobol"
n = 4
reps = 2
max_ticks = 20000
outputs = ["accuracy", "end_tick"]
"""


@pytest.mark.parametrize("text, message", [
    (GOOD.replace('"sobol"', '"fast"'), "method must be one of sobol, morris; got 'fast'"),
    (GOOD.replace('method = "sobol"\n', ""), "method is missing"),
    (GOOD.replace("n = 4\n", ""), "n is missing: method sobol needs the base sample size N"),
    (GOOD.replace('"sobol"', '"morris"').replace("n = 4\n", ""), "n is missing: method morris needs"),
    (GOOD.replace("n = 4", "n = 6"), "n must be a power of 2 for sobol"),
    (GOOD.replace("reps = 2\n", ""), "reps is missing"),
    (GOOD.replace("reps = 2", "reps = 0"), "reps must be >= 1"),
    (GOOD + 'colour = "red"\n', "unknown key 'colour' in the sensitivity file; valid keys:"),
    (GOOD.replace('"end_tick"', '"end_tik"'), "outputs: unknown output 'end_tik'; valid outputs: end_tick"),
    (GOOD.replace('outputs = ["accuracy", "end_tick"]\n', ""), "outputs is missing"),
    (GOOD.replace('"end_tick"', '"accuracy"'), "outputs lists a column twice"),
    (GOOD.replace('"end_tick"', '"algorithm"'), "unknown output 'algorithm'"),
    (GOOD + "levels = 4\n", "levels applies to method morris only"),
    (GOOD.replace('"sobol"', '"morris"') + "second_order = true\n", "second_order applies to method sobol"),
    (GOOD.replace('"sobol"', '"morris"') + "levels = 3\n", "levels must be even"),
    (GOOD + "conf_level = 1.5\n", "conf_level must be a number in (0, 1)"),
    (GOOD + 'log = ["ci_level"]\n', "log: 'ci_level' has no range in [ranges]"),
])
def test_bad_top_level_is_refused(text, message):
    with pytest.raises(ConfigError) as e:
        parse_sensitivity(spec_text(text), source="s.toml")
    assert message in str(e.value)
    assert str(e.value).startswith("s.toml: ") and "\n" not in str(e.value)


@pytest.mark.parametrize("ranges, extra, message", [
    ("obs_factr = [1.0, 2.0]", "", "ranges: unknown parameter 'obs_factr'; valid parameters:"),
    ("obs_factor = [2.0, 2.0]", "", "ranges.obs_factor: empty range [2.0, 2.0]: lo must be < hi"),
    ("obs_factor = [3.0, 1.0]", "", "ranges.obs_factor: inverted range [3.0, 1.0]: lo must be < hi"),
    ("obs_factor = [1.0]", "", "ranges.obs_factor must be [lo, hi] with two finite numbers"),
    ("obs_factor = [1.0, inf]", "", "ranges.obs_factor must be [lo, hi] with two finite numbers"),
    ("obs_factor = [1.0, true]", "", "ranges.obs_factor must be [lo, hi]"),
    ("message_loss = [0.0, 0.5]", 'log = ["message_loss"]\n', "log: message_loss needs lo > 0 for a log scale, got 0.0"),
    ("c_diss = [-5.0, 50.0]", 'log = ["c_diss"]\n', "log: c_diss needs lo > 0 for a log scale, got -5.0"),
    ("prior_a = [0.0, 4.0]", "", "ranges.prior_a: lo = 0.0 is not a valid value: prior_a must be > 0"),
    ("ci_level = [0.5, 1.0]", "", "ranges.ci_level: hi = 1.0 is not a valid value: ci_level must be < 1"),
    ("warmup_samples = [1.5, 8]", "", "warmup_samples is an integer, so lo and hi must be integers"),
    ("diss_width = [0, 1]", "", "ranges.diss_width: only numeric parameters have ranges"),
    ("vote_adopt = [0, 1]", "", "ranges.vote_adopt: only numeric parameters have ranges"),
    ("n_robots = [2, 8]", "", "n_robots is fixed in [base] and varied in [ranges]; keep one"),
    ("algorithm = 1", "", "ranges.algorithm: only numeric parameters"),
])
def test_bad_ranges_are_refused(ranges, extra, message):
    text = GOOD + extra + BASE + "\n[ranges]\n" + ranges + "\n"
    with pytest.raises(ConfigError) as e:
        parse_sensitivity(text, source="s.toml")
    assert message in str(e.value)
    assert "\n" not in str(e.value)


def test_empty_ranges_grid_conflicts_and_bad_base():
    for text, message in [
        (GOOD + BASE, "ranges must be a non-empty table"),
        (GOOD + BASE + "\n[ranges]\n", "ranges must be a non-empty table"),
        (GOOD + BASE + '\n[grid]\nobs_factor = [1.0, 2.0]\n[ranges]\nobs_factor = [1.0, 3.0]\n',
         "obs_factor is in both [grid] and [ranges]"),
        (GOOD + BASE + '\n[grid]\nenv = []\n' + THREE, "grid.env is empty"),
        (GOOD + BASE.replace("n_robots = 5", "n_robots = -1") + THREE, "base: n_robots must be >= 1"),
        (GOOD + BASE + '\n[grid]\nalgorithm = ["dmmd", "magic"]\n' + THREE, "algorithm must be one of"),
    ]:
        with pytest.raises(ConfigError) as e:
            parse_sensitivity(text, source="s.toml")
        assert message in str(e.value), (message, str(e.value))


@pytest.mark.parametrize("name, text", [
    ("unknown_parameter", GOOD + BASE + "\n[ranges]\nobs_factr = [1.0, 2.0]\n"),
    ("empty_range", GOOD + BASE + "\n[ranges]\nobs_factor = [2.0, 2.0]\n"),
    ("inverted_range", GOOD + BASE + "\n[ranges]\nobs_factor = [3.0, 1.0]\n"),
    ("log_lo_zero", GOOD + 'log = ["message_loss"]\n' + BASE + "\n[ranges]\nmessage_loss = [0.0, 0.5]\n"),
    ("no_sample_size", GOOD.replace("n = 4\n", "") + BASE + THREE),
    ("unknown_output", GOOD.replace('"end_tick"', '"speed"') + BASE + THREE),
    ("malformed_toml", "method = sobol\n"),
])
def test_cli_refuses_bad_specs_before_anything_runs(name, text, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(text)
    out = tmp_path / "out"
    r = runner.invoke(app, ["sensitivity", str(path), "--out", str(out)])
    one_line_exit_2(r)
    assert not out.exists()


def test_design_sizes_and_mapping():
    spec = parse_sensitivity(spec_text(GOOD.replace("n = 4", "n = 8")
                                       + 'log = ["c_diss"]\n', THREE + "warmup_samples = [2, 5]\n"))
    d = 4
    assert spec.n_points == 8 * (d + 2) and spec.unit.shape == (spec.n_points, d)
    assert spec.n_runs == spec.n_points * 2 and len(spec.sweep.points) == spec.n_points
    c = np.array([v["c_diss"] for v in spec.values])
    np.testing.assert_allclose(np.log(c), np.log(100) + spec.unit[:, 1] * np.log(10), rtol=1e-12)
    w = np.array([v["warmup_samples"] for v in spec.values])
    np.testing.assert_array_equal(w, np.floor(2 + spec.unit[:, 3] * 4).astype(int))
    for v, p in zip(spec.values, spec.sweep.points):
        assert p.params.c_diss == v["c_diss"] and p.params.warmup_samples == v["warmup_samples"]
    second = parse_sensitivity(spec_text(GOOD.replace("n = 4", "n = 8") + "second_order = true\n"))
    assert second.n_points == 8 * (2 * 3 + 2)
    morris = parse_sensitivity(spec_text(GOOD.replace('"sobol"', '"morris"').replace("n = 4", "n = 5")))
    assert morris.n_points == 5 * (3 + 1)
    levels = np.array([0.0, 1 / 3, 2 / 3, 1.0])
    assert np.abs(morris.unit[:, :, None] - levels).min(axis=2).max() < 1e-12
    obs = np.array([v["obs_factor"] for v in morris.values])
    assert np.abs(obs[:, None] - [1.0, 2.0, 3.0, 4.0]).min(axis=1).max() < 1e-12
    assert obs.max() == 4.0            # u = 1 is the top of the range
    # a grid: one design per setting, settings outermost
    grid = parse_sensitivity(spec_text(GOOD, THREE.replace("[ranges]", '[grid]\nenv = ["easy", "difficult"]\n'
                                                                         '\n[ranges]'),
                                       base=BASE.replace("rates = [0.02, 0.01]\n", "")))
    assert len(grid.settings) == 2 and len(grid.sweep.points) == 2 * grid.n_points
    assert grid.sweep.points[grid.n_points].params.env == "difficult"
    assert grid.sweep.points[grid.n_points].overrides["obs_factor"] == grid.values[0]["obs_factor"]


@pytest.mark.parametrize("seed", [0, 7])
def test_a_morris_design_is_the_same_for_every_seed_whatever_the_global_generator(seed):
    """SALib up to 1.5.1 seeds NumPy's global generator only for a true seed: at seed 0,
    the default sample_seed, each draw was different and a rerun was refused as another
    sweep (gammaswarm seeds it itself: sensitivity/spec._draw)."""
    from gammaswarm.sensitivity.spec import _draw

    np.random.seed(3)
    after = np.random.random()
    np.random.seed(1)
    first = _draw("morris", 6, 3, False, 4, seed)
    np.random.seed(3)
    assert np.array_equal(first, _draw("morris", 6, 3, False, 4, seed))
    assert np.random.random() == after  # the caller's global generator is left as it was


# ================================================================ index computation

# Ishigami (a = 7, b = 0.1) on [-pi, pi]^3: S1 = (0.3139, 0.4424, 0), ST = (0.5576, 0.4424,
# 0.2437) (Saltelli et al., Global Sensitivity Analysis: The Primer, 2008).
ISHIGAMI_S1 = np.array([0.3139, 0.4424, 0.0])
ISHIGAMI_ST = np.array([0.5576, 0.4424, 0.2437])


def ishigami(u):
    x = -math.pi + 2 * math.pi * u
    return np.sin(x[:, 0]) + 7 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])


def test_sobol_indices_of_ishigami():
    """Through the dataset path (design, runs table, point means, SALib): with N = 2048
    base samples the 95% bootstrap half-widths are 0.02-0.06 (standard errors 0.01-0.03);
    the tolerance 0.06 is two or more of them (the seeds are fixed: measured errors are
    below 0.01), and the percentile intervals must hold the truth (within 0.02: they come
    from a skewed bootstrap distribution)."""
    spec = parse_sensitivity(spec_text(GOOD.replace("n = 4", "n = 2048").replace("reps = 2", "reps = 1")
                                       .replace('"accuracy", ', "")))
    res = analyze_runs(spec, synthetic_runs(spec, ishigami))
    t = res.indices.set_index("parameter").loc[spec.names]
    np.testing.assert_allclose(t["S1"], ISHIGAMI_S1, atol=0.06)
    np.testing.assert_allclose(t["ST"], ISHIGAMI_ST, atol=0.06)
    assert ((t["S1_lo"] - 0.02 <= ISHIGAMI_S1) & (ISHIGAMI_S1 <= t["S1_hi"] + 0.02)).all()
    assert ((t["ST_lo"] - 0.02 <= ISHIGAMI_ST) & (ISHIGAMI_ST <= t["ST_hi"] + 0.02)).all()
    assert (t["S1_conf"] > 0).all() and (t["S1_conf"] < 0.1).all()
    assert math.isnan(res.noise["noise_share"].iloc[0])        # one repetition: not measurable


def test_noise_share_and_denoised_indices_of_a_noisy_linear_model():
    """y = 4 u0 + 2 u1 + 0 u2 + N(0, 1) per run, 4 repetitions a point. Signal variance
    (16 + 4) / 12 = 5/3, noise in a point mean 1/4: eta = 0.25 / (5/3 + 0.25) = 0.1304;
    S = (0.8, 0.2, 0); the raw estimators give (1 - eta) S1 and (1 - eta) ST + eta.
    With 4096 x 5 points the variance estimates are within ~2% (so eta within 0.01);
    the Saltelli estimates' bootstrap standard errors are <= 0.018, the tolerance 0.04
    (0.05 for the denoised, divided by 1 - eta) is over two of them and half the shift
    (0.1) the noise causes, so a wrong denoising fails."""
    spec = parse_sensitivity(spec_text(GOOD.replace("n = 4", "n = 4096").replace("reps = 2", "reps = 4")
                                       .replace('"accuracy", ', "")))
    res = analyze_runs(spec, synthetic_runs(spec, lambda u: 4 * u[:, 0] + 2 * u[:, 1], sigma=1.0, seed=3))
    nz = res.noise.iloc[0]
    eta = 0.25 / (5 / 3 + 0.25)
    assert nz["noise_share"] == pytest.approx(eta, abs=0.01)
    assert nz["run_var"] == pytest.approx(1.0, rel=0.05)
    assert nz["noise_share_single_run"] == pytest.approx(1 / (5 / 3 + 1), abs=0.02)
    assert nz["reps_for_target"] in (11, 12, 13)       # ceil(0.95 / (0.05 * 5/3)) = 12
    t = res.indices.set_index("parameter").loc[spec.names]
    s = np.array([0.8, 0.2, 0.0])
    np.testing.assert_allclose(t["S1"], (1 - eta) * s, atol=0.04)
    np.testing.assert_allclose(t["ST"], (1 - eta) * s + eta, atol=0.04)
    np.testing.assert_allclose(t["S1_denoised"], s, atol=0.05)
    np.testing.assert_allclose(t["ST_denoised"], s, atol=0.05)
    assert any("repetitions would bring it to 5%" in n for n in res.notes)


def test_morris_effects_of_a_linear_model_are_its_slopes():
    """Every elementary effect of y = 4 u0 - 2 u1 is its slope per whole range, exactly:
    mu* = (4, 2, 0), mu = (4, -2, 0), sigma = 0."""
    spec = parse_sensitivity(spec_text(GOOD.replace('"sobol"', '"morris"').replace("n = 4", "n = 20")
                                       .replace("reps = 2", "reps = 3").replace('"accuracy", ', "")))
    res = analyze_runs(spec, synthetic_runs(spec, lambda u: 4 * u[:, 0] - 2 * u[:, 1]))
    t = res.indices.set_index("parameter").loc[spec.names]
    np.testing.assert_allclose(t["mu_star"], [4, 2, 0], atol=1e-9)
    np.testing.assert_allclose(t["mu"], [4, -2, 0], atol=1e-9)
    np.testing.assert_allclose(t["sigma"], [0, 0, 0], atol=1e-9)
    assert (t["ee_noise_sd"] < 1e-12).all()       # identical repetitions: no noise


def test_noise_of_known_spread():
    """Points with means 0..99 (variance 841.7) and runs N(0, 4): eta = (4/8) / 841.7."""
    rng = np.random.default_rng(1)
    v = np.arange(100.0)[:, None] + 2.0 * rng.standard_normal((100, 8))
    nz = noise(v)
    assert nz["run_var"] == pytest.approx(4.0, rel=0.1)
    assert nz["noise_share"] == pytest.approx(0.5 / np.var(np.arange(100.0), ddof=1), rel=0.15)
    v[3, 2] = np.nan
    assert noise(v)["missing_runs"] == 1


def test_constant_and_missing_outputs_are_skipped_with_a_note():
    spec = parse_sensitivity(spec_text(GOOD))
    runs = synthetic_runs(spec, lambda u: np.zeros(len(u)), output="accuracy")
    runs["end_tick"] = np.nan
    res = analyze_runs(spec, runs)
    # a constant output's indices are undefined (NaN rows), a missing one is left out
    assert list(res.indices["output"]) == ["accuracy"] * len(spec.names)
    assert res.indices[["S1", "ST"]].isna().all().all()
    assert list(res.noise["skipped"].str.split(" ").str[0]) == ["constant", str(spec.n_points)]
    assert len(res.notes) == 2 and "undefined (NaN)" in res.notes[0]


# ===================================================================== end to end

SMALL = """
description = "tiny"
method = "{method}"
n = {n}
reps = 3
seed = 5
block = 2
max_ticks = 30000
outputs = ["accuracy", "end_tick", "events_observed", "timeout"]
log = ["c_diss"]
""" + BASE + """
[ranges]
obs_factor = [1.0, 3.0]
c_diss = [50.0, 2000.0]
"""


def run_cli(spec_path, out, *extra):
    return runner.invoke(app, ["sensitivity", str(spec_path), "--out", str(out), "--quiet", *extra])


@pytest.mark.parametrize("method, n", [("sobol", 4), ("morris", 4)])
def test_end_to_end_through_the_cli(method, n, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SMALL.format(method=method, n=n))
    out = tmp_path / "out"
    r = run_cli(path, out, "--workers", "1")
    assert r.exit_code == 0, r.output
    assert ("S1 / ST" if method == "sobol" else "mu* / sigma") in r.output
    res_dir = out / "sensitivity"
    for name in ("indices", "noise", "point_means"):
        assert (res_dir / f"{name}.parquet").exists() and (res_dir / f"{name}.csv").exists()
    png = res_dir / ("sobol_base.png" if method == "sobol" else "morris_base.png")
    assert png.stat().st_size > 5000
    indices = pd.read_parquet(res_dir / "indices.parquet")
    outputs = set(indices["output"])
    assert outputs <= {"accuracy", "end_tick", "events_observed", "timeout"} and "end_tick" in outputs
    assert set(indices["parameter"]) == {"obs_factor", "c_diss"}
    runs = pd.read_parquet(out / "runs")
    d = 2
    points = n * (d + 2) if method == "sobol" else n * (d + 1)
    assert len(runs) == points * 3 and runs["point"].nunique() == points
    means = pd.read_parquet(res_dir / "point_means.parquet")
    got = runs.groupby("point")["end_tick"].mean().sort_index().to_numpy()
    np.testing.assert_allclose(means.sort_values("point")["end_tick"].to_numpy(), got)
    np.testing.assert_array_equal(means.sort_values("point")["c_diss"].to_numpy(),
                                  runs.groupby("point")["c_diss"].first().sort_index().to_numpy())
    # the notebook entry point computes the same tables from the dataset
    nb = ga.sensitivity(out)
    pd.testing.assert_frame_equal(nb.indices.reset_index(drop=True), indices, check_dtype=False)


def test_resume_after_interruption_gives_the_same_study(tmp_path, monkeypatch):
    """Delete what an interruption would not have written (half of the tasks, the
    analysis) and run the same command again: only those tasks run, and the runs and
    indices equal the uninterrupted study's."""
    path = tmp_path / "s.toml"
    path.write_text(SMALL.format(method="sobol", n=4))
    out = tmp_path / "out"
    with monkeypatch.context() as m:  # a file per task, so that half of them can be deleted
        m.setattr("gammaswarm.sweep.dataset.BLOCK_TASK_BYTES", 0)
        assert run_cli(path, out, "--workers", "2").exit_code == 0
    runs_before = pd.read_parquet(out / "runs").sort_values("run_id").reset_index(drop=True)
    indices_before = pd.read_parquet(out / "sensitivity" / "indices.parquet")
    files = sorted((out / "runs").glob("*.parquet"))
    for f in files[::2]:
        f.unlink()
    kept = len(tasks_on_disk(out))  # small tasks are written in blocks of tasks
    shutil.rmtree(out / "sensitivity")
    (out / "sensitivity.toml").unlink()
    r = run_cli(path, out, "--workers", "1", "--block", "3")
    assert r.exit_code == 0, r.output
    assert 0 < kept and f"({kept} already done)" in r.output
    runs_after = pd.read_parquet(out / "runs").sort_values("run_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(runs_after, runs_before)
    pd.testing.assert_frame_equal(pd.read_parquet(out / "sensitivity" / "indices.parquet"), indices_before)
    # another analysis of the same runs (outputs changed) runs nothing and replaces the results
    path.write_text(SMALL.format(method="sobol", n=4).replace(', "events_observed", "timeout"', ""))
    r = run_cli(path, out)
    assert r.exit_code == 0 and "all done already" in r.output, r.output
    assert set(pd.read_parquet(out / "sensitivity" / "indices.parquet")["output"]) <= {"accuracy", "end_tick"}
    # a different design is refused in this directory, and nothing is touched
    path.write_text(SMALL.format(method="sobol", n=8))
    r = run_cli(path, out)
    assert r.exit_code == 2 and "holds a different sweep" in r.output, r.output
    assert len(pd.read_parquet(out / "runs")) == len(runs_before)


def test_shipped_sensitivity_files_parse():
    for path in sorted((ROOT / "sweeps").glob("sensitivity*.toml")):
        spec = parse_sensitivity(path.read_text(), source=str(path))
        assert spec.n_runs > 0


def test_dask_scheduler_gives_the_same_study(tmp_path):
    """--scheduler local (a LocalCluster; the parent writes the tasks' files) gives the
    runs and indices of local processes."""
    path = tmp_path / "s.toml"
    path.write_text(SMALL.format(method="morris", n=3))
    a, b = tmp_path / "local", tmp_path / "dask"
    assert run_cli(path, a, "--workers", "1").exit_code == 0
    r = run_cli(path, b, "--scheduler", "local", "--workers", "1")
    assert r.exit_code == 0, r.output
    key = ["run_id"]
    pd.testing.assert_frame_equal(pd.read_parquet(a / "runs").sort_values(key).reset_index(drop=True),
                                  pd.read_parquet(b / "runs").sort_values(key).reset_index(drop=True))
    pd.testing.assert_frame_equal(pd.read_parquet(a / "sensitivity" / "indices.parquet"),
                                  pd.read_parquet(b / "sensitivity" / "indices.parquet"))
