"""Small sweep files and helpers shared by the sweep tests (tests/test_sweep*.py)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]

# A tiny, fast configuration: runs of 5 robots on rates ~1/50 per tick.
BASE = """
[base]
n_robots = 5
rates = [0.02, 0.01]
prior_b = 40.0
travel_ticks = 5
time_scale = 10.0
t_diss_max = 30
record_every = 2000
"""

# Two algorithms crossed with two points, one of them with three areas, so the tables
# of different tasks differ in their per-area columns and must still share a schema.
MIXED = """
reps = 6
seed = 3
block = 4
max_ticks = 20000
record = ["timeseries", "samples", "robots"]
""" + BASE + """
[grid]
algorithm = ["dmmd", "baseline"]

[[points]]
termination = "consensus"

[[points]]
termination = "opinion"
rates = [0.02, 0.01, 0.015]
"""


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def sorted_table(out: Path, table: str = "runs") -> pd.DataFrame:
    """A table of a sweep directory in a canonical row order (file order is not part of
    the result; everything else is)."""
    df = pd.read_parquet(out / table)
    keys = {"runs": ["run_id"], "timeseries": ["run_id", "tick"],
            "samples": ["run_id", "robot", "area", "tick"], "robots": ["run_id", "robot"]}[table]
    return df.sort_values(keys, kind="stable").reset_index(drop=True)


def tasks_on_disk(out: Path) -> list:
    """The tasks whose runs are in ``out/runs``: one per task file, those a block file's
    footer lists (small tasks are written in blocks, gammaswarm/sweep/dataset.py)."""
    from gammaswarm.sweep.dataset import Task, block_tasks

    tasks = []
    for path in sorted((Path(out) / "runs").glob("*.parquet")):
        task = Task.from_file(path.name)
        if task is not None:
            tasks.append(task)
        elif path.name.startswith("tasks-"):
            listed = block_tasks(path)
            if listed is None:
                raise ValueError(f"{path}: unreadable block footer")
            tasks += listed
    return tasks
