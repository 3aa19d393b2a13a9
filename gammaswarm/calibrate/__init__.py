"""Calibration: fit parameters to observed statistics of the runs table.

``spec`` parses and validates calibration files, ``evaluate`` runs parameter sets on the
sweep machinery's backends with a cache on disk, ``abc`` is the ABC-SMC sampler,
``optimize`` drives Optuna, ``run`` ties them together and writes the outputs,
``report`` draws the figures, ``cli`` is the ``calibrate`` command.
See ``docs/calibration.md``. Importing this package imports nothing heavy.
"""

from .spec import CalibrationSpec, load_calibration_spec, parse_calibration_spec

__all__ = ["CalibrationSpec", "load_calibration_spec", "parse_calibration_spec"]
