"""gammaswarm: batch simulation of a robot swarm deciding which area is safer from the
timing of random hazard events (Aguirre et al., Bayesian decentralized decision-making
for multi-robot systems)."""

from .errors import ConfigError, OutputError
from .params import Params, make_params, PARAMETERS, PRESETS, ENVIRONMENTS

__version__ = "0.1.0"

__all__ = ["simulate", "Params", "make_params", "Result", "ConfigError", "OutputError",
           "PARAMETERS", "PRESETS", "ENVIRONMENTS", "__version__"]

# ``simulate`` and ``Result`` load NumPy, pandas and pyarrow: imported on first use, so
# that ``import gammaswarm`` (and ``gammaswarm --help``) stays light.
_DEFINED_IN = {"simulate": "api", "Result": "result"}


def __getattr__(name):  # PEP 562
    module = _DEFINED_IN.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib import import_module

    value = getattr(import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
