"""Buffer sizing in the engine: a repetition that takes more samples than the first
guess is rerun from its own seed with room, and gives the same tables."""

import pandas as pd

import gammaswarm as gs
import gammaswarm.engine as engine


def test_sample_overflow_rerun_gives_identical_tables(monkeypatch):
    p = gs.make_params(max_ticks=200_000, rates=[0.002, 0.001], prior_b=400, n_robots=8)
    roomy = gs.simulate(p, reps=6, seed=2, samples=True)
    monkeypatch.setattr(engine, "sample_capacity_guess", lambda params: 50)
    tight = gs.simulate(p, reps=6, seed=2, samples=True)
    assert len(roomy.samples) > 6 * 50  # every repetition overflowed the tight buffer
    pd.testing.assert_frame_equal(roomy.samples, tight.samples)
    pd.testing.assert_frame_equal(roomy.runs, tight.runs)
