"""The paper's claims, judged by fixed criteria, for every preset and every reading of the
second reading study (docs/reproduction.md, "The claims, one by one" and "The second
reading study").

    python sweeps/claims.py [RESULTS_DIR] [OUT_DIR]          # tables and figures
    python sweeps/claims.py [RESULTS_DIR] [OUT_DIR] --splice docs/reproduction.md

Reads from RESULTS_DIR (default results/, made by sweeps/reproduce.sh) the paper grid of
each preset (``paper_literal`` for literal, ``paper`` for paper, ``paper_<name>`` for any
other preset of gammaswarm.PRESETS), ``study_adoption`` and ``study_baseline``, and the
``report/interarrival.csv`` of each grid. Writes to OUT_DIR (default docs/figures/claims):
``claims.md``/``claims.csv`` (one column per preset), ``unreproduced.md``,
``screening.md``/``screening.csv`` and ``screening.png`` (every reading of
study_adoption), ``separation.md`` and ``sticky.md`` (what a lower separation level and
sticky adoption cost), ``baseline.md`` (study_baseline), ``drops.md`` and
``fig3c_adopt_rule.png`` (where Fig. 3c's dips come from), ``claims_count.md``. ``--splice FILE`` replaces, in FILE, the text between each
``<!-- generated: NAME -->`` and the next ``<!-- end generated -->`` by OUT_DIR/NAME, so
docs/reproduction.md quotes the tables of the current results. Missing datasets are
skipped with a note in the tables.

Every claim is judged by a criterion stated in CLAIMS below (and in the doc), on 64 runs
per cell; a reading "reproduces" a claim when the criterion holds.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

import gammaswarm as gs
from reproduction_tables import M, md  # the same number and table formats
from gammaswarm import analysis as ga

ARGS = [a for a in sys.argv[1:] if not a.startswith("--")]
RESULTS = Path(ARGS[0]) if len(ARGS) > 0 else Path("results")
OUT = Path(ARGS[1]) if len(ARGS) > 1 else Path("docs/figures/claims")
SPLICE = sys.argv[sys.argv.index("--splice") + 1] if "--splice" in sys.argv else None
CAP = 10_000_000
ALGS = ["dmmd", "dmmd_sharing", "dmmd_high_prior", "baseline"]
ENVS = ["easy", "difficult"]
SHORT = {"dmmd": "dmmd", "dmmd_sharing": "sharing", "dmmd_high_prior": "HP", "baseline": "base"}


def grid_dataset(preset: str) -> str:
    return {"literal": "paper_literal", "paper": "paper"}.get(preset, f"paper_{preset}")


def open_runs(name: str) -> pd.DataFrame | None:
    path = RESULTS / name
    if not (path / "runs").exists():
        return None
    return ga.open_dataset(path).runs


# ------------------------------------------------------------------ a grid of runs

class Grid:
    """Runs of the four algorithms in both environments: consensus runs, and
    opinion-selection runs if there are any. Without them, an opinion-selection run is
    read off the consensus run with the same random stream: it would have stopped at the
    consensus run's all_decided_tick (the runs are identical up to then), or at the cap if
    that never came; its accuracy is unknown."""

    def __init__(self, runs: pd.DataFrame):
        self.runs = runs
        self.has_opinion = bool((runs["termination"] == "opinion").any())

    def cell(self, alg: str, env: str, term: str = "consensus") -> pd.DataFrame:
        r = self.runs
        return r[(r["algorithm"] == alg) & (r["env"] == env) & (r["termination"] == term)]

    def has(self, alg: str) -> bool:
        return bool((self.runs["algorithm"] == alg).any())

    def opinion_end(self, alg: str, env: str) -> np.ndarray:
        if self.has_opinion:
            return self.cell(alg, env, "opinion")["end_tick"].to_numpy(dtype=float)
        c = self.cell(alg, env)
        return c["all_decided_tick"].astype("Float64").fillna(float(c["max_ticks"].iloc[0])) \
            .to_numpy(dtype=float)

    def events(self, alg: str, env: str) -> pd.Series:
        """Events per run, both criteria pooled when both were run (the paper's Fig. 2c)."""
        r = self.runs
        return r[(r["algorithm"] == alg) & (r["env"] == env)]["events_observed"].astype(float)


def fully_correct(c: pd.DataFrame) -> int:
    return int(((c["accuracy"] == 1.0) & (c["reason"] != "timeout")).sum())


def lead_count(c: pd.DataFrame) -> int:
    """Consensus runs in which every robot was decided strictly before the run ended."""
    ad = c["all_decided_tick"].astype("Float64")
    return int(((ad < c["end_tick"]) & ad.notna() & (c["reason"] != "timeout")).sum())


# ------------------------------------------------------------------ the claims

@dataclass
class Claim:
    id: str
    paper: str          # the paper's statement, short
    criterion: str      # how it is judged here
    judge: Callable     # Grid -> (True/False/None, numbers)
    needs: tuple = ()   # algorithms it needs; "opinion" if it needs opinion-selection runs
    baseline: bool = False
    converged: tuple = ()  # (algorithm, env) cells whose consensus runs must mostly end
    measure: str = ""      # what the numbers of a cell are


def c1(g: Grid):
    parts, ok_all = [], True
    for alg in ("dmmd", "dmmd_high_prior", "baseline"):
        n = [fully_correct(g.cell(alg, e)) for e in ENVS]
        ok_all &= all(x >= 63 for x in n)
        parts.append(f"{SHORT[alg]} {n[0]}/{n[1]}")
    return ok_all, ", ".join(parts)


def c2a(g: Grid):
    parts, ok = [], True
    for alg in ("dmmd", "dmmd_high_prior", "baseline"):
        n = [lead_count(g.cell(alg, e)) for e in ENVS]
        ok &= all(x >= 32 for x in n)
        parts.append(f"{SHORT[alg]} {n[0]}/{n[1]}")
    return ok, ", ".join(parts)


def c2b(g: Grid):
    if not g.has_opinion:
        return None, "needs opinion-selection runs"
    parts, drops, ok = [], [], True
    for alg in ("dmmd", "dmmd_high_prior", "baseline"):
        for e in ENVS:
            con = g.cell(alg, e)["accuracy"].mean()
            op = g.cell(alg, e, "opinion")["accuracy"].mean()
            drops.append(con - op)
            ok &= op <= con + 0.01
        parts.append(f"{SHORT[alg]} {drops[-2]:+.2f}/{drops[-1]:+.2f}")
    ok &= float(np.mean(drops)) <= 0.15
    return ok, ", ".join(parts)


def c2c(g: Grid):
    parts, ok = [], True
    for e in ENVS:
        c = g.cell("dmmd_sharing", e)
        done = c[c["reason"] != "timeout"]
        if not len(done):
            parts.append(f"{e}: no run ended")
            ok = False
            continue
        gap = ((done["end_tick"] - done["all_decided_tick"].astype("Float64")) / done["end_tick"])
        med = float(gap.median())
        ok &= med <= 0.1
        parts.append(f"{e} {med:.0%}")
    return ok, ", ".join(parts)


def c3a(g: Grid):
    s, d = g.cell("dmmd_sharing", "easy"), g.cell("dmmd", "easy")
    ms, md_ = s["end_tick"].median(), d["end_tick"].median()
    a_s = s["all_decided_tick"].astype("Float64").fillna(CAP).median()
    a_d = d["all_decided_tick"].astype("Float64").fillna(CAP).median()
    return bool(ms < md_ and a_s < a_d), f"consensus {M(ms)} vs {M(md_)}; all decided {M(a_s)} vs {M(a_d)}"


def c3b(g: Grid):
    a = float(g.cell("dmmd_sharing", "easy")["all_decided_tick"].astype("Float64").fillna(CAP).median())
    return bool(2e5 <= a <= 8e5), M(a)


def c3c(g: Grid):
    bad_s = sum(64 - fully_correct(g.cell("dmmd_sharing", e)) for e in ENVS)
    wrong = sum(int((g.cell("dmmd_sharing", e)["accuracy"] < 0.5).sum()) for e in ENVS)
    bad_d = sum(64 - fully_correct(g.cell("dmmd", e)) for e in ENVS)
    return bool(wrong >= 1 and bad_s > bad_d), f"sharing {bad_s} ({wrong} wrong majority), dmmd {bad_d}"


def c4a(g: Grid):
    m = float(np.mean(g.opinion_end("dmmd", "easy")))
    return bool(1.2e6 <= m <= 1.8e6), M(m)


def c4b(g: Grid):
    m = float(g.cell("dmmd", "easy")["end_tick"].mean())
    return bool(1.6e6 <= m <= 2.2e6), M(m)


def c4c(g: Grid):
    op = int((g.opinion_end("dmmd", "easy") < 2e6).sum())
    con = int((g.cell("dmmd", "easy")["end_tick"] < 2e6).sum())
    return bool(abs(op - 55) <= 7 and abs(con - 44) <= 7), f"{op}, {con}"


def c5(g: Grid):
    return g.bias_verdict if hasattr(g, "bias_verdict") else (None, "needs the grid's report")


def q(s: pd.Series, p: float) -> float:
    return float(s.quantile(p))


def c6a(g: Grid):
    med = {a: q(g.events(a, "easy"), 0.5) for a in ("dmmd", "baseline", "dmmd_high_prior")}
    ok = med["dmmd"] < med["baseline"] and med["dmmd"] < med["dmmd_high_prior"]
    return bool(ok), ", ".join(f"{SHORT[a]} {v:,.0f}" for a, v in med.items())


def c6b(g: Grid):
    med = {a: q(g.events(a, "difficult"), 0.5) for a in ("dmmd", "baseline", "dmmd_high_prior")}
    ratio = max(med.values()) / min(med.values())
    return bool(ratio <= 1.25), ", ".join(f"{SHORT[a]} {v:,.0f}" for a, v in med.items()) + f" ({ratio:.2f})"


def c6c(g: Grid):
    q3 = {a: q(g.events(a, "difficult"), 0.75) for a in ("dmmd", "baseline", "dmmd_high_prior")}
    ok = q3["baseline"] > 1.5 * max(q3["dmmd"], q3["dmmd_high_prior"])
    return bool(ok), ", ".join(f"{SHORT[a]} {v:,.0f}" for a, v in q3.items())


def e1(g: Grid):
    parts, ok = [], True
    for e in ENVS:
        d, b = g.cell("dmmd", e)["end_tick"].median(), g.cell("baseline", e)["end_tick"].median()
        ok &= d < b
        parts.append(f"{M(d)} vs {M(b)}")
    return bool(ok), "; ".join(parts)


def e2(g: Grid):
    he, de = g.cell("dmmd_high_prior", "easy")["end_tick"].median(), g.cell("dmmd", "easy")["end_tick"].median()
    hd, dd = g.cell("dmmd_high_prior", "difficult"), g.cell("dmmd", "difficult")
    ratio = hd["end_tick"].median() / dd["end_tick"].median()
    acc_h, acc_d = hd["accuracy"].mean(), dd["accuracy"].mean()
    ok = he > de and 0.8 <= ratio <= 1.25 and acc_h >= acc_d - 0.05
    return bool(ok), f"{M(he)} vs {M(de)}; {ratio:.2f}; {acc_h:.2f} vs {acc_d:.2f}"


def e3(g: Grid):
    parts, ok = [], True
    for alg in ("dmmd", "baseline"):
        a, b = g.cell(alg, "easy")["end_tick"].median(), g.cell(alg, "difficult")["end_tick"].median()
        ok &= b > a
        parts.append(f"{SHORT[alg]} {M(a)} → {M(b)}")
    return bool(ok), ", ".join(parts)


CLAIMS = [
    Claim("1", "consensus: every algorithm but sharing always correct, both environments",
          "dmmd, high prior and baseline each ≥ 63/64 runs fully correct (consensus on the safe area) in "
          "both environments", c1, ("dmmd", "dmmd_high_prior", "baseline"), baseline=True,
          measure="fully correct of 64, easy/difficult"),
    Claim("2a", "opinion selection ends sooner",
          "in each of those six cells, ≥ 32/64 consensus runs had every robot decided strictly before "
          "consensus (where the opinion-selection run with the same random stream stops)", c2a,
          ("dmmd", "dmmd_high_prior", "baseline"), baseline=True,
          measure="consensus runs of 64 with every robot decided before consensus, easy/difficult"),
    Claim("2b", "… with slightly lower accuracy",
          "opinion-selection accuracy ≤ consensus accuracy (+0.01) in each of the six cells, and lower by "
          "≤ 0.15 on average", c2b, ("dmmd", "dmmd_high_prior", "baseline", "opinion"), baseline=True,
          converged=tuple((a, e) for a in ("dmmd", "dmmd_high_prior", "baseline") for e in ENVS),
          measure="accuracy consensus − opinion selection, easy/difficult"),
    Claim("2c", "no difference between the criteria for sharing",
          "sharing: median of (consensus tick − all-decided tick) / consensus tick ≤ 10% in both "
          "environments", c2c, ("dmmd_sharing",),
          converged=(("dmmd_sharing", "easy"), ("dmmd_sharing", "difficult")),
          measure="sharing, median (consensus − all-decided tick) / consensus tick: easy, difficult"),
    Claim("3a", "sharing is faster", "easy: sharing's median consensus tick and median all-decided "
          "tick below dmmd's", c3a, ("dmmd", "dmmd_sharing"), converged=(("dmmd", "easy"), ("dmmd_sharing", "easy")),
          measure="easy medians, sharing vs dmmd"),
    Claim("3b", "sharing: complete opinions around 4×10^5", "sharing easy: median all-decided tick in "
          "[2, 8]×10^5", c3b, ("dmmd_sharing",), converged=(("dmmd_sharing", "easy"),),
          measure="sharing easy, median all-decided tick"),
    Claim("3c", "sharing sometimes wrong", "≥ 1 of sharing's 128 consensus runs ends with a wrong "
          "majority, and sharing has more runs not fully correct than dmmd", c3c, ("dmmd", "dmmd_sharing"),
          measure="runs of 128 not fully correct"),
    Claim("4a", "dmmd easy: all robots decided after ≈1.5×10^6", "mean opinion-selection end in "
          "[1.2, 1.8]×10^6", c4a, ("dmmd",), converged=(("dmmd", "easy"),),
          measure="dmmd easy, mean opinion-selection end"),
    Claim("4b", "dmmd easy: mean consensus 1.9×10^6", "mean consensus end in [1.6, 2.2]×10^6", c4b,
          ("dmmd",), converged=(("dmmd", "easy"),),
          measure="dmmd easy, mean consensus end"),
    Claim("4c", "dmmd easy: 55 (opinion) and 44 (consensus) of 64 runs end below 2×10^6",
          "both counts within ±7 (about 2 binomial standard deviations)", c4c, ("dmmd",),
          converged=(("dmmd", "easy"),),
          measure="dmmd easy runs < 2×10^6: opinion, consensus"),
    Claim("5", "measured interarrival times biased short in both areas", "typical dmmd run (report "
          "--resimulate): sample mean < 0.8 × true mean in both areas, both environments", c5, ("dmmd",),
          measure="typical dmmd run, sample mean / true mean: e(asy)/d(ifficult), area"),
    Claim("6a", "easy: dmmd observes the fewest events", "easy, both criteria pooled: dmmd's median "
          "events below baseline's and high prior's", c6a, ("dmmd", "dmmd_high_prior", "baseline"),
          baseline=True, converged=(("dmmd", "easy"), ("dmmd_high_prior", "easy"), ("baseline", "easy")),
          measure="easy, median events per run"),
    Claim("6b", "difficult: medians of events similar", "difficult: the three medians within a factor "
          "1.25", c6b, ("dmmd", "dmmd_high_prior", "baseline"), baseline=True,
          measure="difficult, median events per run (max/min)"),
    Claim("6c", "difficult: baseline's 3rd quartile much higher", "difficult: baseline's Q3 > 1.5 × "
          "dmmd's and high prior's", c6c, ("dmmd", "dmmd_high_prior", "baseline"), baseline=True,
          measure="difficult, Q3 of events per run"),
    Claim("E1", "time to consensus reduced compared to baseline", "dmmd's median consensus tick below "
          "baseline's in both environments", e1, ("dmmd", "baseline"), baseline=True,
          converged=(("dmmd", "easy"), ("dmmd", "difficult"), ("baseline", "easy"), ("baseline", "difficult")),
          measure="median consensus tick dmmd vs baseline: easy; difficult"),
    Claim("E2", "high prior: delayed in easy; in difficult no significant difference in time, "
          "accuracy matching dmmd", "easy: high prior's median consensus tick above dmmd's; difficult: "
          "median ratio in [0.8, 1.25] and accuracy ≥ dmmd's − 0.05", e2, ("dmmd", "dmmd_high_prior"),
          converged=(("dmmd", "easy"), ("dmmd", "difficult"), ("dmmd_high_prior", "easy"),
                     ("dmmd_high_prior", "difficult")),
          measure="median consensus easy HP vs dmmd; difficult HP/dmmd; accuracy difficult HP vs dmmd"),
    Claim("E3", "termination times of dmmd and baseline higher in difficult", "median consensus tick "
          "difficult > easy for dmmd and baseline", e3, ("dmmd", "baseline"), baseline=True,
          converged=(("dmmd", "easy"), ("dmmd", "difficult"), ("baseline", "easy"), ("baseline", "difficult")),
          measure="median consensus tick easy → difficult"),
]


MAX_TIMEOUTS = 6   # a timing claim needs >= 90% of the consensus runs it compares to end


def unconverged(g: Grid, cells) -> str | None:
    """The cells (algorithm, env) with more than MAX_TIMEOUTS consensus runs at the cap."""
    bad = []
    for alg, env in cells:
        to = int((g.cell(alg, env)["reason"] == "timeout").sum())
        if to > MAX_TIMEOUTS:
            bad.append(f"{SHORT[alg]} {env} {to}")
    return ("not converged (timeouts: " + ", ".join(bad) + ")") if bad else None


def judge(claim: Claim, g: Grid):
    for need in claim.needs:
        if need == "opinion":
            if not g.has_opinion:
                return None, "needs opinion-selection runs"
        elif not g.has(need):
            return None, f"needs {need}"
    if claim.converged:
        why = unconverged(g, claim.converged)
        if why:
            ok, text = claim.judge(g)
            return False, f"{why}; {text}"
    try:
        return claim.judge(g)
    except (KeyError, ValueError, ZeroDivisionError, IndexError) as exc:  # a missing cell
        return None, f"not judged ({exc})"


def mark(ok) -> str:
    return "—" if ok is None else ("✓" if ok else "✗")


# ------------------------------------------------------------------ claim 5 from a report

def bias_of(name: str):
    path = RESULTS / name / "report" / "interarrival.csv"
    if not path.exists():
        return None, "needs the grid's report (gammaswarm report --resimulate)"
    t = pd.read_csv(path)
    t = t[t["algorithm"] == "dmmd"] if "algorithm" in t else t
    col = "bias" if "bias" in t.columns else None
    if col is None:
        return None, f"no bias column in {path}"
    vals = {(str(r["setting"]).split()[0], int(r["area"])): float(r[col]) for _, r in t.iterrows()}
    ok = len(vals) >= 4 and all(v < 0.8 for v in vals.values())
    return ok, ", ".join(f"{e[0]}{a} {v:.2f}" for (e, a), v in vals.items())


# ------------------------------------------------------------------ outputs

def presets_with_grids() -> dict[str, Grid]:
    out = {}
    for preset in gs.PRESETS:
        name = grid_dataset(preset)
        runs = open_runs(name)
        if runs is None:
            continue
        g = Grid(runs)
        g.bias_verdict = bias_of(name)
        out[preset] = g
    return out


def claims_table(grids: dict[str, Grid]) -> pd.DataFrame:
    rows = []
    for c in CLAIMS:
        row = {"#": c.id, "paper": c.paper, "criterion (numbers)": f"{c.criterion} ({c.measure})"}
        for preset, g in grids.items():
            ok, text = judge(c, g)
            row[f"`{preset}`"] = f"{mark(ok)} {text}"
            row[f"_ok_{preset}"] = ok
        rows.append(row)
    return pd.DataFrame(rows)


def readings_of_screen(runs: pd.DataFrame) -> list[tuple[dict, pd.DataFrame]]:
    runs = runs.assign(adoption=np.where(~runs["vote_adopt"].astype(bool), "none", runs["adopt_rule"]))
    keys = ["adoption", "ci_window", "time_scale", "separation_level"]
    out = []
    for k, g in runs.groupby(keys, sort=False):
        out.append((dict(zip(keys, k)), g))
    return out


SCREEN_CLAIMS = [c for c in CLAIMS if "opinion" not in c.needs and c.id != "5"]


def screening(base: pd.DataFrame | None) -> pd.DataFrame | None:
    """Every reading of study_adoption with the default baseline (study_baseline,
    shared timer, pooled rule); ``score_base_per_area``: the score with the baseline of
    base_timer = base_rule = per_area instead."""
    runs = open_runs("study_adoption")
    if runs is None:
        return None
    bases = {}
    if base is not None:
        con = base[base["termination"] == "consensus"]
        bases = {"": con[(con["base_timer"] == "shared") & (con["base_rule"] == "pooled")],
                 "_base_per_area": con[(con["base_timer"] == "per_area") & (con["base_rule"] == "per_area")]}
    rows = []
    for key, g in readings_of_screen(runs):
        row = dict(key)
        for suffix, b in (bases or {"": None}).items():
            grid = Grid(pd.concat([g, b]) if b is not None else g)
            passed = []
            for c in SCREEN_CLAIMS:
                ok, _ = judge(c, grid)
                if not suffix:
                    row[c.id] = ok
                if ok:
                    passed.append(c.id)
            row["score" + suffix] = len(passed)
            row["passed" + suffix] = " ".join(passed)
        grid = Grid(pd.concat([g, bases[""]]) if bases else g)
        for alg in ("dmmd", "dmmd_sharing", "dmmd_high_prior"):
            for e in ENVS:
                c = grid.cell(alg, e)
                to = int((c["reason"] == "timeout").sum())
                row[f"{SHORT[alg]} {e}"] = f"{c['accuracy'].mean():.2f} / {M(c['end_tick'].median())} ({to})"
        d = grid.cell("dmmd", "easy")
        row["dmmd easy mean"] = M(d["end_tick"].mean())
        row["dmmd easy all decided (mean)"] = M(np.mean(grid.opinion_end("dmmd", "easy")))
        rows.append(row)
    return pd.DataFrame(rows)


def screening_md(t: pd.DataFrame) -> str:
    sort = [c for c in ("score_base_per_area", "score") if c in t.columns]
    show = t.sort_values(sort, ascending=False, kind="stable")
    cols = ["adoption", "ci_window", "time_scale", "separation_level", "score_base_per_area",
            "passed_base_per_area", "score", "passed",
            "dmmd easy", "dmmd difficult", "sharing easy", "sharing difficult", "HP easy",
            "HP difficult", "dmmd easy mean", "dmmd easy all decided (mean)"]
    out = show[cols].copy()
    out["time_scale"] = out["time_scale"].map(lambda v: f"{v:g}")
    out["separation_level"] = out["separation_level"].map(lambda v: f"{v:g}")
    return md(out)


def screening_figure(t: pd.DataFrame, path: Path) -> None:
    """Score of every reading: time_scale on x, one panel per adoption rule, one line per
    (ci_window, separation_level)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3, sharey=True)
    n = len(SCREEN_CLAIMS)
    styles = {0: "-", 10: "--"}
    colors = {0.95: "#1f77b4", 0.8: "#ff7f0e", 0.5: "#2ca02c"}
    for ax, adoption in zip(axes, ["none", "belief_change", "sticky"]):
        sel = t[t["adoption"] == adoption]
        for (w, sep), g in sel.groupby(["ci_window", "separation_level"]):
            g = g.sort_values("time_scale")
            ax.plot(g["time_scale"], g["score"], ls=styles.get(w, ":"), marker="o", ms=4,
                    color=colors.get(sep, "#555555"), label=f"ci_window {w}, separation {sep:g}")
        ax.set_xscale("log")
        ax.set_xticks([1000, 3000, 10000, 30000], ["1k", "3k", "10k", "30k"])
        ax.set_title({"none": "vote_adopt = false", "belief_change": "vote_adopt, belief_change",
                      "sticky": "vote_adopt, sticky"}[adoption], loc="left", fontsize=10)
        ax.set_xlabel("time_scale")
        ax.set_ylim(-0.3, n + 0.3)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"claims reproduced (of {n} judged)")
    axes[-1].legend(loc="upper left", bbox_to_anchor=(1.02, 1), frameon=False, fontsize=8.5)
    fig.suptitle("Second reading study (sweeps/study_adoption.toml, 64 runs per cell, consensus): "
                 "claims reproduced per reading", fontsize=10.5)
    fig.savefig(path, dpi=90)


def baseline_md(base: pd.DataFrame) -> str:
    rows = []
    for (timer, rule), g in base.groupby(["base_timer", "base_rule"], sort=False):
        for e in ENVS:
            row = {"base_timer": timer, "base_rule": rule, "env": e}
            for term in ("consensus", "opinion"):
                c = g[(g["env"] == e) & (g["termination"] == term)]
                to = int((c["reason"] == "timeout").sum())
                row[f"{term}: acc / median end (t/o)"] = f"{c['accuracy'].mean():.3f} / {M(c['end_tick'].median())} ({to})"
                row[f"{term}: fully correct"] = f"{fully_correct(c)}/64"
            ev = g[g["env"] == e]["events_observed"]
            row["events median [Q1–Q3], both criteria"] = (f"{ev.median():,.0f} [{ev.quantile(0.25):,.0f}–"
                                                           f"{ev.quantile(0.75):,.0f}]")
            row["mean t_obs"] = f"{g[g['env'] == e]['mean_t_obs'].mean():,.0f}"
            rows.append(row)
    return md(pd.DataFrame(rows))


def drops_rows(name: str, runs: pd.DataFrame, by: list[str], label: dict) -> list[dict]:
    ds = ga.open_dataset(RESULTS / name)
    if "timeseries" not in ds.tables:
        return []
    sel = runs[(runs["env"] == "easy") & (runs["termination"] == "consensus")
               & (runs["algorithm"] != "baseline")]
    ts = ds.load("timeseries", columns=["run_id", "tick", "n_undecided", "n_0", "n_1"],
                 run_ids=list(sel["run_id"]))
    d = ga.opinion_drops(sel, ts, by=by)
    rows = []
    for _, r in d.iterrows():
        g = sel
        for k in by:
            g = g[g[k] == r[k]]
        rows.append(label | {
            "algorithm": r["algorithm"],
            "vote_adopt / adopt_rule": f"{bool(g['vote_adopt'].iloc[0])} / {g['adopt_rule'].iloc[0]}",
            "accuracy / median end": f"{g['accuracy'].mean():.2f} / {M(g['end_tick'].median())}",
            "left the correct opinion, per 10^6 ticks": f"{r['lost_per_million_ticks']:,.1f}",
            "of them to undecided": f"{r['to_undecided']:.0%}" if np.isfinite(r["to_undecided"]) else "—",
            "undecided rises per run": f"{r['undecided_rises_per_run']:,.0f}"})
    return rows


def drops_md(grids: dict[str, Grid]) -> str:
    """Fig. 3c's dips: robots leaving the correct opinion, and how many became undecided
    (consensus runs, easy), per preset grid and in study_drops (paper, both adopt_rule)."""
    rows = []
    runs = open_runs("study_drops")
    if runs is not None:
        rows += drops_rows("study_drops", runs, ["adopt_rule", "algorithm"],
                           {"runs": "study_drops (preset paper)"})
    for preset, g in grids.items():
        rows += drops_rows(grid_dataset(preset), g.runs, ["algorithm"], {"runs": f"preset {preset}"})
    return md(pd.DataFrame(rows)) if rows else "(no dataset with a timeseries)"


def drops_figure(path: Path) -> None:
    """Single runs of dmmd under preset paper (study_drops): the fraction of robots correct
    (solid) and decided (dashed) over time, adopt_rule belief_change (the preset) against
    sticky. Where the solid line dips with the dashed one, robots became undecided."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    runs = open_runs("study_drops")
    if runs is None:
        return
    ds = ga.open_dataset(RESULTS / "study_drops")
    sel = runs[runs["algorithm"] == "dmmd"].sort_values(["point", "rep"])
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharey=True)
    colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd"]
    for ax, rule in zip(axes, ("belief_change", "sticky")):
        g = sel[sel["adopt_rule"] == rule].head(5)
        ts = ds.load("timeseries", columns=["run_id", "tick", "n_undecided", "n_0", "n_1"],
                     run_ids=list(g["run_id"]))
        for c, (_, r) in zip(colors, g.iterrows()):
            t = ts[ts["run_id"] == r["run_id"]].sort_values("tick")
            n = float(r["n_robots"])
            ax.plot(t["tick"], t[f"n_{int(r['correct_area'])}"] / n, color=c, lw=1.2)
            ax.plot(t["tick"], 1 - t["n_undecided"] / n, color=c, lw=1.0, ls="--", alpha=0.8)
        ax.set_title(f"adopt_rule = {rule}: 5 runs", loc="left", fontsize=10)
        ax.set_xlabel("time (ticks)")
        ax.xaxis.set_major_formatter(lambda v, _p: f"{v / 1e6:g}M" if v else "0")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fraction of robots: correct (solid), decided (dashed)")
    fig.suptitle("dmmd, easy, consensus, preset paper (sweeps/study_drops.toml): "
                 "single runs, one row every 10^4 ticks", fontsize=10.5)
    fig.savefig(path, dpi=90)


def sticky_md() -> str:
    """What sticky adoption does to accuracy: study_adoption, ci_window 0, per time_scale
    and separation_level: high prior difficult fully correct, dmmd difficult and easy runs
    with a wrong majority, belief_change against sticky."""
    runs = open_runs("study_adoption")
    if runs is None:
        return "(study_adoption missing)"
    runs = runs[(runs["ci_window"] == 0) & runs["vote_adopt"].astype(bool)]
    rows = []
    for (ts, sep), g in runs.groupby(["time_scale", "separation_level"], sort=True):
        row = {"time_scale": f"{ts:g}", "separation_level": f"{sep:g}"}
        for rule in ("belief_change", "sticky"):
            h = g[g["adopt_rule"] == rule]
            hp = h[(h["algorithm"] == "dmmd_high_prior") & (h["env"] == "difficult")]
            dd = h[(h["algorithm"] == "dmmd") & (h["env"] == "difficult")]
            de = h[(h["algorithm"] == "dmmd") & (h["env"] == "easy")]
            row[f"{rule}: HP difficult fully correct"] = f"{fully_correct(hp)}/64"
            row[f"{rule}: dmmd wrong majority, easy / difficult"] = (
                f"{int((de['accuracy'] < 0.5).sum())} / {int((dd['accuracy'] < 0.5).sum())}")
        rows.append(row)
    return md(pd.DataFrame(rows))


def separation_md(screen: pd.DataFrame | None) -> str:
    """What the opinion test's level costs: study_adoption at paper's window and time scale."""
    runs = open_runs("study_adoption")
    if runs is None:
        return "(study_adoption missing)"
    runs = runs[(runs["ci_window"] == 0) & (runs["time_scale"] == 3000.0) & runs["vote_adopt"].astype(bool)]
    rows = []
    for (rule, sep), g in runs.groupby(["adopt_rule", "separation_level"], sort=False):
        row = {"adopt_rule": rule, "separation_level": f"{sep:g}"}
        for alg, env in (("dmmd", "easy"), ("dmmd", "difficult"), ("dmmd_sharing", "easy"),
                         ("dmmd_high_prior", "difficult")):
            c = g[(g["algorithm"] == alg) & (g["env"] == env)]
            row[f"{SHORT[alg]} {env}: fully correct, mean end"] = f"{fully_correct(c)}/64, {M(c['end_tick'].mean())}"
        sh = g[(g["algorithm"] == "dmmd_sharing") & (g["env"] == "easy")]
        row["sharing easy: median all decided"] = M(sh["all_decided_tick"].astype("Float64").fillna(CAP).median())
        d = g[(g["algorithm"] == "dmmd") & (g["env"] == "easy")]
        row["dmmd easy: median events"] = f"{d['events_observed'].median():,.0f}"
        rows.append(row)
    t = pd.DataFrame(rows).sort_values(["adopt_rule", "separation_level"], ascending=[True, False])
    return md(t)


def reading_label(r: pd.Series) -> str:
    return (f"{r['adoption']}, ci_window {r['ci_window']}, time_scale {r['time_scale']:g}, "
            f"separation {r['separation_level']:g}")


def unreproduced_md(table: pd.DataFrame, screen: pd.DataFrame | None, grids) -> str:
    """Claims no preset reproduces, whether some reading of study_adoption does, and the
    pairs of claims that readings reproduce only apart."""
    out = ["**Claims that no preset reproduces** (the numbers of each preset; and the readings of "
           "`study_adoption.toml` that reproduce the claim, of "
           f"{len(screen) if screen is not None else 0}, judged on consensus runs with the default "
           "baseline):", ""]
    for _, row in table.iterrows():
        oks = [row[f"_ok_{p}"] for p in grids]
        if any(o is True for o in oks):
            continue
        measure = next(c.measure for c in CLAIMS if c.id == row["#"])
        nums = f"{measure}: " + "; ".join(f"`{p}` {row[f'`{p}`'][2:]}" for p in grids)
        if screen is not None and row["#"] in screen.columns:
            hit = screen[screen[row["#"]] == True]  # noqa: E712
            which = "none" if hit.empty else f"{len(hit)}: " + "; ".join(reading_label(r) for _, r in hit.iterrows())
        else:
            which = "not judged there"
        out.append(f"- **{row['#']}** {row['paper']}. {nums}. Readings: {which}.")
    if screen is not None:
        ids = [c.id for c in SCREEN_CLAIMS if c.id in screen.columns]
        ok = screen[ids] == True  # noqa: E712
        pairs = []
        for a_i, a in enumerate(ids):
            for b in ids[a_i + 1:]:
                if ok[a].sum() >= 4 and ok[b].sum() >= 4 and not (ok[a] & ok[b]).any():
                    pairs.append(f"{a} ({int(ok[a].sum())}) and {b} ({int(ok[b].sum())})")
        out += ["", "**Claims that readings of `study_adoption.toml` reproduce only apart** (each by "
                "at least 4 readings, the number in brackets, never both by one): "
                + (", ".join(pairs) or "none") + "."]
    return "\n".join(out)


def splice(path: Path) -> None:
    text = path.read_text()
    pat = re.compile(r"(<!-- generated: (\S+) -->\n)(.*?)(<!-- end generated -->)", re.S)

    def repl(m):
        f = OUT / m.group(2)
        if not f.exists():
            return m.group(0)
        return m.group(1) + f.read_text().rstrip("\n") + "\n" + m.group(4)

    new = pat.sub(repl, text)
    if new != text:
        path.write_text(new)
    print(f"spliced {path}")


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    grids = presets_with_grids()
    base = open_runs("study_baseline")
    if grids:
        table = claims_table(grids)
        shown = table[[c for c in table.columns if not c.startswith("_ok_")]]
        (OUT / "claims.md").write_text(md(shown) + "\n")
        long = [{"claim": r["#"], "preset": p, "reproduced": r[f"_ok_{p}"], "numbers": r[f"`{p}`"][2:]}
                for _, r in table.iterrows() for p in grids]
        pd.DataFrame(long).to_csv(OUT / "claims.csv", index=False)
        counts = {p: int(sum(table[f"_ok_{p}"] == True)) for p in grids}  # noqa: E712
        (OUT / "claims_count.md").write_text(", ".join(f"`{p}` {n} of {len(CLAIMS)}" for p, n in counts.items()) + "\n")
        (OUT / "drops.md").write_text(drops_md(grids) + "\n")
        drops_figure(OUT / "fig3c_adopt_rule.png")
    screen = screening(base)
    if screen is not None:
        screen.to_csv(OUT / "screening.csv", index=False)
        (OUT / "screening.md").write_text(screening_md(screen) + "\n")
        screening_figure(screen, OUT / "screening.png")
        (OUT / "separation.md").write_text(separation_md(screen) + "\n")
        (OUT / "sticky.md").write_text(sticky_md() + "\n")
    if base is not None:
        (OUT / "baseline.md").write_text(baseline_md(base) + "\n")
    if grids:
        (OUT / "unreproduced.md").write_text(unreproduced_md(table, screen, grids) + "\n")
    print(f"wrote {OUT}")
    if SPLICE:
        splice(Path(SPLICE))


if __name__ == "__main__":
    main()
