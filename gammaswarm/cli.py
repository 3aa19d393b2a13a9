"""Command-line interface. Knows nothing of kernels: it parses, validates, calls the
Python API and prints. Every user error is one line on stderr and exit code 2; a stop
signal ends a command at once with exit code 128 + its number (gammaswarm/clitools.py)."""

from __future__ import annotations

import re
import sys
from typing import List, Optional

import typer

from .clitools import (OneLineErrors, collect_overrides, command_process, compile_note, fail,
                       install_signal_handlers, integer, interrupt_exit_code, interrupt_verb, out_path,
                       quick_teardown, run_overrides, user_errors)
from .errors import OutputError
from .params import parameter_help, ALGORITHM_NAMES, ENVIRONMENTS

__all__ = ["app", "main", "fail", "user_errors"]

app = typer.Typer(cls=OneLineErrors, add_completion=False, no_args_is_help=True,
                  pretty_exceptions_enable=False,
                  help="Simulate a robot swarm deciding which area is safer from hazard-event timing.")


def _print_version(value: bool) -> None:
    if value:
        from . import __version__
        typer.echo(f"gammaswarm {__version__}")
        raise typer.Exit()


@app.callback()
def _top(version: bool = typer.Option(False, "--version", callback=_print_version, is_eager=True,
                                      help="print the version and exit")) -> None:
    """Simulate a robot swarm deciding which area is safer from hazard-event timing."""


def _params_epilog() -> str:
    # rich joins single newlines, so every entry is its own paragraph
    head = "Parameters for --set key=value (value is TOML: 0.5, true, [1e-4,2e-4], or a word):"
    rows = [_literal(f"  {name} ({kind}, default {default}): {meaning}")
            for name, kind, default, meaning in parameter_help()]
    return "\n\n".join([head, *rows])


def _literal(text: str) -> str:
    """``text`` shown as written by rich's markup ("[tick, rate_0, ..]" is not a tag): a
    backslash before every opening bracket (and doubled backslashes before one). Done
    here rather than with rich.markup.escape, so that defining the command imports no rich."""
    return re.sub(r"(\\*)\[", lambda m: m.group(1) * 2 + "\\[", text)


@app.command(epilog=_params_epilog())
@user_errors
def run(
    algorithm: Optional[str] = typer.Option(None, help=f"one of {', '.join(ALGORITHM_NAMES)} (default dmmd)"),
    env: Optional[str] = typer.Option(None, help=f"one of {', '.join(ENVIRONMENTS)}, or custom with "
                                      f"--set rates=[...] (default easy)"),
    preset: Optional[str] = typer.Option(None, help="reading of the paper: literal, paper, text or fitted (docs/reproduction.md; default literal)"),
    termination: Optional[str] = typer.Option(None, help="consensus, opinion, or none (default consensus)"),
    reps: int = typer.Option(64, parser=integer(1), metavar="INTEGER", help="number of repetitions"),
    seed: int = typer.Option(1, parser=integer(0), metavar="INTEGER",
                             help="random seed (>= 0); repetition r uses SeedSequence(seed, (0, r))"),
    max_ticks: Optional[int] = typer.Option(None, "--max-ticks", parser=integer(), metavar="INTEGER",
                                            help="cap on run length in ticks (default 10000000)"),
    set_: Optional[List[str]] = typer.Option(None, "--set", help="override any parameter: key=value (repeatable)"),
    out: Optional[str] = typer.Option(None, metavar="DIR",
                                      help="write runs/ and timeseries/ Parquet datasets here"),
    samples: bool = typer.Option(False, "--samples", help="also record every interarrival sample"),
    robots: bool = typer.Option(False, "--robots", help="also record each robot's final state"),
    events: bool = typer.Option(False, "--events", help="also record every hazard event of the world"),
    trace: bool = typer.Option(False, "--trace", help="also record every robot state change and hazard "
                               "event (the trace table: for short, small runs; gammaswarm animate draws it)"),
    quiet: bool = typer.Option(False, "--quiet", help="print only the summary line"),
) -> None:
    """Run repetitions of one configuration and print a summary.

    Only the options you give override: --algorithm, --env, --preset, --termination and
    --max-ticks left out take the value of the named layers (preset < algorithm < env),
    then the defaults."""
    from .engine import loop_key
    from .memory import check_run
    from .params import make_params
    from .result import TABLES, check_writable

    params = make_params(run_overrides(algorithm=algorithm, env=env, preset=preset,
                                       termination=termination, max_ticks=max_ticks, sets=set_))
    out_dir = out_path(out)
    if out_dir is not None:
        check_writable(out_dir)
        existing = [t for t in TABLES if (out_dir / t).exists()]
        if existing:
            raise OutputError(f"{out_dir} already holds {', '.join(existing)}/; choose another --out")
    record = dict(samples=samples, robots=robots, events=events)
    if trace:
        record["trace"] = True
    check_run(params, reps, block=RUN_BLOCK, **record)
    if not quiet and sys.stderr.isatty() and (note := compile_note([loop_key(params)])):
        typer.echo(f"note: {note}", err=True)
    res = _simulate_with_progress(params, reps, seed, record, quiet)
    if out_dir is not None:
        res.to_parquet(out_dir)
    from .summary import print_run_summary
    print_run_summary(res, out=out_dir, quiet=quiet)


RUN_BLOCK = 64


def _simulate_with_progress(params, reps: int, seed: int, record: dict, quiet: bool):
    """Run in blocks of repetitions with a progress bar; a repetition's stream does not
    depend on its block, so the tables equal a single call's."""
    from .api import simulate
    from .result import Result

    if reps <= RUN_BLOCK:
        return simulate(params, reps=reps, seed=seed, **record)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn, TimeRemainingColumn

    parts = []
    with Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), TimeRemainingColumn(), disable=quiet, transient=True) as bar:
        task = bar.add_task("runs", total=reps)
        for first in range(0, reps, RUN_BLOCK):
            n = min(RUN_BLOCK, reps - first)
            parts.append(simulate(params, reps=n, seed=seed, first_rep=first, **record))
            bar.advance(task, n)
    return Result.concat(parts)


def main() -> None:
    """Entry point of the ``gammaswarm`` command."""
    install_signal_handlers()
    command_process()
    try:
        _register_subcommands()
        app()
    except KeyboardInterrupt as e:  # a stop signal outside a command (while importing)
        typer.echo(interrupt_verb(e), err=True)
        sys.exit(interrupt_exit_code(e))
    finally:
        quick_teardown()


def _register_subcommands() -> None:
    """Subcommands defined beside their feature modules register themselves here. Each
    ``cli`` module is light (typer and the parameter metadata): a command imports the
    engine, pandas or matplotlib inside its body, so ``--help`` and ``--version`` load none
    of them (tests/test_imports.py checks)."""
    from .animate import cli as animate_cli
    from .calibrate import cli as calibrate_cli
    from .report import cli as report_cli
    from .sensitivity import cli as sensitivity_cli
    from .sweep import cli as sweep_cli

    sweep_cli.register(app)
    report_cli.register(app)
    sensitivity_cli.register(app)
    animate_cli.register(app)
    calibrate_cli.register(app)
