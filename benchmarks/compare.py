"""Before/after: the engine of a git commit against the working tree, in one run.

    python -m benchmarks.compare                  # against the commit in BASE (default below)
    python -m benchmarks.compare 7e520fd --rounds 5 --reps 64 --ticks 10000000

For each paper algorithm (every new switch off) it times the same batch (``reps``
repetitions of ``ticks`` ticks, easy environment, ``termination = "none"``) with the
commit's package and with the working tree's, alternating between them for ``rounds``
rounds in fresh processes (each tree with its own warm Numba cache), and reports the
engine time per robot state change (the median over rounds) and the ratio after / before.
Alternating makes both sides see the same machine load, which on a shared machine
matters more than anything else. Both sides process the same state changes (the tables
are identical with the switches off), so the ratio is also the ratio of times.

Used for issue 9's speed target (benchmarks/RESULTS.md, "Before and after").
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BASE = "7e520fd"   # the engine before issue 9
ALGORITHMS = ("baseline", "dmmd", "dmmd_sharing", "dmmd_high_prior")

_CHILD = r"""
import json, sys, time
from gammaswarm import simulate
alg, reps, ticks, repeats = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
kw = dict(algorithm=alg, env="easy", termination="none", seed=1)
simulate(reps=reps, max_ticks=min(ticks, 10_000), **kw)          # warm: compile / load cache
times = []
for _ in range(repeats):
    res = simulate(reps=reps, max_ticks=ticks, **kw)
    times.append(res.meta["wall_s"])
print(json.dumps({"engine_s": min(times), "state_changes": res.meta["state_changes"]}))
"""


def _export(commit: str, dest: Path) -> Path:
    """The package of ``commit`` (git archive), ready for PYTHONPATH."""
    tar = subprocess.run(["git", "archive", commit, "gammaswarm"], cwd=REPO, check=True,
                         capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=tar, check=True)
    return dest


def _child(src: Path, cache: Path, alg: str, reps: int, ticks: int, repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(cache))
    out = subprocess.run([sys.executable, "-c", _CHILD, alg, str(reps), str(ticks), str(repeats)],
                         env=env, check=True, capture_output=True, text=True, timeout=3600)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.compare", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("commit", nargs="?", default=BASE, help=f"the 'before' commit (default {BASE})")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--reps", type=int, default=64)
    ap.add_argument("--ticks", type=int, default=10_000_000)
    ap.add_argument("--repeats", type=int, default=3, help="timed calls per process (the minimum counts)")
    ap.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = ap.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="gs-compare-") as tmp:
        tmp = Path(tmp)
        (tmp / "before").mkdir()
        sides = {"before": _export(args.commit, tmp / "before"), "after": REPO}
        caches = {name: tmp / f"cache-{name}" for name in sides}
        results: dict = {alg: {"before": [], "after": []} for alg in ALGORITHMS}
        for rnd in range(args.rounds):
            for alg in ALGORITHMS:
                order = ("before", "after") if rnd % 2 == 0 else ("after", "before")
                for name in order:
                    r = _child(sides[name], caches[name], alg, args.reps, args.ticks, args.repeats)
                    results[alg][name].append(r)
            print(f"round {rnd + 1}/{args.rounds} done", file=sys.stderr, flush=True)
    rows = []
    for alg in ALGORITHMS:
        ns = {}
        for name in ("before", "after"):
            rs = results[alg][name]
            ns[name] = statistics.median(1e9 * r["engine_s"] / r["state_changes"] for r in rs)
        changes = {results[alg][n][0]["state_changes"] for n in ("before", "after")}
        rows.append({"algorithm": alg, "ns_before": ns["before"], "ns_after": ns["after"],
                     "ratio": ns["after"] / ns["before"], "same_state_changes": len(changes) == 1,
                     "state_changes": results[alg]["after"][0]["state_changes"]})
    print(f"engine time per state change, {args.reps} reps x {args.ticks:.0e} ticks, median of "
          f"{args.rounds} alternating rounds; before = {args.commit}, after = working tree")
    print("| algorithm | state changes | before (ns) | after (ns) | after / before |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| `{r['algorithm']}` | {r['state_changes']:,}{'' if r['same_state_changes'] else ' (differ!)'} "
              f"| {r['ns_before']:.1f} | {r['ns_after']:.1f} | {r['ratio']:.3f} |")
    if args.json:
        args.json.write_text(json.dumps({"commit": args.commit, "rows": rows, "raw": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
