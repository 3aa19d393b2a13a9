"""docs/tutorial.ipynb runs top to bottom (issue 25), with its reduced sizes (QUICK = True),
in a Python kernel of this environment, as Jupyter would run it (nbclient)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "docs" / "tutorial.ipynb"


def test_the_committed_notebook_is_small_and_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert NOTEBOOK.stat().st_size < 40_000
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None


def test_tutorial_runs_top_to_bottom(tmp_path):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    first = next(c for c in nb.cells if c.cell_type == "code")
    assert "QUICK = False" in first.source  # the one variable the sizes follow
    first.source = first.source.replace("QUICK = False", "QUICK = True", 1)
    env_path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = env_path  # the kernel imports this checkout's package
    try:
        start = time.perf_counter()
        client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                         resources={"metadata": {"path": str(tmp_path)}})
        client.execute()
        took = time.perf_counter() - start
    finally:
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert errors == []
    out = tmp_path / "tutorial-output"
    for name in ("one/runs", "sweep/runs", "sweep/manifest.json", "fig3a.png", "sensitivity/sensitivity",
                 "calibration/summary.json",
                 "run.gif"):
        assert (out / name).exists(), name
    # the figure and the movie are shown in the notebook
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "display_data" and ("image/png" in o.data or "image/gif" in o.data)]
    assert len(images) >= 2
    print(f"tutorial ran in {took:.0f} s")
