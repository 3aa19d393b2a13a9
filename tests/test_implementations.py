"""Every implementation of the model meets every parameter: it implements it or refuses a
value other than the default, never ignores it. Each declares ``IMPLEMENTS`` and
``REFUSES``; a new parameter of gammaswarm/params.py fails here until each says which
(docs/contributing.md)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

from gammaswarm import reference
from gammaswarm.engine import layout, parameters
from gammaswarm.params import LAYERS, PARAMETERS, ConfigError, make_params

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
from benchmarks import baselines  # noqa: E402

IMPLEMENTATIONS = {
    "engine": (parameters, [REPO / "gammaswarm" / "engine" / "parameters.py"]),
    "reference": (reference, [REPO / "gammaswarm" / "reference.py"]),
    "baselines": (baselines, [REPO / "benchmarks" / "baselines.py"]),
}


def _attributes_read(paths) -> set[str]:
    names = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute):
                names.add(node.attr)
    return names


@pytest.mark.parametrize("impl", sorted(IMPLEMENTATIONS))
def test_every_parameter_is_implemented_or_refused(impl):
    module, _ = IMPLEMENTATIONS[impl]
    done, refused = set(module.IMPLEMENTS), set(module.REFUSES)
    assert not done & refused, f"{impl}: both implements and refuses {sorted(done & refused)}"
    assert (done | refused) <= set(PARAMETERS), sorted((done | refused) - set(PARAMETERS))
    missing = set(PARAMETERS) - set(LAYERS) - done - refused
    assert not missing, (f"{impl} neither implements nor refuses {sorted(missing)}: add each to its "
                         f"IMPLEMENTS or REFUSES (docs/contributing.md)")


@pytest.mark.parametrize("impl", ["reference", "baselines"])
def test_what_is_implemented_is_read(impl):
    """A declared parameter is read somewhere (``p.<name>``) in the implementation."""
    module, paths = IMPLEMENTATIONS[impl]
    unread = set(module.IMPLEMENTS) - _attributes_read(paths)
    assert not unread, f"{impl} declares {sorted(unread)} implemented but never reads them"


def test_every_kernel_parameter_is_read_by_the_engine():
    """A KernelParams field the engine never reads (``kp.<name>``) would implement nothing."""
    sources = sorted((REPO / "gammaswarm" / "engine").glob("*.py"))
    read = set()
    for path in sources:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "kp":
                read.add(node.attr)
    unread = set(layout.KernelParams._fields) - read
    assert not unread, f"KernelParams fields no engine code reads: {sorted(unread)}"


def _other_value(name):
    """A valid value of parameter ``name`` other than its default."""
    f = PARAMETERS[name]
    default = f.default
    if f.metadata["choices"]:
        return next(c for c in f.metadata["choices"] if c != default)
    if f.metadata["shape"] == "schedule":
        return [[100, 1e-4, 2e-4]]
    if f.metadata["shape"] == "rows":
        return [[1e-4, 2e-5], [1e-4, 1e-4]]
    if f.metadata["shape"] == "list":
        return [2.0]
    if f.metadata["shape"] == "paths":
        return [[0], [1]]
    if isinstance(default, bool):
        return not default
    for v in (default * 0.5, default + 1, 0.5, 0.25, 1, 2, 3):
        v = type(default)(v)
        if v == default:
            continue
        try:
            make_params({name: v})
            return v
        except ConfigError:
            continue
    raise AssertionError(f"no other value for {name}")


@pytest.mark.parametrize("name", sorted(baselines.REFUSES))
def test_the_baselines_refuse_what_they_do_not_implement(name):
    over = {name: _other_value(name)}
    if name == "share_rule":
        over["algorithm"] = "dmmd_sharing"
    p = make_params(over)
    for run in (baselines.run_numpy, baselines.run_python):
        with pytest.raises(ValueError, match=name):
            run(p, reps=1, ticks=10)
