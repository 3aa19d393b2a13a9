"""Fingerprints of the result tables with every extension switched off.

``tests/data/golden_tables.json`` holds, for a fixed set of configurations (every
agreement scenario on both engines, and paper-sized runs of each paper algorithm on the
engine), a SHA-256 of each table over the columns it had when the file was written.
``tests/test_risk.py::test_defaults_reproduce_golden_tables`` recomputes them: an
extension whose switches are off must leave every one of those columns bit for bit as
it was (new columns are allowed; they are not hashed).

Written at commit 7e520fd (before issue 9), then rewritten once on purpose when the
hazard world got its own streams (issue 8): the engine entries (``fast:``, ``paper:``) were
computed by main at 17e4372, before issue 9 was merged, and the merged engine reproduces
them bit for bit; the twin entries (``reference:``) by the merged twin, which books a
tick's events one at a time (the samples of a tick with several events now come in the
engine's order; sorted, they are identical). A change that is *meant* to change the
tables (a new random-stream scheme, say) rewrites it once, on purpose::

    .venv/bin/python tests/golden.py --write
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pandas as pd

HERE = Path(__file__).parent
GOLDEN = HERE / "data" / "golden_tables.json"
sys.path.insert(0, str(HERE))

PAPER = dict(preset="paper", max_ticks=3_000_000, record_every=100_000)


def configs() -> dict[str, tuple[dict, str, int]]:
    """name -> (make_params overrides, engine, reps)."""
    from scenarios import SCENARIOS

    out = {}
    for name, sc in SCENARIOS.items():
        out[f"fast:{name}"] = (sc, "fast", 4)
        out[f"reference:{name}"] = (sc, "reference", 2)
    for alg in ("baseline", "dmmd", "dmmd_sharing", "dmmd_high_prior"):
        for env in ("easy", "difficult"):
            out[f"paper:{alg}:{env}"] = (PAPER | dict(algorithm=alg, env=env), "fast", 3)
    return out


def _dtype_name(col: pd.Series) -> str:
    """The column's dtype as pandas 3 names it: a column of text is ``str`` there and
    ``object`` before (the rows hash alike), so the lowest versions CI tests (pandas 2.2)
    reproduce the same fingerprints."""
    if col.dtype == object and pd.api.types.infer_dtype(col, skipna=True) in ("string", "empty"):
        return "str"
    return str(col.dtype)


def table_hash(df: pd.DataFrame, columns: list[str]) -> str:
    rows = pd.util.hash_pandas_object(df[columns], index=False).to_numpy()
    h = hashlib.sha256(rows.tobytes())
    h.update(json.dumps([_dtype_name(df[c]) for c in columns]).encode())
    return h.hexdigest()


def fingerprint(overrides: dict, engine: str, reps: int, columns: dict | None = None) -> dict:
    """{table: {"columns": [...], "sha256": ...}}; ``columns`` restricts each table to
    the given columns (those of the golden file)."""
    import gammaswarm as gs

    res = gs.simulate(overrides, reps=reps, seed=7, engine=engine, samples=True, robots=True)
    out = {}
    for name, df in res.tables().items():
        cols = sorted(df.columns) if columns is None else columns[name]
        out[name] = {"columns": cols, "sha256": table_hash(df, cols)}
    return out


def main(argv: list[str]) -> int:
    if argv != ["--write"]:
        print(__doc__)
        return 2
    data = {name: fingerprint(ov, engine, reps) for name, (ov, engine, reps) in configs().items()}
    GOLDEN.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN} ({len(data)} configurations)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
