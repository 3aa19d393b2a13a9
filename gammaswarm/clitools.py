"""What every ``gammaswarm`` command shares, so that each behaves the same way:

- a user error (bad parameter, bad option, unwritable output, unreadable dataset) is one
  line ``error: ...`` on stderr and exit code 2, never a traceback or a box;
- Ctrl-C, SIGTERM (a batch scheduler's stop) and SIGHUP stop a command within a second
  or two with exit code 128 + the signal's number (130, 143, 129);
- output that goes to a file or a pipe is not wrapped at a terminal width.

The sub-commands (``sweep``, ``report``) import from here, not from ``gammaswarm.cli``.
"""

from __future__ import annotations

import functools
import math
import os
import signal
import sys
from typing import Callable

import typer
from typer.core import TyperGroup

from .errors import ConfigError, OutputError

__all__ = ["fail", "user_errors", "Interrupted", "interrupt_exit_code", "interrupt_verb", "install_signal_handlers", "collect_overrides", "run_overrides",
           "exit_interrupted", "command_process", "quick_teardown", "ARROW_POOL",
           "OneLineErrors", "integer", "whole_number", "make_console", "one_line", "out_path"]

USAGE_ERROR = 2
STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


def one_line(e: BaseException) -> str:
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


def fail(message: str) -> None:
    """Print a one-line error and exit with code 2."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(USAGE_ERROR)


# --- signals ---------------------------------------------------------------------------

class Interrupted(KeyboardInterrupt):
    """A stop signal arrived (SIGINT, SIGTERM or SIGHUP); a KeyboardInterrupt, so every
    ``finally`` and ``except KeyboardInterrupt`` treats it as Ctrl-C."""

    def __init__(self, signum: int = signal.SIGINT):
        self.signum = int(signum)
        super().__init__(signal.Signals(self.signum).name)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    @property
    def verb(self) -> str:
        return "interrupted" if self.signum == signal.SIGINT else f"stopped by {signal.Signals(self.signum).name}"


def interrupt_exit_code(e: KeyboardInterrupt) -> int:
    return getattr(e, "exit_code", 128 + signal.SIGINT)


def interrupt_verb(e: KeyboardInterrupt) -> str:
    return getattr(e, "verb", "interrupted")


def _raise_interrupted(signum, frame):
    raise Interrupted(signum)


_HARD_EXIT = False


def install_signal_handlers() -> None:
    """Turn SIGINT, SIGTERM and SIGHUP into :class:`Interrupted` in the main thread. The
    engine never runs compiled code on the main thread (``engine.run_on_threads``), so
    the exception is raised within a fraction of a second. Called by the ``gammaswarm``
    command, whose process then ends at once after an interrupt (:func:`exit_interrupted`)."""
    global _HARD_EXIT
    _HARD_EXIT = True
    for name in STOP_SIGNALS:
        sig = getattr(signal, name, None)
        if sig is None or signal.getsignal(sig) == signal.SIG_IGN:
            continue  # ignored by whoever started us (nohup, a background job): keep it so
        try:
            signal.signal(sig, _raise_interrupted)
        except (ValueError, OSError):  # not the main thread, or not allowed here
            pass


#: Arrow's allocator in a ``gammaswarm`` process, unless the user chose one
#: (``ARROW_DEFAULT_MEMORY_POOL``, read when pyarrow first allocates)
ARROW_POOL = "system"


def command_process() -> None:
    """Settings of a ``gammaswarm`` process (not of a Python program that imports the
    package), made before anything heavy is imported. Arrow allocates through the C
    library's malloc instead of its bundled mimalloc: the mimalloc heaps of a sweep's
    task threads held ~40 MiB the process never used again (the paper grid's peak, median
    of five: 315 MiB with mimalloc, 272 MiB with malloc, at the same speed). Worker
    processes inherit it through the environment."""
    os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", ARROW_POOL)


def quick_teardown() -> None:
    """At the end of a command, when every file is written and closed: the objects left
    are moved out of the garbage collector's sight (``gc.freeze``), so the interpreter's
    exit does not walk and free, one by one, the reference cycles Numba and LLVM leave
    behind (~0.4 s at the end of every command that ran the engine, a sixth of the paper
    grid's sweep). What is not freed the operating system takes back at once; ``atexit``
    handlers and ``finally`` blocks run as before."""
    import gc

    gc.disable()
    gc.freeze()


def exit_interrupted(e: KeyboardInterrupt, message: str | None = None) -> None:
    """Print ``message`` (default: what stopped us) and end with 128 + the signal number.
    From the command line, when engine threads are still inside a compiled repetition
    (whose results nobody wants), the process ends right here, after every ``finally``
    has run (the workers are stopped, the manifest is written): the interpreter's
    teardown would wait seconds for them. Otherwise it exits normally, which also lets
    multiprocessing release its semaphores."""
    import threading

    typer.echo(message or interrupt_verb(e), err=True)
    code = interrupt_exit_code(e)
    busy = any(t.name == "gammaswarm-engine" and t.is_alive() for t in threading.enumerate())
    if _HARD_EXIT and busy:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)
    raise typer.Exit(code)


def user_errors(fn: Callable) -> Callable:
    """Turn the errors a user can cause into one line and exit code 2, and a stop signal
    into one line and exit code 128 + its number."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (ConfigError, OutputError) as e:
            fail(one_line(e))
        except KeyboardInterrupt as e:
            exit_interrupted(e)
    return wrapper


# --- usage errors in one line ----------------------------------------------------------

def _first_line(text: str) -> str:
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    # newer typer validates option values with pydantic, which prefixes "Value error, "
    return (lines[0] if lines else "invalid usage").replace("Value error, ", "")


# The click that typer runs on: its own vendored copy in recent typer, else click itself.
_click = sys.modules[typer.BadParameter.__module__]
_NO_ARGS = getattr(_click, "NoArgsIsHelpError", ())
_ABORT = tuple({getattr(_click, "Abort", typer.Abort), typer.Abort})


def _usage_message(e) -> str:
    """``--workers must be >= 1, got 0`` for our own value checks (like every other
    refusal), click's wording otherwise."""
    message = _first_line(getattr(e, "message", "") or "")
    param = getattr(e, "param", None)
    if param is not None and message.startswith("must "):
        opts = getattr(param, "opts", None) or [param.name]
        return f"{opts[0]} {message}"
    return _first_line(e.format_message())


class OneLineErrors(TyperGroup):
    """The top-level command group: click's and typer's usage errors (unknown option,
    missing argument, a value that is not a number) become one ``error:`` line with exit
    code 2, like every other refusal, instead of a usage block or a box."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except _NO_ARGS:
            sys.exit(USAGE_ERROR)  # the help was printed when the error was made
        except _click.UsageError as e:
            ctx = e.ctx
            hint = f" (see {ctx.command_path} --help)" if ctx is not None else ""
            typer.echo(f"error: {_usage_message(e)}{hint}", err=True)
            sys.exit(USAGE_ERROR)
        except _click.ClickException as e:
            typer.echo(f"error: {_first_line(e.format_message())}", err=True)
            sys.exit(e.exit_code)
        except _ABORT:
            typer.echo("interrupted", err=True)
            sys.exit(128 + signal.SIGINT)
        sys.exit(rv if isinstance(rv, int) else 0)


def whole_number(value, lo: int | None = None) -> int:
    """The package's one rule for integers: a whole number, written ``1000``, ``1_000`` or
    as a float without fractional part (``1e3``, ``1000.0``); ``2.5``, ``true`` and text
    are refused (ValueError). ``lo`` is the smallest value allowed."""
    if isinstance(value, bool):
        raise ValueError(f"must be an integer, got {value!r}")
    if isinstance(value, int):
        number = value
    else:
        text = str(value).strip().replace("_", "")
        try:
            number = int(text)
        except ValueError:
            try:
                f = float(text)
            except ValueError:
                raise ValueError(f"must be an integer, got {value!r}") from None
            if not math.isfinite(f) or not f.is_integer():
                raise ValueError(f"must be a whole number, got {value!r}") from None
            number = int(f)
    if lo is not None and number < lo:
        raise ValueError(f"must be >= {lo}, got {number}")
    return number


def integer(lo: int | None = None) -> Callable[[str], int]:
    """A typer ``parser`` for integer options (:func:`whole_number`)."""
    def parse(value):
        try:
            return whole_number(value, lo)
        except ValueError as e:
            # as a BadParameter: click before 8.3 words a parser's ValueError as
            # "Invalid value for '--reps': 0", dropping its message
            raise typer.BadParameter(str(e)) from None
    parse.__name__ = "integer"
    return parse


def collect_overrides(sets) -> dict:
    """``--set key=value`` items as a dict of parameters (values parsed as TOML)."""
    from .params import parse_assignment

    out = {}
    for item in sets or []:
        key, value = parse_assignment(item)
        out[key] = value
    return out


def run_overrides(*, algorithm=None, env=None, preset=None, termination=None, max_ticks=None,
                  sets=None) -> dict:
    """The parameters ``gammaswarm run`` (and ``animate``) sets: only the options the user
    gave (so a preset or an algorithm can set termination or max_ticks), then every ``--set``."""
    typed = {"algorithm": algorithm, "env": env, "preset": preset, "termination": termination,
             "max_ticks": max_ticks}
    overrides = {k: v for k, v in typed.items() if v is not None}
    overrides.update(collect_overrides(sets))
    return overrides


def out_path(value: str | None, option: str = "--out"):
    """A path option given as text: an empty one is refused (``Path("")`` would silently
    be the current directory)."""
    from pathlib import Path

    if value is None:
        return None
    if not value.strip():
        raise ConfigError(f"{option} is empty; give a directory (use . for the current one)")
    return Path(value)


# --- output ------------------------------------------------------------------------------

#: what a first run on a fresh Numba cache is told (clitools.compile_note)
COMPILE_NOTE = ("compiling the engine for this configuration: 2-10 s on 2 cores the first "
                "time, once per kind of run (docs/architecture.md); later runs start at once")


def compile_note(keys=None) -> str | None:
    """``COMPILE_NOTE`` if this process would compile a run loop for ``keys``
    (engine.loop_key values; nothing in Numba's cache), else None: a terminal user should
    not stare at a silent first run."""
    from .engine import kernel_cached

    return None if kernel_cached(keys) else COMPILE_NOTE


def make_console(stderr: bool = False):
    """A rich Console; when the output is not a terminal (a file, a pipe, CI), lines are
    never wrapped at a width (tables keep their natural width)."""
    from rich.console import Console

    console = Console(stderr=stderr, highlight=False)
    if not console.is_terminal:
        console = Console(stderr=stderr, highlight=False, width=100_000, soft_wrap=True)
    return console
