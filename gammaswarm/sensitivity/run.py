"""Running a sensitivity study: its sweep through the sweep machinery, then the analysis.

The study's directory is its sweep's dataset (same layout, resume, workers, Dask; see
docs/sweeps.md) plus ``sensitivity.toml`` (the file as given) and ``sensitivity/`` (the
indices, noise and point means as Parquet and CSV, the figures as PNG). Rerunning the
same command after an interruption finishes the sweep and then analyses it; a file that
changes only what is analysed (outputs, bootstrap, conf_level) reuses the runs.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from ..tables import load_table
from ..result import OutputError, atomic_write
from ..sweep.execute import Reporter, run_sweep
from .analyze import RESULTS_DIR, SPEC_FILE, SensitivityResult, analyze_runs, write
from .spec import DERIVED_OUTPUTS, SensitivitySpec

__all__ = ["run_sensitivity"]


def run_sensitivity(spec: SensitivitySpec, out: str | os.PathLike, *, workers: int | None = None,
                    scheduler: str | None = None, client=None, overwrite: bool = False,
                    reporter: Reporter | None = None, dpi: int = 110,
                    block: int | None = None) -> tuple[SensitivityResult, dict[str, Path]]:
    """Run (or finish) the study ``spec`` into ``out`` and analyse it; returns the result
    and the files written under ``out/sensitivity/``."""
    out = Path(out)
    run_sweep(spec.sweep.with_block(block), out, workers=workers, scheduler=scheduler, client=client,
              overwrite=overwrite, reporter=reporter)
    marker = "# gammaswarm sensitivity study, as run"
    body = "".join(line for line in spec.text.splitlines(keepends=True) if not line.startswith(marker))
    text = f"{marker} (from {spec.source})\n" + body
    atomic_write(out / SPEC_FILE, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    cols = ["point", "rep", "reason"] + [o for o in spec.outputs if o not in DERIVED_OUTPUTS]
    runs = load_table(out, "runs", columns=cols)
    result = analyze_runs(spec, runs)
    return result, write_results(result, out, dpi)


def write_results(result: SensitivityResult, out: Path, dpi: int = 110) -> dict[str, Path]:
    """Write ``out/sensitivity/`` whole: into a temporary directory beside it, then swap
    it in, so no file of an earlier analysis survives beside the new ones."""
    final = out / RESULTS_DIR
    try:
        tmp = Path(tempfile.mkdtemp(prefix=".tmp-sensitivity-", dir=out))
    except OSError as e:
        raise OutputError(f"cannot write to {out}: {e.strerror or e}") from None
    try:
        paths = write(result, tmp, dpi=dpi)
        old = None
        if final.exists():
            old = out / f".tmp-old-{tmp.name}"
            final.rename(old)
        tmp.rename(final)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return {name: final / p.name for name, p in paths.items()}
