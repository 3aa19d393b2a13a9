"""One run drawn as the paper's arena (its Fig. 1), as GIF or MP4 (``gammaswarm animate``).

The arena: the event areas either side of a central nest disc (with more than two
areas, around it), the white transition zone between them. Each robot is a dot coloured
by its opinion (undecided: grey) and placed by its state, read off the run's ``trace``
table (docs/model.md, "What is recorded"): nesting, at its own spot in the disc;
leaving or returning, on its way between the nest and its area, at the fraction of
``travel_ticks`` it has gone; measuring, at its own spot inside the area; lost, not
drawn. An area flashes when a hazard event falls in it during a frame; a clock shows the
tick; a strip chart below shows the fraction of surviving robots per opinion.

Pace: ``--fps`` frames a second and either ``--ticks-per-frame`` or ``--duration`` (the
seconds the whole run takes; default 20). GIF is written by matplotlib's Pillow writer;
MP4 by its ffmpeg writer, with the ffmpeg binary of the ``imageio-ffmpeg`` package
(``pip install "gammaswarm[video]"``). The file is written under a temporary name and
renamed when complete: a failure leaves nothing.

matplotlib is imported only when a movie is drawn (never when the CLI starts).
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError, OutputError
from ..result import TRACE_PHASES

__all__ = ["Movie", "movie_from_run", "movie_from_dataset", "frame_ticks", "robot_frames",
           "render", "check_output", "SUFFIXES", "VIDEO_INSTALL"]

from . import DEFAULT_DURATION, SUFFIXES, VIDEO_INSTALL
NESTING, MEASURING, LEAVING, RETURNING, LOST, EVENT = range(len(TRACE_PHASES))
_CODE = {name: i for i, name in enumerate(TRACE_PHASES)}
MAX_FRAMES = 20_000
UNDECIDED = "0.62"
AREA_COLOURS = ("tab:blue", "tab:red", "tab:orange", "tab:purple", "tab:brown", "tab:pink",
                "tab:olive", "tab:cyan", "tab:gray")


@dataclass
class Movie:
    """What one movie shows: a run's trace and what is needed to draw it."""

    trace: "object"          # DataFrame: tick robot phase area opinion (one run, in tick order)
    n_robots: int
    n_areas: int
    travel_ticks: int
    end_tick: int            # the last tick drawn
    title: str
    correct_area: int = -1


# --- where a movie comes from ------------------------------------------------------------

def movie_from_run(params, *, seed: int = 1, rep: int = 0) -> Movie:
    """Simulate repetition ``rep`` of ``params`` with seed ``seed`` (the same run as
    repetition ``rep`` of ``gammaswarm run --seed SEED``), recording its trace."""
    from ..api import simulate

    if params.paths:
        raise ConfigError("animate draws areas as the options; a run with paths cannot be animated")
    res = simulate(params, reps=1, seed=seed, first_rep=rep, trace=True)
    row = res.runs.iloc[0]
    return Movie(trace=res.trace, n_robots=params.n_robots, n_areas=params.n_areas,
                 travel_ticks=params.travel_ticks, end_tick=_last_tick(row),
                 title=_title(row), correct_area=int(row["correct_area"]))


def movie_from_dataset(directory, run_id: str | None = None) -> Movie:
    """Run ``run_id`` (default: the first) of a dataset recorded with the trace
    (``gammaswarm run --trace --out DIR``, or a sweep with ``record = ["trace"]``)."""
    import pandas as pd
    import pyarrow.dataset as pads

    d = Path(directory)
    if not (d / "runs").is_dir():
        raise ConfigError(f"{d} is not a gammaswarm dataset (no runs/ in it)")
    if not (d / "trace").is_dir():
        raise ConfigError(f"{d} has no trace/ table: record it with gammaswarm run --trace --out DIR "
                          f"or record = [\"trace\"] in a sweep file")
    runs = pads.dataset(d / "runs", format="parquet", exclude_invalid_files=True)
    if run_id is None:
        ids = sorted(runs.to_table(columns=["run_id"]).column("run_id").to_pylist())
        if not ids:
            raise ConfigError(f"{d}/runs holds no runs")
        run_id = ids[0]
    row = runs.to_table(filter=pads.field("run_id") == run_id).to_pandas()
    if row.empty:
        ids = sorted(runs.to_table(columns=["run_id"]).column("run_id").to_pylist())
        shown = ", ".join(ids[:3]) + (", ..." if len(ids) > 3 else "")
        raise ConfigError(f"--run-id {run_id!r} is not in {d}/runs ({len(ids)} runs: {shown})")
    row = row.iloc[0]
    if str(row.get("paths", "[]")) != "[]":  # a dataset written before paths has no column
        raise ConfigError(f"run {run_id} has paths: animate draws areas as the options, paths cannot be animated")
    tr = pads.dataset(d / "trace", format="parquet", exclude_invalid_files=True)
    cols = ["tick", "robot", "phase", "area", "opinion"]
    trace = tr.to_table(columns=cols, filter=pads.field("run_id") == run_id).to_pandas()
    trace = trace.sort_values("tick", kind="stable").reset_index(drop=True)  # files keep the loop's order
    trace["phase"] = trace["phase"].astype(str)
    return Movie(trace=trace, n_robots=int(row["n_robots"]), n_areas=int(row["n_areas"]),
                 travel_ticks=int(row["travel_ticks"]), end_tick=_last_tick(row), title=_title(row),
                 correct_area=int(row["correct_area"]) if pd.notna(row["correct_area"]) else -1)


def _last_tick(row) -> int:
    from ..result import last_simulated_tick
    return int(last_simulated_tick(_MaxTicks(int(row["max_ticks"])), int(row["end_tick"]), str(row["reason"])))


@dataclass
class _MaxTicks:
    max_ticks: int


def _title(row) -> str:
    return (f"{row['algorithm']}, {row['env']}, preset {row['preset']}, {int(row['n_robots'])} robots, "
            f"seed {int(row['seed'])}, "
            f"run {row['run_id']} ({row['reason']} at tick {int(row['end_tick']):,})")


# --- what each frame shows --------------------------------------------------------------------

def frame_ticks(end_tick: int, *, fps: float, ticks_per_frame: int | None = None,
                duration: float | None = None) -> np.ndarray:
    """The tick each frame shows: 0, tpf, 2 tpf, ... and the last tick. ``duration``
    (seconds) sets ticks_per_frame when it is not given."""
    if ticks_per_frame is None:
        frames = max(2, int(round((duration or DEFAULT_DURATION) * fps)))
        ticks_per_frame = max(1, math.ceil(end_tick / (frames - 1)))
    n = end_tick // ticks_per_frame + 1
    if n + 1 > MAX_FRAMES:
        raise ConfigError(f"the movie would have {n + 1:,} frames, more than {MAX_FRAMES:,}: raise "
                          f"--ticks-per-frame (now {ticks_per_frame:,}) or shorten --duration")
    ticks = np.arange(n, dtype=np.int64) * ticks_per_frame
    if ticks[-1] < end_tick:
        ticks = np.append(ticks, end_tick)
    return ticks


def robot_frames(movie: Movie, ticks: np.ndarray) -> dict:
    """Each robot's state at each frame's tick (after that tick's changes), [F, N] arrays:
    ``phase``, ``area``, ``opinion``, ``since`` (tick the phase began). Before its first
    row a robot nests, undecided (every run starts so)."""
    tr = movie.trace
    F, N = len(ticks), movie.n_robots
    phase = np.full((F, N), NESTING, np.int64)
    area = np.full((F, N), -1, np.int64)
    opinion = np.full((F, N), -1, np.int64)
    since = np.zeros((F, N), np.int64)
    robot = tr["robot"].to_numpy()
    mine = robot >= 0
    t = tr["tick"].to_numpy()[mine]
    ph = np.array([_CODE[p] for p in tr["phase"].to_numpy()[mine]], dtype=np.int64) if mine.any() \
        else np.zeros(0, np.int64)
    ar = tr["area"].to_numpy()[mine]
    op = tr["opinion"].to_numpy()[mine]
    rb = robot[mine]
    order = np.argsort(rb, kind="stable")  # each robot's rows, still in tick order
    bounds = np.searchsorted(rb[order], np.arange(N + 1))
    for i in range(N):
        rows = order[bounds[i]:bounds[i + 1]]
        if rows.size == 0:
            continue
        j = np.searchsorted(t[rows], ticks, side="right") - 1
        has = j >= 0
        jj = rows[np.maximum(j, 0)]
        phase[has, i] = ph[jj][has]
        area[has, i] = ar[jj][has]
        since[has, i] = t[jj][has]
        # a lost robot's opinion is its last one (not drawn, not counted)
        op_i = op[jj]
        if (ph[rows] == LOST).any():
            last_op = op[rows[ph[rows] != LOST][-1]] if (ph[rows] != LOST).any() else -1
            op_i = np.where(ph[jj] == LOST, last_op, op_i)
        opinion[has, i] = op_i[has]
    return {"phase": phase, "area": area, "opinion": opinion, "since": since}


def event_flashes(movie: Movie, ticks: np.ndarray) -> np.ndarray:
    """[F, K] brightness of each area's flash: 1 in a frame with a hazard event there
    (since the previous frame), 0.3 in the frame after, else 0."""
    tr = movie.trace
    ev = tr[tr["phase"] == "event"]
    F, K = len(ticks), movie.n_areas
    new = np.zeros((F, K))
    for k in range(K):
        et = np.sort(ev["tick"].to_numpy()[ev["area"].to_numpy() == k])
        cum = np.searchsorted(et, ticks, side="right")
        new[:, k] = np.diff(np.concatenate([[0], cum])) > 0
    flash = new.copy()
    flash[1:] = np.maximum(flash[1:], 0.3 * new[:-1])
    return flash


def opinion_fractions(states: dict, n_areas: int) -> np.ndarray:
    """[F, K+1] fraction of surviving robots per opinion (last column: undecided)."""
    alive = states["phase"] != LOST
    op = np.where(states["opinion"] >= 0, states["opinion"], n_areas)
    out = np.zeros((op.shape[0], n_areas + 1))
    n = np.maximum(alive.sum(axis=1), 1)
    for k in range(n_areas + 1):
        out[:, k] = ((op == k) & alive).sum(axis=1) / n
    return out


# --- the arena ------------------------------------------------------------------------------

NEST_R = 1.0


@dataclass
class Arena:
    """Where things are drawn (data units, equal aspect)."""

    K: int
    centre: np.ndarray       # [K, 2] area centres
    half: np.ndarray         # [K, 2] half width and height of each area's rectangle
    door_nest: np.ndarray    # [K, 2] where the way to area k leaves the nest disc
    door_area: np.ndarray    # [K, 2] where it enters the area
    perp: np.ndarray         # [K, 2] unit normal of the way (robots' lanes)
    xlim: tuple
    ylim: tuple


def arena(K: int) -> Arena:
    """Two areas: bands left (area 0) and right (area 1) of the nest, as the paper's Fig. 1.
    More: squares on a circle around the nest, area 0 on the left, then clockwise."""
    if K == 2:
        centre = np.array([[-3.9, 0.0], [3.9, 0.0]])
        half = np.array([[0.8, 2.1], [0.8, 2.1]])
        xlim, ylim = (-4.9, 4.9), (-2.35, 3.0)
    else:
        ang = math.pi - 2 * math.pi * np.arange(K) / K
        ring = 3.3
        centre = ring * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        half = np.full((K, 2), 0.85)
        xlim, ylim = (-4.7, 4.7), (-4.7, 5.3)
    u = centre / np.linalg.norm(centre, axis=1, keepdims=True)
    door_nest = NEST_R * u
    # where the ray from the nest's centre meets the rectangle's near side
    scale = np.min(np.where(np.abs(u) > 1e-9, (np.abs(centre) - half) / np.maximum(np.abs(u), 1e-9), np.inf), axis=1)
    door_area = u * scale[:, None]
    perp = np.stack([-u[:, 1], u[:, 0]], axis=1)
    return Arena(K, centre, half, door_nest, door_area, perp, xlim, ylim)


def spots(N: int, K: int, geo: Arena, seed: int = 20240) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each robot's own spot in the nest [N, 2], in each area [K, N, 2], and its lane
    offset on the ways [N] (fixed, so a robot stays put while its phase lasts)."""
    rng = np.random.default_rng(seed)
    r = 0.85 * NEST_R * np.sqrt(rng.uniform(size=N))
    a = rng.uniform(0, 2 * math.pi, size=N)
    nest = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    inner = geo.half - 0.15
    area = geo.centre[:, None, :] + rng.uniform(-1, 1, size=(K, N, 2)) * inner[:, None, :]
    lane = rng.uniform(-0.3, 0.3, size=N)
    return nest, area, lane


def positions(states: dict, f: int, geo: Arena, nest_xy, area_xy, lane, travel: int, tick: int) -> np.ndarray:
    """[N, 2] where each robot is drawn in frame f (NaN: lost)."""
    ph, ar, since = states["phase"][f], states["area"][f], states["since"][f]
    N = len(ph)
    xy = nest_xy.copy()
    idx = np.arange(N)
    k = np.maximum(ar, 0)
    meas = ph == MEASURING
    xy[meas] = area_xy[k[meas], idx[meas]]
    moving = (ph == LEAVING) | (ph == RETURNING)
    if moving.any():
        s = np.clip((tick - since[moving]) / max(travel, 1), 0.0, 1.0)
        s = np.where(ph[moving] == LEAVING, s, 1.0 - s)
        km = k[moving]
        start, stop = geo.door_nest[km], geo.door_area[km]
        xy[moving] = start + s[:, None] * (stop - start) + lane[moving, None] * geo.perp[km]
    xy[ph == LOST] = np.nan
    return xy


# --- drawing --------------------------------------------------------------------------------

def check_output(out: str | os.PathLike) -> tuple[Path, str]:
    """The output file and its kind ('gif' or 'mp4'); refuse an unknown suffix, an
    output that cannot be written, and MP4 without the video extra, before any run."""
    if isinstance(out, str) and not out.strip():
        raise ConfigError("--out is empty; give a file name ending in .gif or .mp4")
    path = Path(out)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ConfigError(f"--out {path}: unknown suffix {path.suffix or '(none)'!r}; use .gif or .mp4")
    if path.is_dir():
        raise OutputError(f"cannot write {path}: it is a directory")
    from ..result import check_writable
    check_writable(path.parent if str(path.parent) else Path("."))
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError(f"cannot write {path}: the file is not writable")
    if suffix == ".mp4":
        ffmpeg_exe()
    return path, suffix[1:]


def ffmpeg_exe() -> str:
    """The ffmpeg of the imageio-ffmpeg package (the video extra)."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ConfigError(f"MP4 needs ffmpeg from the imageio-ffmpeg package: {VIDEO_INSTALL} "
                          f"(or write a .gif)") from None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError as e:
        raise ConfigError(f"imageio-ffmpeg has no ffmpeg binary for this machine ({e}); write a .gif") from None


def render(movie: Movie, out: str | os.PathLike, *, fps: float = 15.0, ticks_per_frame: int | None = None,
           duration: float | None = None, dpi: int = 80, progress: bool | None = None) -> dict:
    """Draw ``movie`` into ``out`` (.gif or .mp4); returns what was drawn (frames,
    ticks_per_frame, seconds). ``progress``: a rich progress bar (default: when stderr is
    a terminal)."""
    path, kind = check_output(out)
    ticks = frame_ticks(movie.end_tick, fps=fps, ticks_per_frame=ticks_per_frame, duration=duration)
    import matplotlib
    import matplotlib.ticker
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Rectangle

    N, K = movie.n_robots, movie.n_areas
    states = robot_frames(movie, ticks)
    flash = event_flashes(movie, ticks)
    frac = opinion_fractions(states, K)
    geo = arena(K)
    nest_xy, area_xy, lane = spots(N, K, geo)
    colours = [AREA_COLOURS[k % len(AREA_COLOURS)] for k in range(K)]
    palette = np.array([matplotlib.colors.to_rgba(c) for c in colours + [UNDECIDED]])

    height = 5.6 if K == 2 else 7.4
    fig = Figure(figsize=(7.2, height), dpi=dpi)
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(2, 1, height_ratios=[3.0 if K == 2 else 4.6, 1.0], hspace=0.28,
                          left=0.07, right=0.98, top=0.93, bottom=0.09)
    ax = fig.add_subplot(gs[0])
    ax.set_xlim(*geo.xlim)
    ax.set_ylim(*geo.ylim)
    ax.set_aspect("equal")
    ax.axis("off")
    fig.suptitle(movie.title, fontsize=8.5)
    # the transition zone: everything inside the arena's border that is not an area or the nest
    x0, x1 = geo.xlim[0] + 0.05, geo.xlim[1] - 0.05
    y0, y1 = geo.ylim[0] + 0.05, (geo.ylim[1] - 0.45)
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="white", edgecolor="0.35", lw=1.2))
    if K == 2:
        ax.text(0, y0 + 0.15, "transition zone", ha="center", va="bottom", fontsize=7, color="0.45")
    else:  # an area sits at the bottom
        ax.text(x0 + 0.12, y0 + 0.12, "transition zone", ha="left", va="bottom", fontsize=7, color="0.45")
    flashes = []
    for k in range(K):
        c, h = geo.centre[k], geo.half[k]
        ax.add_patch(Rectangle(c - h, 2 * h[0], 2 * h[1], facecolor=colours[k], alpha=0.22,
                               edgecolor=colours[k], lw=1.5))
        fl = Rectangle(c - h, 2 * h[0], 2 * h[1], facecolor="yellow", edgecolor="black", lw=2.5,
                       alpha=0.0, zorder=2)
        ax.add_patch(fl)
        flashes.append(fl)
        safer = " (safer)" if k == movie.correct_area else ""
        ax.text(c[0], c[1] + h[1] + 0.07, f"area {k}{safer}", ha="center", va="bottom", fontsize=7.5,
                color=colours[k])
    for k in range(K):  # the ways
        a, b = geo.door_nest[k], geo.door_area[k]
        ax.plot([a[0], b[0]], [a[1], b[1]], color="0.85", lw=6, solid_capstyle="butt", zorder=1.05)
    ax.add_patch(Circle((0, 0), NEST_R, facecolor="#cdeccd", edgecolor="forestgreen", lw=1.5, zorder=1.2))
    ax.text(0, -NEST_R - 0.08, "nest", ha="center", va="top", fontsize=7.5, color="forestgreen")
    dots = ax.scatter(nest_xy[:, 0], nest_xy[:, 1], s=max(6.0, min(36.0, 2400.0 / max(N, 1))),
                      c=[palette[K]] * N, edgecolors="black", linewidths=0.4, zorder=3)
    # the labels are background; each frame draws only the numbers (text is the costly part)
    top = geo.ylim[1] - 0.05
    ax.text(geo.xlim[0] + 0.1, top, "tick", ha="left", va="top", fontsize=9, family="monospace")
    clock = ax.text(geo.xlim[0] + 0.75, top, "", ha="left", va="top", fontsize=9, family="monospace")
    phases_shown = (NESTING, LEAVING, MEASURING, RETURNING, LOST)
    span = geo.xlim[1] - geo.xlim[0]
    counts = []
    for j, p in enumerate(phases_shown):
        x = geo.xlim[0] + span * (0.36 + 0.13 * j)
        ax.text(x, top, TRACE_PHASES[p], ha="right", va="top", fontsize=7.5)
        counts.append(ax.text(x + 0.08, top, "", ha="left", va="top", fontsize=7.5))

    strip = fig.add_subplot(gs[1])
    strip.set_xlim(0, max(int(ticks[-1]), 1))
    strip.set_ylim(0, 1.06)
    strip.set_ylabel("fraction", fontsize=8)
    strip.set_xlabel("tick", fontsize=8)
    strip.tick_params(labelsize=7)
    strip.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(_tick_label))
    lines = []
    for k in range(K + 1):
        label = f"area {k}" if k < K else "undecided"
        (ln,) = strip.plot([], [], color=colours[k] if k < K else UNDECIDED, lw=1.6, label=label)
        lines.append(ln)
    strip.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=6.5, frameon=False) \
        if K > 4 else strip.legend(loc="upper right", fontsize=6.5, ncol=K + 1, frameon=False)
    cursor = strip.axvline(0, color="0.3", lw=0.8)

    def draw(f: int) -> None:
        t = int(ticks[f])
        dots.set_offsets(positions(states, f, geo, nest_xy, area_xy, lane, movie.travel_ticks, t))
        op = states["opinion"][f]
        dots.set_facecolors(palette[np.where(op >= 0, op, K)])
        for k in range(K):
            flashes[k].set_alpha(0.6 * flash[f, k])
        clock.set_text(f"{t:,}")
        ph = states["phase"][f]
        for p, text in zip(phases_shown, counts):
            text.set_text(str(int((ph == p).sum())))
        for k in range(K + 1):
            lines[k].set_data(ticks[:f + 1], frac[:f + 1, k])
        cursor.set_xdata([t, t])

    dynamic = [*flashes, dots, clock, *counts, *lines, cursor]
    for artist in dynamic:  # drawn each frame over the background (below), not with it
        artist.set_animated(True)

    if kind == "gif":
        writer = _PillowFrames(fps=fps)
    else:
        matplotlib.rcParams["animation.ffmpeg_path"] = ffmpeg_exe()
        writer = _FFMpegFrames(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
    fd, tmp = tempfile.mkstemp(prefix=".tmp-animate-", suffix=path.suffix.lower(), dir=path.parent or ".")
    os.close(fd)
    show = sys.stderr.isatty() if progress is None else progress
    canvas = fig.canvas
    try:
        with _progress(show, len(ticks)) as advance:
            with writer.saving(fig, tmp, dpi):
                # the background (arena, axes, labels: most of the drawing time is text) is
                # drawn once; each frame restores it and draws only what moves
                canvas.draw()
                background = canvas.copy_from_bbox(fig.bbox)
                for f in range(len(ticks)):
                    draw(f)
                    canvas.restore_region(background)
                    for artist in dynamic:
                        if artist.get_alpha() != 0.0:
                            artist.axes.draw_artist(artist)
                    writer.grab_frame()
                    advance()
        os.replace(tmp, path)
    except OSError as e:
        raise OutputError(f"cannot write {path}: {e.strerror or e}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    tpf = int(ticks[1] - ticks[0]) if len(ticks) > 1 else 1
    return {"path": path, "frames": len(ticks), "ticks_per_frame": tpf, "seconds": len(ticks) / fps}


def _tick_label(x, _pos=None) -> str:
    for size, unit in ((1e6, "M"), (1e3, "k")):
        if abs(x) >= size:
            return f"{x / size:g}{unit}"
    return f"{x:g}"


def _writers():
    """Writers that take the frame already drawn on the canvas (the base classes draw the
    whole figure again for every frame)."""
    from matplotlib import animation
    from PIL import Image

    class PillowFrames(animation.PillowWriter):
        """matplotlib's Pillow writer, each frame reduced to 128 colours as it comes
        (Pillow would otherwise reduce every frame at the end, slowly)."""

        def grab_frame(self, **savefig_kwargs):
            rgba = np.asarray(self.fig.canvas.buffer_rgba())
            im = Image.fromarray(np.ascontiguousarray(rgba[:, :, :3]), "RGB")
            self._frames.append(im.quantize(colors=128, method=Image.Quantize.FASTOCTREE,
                                            dither=Image.Dither.NONE))

    class FFMpegFrames(animation.FFMpegWriter):
        """matplotlib's ffmpeg writer, fed the canvas's pixels (raw RGBA frames)."""

        def grab_frame(self, **savefig_kwargs):
            self._proc.stdin.write(bytes(self.fig.canvas.buffer_rgba()))

    return PillowFrames, FFMpegFrames


def _PillowFrames(**kw):
    return _writers()[0](**kw)


def _FFMpegFrames(**kw):
    return _writers()[1](**kw)


class _progress:
    """A rich progress bar of the frames on stderr (transient), or nothing."""

    def __init__(self, show: bool, total: int):
        self.show, self.total = show, total

    def __enter__(self):
        if not self.show:
            return lambda: None
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn, TimeRemainingColumn

        self.bar = Progress("frames", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                            TimeRemainingColumn(), console=Console(stderr=True), transient=True)
        self.bar.__enter__()
        task = self.bar.add_task("frames", total=self.total)
        return lambda: self.bar.advance(task)

    def __exit__(self, *exc):
        if self.show:
            self.bar.__exit__(*exc)
        return False
