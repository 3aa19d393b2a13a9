"""A first run on a fresh Numba cache is announced on a terminal (clitools.compile_note),
and never once the run loop is compiled."""

import os
import subprocess
import sys

import gammaswarm as gs
from gammaswarm import clitools


def test_no_note_once_the_run_loop_is_compiled():
    gs.simulate(algorithm="dmmd", reps=1, max_ticks=100)
    assert clitools.compile_note() is None


def test_a_fresh_cache_gets_the_note(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "fresh-cache"))
    code = "from gammaswarm.clitools import compile_note; print(compile_note())"
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == clitools.COMPILE_NOTE, r.stderr


def test_a_later_process_knows_the_loop_is_cached():
    """The marker beside Numba's cache (engine._mark_cached) tells a new process that the
    loop of a run is compiled there: no note for it, the note for a loop never run."""
    gs.simulate(algorithm="baseline", reps=1, max_ticks=100)
    code = ("from gammaswarm.clitools import compile_note; from gammaswarm.engine import loop_key; "
            "from gammaswarm.params import make_params; "
            "print(compile_note([loop_key(make_params(algorithm='baseline'))]), "
            "compile_note([(9, True, True), loop_key(make_params(algorithm='baseline'))]) is not None)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    cached, other = r.stdout.split()
    assert cached == "None"
    assert other == "True"  # no loop has key (9, ...): one missing loop is enough for the note
