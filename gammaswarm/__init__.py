"""gammaswarm: batch simulation of a robot swarm deciding which area is safer from the
timing of random hazard events (Aguirre et al., Bayesian decentralized decision-making
for multi-robot systems)."""

from .errors import ConfigError, OutputError
from .lazy import lazy_names
from .params import Params, make_params, PARAMETERS, PRESETS, ENVIRONMENTS

__version__ = "0.1.0"

__all__ = ["simulate", "Params", "make_params", "Result", "ConfigError", "OutputError",
           "PARAMETERS", "PRESETS", "ENVIRONMENTS", "__version__"]

# ``simulate`` and ``Result`` load NumPy, pandas and pyarrow: imported on first use, so
# that ``import gammaswarm`` (and ``gammaswarm --help``) stays light.
_DEFINED_IN = {"simulate": "api", "Result": "result"}


__getattr__, __dir__ = lazy_names(__name__, globals(), _DEFINED_IN)  # PEP 562
