"""Registry of decision algorithms.

An algorithm names the controller that drives it (a module in ``gammaswarm/engine/``:
``baseline.py`` or ``dmmd.py``), whether robots average beliefs in the nest, and the
parameter defaults it brings. A new algorithm is a new controller module (or a new
combination of existing ones) plus one line here; tests/test_contract.py runs every
registered algorithm.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Algorithm:
    name: str
    controller: str              # engine controller: "baseline" or "dmmd"
    sharing: bool = False        # dmmd_sharing: nest belief averaging
    defaults: dict = field(default_factory=dict)
    description: str = ""


ALGORITHMS: dict[str, Algorithm] = {a.name: a for a in (
    Algorithm("baseline", "baseline", description="no communication, no belief (paper Sec. IV-B)"),
    Algorithm("dmmd", "dmmd", description="Bayesian beliefs + DMMD majority vote"),
    Algorithm("dmmd_sharing", "dmmd", sharing=True, description="dmmd + belief averaging in the nest"),
    Algorithm("dmmd_high_prior", "dmmd", defaults={"prior_b": 80000.0},
              description="dmmd with prior b = 8e4"),
    # the decision rules the paper proposes as future work (Sec. VII; docs/model.md, "Robots at risk")
    Algorithm("dmmd_sharing_weighted", "dmmd", sharing=True, defaults={"share_rule": "confidence"},
              description="dmmd_sharing, each belief weighted by its sender's evidence"),
    Algorithm("dmmd_info_gain", "dmmd", defaults={"target_rule": "info_gain"},
              description="dmmd; undecided or tied robots visit the most informative area"),
    Algorithm("dmmd_skip", "dmmd", defaults={"skip_margin": 0.25},
              description="dmmd; confidently decided robots skip visits"),
    # the paper's conclusion: an exploration phase (docs/extensions.md, "Exploration and
    # feedback", chose the number of rounds)
    Algorithm("dmmd_explore", "dmmd", defaults={"explore_visits": 2},
              description="dmmd after an exploration phase of round-robin visits"),
)}


def get_algorithm(name: str) -> Algorithm:
    return ALGORITHMS[name]
