"""Parameter sweeps: a TOML sweep file -> design points -> tasks -> a Parquet dataset.

``spec`` parses and validates sweep files, ``design`` expands grids, point lists and
sampled designs, ``execute`` runs tasks here (threads or local processes) or on Dask, ``dataset``
owns the output directory (schema, manifest, resume), ``cli`` the ``sweep`` command.
See ``docs/sweeps.md``.
"""

from ..lazy import lazy_names

# Names are imported on first use, so that ``gammaswarm sweep --help`` (which imports
# ``gammaswarm.sweep.cli``) loads neither NumPy nor pandas.
_DEFINED_IN = {"SweepSpec": "spec", "DesignPoint": "spec", "load_spec": "spec", "parse_spec": "spec",
               "run_sweep": "execute", "run_tasks": "execute", "task_inputs": "execute"}

__all__ = list(_DEFINED_IN)


__getattr__, __dir__ = lazy_names(__name__, globals(), _DEFINED_IN)  # PEP 562
