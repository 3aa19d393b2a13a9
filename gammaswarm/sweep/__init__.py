"""Parameter sweeps: a TOML sweep file -> design points -> tasks -> a Parquet dataset.

``spec`` parses and validates sweep files, ``design`` expands grids, point lists and
sampled designs, ``execute`` runs tasks here, on local processes or on Dask, ``dataset``
owns the output directory (schema, manifest, resume), ``cli`` the ``sweep`` command.
See ``docs/sweeps.md``.
"""

from .spec import DesignPoint, SweepSpec, load_spec, parse_spec
from .execute import run_sweep

__all__ = ["SweepSpec", "DesignPoint", "load_spec", "parse_spec", "run_sweep"]
