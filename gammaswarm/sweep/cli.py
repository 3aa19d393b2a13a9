"""``gammaswarm sweep``: run a sweep file into a Parquet dataset, with progress."""

from __future__ import annotations

import sys
import time
from datetime import timedelta
from pathlib import Path
from typing import Optional

import typer

from ..clitools import compile_note, exit_interrupted, integer, interrupt_verb, make_console, out_path, user_errors

MAX_SUMMARY_ROWS = 60  # = spec.DRY_RUN_LISTED
SUMMARY_BYTES_PER_RUN = 200  # six columns of the runs table read back, in pandas, grouped


def register(app: typer.Typer) -> None:
    app.command(name="sweep")(sweep)


@user_errors
def sweep(
    spec_file: Path = typer.Argument(..., metavar="SWEEP.toml", help="sweep file, see docs/sweeps.md"),
    out: str = typer.Option(..., "--out", metavar="DIR",
                            help="output directory (created; resumed when it holds this sweep)"),
    workers: Optional[int] = typer.Option(None, "--workers", parser=integer(1), metavar="INTEGER",
                                          help="tasks at once, on threads of this process (default: "
                                          "all cores); 1 runs one task at a time on every core; "
                                          "with --scheduler local, Dask workers"),
    processes: bool = typer.Option(False, "--processes", help="run the --workers in worker processes "
                                   "instead of threads of this process"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="ADDRESS",
                                            help="run on the dask.distributed scheduler at ADDRESS "
                                                 "(tcp://host:8786), or 'local' to start a LocalCluster"),
    block: Optional[int] = typer.Option(None, "--block", parser=integer(1), metavar="INTEGER",
                                        help="repetitions per task (default: the file's "
                                        "block, else 64); does not change the results"),
    overwrite: bool = typer.Option(False, "--overwrite", help="replace a different sweep found in --out"),
    quiet: bool = typer.Option(False, "--quiet", help="plain log lines instead of a progress bar "
                               "(the default when stderr is not a terminal)"),
    dry_run: bool = typer.Option(False, "--dry-run", help="validate and list the design points; run nothing"),
) -> None:
    """Run every design point of a sweep file; results stream to Parquet under --out."""
    from ..system import usable_cores
    from .dataset import count_tasks, summary_rows
    from .execute import SweepAborted, memory_plan, run_sweep

    from .spec import load_spec

    out_dir = out_path(out)
    spec = load_spec(spec_file, dry_run=dry_run).with_block(block)
    if dry_run:
        n_tasks = count_tasks(spec)
        local = min(workers or usable_cores(), n_tasks) if scheduler in (None, "local") else None
        share = memory_plan(spec, local or 1, scheduler)
        _print_design(spec, n_tasks, share, local)
        return
    reporter = LogReporter() if quiet or not sys.stderr.isatty() else RichReporter()
    try:
        sweep_dir = run_sweep(spec, out_dir, workers=workers, scheduler=scheduler, overwrite=overwrite,
                              reporter=reporter, processes=processes)
    except KeyboardInterrupt as e:
        exit_interrupted(e, f"{interrupt_verb(e)}: finished tasks are saved in {out_dir}; run the same "
                            f"command again to complete the sweep")
    except SweepAborted as e:
        typer.echo(f"error: {e}; finished tasks are saved in {out_dir}; run the same command again "
                   f"to complete the sweep", err=True)
        raise typer.Exit(1)
    from ..memory import memory_limit
    if spec.n_runs * SUMMARY_BYTES_PER_RUN > memory_limit()[0] // 2:
        print(f"{spec.n_runs} runs in {sweep_dir.out}: too many to summarize here; read "
              f"{sweep_dir.out}/runs (docs/sweeps.md shows how)")
        return
    _print_summary(spec, summary_rows(out_dir, spec), sweep_dir.out)


# --- progress ------------------------------------------------------------------------

def _header(spec, out, backend, tasks_total, tasks_done) -> str:
    head = (f"sweep {spec.source}: {len(spec.points)} points x {spec.reps} reps = {spec.n_runs} runs "
            f"in {tasks_total} tasks")
    if tasks_done == tasks_total:
        return f"{head}, all done already in {out}"
    return f"{head} ({tasks_done} already done) on {backend} -> {out}"


class RichReporter:
    """A progress bar over runs, with tasks done, runs per second and ETA (on stderr)."""

    def start(self, *, spec, out, backend, tasks_total, tasks_done, runs_done, notes):
        from rich.progress import (BarColumn, Progress, ProgressColumn, TextColumn,
                                   TimeElapsedColumn, TimeRemainingColumn)
        from rich.text import Text

        class Rate(ProgressColumn):
            def render(self, task):
                speed = task.finished_speed or task.speed
                return Text(f"{speed:.1f} runs/s" if speed else "-- runs/s")

        self.console = make_console(stderr=True)
        if "local" in backend or "this process" in backend:
            notes = [*notes, *filter(None, [compile_note(spec.loops)])]
        for note in notes:
            self.console.print(f"note: {note}", markup=False)
        self.console.print(_header(spec, out, backend, tasks_total, tasks_done), markup=False)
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

def _print_design(spec, n_tasks: int, share: int | None, workers: int | None) -> None:
    from rich.table import Table

    from ..memory import format_bytes
    from .spec import DRY_RUN_POINTS

    title = (f"{spec.source}: {len(spec.points)} design points x {spec.reps} reps "
             f"= {spec.n_runs} runs in {n_tasks} tasks of <= {spec.block} reps")

    def make_table(split: bool) -> Table:
        table = Table()
        table.add_column("point", justify="right")
        table.add_column("design", overflow="fold")
        for p in spec.points[:MAX_SUMMARY_ROWS]:
            table.add_row(str(p.index), p.label)
        return table

    console = _print_table(make_table, title=title)
    if len(spec.points) > MAX_SUMMARY_ROWS:
        console.print(f"... and {len(spec.points) - MAX_SUMMARY_ROWS} more points")
    listed = ", the hungriest listed one" if spec.validated is not None else ""
    memory = (f"memory: a repetition needs up to {format_bytes(spec.rep_peak)} "
              f"(design point {spec.rep_peak_point}{listed})")
    if share is not None:
        memory += f"; {format_bytes(share)} available to each of {workers} worker{'s' if workers > 1 else ''}"
    console.print(memory, markup=False)
    if spec.validated is not None:
        console.print(f"note: only the {spec.validated} listed points were validated (the design has "
                      f"{len(spec.points):,}, more than {DRY_RUN_POINTS:,}); the sweep itself validates "
                      f"every point before its first task (about {_duration(len(spec.points) * 3e-5)})",
                      markup=False)


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


def _print_table(make_table, title: str | None = None, caption: str | None = None):
    """Print ``make_table(split)``: one column per design parameter when it fits, else one
    folded ``design`` column. On a terminal the title and caption are the table's; in a
    log or a pipe they are plain lines, and nothing is wrapped (the table has its natural
    width)."""
    from rich.console import Console

    console = make_console()
    width = Console(width=100_000).measure(make_table(True)).maximum
    table = make_table(width <= console.width)
    if console.is_terminal:
        table.title, table.caption = title, caption
    elif title:
        console.print(title, markup=False)
    console.print(table)
    if caption and not console.is_terminal:
        console.print(caption, markup=False)
    return console


def _print_summary(spec, summary: list[dict], out: Path) -> None:
    """``summary``: :func:`~gammaswarm.sweep.dataset.summary_rows`."""
    from rich import box
    from rich.table import Table

    from .spec import design_label, format_value

    shown = summary[:MAX_SUMMARY_ROWS]

    def make_table(split: bool) -> Table:
        table = Table(box=box.SIMPLE_HEAD, pad_edge=False)
        table.add_column("point", justify="right")
        for key in spec.design_keys if split else ["design"] if spec.design_keys else []:
            table.add_column(key, overflow="fold")
        for header in ("runs", "accuracy", "end", "t/o", "events"):
            table.add_column(header, justify="right")
        for row in shown:
            values = {k: row[k] for k in spec.design_keys}
            design = ([format_value(v) for v in values.values()] if split
                      else [design_label(values)] if values else [])
            table.add_row(str(int(row["point"])), *design, str(int(row["runs"])),
                          f"{row['accuracy_mean']:.3f}", _compact(row["end_tick_median"]),
                          str(int(row["timeouts"])), _compact(row["events_median"]))
        return table

    console = _print_table(
        make_table, title=f"{len(summary)} design points, {sum(row['runs'] for row in summary)} runs in {out}",
        caption="accuracy: mean; end: median end tick; t/o: runs that hit max_ticks; "
                "events: median events observed")
    if len(summary) > MAX_SUMMARY_ROWS:
        console.print(f"... {len(summary) - MAX_SUMMARY_ROWS} more points: read {out}/runs "
                      f"(docs/sweeps.md shows how)", markup=False)


def _compact(v: float) -> str:
    """1234 -> 1234, 19640 -> 19.6k, 1.5e6 -> 1.50M."""
    if v != v:
        return "-"
    for scale, suffix in ((1e9, "G"), (1e6, "M"), (1e4, "k")):
        if abs(v) >= scale:
            return f"{v / (scale if suffix != 'k' else 1e3):.3g}{suffix}"
    return f"{v:.0f}" if float(v).is_integer() else f"{v:.1f}"
