"""The summary `gammaswarm run` prints (numbers from :func:`gammaswarm.analysis.summarize_runs`)."""

from __future__ import annotations

from rich.table import Table

from .clitools import make_console


def _fmt(x: float) -> str:
    if x != x:
        return "n/a"
    return f"{x:.3g}" if abs(x) < 1e4 else f"{x:.3e}"


def print_run_summary(res, out=None, quiet: bool = False) -> None:
    from .analysis import summarize_runs

    s = summarize_runs(res.runs)
    s["fully_correct"] = int(round(s["fully_correct"] * res.runs["accuracy"].notna().sum())) \
        if s["fully_correct"] == s["fully_correct"] else 0
    p = res.params
    console = make_console()
    line = (f"{p.algorithm} {p.env} {p.termination}: {s['runs']} runs, accuracy {_fmt(s['accuracy_mean'])}"
            f" ({s['fully_correct']} fully correct), median end tick {_fmt(s['end_tick_median'])},"
            f" timeouts {s['timeouts']}, median events observed {_fmt(s['events_median'])}")
    if quiet:
        print(line)
        return
    title = (f"gammaswarm run: {p.algorithm}, env {p.env} {list(p.rates)}, termination {p.termination}, "
             f"preset {p.preset}")
    t = Table(title=title if console.is_terminal else None)  # off a terminal: a line of its own
    for col in ("runs", "accuracy (mean)", "fully correct", "end tick (median)", "timeouts",
                "events observed (median)", "wall s"):
        t.add_column(col, justify="right")
    t.add_row(str(s["runs"]), _fmt(s["accuracy_mean"]), str(s["fully_correct"]), _fmt(s["end_tick_median"]),
              str(s["timeouts"]), _fmt(s["events_median"]), f"{res.meta.get('wall_s', float('nan')):.2f}")
    if not console.is_terminal:
        console.print(title, markup=False)
    console.print(t)
    if out is not None:
        console.print(f"wrote {out}/runs, {out}/timeseries" + "".join(
            f", {out}/{n}" for n in ("samples", "robots", "events", "trace") if getattr(res, n) is not None), markup=False)
