"""How much memory a batch of runs needs, known before anything is allocated.

Every engine buffer (``engine/layout.py``) has the shape ``[reps, ...]``, so its size per
repetition is read off the buffers layout.py allocates for zero repetitions: no memory is
used, and a buffer added to layout.py is counted without a change here. To the buffers
come the result tables at their largest (a timeseries row every ``record_every`` ticks up
to ``max_ticks``, the engine's sample capacity, a row per robot), counted
``TABLE_COPIES`` times for the copies made on the way from the buffers to pandas and to
Parquet. The estimate errs on the generous side: runs that end early use less.

The limit is ``$GAMMASWARM_MEMORY_LIMIT`` (bytes, or with a unit: ``512M``, ``8G``) when
set, else what the machine can still give: ``MemAvailable`` of ``/proc/meminfo``, or the
cgroup's limit less its usage when that is smaller (a container, a batch job). A sweep
gives each local worker an equal share.

A batch larger than the limit runs in smaller blocks of repetitions (the results do not
depend on the blocks); one that cannot fit even one repetition is refused with one line
naming the estimate, the limit and the parameter that makes most of it.

The trace (``trace=True``) has a limit of its own, in rows: a run whose trace could hold
more than ``TRACE_LIMIT`` rows (``$GAMMASWARM_TRACE_LIMIT`` when set; the bound is
``engine.layout.trace_rows_bound``) is refused by :func:`check_trace` in one line naming
the bound and the limit; its buffer and table, at the engine's first guess, count in
the memory estimate like the other records.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .params import ConfigError, Params

__all__ = ["RepMemory", "rep_memory", "memory_limit", "format_bytes", "batch_reps", "check_run",
           "check_rerun", "record_rows", "check_trace", "trace_limit", "ENV_LIMIT", "ENV_TRACE_LIMIT", "TRACE_LIMIT"]

ENV_LIMIT = "GAMMASWARM_MEMORY_LIMIT"
ENV_TRACE_LIMIT = "GAMMASWARM_TRACE_LIMIT"
TRACE_LIMIT = 10_000_000  # rows one run's trace may hold at most (check_trace)
TABLE_COPIES = 3          # records copied out of the buffers, the DataFrames, Arrow/Parquet
RUNS_ROW_BYTES = 4096     # one runs row: ~60 columns, strings as Python objects
INT = 8                   # bytes of an int64/float64 column value or an object pointer
SIZE_PARAMETERS = ("n_robots", "ci_window", "base_window", "record_every", "max_ticks", "feedback_delay")


@dataclass(frozen=True)
class RepMemory:
    """Bytes one repetition needs: ``engine`` (buffers, freed after the batch) and
    ``tables`` (its rows in the result, kept)."""

    engine: int
    tables: int

    @property
    def peak(self) -> int:
        """While its batch runs: the buffers and every copy of its tables."""
        return self.engine + TABLE_COPIES * self.tables


def _buffer_bytes(buffers) -> int:
    return sum(math.prod(a.shape[1:]) * a.itemsize for a in buffers)


def record_rows(p: Params, samples: bool, events: bool, trace: bool = False) -> tuple[int, int, int]:
    """Rows of samples, of events and of trace state changes one repetition is sized for:
    what the engine makes room for at first (``layout.sample_capacity_guess``,
    ``event_capacity_guess``, at most 5·10^6 each; ``trace_capacity_guess``), or, for a
    run that cannot stop before ``max_ticks`` (``termination = none``), the most samples
    and events it can record there when that is more: every robot watching the busiest
    area (samples), every area's events (events). A run that stops at consensus and
    records more than its room is rerun with room only when :func:`check_rerun` finds
    it fits. The trace's events are the events log's."""
    from .engine.layout import event_capacity_guess, sample_capacity_guess, trace_capacity_guess

    s = sample_capacity_guess(p) if samples else 0
    e = event_capacity_guess(p) if events or trace else 0
    t = trace_capacity_guess(p) if trace else 0
    if p.termination == "none":
        top = max([max(p.rates)] + [max(row[1:]) for row in p.rate_changes])
        if samples:
            s = max(s, int(min(p.n_robots * (top + p.false_alarm_rate) * p.max_ticks, 2.0**62)))
        if events or trace:
            e = max(e, int(min(1.5 * top * p.n_areas * p.max_ticks + 64, 2.0**62)))
    return s, e, t


#: bytes of the engine's buffers per sample (robot, area, tick, x, from_arrival), per
#: event (tick, area, watchers) and per trace row (tick, robot, phase, area, opinion):
#: engine/layout.py, allocate_output
SAMPLE_BUFFER_BYTES = 4 * INT + 1
EVENT_BUFFER_BYTES = 3 * INT
TRACE_BUFFER_BYTES = 5 * INT
SAMPLE_ROW_BYTES = 8 * INT       # run_id point rep robot area tick x from_arrival
EVENT_ROW_BYTES = 7 * INT        # run_id point rep seed tick area watchers
TRACE_ROW_BYTES = 8 * INT        # run_id point rep tick robot phase area opinion
#: most rows one table of one call may have: a Parquet file's pages and pyarrow's string
#: column (run_id) count in int32
MAX_TABLE_ROWS = 2**31 - 1


def _engine_bytes(p: Params, samples: bool, events: bool, trace: bool = False,
                  room: tuple | None = None) -> int:
    """The engine's buffers for one repetition; ``room``: the pending-feedback rings'
    sizes (default: the first ones, layout.feedback_room)."""
    from .engine.layout import allocate_output, allocate_state

    s, e, t = record_rows(p, samples, events, trace)
    if s * SAMPLE_BUFFER_BYTES + e * EVENT_BUFFER_BYTES + t * TRACE_BUFFER_BYTES >= 2**62:
        return 2**63
    u64 = np.uint64
    try:
        st = allocate_state(p, 0, np.zeros((0, 4), u64), np.zeros((0, p.n_areas, 4), u64),
                            np.zeros((0, 4), u64), room=room)
        out = allocate_output(p, 0, s, e, t)
    except (ValueError, OverflowError, MemoryError):  # a dimension beyond what numpy can index
        return 2**63
    return _buffer_bytes(st) + _buffer_bytes(out)


def _table_bytes(p: Params, samples: bool, robots: bool, events: bool, trace: bool = False) -> int:
    from .engine.layout import timeseries_rows

    K = p.n_areas
    s, e, t = record_rows(p, samples, events, trace)
    rows = RUNS_ROW_BYTES
    rows += timeseries_rows(p) * (6 + K) * INT           # run_id point rep tick n_undecided n_k events
    rows += s * SAMPLE_ROW_BYTES
    if robots:
        rows += p.n_robots * (5 + 4 * K) * INT           # run_id point rep robot opinion a_k b_k events_k visits_k
    if events:
        rows += e * EVENT_ROW_BYTES
    if trace:
        rows += (t + e) * TRACE_ROW_BYTES
    return rows


_CACHE: dict = {}
_INTEGERS = None


def _signature(p: Params, samples: bool, robots: bool, events: bool = False,
               trace: bool = False) -> tuple:
    """Buffer shapes and table rows follow from the integer parameters, the number of
    areas and the sample and event capacities: many design points share one."""
    global _INTEGERS
    if _INTEGERS is None:
        from operator import attrgetter

        from .params import PARAMETERS
        _INTEGERS = attrgetter(*(n for n, f in PARAMETERS.items() if isinstance(f.default, int)))
    ints = _INTEGERS(p)
    capacities = record_rows(p, samples, events, trace) if samples or events or trace else None
    return ints, p.n_areas, samples, robots, events, trace, capacities


def rep_memory(p: Params, *, samples: bool = False, robots: bool = False, events: bool = False,
               trace: bool = False, signature: tuple | None = None) -> RepMemory:
    """What one repetition of ``p`` needs (the reference twin keeps less state than the
    compiled engine; the engine's figure bounds both). ``signature``: ``_signature(p,
    samples, robots, events)`` when the caller has it already."""
    key = signature or _signature(p, samples, robots, events, trace)
    hit = _CACHE.get(key)
    if hit is None:
        hit = RepMemory(_engine_bytes(p, samples, events, trace),
                        _table_bytes(p, samples, robots, events, trace))
        if len(_CACHE) > 4096:
            _CACHE.clear()
        _CACHE[key] = hit
    return hit


# --- the limit -------------------------------------------------------------------------------

_UNITS = {"": 1, "B": 1, "K": 2**10, "KB": 2**10, "M": 2**20, "MB": 2**20, "G": 2**30, "GB": 2**30,
          "T": 2**40, "TB": 2**40}


def parse_bytes(text: str) -> int:
    """``"8G"`` -> 8 * 2**30; plain numbers are bytes."""
    s = text.strip().upper().replace(" ", "").replace("IB", "B")
    number = s.rstrip("KMGTB")
    unit = s[len(number):]
    if unit not in _UNITS:
        raise ValueError(text)
    value = float(number) * _UNITS[unit]
    if not math.isfinite(value) or value <= 0:
        raise ValueError(text)
    return int(value)


def _meminfo_available() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup_available() -> int | None:
    """The cgroup's limit less its usage (v2, else v1), None when unlimited or unknown."""
    for limit_file, usage_file in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                                   ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                                    "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        try:
            raw = Path(limit_file).read_text().strip()
            if raw == "max":
                return None
            limit, usage = int(raw), int(Path(usage_file).read_text().strip())
        except (OSError, ValueError):
            continue
        if limit >= 2**60:  # v1's "unlimited"
            return None
        return max(limit - usage, 0)
    return None


def memory_limit() -> tuple[int, str]:
    """(bytes a batch may use, where that figure comes from)."""
    env = os.environ.get(ENV_LIMIT)
    if env:
        try:
            return parse_bytes(env), ENV_LIMIT
        except ValueError:
            raise ConfigError(f"{ENV_LIMIT} must be a size such as 8G or 512M, got {env!r}") from None
    found = [(v, name) for v, name in ((_meminfo_available(), "MemAvailable in /proc/meminfo"),
                                       (_cgroup_available(), "the cgroup's memory limit less its use"))
             if v is not None]
    if not found:
        try:
            return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), "physical memory"
        except (ValueError, OSError, AttributeError):
            return 2**63, "no known limit"
    return min(found)


def format_bytes(n: float) -> str:
    """1234567 -> '1.2 MB' (powers of 1024, as free(1) shows them)."""
    if n >= 2**62:
        return "more than any machine has"
    for unit, size in (("TB", 2**40), ("GB", 2**30), ("MB", 2**20), ("KB", 2**10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} B"


# --- checks ----------------------------------------------------------------------------------

def _culprit(p: Params, samples: bool, robots: bool, events: bool, trace: bool = False) -> str:
    """The size parameter that makes most of the estimate ('' when none stands out)."""
    from .params import PARAMETERS

    full = rep_memory(p, samples=samples, robots=robots, events=events, trace=trace).peak
    best, saved = "", 0
    for name in SIZE_PARAMETERS:
        default = PARAMETERS[name].default
        if getattr(p, name) == default:
            continue
        try:
            smaller = rep_memory(p.replace(**{name: default}), samples=samples, robots=robots,
                                 events=events, trace=trace).peak
        except ConfigError:
            continue
        if full - smaller > saved:
            best, saved = f"{name}={getattr(p, name)}", full - smaller
    if (samples or events or trace) and not best:
        return "recording " + " and ".join(t for t, on in (("samples", samples), ("events", events),
                                                            ("the trace", trace)) if on)
    return best if saved > full / 2 else ""


def _too_big(what: str, need: int, limit: int, source: str, culprit: str) -> ConfigError:
    why = f", mostly for {culprit}" if culprit else ""
    return ConfigError(f"{what} needs about {format_bytes(need)} of memory{why}, more than the "
                       f"{format_bytes(limit)} available ({source})")


def _check_pending(p: Params, samples: bool, events: bool, trace: bool, m: RepMemory, lim: int,
                   source: str) -> None:
    """feedback_delay: the pending measurements' ring starts small and grows when a run
    needs more (engine.run_batch), never past ``feedback.slots_bound``; a repetition with
    the ring at that bound must fit."""
    from .engine.feedback import slots_bound
    from .engine.layout import feedback_room

    slots = slots_bound(p)
    worst = _engine_bytes(p, samples, events, trace, room=(slots, feedback_room(p)[1]))
    need = worst + TABLE_COPIES * m.tables
    if need > lim:
        raise ConfigError(f"feedback_delay={p.feedback_delay} can keep up to {slots} measurements "
                          f"pending per robot: one repetition needs about {format_bytes(need)} of "
                          f"memory, more than the {format_bytes(lim)} available ({source})")


def batch_reps(p: Params, reps: int, *, samples: bool = False, robots: bool = False,
               events: bool = False, trace: bool = False, limit: tuple[int, str] | None = None,
               what: str = "one repetition") -> int:
    """How many of ``reps`` repetitions to run in one call so that it fits the memory
    limit (``reps`` when all fit); raise ConfigError when not even one does, or when the
    tables of all ``reps`` (kept together in the result) do not."""
    lim, source = limit or memory_limit()
    if samples or events or trace:
        _check_rows(p, reps, samples, events, trace)
    m = rep_memory(p, samples=samples, robots=robots, events=events, trace=trace)
    if m.peak > lim:
        raise _too_big(what, m.peak, lim, source, _culprit(p, samples, robots, events, trace))
    if p.feedback_delay > 0:
        _check_pending(p, samples, events, trace, m, lim, source)
    if reps * m.peak <= lim:
        return reps
    kept = 2 * reps * m.tables  # the blocks' tables and their concatenation
    if kept + m.peak > lim:
        raise ConfigError(f"the tables of {reps} repetitions need about {format_bytes(kept)} of "
                          f"memory, more than the {format_bytes(lim)} available ({source}); run "
                          f"fewer repetitions at a time (a sweep file streams them to disk)")
    return max(1, min(reps, (lim - kept) // m.peak))


def _check_rows(p: Params, reps: int, samples: bool, events: bool, trace: bool = False) -> None:
    """Refuse records whose table would exceed what one Parquet file takes."""
    s, e, t = record_rows(p, samples, events, trace)
    for name, rows in (("samples", s), ("events", e if events else 0), ("the trace", t + e if trace else 0)):
        if rows and rows * min(reps, 64) > MAX_TABLE_ROWS:
            raise ConfigError(f"recording {name} may give ~{rows:.3g} rows a repetition, more than the "
                              f"{MAX_TABLE_ROWS} rows one Parquet table takes in a block of "
                              f"{min(reps, 64)} repetitions; lower max_ticks or n_robots")


def check_rerun(p: Params, reps: int, reruns: int, sample_rows: int, event_rows: int,
                held: int, trace_rows: int = 0) -> None:
    """Before the engine reruns ``reruns`` of ``reps`` repetitions whose samples, events
    or trace overflowed their room, with room for ``sample_rows``, ``event_rows`` and
    ``trace_rows`` each (``held``: bytes of the buffers it holds already): refuse
    (ConfigError, one line) when those buffers and the records' tables would not fit the
    memory limit, or a table would exceed what one Parquet file takes."""
    lim, source = memory_limit()
    need = (held + reruns * (sample_rows * SAMPLE_BUFFER_BYTES + event_rows * EVENT_BUFFER_BYTES
                             + trace_rows * TRACE_BUFFER_BYTES)
            + TABLE_COPIES * reps * (sample_rows * SAMPLE_ROW_BYTES + event_rows * EVENT_ROW_BYTES
                                     + trace_rows * TRACE_ROW_BYTES))
    rows = max(sample_rows, event_rows, trace_rows + event_rows if trace_rows else 0) * reps
    what = " and ".join(f"{n:,} {name}" for name, n in (("samples", sample_rows), ("events", event_rows),
                                                         ("trace rows", trace_rows)) if n)
    if rows > MAX_TABLE_ROWS:
        raise ConfigError(f"a repetition recorded up to {what}: {reps} of them make more than the "
                          f"{MAX_TABLE_ROWS} rows one Parquet table takes; lower max_ticks or record less")
    if need > lim:
        raise ConfigError(f"a repetition recorded up to {what}, more than sized for; recording "
                          f"them needs about {format_bytes(need)} of memory, more than the "
                          f"{format_bytes(lim)} available ({source}); lower max_ticks, record less, "
                          f"or raise {ENV_LIMIT}")


def worker_share(p: Params, reps: int, workers: int, *, samples: bool = False, robots: bool = False,
                 events: bool = False, trace: bool = False, what: str = "one repetition") -> int:
    """Each of ``workers`` local processes' share of the memory limit; raise ConfigError
    when a task of ``reps`` repetitions of ``p`` (the hungriest point of a sweep) cannot
    run in it, even in smaller blocks."""
    lim, source = memory_limit()
    share = lim // max(workers, 1)
    shared = f"{source}, shared by {workers} workers" if workers > 1 else source
    try:
        if trace:
            check_trace(p)
        batch_reps(p, reps, samples=samples, robots=robots, events=events, trace=trace,
                   limit=(share, shared), what=what)
    except ConfigError as e:
        hint = ""
        if workers > 1 and rep_memory(p, samples=samples, robots=robots, events=events,
                                      trace=trace).peak <= lim:
            hint = "; use fewer --workers"
        raise ConfigError(f"{e}{hint}") from None
    return share


def check_run(p: Params, reps: int, *, block: int, samples: bool = False, robots: bool = False,
              events: bool = False, trace: bool = False) -> None:
    """Refuse a ``gammaswarm run`` that cannot fit in memory (or whose trace could exceed
    the trace limit), before anything runs."""
    if trace:
        check_trace(p)
    batch_reps(p, reps, samples=samples, robots=robots, events=events, trace=trace)


# --- the trace -------------------------------------------------------------------------------

def trace_limit() -> tuple[int, str]:
    """(rows one run's trace may hold, where that figure comes from): ``$GAMMASWARM_TRACE_LIMIT``
    (a whole number of rows) when set, else TRACE_LIMIT."""
    env = os.environ.get(ENV_TRACE_LIMIT)
    if env:
        try:
            value = int(float(env.replace("_", "")))
            if value < 1 or value != float(env.replace("_", "")):
                raise ValueError(env)
        except ValueError:
            raise ConfigError(f"{ENV_TRACE_LIMIT} must be a whole number of rows such as 1e7, "
                              f"got {env!r}") from None
        return value, ENV_TRACE_LIMIT
    return TRACE_LIMIT, "the default; set GAMMASWARM_TRACE_LIMIT to change it"


def check_trace(p: Params) -> None:
    """Refuse a run whose trace could hold more rows than the trace limit (the bound of
    ``engine.layout.trace_rows_bound``: every cycle as short as the model allows), in one
    line naming the bound and the limit."""
    from .engine.layout import trace_rows_bound

    rows = trace_rows_bound(p)
    lim, source = trace_limit()
    if rows > lim:
        raise ConfigError(f"the trace of one run could hold up to {rows:,} rows (n_robots={p.n_robots}, "
                          f"max_ticks={p.max_ticks}), more than the trace limit of {lim:,} rows "
                          f"({source}); the trace is for short, small runs: lower max_ticks or n_robots")
