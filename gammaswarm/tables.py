"""Reading one table of a dataset directory (``runs/``, ``timeseries/``, ...) into
pandas, and the error for a directory that is not a readable dataset. The lowest layer of
``gammaswarm.analysis`` (which re-exports both), kept apart so that modules below the
analysis (the sensitivity study, the sweep) read tables without importing it.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Sequence

from .errors import ConfigError

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["TABLES", "DatasetError", "load_table", "parquet_files", "arrow_dataset"]

#: every table a dataset can hold (``gammaswarm.result`` and ``analysis`` use this one)
TABLES = ("runs", "timeseries", "samples", "robots", "events", "trace")


class DatasetError(ConfigError):
    """A directory that is not (or not a readable) gammaswarm dataset. A ConfigError, so
    the command line reports it as one line with exit code 2."""


def parquet_files(folder: Path) -> list[Path]:
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.glob("*.parquet") if not p.name.startswith((".", "_")))


def arrow_dataset(folder: Path):
    import pyarrow.dataset as pads
    # page checksums (written by gammaswarm): a damaged file fails instead of giving wrong numbers
    fmt = pads.ParquetFileFormat(default_fragment_scan_options=pads.ParquetFragmentScanOptions(
        page_checksum_verification=True))
    return pads.dataset([str(p) for p in parquet_files(folder)], format=fmt)


def load_table(path: str | Path, table: str, columns: Sequence[str] | None = None,
               run_ids: Iterable[str] | None = None, filters=None) -> "pd.DataFrame":
    """Read one table (``runs``, ``timeseries``, ``samples`` or ``robots``) of the dataset
    at ``path`` into a DataFrame.

    ``columns``: the columns to read (default all; names not in the table are skipped,
    so ``n_2`` may be asked of a two-area dataset). ``run_ids``: read only these runs
    (pushed down to Parquet, so a few runs of a large ``samples`` table are cheap).
    ``filters``: any further ``pyarrow.dataset`` expression, e.g.
    ``pyarrow.dataset.field("algorithm") == "dmmd"`` (timeseries, samples and robots rows
    carry the parameters a sweep varies). Temporary files of a running sweep are skipped.
    """
    import pyarrow.dataset as pads

    if table not in TABLES:
        raise DatasetError(f"table must be one of {', '.join(TABLES)}, got {table!r}")
    folder = Path(path) / table
    if not parquet_files(folder):
        raise DatasetError(f"{path} has no {table} table ({folder}/*.parquet)")
    try:
        dset = arrow_dataset(folder)
        names = dset.schema.names
        cols = None if columns is None else [c for c in dict.fromkeys(columns) if c in names]
        expr = filters
        if run_ids is not None:
            ids = pads.field("run_id").isin(list(run_ids))
            expr = ids if expr is None else expr & ids
        tbl = dset.to_table(columns=cols, filter=expr)
    except (OSError, ValueError) as e:  # pyarrow's ArrowInvalid is a ValueError
        raise DatasetError(f"cannot read {folder}: {str(e).splitlines()[0]}") from None
    return tbl.to_pandas()
