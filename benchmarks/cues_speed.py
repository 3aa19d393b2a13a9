"""Multi-cue areas (issue 23): cost per state change, switched off and on, in one run.

    PYTHONPATH=. python benchmarks/cues_speed.py [--base REV] [--rounds 3] [--reps 16]

Alternating one-thread processes (benchmarks.revisions._run_tree) of the engine at ``REV``
(before the cues, default main's merge of engine/composite.py, 10a57aa) and of this tree:
dmmd, dmmd_sharing and baseline with every switch off on both; on this tree also two
cues of weights 1 and 2 whose weighted hazards are the easy environment's (the agree
split of sweeps/cues_study.py), for dmmd and dmmd_sharing. Prints the per-round and
median ns per state change, head/base (switched off: at most 1.05) and two cues /
one cue on this tree (at most 2).
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

from benchmarks.revisions import _run_tree, extract_revision

PAPER = {"env": "easy", "termination": "none"}
CUES = {"cue_rates": [[2.5e-5, 1.25e-5], [5e-5, 2.5e-5]], "cue_weights": [1, 2], "termination": "none"}
OFF = [(alg, PAPER | {"algorithm": alg}) for alg in ("dmmd", "dmmd_sharing", "baseline")]
ON = [(f"{alg} two cues", CUES | {"algorithm": alg}) for alg in ("dmmd", "dmmd_sharing")]


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="10a57aa")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--reps", type=int, default=16)
    ap.add_argument("--ticks", type=int, default=10_000_000)
    a = ap.parse_args(argv)
    repo = Path(__file__).resolve().parent.parent
    work = Path(tempfile.mkdtemp(prefix="gs-cues-speed-"))
    sizes = {"reps": a.reps, "ticks": a.ticks, "repeats": 3}
    try:
        extract_revision(repo, a.base, work / "base")
        trees = {"base": (work / "base", OFF), "head": (repo, OFF + ON)}
        runs = {name: [] for name in trees}
        for rnd in range(a.rounds):
            for name, (tree, cases) in trees.items():
                r = _run_tree(tree, work / f"cache-{name}", cases, sizes, 3600)
                runs[name].append(r)
                print(f"round {rnd + 1} {name}: " + ", ".join(
                    f"{c} {v['ns_per_change']:.1f}" for c, v in r["cases"].items()), flush=True)
        med = {name: {c: statistics.median(r["cases"][c]["ns_per_change"] for r in rr)
                      for c in rr[0]["cases"]} for name, rr in runs.items()}
        out = {"ns_per_change": med,
               "head_over_base": {c: med["head"][c] / med["base"][c] for c, _ in OFF},
               "round_ratios": {c: [h["cases"][c]["ns_per_change"] / b["cases"][c]["ns_per_change"]
                                    for b, h in zip(runs["base"], runs["head"])] for c, _ in OFF},
               "cues_over_one_cue": {f"{alg} two cues": med["head"][f"{alg} two cues"] / med["head"][alg]
                                     for alg in ("dmmd", "dmmd_sharing")},
               "state_changes": {c: v["state_changes"] for c, v in runs["head"][0]["cases"].items()}}
        print(json.dumps(out, indent=1))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
