"""The integer codes are declared once (gammaswarm/codes.py): the parameters' choices, the
kernel's codes and the reasons of the runs table come from there, and the engine
compares with named codes, never with bare numbers."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from gammaswarm import codes
from gammaswarm.engine import layout
from gammaswarm.params import PARAMETERS, make_params
from gammaswarm.result import REASON_CODE, REASONS

ENGINE = Path(__file__).parent.parent / "gammaswarm" / "engine"

#: KernelParams fields that hold a code, besides those of parameters with a codes map
CODE_FIELDS = {"controller", "base_timer_rule"}


def test_every_choice_with_a_code_takes_its_names_from_its_map():
    with_codes = {n: f.metadata["codes"] for n, f in PARAMETERS.items() if f.metadata["codes"]}
    assert set(with_codes) == {"hazard", "estimator", "diss_width", "adopt_rule", "share_rule",
                               "target_rule", "base_timer", "base_rule", "termination"}
    for name, cmap in with_codes.items():
        assert PARAMETERS[name].metadata["choices"] == tuple(cmap), name
        assert sorted(cmap.values()) == list(range(len(cmap))), name  # dense, from 0


@pytest.mark.parametrize("name", [n for n, f in PARAMETERS.items() if f.metadata["codes"]])
def test_the_kernel_gets_the_code_of_each_choice(name):
    field = "base_timer_rule" if name == "base_timer" else name
    for choice, code in PARAMETERS[name].metadata["codes"].items():
        over = {name: choice}
        if name in ("share_rule",):
            over["algorithm"] = "dmmd_sharing"
        kp = layout.kernel_params(make_params(over), rec_samples=False)
        assert getattr(kp, field) == code and type(getattr(kp, field)) is int, (name, choice)


def test_reasons_are_the_codes_in_order():
    assert REASON_CODE is codes.REASONS
    assert [REASON_CODE[r] for r in REASONS] == list(range(len(REASONS)))
    assert REASONS == ("consensus", "opinion", "timeout", "extinct")


def _kp_code_fields() -> set[str]:
    fields = set(CODE_FIELDS)
    for n, f in PARAMETERS.items():
        if f.metadata["codes"]:
            fields.add("base_timer_rule" if n == "base_timer" else n)
    return fields


def test_the_engine_compares_codes_by_name():
    """No comparison of a code field of ``kp`` with a number, and no number handed out as
    a reason, an opinion or an area: they are constants of gammaswarm/codes.py."""
    fields = _kp_code_fields()
    bad = []
    for path in sorted(ENGINE.glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Compare):
                sides = [node.left, *node.comparators]
                code_side = any(isinstance(s, ast.Attribute) and s.attr in fields
                                and isinstance(s.value, ast.Name) and s.value.id == "kp" for s in sides)
                number = any(isinstance(s, ast.Constant) and type(s.value) is int
                             or isinstance(s, ast.UnaryOp) and isinstance(s.operand, ast.Constant)
                             for s in sides)
                if code_side and number:
                    bad.append(f"{path.name}:{node.lineno}")
            # ``return -1`` / ``x = -1`` / ``np.full(n, -1)``: a negative code (UNDECIDED,
            # RUNNING, NO_AREA, NO_TICK, ..)
            negative = lambda v: (isinstance(v, ast.UnaryOp) and isinstance(v.op, ast.USub)  # noqa: E731
                                  and isinstance(v.operand, ast.Constant))
            if isinstance(node, (ast.Return, ast.Assign)) and negative(node.value):
                bad.append(f"{path.name}:{node.lineno}")
            if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "full" \
                    and len(node.args) > 1 and negative(node.args[1]):
                bad.append(f"{path.name}:{node.lineno}")
    assert not bad, f"bare code literals in the engine: {', '.join(bad)}"


def test_the_codes_of_a_module_are_constants_numba_freezes():
    # FoldSwitches folds ``codes.NAME`` only if it is a plain int (specialise.py)
    names = [n for n in dir(codes) if n.isupper()]
    for n in names:
        v = getattr(codes, n)
        assert type(v) is int or (type(v) is dict and all(type(c) is int for c in v.values())), n
