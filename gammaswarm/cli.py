"""Command-line interface. Knows nothing of kernels: it parses, validates, calls the
Python API and prints. Every user error is one line on stderr and exit code 2."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Callable, List, Optional

import typer

from .params import ConfigError, parameter_help, parse_assignment, ALGORITHM_NAMES, ENVIRONMENTS
from .result import OutputError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Simulate a robot swarm deciding which area is safer from hazard-event timing.")


def fail(message: str) -> None:
    """Print a one-line error and exit with code 2."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


def user_errors(fn: Callable) -> Callable:
    """Turn the errors a user can cause into one line and exit code 2."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (ConfigError, OutputError) as e:
            fail(str(e).splitlines()[0] if str(e) else type(e).__name__)
        except KeyboardInterrupt:
            typer.echo("interrupted", err=True)
            raise typer.Exit(130)
    return wrapper


def _params_epilog() -> str:
    # rich joins single newlines, so every entry is its own paragraph
    head = "Parameters for --set key=value (value is TOML: 0.5, true, [1e-4,2e-4], or a word):"
    rows = [f"  {name} ({kind}, default {default}): {meaning}" for name, kind, default, meaning in parameter_help()]
    return "\n\n".join([head, *rows])


def collect_overrides(sets: Optional[List[str]]) -> dict:
    out = {}
    for item in sets or []:
        key, value = parse_assignment(item)
        out[key] = value
    return out


@app.command(epilog=_params_epilog())
@user_errors
def run(
    algorithm: str = typer.Option("dmmd", help=f"one of {', '.join(ALGORITHM_NAMES)}"),
    env: str = typer.Option("easy", help=f"one of {', '.join(ENVIRONMENTS)}, or custom with --set rates=[...]"),
    preset: str = typer.Option("literal", help="reading of the paper: literal or paper"),
    termination: str = typer.Option("consensus", help="consensus, opinion, or none"),
    reps: int = typer.Option(64, help="number of repetitions"),
    seed: int = typer.Option(1, help="random seed; repetition r uses SeedSequence(seed, (0, r))"),
    max_ticks: int = typer.Option(10_000_000, "--max-ticks", help="cap on run length in ticks"),
    set_: Optional[List[str]] = typer.Option(None, "--set", help="override any parameter: key=value (repeatable)"),
    out: Optional[Path] = typer.Option(None, help="write runs/ and timeseries/ Parquet datasets here"),
    samples: bool = typer.Option(False, "--samples", help="also record every interarrival sample"),
    robots: bool = typer.Option(False, "--robots", help="also record each robot's final state"),
    quiet: bool = typer.Option(False, "--quiet", help="print only the summary line"),
) -> None:
    """Run repetitions of one configuration and print a summary."""
    from .params import make_params
    from .result import check_writable

    overrides = {"algorithm": algorithm, "env": env, "preset": preset, "termination": termination,
                 "max_ticks": max_ticks}
    overrides.update(collect_overrides(set_))
    params = make_params(overrides)
    if reps < 1:
        raise ConfigError(f"reps must be >= 1, got {reps}")
    if out is not None:
        check_writable(out)
        existing = [t for t in ("runs", "timeseries", "samples", "robots") if (out / t).exists()]
        if existing:
            raise OutputError(f"{out} already holds {', '.join(existing)}/; choose another --out")
    res = _simulate_with_progress(params, reps, seed, samples, robots, quiet)
    if out is not None:
        res.to_parquet(out)
    from .summary import print_run_summary
    print_run_summary(res, out=out, quiet=quiet)


RUN_BLOCK = 64


def _simulate_with_progress(params, reps: int, seed: int, samples: bool, robots: bool, quiet: bool):
    """Run in blocks of repetitions with a progress bar; a repetition's stream does not
    depend on its block, so the tables equal a single call's."""
    from .api import simulate
    from .result import Result

    if reps <= RUN_BLOCK:
        return simulate(params, reps=reps, seed=seed, samples=samples, robots=robots)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn, TimeRemainingColumn

    parts = []
    with Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), TimeRemainingColumn(), disable=quiet, transient=True) as bar:
        task = bar.add_task("runs", total=reps)
        for first in range(0, reps, RUN_BLOCK):
            n = min(RUN_BLOCK, reps - first)
            parts.append(simulate(params, reps=n, seed=seed, first_rep=first, samples=samples, robots=robots))
            bar.advance(task, n)
    return Result.concat(parts)


def main() -> None:
    """Entry point of the ``gammaswarm`` command."""
    _register_subcommands()
    app()


def _register_subcommands() -> None:
    """Subcommands defined beside their feature modules register themselves here."""
    from .report import cli as report_cli
    from .sensitivity import cli as sensitivity_cli
    from .sweep import cli as sweep_cli

    sweep_cli.register(app)
    report_cli.register(app)
    sensitivity_cli.register(app)
