"""``gammaswarm animate`` (issue 25): a run drawn as the paper's arena, as GIF or MP4.

What is held: each robot is drawn where its state says (in the nest disc, on its way at the
fraction of travel_ticks gone, inside its area); the strip's fractions are the runs
table's at the end; a GIF has one frame per frame tick and shows robots moving; a run
from options and the same run read back from a dataset make the same movie; every bad
option is one line, exit 2, and nothing is written.
"""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd
import pytest
from PIL import Image
from typer.testing import CliRunner

import gammaswarm as gs
from gammaswarm.animate import movie
from gammaswarm.cli import _register_subcommands, app

from cli_support import one_line_exit_2

_register_subcommands()
runner = CliRunner()

FAST = dict(rates=[0.02, 0.01], prior_b=40, travel_ticks=50, time_scale=10, t_diss_max=30,
            n_robots=8, record_every=1000)
SETS = [f"--set={k}={v}" for k, v in FAST.items() if k != "rates"] + ["--set", "rates=[0.02,0.01]"]
RUN = ["--max-ticks", "6000", "--termination", "none", *SETS]


def animate(*args):
    return runner.invoke(app, ["animate", *args])


def frames(path) -> list[np.ndarray]:
    im = Image.open(path)
    out = []
    for f in range(im.n_frames):
        im.seek(f)
        out.append(np.asarray(im.convert("RGB")))
    return out


@pytest.fixture(scope="module")
def small_movie():
    p = gs.make_params(FAST | dict(max_ticks=6000, termination="none"))
    return movie.movie_from_run(p, seed=3)


def test_robots_are_placed_by_their_state(small_movie):
    m = small_movie
    ticks = movie.frame_ticks(m.end_tick, fps=10, ticks_per_frame=10)
    st = movie.robot_frames(m, ticks)
    geo = movie.arena(m.n_areas)
    nest_xy, area_xy, lane = movie.spots(m.n_robots, m.n_areas, geo)
    seen = set()
    for f in range(len(ticks)):
        xy = movie.positions(st, f, geo, nest_xy, area_xy, lane, m.travel_ticks, int(ticks[f]))
        for i in range(m.n_robots):
            ph, k = st["phase"][f, i], st["area"][f, i]
            seen.add(int(ph))
            if ph == movie.NESTING:
                assert np.hypot(*xy[i]) <= movie.NEST_R
            elif ph == movie.MEASURING:
                assert (np.abs(xy[i] - geo.centre[k]) <= geo.half[k]).all()
            else:  # on the way: between the nest's door and the area's, at the fraction gone
                gone = (ticks[f] - st["since"][f, i]) / m.travel_ticks
                s = gone if ph == movie.LEAVING else 1 - gone
                want = geo.door_nest[k] + s * (geo.door_area[k] - geo.door_nest[k]) + lane[i] * geo.perp[k]
                assert np.allclose(xy[i], want)
                assert 0 <= gone <= 1
    assert seen == {movie.NESTING, movie.LEAVING, movie.MEASURING, movie.RETURNING}


def test_strip_fractions_end_at_the_runs_table(small_movie):
    p = gs.make_params(FAST | dict(max_ticks=6000, termination="none"))
    res = gs.simulate(p, reps=1, seed=3)
    ticks = movie.frame_ticks(small_movie.end_tick, fps=10, ticks_per_frame=100)
    frac = movie.opinion_fractions(movie.robot_frames(small_movie, ticks), 2)
    row = res.runs.iloc[0]
    assert frac[-1] == pytest.approx([row.frac_0, row.frac_1, row.frac_undecided])
    assert frac[0] == pytest.approx([0, 0, 1])  # every run starts undecided


def test_flashes_mark_the_frames_with_events(small_movie):
    ticks = movie.frame_ticks(small_movie.end_tick, fps=10, ticks_per_frame=100)
    fl = movie.event_flashes(small_movie, ticks)
    ev = small_movie.trace[small_movie.trace.phase == "event"]
    for k in range(2):
        frames_with = set(np.searchsorted(ticks, ev.tick[ev.area == k].to_numpy(), side="left"))
        assert {f for f in range(len(ticks)) if fl[f, k] == 1.0} == frames_with
    assert len(ev) > 20


def test_gif_from_options_shows_moving_robots(tmp_path):
    out = tmp_path / "m.gif"
    r = animate(*RUN, "--seed", "3", "--out", str(out), "--ticks-per-frame", "25", "--fps", "20")
    assert r.exit_code == 0, r.output
    assert "wrote" in r.output and "241 frames" in r.output
    fr = frames(out)
    assert len(fr) == 241 and fr[0].shape == (448, 576, 3)
    changed = sum(not np.array_equal(a, b) for a, b in zip(fr[:-1], fr[1:]))
    assert changed > 100  # robots move from frame to frame
    assert not list(tmp_path.glob(".tmp-*"))


def test_dataset_run_makes_the_same_movie(tmp_path):
    d = tmp_path / "d"
    r = runner.invoke(app, ["run", "--reps", "2", "--seed", "3", *RUN, "--trace", "--out", str(d), "--quiet"])
    assert r.exit_code == 0, r.output
    a, b = tmp_path / "a.gif", tmp_path / "b.gif"
    assert animate(str(d), "--run-id", "p00000r000001", "--out", str(a), "--duration", "2").exit_code == 0
    r = animate(*RUN, "--seed", "3", "--rep", "1", "--out", str(b), "--duration", "2")
    assert r.exit_code == 0, r.output
    fa, fb = frames(a), frames(b)
    assert len(fa) == len(fb) == 30  # 2 s at 15 fps
    assert all(np.array_equal(x, y) for x, y in zip(fa, fb))


def test_three_areas_are_placed_around_the_nest(tmp_path):
    geo = movie.arena(3)
    ang = np.degrees(np.arctan2(geo.centre[:, 1], geo.centre[:, 0]))
    assert ang[0] == pytest.approx(180) and np.allclose(np.hypot(*geo.centre.T), 3.3)
    out = tmp_path / "k3.gif"
    r = animate("--max-ticks", "3000", "--termination", "none", *SETS, "--set", "rates=[0.02,0.01,0.03]",
                "--out", str(out), "--duration", "1", "--quiet")
    assert r.exit_code == 0, r.output
    assert r.output == ""
    assert Image.open(out).n_frames == 15


def test_mp4(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "m.mp4"
    r = animate(*RUN, "--out", str(out), "--duration", "1", "--fps", "10")
    assert r.exit_code == 0, r.output
    head = out.read_bytes()[:12]
    assert head[4:8] == b"ftyp" and out.stat().st_size > 2000


@pytest.mark.parametrize("args, needles", [
    (["--out", "x.avi"], ["unknown suffix '.avi'", ".gif or .mp4"]),
    (["--out", "x"], ["unknown suffix"]),
    (["--out", ""], ["--out is empty"]),
    (["--out", "/proc/x.gif"], ["cannot write"]),
    (["--out", "m.gif", "--ticks-per-frame", "5", "--duration", "3"], ["not both"]),
    (["--out", "m.gif", "--fps", "0"], ["--fps must be"]),
    (["--out", "m.gif", "--set", "n_robots=1000", "--max-ticks", "100000000"],
     ["trace limit of 10,000,000 rows"]),
    (["--out", "m.gif", "--run-id", "p00000r000000"], ["give DIR too"]),
    (["--out", "m.gif", "--set", "bogus=1"], ["unknown parameter 'bogus'"]),
    (["--out", "m.gif", "--ticks-per-frame", "1"], ["frames, more than"]),
])
def test_bad_options_are_one_line_exit_2(args, needles, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_line_exit_2(animate(*args), *needles)
    assert list(tmp_path.iterdir()) == []


def test_unwritable_output_directory(tmp_path):
    (tmp_path / "file").write_text("x")
    one_line_exit_2(animate(*RUN, "--out", str(tmp_path / "file" / "m.gif")), "cannot write")


def test_mp4_without_the_video_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    one_line_exit_2(animate(*RUN, "--out", str(tmp_path / "m.mp4")), 'pip install "gammaswarm[video]"')
    assert not (tmp_path / "m.mp4").exists()


def test_bad_datasets(tmp_path):
    d = tmp_path / "d"
    r = runner.invoke(app, ["run", "--reps", "1", *RUN, "--out", str(d), "--quiet"])
    assert r.exit_code == 0, r.output
    one_line_exit_2(animate(str(d), "--out", str(tmp_path / "m.gif")), "has no trace/ table", "--trace")
    one_line_exit_2(animate(str(tmp_path), "--out", str(tmp_path / "m.gif")), "not a gammaswarm dataset")
    t = tmp_path / "t"
    assert runner.invoke(app, ["run", "--reps", "1", *RUN, "--trace", "--out", str(t), "--quiet"]).exit_code == 0
    one_line_exit_2(animate(str(t), "--run-id", "nope", "--out", str(tmp_path / "m.gif")),
                    "'nope' is not in", "p00000r000000")
    one_line_exit_2(animate(str(t), "--algorithm", "dmmd", "--out", str(tmp_path / "m.gif")), "only --run-id")
    assert not (tmp_path / "m.gif").exists()


def test_a_long_run_has_few_frames(small_movie):
    ticks = movie.frame_ticks(10_000_000, fps=15)
    assert len(ticks) == 301 or len(ticks) == 300
    assert ticks[0] == 0 and ticks[-1] == 10_000_000
    assert pd.Series(np.diff(ticks)).iloc[:-1].nunique() == 1
