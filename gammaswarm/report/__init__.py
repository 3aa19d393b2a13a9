"""``gammaswarm report``: the paper's figures and a Markdown summary of any dataset
written by ``gammaswarm run --out`` or ``gammaswarm sweep`` (``docs/analysis.md``).

    from gammaswarm.report import make_report
    make_report("results/paper", "results/paper/report")

``figures`` builds each figure from DataFrames (usable in notebooks), ``markdown``
writes ``report.md``, ``build`` puts them together, ``cli`` adds the command.
"""

# Imported on first use, so that the command line's help loads no matplotlib.
_DEFINED_IN = {"make_report": "build", "Report": "build"}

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
