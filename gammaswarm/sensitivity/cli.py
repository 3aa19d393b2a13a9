"""``gammaswarm sensitivity``: run a sensitivity file's design as a sweep, then compute
and print its indices; the tables and figures go to DIR/sensitivity/."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer

from ..clitools import user_errors


def register(app: typer.Typer) -> None:
    app.command(name="sensitivity")(sensitivity)


@user_errors
def sensitivity(
    spec_file: Path = typer.Argument(..., metavar="FILE.toml", help="sensitivity file, see docs/sensitivity.md"),
    out: Path = typer.Option(..., "--out", help="output directory: the sweep dataset, sensitivity.toml "
                             "and sensitivity/ (resumed when it holds this study)"),
    workers: Optional[int] = typer.Option(None, "--workers", help="tasks at once, on threads of this process "
                                          "(default: all cores); 1 runs one task at a time on every "
                                          "core; with --scheduler local, Dask workers"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="ADDRESS",
                                            help="run on the dask.distributed scheduler at ADDRESS "
                                                 "(tcp://host:8786), or 'local' to start a LocalCluster"),
    block: Optional[int] = typer.Option(None, "--block", help="repetitions per task (default: the file's "
                                        "block, else 64); does not change the results"),
    overwrite: bool = typer.Option(False, "--overwrite", help="replace a different study or sweep found in --out"),
    quiet: bool = typer.Option(False, "--quiet", help="plain log lines instead of a progress bar"),
    dry_run: bool = typer.Option(False, "--dry-run", help="validate and print the design's size; run nothing"),
    dpi: int = typer.Option(110, "--dpi", help="resolution of the PNG figures"),
) -> None:
    """Which parameters matter: Sobol' (Saltelli design) or Morris indices of runs-table
    outputs over parameter ranges, with bootstrap intervals and the noise between
    repetitions."""
    import matplotlib
    matplotlib.use("Agg")

    from ..params import ConfigError
    from ..sweep.cli import LogReporter, RichReporter
    from ..clitools import exit_interrupted, interrupt_verb
    from ..sweep.dataset import count_tasks
    from ..sweep.execute import SweepAborted
    from .run import run_sensitivity
    from .spec import load_sensitivity

    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if block is not None and block < 1:
        raise ConfigError(f"--block must be >= 1, got {block}")
    if dpi < 20 or dpi > 1000:
        raise ConfigError(f"--dpi must be in 20..1000, got {dpi}")
    spec = load_sensitivity(spec_file, dry_run=dry_run)
    if dry_run:
        _print_design(spec, count_tasks(spec.sweep.with_block(block)))
        return
    reporter = LogReporter() if quiet else RichReporter()
    # SIGINT, SIGTERM and SIGHUP arrive as clitools.Interrupted (installed by the
    # gammaswarm command, as for run and sweep): exit 130, 143 or 129 with what stopped us
    try:
        result, paths = run_sensitivity(spec, out, workers=workers, scheduler=scheduler,
                                        overwrite=overwrite, reporter=reporter, dpi=dpi, block=block)
    except KeyboardInterrupt as e:
        exit_interrupted(e, f"{interrupt_verb(e)}: finished tasks are saved in {out}; run the same "
                            f"command again to complete the study")
    except SweepAborted as e:
        typer.echo(f"error: {e}; finished tasks are saved in {out}; run the same command again "
                   f"to complete the study", err=True)
        raise typer.Exit(1)
    _print_result(result, out)


def _print_design(spec, n_tasks: int) -> None:
    from .spec import setting_label

    d = len(spec.ranges)
    shape = (f"N (d + 2) = {spec.n} x {d + 2}" if spec.method == "sobol" and not spec.second_order
             else f"N (2d + 2) = {spec.n} x {2 * d + 2}" if spec.method == "sobol"
             else f"n (d + 1) = {spec.n} x {d + 1}")
    typer.echo(f"{spec.source}: {spec.method}, {d} parameters, {shape} = {spec.n_points} design points "
               f"per setting x {len(spec.settings)} settings x {spec.reps} reps = {spec.n_runs} runs "
               f"in {n_tasks} tasks")
    for name, (lo, hi) in spec.ranges.items():
        kind = ("integer" if name in spec.integer else "float") + (", log" if name in spec.log else "")
        typer.echo(f"  {name}: [{lo:g}, {hi:g}] ({kind})")
    for setting in spec.settings:
        typer.echo(f"  setting: {setting_label(setting)}")
    typer.echo(f"  outputs: {', '.join(spec.outputs)}")
    if spec.sweep.validated is not None:
        from ..sweep.spec import DRY_RUN_POINTS
        typer.echo(f"note: only the first {spec.sweep.validated} design points were validated (the "
                   f"design has {len(spec.sweep.points):,}, more than {DRY_RUN_POINTS:,}); the study "
                   f"validates every point before its first task")


def _print_result(result, out: Path) -> None:
    from rich import box
    from rich.console import Console
    from rich.table import Table

    from .analyze import RESULTS_DIR
    from .spec import setting_label

    spec = result.spec
    console = Console()
    if not console.is_terminal:
        console.width = max(console.width, 160)
    sobol = spec.method == "sobol"
    for setting in spec.settings:
        sel = result.indices
        nz = result.noise
        for k, v in setting.items():
            sel = sel[sel[k] == v] if len(sel) else sel
            nz = nz[nz[k] == v]
        outputs = [o for o in spec.outputs if len(sel) and (sel["output"] == o).any()]
        table = Table(title=f"{setting_label(setting)}: {'S1 / ST' if sobol else 'mu* / sigma'}",
                      box=box.SIMPLE_HEAD, pad_edge=False,
                      caption="noise: share of the variance of the point means due to the "
                              "repetitions (docs/sensitivity.md)")
        table.add_column("parameter")
        for o in outputs:
            table.add_column(o, justify="right")
        for name in spec.names:
            cells = []
            for o in outputs:
                r = sel[(sel["output"] == o) & (sel["parameter"] == name)].iloc[0]
                a, b = (r["S1"], r["ST"]) if sobol else (r["mu_star"], r["sigma"])
                if not (math.isfinite(a) or math.isfinite(b)):
                    cells.append("undefined")  # an output constant over the design (a note says so)
                else:
                    cells.append(f"{a:.2f} / {b:.2f}" if sobol else f"{a:.3g} / {b:.3g}")
            table.add_row(name, *cells)
        shares = []
        for o in outputs:
            row = nz[nz["output"] == o]
            share = row["noise_share"].iloc[0] if len(row) else float("nan")
            shares.append("n/a" if not math.isfinite(share) else f"{100 * share:.1f}%")
        if outputs:
            table.add_row("[italic]noise[/italic]", *shares)
        console.print(table)
    for note in result.notes:
        console.print(f"note: {note}")
    console.print(f"indices, noise and point means (Parquet, CSV) and figures in {out / RESULTS_DIR}")
