"""Global sensitivity analysis: which parameters drive accuracy, time and risk.

``spec`` parses and validates sensitivity files (TOML) and draws their design with SALib
(Saltelli's for Sobol' indices, Morris trajectories); the design runs as a sweep
(``gammaswarm.sweep``); ``indices`` computes Sobol' or Morris indices with bootstrap
intervals and the noise between repetitions; ``analyze`` turns a study's dataset into
tables, ``figures`` into plots; ``cli`` is ``gammaswarm sensitivity``. See
``docs/sensitivity.md``.
"""

from .spec import SensitivitySpec, load_sensitivity, parse_sensitivity
from .analyze import SensitivityResult, analyze, analyze_runs
from .run import run_sensitivity

__all__ = ["SensitivitySpec", "SensitivityResult", "load_sensitivity", "parse_sensitivity",
           "analyze", "analyze_runs", "run_sensitivity"]
