"""gammaswarm: batch simulation of a robot swarm deciding which area is safer from the
timing of random hazard events (Aguirre et al., Bayesian decentralized decision-making
for multi-robot systems)."""

from .params import ConfigError, Params, make_params, PARAMETERS, PRESETS, ENVIRONMENTS
from .result import Result, OutputError
from .api import simulate

__version__ = "0.1.0"

__all__ = ["simulate", "Params", "make_params", "Result", "ConfigError", "OutputError",
           "PARAMETERS", "PRESETS", "ENVIRONMENTS", "__version__"]
