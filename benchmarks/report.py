"""Render ``results.json`` into ``RESULTS.md`` and the log-log scaling plot.

Targets (issue 5) are judged here, in :data:`TARGETS`; a missed target's row says by how
much, and the facts that explain it (plus any sentence in :data:`EXPLANATIONS`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from .revisions import PAPER_CASES
from .suite import ALGORITHMS, SPEC_ANCHORS, SIZES

# Hand-written reasons for a missed target, keyed by target id; shown in RESULTS.md.
EXPLANATIONS: dict[str, str] = {
    "speedup_numpy": (
        "Why: the NumPy baseline here is not the naive one. It skips the transition code on "
        "ticks where no timer expires, so per tick it pays only a few whole-array operations; "
        "against the naive masked-update variant and against the SPEC anchor the engine is "
        "well past 2000x. Against this faster baseline the engine's cost per state change "
        "(the facts column) would have to fall by the ratio shown; what remains per change "
        "is the timer update, the random draws and the buffer writes the model needs."),
    "first_run": (
        "Why: the seven algorithms need three run loops (engine/specialise.py: the baseline; "
        "dmmd and dmmd_high_prior; the proposed rules), compiled one after another in one "
        "process: 6-7 s for dmmd's (with what every loop shares: the leaf and cold functions "
        "and kernel._enter), ~2 s for the baseline's and ~5 s for the rules' loop, which "
        "carries sharing, weighted sharing, information gain and skipping: 13-17 s in all, as "
        "fast or slow as the shared machine is at the time (0.8x the previous engine's time "
        "in interleaved runs). What each loop costs is Numba typing and lowering it and LLVM "
        "compiling it, in proportion to its code (docs/architecture.md). A sweep's local "
        "workers compile the loops they need side by side, and the cache makes every later "
        "process start in ~0.5 s."),
}

EXPLANATIONS.update({
    "tp_memory": (
        "Three runs of `--only throughput` at 661781b: 275, 275 and 276 MiB (the largest of 3 "
        "pairs each); the full suite at 49cb6c8: 275 MiB. A full run at 8796d59 read 305 MiB for "
        "both commands: before 49cb6c8 run_tracked started them from the suite's own process, "
        "and Linux's ru_maxrss of a child counts the image it had before exec, the suite's "
        "(~305 MiB once it had run engine measurements itself); they start from a light "
        "launcher now. What cut it: a gammaswarm command has Arrow allocate through malloc "
        "(clitools.command_process, ARROW_DEFAULT_MEMORY_POOL=system unless the user set it); "
        "pyarrow's bundled mimalloc kept a heap per thread writing tables, ~40 MiB the sweep never "
        "used again. Before/after, one run of 8 alternating whole-process pairs (farm-bench, load "
        "1.5): 273.5 MiB against 314.5 MiB for 3ca372f (the median of five before was 315-319 MiB, "
        "so 3ca372f's 302, 293 and 327 MiB straddled the limit). A sweep process imports "
        "no pandas; what is left is the package (gammaswarm, pyarrow, Numba and the loaded run "
        "loops, ~250 MiB) and two tasks' tables at once. `--workers 1` peaks ~30 MiB lower "
        "with mimalloc and ~10 MiB lower with malloc (264 against 274 MiB, median of five)."),
    "tp_fixed": (
        "Gross is the figure the target means: CPU time spent on the machinery, per task. A "
        "task's tables are built column by column from NumPy buffers (sweep/records.py, no "
        "DataFrame; each runs table has ~80 columns) and small tasks' tables are written in "
        "blocks (a Parquet file, fsync and rename per block, not per task: "
        "sweep/dataset.py). Before, the same work (pandas tables, conform_arrow, a Parquet "
        "file and an fsync per task) was 15-25 ms a task on an idle core (cProfile of "
        "run_task). The net figure can be negative: two tasks at once with one engine thread "
        "each beat one process's split of every batch over both cores by more than the "
        "machinery costs."),
    "tp_small": (
        "Three runs of the suite at 661781b: 0.88x, 0.95x and 0.93x of one process of "
        "the same 256 simulate calls, whole processes, start to exit; against those calls "
        "alone (the direct process's imports, start-up and exit left out): 1.31x, 1.32x and "
        "1.32x. 3ca372f's 1.43x, 1.53x and 1.32x were that second figure: the "
        "probe's JSON wall_s (its calls alone) overwrote the measured process's wall time in "
        "benchmarks/throughput.py, so the sweep command, start-up and exit included, was set "
        "against calls that left theirs out. Before/after: d0ec7fe's sweep took 3.15x the "
        "calls alone in the same session as 3ca372f. With one repetition of 10^4 ticks a task's engine "
        "part is about a millisecond; its Arrow tables cost ~1.5 ms of CPU, as the simulate "
        "calls' pandas tables cost them, and that work is serial under the GIL."),
    "tp_paper": (
        "Three runs of the suite at 661781b: 0.84x, 0.89x and 0.80x, whole processes "
        "from start to exit, as the target reads; against the simulate calls alone (the direct "
        "process's imports, reading the file, start-up and exit left out, all of which the "
        "command pays): 1.33x, 1.40x and 1.24x. 3ca372f's 1.82x, 1.51x and 1.27x were "
        "that second figure (the probe's JSON wall_s overwrote the process's wall time). What "
        "changed at 661781b: a command ends with the garbage collector frozen "
        "(clitools.quick_teardown), so the interpreter's exit no longer frees Numba's and "
        "LLVM's reference cycles one by one (0.35-0.45 s from the last output to the exit "
        "before, 0.06 s after; the direct process still pays it). Before/after, one run of 8 "
        "alternating pairs (farm-bench, load 1.5): this tree's sweep against 3ca372f's, wall "
        "0.88x, CPU 0.90x. What the command still pays beyond the calls: typer (which loads "
        "pydantic) and rich, 0.2-0.3 s; the spec's validation, which imports the engine, "
        "0.4 s; the summary, 0.1 s."),
})

COMMAND = "python -m benchmarks"


# ----------------------------------------------------------------------------------------
# formatting
# ----------------------------------------------------------------------------------------

def _s(x: float | None) -> str:
    """Seconds, 3 significant digits, in a readable unit."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if x >= 3600:
        return f"{x / 3600:.3g} h"
    if x >= 1:
        return f"{x:.3g} s"
    if x >= 1e-3:
        return f"{x * 1e3:.3g} ms"
    return f"{x * 1e6:.3g} µs"


def _g(x, digits=3) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, int):
        return f"{x:,}"
    return f"{x:.{digits}g}"


def _e(x) -> str:
    """Powers of ten as 10^k when exact, else the number."""
    if isinstance(x, int) and x >= 1000:
        k = round(math.log10(x))
        if 10**k == x:
            return f"10^{k}"
    return _g(x)


def _bytes(x) -> str:
    if not x:
        return "n/a"
    return f"{x / 2**20:,.0f} MiB"


def _table(header: list[str], rows: list[list[Any]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def _ok(m: dict | None) -> bool:
    return bool(m) and m.get("status") == "ok"


def _why_not(m: dict | None) -> str:
    if not m:
        return "not measured"
    return f"{m.get('status')}: {m.get('reason', '')}"


# ----------------------------------------------------------------------------------------
# targets
# ----------------------------------------------------------------------------------------

def _scaling_point(M: dict, axis: str, value) -> dict | None:
    sc = M.get("scaling")
    if not _ok(sc):
        return None
    return next((p for p in sc.get(axis, []) if p["value"] == value), None)


def evaluate_targets(results: dict) -> list[dict]:
    """One row per target: id, what, limit, measured (text), ratio, status, facts."""
    M = results.get("measurements", {})
    quick = results.get("mode") == "quick"
    full = SIZES["full"]
    rows = []

    def row(tid, what, limit_text, measured, limit, kind, facts, value_text=None, judged=True):
        """kind 'max': measured must be <= limit; 'min': >= limit."""
        if measured is None:
            status, ratio = "not measured", None
        else:
            ratio = measured / limit
            ok = ratio <= 1 if kind == "max" else ratio >= 1
            status = "PASS" if ok else "MISS"
            if not ok:
                by = ratio if kind == "max" else 1 / ratio
                status = f"MISS (by {by:.3g}x)"
            if quick or not judged:
                status = "not judged (quick sizes)" if quick else "not judged"
        rows.append({"id": tid, "what": what, "limit": limit_text,
                     "measured": value_text if value_text is not None else
                     ("n/a" if measured is None else _g(measured)),
                     "ratio": ratio, "kind": kind, "status": status, "facts": facts,
                     "explanation": EXPLANATIONS.get(tid, "")})

    # 1. dmmd batch
    b = M.get("batch")
    d = b["algorithms"].get("dmmd") if _ok(b) else None
    facts = ""
    if d:
        need = 0.3 / max(d["state_changes"], 1) * 1e9
        facts = (f"{d['state_changes']:,} state changes at {d['ns_per_change']:.3g} ns each "
                 f"(engine part {_s(d['engine_median_s'])} of {_s(d['median_s'])}); "
                 f"0.3 s needs <= {need:.3g} ns per change")
    row("batch_dmmd", f"{full['batch']['reps']}-rep 10^7-tick dmmd batch (warm)", "< 0.3 s",
        d["median_s"] if d else None, 0.3, "max", facts or _why_not(b),
        _s(d["median_s"]) if d else None,
        judged=bool(d) and d["reps"] == 64 and d["ticks"] == 10**7)

    # 1b. dmmd_sharing's fractional-shape quantiles (issue 12)
    q = M.get("quantile")
    facts = _why_not(q)
    if _ok(q):
        c = q["cases"]
        facts = (f"engine time per state change, one process, interleaved: dmmd_sharing "
                 f"{c['dmmd_sharing']['ns_per_change']:.3g} ns (certified quintics) against dmmd "
                 f"{c['dmmd']['ns_per_change']:.3g} ns; with the Halley path it replaced "
                 f"{c['dmmd_sharing_halley']['ns_per_change']:.3g} ns "
                 f"({q['halley_over_dmmd']:.3g}x dmmd; the quintics are {q['speedup']:.3g}x faster "
                 f"over the batch)")
    row("sharing_quantile", "dmmd_sharing cost per state change / dmmd's (same batch size)", "<= 2",
        q["sharing_over_dmmd"] if _ok(q) else None, 2.0, "max", facts,
        f"{q['sharing_over_dmmd']:.3g}x" if _ok(q) else None,
        judged=_ok(q) and q["reps"] == 64 and q["ticks"] == 10**7)

    # 2. paper grid
    pg = M.get("paper")
    facts = (f"{pg.get('rows')} runs; peak RSS {_bytes(pg.get('peak_rss_bytes'))} (largest process), "
             f"{_bytes(pg.get('peak_tree_rss_bytes'))} (process tree)" if _ok(pg) else _why_not(pg))
    row("paper_grid", "paper grid `sweeps/paper.toml`, wall on all cores", "< 5 s",
        pg["median_s"] if _ok(pg) else None, 5.0, "max", facts,
        _s(pg["median_s"]) if _ok(pg) else None, judged=_ok(pg) and not pg.get("reduced_for_quick"))

    # 2b. the machinery around the engine (issue 24; benchmarks/throughput.py)
    tp = M.get("throughput")
    ok = _ok(tp)
    quick_tp = ok and tp.get("rounds", 0) < 2

    def tp_row(tid, what, limit_text, part, key, limit, facts_of, value_of):
        have = ok and part in tp
        measured = (key(tp[part]) if callable(key) else tp[part][key]) if have else None
        row(tid, what, limit_text, measured, limit, "max",
            facts_of(tp[part]) if have else _why_not(tp), value_of(tp[part]) if have else None,
            judged=have and not quick_tp)

    tp_row("tp_paper", "paper grid: `gammaswarm sweep sweeps/paper.toml` / its 16 `simulate` calls in "
           "one process", "<= 1.15x", "paper", "ratio_median", 1.15,
           lambda x: (f"median of {len(x['ratios'])} alternating pairs: sweep {_s(x['a_median_s'])}, "
                      f"one process of simulate calls {_s(x['b_median_s'])} (engine {_s(x['engine_s'])}), "
                      f"each whole process from start to exit; pairs {', '.join(f'{r:.3g}' for r in x['ratios'])}"
                      + _calls_alone(x)),
           lambda x: f"{x['ratio_median']:.3g}x")
    tp_row("tp_memory", "paper grid: peak memory of the largest process", "<= 305 MiB", "paper",
           "peak_mib", 305.0,
           lambda x: (f"ru_maxrss of the sweep command (one process: tasks run on its threads); "
                      f"the one process of simulate calls: {_bytes(x['direct_peak_rss_bytes'])}"),
           lambda x: _bytes(x["peak_rss_bytes"]))
    tp_row("tp_small", "256 one-repetition points (10^4 ticks): sweep / 256 `simulate` calls", "<= 1.5x",
           "small", "ratio_median", 1.5,
           lambda x: (f"{x['points']} points: sweep {_s(x['a_median_s'])}, simulate calls "
                      f"{_s(x['b_median_s'])} (engine {_s(x['engine_s'])}), whole processes" + _calls_alone(x)),
           lambda x: f"{x['ratio_median']:.3g}x")
    tp_row("tp_sensitivity", "sensitivity design: `run_sweep` / the engine time of its runs", "<= 1.3x",
           "sensitivity", "ratio_median", 1.3,
           lambda x: (f"`sweeps/sensitivity_dmmd.toml` with n = {x['n']} ({x['tasks']} tasks, {x['runs']:,} "
                      f"runs; the full study has n = 128): run_sweep {_s(x['sweep_median_s'])}, engine "
                      f"{_s(x['engine_median_s'])} (Result.meta['wall_s'] of the same runs as simulate "
                      f"calls in one process, {_s(x['direct_median_s'])} in all)"),
           lambda x: f"{x['ratio_median']:.3g}x")
    tp_row("tp_fixed", "sensitivity design: fixed cost per task beyond the engine (gross)", "< 5 ms",
           "sensitivity", lambda x: x.get("gross_ms_median", x["fixed_ms_median"]), 5.0,
           lambda x: ((f"gross: CPU time of each task's thread in run_task beyond api.run_records "
                       f"(the engine's part: seeding, set-up, the compiled loop on threads of its own) "
                       f"and of the sweep thread publishing and writing tasks, per task "
                       f"(time.thread_time, benchmarks/probe.py); pairs "
                       f"{', '.join(f'{g:.3g}' for g in x['gross_ms'])} ms. Net, (run_sweep's wall time - "
                       f"the engine time of the same runs as simulate calls) / tasks: "
                       f"{x['fixed_ms_median']:.3g} ms") if "gross_ms_median" in x else
                      "(run_sweep's wall time - the engine time of its runs) / tasks"),
           lambda x: f"{x.get('gross_ms_median', x['fixed_ms_median']):.3g} ms")
    for flag in ("--version", "--help"):
        tp_row(f"tp_start{flag}", f"`gammaswarm {flag}` / `python -c \"import numpy\"`", "<= 2.5x",
               "startup", lambda x, f=flag: x[f]["ratio_median"], 2.5,
               lambda x, f=flag: (f"median of {len(x[f]['ratios'])} alternating pairs: "
                                  f"{_s(x[f]['a_median_s'])} against {_s(x[f]['b_median_s'])}"),
               lambda x, f=flag: f"{x[f]['ratio_median']:.3g}x")

    # 3. cost per state change, 10^4 vs 50 robots
    p50, p1e4 = _scaling_point(M, "robots", 50), _scaling_point(M, "robots", 10_000)
    ratio = p1e4["ns_per_change"] / p50["ns_per_change"] if (p50 and p1e4) else None
    facts = (f"{p1e4['ns_per_change']:.3g} ns at 10^4 robots vs {p50['ns_per_change']:.3g} ns at 50 "
             f"(engine time per state change)" if ratio is not None else
             _why_not(M.get("scaling")) if not _ok(M.get("scaling")) else "no 50 / 10^4 robot points")
    row("robots_cost_ratio", "cost per robot state change at 10^4 robots / at 50 robots", "<= 3",
        ratio, 3.0, "max", facts, f"{ratio:.3g}x" if ratio is not None else None)

    # 4. speed-up over the per-tick NumPy baseline
    bl = M.get("baselines")
    npb = bl.get("numpy") if _ok(bl) else None
    sp = None
    if npb and d and npb.get("extrapolated_batch_s"):
        sp = npb["extrapolated_batch_s"] / d["median_s"]
    facts = ""
    if npb:
        anchor = SPEC_ANCHORS["numpy_s_per_1e7_ticks_64x50"]
        facts = (f"NumPy baseline {_s(npb['extrapolated_s_per_horizon'])} per 10^7 ticks of "
                 f"[{npb['reps']}, {npb['robots']}] (SPEC §6 anchor for [64, 50]: {anchor:.0f} s)")
        if d and (npb["reps"], npb["robots"], d["reps"], d["ticks"]) == (64, 50, 64, 10**7):
            facts += (f"; engine {_s(d['median_s'])}; 2000x needs the engine at <= "
                      f"{_s(npb['extrapolated_batch_s'] / 2000)}. Against the SPEC anchor the speed-up is "
                      f"{anchor / d['median_s']:,.0f}x")
            naive = bl.get("numpy_naive")
            if naive and naive.get("extrapolated_batch_s"):
                facts += (f", against `numpy_naive` (every masked update every tick, "
                          f"{_s(naive['extrapolated_batch_s'])}) {naive['extrapolated_batch_s'] / d['median_s']:,.0f}x")
    else:
        facts = _why_not(bl)
    row("speedup_numpy", "engine speed-up over the per-tick NumPy baseline (same batch)", ">= 2000x",
        sp, 2000.0, "min", facts, f"{sp:,.0f}x" if sp is not None else None)

    # 5. first run including compilation
    c = M.get("compile")
    if _ok(c) and not c.get("fresh_cache", True):
        c = dict(c, status="skipped", reason="quick mode runs no cold-cache process")
    facts = (f"fresh NUMBA_CACHE_DIR; process start to exit running {', '.join(c['algorithms'])} "
             f"({c['reps']} reps x {_e(c['ticks'])} ticks each): import {_s(c['cold_import_s'])}, "
             f"first simulate {_s(c['cold_first_call_s'])}" if _ok(c) else _why_not(c))
    row("first_run", "every algorithm's first run incl. Numba compilation (fresh cache, one new "
        "process)", "< 20 s", c["cold_process_s"] if _ok(c) else None, 20.0, "max", facts,
        _s(c["cold_process_s"]) if _ok(c) else None)
    first = c["algorithms"][0] if _ok(c) else "dmmd"
    facts = (f"first simulate of a fresh-cache process, `{first}` ({c['reps']} reps x {_e(c['ticks'])} "
             f"ticks), compiling its run loop and the leaf functions; process start to the end of it "
             f"{_s(c['cold_import_s'] + c['cold_first_call_s'])}" if _ok(c) else _why_not(c))
    row("first_dmmd", f"a new user's first `{first}` run: its compilation (fresh cache)", "< 10 s",
        c["cold_first_call_s"] if _ok(c) else None, 10.0, "max", facts,
        _s(c["cold_first_call_s"]) if _ok(c) else None)

    # 6. cache reuse
    reuse = None
    if _ok(c) and c["cold_first_call_s"]:
        reuse = c["warm_first_call_s"] / c["cold_first_call_s"]
    facts = (f"second process, same cache: first simulate {_s(c['warm_first_call_s'])} "
             f"(cold {_s(c['cold_first_call_s'])}), process {_s(c['warm_process_s'])}; "
             f"{c['cache_files']} cache files written" if _ok(c) else _why_not(c))
    row("cache_reuse", "later processes reuse the compiled cache: warm first call / cold first call",
        "<= 0.25", reuse, 0.25, "max", facts, f"{reuse:.2g}" if reuse is not None else None)
    if _ok(c) and not c["cache_files"] and not quick:
        rows[-1]["status"] = "MISS (no cache files)"
        rows[-1]["facts"] += "; no .nbi/.nbc files were written, so nothing is reused"

    # 7-9. before/after (benchmarks/revisions.py)
    rv = M.get("revisions")
    worst = None
    if _ok(rv) and rv.get("ratio_vs_base"):
        alg, worst = max(rv["ratio_vs_base"].items(), key=lambda kv: kv[1])
        facts = (f"per state change, this tree / {rv['base_revision']}, alternating "
                 + ("one-thread " if rv.get("threads") == 1 else "") + "processes: "
                 + ", ".join(f"{a} {r:.3g}x" for a, r in rv["ratio_vs_base"].items()) + f"; worst {alg}")
    else:
        facts = _why_not(rv) if not _ok(rv) else "no base revision measured"
    row("switches_off", "paper's four algorithms, every extension off: cost per state change vs the "
        "base revision", "<= 1.10x", worst, 1.10, "max", facts,
        f"{worst:.3g}x" if worst is not None else None)
    wb = rv["ratio_vs_dmmd"].get("dmmd weibull 2") if _ok(rv) else None
    facts = (f"per state change vs the Poisson dmmd case of the same process: "
             + ", ".join(f"{c} {r:.3g}x" for c, r in rv["ratio_vs_dmmd"].items()) if _ok(rv) else _why_not(rv))
    row("weibull_cost", "Weibull world (beta 2) / Poisson world, cost per state change", "<= 1.5x",
        wb, 1.5, "max", facts, f"{wb:.3g}x" if wb is not None else None)
    cold = rv["cold_first_call_s"].get("head") if _ok(rv) and rv.get("base_revision") else None
    first = PAPER_CASES[0][0]
    facts = (f"first simulate (`{first}`, the first case) of a fresh-cache process of this tree, against "
             f"{_s(rv['cold_first_call_s'].get('base'))} for the base {rv['base_revision']}, which "
             f"compiles one loop for every algorithm and extension; under the load of the "
             f"alternating runs" if cold is not None
             else (_why_not(rv) if not _ok(rv) else "quick mode compiles nothing cold"))
    row("first_run_30", "first run incl. compilation (fresh cache), beside the base revision's",
        "< 30 s", cold, 30.0, "max", facts, _s(cold) if cold is not None else None)

    # 10. calibration against a sweep of the same runs (issue 26)
    cb = M.get("calibrate")
    facts = (f"{cb['sets']} sets x {cb['reps']} reps ({cb['runs']:,} runs), {cb['generations']} ABC-SMC "
             f"generations: calibrate {_s(cb['calibrate_s'])}, sweep of the same sets {_s(cb['sweep_s'])}; "
             f"the method's own time {_s(cb['method_overhead_s'])} (draws, weights, outputs, figures)"
             if _ok(cb) else _why_not(cb))
    row("calibrate_overhead", "`gammaswarm calibrate` (ABC-SMC) / a sweep of the same runs", "<= 1.3x",
        cb["ratio"] if _ok(cb) else None, 1.3, "max", facts, f"{cb['ratio']:.3g}x" if _ok(cb) else None,
        judged=_ok(cb) and cb["sets"] == 400 and cb["reps"] == 32)
    return rows


# ----------------------------------------------------------------------------------------
# markdown
# ----------------------------------------------------------------------------------------

def render_markdown(results: dict, png_name: str | None) -> str:
    M = results.get("measurements", {})
    mach = results.get("machine", {})
    quick = results.get("mode") == "quick"
    out = ["# gammaswarm benchmarks", ""]
    out.append(f"Regenerate with `{COMMAND}` from the repository root (about 10 to 15 minutes on the "
               f"machine below; `{COMMAND} --only NAME[,NAME]` refreshes part of it, "
               f"`{COMMAND} --quick` checks that the suite runs and writes to a temporary directory). "
               "Raw numbers: `benchmarks/results.json`.")
    out.append("")
    if quick:
        out += ["> **Quick mode**: tiny sizes, to check that the suite runs. These timings say nothing "
                "about the targets.", ""]
    v = mach.get("versions", {})
    out += ["## Machine", "",
            _table(["item", "value"], [
                ["CPU", f"{mach.get('cpu_model')} ({mach.get('cpu_count')} logical cores)"],
                ["memory", f"{mach.get('mem_total_gib')} GiB"],
                ["OS", mach.get("platform")],
                ["Python / NumPy / Numba / SciPy / pandas",
                 f"{mach.get('python')} / {v.get('numpy')} / {v.get('numba')} / {v.get('scipy')} / {v.get('pandas')}"],
                ["Numba threads", mach.get("numba_threads")],
                ["load average at start / end",
                 f"{_load(mach.get('loadavg_start'))} / {_load(mach.get('loadavg_end'))} (shared machine)"],
                ["git commit", f"{mach.get('git_commit')}{' (uncommitted changes)' if mach.get('git_dirty') else ''}"],
                ["run", f"{results.get('started')}, {results.get('mode')} mode, {_s(results.get('elapsed_s'))}"],
            ]), ""]

    # targets
    rows = evaluate_targets(results)
    out += ["## Targets", "", "Two-core machine, warm cache unless stated. Ratio = measured / limit.", ""]
    out.append(_table(["target", "limit", "measured", "ratio", "status", "facts"],
                      [[r["what"], r["limit"], r["measured"],
                        "n/a" if r["ratio"] is None else f"{r['ratio']:.3g}", r["status"],
                        r["facts"] + (f". {r['explanation']}" if r["explanation"] else "")]
                       for r in rows]))
    out.append("")
    missed = [r for r in rows if r["status"].startswith("MISS")]
    if missed:
        out += ["### Missed targets", ""]
        for r in missed:
            out.append(f"- **{r['what']}**: {r['measured']} against {r['limit']}, {r['status'].lower()}. "
                       f"{r['facts']}." + (f" {r['explanation']}" if r["explanation"] else ""))
        out.append("")

    out += _section_batch(M.get("batch"))
    out += _section_quantile(M.get("quantile"))
    out += _section_paper(M.get("paper"))
    out += _section_throughput(M.get("throughput"))
    out += _section_scaling(M.get("scaling"), png_name)
    out += _section_compile(M.get("compile"))
    out += _section_baselines(M.get("baselines"), M.get("batch"))
    out += _section_revisions(M.get("revisions"))
    out += _section_notes()
    out += _section_calibrate(M.get("calibrate"))
    out += _section_method(results)
    return "\n".join(out).rstrip() + "\n"


#: hand-run measurements (a study's own timing script, e.g. benchmarks/paths_speed.py), one
#: Markdown file a section, kept in RESULTS.md in the order of their names whenever it is rendered
NOTES = Path(__file__).resolve().parent / "notes"


def _section_notes() -> list[str]:
    out = []
    for path in sorted(NOTES.glob("*.md")):
        out += [path.read_text().rstrip(), ""]
    return out


def _section_calibrate(cb) -> list[str]:
    out = ["## Calibration (`calibrate`)", ""]
    if not _ok(cb):
        return out + [f"Not measured: {_why_not(cb)}.", ""]
    out.append("`gammaswarm calibrate` (ABC-SMC over `obs_factor` and `prior_b`, dmmd, preset paper, easy, "
               "consensus) and then `gammaswarm sweep` of the very parameter sets it simulated, with the same "
               "repetitions and only the runs table; both subprocesses on every core, fresh directories. "
               "The method's own time is the calibration's wall time outside its simulation batches "
               "(`manifest.json`): proposals, weights, the cache, the outputs and the figures.")
    out.append("")
    out.append(_table(["sets", "reps", "runs", "generations", "calibrate", "sweep", "ratio",
                       "simulation batches", "method's own time"],
                      [[cb["sets"], cb["reps"], cb["runs"], cb["generations"], _s(cb["calibrate_s"]),
                        _s(cb["sweep_s"]), f"{cb['ratio']:.3g}x", _s(cb["simulation_s"]),
                        _s(cb["method_overhead_s"])]]))
    return out + [""]


def _section_revisions(rv) -> list[str]:
    out = ["## Before and after (`revisions`)", ""]
    if not _ok(rv):
        return out + [f"Not measured: {_why_not(rv)}.", ""]
    base = rv.get("base_revision")
    one = "one-thread " if rv.get("threads") == 1 else ""
    out += [f"Engine time per state change (ns), median of {rv['rounds']} alternating {one}processes per tree, "
            f"{rv['reps']} reps x {_e(rv['ticks'])} ticks, termination none, easy environment"
            + (f"; base = `{base}` (before the hazard-world layer)" if base else "") + ".", ""]
    head = rv["ns_per_change"]["head"]
    basev = rv["ns_per_change"].get("base", {})
    rows = []
    for case, ns in head.items():
        b = basev.get(case)
        rel = (f"{ns / b:.3g}x base" if b else
               f"{rv['ratio_vs_dmmd'][case]:.3g}x dmmd" if case in rv.get("ratio_vs_dmmd", {}) else "")
        rows.append([case, f"{b:.3g}" if b else "", f"{ns:.3g}", rel])
    out += [_table(["case", "base ns", "this tree ns", "ratio"], rows), ""]
    return out


def _load(x) -> str:
    return "n/a" if not x else ", ".join(f"{v:.2f}" for v in x)


def _section_batch(b) -> list[str]:
    out = ["## Batch of each algorithm", ""]
    if not _ok(b):
        return out + [f"Not measured ({_why_not(b)}).", ""]
    out.append(f"{b['reps']} repetitions x {_e(b['ticks'])} ticks, `termination = \"none\"`, easy "
               "environment, 50 robots. Wall = `gammaswarm.simulate` end to end (engine and the "
               "pandas tables); engine = the engine's part (`result.meta['wall_s']`).")
    out.append("")
    rows = []
    for alg in ALGORITHMS:
        m = b["algorithms"].get(alg)
        if not m:
            continue
        rows.append([f"`{alg}`", _s(m["median_s"]), _s(m["engine_median_s"]),
                     f"{_s(min(m['times_s']))} to {_s(max(m['times_s']))}", m["repeats"],
                     f"{m['state_changes']:,}" + ("" if m["state_changes_exact"] else " (est.)"),
                     _g(m["ns_per_change"]), f"{m['rep_ticks_per_s']:.3g}"])
    out.append(_table(["algorithm", "wall (median)", "engine (median)", "range", "repeats",
                       "state changes", "ns / state change", "rep-ticks / s"], rows))
    return out + [""]


def _section_quantile(q) -> list[str]:
    out = ["## Fractional shapes: quintics against Halley", ""]
    if not _ok(q):
        return out + [f"Not measured ({_why_not(q)}).", ""]
    out.append(f"{q['reps']} repetitions x {_e(q['ticks'])} ticks, `termination = \"none\"`, easy, "
               "in one process on one compiled kernel: `dmmd_sharing` with the certified quintics of "
               "`engine/quantile.py` and with `tables(level, fine=False)`, which sends every fractional "
               "shape to the Halley iteration (the path before the quintics), beside `dmmd`; timed "
               "interleaved. Engine time (`result.meta['wall_s']`).")
    out.append("")
    rows = []
    for label, m in q["cases"].items():
        rows.append([f"`{m['algorithm']}`", "quintic" if m["quintic"] else "Halley", _s(m["median_s"]),
                     f"{_s(min(m['times_s']))} to {_s(max(m['times_s']))}", len(m["times_s"]),
                     f"{m['state_changes']:,}", _g(m["ns_per_change"])])
    out.append(_table(["algorithm", "fractional a", "engine (median)", "range", "repeats",
                       "state changes", "ns / state change"], rows))
    out.append("")
    same = ("identical runs tables" if q["same_runs"] else
            f"{q['runs_differing']} of {q['reps']} runs differ (a rounding of t_obs or t_diss "
            "flipped by the last bits of an interval)")
    out.append(f"dmmd_sharing / dmmd per state change: {q['sharing_over_dmmd']:.3g}x with the quintics, "
               f"{q['halley_over_dmmd']:.3g}x with Halley; the two paths gave {same}.")
    return out + [""]


def _section_paper(pg) -> list[str]:
    out = ["## Paper grid", ""]
    if not _ok(pg):
        return out + [f"Not measured ({_why_not(pg)}).", ""]
    out.append(f"`gammaswarm sweep {pg['file']} --out TMP{' ' + ' '.join(pg['sweep_args']) if pg['sweep_args'] else ''}`"
               f" as a subprocess on {pg['cpu_count']} cores, a fresh output directory each time"
               + (" (quick mode: a copy with reps and max_ticks made tiny)" if pg.get("reduced_for_quick") else "")
               + ". Peak memory: `ru_maxrss` of the command (largest single process) and the peak summed "
               "RSS of its process tree (psutil, sampled every 20 ms).")
    out.append("")
    out.append(_table(["runs written", "warm-up", "wall (median)", "repeats", "peak RSS (largest process)",
                       "peak RSS (process tree)"],
                      [[pg.get("rows"), _s(pg["warmup_s"]), _s(pg["median_s"]), len(pg["runs"]) - 1,
                        _bytes(pg.get("peak_rss_bytes")), _bytes(pg.get("peak_tree_rss_bytes"))]]))
    return out + [""]


def _calls_alone(x: dict) -> str:
    """The stricter figure: the command against the direct process's calls alone."""
    if "calls_ratio_median" not in x:
        return ""
    return (f". Against the calls alone ({_s(x['b_calls_median_s'])}: the direct process's start-up, "
            f"imports and exit left out, which the command pays): {x['calls_ratio_median']:.3g}x")


def _section_throughput(tp) -> list[str]:
    out = ["## Around the engine (`throughput`)", ""]
    if not _ok(tp):
        return out + [f"Not measured ({_why_not(tp)}).", ""]
    out.append("Each figure is a ratio of two commands run alternately on this machine (A B A B ..., "
               "after a warm-up pair), the median of the pairs (`benchmarks/throughput.py`). Sweeps run "
               "with their defaults: tasks on one thread per core of the sweep process. `simulate` calls: "
               "one Python process that imports gammaswarm and runs the same tasks in order "
               "(`python -m benchmarks.probe direct FILE`).")
    out.append("")
    rows = []
    for part, what in (("paper", "paper grid, whole commands"), ("small", "one-repetition points, whole commands")):
        if part in tp:
            x = tp[part]
            rows.append([what, _s(x["a_median_s"]), _s(x["b_median_s"]), _s(x["engine_s"]),
                         f"{x['ratio_median']:.3g}x", ", ".join(f"{r:.3g}" for r in x["ratios"])])
    if "sensitivity" in tp:
        x = tp["sensitivity"]
        rows.append([f"sensitivity design n = {x['n']}, {x['tasks']} tasks (inside the processes)",
                     _s(x["sweep_median_s"]), _s(x["direct_median_s"]), _s(x["engine_median_s"]),
                     f"{x['ratio_median']:.3g}x of the engine",
                     f"fixed cost {x['fixed_ms_median']:.3g} ms a task net"
                     + (f", {x['gross_ms_median']:.3g} ms gross" if "gross_ms_median" in x else "")])
    for flag, x in tp.get("startup", {}).items():
        rows.append([f"`gammaswarm {flag}` against `import numpy`", _s(x["a_median_s"]), _s(x["b_median_s"]),
                     "", f"{x['ratio_median']:.3g}x", ", ".join(f"{r:.3g}" for r in x["ratios"])])
    out.append(_table(["what", "sweep / command", "simulate calls / numpy", "engine", "ratio", "pairs"], rows))
    if "paper" in tp:
        out += ["", f"Peak memory of the paper grid's sweep: {_bytes(tp['paper']['peak_rss_bytes'])} (one "
                f"process); of its simulate calls in one process: {_bytes(tp['paper']['direct_peak_rss_bytes'])}."]
    return out + [""]


AXIS_TITLES = {"reps": "repetitions", "robots": "robots", "ticks": "ticks", "areas": "areas"}


def _section_scaling(sc, png_name) -> list[str]:
    out = ["## Scaling", ""]
    if not _ok(sc):
        return out + [f"Not measured ({_why_not(sc)}).", ""]
    out.append("`dmmd`, `termination = \"none\"`, one axis varied at a time. Cost per state change = "
               "engine time / robot state changes. With more than two areas the rates run evenly from "
               "1/20000 (the safest) to 1/10000.")
    out.append("")
    if png_name:
        out += [f"![log-log scaling]({png_name})", ""]
    for axis in ("reps", "robots", "ticks", "areas"):
        pts = sc.get(axis, [])
        if not pts:
            continue
        out.append(f"### {AXIS_TITLES[axis].capitalize()}")
        out.append("")
        rows = [[_e(p["value"]), p["reps"], _e(p["robots"]), _e(p["ticks"]), p["areas"], _s(p["median_s"]),
                 _s(p["engine_median_s"]), f"{p['state_changes']:,}", _g(p["ns_per_change"]),
                 f"{p['rep_ticks_per_s']:.3g}"] for p in pts]
        out.append(_table(["value", "reps", "robots", "ticks", "areas", "wall", "engine", "state changes",
                           "ns / change", "rep-ticks / s"], rows))
        out.append("")
    return out


def _section_compile(c) -> list[str]:
    out = ["## Compilation and cache", ""]
    if not _ok(c):
        return out + [f"Not measured ({_why_not(c)}).", ""]
    what = (f"imports gammaswarm and runs `simulate` for {', '.join(f'`{a}`' for a in c['algorithms'])} "
            f"({c['reps']} reps x {_e(c['ticks'])} ticks each)")
    if c.get("fresh_cache", True):
        out.append(f"A new Python process with an empty `NUMBA_CACHE_DIR` {what}; a second process with the "
                   f"same cache directory does the same. Medians of {len(c['runs'])} such pairs; process "
                   "wall includes the interpreter's start.")
    else:
        out.append(f"Quick mode: no cold-cache process; one new process on the default Numba cache {what}.")
    out.append("")
    out.append(_table(["process", "process wall", "import", "first simulate", "cache files after"],
                      [["cold (empty cache)", _s(c["cold_process_s"]), _s(c["cold_import_s"]),
                        _s(c["cold_first_call_s"]), _g(c["cache_files"])],
                       ["warm (same cache)", _s(c["warm_process_s"]), _s(c["warm_import_s"]),
                        _s(c["warm_first_call_s"]), ""]]))
    return out + [""]


def _section_baselines(bl, batch) -> list[str]:
    out = ["## Per-tick baselines", ""]
    if not _ok(bl):
        return out + [f"Not measured ({_why_not(bl)}).", ""]
    H = bl["horizon"]
    out.append(
        "The same DMMD model (`benchmarks/baselines.py`) written the per-tick way, run in this process on "
        f"a slice of ticks from the start of a run and extrapolated linearly to {_e(H)} ticks: the per-tick "
        "work is the same at every tick (all timers decremented and compared, a Poisson draw per area), "
        "and the slices span about three nest-area-nest trips, so the rarer per-transition work "
        "(votes, belief updates, `gammaincinv`) is sampled too.")
    out.append("")
    out.append("- **NumPy**: one `[reps, robots]` batch; every tick whole-array timer updates and "
               "Poisson counts for each `[rep, area]`; robots whose state ends are updated through masks, "
               "the credible interval computed with `scipy.special.gammaincinv` on the masked subset.")
    out.append("- **numpy_naive** (for reference only): the same code with the idle-tick shortcuts off, "
               "so every masked update runs every tick on possibly empty masks; same results, same "
               "random stream.")
    out.append("- **pure Python**: robot objects, a loop over all robots every tick (the original "
               "simulator's way, without physics or drawing); repetitions run one after another, so a "
               f"{bl['batch_reps']}-rep batch costs {bl['batch_reps']} runs.")
    out.append("")
    d = batch["algorithms"].get("dmmd") if _ok(batch) else None
    eng = d["median_s"] if d else None
    rows = []
    anchors = {"numpy": SPEC_ANCHORS["numpy_s_per_1e7_ticks_64x50"],
               "numpy_naive": SPEC_ANCHORS["numpy_s_per_1e7_ticks_64x50"],
               "python": SPEC_ANCHORS["python_s_per_1e7_tick_run"]}
    for name in ("numpy", "numpy_naive", "python"):
        m = bl.get(name)
        if not m:
            continue
        batch_s = m["extrapolated_batch_s"]
        rows.append([name, f"[{m['reps']}, {m['robots']}]", _e(m["slice_ticks"]), _s(m["median_s"]),
                     f"{m['s_per_tick'] * 1e6:.3g} µs", _g(m["ns_per_change"]),
                     _s(m["extrapolated_s_per_horizon"]),
                     _s(anchors[name]) + (" per run" if name == "python" else " per [64, 50] batch"),
                     _s(batch_s), _s(eng),
                     f"{batch_s / eng:,.0f}x" if (batch_s and eng) else "n/a"])
    out.append(_table(["baseline", "shape", "slice ticks", "slice time", "per tick", "ns / state change",
                       f"per {_e(H)} ticks (extrap.)", "SPEC §6 anchor",
                       f"{bl['batch_reps']}-rep {_e(H)}-tick batch (extrap.)", "engine, same batch",
                       "speed-up"], rows))
    out.append("")
    out.append("The speed-up target is judged against `numpy`, the faster of the two NumPy variants. It "
               "comes out faster than the SPEC §6 anchor because it skips the transition code on ticks "
               "where no timer expires and touches robots only on ticks with an event, so what remains "
               "per tick is a handful of whole-array operations (timer decrement and compare, one "
               "Poisson draw per `[rep, area]`); `numpy_naive` shows the cost without those shortcuts. "
               "Likewise the pure-Python loop is inlined (no method call per robot), hence below the "
               "anchor's minimal loop.")
    return out + [""]


def _section_method(results) -> list[str]:
    M = results.get("measurements", {})
    exact = None
    b = M.get("batch")
    if _ok(b):
        exact = all(m["state_changes_exact"] for m in b["algorithms"].values())
    out = ["## Method", ""]
    out.append("- Each timing is the median of several repeats after a warm-up call (the warm-up also "
               "loads or compiles the kernels); slow points get fewer repeats to bound the suite's time.")
    out.append("- Robot state changes: " + (
        "the engine's exact counter." if exact else
        "estimated as 4 x completed visits (Nesting, Leaving, Measuring, Returning) + robot observations "
        "of events (`benchmarks.suite.state_changes`); the engine does not report an exact count yet."))
    out.append("- The machine is shared with other work; see the load averages above.")
    return out + [""]


# ----------------------------------------------------------------------------------------
# plot
# ----------------------------------------------------------------------------------------

def render_plot(results: dict, path: Path) -> bool:
    """Log-log plot of engine time and cost per state change along each scaling axis."""
    sc = results.get("measurements", {}).get("scaling")
    if not _ok(sc):
        return False
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter, NullLocator
    compact = FuncFormatter(lambda v, _: f"{v:.3g}")

    def xlabel(v, _):
        v = int(round(v))
        return _e(v) if v >= 1000 and 10 ** round(math.log10(v)) == v else str(v)

    def style(ax, x, y):
        ax.xaxis.set_major_locator(FixedLocator(x))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.xaxis.set_major_formatter(FuncFormatter(xlabel))
        ax.tick_params(axis="x", labelsize=8)
        ax.yaxis.set_major_formatter(compact)
        ax.yaxis.set_minor_formatter(compact if max(y) < 10 * min(y) else NullFormatter())
        ax.tick_params(axis="y", which="minor", labelsize=7)
        ax.grid(True, which="both", alpha=0.3)

    axes_names = [a for a in ("reps", "robots", "ticks", "areas") if sc.get(a)]
    fig, axs = plt.subplots(2, len(axes_names), figsize=(3.2 * len(axes_names), 5.6), squeeze=False)
    for j, axis in enumerate(axes_names):
        pts = sc[axis]
        x = [p["value"] for p in pts]
        t = [p["engine_median_s"] if p["engine_median_s"] is not None else p["median_s"] for p in pts]
        c = [p["ns_per_change"] for p in pts]
        ax = axs[0][j]
        ax.loglog(x, t, "o-", label="engine time")
        ax.loglog(x, [t[0] * xi / x[0] for xi in x], ":", color="grey", label="slope 1")
        ax.set_title(AXIS_TITLES[axis])
        ax.set_ylabel("engine seconds" if j == 0 else "")
        style(ax, x, t)
        if j == 0:
            ax.legend(fontsize=8)
        ax = axs[1][j]
        ax.loglog(x, c, "s-", color="C1")
        ax.set_xlabel(AXIS_TITLES[axis])
        ax.set_ylabel("ns per state change" if j == 0 else "")
        style(ax, x, c)
    fig.suptitle("gammaswarm engine scaling (dmmd, termination none)"
                 + (" [quick mode]" if results.get("mode") == "quick" else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def write_report(results: dict, out_md: Path) -> dict[str, Path]:
    """Write RESULTS.md, results.json and scaling.png into ``out_md``'s directory."""
    out_md = Path(out_md)
    out_md.parent.mkdir(parents=True, exist_ok=True)
    png = out_md.parent / "scaling.png"
    js = out_md.parent / "results.json"
    have_png = render_plot(results, png)
    js.write_text(json.dumps(results, indent=1, default=_json_default) + "\n")
    out_md.write_text(render_markdown(results, png.name if have_png else None))
    return {"markdown": out_md, "json": js, **({"png": png} if have_png else {})}


def _json_default(o):
    try:
        import numpy as np
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
    except ImportError:
        pass
    raise TypeError(type(o).__name__)
