"""``python -m benchmarks``: run the benchmark suite and write RESULTS.md.

    python -m benchmarks                    # full suite -> benchmarks/RESULTS.md (10-15 min)
    python -m benchmarks --quick            # tiny sizes, checks the suite runs -> a temp dir
    python -m benchmarks --only batch,baselines   # refresh part; others kept from results.json
    python -m benchmarks --render           # re-render RESULTS.md from results.json only
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from .report import write_report
from .suite import MEASUREMENTS, REPO, Config, run_suite
from .throughput import measure_throughput

DEFAULT_OUT = REPO / "benchmarks" / "RESULTS.md"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="tiny sizes: checks that every measurement still runs, not its timings; "
                         "writes to a temporary directory unless --out is given")
    ap.add_argument("--out", type=Path, default=None,
                    help=f"RESULTS.md path; results.json and scaling.png go beside it "
                         f"(default {DEFAULT_OUT.relative_to(REPO)}, or a temp dir with --quick)")
    ap.add_argument("--only", default=None,
                    help=f"comma-separated subset of: {', '.join(MEASUREMENTS)}; other results are "
                         "kept from the existing results.json (same mode)")
    ap.add_argument("--render", action="store_true", help="only re-render RESULTS.md from results.json")
    args = ap.parse_args(argv)

    if args.out is not None:
        out = args.out
    elif args.quick:
        out = Path(tempfile.mkdtemp(prefix="gammaswarm-bench-quick-")) / "RESULTS.md"
    else:
        out = DEFAULT_OUT
    out = out.resolve()
    js = out.parent / "results.json"
    previous = json.loads(js.read_text()) if js.exists() else None

    if args.render:
        if previous is None:
            print(f"error: {js} does not exist", file=sys.stderr)
            return 2
        paths = write_report(previous, out)
        print(f"wrote {', '.join(str(p) for p in paths.values())}")
        return 0

    only = tuple(MEASUREMENTS)
    if args.only:
        only = tuple(x.strip() for x in args.only.split(",") if x.strip())
        bad = [x for x in only if x not in MEASUREMENTS]
        if bad:
            print(f"error: unknown measurement(s) {', '.join(bad)}; choose from {', '.join(MEASUREMENTS)}",
                  file=sys.stderr)
            return 2
    cfg = Config(quick=args.quick, only=only)
    # measurements whose modules build on suite.py are handed in (no import circle)
    results = run_suite(cfg, previous=previous if args.only else None,
                        extra={"throughput": measure_throughput})
    paths = write_report(results, out)
    print(f"wrote {', '.join(str(p) for p in paths.values())}")
    failed = [n for n, m in results["measurements"].items() if m.get("status") == "failed" and n in only]
    if failed:
        print(f"failed measurements: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
