"""Running sweeps: the same dataset whatever the workers, backend or block size; one
schema per table; resume; refusing a different spec (issue 3, parts 3-6)."""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import pandas as pd
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest

from gammaswarm.result import OutputError
from gammaswarm.sweep import load_spec, run_sweep

sys.path.insert(0, str(Path(__file__).parent))
from sweep_support import MIXED, sorted_table, tasks_on_disk, write  # noqa: E402

TABLES = ("runs", "timeseries", "samples", "robots")


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    return load_spec(write(tmp_path_factory.mktemp("spec"), MIXED))


@pytest.fixture(scope="module")
def serial(spec, tmp_path_factory):
    """The sweep run in this process, one task after the other, a file per task."""
    out = tmp_path_factory.mktemp("serial") / "out"
    run_sweep(spec, out, workers=1, blocks=False)
    return out


def assert_same_dataset(a: Path, b: Path, tables=TABLES) -> None:
    for table in tables:
        pd.testing.assert_frame_equal(sorted_table(a, table), sorted_table(b, table))


@pytest.mark.parametrize("processes", [False, True], ids=["threads", "processes"])
def test_two_workers_and_another_block_size_give_the_same_dataset(spec, serial, tmp_path, processes):
    out = tmp_path / "out"
    run_sweep(spec.with_block(3), out, workers=2, processes=processes)
    assert len(tasks_on_disk(out)) == 8  # 4 points x 2 blocks of 3
    assert_same_dataset(serial, out)
    assert "GAMMASWARM_THREADS" not in os.environ  # the thread backend restores the environment


def test_run_tasks_hands_back_the_tables_a_sweep_writes(spec, serial):
    """The sweep's execution as a library: tasks in memory on threads, tables equal to the
    files of a sweep directory, in any order of completion."""
    from gammaswarm.sweep import run_tasks, task_inputs
    from gammaswarm.sweep.dataset import plan_tasks

    outputs = list(run_tasks(task_inputs(spec, plan_tasks(spec.with_block(2))), workers=2))
    assert len(outputs) == 4 * 3 and all(o.staged is None for o in outputs)
    for table in TABLES:
        got = pd.concat([o.tables[table].to_pandas() for o in outputs], ignore_index=True)
        keys = {"runs": ["run_id"], "timeseries": ["run_id", "tick"],
                "samples": ["run_id", "robot", "area", "tick"], "robots": ["run_id", "robot"]}[table]
        got = got.sort_values(keys, kind="stable").reset_index(drop=True)
        pd.testing.assert_frame_equal(got, sorted_table(serial, table))


def test_the_fast_schema_path_writes_what_the_slow_one_did(spec):
    """conform_arrow is conform_table then pyarrow's from_pandas, to the last bit of the
    schema's metadata, for every table, with padding to more areas and design columns."""
    import pyarrow as pa

    import gammaswarm as gs
    from gammaswarm.sweep.dataset import _PLANS, _plan_key, conform_arrow, conform_table, design_columns

    for point in spec.points:
        res = gs.simulate(point.params, reps=3, seed=5, point=point.index, samples=True, robots=True,
                          events=True, trace=True)
        extra = design_columns(spec, point.index)
        for name in ("runs", "timeseries", "samples", "robots", "events", "trace"):
            df, ex = getattr(res, name), None if name == "runs" else extra
            for max_areas in (spec.max_areas, spec.max_areas + 2):
                for part in (df, df.iloc[:0]):
                    slow = pa.Table.from_pandas(conform_table(part, max_areas, ex), preserve_index=False)
                    first, again = conform_arrow(part, max_areas, ex), conform_arrow(part, max_areas, ex)
                    assert _PLANS[_plan_key(part, max_areas, ex or {})], (name, max_areas)  # the fast path
                    assert first.equals(slow, check_metadata=True)
                    assert again.equals(slow, check_metadata=True), (name, max_areas, len(part))


def test_tables_built_from_the_records_are_those_of_the_pandas_path(spec):
    """records.task_tables (what a sweep's task writes, no DataFrame on the way) is
    conform_arrow of build_result's DataFrames, to the last bit of the schema metadata,
    for every table, a block that does not start at repetition 0, padding to more areas,
    and design columns; and it loads no pandas."""
    import subprocess

    from gammaswarm.api import run_records
    from gammaswarm.result import build_result
    from gammaswarm.sweep.dataset import conform_arrow, design_columns
    from gammaswarm.sweep.records import task_tables

    from gammaswarm.params import make_params
    from scenarios import SCENARIOS

    # the sweep's points, then every agreement scenario (each feature's columns), short and
    # on the reference twin (its records are the engine's; no loop to compile), no trace
    cases = [(p.index, p.params, design_columns(spec, p.index), "fast") for p in spec.points]
    cases += [(7, make_params(s | {"max_ticks": min(s["max_ticks"], 10_000)}), {"seed": 5, "case": name},
               "reference") for name, s in SCENARIOS.items()]
    for point, params, extra, engine in cases:
        trace = engine == "fast"
        names = ("timeseries", "samples", "robots", "events") + (("trace",) if trace else ())
        [(first, recs, _)] = run_records(params, reps=2, seed=5, point=point, first_rep=2, engine=engine,
                                         samples=True, robots=True, events=True, trace=trace)
        res = build_result(params, recs, point=point, seed=5, first_rep=first)
        for max_areas in (params.n_areas, params.n_areas + 2):
            fast = task_tables(params, recs, point=point, seed=5, first_rep=first,
                               record=names, max_areas=max_areas, extra=extra)
            assert list(fast) == ["runs", *names]
            for name in fast:
                slow = conform_arrow(getattr(res, name), max_areas, None if name == "runs" else extra)
                assert fast[name].equals(slow, check_metadata=True), (point, extra, name, max_areas)
    code = ("import sys; from gammaswarm.api import run_records; from gammaswarm.params import make_params; "
            "from gammaswarm.sweep.records import task_tables; p = make_params({'n_robots': 5, 'max_ticks': 2000}); "
            "[(f, recs, _)] = run_records(p, reps=2, samples=True, robots=True, events=True, trace=True); "
            "t = task_tables(p, recs, point=0, seed=1, first_rep=f, record=('timeseries', 'samples', 'robots', "
            "'events', 'trace'), max_areas=3, extra={'seed': 1, 'x': 'a', 'y': None, 'z': 1.5, 'b': True}); "
            "print(t['runs'].num_rows, 'pandas' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["2", "False"]


def test_dask_local_cluster_gives_the_same_runs(spec, serial, tmp_path):
    out = tmp_path / "out"
    run_sweep(spec.with_block(6), out, workers=1, scheduler="local")
    assert_same_dataset(serial, out, tables=("runs", "timeseries"))


def test_dataset_layout_schema_and_readers(spec, serial):
    assert sorted(p.name for p in serial.iterdir() if not p.name.startswith(".")) == \
        ["manifest.json", "robots", "runs", "samples", "sweep.toml", "timeseries"]
    for table in TABLES:
        files = sorted((serial / table).iterdir())
        assert len(files) == 8 and all(f.name.startswith("task-p") for f in files)
        # one schema; the footer says which sweep, task and table each file belongs to
        # (compared, not hashed: pyarrow 15 cannot hash a schema with metadata)
        schemas = [pq.read_schema(f).with_metadata(
            {k: v for k, v in pq.read_schema(f).metadata.items() if k != b"gammaswarm"}) for f in files]
        assert all(s.equals(schemas[0], check_metadata=True) for s in schemas), \
            f"{table}: files differ in schema"
        for f in files:
            meta = json.loads(pq.read_schema(f).metadata[b"gammaswarm"])
            assert meta == {"spec_hash": spec.hash, "task": f.stem, "table": table}
        n = ds.dataset(serial / table, format="parquet").count_rows()
        assert len(pd.read_parquet(serial / table)) == n > 0
    runs = sorted_table(serial)
    assert len(runs) == spec.n_runs and runs["run_id"].is_unique
    assert list(runs["seed"].unique()) == [3]
    # points with two areas have nulls in the third area's columns
    two = runs[runs["n_areas"] == 2]
    assert two["rate_2"].isna().all() and two["visits_2"].isna().all()
    assert runs.loc[runs["n_areas"] == 3, "visits_2"].notna().all()
    assert str(runs["visits_0"].dtype) == "Int64" and str(runs["end_tick"].dtype) == "int64"
    # every row of the other tables carries its point's design parameters and the seed
    ts = sorted_table(serial, "timeseries")
    for col in ("run_id", "point", "rep", "seed", "algorithm", "termination", "rates"):
        assert col in ts.columns
    joined = ts.merge(runs[["run_id", "algorithm", "termination", "rates"]], on="run_id",
                      suffixes=("", "_runs"))
    assert len(joined) == len(ts)
    for col in ("algorithm", "termination", "rates"):
        assert (joined[col] == joined[f"{col}_runs"]).all()


def test_dask_dataframe_reads_the_dataset(serial):
    import dask
    import dask.dataframe as dd
    with dask.config.set(scheduler="synchronous"):
        assert len(dd.read_parquet(serial / "samples")) == len(pd.read_parquet(serial / "samples"))


def test_manifest_and_spec_as_run(spec, serial):
    manifest = json.loads((serial / "manifest.json").read_text())
    assert manifest["spec_hash"] == spec.hash and manifest["complete"] is True
    assert manifest["tasks_done"] == manifest["tasks_total"] == 8
    assert manifest["runs_done"] == manifest["runs_total"] == 24
    assert manifest["gammaswarm_version"]
    assert load_spec(serial / "sweep.toml").hash == spec.hash


def test_resume_completes_only_the_missing_tasks(spec, serial, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(serial, out)
    # what a crash can leave: a task without its runs file (its other tables written),
    # a temporary file, a truncated runs file
    (out / "runs" / "task-p00001-r000000-r000003.parquet").unlink()
    (out / "samples" / ".tmp-x.tmp").write_bytes(b"PAR1")
    truncated = out / "runs" / "task-p00003-r000004-r000005.parquet"
    truncated.write_bytes(truncated.read_bytes()[:200])
    kept = out / "runs" / "task-p00000-r000000-r000003.parquet"
    mtime = kept.stat().st_mtime_ns
    sweep_dir = run_sweep(spec.with_block(2), out, workers=1)
    assert sweep_dir.tasks_done == 6 + 3  # 6 kept, 2 + 1 new tasks of <= 2 reps
    assert kept.stat().st_mtime_ns == mtime
    assert not list(out.glob("*/.tmp-*"))
    assert_same_dataset(serial, out)
    # and a complete sweep is left alone
    run_sweep(spec, out, workers=1)
    assert kept.stat().st_mtime_ns == mtime


def _file(point: int, first: int, last: int) -> str:
    return f"task-p{point:05d}-r{first:06d}-r{last:06d}.parquet"


@pytest.fixture(scope="module")
def other_serial(tmp_path_factory):
    """The same design with another seed: valid files of another sweep."""
    tmp = tmp_path_factory.mktemp("other")
    other = load_spec(write(tmp, MIXED.replace("seed = 3", "seed = 4")))
    run_sweep(other, tmp / "out", workers=1, blocks=False)
    return tmp / "out"


def _zero_middle(path: Path) -> None:
    data = bytearray(path.read_bytes())
    middle = len(data) // 3
    data[middle:middle + 64] = bytes(64)  # the footer (and the trailing PAR1) stay intact
    path.write_bytes(bytes(data))


def test_resume_verifies_every_table_of_every_task(spec, serial, other_serial, tmp_path):
    from gammaswarm.sweep.dataset import Task, verify_task_file
    out = tmp_path / "out"
    shutil.copytree(serial, out)
    damage = {  # (table, file): what happened to it
        ("timeseries", _file(0, 0, 3)): "truncated",
        ("timeseries", _file(0, 4, 5)): "deleted",
        ("runs", _file(1, 0, 3)): "zeroed",
        ("runs", _file(1, 4, 5)): "copied",
        ("samples", _file(2, 0, 3)): "zeroed",
        ("robots", _file(2, 4, 5)): "copied",
    }
    for (table, name), how in damage.items():
        path = out / table / name
        if how == "truncated":
            path.write_bytes(path.read_bytes()[:-100] + b"PAR1")
        elif how == "deleted":
            path.unlink()
        elif how == "zeroed":
            _zero_middle(path)
        else:  # a valid file of the same task of a sweep with another seed
            shutil.copy(other_serial / table / name, path)
    assert pd.read_parquet(out / "runs" / _file(1, 4, 5))["seed"].tolist() == [4, 4]
    kept = out / "runs" / _file(3, 0, 3)
    mtime = kept.stat().st_mtime_ns
    sweep_dir = run_sweep(spec, out, workers=1)
    assert sweep_dir.tasks_done == 8
    assert any("6 tasks on disk failed verification" in n for n in sweep_dir.notes), sweep_dir.notes
    assert kept.stat().st_mtime_ns == mtime
    assert_same_dataset(serial, out)
    for table in TABLES:
        for path in (out / table).iterdir():  # the kept task files and a block of the 6 new
            task = Task.from_file(path.name) or [t for t in tasks_on_disk(out) if t not in map(
                Task.from_file, (p.name for p in (out / "runs").iterdir()))]
            assert verify_task_file(path, spec.hash, task, table) is None
    # and the damage is told apart from a sound file
    _zero_middle(out / "runs" / _file(3, 4, 5))
    assert verify_task_file(out / "runs" / _file(3, 4, 5), spec.hash, Task(3, 4, 2), "runs") == "unreadable"
    assert verify_task_file(other_serial / "runs" / _file(3, 4, 5), spec.hash, Task(3, 4, 2),
                            "runs") == "from another sweep"


@pytest.mark.parametrize("damage", ["deleted", "empty", "garbled", "garbled, sweep.toml lost"])
def test_a_lost_manifest_is_rebuilt(spec, serial, tmp_path, damage):
    out = tmp_path / "out"
    shutil.copytree(serial, out)
    for table in TABLES:  # one task to do
        (out / table / _file(2, 0, 3)).unlink()
    manifest = out / "manifest.json"
    if damage == "deleted":
        manifest.unlink()
    else:
        manifest.write_text("" if damage == "empty" else '{"spec_hash": "d2a2')
    if "sweep.toml" in damage:
        (out / "sweep.toml").write_text("reps = [")
    sweep_dir = run_sweep(spec.with_block(2), out, workers=1)
    source = "the task files" if "sweep.toml" in damage else "sweep.toml"
    assert any(f"rebuilt from {source}" in n for n in sweep_dir.notes), sweep_dir.notes
    assert sweep_dir.tasks_done == 7 + 2
    rebuilt = json.loads(manifest.read_text())
    assert rebuilt["spec_hash"] == spec.hash and rebuilt["complete"] is True
    assert load_spec(out / "sweep.toml").hash == spec.hash
    assert_same_dataset(serial, out)


def test_a_lost_manifest_beside_another_sweeps_spec_is_refused(spec, serial, other_serial, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(serial, out)
    (out / "manifest.json").unlink()
    shutil.copy(other_serial / "sweep.toml", out / "sweep.toml")
    with pytest.raises(OutputError, match="holds a different sweep"):
        run_sweep(spec, out, workers=1)
    assert_same_dataset(serial, out)


def test_files_a_worker_staged_count_only_when_published(spec, serial, tmp_path):
    """A worker that outlives its sweep finishes its task and stages the files; nobody
    publishes them, so a resume (with another block) neither counts nor keeps them."""
    from gammaswarm.sweep.dataset import Task, design_columns
    from gammaswarm.sweep.execute import TaskInput, run_task
    out = tmp_path / "out"
    shutil.copytree(serial, out)
    for table in TABLES:
        (out / table / _file(1, 0, 3)).unlink()
    orphan = run_task(TaskInput(task=Task(1, 0, 4), params=spec.points[1].params, seed=spec.seed,
                                engine=spec.engine, record=spec.record, max_areas=spec.max_areas,
                                extra=design_columns(spec, 1), out=str(out), spec_hash=spec.hash))
    assert orphan.tables is None and set(orphan.staged) == set(TABLES)
    assert all(name.startswith(".tmp-") for name in orphan.staged.values())
    assert not (out / "runs" / _file(1, 0, 3)).exists()
    sweep_dir = run_sweep(spec.with_block(3), out, workers=1)
    assert sweep_dir.tasks_done == 7 + 2
    assert not list(out.rglob(".tmp-*"))
    runs = sorted_table(out)
    assert len(runs) == spec.n_runs and runs["run_id"].is_unique
    assert_same_dataset(serial, out)


def test_a_different_spec_is_refused_unless_overwrite(spec, serial, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(serial, out)
    other = load_spec(write(tmp_path, MIXED.replace("seed = 3", "seed = 4")))
    with pytest.raises(OutputError, match="holds a different sweep"):
        run_sweep(other, out, workers=1)
    assert_same_dataset(serial, out, tables=("runs",))
    run_sweep(other, out, workers=1, overwrite=True)
    assert json.loads((out / "manifest.json").read_text())["spec_hash"] == other.hash
    assert set(sorted_table(out)["seed"]) == {4}


def test_one_sweep_at_a_time_per_directory(spec, serial, tmp_path):
    from gammaswarm.sweep.dataset import SweepDir
    out = tmp_path / "out"
    shutil.copytree(serial, out)
    holder = SweepDir(out, spec)
    holder.open()
    try:
        with pytest.raises(OutputError, match="another sweep is writing"):
            run_sweep(spec, out, workers=1)
    finally:
        holder.close(complete=True)


def test_command_line_run_prints_progress_and_summary(tmp_path):
    from typer.testing import CliRunner

    from gammaswarm.cli import _register_subcommands, app
    _register_subcommands()
    spec_file = write(tmp_path, MIXED.replace("reps = 6", "reps = 2"))
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["sweep", str(spec_file), "--out", str(out), "--workers", "1"],
                                env={"COLUMNS": "40"})
    assert result.exit_code == 0, result.output
    assert "4 points x 2 reps = 8 runs in 4 tasks (0 already done)" in result.stderr
    assert "4/4 tasks" in result.stderr and "8/8 runs" in result.stderr
    assert "4 design points, 8 runs" in result.stdout and "baseline" in result.stdout
    # off a terminal nothing is wrapped, whatever the width and the length of the paths
    assert f"4 design points, 8 runs in {out}" in result.stdout.splitlines()
    assert ("accuracy: mean; end: median end tick; t/o: runs that hit max_ticks; events: median "
            "events observed") in result.stdout.splitlines()
    again = CliRunner().invoke(app, ["sweep", str(spec_file), "--out", str(out), "--quiet"])
    assert again.exit_code == 0 and "all done already" in again.stderr


def test_an_empty_table_gets_the_same_schema(serial):
    import pyarrow as pa
    from gammaswarm.sweep.dataset import conform_table
    df = pd.read_parquet(next((serial / "samples").iterdir()))
    extra = {"seed": 3, "algorithm": "dmmd"}
    full = conform_table(df, 3, extra)
    empty = conform_table(df.iloc[:0], 3, extra)
    assert pa.Schema.from_pandas(empty, preserve_index=False) == \
        pa.Schema.from_pandas(full, preserve_index=False)


def test_small_tasks_are_written_in_blocks_and_resumed_block_by_block(spec, serial, tmp_path, monkeypatch):
    """Tasks with small tables are handed back to the sweep process and written together,
    a file per table for a block of tasks, its footer listing them: the dataset is that
    of a file per task. A resume with another block size keeps the sound blocks, runs
    again the tasks of a damaged or a lost one, and runs no repetition twice."""
    import pyarrow.parquet as pq

    from gammaswarm.sweep import dataset
    from gammaswarm.sweep.dataset import Task, plan_tasks, verify_task_file

    monkeypatch.setattr(dataset, "BLOCK_TASKS", 5)  # blocks of 5 of the 24 tasks (and 4)
    monkeypatch.setattr(dataset, "BLOCK_SECONDS", 600.0)
    out = tmp_path / "out"
    assert run_sweep(spec.with_block(1), out, workers=2).tasks_done == 24
    key = lambda t: (t.point, t.first_rep)  # noqa: E731
    assert sorted(tasks_on_disk(out), key=key) == sorted(plan_tasks(spec.with_block(1)), key=key)
    blocks = sorted(p.name for p in (out / "runs").glob("tasks-*.parquet"))
    assert len(blocks) >= 5
    for table in TABLES:
        assert sorted(p.name for p in (out / table).iterdir()) == sorted(p.name for p in (out / "runs").iterdir())
        for name in blocks:
            meta = json.loads(pq.read_schema(out / table / name).metadata[b"gammaswarm"])
            tasks = [Task(*t) for t in meta["tasks"]]
            assert meta["spec_hash"] == spec.hash and meta["table"] == table and 2 <= len(tasks) <= 5
            assert verify_task_file(out / table / name, spec.hash, tasks, table) is None
            assert verify_task_file(out / table / name, spec.hash, tasks[1:], table) == "renamed or moved"
    assert_same_dataset(serial, out)

    # a block whose samples file is damaged, one whose runs file is lost, a leftover
    damaged, lost, kept = blocks[0], blocks[1], blocks[2]
    _zero_middle(out / "samples" / damaged)
    (out / "runs" / lost).unlink()
    (out / "timeseries" / ".tmp-x.tmp").write_bytes(b"PAR1")
    mtime = (out / "runs" / kept).stat().st_mtime_ns
    n_damaged = len(json.loads(pq.read_schema(out / "runs" / damaged).metadata[b"gammaswarm"])["tasks"])
    sweep_dir = run_sweep(spec.with_block(2), out, workers=1)
    assert any(f"{n_damaged} tasks on disk failed verification" in n and "samples file unreadable" in n
               for n in sweep_dir.notes), sweep_dir.notes
    assert (out / "runs" / kept).stat().st_mtime_ns == mtime
    assert not list(out.rglob(".tmp-*"))
    assert_same_dataset(serial, out)
    runs = sorted_table(out)
    assert len(runs) == spec.n_runs and runs["run_id"].is_unique


def test_summarize_is_the_summary_rows_as_a_dataframe(spec, serial):
    """gammaswarm.sweep.summarize: one row per design point, the columns of summary_rows,
    whose figures are those of the runs table grouped by point."""
    from gammaswarm.sweep.dataset import SUMMARY_COLUMNS, summarize, summary_rows

    df = summarize(serial, spec)
    rows = summary_rows(serial, spec)
    assert list(df.columns) == ["point", *spec.design_keys, *SUMMARY_COLUMNS]
    assert df.to_dict("records") == rows and len(df) == len(spec.points)
    runs = sorted_table(serial)
    g = runs.groupby("point")
    assert df["runs"].tolist() == g.size().tolist()
    assert df["end_tick_median"].tolist() == g["end_tick"].median().astype(float).tolist()
    assert df["timeouts"].tolist() == g["reason"].apply(lambda r: int((r == "timeout").sum())).tolist()
