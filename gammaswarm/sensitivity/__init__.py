"""Global sensitivity analysis: which parameters drive accuracy, time and risk.

``spec`` parses and validates sensitivity files (TOML) and draws their design with SALib
(Saltelli's for Sobol' indices, Morris trajectories); the design runs as a sweep
(``gammaswarm.sweep``); ``indices`` computes Sobol' or Morris indices with bootstrap
intervals and the noise between repetitions; ``analyze`` turns a study's dataset into
tables, ``figures`` into plots; ``cli`` is ``gammaswarm sensitivity``. See
``docs/sensitivity.md``.
"""

from ..lazy import lazy_names

# Imported on first use, so that the command line's help loads neither NumPy nor SALib.
# ``gammaswarm.sensitivity.analyze`` is the module; the study's analysis is
# ``gammaswarm.analysis.sensitivity(path)`` (or ``gammaswarm.sensitivity.analyze.analyze``).
_DEFINED_IN = {"SensitivitySpec": "spec", "load_sensitivity": "spec", "parse_sensitivity": "spec",
               "SensitivityResult": "analyze", "analyze_runs": "analyze", "run_sensitivity": "run"}

__all__ = list(_DEFINED_IN)


__getattr__, __dir__ = lazy_names(__name__, globals(), _DEFINED_IN)  # PEP 562
