"""``gammaswarm calibrate``: fit parameters to observed statistics (ABC-SMC or Optuna),
with progress, resume and the report. Light at import: the work is imported inside."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Optional

import typer

from ..clitools import exit_interrupted, integer, interrupt_verb, make_console, out_path, user_errors


def register(app: typer.Typer) -> None:
    app.command(name="calibrate")(calibrate)


@user_errors
def calibrate(
    spec_file: Path = typer.Argument(..., metavar="FILE.toml", help="calibration file, see docs/calibration.md"),
    out: str = typer.Option(..., "--out", metavar="DIR",
                            help="output directory (created; resumed when it holds this calibration)"),
    workers: Optional[int] = typer.Option(None, "--workers", parser=integer(1), metavar="INTEGER",
                                          help="worker processes (default: all cores); 1 runs in this "
                                          "process; with --scheduler local, Dask workers"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="ADDRESS",
                                            help="run on the dask.distributed scheduler at ADDRESS "
                                                 "(tcp://host:8786), or 'local' to start a LocalCluster"),
    overwrite: bool = typer.Option(False, "--overwrite",
                                   help="replace the results of a different calibration found in --out"),
    quiet: bool = typer.Option(False, "--quiet", help="plain log lines instead of a progress bar "
                               "(the default when stderr is not a terminal)"),
    dpi: int = typer.Option(110, "--dpi", parser=integer(20), metavar="INTEGER",
                            help="resolution of the PNG figures"),
) -> None:
    """Fit parameters to observed statistics of the runs table: a weighted posterior by
    ABC-SMC (method = "abc") or a best point by Optuna (method = "optimize"). Writes
    samples.parquet, history.parquet, summary.json and report.md with figures to DIR;
    rerun the same command to finish an interrupted calibration."""
    from ..params import ConfigError
    from .run import run_calibration
    from .spec import load_calibration_spec

    out_dir = out_path(out)
    if dpi > 1000:
        raise ConfigError(f"--dpi must be in 20..1000, got {dpi}")
    spec = load_calibration_spec(spec_file)
    import matplotlib
    matplotlib.use("Agg")
    progress = LogProgress() if quiet or not sys.stderr.isatty() else RichProgress()
    try:
        outcome = run_calibration(spec, out_dir, workers=workers, scheduler=scheduler,
                                  overwrite=overwrite, progress=progress, dpi=dpi)
    except KeyboardInterrupt as e:
        exit_interrupted(e, f"{interrupt_verb(e)}: finished simulations are saved in {out_dir}; run "
                            f"the same command again to complete the calibration")
    except _aborted() as e:
        typer.echo(f"error: {e}; finished simulations are saved in {out_dir}; run the same command "
                   f"again to complete the calibration", err=True)
        raise typer.Exit(1)
    _print_summary(outcome, out_dir)


def _aborted():
    from ..sweep.execute import SweepAborted
    return SweepAborted


def _header(spec, out, backend) -> str:
    what = (f"ABC-SMC, {spec.rounds} generations of {spec.batch} sets (population {spec.population})"
            if spec.method == "abc" else f"Optuna TPE, {spec.budget} trials in rounds of {spec.batch}")
    return (f"calibrate {spec.source}: {what}, {len(spec.where_points)} design point"
            f"{'s' if len(spec.where_points) > 1 else ''} x {spec.reps} reps = {spec.n_runs} runs "
            f"on {backend} -> {out}")


def _round_line(spec, r, rounds, eps, ess) -> str:
    if spec.method == "abc":
        return f"generation {r + 1}/{rounds}: tolerance {eps:.3g}, ESS {ess:.1f}"
    return f"round {r + 1}/{rounds}: best distance {eps:.3g}"


class RichProgress:
    """A progress bar over parameter sets, with the generation and its tolerance."""

    def start(self, *, spec, out, backend, notes):
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        from ..clitools import compile_note

        self.spec = spec
        self.console = make_console(stderr=True)
        for note in notes:
            self.console.print(f"note: {note}", markup=False)
        if (note := compile_note(_loops(spec))):
            self.console.print(f"note: {note}", markup=False)
        self.console.print(_header(spec, out, backend), markup=False)
        self.progress = Progress(TextColumn("[bold]calibrate"), BarColumn(),
                                 TextColumn("{task.completed:.0f}/{task.total:.0f} sets"),
                                 TextColumn("{task.fields[state]}"), TimeElapsedColumn(),
                                 TextColumn("ETA"), TimeRemainingColumn(), console=self.console)
        self.progress.start()
        self.bar = self.progress.add_task("calibrate", total=spec.n_sets, state="")

    def advance(self, sets):
        self.progress.update(self.bar, advance=sets)

    def round_done(self, r, rounds, eps, ess):
        self.progress.update(self.bar, state=_round_line(self.spec, r, rounds, eps, ess))

    def stop(self):
        if getattr(self, "progress", None) is not None:
            self.progress.stop()


class LogProgress:
    """Plain lines on stderr: a header, one line per generation or round."""

    def start(self, *, spec, out, backend, notes):
        self.spec = spec
        for note in notes:
            self._log(f"note: {note}")
        self._log(_header(spec, out, backend))
        self.sets = 0.0

    def advance(self, sets):
        self.sets += sets

    def round_done(self, r, rounds, eps, ess):
        self._log(f"{_round_line(self.spec, r, rounds, eps, ess)} ({round(self.sets)}/{self.spec.n_sets} sets)")

    def stop(self):
        pass

    @staticmethod
    def _log(line: str) -> None:
        print(f"[{time.strftime('%H:%M:%S')}] {line}", file=sys.stderr, flush=True)


def _loops(spec):
    from ..engine import loop_key

    corner = {p.name: (p.low if p.kind != "choice" else p.choices[0]) for p in spec.parameters}
    return [loop_key(p) for p in spec.design(corner)]


def _print_summary(outcome, out: Path) -> None:
    from rich import box
    from rich.table import Table

    spec, summary = outcome.spec, outcome.summary
    console = make_console()
    abc = spec.method == "abc"
    table = Table(box=box.SIMPLE_HEAD, pad_edge=False,
                  title=None if not console.is_terminal else
                  ("posterior" if abc else "best 10% of the trials"))
    for col in ("parameter", "median", "q05", "q95", "best"):
        table.add_column(col, justify="left" if col == "parameter" else "right")
    for p in spec.parameters:
        e = summary["parameters"][p.name]
        table.add_row(p.name, *(_fmt(e[k]) for k in ("median", "q05", "q95", "best")))
    console.print(table)
    table = Table(box=box.SIMPLE_HEAD, pad_edge=False)
    for col in ("target", "observed", "at best", "q05", "q95"):
        table.add_column(col, justify="left" if col == "target" else "right")
    for t, e in zip(spec.targets, summary["targets"]):
        table.add_row(f"{t.name}: {t.label}", _fmt(t.value), _fmt(e["simulated_at_best"]),
                      _fmt(e.get("simulated_q05", float("nan"))), _fmt(e.get("simulated_q95", float("nan"))))
    console.print(table)
    console.print(f"best distance {summary['best']['distance']:.3g}; samples, summary and report "
                  f"in {out}/ (report.md)", markup=False)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v).lower() if isinstance(v, bool) else str(v)
