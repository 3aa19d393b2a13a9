"""Parameter sweeps: a TOML sweep file -> design points -> tasks -> a Parquet dataset.

``spec`` parses and validates sweep files, ``design`` expands grids, point lists and
sampled designs, ``execute`` runs tasks here (threads or local processes) or on Dask, ``dataset``
owns the output directory (schema, manifest, resume), ``cli`` the ``sweep`` command.
See ``docs/sweeps.md``.
"""

# Names are imported on first use, so that ``gammaswarm sweep --help`` (which imports
# ``gammaswarm.sweep.cli``) loads neither NumPy nor pandas.
_DEFINED_IN = {"SweepSpec": "spec", "DesignPoint": "spec", "load_spec": "spec", "parse_spec": "spec",
               "run_sweep": "execute", "run_tasks": "execute", "task_inputs": "execute"}

__all__ = list(_DEFINED_IN)


def __getattr__(name):  # PEP 562: import the module that defines ``name`` on first use
    module = _DEFINED_IN.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib import import_module

    value = getattr(import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
