"""The numbers docs/extensions.md ("Robots at risk") quotes, from the scorecard dataset and
the skip-margin sweep.

    python sweeps/scorecard_numbers.py results/scorecard [results/skip_margin] > numbers.md

Every difference is ``gammaswarm.analysis.paired_runs``: the mean over the
repetitions both design points ran of (second - first), paired by ``rep``, with its 95%
t interval. Run by sweeps/scorecard.sh.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from gammaswarm import analysis as ga


def _ci(p: ga.PairedDifference, digits: int = 3, pct_of: float | None = None) -> str:
    if p.n < 2:
        return "–"
    text = f"{p.diff:+.{digits}f} [{p.lo:+.{digits}f}, {p.hi:+.{digits}f}]"
    if pct_of:
        text += f" ({100 * p.diff / pct_of:+.0f}%)"
    return text


def _ci_count(p: ga.PairedDifference, pct_of: float | None = None) -> str:
    if p.n < 2:
        return "–"
    text = f"{p.diff:+,.0f} [{p.lo:+,.0f}, {p.hi:+,.0f}]"
    if pct_of:
        text += f" ({100 * p.diff / pct_of:+.0f}%)"
    return text


def _width_ratio(p: ga.PairedDifference) -> float:
    """Paired interval width / unpaired width; NaN when either is zero or undefined."""
    paired, unpaired = p.hi - p.lo, p.unpaired_hi - p.unpaired_lo
    return paired / unpaired if p.n >= 2 and paired > 0 and unpaired > 0 else float("nan")


def _risky_share(g: pd.DataFrame) -> float:
    """Mean over runs of the share of all visits that went to the area with the highest
    initial rate."""
    k = len(ga.rates_of(g.iloc[0]))
    visits = g[[f"visits_{i}" for i in range(k)]].astype(float).to_numpy()
    rates = np.array(ga.rates_of(g.iloc[0]))
    return float(np.mean(visits[:, int(np.argmax(rates))] / visits.sum(axis=1)))


def _is_world(g: pd.DataFrame) -> bool:
    """A hazard-world scenario: non-Poisson gaps or rates that change during the run."""
    return bool((g.hazard != "poisson").any() or (g.rate_changes.astype(str) != "[]").any())


def _table(headers, rows) -> str:
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join(["---"] * len(headers)) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def main(argv: list[str]) -> int:
    ds = ga.open_dataset(argv[0])
    runs = ds.runs.copy()
    keys = ds.design_keys
    runs["scenario"] = ga.scenario_labels(runs, [k for k in keys if k != "algorithm"]).to_numpy()
    exposed = ga.exposure_column(runs)
    scen = list(dict.fromkeys(runs["scenario"]))
    get = lambda s, a: runs[(runs.scenario == s) & (runs.algorithm == a)]  # noqa: E731
    wrong = lambda g: int(((g.reason == "consensus") & (g.accuracy == 0)).sum())  # noqa: E731
    consensus = lambda g: int((g.reason == "consensus").sum())  # noqa: E731
    print(f"# Scorecard numbers ({len(runs)} runs, {runs['rep'].nunique()} repetitions per point, "
          f"exposure column `{exposed}`)\n")

    print("## Confidence-weighted sharing against mean sharing\n")
    rows = []
    for s in scen:
        m, w, d = get(s, "dmmd_sharing"), get(s, "dmmd_sharing_weighted"), get(s, "dmmd")
        if m.empty or w.empty:
            continue
        rows.append([s, f"{d.accuracy.mean():.3f}", f"{m.accuracy.mean():.3f}", f"{w.accuracy.mean():.3f}",
                     _ci(ga.paired_runs(m, w, "accuracy")),
                     f"{wrong(d)} / {wrong(m)} / {wrong(w)}",
                     f"{(m.accuracy == 1).sum()} / {(w.accuracy == 1).sum()}",
                     f"{consensus(m)} / {consensus(w)}",
                     f"{m.frac_undecided.mean():.2f} / {w.frac_undecided.mean():.2f}",
                     f"{m.end_tick.median():,.0f} / {w.end_tick.median():,.0f}",
                     _ci_count(ga.paired_runs(m, w, "end_tick"), m.end_tick.mean())])
    print(_table(["scenario", "accuracy dmmd", "accuracy sharing", "accuracy weighted",
                  "Δ accuracy (weighted − sharing)", "wrong consensus dmmd / sharing / weighted",
                  "fully correct sharing / weighted", "consensus reached sharing / weighted",
                  "undecided at the end sharing / weighted (mean)", "median end tick sharing / weighted",
                  "Δ end tick (weighted − sharing)"], rows) + "\n")

    for alg, title in (("dmmd_info_gain", "Information-gain sampling against dmmd"),
                       ("dmmd_skip", "Confident skipping against dmmd")):
        print(f"## {title}\n")
        rows = []
        for s in scen:
            d, g = get(s, "dmmd"), get(s, alg)
            if d.empty or g.empty:
                continue
            rows.append([s, f"{d.accuracy.mean():.3f} / {g.accuracy.mean():.3f}",
                         _ci(ga.paired_runs(d, g, "accuracy")),
                         f"{d[exposed].median():,.0f} / {g[exposed].median():,.0f}",
                         _ci_count(ga.paired_runs(d, g, exposed), d[exposed].mean()),
                         _ci_count(ga.paired_runs(d, g, "end_tick"), d.end_tick.mean()),
                         f"{g.visits_skipped.mean():,.0f}",
                         f"{d.robots_lost.mean():.2f} / {g.robots_lost.mean():.2f}",
                         _ci(ga.paired_runs(d, g, "robots_lost"), 2),
                         f"{_risky_share(d):.3f} / {_risky_share(g):.3f}"])
        print(_table(["scenario", "accuracy dmmd / rule", "Δ accuracy", "median exposed dmmd / rule",
                      "Δ exposed (mean)", "Δ end tick (mean)", "visits skipped (mean)",
                      "lost dmmd / rule", "Δ lost",
                      "share of visits to the riskiest area dmmd / rule (mean)"], rows) + "\n")

    worlds = [s for s in scen if _is_world(get(s, "dmmd"))]
    if worlds:
        print("## Hazard worlds\n")
        print("Per algorithm and world: accuracy (mean); where the correct area changes during the "
              "run, the mean share of robots on the initially correct (old) answer; the mean share "
              "undecided; runs ending in a wrong consensus; runs stopped by max_ticks; median end "
              "tick; median events exposed; Δ accuracy against dmmd (paired).\n")
        rows = []
        for s in [scen[0], *worlds]:
            d = get(s, "dmmd")
            for alg in ga.algorithm_order(runs.algorithm):
                g = get(s, alg)
                if g.empty:
                    continue
                changed = (g.correct_area != g.correct_area_initial).any()
                old = g.apply(lambda r: r[f"frac_{int(r.correct_area_initial)}"], axis=1).mean() if changed else None
                rows.append([s, alg, f"{g.accuracy.mean():.3f}", "–" if old is None else f"{old:.3f}",
                             f"{g.frac_undecided.mean():.3f}", wrong(g), int((g.reason == "timeout").sum()),
                             f"{g.end_tick.median():,.0f}", f"{g[exposed].median():,.0f}",
                             "–" if alg == "dmmd" else _ci(ga.paired_runs(d, g, "accuracy"))])
        print(_table(["scenario", "algorithm", "accuracy", "old answer", "undecided", "wrong consensus",
                      "timeouts", "median end tick", "median exposed", "Δ accuracy vs dmmd"], rows) + "\n")

    print("## Paired against unpaired intervals\n")
    print("Width of the paired 95% interval of (algorithm − dmmd) divided by the width of the Welch "
          "interval of the same runs taken as independent, over the scenarios where both are "
          "non-zero: median [min, max] (number of scenarios).\n")
    rows = []
    for alg in ga.algorithm_order(runs.algorithm):
        if alg == "dmmd":
            continue
        cells = []
        for metric in ("accuracy", "end_tick", exposed):
            ratios = [r for s in scen if np.isfinite(r := _width_ratio(ga.paired_runs(get(s, "dmmd"), get(s, alg),
                                                                                      metric)))]
            cells.append(f"{np.median(ratios):.2f} [{min(ratios):.2f}, {max(ratios):.2f}] ({len(ratios)})"
                         if ratios else "–")
        rows.append([alg, *cells])
    print(_table(["algorithm", "accuracy", "end tick", exposed], rows) + "\n")

    print("## Robots lost per algorithm\n")
    lossy = [s for s in scen if runs[runs.scenario == s].robots_lost.sum() > 0]
    rows = []
    for alg in ga.algorithm_order(runs.algorithm):
        cells = []
        for s in lossy:
            g = get(s, alg)
            cells.append(f"{g.robots_lost.mean():.1f} ({int((g.reason == 'extinct').sum())} extinct, "
                         f"accuracy {g.accuracy.mean():.3f}, exposed {g[exposed].median():,.0f})")
        rows.append([alg, *cells])
    print(_table(["algorithm", *lossy], rows) + "\n")

    if len(argv) > 1 and Path(argv[1]).exists():
        sm = ga.open_dataset(argv[1]).runs
        print("## Skip margin\n")
        print("Δ: paired by rep against skip_margin 0 (dmmd) of the same environment, same worlds.\n")
        rows = []
        for (env, margin), g in sm.groupby(["env", "skip_margin"], sort=False):
            z = sm[(sm.env == env) & (sm.skip_margin == 0)]
            rows.append([env, f"{margin:g}", len(g), f"{g.accuracy.mean():.3f}", int((g.accuracy == 1).sum()),
                         f"{g.end_tick.median():,.0f}", f"{g[exposed].median():,.0f}",
                         f"{g.visits_skipped.mean():,.0f}",
                         "–" if margin == 0 else _ci(ga.paired_runs(z, g, "accuracy")),
                         "–" if margin == 0 else _ci_count(ga.paired_runs(z, g, exposed), z[exposed].mean())])
        print(_table(["env", "skip_margin", "runs", "accuracy", "fully correct", "median end tick",
                      "median exposed", "visits skipped (mean)", "Δ accuracy", "Δ exposed (mean)"], rows) + "\n")

        print("## The same designs in both sweeps\n")
        print("The same design point run in the scorecard and in the skip-margin sweep: same worlds "
              "(seeded by seed and rep); the robots' streams are seeded by the design point's index as "
              "well, so they are the same only where that index is (end ticks identical). "
              "Δ = skip-margin sweep − scorecard, paired by rep.\n")
        rows = []
        for alg, margin in (("dmmd", 0.0), ("dmmd_skip", 0.25)):
            for env in dict.fromkeys(sm.env):
                a = runs[(runs.algorithm == alg) & (runs.scenario == env)]
                b = sm[(sm.env == env) & (sm.skip_margin == margin)]
                if a.empty or b.empty:
                    continue
                rows.append([f"{alg} (skip_margin {margin:g})", env,
                             f"{a.accuracy.mean():.3f} / {b.accuracy.mean():.3f}",
                             _ci(ga.paired_runs(a, b, "accuracy")),
                             f"{a[exposed].median():,.0f} / {b[exposed].median():,.0f}",
                             "identical" if a.sort_values("rep").end_tick.tolist() ==
                             b.sort_values("rep").end_tick.tolist() else "differ"])
        print(_table(["design", "env", "accuracy scorecard / skip sweep", "Δ accuracy",
                      "median exposed scorecard / skip sweep", "end ticks"], rows) + "\n")
    return 0


if __name__ == "__main__":
    pd.set_option("display.width", 200)
    sys.exit(main(sys.argv[1:]))
