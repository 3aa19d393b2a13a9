"""Sweep files: parsing, designs, and every bad input refused in one line, exit 2,
nothing written (issue 3, part 1)."""

from __future__ import annotations

import itertools
import math
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gammaswarm.params import ENVIRONMENTS, ConfigError
from gammaswarm.sweep import load_spec, parse_spec
from gammaswarm.sweep.dataset import plan_tasks

sys.path.insert(0, str(Path(__file__).parent))
from sweep_support import BASE, MIXED, ROOT, write  # noqa: E402


def test_paper_spec_is_the_papers_grid():
    spec = load_spec(ROOT / "sweeps" / "paper.toml")
    assert len(spec.points) == 16
    assert spec.reps == 64 and spec.n_runs == 1024
    cells = {(p.params.algorithm, p.params.env, p.params.termination) for p in spec.points}
    assert cells == set(itertools.product(
        ["dmmd", "dmmd_sharing", "dmmd_high_prior", "baseline"], ["easy", "difficult"],
        ["consensus", "opinion"]))
    for p in spec.points:
        assert p.params.n_robots == 50 and p.params.max_ticks == 10**7
        assert p.params.rates == ENVIRONMENTS[p.params.env]
        assert p.params.prior_b == (80000.0 if p.params.algorithm == "dmmd_high_prior" else 4000.0)
    assert spec.design_keys == ("algorithm", "env", "termination")


def test_smoke_spec_parses():
    spec = load_spec(ROOT / "sweeps" / "smoke.toml")
    assert len(spec.points) == 8 and spec.n_runs == 32


def test_grid_crossed_with_lhs():
    text = BASE + """
[grid]
algorithm = ["dmmd", "dmmd_sharing"]
[sample]
method = "lhs"
n = 8
seed = 5
log = ["prior_b"]
[sample.ranges]
prior_b = [10.0, 1000.0]
n_robots = [3, 10]
"""
    spec = parse_spec(tomllib.loads(text))
    assert len(spec.points) == 16
    assert spec.design_keys == ("algorithm", "prior_b", "n_robots")
    first, second = spec.points[:8], spec.points[8:]
    assert {p.params.algorithm for p in first} == {"dmmd"}
    assert {p.params.algorithm for p in second} == {"dmmd_sharing"}
    # the same LHS points under each grid value, in the same order
    assert [p.overrides["prior_b"] for p in first] == [p.overrides["prior_b"] for p in second]
    # Latin hypercube: one point in each of the 8 strata of every dimension
    b = np.array([p.params.prior_b for p in first])
    u = (np.log(b) - math.log(10.0)) / (math.log(1000.0) - math.log(10.0))
    assert sorted(np.floor(u * 8).astype(int)) == list(range(8))
    assert sorted(p.params.n_robots for p in first) == list(range(3, 11))  # 8 integers, once each
    assert all(isinstance(p.params.n_robots, int) for p in first)
    # base parameters the design does not vary stay as given
    assert {p.params.travel_ticks for p in spec.points} == {5}


@pytest.mark.parametrize("method,n", [("random", 5), ("sobol", 8), ("lhs", 3)])
def test_samplers_stay_in_range_and_follow_their_seed(method, n):
    def points(seed):
        text = BASE + f"""
[sample]
method = "{method}"
n = {n}
seed = {seed}
[sample.ranges]
obs_factor = [1.0, 4.0]
warmup_samples = [0, 3]
"""
        return [p.overrides for p in parse_spec(tomllib.loads(text)).points]

    a = points(1)
    assert len(a) == n and a == points(1) and a != points(2)
    assert all(1.0 <= p["obs_factor"] <= 4.0 and p["warmup_samples"] in range(4) for p in a)


def test_points_cross_grid_order_and_overrides(tmp_path):
    spec = load_spec(write(tmp_path, MIXED))
    labels = [(p.params.algorithm, p.params.termination, p.params.n_areas) for p in spec.points]
    assert labels == [("dmmd", "consensus", 2), ("dmmd", "opinion", 3),
                      ("baseline", "consensus", 2), ("baseline", "opinion", 3)]
    assert spec.max_areas == 3


def test_no_design_is_the_base_alone():
    spec = parse_spec({"reps": 3, "base": {"n_robots": 7}})
    assert len(spec.points) == 1 and spec.points[0].params.n_robots == 7 and spec.design_keys == ()


def test_spec_as_run_parses_back_to_the_same_identity(tmp_path):
    for path in (ROOT / "sweeps" / "paper.toml", ROOT / "sweeps" / "smoke.toml",
                 write(tmp_path, MIXED)):
        spec = load_spec(path)
        again = load_spec(write(tmp_path, spec.to_toml(), "again.toml"))
        assert again.hash == spec.hash
        assert [p.params for p in again.points] == [p.params for p in spec.points]


def test_identity_ignores_block_but_not_seed_or_reps():
    data = tomllib.loads(MIXED)
    h = parse_spec(data).hash
    assert parse_spec(data | {"block": 1}).hash == h
    assert parse_spec(data).with_block(2).hash == h
    assert parse_spec(data | {"seed": 4}).hash != h
    assert parse_spec(data | {"reps": 7}).hash != h


def test_tasks_cover_every_repetition_once():
    spec = parse_spec(tomllib.loads(MIXED)).with_block(4)
    tasks = plan_tasks(spec)
    assert [(t.point, t.first_rep, t.reps) for t in tasks[:2]] == [(0, 0, 4), (0, 4, 2)]
    assert sum(t.reps for t in tasks) == spec.n_runs
    # resuming with reps 1..2 of point 0 done plans around them
    resumed = plan_tasks(spec, {0: {1, 2}})
    assert [(t.first_rep, t.reps) for t in resumed if t.point == 0] == [(0, 1), (3, 3)]


# --- bad input -------------------------------------------------------------------

BAD = {
    "malformed TOML": ("reps = [\n", "invalid TOML"),
    "unknown top-level key": ("reps = 2\nrepetitions = 3\n", "unknown key 'repetitions'.*valid keys: description, base"),
    "unknown parameter in base": ("[base]\nn_robot = 5\n", "base: unknown parameter 'n_robot'; valid parameters: algorithm"),
    "unknown parameter in grid": ("[grid]\npriorb = [1.0]\n", "grid: unknown parameter 'priorb'"),
    "unknown parameter in points": ("[[points]]\nfoo = 1\n", r"points\[0\]: unknown parameter 'foo'"),
    "unknown sample key": ("[sample]\nmethod = 'lhs'\nn = 2\nsamples = 3\n[sample.ranges]\nprior_b = [1.0, 2.0]\n",
                           "unknown key 'samples' in \\[sample\\]; valid keys: method"),
    "reps not an integer": ('reps = "many"\n', "reps must be an integer"),
    "reps below one": ("reps = 0\n", "reps must be >= 1"),
    "negative seed": ("seed = -1\n", "seed must be >= 0"),
    "bad block": ("block = 0\n", "block must be >= 1"),
    "bad record": ('record = ["timeseries", "histograms"]\n', "record: unknown table 'histograms'"),
    "bad engine": ('engine = "gpu"\n', "engine must be one of"),
    "max_ticks twice": ("max_ticks = 10\n[base]\nmax_ticks = 20\n", "max_ticks is given both"),
    "bad base value": ("[base]\nn_robots = 0\n", "base: n_robots must be >= 1"),
    "bad base type": ('[base]\nprior_b = "big"\n', "base: prior_b must be a number"),
    "empty grid": ("[grid]\n", "grid is empty"),
    "empty grid list": ("[grid]\nalgorithm = []\n", "grid.algorithm is empty"),
    "grid value not a list": ('[grid]\nalgorithm = "dmmd"\n', "grid.algorithm must be a list"),
    "grid rates not lists": ("[grid]\nrates = [0.1, 0.2]\n", "grid.rates must be a list of rate lists"),
    "bad grid value": ('[grid]\nalgorithm = ["dmmd", "magic"]\n', r"design point 1 \(algorithm=magic\): algorithm must be one of"),
    "grid value out of range": ("[grid]\nmessage_loss = [0.0, 1.5]\n", "design point 1.*message_loss must be < 1"),
    "empty points": ("points = []\n", "points is empty"),
    "points not tables": ("points = [1, 2]\n", "points must be an array of tables"),
    "bad sample method": ("[sample]\nmethod = 'grid'\nn = 2\n", "sample.method must be one of random, lhs, sobol"),
    "sample without n": ("[sample]\nmethod = 'lhs'\n[sample.ranges]\nprior_b = [1.0, 2.0]\n", "sample.n is missing"),
    "sobol n not a power of 2": ("[sample]\nmethod = 'sobol'\nn = 6\n[sample.ranges]\nprior_b = [1.0, 2.0]\n", "power of 2"),
    "sample without ranges": ("[sample]\nmethod = 'lhs'\nn = 2\n", "sample.ranges must be a non-empty table"),
    "inverted range": ("[sample]\nmethod = 'lhs'\nn = 2\n[sample.ranges]\nprior_b = [5.0, 1.0]\n", "lo must be < hi"),
    "range not a pair": ("[sample]\nmethod = 'lhs'\nn = 2\n[sample.ranges]\nprior_b = [1.0]\n", r"must be \[lo, hi\]"),
    "non-numeric range": ("[sample]\nmethod = 'lhs'\nn = 2\n[sample.ranges]\nalgorithm = [1, 2]\n", "only numeric parameters"),
    "fractional int range": ("[sample]\nmethod = 'lhs'\nn = 2\n[sample.ranges]\nn_robots = [1.5, 4]\n", "must be integers"),
    "log of non-positive": ("[sample]\nmethod = 'lhs'\nn = 2\nlog = ['warmup_samples']\n[sample.ranges]\nwarmup_samples = [0, 4]\n", "lo > 0"),
    "log without range": ("[sample]\nmethod = 'lhs'\nn = 2\nlog = ['c_diss']\n[sample.ranges]\nprior_b = [1.0, 2.0]\n", "has no range"),
    "sampled value out of range": ("[sample]\nmethod = 'lhs'\nn = 4\n[sample.ranges]\nn_robots = [0, 3]\n", "sample.ranges.n_robots: lo = 0 is not a valid value: n_robots must be >= 1"),
    "parameter varied twice": ("[grid]\nprior_b = [1.0, 2.0]\n[[points]]\nprior_b = 3.0\n", "prior_b is varied by both grid and points"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_spec_is_a_config_error(tmp_path, case):
    text, message = BAD[case]
    with pytest.raises(ConfigError, match=message):
        load_spec(write(tmp_path, text))


@pytest.fixture(scope="module")
def cli():
    from gammaswarm.cli import _register_subcommands, app
    _register_subcommands()
    runner = CliRunner()
    return lambda *args: runner.invoke(app, [str(a) for a in args])


@pytest.mark.parametrize("case", list(BAD) + ["missing file"])
def test_bad_spec_on_the_command_line(tmp_path, cli, case):
    path = write(tmp_path, BAD[case][0]) if case in BAD else tmp_path / "nowhere.toml"
    out = tmp_path / "out"
    result = cli("sweep", path, "--out", out)
    assert result.exit_code == 2
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1
    assert "Traceback" not in result.output
    assert not out.exists()


def test_bad_options_and_output_on_the_command_line(tmp_path, cli):
    spec = write(tmp_path, "reps = 1\n" + BASE)
    for args, message in ((["--workers", "0"], "--workers must be >= 1"),
                          (["--block", "0"], "block must be >= 1")):
        result = cli("sweep", spec, "--out", tmp_path / "out", *args)
        assert result.exit_code == 2 and message in result.stderr
    a_file = write(tmp_path, "x", "not_a_dir")
    result = cli("sweep", spec, "--out", a_file)
    assert result.exit_code == 2 and "not a directory" in result.stderr
    foreign = tmp_path / "foreign"
    (foreign / "runs").mkdir(parents=True)
    result = cli("sweep", spec, "--out", foreign)
    assert result.exit_code == 2 and "does not hold this sweep" in result.stderr
    assert list(foreign.iterdir()) == [foreign / "runs"]


def test_dry_run_lists_points_and_writes_nothing(tmp_path, cli):
    out = tmp_path / "out"
    result = cli("sweep", ROOT / "sweeps" / "paper.toml", "--out", out, "--dry-run")
    assert result.exit_code == 0, result.output
    assert "16 design points" in result.stdout and "dmmd_high_prior" in result.stdout
    assert not out.exists()
    assert "memory: a repetition needs up to" in result.stdout


def test_a_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + ("reps = 2\n" + BASE).encode())
    assert load_spec(path).reps == 2


def test_design_points_are_built_on_demand(tmp_path):
    """A large design is validated and hashed in one pass without holding its points: the
    index arithmetic gives the same points, in the same order, as the full product."""
    import tracemalloc
    from gammaswarm.sweep.dataset import count_tasks, iter_tasks
    grid = {"prior_b": [float(i + 1) for i in range(100)], "c_diss": [float(i + 1) for i in range(100)]}
    tracemalloc.start()
    spec = parse_spec({"reps": 3, "block": 2, "grid": grid, "base": {"n_robots": 5}})
    n_tasks = count_tasks(spec)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert len(spec.points) == 10_000 and n_tasks == 20_000
    # the points held as Params (as before) take ~19 MB; built on demand, a few KB
    assert peak < 2**20, f"{peak / 2**20:.1f} MB"
    combos = list(itertools.product(grid["prior_b"], grid["c_diss"]))
    for i in (0, 1, 99, 100, 1_234, 9_999):
        p = spec.points[i]
        assert (p.params.prior_b, p.params.c_diss) == combos[i] and p.index == i
    assert [p.index for p in spec.points[-3:]] == [9_997, 9_998, 9_999]
    first = next(iter_tasks(spec))
    assert (first.point, first.first_rep, first.reps) == (0, 0, 2)


def test_a_plan_of_a_billion_repetitions_stays_lazy(tmp_path, cli):
    import time
    import tracemalloc
    from gammaswarm.sweep.dataset import count_tasks, iter_tasks
    t0 = time.perf_counter()
    tracemalloc.start()
    spec = parse_spec({"reps": 10**9, "base": {"n_robots": 5}})
    assert count_tasks(spec) == 10**9 // 64 and count_tasks(spec, {0: [(0, 640)]}) == 10**9 // 64 - 10
    tasks = iter_tasks(spec, {0: [(64, 128)]})
    assert [(t.first_rep, t.reps) for t in itertools.islice(tasks, 3)] == [(0, 64), (128, 64), (192, 64)]
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 5 * 2**20 and time.perf_counter() - t0 < 5
    result = cli("sweep", write(tmp_path, "reps = 1_000_000_000\n" + BASE), "--out", tmp_path / "o",
                 "--dry-run")
    assert result.exit_code == 0 and "in 15625000 tasks" in result.stdout, result.output
