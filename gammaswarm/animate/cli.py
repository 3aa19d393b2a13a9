"""``gammaswarm animate``: the command (light: typer and the parameter names; the drawing,
in movie.py, imports numpy, pandas and matplotlib when a movie is made)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from ..clitools import integer, user_errors
from ..errors import ConfigError
from ..params import ALGORITHM_NAMES, ENVIRONMENTS
from . import DEFAULT_DURATION


def register(app: typer.Typer) -> None:
    app.command(name="animate")(animate)


@user_errors
def animate(
    directory: Optional[Path] = typer.Argument(None, metavar="[DIR]",
                                               help="a dataset recorded with the trace (gammaswarm run "
                                                    "--trace --out DIR, or record = [\"trace\"]); "
                                                    "without it, the run given by the options is simulated"),
    out: str = typer.Option(..., "--out", metavar="FILE", help="the movie: FILE.gif or FILE.mp4"),
    run_id: Optional[str] = typer.Option(None, "--run-id", help="run of DIR to draw (default: the first)"),
    algorithm: Optional[str] = typer.Option(None, help=f"one of {', '.join(ALGORITHM_NAMES)} (default dmmd)"),
    env: Optional[str] = typer.Option(None, help=f"one of {', '.join(ENVIRONMENTS)} (default easy)"),
    preset: Optional[str] = typer.Option(None, help="reading of the paper: literal, paper, text or fitted"),
    termination: Optional[str] = typer.Option(None, help="consensus, opinion, or none (default consensus)"),
    seed: int = typer.Option(1, parser=integer(0), metavar="INTEGER", help="random seed, as gammaswarm run"),
    rep: int = typer.Option(0, parser=integer(0), metavar="INTEGER",
                            help="repetition to draw (repetition REP of gammaswarm run --seed SEED)"),
    max_ticks: Optional[int] = typer.Option(None, "--max-ticks", parser=integer(), metavar="INTEGER",
                                            help="cap on run length in ticks (default 10000000)"),
    set_: Optional[List[str]] = typer.Option(None, "--set", help="override any parameter: key=value (repeatable)"),
    fps: float = typer.Option(15.0, "--fps", help="frames per second of the movie"),
    ticks_per_frame: Optional[int] = typer.Option(None, "--ticks-per-frame", parser=integer(1),
                                                  metavar="INTEGER",
                                                  help="ticks between frames (default: from --duration)"),
    duration: Optional[float] = typer.Option(None, "--duration", metavar="SECONDS",
                                             help=f"length of the movie when --ticks-per-frame is not "
                                                  f"given (default {DEFAULT_DURATION:g} s)"),
    dpi: int = typer.Option(80, "--dpi", parser=integer(), metavar="INTEGER",
                            help="resolution (80: 576 pixels wide)"),
    quiet: bool = typer.Option(False, "--quiet", help="print nothing but errors"),
) -> None:
    """Draw one run as the paper's arena (Fig. 1): robots coloured by opinion, moving
    between the nest and the event areas, hazard events flashing, the fraction of
    robots per opinion below. Writes a GIF, or an MP4 with the video extra (imageio-ffmpeg)."""
    if not (0.5 <= fps <= 120) or fps != fps:
        raise ConfigError(f"--fps must be in 0.5..120, got {fps:g}")
    if ticks_per_frame is not None and duration is not None:
        raise ConfigError("give --ticks-per-frame or --duration, not both")
    if duration is not None and not (0 < duration <= 3600):
        raise ConfigError(f"--duration must be in (0, 3600] seconds, got {duration:g}")
    if not 20 <= dpi <= 400:
        raise ConfigError(f"--dpi must be in 20..400, got {dpi}")
    from .movie import check_output, frame_ticks, movie_from_dataset, movie_from_run, render

    check_output(out)
    given = [name for name, v in (("--algorithm", algorithm), ("--env", env), ("--preset", preset),
                                  ("--termination", termination), ("--max-ticks", max_ticks),
                                  ("--set", set_)) if v]
    if directory is not None:
        if given:
            raise ConfigError(f"{given[0]} sets up a run to simulate; with a dataset DIR give only "
                              f"--run-id")
        movie = movie_from_dataset(directory, run_id)
    else:
        if run_id is not None:
            raise ConfigError("--run-id picks a run of a dataset DIR; give DIR too")
        from ..clitools import run_overrides
        from ..memory import check_trace
        from ..params import make_params

        params = make_params(run_overrides(algorithm=algorithm, env=env, preset=preset,
                                           termination=termination, max_ticks=max_ticks, sets=set_))
        check_trace(params)
        frame_ticks(params.max_ticks, fps=fps, ticks_per_frame=ticks_per_frame, duration=duration)
        if not quiet and sys.stderr.isatty():
            from ..clitools import compile_note
            from ..engine import loop_key
            if note := compile_note([loop_key(params)]):
                typer.echo(f"note: {note}", err=True)
        movie = movie_from_run(params, seed=seed, rep=rep)
    done = render(movie, out, fps=fps, ticks_per_frame=ticks_per_frame, duration=duration, dpi=dpi,
                  progress=None if not quiet else False)
    if not quiet:
        typer.echo(f"wrote {done['path']}: {done['frames']} frames at {fps:g} fps ({done['seconds']:.1f} s), "
                   f"{done['ticks_per_frame']:,} ticks a frame, ticks 0 to {movie.end_tick:,}")

