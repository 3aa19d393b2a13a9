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
