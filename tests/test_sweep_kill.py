"""A sweep killed with SIGKILL mid-way and run again equals an uninterrupted sweep
(issue 3, part 6). The sweep runs as ``python -m gammaswarm sweep`` in its own process
group; the whole group (command and worker processes) is killed, as in a crash."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from gammaswarm.sweep import load_spec, run_sweep

sys.path.insert(0, str(Path(__file__).parent))
from sweep_support import BASE, sorted_table, tasks_on_disk, write  # noqa: E402

# 48 tasks of ~50 ms each: long enough to be killed in the middle.
SPEC = """
reps = 12
seed = 11
block = 2
max_ticks = 300000
record = ["timeseries"]
""" + BASE + """
[grid]
algorithm = ["dmmd", "dmmd_sharing", "baseline", "dmmd_high_prior"]
termination = ["none", "consensus"]
"""


def sweep_command(spec: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "gammaswarm", "sweep", str(spec), "--out", str(out), "--quiet", *extra]


def _tasks_done(out: Path) -> int:
    try:
        return len(tasks_on_disk(out))
    except (OSError, KeyError, ValueError):  # a file renamed away under us: try again
        return 0


def start_and_wait_for_tasks(spec_file: Path, out: Path, tasks: int = 4, *extra: str) -> subprocess.Popen:
    """A 2-worker sweep in its own session, returned once ``tasks`` task files exist (and
    the sweep still runs)."""
    # blocks of small tasks written every 50 ms, not 0.5 s: the whole sweep takes about that
    env = os.environ | {"GAMMASWARM_BLOCK_SECONDS": "0.05"}
    proc = subprocess.Popen(sweep_command(spec_file, out, "--workers", "2", *extra), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if _tasks_done(out) >= tasks:
            break
        time.sleep(0.01)
    if proc.poll() is not None:
        raise AssertionError(f"the sweep ended before it could be killed: {proc.stderr.read()}")
    return proc


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="needs POSIX process groups")
def test_sigkill_mid_sweep_then_rerun_equals_uninterrupted(tmp_path):
    spec_file = write(tmp_path, SPEC)
    spec = load_spec(spec_file)
    n_tasks = len(spec.points) * 6
    out = tmp_path / "killed"
    proc = start_and_wait_for_tasks(spec_file, out)
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    done = _tasks_done(out)
    assert 4 <= done < n_tasks
    assert json.loads((out / "manifest.json").read_text())["complete"] is False

    rerun = subprocess.run(sweep_command(spec_file, out, "--workers", "1"), capture_output=True,
                           text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert f"({done} already done)" in rerun.stderr
    assert json.loads((out / "manifest.json").read_text())["complete"] is True
    assert not [p for p in out.rglob(".tmp-*")]

    reference = tmp_path / "uninterrupted"
    run_sweep(spec, reference, workers=1)
    for table in ("runs", "timeseries"):
        pd.testing.assert_frame_equal(sorted_table(out, table), sorted_table(reference, table))
    assert len(sorted_table(out)) == spec.n_runs


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    out, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in out:
                out.add(child)
                todo.append(child)
    return out


def _running(pid: int) -> bool:
    """Alive and not a zombie (a dead process no one has reaped yet)."""
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_sigkill_of_the_sweep_process_alone_leaves_no_worker_behind(tmp_path):
    """kill -9 of the `sweep` process only (its workers get no signal and the process no
    chance to clean up): every worker and the resource tracker exit within 10 s, and a
    resume with another block gives the tables of an uninterrupted sweep, each run once."""
    spec_file = write(tmp_path, SPEC)
    spec = load_spec(spec_file)
    out = tmp_path / "killed"
    proc = start_and_wait_for_tasks(spec_file, out, 4, "--processes")
    try:
        children = _descendants(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert len(children) >= 2  # two workers (and the resource tracker)
    killed = time.monotonic()
    while time.monotonic() - killed < 10 and any(_running(pid) for pid in children):
        time.sleep(0.05)
    survivors = [pid for pid in children if _running(pid)]
    for pid in survivors:
        os.kill(pid, signal.SIGKILL)
    assert not survivors, f"{len(survivors)} of {len(children)} child processes outlived the sweep"
    print(f"{len(children)} child processes all gone {time.monotonic() - killed:.2f} s after kill -9")

    rerun = subprocess.run(sweep_command(spec_file, out, "--workers", "2", "--block", "3"),
                           capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert json.loads((out / "manifest.json").read_text())["complete"] is True
    assert not [p for p in out.rglob(".tmp-*")]
    reference = tmp_path / "uninterrupted"
    run_sweep(spec, reference, workers=1)
    runs = sorted_table(out)
    assert len(runs) == spec.n_runs and runs["run_id"].is_unique
    for table in ("runs", "timeseries"):
        pd.testing.assert_frame_equal(sorted_table(out, table), sorted_table(reference, table))
