"""Running sweeps: the same dataset whatever the workers, backend or block size; one
schema per table; resume; refusing a different spec (issue 3, parts 3-6)."""

from __future__ import annotations

import json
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
from sweep_support import MIXED, sorted_table, write  # noqa: E402

TABLES = ("runs", "timeseries", "samples", "robots")


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    return load_spec(write(tmp_path_factory.mktemp("spec"), MIXED))


@pytest.fixture(scope="module")
def serial(spec, tmp_path_factory):
    """The sweep run in this process, one task after the other."""
    out = tmp_path_factory.mktemp("serial") / "out"
    run_sweep(spec, out, workers=1)
    return out


def assert_same_dataset(a: Path, b: Path, tables=TABLES) -> None:
    for table in tables:
        pd.testing.assert_frame_equal(sorted_table(a, table), sorted_table(b, table))


def test_two_workers_and_another_block_size_give_the_same_dataset(spec, serial, tmp_path):
    out = tmp_path / "out"
    run_sweep(spec.with_block(3), out, workers=2)
    assert len(list((out / "runs").iterdir())) == 8  # 4 points x 2 blocks of 3
    assert_same_dataset(serial, out)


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
        schemas = {pq.read_schema(f).with_metadata(
            {k: v for k, v in pq.read_schema(f).metadata.items() if k != b"gammaswarm"}) for f in files}
        assert len(schemas) == 1, f"{table}: files differ in schema"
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
    result = CliRunner().invoke(app, ["sweep", str(spec_file), "--out", str(out), "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert "4 points x 2 reps = 8 runs in 4 tasks (0 already done)" in result.stderr
    assert "4/4 tasks" in result.stderr and "8/8 runs" in result.stderr
    assert "4 design points, 8 runs" in result.stdout and "baseline" in result.stdout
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
