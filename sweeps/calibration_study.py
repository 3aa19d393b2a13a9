"""The calibration studies of docs/calibration.md.

    python sweeps/calibration_study.py identifiability [RESULTS_DIR]
    python sweeps/calibration_study.py paper [RESULTS_DIR]

``identifiability``: computes the targets from a 256-repetition run of dmmd (preset
paper, easy, consensus) at known values (obs_factor = 2, prior_b = 4000), writes one
calibration file per kind of target (sweeps/calibrate_ident_*.toml, the same file on
every run), calibrates each into RESULTS_DIR/calibration/ident_<kind> (default
results/) and prints per calibration and parameter the truth, the 90% interval, whether
it covers the truth, and its width against the prior's.

``paper``: runs sweeps/calibrate_paper_abc.toml and calibrate_paper_optimize.toml, then
the paper's grid (4 algorithms x 2 environments x 2 criteria x 64 repetitions, cap 10^7)
at each best point and at the preset ``paper``, and prints which of the claims of
docs/reproduction.md (judged by sweeps/claims.py's criteria) hold at each.

Both print Markdown tables (docs/calibration.md quotes them).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

STUDY = sys.argv[1] if len(sys.argv) > 1 else "identifiability"
RESULTS = Path(sys.argv[2]) if len(sys.argv) > 2 else REPO / "results"

TRUTH = {"obs_factor": 2.0, "prior_b": 4000.0}
TRUTH_REPS = 256
REPS = 16
# a cap of 6x10^6 ticks bounds the cost of the prior's slow corners (at the truth, runs end
# near 2x10^6)
BASE = {"preset": "paper", "algorithm": "dmmd", "env": "easy", "termination": "consensus",
        "max_ticks": 6_000_000}
PRIORS = {"obs_factor": (0.5, 8.0), "prior_b": (500.0, 32000.0)}
# kind of target -> (statistic, column) pairs
KINDS = {
    "time": [("mean", "end_tick"), ("std", "end_tick"), ("mean", "all_decided_tick")],
    "effort": [("mean", "events_observed"), ("mean", "mean_t_obs")],
    "dissemination": [("mean", "mean_t_diss")],
}
KINDS["all"] = KINDS["time"] + KINDS["effort"] + KINDS["dissemination"]


def calibrate(spec: Path, out: Path) -> dict:
    cmd = [sys.executable, "-m", "gammaswarm", "calibrate", str(spec), "--out", str(out), "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
    return json.loads((out / "summary.json").read_text())


def md(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def g(x) -> str:
    return f"{x:.3g}" if isinstance(x, float) else str(x)


# --- study 1 -------------------------------------------------------------------------

def identifiability() -> None:
    import gammaswarm as gs

    runs = gs.simulate(BASE | TRUTH, reps=TRUTH_REPS, seed=1000).runs
    specs = {}
    for kind, stats in KINDS.items():
        lines = [f"# Identifiability study (docs/calibration.md, study 1), targets of kind '{kind}':",
                 f"# statistics of a {TRUTH_REPS}-repetition run at obs_factor = 2, prior_b = 4000",
                 "# (written by sweeps/calibration_study.py identifiability; sd = the statistic's",
                 f"# standard error at {REPS} repetitions plus that of the {TRUTH_REPS}-repetition truth).",
                 'method = "abc"', f"reps = {REPS}", "seed = 2", "budget = 480", "population = 24",
                 "acceptance = 0.3", "", "[base]"]
        lines += [f"{k} = {json.dumps(v)}" for k, v in BASE.items()]
        for name, (lo, hi) in PRIORS.items():
            lines += ["", f"[parameters.{name}]", f"low = {lo!r}", f"high = {hi!r}", "log = true"]
        for stat, col in stats:
            v = runs[col].astype(float).dropna()
            value = float(v.mean() if stat == "mean" else v.std(ddof=1))
            # standard error of a mean; of a standard deviation about sd / sqrt(2 (n - 1))
            scale = float(v.std(ddof=1)) * (1.0 if stat == "mean" else 1 / np.sqrt(2))
            sd = scale * np.sqrt(1 / REPS + 1 / TRUTH_REPS)
            lines += ["", "[[targets]]", f'name = "{stat}_{col}"', f'statistic = "{stat}"',
                      f'column = "{col}"', f"value = {float(f'{value:.6g}')!r}",
                      f"sd = {float(f'{sd:.4g}')!r}"]
        path = HERE / f"calibrate_ident_{kind}.toml"
        path.write_text("\n".join(lines) + "\n")
        specs[kind] = path
    rows = []
    for kind, path in specs.items():
        s = calibrate(path, RESULTS / "calibration" / f"ident_{kind}")
        for name, truth in TRUTH.items():
            p = s["parameters"][name]
            lo, hi = PRIORS[name]
            width = np.log10(p["q95"] / p["q05"]) / np.log10(hi / lo)
            covered = p["q05"] <= truth <= p["q95"]
            rows.append([kind, name, g(truth), g(p["median"]), f"[{g(p['q05'])}, {g(p['q95'])}]",
                         "yes" if covered else "**no**", f"{width:.2f}", g(p["best"])])
    print(md(["targets", "parameter", "truth", "posterior median", "90% interval", "covers",
              "interval / prior width (log)", "best"], rows))


# --- study 2 -------------------------------------------------------------------------

def paper_grid(values: dict, out: Path) -> "object":
    """The paper's grid at ``values`` over the preset paper; returns claims.Grid."""
    from claims import Grid
    from gammaswarm import analysis as ga

    lines = ["reps = 64", "seed = 1", "record = []", "", "[base]", 'preset = "paper"']
    for k, v in values.items():
        lines.append(f"{k} = {json.dumps(v)}")
    lines += ["", "[grid]", 'algorithm = ["dmmd", "dmmd_sharing", "dmmd_high_prior", "baseline"]',
              'env = ["easy", "difficult"]', 'termination = ["consensus", "opinion"]']
    out.mkdir(parents=True, exist_ok=True)
    spec = out.parent / f"{out.name}.toml"
    spec.write_text("\n".join(lines) + "\n")
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    subprocess.run([sys.executable, "-m", "gammaswarm", "sweep", str(spec), "--out", str(out), "--quiet",
                    "--overwrite"], check=True, env=env, stdout=subprocess.DEVNULL)
    return Grid(ga.open_dataset(out).runs)


def paper() -> None:
    sys.argv = sys.argv[:1]  # claims.py reads its own arguments at import
    from claims import CLAIMS, judge, mark

    bests = {}
    rows = []
    for method in ("abc", "optimize"):
        s = calibrate(HERE / f"calibrate_paper_{method}.toml", RESULTS / "calibration" / f"paper_{method}")
        bests[method] = s["best"]["values"]
        for name, p in s["parameters"].items():
            extra = (" (" + ", ".join(f"{k}: {v:.2f}" for k, v in p["probabilities"].items()) + ")"
                     if "probabilities" in p else "")
            rows.append([method, name, g(p["median"]) + extra, f"[{g(p['q05'])}, {g(p['q95'])}]", g(p["best"])])
        print(f"\n{method}: best distance {s['best']['distance']:.3g}")
        print(md(["target", "observed", "at best", "spread (5%-95%)"],
                 [[t["name"], g(t["observed"]), g(t["simulated_at_best"]),
                   f"{g(t.get('simulated_q05', float('nan')))}-{g(t.get('simulated_q95', float('nan')))}"]
                  for t in s["targets"]]))
    print()
    print(md(["method", "parameter", "median", "5%-95%", "best"], rows))
    grids = {"preset paper": paper_grid({}, RESULTS / "calibration" / "grid_preset_paper")}
    for method, values in bests.items():
        grids[f"{method} best"] = paper_grid(values, RESULTS / "calibration" / f"grid_{method}_best")
    table = []
    for c in CLAIMS:
        cells = []
        for grid in grids.values():
            ok, text = judge(c, grid)
            cells.append(f"{mark(ok)} {text}")
        table.append([c.id, c.paper, *cells])
    print()
    print(md(["claim", "paper", *grids], table))
    print()
    print(md(["", *grids], [["claims holding", *[
        str(sum(1 for c in CLAIMS if judge(c, grid)[0])) for grid in grids.values()]]]))


if __name__ == "__main__":
    {"identifiability": identifiability, "paper": paper}[STUDY]()
