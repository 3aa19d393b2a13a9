"""``gammaswarm report``: the paper's figures and a Markdown summary of any dataset
written by ``gammaswarm run --out`` or ``gammaswarm sweep`` (``docs/analysis.md``).

    from gammaswarm.report import make_report
    make_report("results/paper", "results/paper/report")

``figures`` builds each figure from DataFrames (usable in notebooks), ``markdown``
writes ``report.md``, ``build`` puts them together, ``cli`` adds the command.
"""

from .build import Report, make_report

__all__ = ["make_report", "Report"]
