"""The benchmark suite (``python -m benchmarks``): the per-tick baselines do the model's
work (so their timings are honest), and the quick mode runs end to end and renders its
tables. Timings are not checked."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from gammaswarm.params import make_params

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).parent))
from benchmarks.baselines import run_numpy, run_python  # noqa: E402
from benchmarks.suite import state_changes  # noqa: E402
from scenarios import SCENARIOS  # noqa: E402

# fast hazards so that a few thousand ticks hold many visits
FAST = dict(rates=[1 / 200, 1 / 100], prior_b=40.0, travel_ticks=10, init_wait_max=20, time_scale=10.0,
            c_diss=100.0, t_diss_max=50,
            termination="none", record_every=1000)
RUNNERS = {
    "numpy": lambda p, reps, ticks, **kw: run_numpy(p, reps=reps, ticks=ticks, **kw),
    "python": lambda p, reps, ticks, **kw: run_python(p, reps=reps, ticks=ticks, **kw),
}


@pytest.mark.parametrize("impl", sorted(RUNNERS))
def test_baseline_events_per_visit_are_poisson(impl):
    """A lone robot's events in a visit are Poisson(rate * t_obs): total within 4 sigma,
    and the variance-to-mean ratio near 1."""
    p = make_params(FAST, n_robots=1)
    st = RUNNERS[impl](p, 16, 30_000, seed=3, record_visits=True)
    log = st.visit_log
    assert len(log["n"]) > 300
    assert set(np.unique(log["area"])) == {0, 1}
    lam = np.asarray(p.rates)[log["area"]] * log["t_obs"]
    z = (log["n"].sum() - lam.sum()) / np.sqrt(lam.sum())
    assert abs(z) < 4, z
    dispersion = ((log["n"] - lam) ** 2).sum() / lam.sum()
    assert 0.8 < dispersion < 1.25, dispersion
    assert (log["t_obs"] >= 1).all()


@pytest.mark.parametrize("impl", sorted(RUNNERS))
def test_baseline_bookkeeping(impl):
    """Four transitions per completed visit (plus the unfinished trips); every event seen
    by the interarrival estimator is a sample."""
    p = make_params(FAST, n_robots=5)
    st = RUNNERS[impl](p, 4, 5_000, seed=1)
    v = int(st.visits.sum())
    assert v > 50
    assert 4 * v <= st.transitions <= 4 * v + 3 * st.reps * st.n_robots + st.reps * st.n_robots
    assert st.events_observed > 0
    assert int(st.samples.sum()) == st.events_observed
    assert st.state_changes == st.transitions + st.events_observed
    assert st.ticks == 5_000 and st.wall_s > 0


@pytest.mark.parametrize("impl", sorted(RUNNERS))
def test_baseline_decides_like_the_model(impl):
    """On the scaled-down easy scenario the reference twin always reaches the correct
    consensus; so must each baseline (belief, CI, opinion, vote and termination run)."""
    p = make_params(SCENARIOS["dmmd_easy"])
    st = RUNNERS[impl](p, 8, p.max_ticks, seed=1)
    assert (st.end_ticks < p.max_ticks).all()
    assert st.counts[p.correct_area] == 8 * p.n_robots


def test_numpy_naive_variant_does_the_same_run():
    """skip_idle only skips work on empty masks: same stream, same results."""
    p = make_params(FAST, n_robots=4, algorithm="dmmd_sharing")
    a = run_numpy(p, reps=3, ticks=3_000, seed=5)
    b = run_numpy(p, reps=3, ticks=3_000, seed=5, skip_idle=False)
    assert (a.transitions, a.events_observed) == (b.transitions, b.events_observed)
    assert (a.visits == b.visits).all() and (a.counts == b.counts).all()


def test_baselines_reject_the_non_bayesian_baseline():
    with pytest.raises(ValueError):
        run_numpy(make_params(algorithm="baseline"), reps=1, ticks=10)


def test_state_changes_estimate_and_exact_counter():
    runs = pd.DataFrame({"visits_0": [3, 4], "visits_1": [5, 6], "events_observed": [7, 8]})
    res = SimpleNamespace(runs=runs, meta={})
    assert state_changes(res) == 4 * 18 + 15
    res.runs = runs.assign(state_changes=[100, 200])
    assert state_changes(res) == 300


def _engine_available() -> bool:
    try:
        from gammaswarm.engine import run_batch  # noqa: F401
    except Exception:
        return False
    return True


@pytest.mark.skipif(not _engine_available(), reason="compiled engine not importable")
def test_quick_suite_runs_and_renders(tmp_path):
    """``python -m benchmarks --quick`` runs every measurement and writes its tables,
    results.json and the plot to --out, leaving benchmarks/RESULTS.md alone."""
    official = REPO / "benchmarks" / "RESULTS.md"
    before = official.stat().st_mtime_ns if official.exists() else None
    out = tmp_path / "RESULTS.md"
    proc = subprocess.run([sys.executable, "-m", "benchmarks", "--quick", "--out", str(out)], cwd=REPO,
                          capture_output=True, text=True, timeout=900,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = out.read_text()
    for heading in ("## Machine", "## Targets", "## Batch of each algorithm",
                    "## Fractional shapes: quintics against Halley", "## Paper grid",
                    "## Around the engine (`throughput`)", "## Scaling",
                    "## Compilation and cache", "## Per-tick baselines", "## Method"):
        assert heading in text, heading
    assert "| `dmmd` |" in text and "| numpy |" in text and "| python |" in text
    assert "Quick mode" in text
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["mode"] == "quick"
    m = data["measurements"]
    for name in ("batch", "quantile", "scaling", "compile", "baselines", "throughput"):
        assert m[name]["status"] == "ok", (name, m[name])
    assert m["paper"]["status"] in ("ok", "skipped"), m["paper"]
    assert set(m["scaling"]) >= {"reps", "robots", "ticks", "areas"}
    assert (tmp_path / "scaling.png").stat().st_size > 1000
    after = official.stat().st_mtime_ns if official.exists() else None
    assert after == before
