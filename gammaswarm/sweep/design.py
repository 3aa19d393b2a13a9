"""Experimental designs: each part expands to a list of parameter overrides.

A design is the cartesian product of its parts, in this order: ``grid``, ``points``,
``sample``. A missing part is one empty override, so a sweep with only a grid is the
grid, a sweep with nothing is the base configuration alone. The position of a design
point in the expanded list is its index ``point`` (it names files and seeds runs), so the
expansion must be deterministic: grid keys in file order (the last key varies fastest),
points in file order, sampled points in the order the sampler draws them.

Nothing here validates parameter values; ``spec.py`` does that on the full points.
"""

from __future__ import annotations

import inspect
import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..params import ConfigError

SAMPLE_METHODS = ("random", "lhs", "sobol")

Override = dict[str, Any]


def grid_points(grid: dict[str, list]) -> list[Override]:
    """Cartesian product of ``{name: [values]}``; the last name varies fastest."""
    names = list(grid)
    return [dict(zip(names, combo)) for combo in itertools.product(*(grid[n] for n in names))]


@dataclass(frozen=True)
class SampleDesign:
    """``n`` points drawn over ``ranges`` (``name -> (lo, hi)``, both inclusive).

    ``integer`` names take whole values: the unit interval is cut into ``hi - lo + 1``
    equal parts, one per integer, so every integer is equally likely (and an LHS over
    integers stays stratified). ``log`` names are drawn uniformly in log space.
    """

    method: str
    n: int
    seed: int
    ranges: dict[str, tuple[float, float]]
    integer: frozenset = field(default_factory=frozenset)
    log: frozenset = field(default_factory=frozenset)

    def unit_points(self) -> np.ndarray:
        """[n, d] points in the unit cube from the chosen sampler."""
        d = len(self.ranges)
        rng = np.random.default_rng(self.seed)
        if self.method == "random":
            return rng.random((self.n, d))
        from scipy.stats import qmc

        cls = qmc.LatinHypercube if self.method == "lhs" else qmc.Sobol
        # scipy >= 1.15 names the generator argument ``rng``, older versions ``seed``.
        key = "rng" if "rng" in inspect.signature(cls.__init__).parameters else "seed"
        return cls(d, **{key: rng}).random(self.n)

    def points(self) -> list[Override]:
        return [self.point(row) for row in self.unit_points()]

    def point(self, row) -> Override:
        """The parameter values of one row of :meth:`unit_points`."""
        return {name: self._scale(name, float(row[j]), lo, hi)
                for j, (name, (lo, hi)) in enumerate(self.ranges.items())}

    def _scale(self, name: str, u: float, lo: float, hi: float) -> Any:
        return scale_unit(u, lo, hi, integer=name in self.integer, log=name in self.log)


def scale_unit(u: float, lo: float, hi: float, *, integer: bool = False, log: bool = False) -> Any:
    """Map ``u`` in [0, 1] to the range [lo, hi] (docs/sweeps.md, "Sampled designs"):
    linearly or in log space; integers take ``hi - lo + 1`` equal shares of the unit
    interval (in log space: of [log lo, log (hi+1))). ``u = 1`` (Morris levels) gives hi."""
    if integer:
        if log:
            v = math.floor(math.exp(math.log(lo) + u * (math.log(hi + 1) - math.log(lo))))
        else:
            v = math.floor(lo + u * (hi - lo + 1))
        return int(min(max(v, lo), hi))
    if log:
        return min(max(math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo))), lo), hi)
    return lo + u * (hi - lo)


def cross(*parts: list[Override]) -> list[tuple[Override, ...]]:
    """Cartesian product of design parts, first part outermost (varies slowest)."""
    return list(itertools.product(*parts))


def check_disjoint(parts: dict[str, list[Override]]) -> None:
    """A parameter may be varied by one part only: which value would win is otherwise
    a matter of rule, and a silently ignored column of the design is worse than an error."""
    owner: dict[str, str] = {}
    for part, overrides in parts.items():
        names = set().union(*overrides) if overrides else set()
        for name in sorted(names):
            if name in owner and owner[name] != part:
                raise ConfigError(f"{name} is varied by both {owner[name]} and {part}; "
                                  f"vary each parameter in one part of the design only")
            owner.setdefault(name, part)


def is_power_of_two(n: int) -> bool:
    return n > 0 and n & (n - 1) == 0
