"""``gammaswarm report DIR --out FIGDIR``: figures and report.md of a dataset."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer

from ..clitools import integer, out_path, user_errors


def register(app: typer.Typer) -> None:
    app.command(name="report")(report)


@user_errors
def report(
    directory: Path = typer.Argument(..., metavar="DIR",
                                     help="dataset written by `gammaswarm run --out` or `gammaswarm sweep`"),
    out: Optional[str] = typer.Option(None, "--out", metavar="FIGDIR",
                                      help="where to write report.md, the PNGs and CSVs (default DIR/report)"),
    algorithm: Optional[str] = typer.Option(None, "--algorithm",
                                            help="algorithm of the typical run in the interarrival "
                                                 "histograms (default dmmd if present, else the first)"),
    run: Optional[str] = typer.Option(None, "--run", metavar="RUN_ID",
                                      help="draw the interarrival histograms of this run instead"),
    resimulate: bool = typer.Option(False, "--resimulate",
                                    help="when samples were not recorded, rerun the typical run "
                                         "(same seed) with samples for the histograms"),
    inset_ticks: float = typer.Option(3e6, "--inset-ticks",
                                      help="span of the accuracy-over-time inset (ticks; 0: none)"),
    dpi: int = typer.Option(130, "--dpi", parser=integer(), metavar="INTEGER", help="resolution of the PNG figures"),
    quiet: bool = typer.Option(False, "--quiet", help="print only the path of report.md"),
) -> None:
    """Make the paper's figures (PNG) and a Markdown summary (report.md) of a dataset."""
    import matplotlib
    matplotlib.use("Agg")  # no display needed, whatever MPLBACKEND says

    from ..params import ConfigError
    from .build import make_report

    if dpi < 20 or dpi > 1000:
        raise ConfigError(f"--dpi must be in 20..1000, got {dpi}")
    if not math.isfinite(inset_ticks) or inset_ticks < 0:
        raise ConfigError(f"--inset-ticks must be a finite number >= 0, got {inset_ticks:g}")
    rep = make_report(directory, out_path(out), algorithm=algorithm, run_id=run, resimulate=resimulate,
                      inset_ticks=inset_ticks or None, dpi=dpi)
    for note in rep.dataset.notes:  # e.g. a sweep that is not complete
        typer.echo(f"warning: {note}", err=True)
    if quiet:
        typer.echo(str(rep.out / "report.md"))
        return
    typer.echo(f"report of {rep.dataset.path} ({len(rep.dataset.runs)} runs, "
               f"{len(rep.summary)} design points) in {rep.out}:")
    for f in rep.figures:
        typer.echo(f"  {f.file}  {f.title}")
    for name in rep.tables:
        typer.echo(f"  {name}")
    typer.echo("  report.md")
    for why in rep.sections_skipped.values():
        typer.echo(f"note: skipped: {why}")
