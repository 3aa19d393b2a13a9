"""Ctrl-C (SIGINT) and a batch scheduler's SIGTERM stop `gammaswarm run` and `gammaswarm
sweep` within a second or two, with exit code 130 / 143, one line on stderr and no
process left behind (issue 11, item 7). Each command runs as `python -m gammaswarm` in
its own session, on a configuration that would compute for minutes; the signal is sent
once the command is past its imports and inside the compiled engine."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from sweep_support import write  # noqa: E402
from test_sweep_kill import _descendants, _running  # noqa: E402

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")

# minutes of compiled work per repetition: 20000 robots, 10^7 ticks, no early stop (beyond
# the work limit, docs/model.md "Work budget": the commands run with GAMMASWARM_WORK_LIMIT=inf)
LONG = ["--set", "n_robots=20000", "--termination", "none"]
LONG_SPEC = """
reps = 8
block = 1
[base]
n_robots = 20000
termination = "none"
"""
PROMPT_S = 2.0  # "within a second or two"


def _cpu_seconds(pid: int) -> float:
    fields = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _default_sigint() -> None:
    """In the child before exec: Ctrl-C back to its default. A shell starts a background
    job (`pytest ... &`) with SIGINT ignored, children inherit that, and Python then
    leaves it ignored, as a command started that way should."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Command:
    """A gammaswarm command in its own session, its stderr collected line by line."""

    def __init__(self, *args: str):
        self.proc = subprocess.Popen([sys.executable, "-m", "gammaswarm", *args], start_new_session=True,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                     env=os.environ | {"COLUMNS": "40", "GAMMASWARM_WORK_LIMIT": "inf"},
                                     preexec_fn=_default_sigint)
        self.lines: list[str] = []
        self.reader = threading.Thread(target=lambda: self.lines.extend(self.proc.stderr), daemon=True)
        self.reader.start()

    def wait_for(self, ready, what: str, timeout: float = 90.0) -> None:
        deadline = time.monotonic() + timeout
        while not ready():
            assert self.proc.poll() is None, f"ended before {what}: {''.join(self.lines)}"
            assert time.monotonic() < deadline, f"no {what} after {timeout} s"
            time.sleep(0.05)

    def busy(self, cpu_s: float = 3.0) -> None:
        """Past the imports (about a second of CPU) and computing."""
        self.wait_for(lambda: _cpu_seconds(self.proc.pid) >= cpu_s, f"{cpu_s} s of CPU")

    def stop(self, sig: int, group: bool = False) -> tuple[int, float, list[str]]:
        sent = time.monotonic()
        if group:  # as a terminal's Ctrl-C or a batch scheduler does: every process of the job
            os.killpg(self.proc.pid, sig)
        else:
            self.proc.send_signal(sig)
        try:
            code = self.proc.wait(timeout=60)
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
        took = time.monotonic() - sent
        self.reader.join(5)
        return code, took, [line.rstrip("\n") for line in self.lines if line.strip()]


def _assert_none_survive(pids: set[int], within: float = 10.0) -> None:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline and any(_running(p) for p in pids):
        time.sleep(0.05)
    survivors = [p for p in pids if _running(p)]
    for p in survivors:
        os.kill(p, signal.SIGKILL)
    assert not survivors, f"{len(survivors)} processes outlived the command"


@pytest.mark.parametrize("sig, code, line", [(signal.SIGINT, 130, "interrupted"),
                                             (signal.SIGTERM, 143, "stopped by SIGTERM")])
def test_run_stops_at_once(sig, code, line):
    cmd = Command("run", "--reps", "2", *LONG, "--quiet")
    cmd.busy()
    rc, took, lines = cmd.stop(sig)
    assert rc == code and lines == [line], lines
    assert took < PROMPT_S, f"took {took:.2f} s"


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_sweep_in_this_process_stops_at_once(tmp_path, sig, code):
    spec = write(tmp_path, LONG_SPEC)
    cmd = Command("sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1")
    cmd.busy()
    rc, took, lines = cmd.stop(sig)
    assert rc == code, lines
    assert took < PROMPT_S, f"took {took:.2f} s"
    verb = "interrupted" if sig == signal.SIGINT else "stopped by SIGTERM"
    assert lines[-1].startswith(f"{verb}: finished tasks are saved in ") and len(lines) == 2, lines
    assert not any("Traceback" in line for line in lines)


def test_sweep_on_threads_stops_at_once(tmp_path):
    spec = write(tmp_path, LONG_SPEC)
    cmd = Command("sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "2")
    cmd.busy()
    rc, took, lines = cmd.stop(signal.SIGINT)
    assert rc == 130 and lines[-1].startswith("interrupted: finished tasks are saved in "), lines
    assert took < PROMPT_S, f"took {took:.2f} s"
    assert not any("Traceback" in line for line in lines)


def test_sweep_with_workers_stops_on_sigterm_to_the_job(tmp_path):
    spec = write(tmp_path, LONG_SPEC)
    cmd = Command("sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "2", "--processes")
    cmd.wait_for(lambda: len(cmd.lines) >= 1, "header line")
    cmd.wait_for(lambda: len(_descendants(cmd.proc.pid)) >= 2, "two workers")
    time.sleep(1.0)
    children = _descendants(cmd.proc.pid)
    rc, took, lines = cmd.stop(signal.SIGTERM, group=True)
    assert rc == 143 and lines[-1].startswith("stopped by SIGTERM: finished tasks are saved"), lines
    assert took < PROMPT_S, f"took {took:.2f} s"
    _assert_none_survive(children)


def test_dask_sweep_ctrl_c_is_one_line(tmp_path):
    spec = write(tmp_path, LONG_SPEC)
    cmd = Command("sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", "local",
                  "--workers", "2")
    cmd.wait_for(lambda: len(cmd.lines) >= 1, "header line")
    time.sleep(2.0)  # the workers are inside their first tasks
    children = _descendants(cmd.proc.pid)
    rc, took, lines = cmd.stop(signal.SIGINT, group=True)
    assert rc == 130, lines
    assert len(lines) == 2 and lines[1].startswith("interrupted: finished tasks are saved in"), lines
    assert took < 5.0, f"took {took:.2f} s"
    _assert_none_survive(children)
