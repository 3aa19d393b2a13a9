"""Speed of paths (issue 23): engine time per state change, one-thread processes of two
trees alternating (benchmarks/revisions.py's ``_run_tree``), so load from other work on
the shared machine hits both alike.

    PYTHONPATH=. python benchmarks/paths_speed.py [--base REV] [--rounds 3]

* switched off: dmmd and baseline (paper, easy, termination none) on the base revision
  and on this tree (the composite group folded off): the ratio per state change;
* switched on, this tree only: a 4-path diamond (two layers of two segments) against
  4 areas whose rates are the diamond's path totals.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchmarks.revisions import _run_tree, extract_revision  # noqa: E402

_PAPER = {"env": "easy", "termination": "none"}
SEG = [1 / 40000, 1 / 20000, 1 / 40000, 1 / 20000]
DIAMOND = [[0, 2], [0, 3], [1, 2], [1, 3]]
TOTALS = [SEG[a] + SEG[b] for a, b in DIAMOND]
OFF = [("dmmd", _PAPER | {"algorithm": "dmmd"}), ("baseline", _PAPER | {"algorithm": "baseline"})]
ON = [("dmmd 4 areas", {"algorithm": "dmmd", "termination": "none", "rates": TOTALS}),
      ("dmmd diamond", {"algorithm": "dmmd", "termination": "none", "rates": SEG, "paths": DIAMOND}),
      ("baseline 4 areas", {"algorithm": "baseline", "termination": "none", "rates": TOTALS}),
      ("baseline diamond", {"algorithm": "baseline", "termination": "none", "rates": SEG, "paths": DIAMOND})]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", default="main")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--reps", type=int, default=8)
    ap.add_argument("--ticks", type=int, default=10_000_000)
    ap.add_argument("--off-only", action="store_true", help="only the switched-off cases")
    a = ap.parse_args(argv)
    sizes = {"reps": a.reps, "ticks": a.ticks, "repeats": 3}
    work = Path(tempfile.mkdtemp(prefix="gs-paths-speed-"))
    try:
        extract_revision(REPO, a.base, work / "base")
        trees = {"base": (work / "base", OFF), "head": (REPO, OFF if a.off_only else OFF + ON)}
        runs = {name: [] for name in trees}
        for rnd in range(a.rounds):
            for name, (tree, cases) in trees.items():
                print(f"round {rnd + 1}/{a.rounds}: {name}", flush=True)
                runs[name].append(_run_tree(tree, work / f"cache-{name}", cases, sizes, 3600))
        med = {name: {c: statistics.median(r["cases"][c]["ns_per_change"] for r in rr)
                      for c in rr[0]["cases"]} for name, rr in runs.items()}
        out = {"base": a.base, "sizes": sizes, "rounds": a.rounds, "ns_per_change": med,
               "off_ratio_vs_base": {c: med["head"][c] / med["base"][c] for c, _ in OFF},
               "round_ratios_vs_base": {c: [h["cases"][c]["ns_per_change"] / b["cases"][c]["ns_per_change"]
                                            for b, h in zip(runs["base"], runs["head"])] for c, _ in OFF},
               "diamond_vs_4_areas": {} if a.off_only else {
                   alg: med["head"][f"{alg} diamond"] / med["head"][f"{alg} 4 areas"] for alg in ("dmmd", "baseline")}}
        print(json.dumps(out, indent=1))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
