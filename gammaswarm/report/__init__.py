"""``gammaswarm report``: the paper's figures and a Markdown summary of any dataset
written by ``gammaswarm run --out`` or ``gammaswarm sweep`` (``docs/analysis.md``).

    from gammaswarm.report import make_report
    make_report("results/paper", "results/paper/report")

``figures`` builds each figure from DataFrames (usable in notebooks), ``markdown``
writes ``report.md``, ``build`` puts them together, ``cli`` adds the command.
"""

from ..lazy import lazy_names

# Imported on first use, so that the command line's help loads no matplotlib.
_DEFINED_IN = {"make_report": "build", "Report": "build"}

__all__ = list(_DEFINED_IN)


__getattr__, __dir__ = lazy_names(__name__, globals(), _DEFINED_IN)  # PEP 562
