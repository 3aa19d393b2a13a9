"""``gammaswarm sweep``: run a sweep file into a Parquet dataset, with progress."""

from __future__ import annotations

import signal
import sys
import time
from datetime import timedelta
from pathlib import Path
from typing import Optional

import typer

from ..cli import user_errors

MAX_SUMMARY_ROWS = 60


def register(app: typer.Typer) -> None:
    app.command(name="sweep")(sweep)


@user_errors
def sweep(
    spec_file: Path = typer.Argument(..., metavar="SWEEP.toml", help="sweep file, see docs/sweeps.md"),
    out: Path = typer.Option(..., "--out", help="output directory (created; resumed when it holds this sweep)"),
    workers: Optional[int] = typer.Option(None, "--workers", help="worker processes (default: all cores); "
                                          "1 runs in this process; with --scheduler local, Dask workers"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="ADDRESS",
                                            help="run on the dask.distributed scheduler at ADDRESS "
                                                 "(tcp://host:8786), or 'local' to start a LocalCluster"),
    block: Optional[int] = typer.Option(None, "--block", help="repetitions per task (default: the file's "
                                        "block, else 16); does not change the results"),
    overwrite: bool = typer.Option(False, "--overwrite", help="replace a different sweep found in --out"),
    quiet: bool = typer.Option(False, "--quiet", help="plain log lines instead of a progress bar"),
    dry_run: bool = typer.Option(False, "--dry-run", help="validate and list the design points; run nothing"),
) -> None:
    """Run every design point of a sweep file; results stream to Parquet under --out."""
    from ..params import ConfigError
    from .dataset import plan_tasks, summarize
    from .execute import SweepAborted, run_sweep
    from .spec import load_spec

    spec = load_spec(spec_file).with_block(block)
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if dry_run:
        _print_design(spec, len(plan_tasks(spec)))
        return
    reporter = LogReporter() if quiet else RichReporter()
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)  # batch schedulers stop jobs so
    try:
        sweep_dir = run_sweep(spec, out, workers=workers, scheduler=scheduler, overwrite=overwrite,
                              reporter=reporter)
    except KeyboardInterrupt:
        typer.echo(f"interrupted: finished tasks are saved in {out}; run the same command again "
                   f"to complete the sweep", err=True)
        raise typer.Exit(130)
    except SweepAborted as e:
        typer.echo(f"error: {e}; finished tasks are saved in {out}; run the same command again "
                   f"to complete the sweep", err=True)
        raise typer.Exit(1)
    finally:
        signal.signal(signal.SIGTERM, previous)
    _print_summary(spec, summarize(out, spec), sweep_dir.out)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


# --- progress ------------------------------------------------------------------------

def _header(spec, out, backend, tasks_total, tasks_done) -> str:
    return (f"sweep {spec.source}: {len(spec.points)} points x {spec.reps} reps = {spec.n_runs} runs "
            f"in {tasks_total} tasks ({tasks_done} already done) on {backend} -> {out}")


class RichReporter:
    """A progress bar over runs, with tasks done, runs per second and ETA (on stderr)."""

    def start(self, *, spec, out, backend, tasks_total, tasks_done, runs_done, notes):
        from rich.console import Console
        from rich.progress import (BarColumn, Progress, ProgressColumn, TextColumn,
                                   TimeElapsedColumn, TimeRemainingColumn)
        from rich.text import Text

        class Rate(ProgressColumn):
            def render(self, task):
                speed = task.finished_speed or task.speed
                return Text(f"{speed:.1f} runs/s" if speed else "-- runs/s")

        self.console = Console(stderr=True)
        for note in notes:
            self.console.print(f"note: {note}")
        self.console.print(_header(spec, out, backend, tasks_total, tasks_done))
        self.progress = Progress(
            TextColumn("[bold]sweep"), BarColumn(),
            TextColumn("{task.fields[tasks]}/{task.fields[tasks_total]} tasks"),
            TextColumn("{task.completed:.0f}/{task.total:.0f} runs"), Rate(),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
            console=self.console)
        self.progress.start()
        self.bar = self.progress.add_task("sweep", total=spec.n_runs, completed=runs_done,
                                          tasks=tasks_done, tasks_total=tasks_total)
        self.tasks = tasks_done

    def task_done(self, task, wall_s):
        self.tasks += 1
        self.progress.update(self.bar, advance=task.reps, tasks=self.tasks)

    def stop(self):
        if getattr(self, "progress", None) is not None:
            self.progress.stop()


class LogReporter:
    """Plain lines on stderr for logs: a header, a line at most every 10 s, the end."""

    every = 10.0

    def start(self, *, spec, out, backend, tasks_total, tasks_done, runs_done, notes):
        for note in notes:
            self._log(f"note: {note}")
        self._log(_header(spec, out, backend, tasks_total, tasks_done))
        self.tasks, self.tasks_total = tasks_done, tasks_total
        self.runs, self.runs_total, self.runs_start = runs_done, spec.n_runs, runs_done
        self.t0 = self.last = time.monotonic()

    def task_done(self, task, wall_s):
        self.tasks += 1
        self.runs += task.reps
        now = time.monotonic()
        if now - self.last >= self.every or self.tasks == self.tasks_total:
            self.last = now
            rate = (self.runs - self.runs_start) / max(now - self.t0, 1e-9)
            eta = timedelta(seconds=round((self.runs_total - self.runs) / rate)) if rate else "?"
            self._log(f"{self.tasks}/{self.tasks_total} tasks, {self.runs}/{self.runs_total} runs, "
                      f"{rate:.1f} runs/s, ETA {eta}")

    def stop(self):
        pass

    @staticmethod
    def _log(line: str) -> None:
        print(f"[{time.strftime('%H:%M:%S')}] {line}", file=sys.stderr, flush=True)


# --- tables -----------------------------------------------------------------------------

def _print_design(spec, n_tasks: int) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{spec.source}: {len(spec.points)} design points x {spec.reps} reps "
                        f"= {spec.n_runs} runs in {n_tasks} tasks of <= {spec.block} reps")
    table.add_column("point", justify="right")
    table.add_column("design")
    for p in spec.points[:MAX_SUMMARY_ROWS]:
        table.add_row(str(p.index), p.label)
    console = Console()
    console.print(table)
    if len(spec.points) > MAX_SUMMARY_ROWS:
        console.print(f"... and {len(spec.points) - MAX_SUMMARY_ROWS} more points")


def _print_summary(spec, summary, out: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    from .spec import format_value

    table = Table(title=f"{len(summary)} design points, {int(summary['runs'].sum())} runs in {out}")
    columns = ["point", *spec.design_keys, "runs", "accuracy_mean", "end_tick_median", "timeouts",
               "events_median"]
    headers = {"accuracy_mean": "accuracy\nmean", "end_tick_median": "end tick\nmedian",
               "events_median": "events\nmedian"}
    for col in columns:
        numeric = col not in spec.design_keys
        table.add_column(headers.get(col, col), justify="right" if numeric else "left")
    for _, row in summary.head(MAX_SUMMARY_ROWS).iterrows():
        cells = []
        for col in columns:
            v = row[col]
            if col == "accuracy_mean":
                cells.append(f"{v:.3f}")
            elif col in ("end_tick_median", "events_median"):
                cells.append(f"{v:.4g}")
            elif col in ("point", "runs", "timeouts"):
                cells.append(str(int(v)))
            else:
                cells.append(format_value(v))
        table.add_row(*cells)
    console = Console()
    console.print(table)
    if len(summary) > MAX_SUMMARY_ROWS:
        console.print(f"... {len(summary) - MAX_SUMMARY_ROWS} more points: read {out}/runs "
                      f"(docs/sweeps.md shows how)")
