"""The Numba compatibility layer (engine/numba_compat.py) and its plain fallback.

The plain engine (GAMMASWARM_PLAIN_JIT=1, Numba's internals missing, or a specialised
compile that fails) must give the specialised engine's tables bit for bit: for every
registered algorithm and every agreement scenario (each extension has one), the golden
fingerprints, and a sample of agreement tests are run under it in a subprocess. Its
loop compiles once per checkout (Numba's cache), ~1-3 min on 2 cores; later runs load it.

And the engine's import is light: no pandas, and Numba's cache is not touched before a
loop is needed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent

# runs tables (and timeseries) of every algorithm at its defaults and of every scenario
TABLES_SCRIPT = r"""
import hashlib, json, sys
import pandas as pd
import gammaswarm as gs
from gammaswarm.algorithms import ALGORITHMS
sys.path.insert(0, sys.argv[1])
from scenarios import SCENARIOS

def h(df):
    return hashlib.sha256(pd.util.hash_pandas_object(df, index=False).to_numpy().tobytes()
                          + json.dumps([str(t) for t in df.dtypes]).encode()).hexdigest()

configs = {f"algorithm:{a}": dict(algorithm=a, max_ticks=400_000, record_every=50_000) for a in ALGORITHMS}
configs.update({f"scenario:{n}": sc for n, sc in SCENARIOS.items()})
out = {}
for name, over in configs.items():
    res = gs.simulate(over, reps=3, seed=11)
    out[name] = [h(res.runs), h(res.timeseries)]
print(json.dumps(out))
"""


def _python(code: str, *args: str, plain: bool, extra_env: dict | None = None, timeout: float = 900):
    env = {k: v for k, v in os.environ.items() if k != "GAMMASWARM_PLAIN_JIT"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
    if plain:
        env["GAMMASWARM_PLAIN_JIT"] = "1"
    env.update(extra_env or {})
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=timeout)


# the golden fingerprints and a sample of agreement scenarios (one per controller, the
# rules and the extensions' runtime switches), under the plain engine
PLAIN_TESTS = ["tests/test_risk.py::test_defaults_reproduce_golden_tables",
               "tests/test_agreement.py::test_engine_matches_reference[dmmd_easy]",
               "tests/test_agreement.py::test_engine_matches_reference[baseline_difficult]",
               "tests/test_agreement.py::test_engine_matches_reference[sharing_easy]",
               "tests/test_agreement.py::test_engine_matches_reference[false_alarms]",
               "tests/test_agreement.py::test_engine_matches_reference[breakdowns]"]


@pytest.mark.slow
def test_the_plain_engine_gives_the_same_tables_and_holds_the_goldens_and_agreement():
    """One test, so that the plain loop is compiled once (the first subprocess) and the
    second loads it from Numba's cache: as two tests on two workers both compiled it at
    once (~2x 2-4 min of a 2-core CI machine)."""
    plain = _python(TABLES_SCRIPT, str(HERE), plain=True)
    assert plain.returncode == 0, plain.stderr[-3000:]
    warnings = [line for line in plain.stderr.splitlines() if line.startswith("gammaswarm:")]
    assert len(warnings) == 1 and "GAMMASWARM_PLAIN_JIT=1" in warnings[0], plain.stderr[-2000:]
    special = _python(TABLES_SCRIPT, str(HERE), plain=False)
    assert special.returncode == 0, special.stderr[-3000:]
    assert "gammaswarm:" not in special.stderr
    got, want = json.loads(plain.stdout), json.loads(special.stdout)
    assert set(got) == set(want) and len(got) >= 60
    differ = sorted(name for name in want if got[name] != want[name])
    assert not differ, differ

    run = _python("import sys, pytest; sys.exit(pytest.main(sys.argv[1:]))",
                  "-q", "-n", "0", "-p", "no:cacheprovider", *PLAIN_TESTS, plain=True)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert " passed" in run.stdout and "failed" not in run.stdout


FAILING_COMPILE = r"""
import gammaswarm as gs
from gammaswarm.engine import numba_compat as nc

def broken(*args):
    raise RuntimeError("a Numba that moved")

nc.address_of = broken  # the last step of compiling (or loading) a specialised loop
a = gs.simulate(algorithm="dmmd", reps=2, seed=5, max_ticks=200_000)
b = gs.simulate(algorithm="baseline", reps=2, seed=5, max_ticks=200_000)
assert not nc.specialising()
print(a.runs.end_tick.tolist(), b.runs.end_tick.tolist())
"""


@pytest.mark.slow
def test_a_failing_specialised_compile_falls_back_to_the_plain_loop_with_one_warning():
    run = _python(FAILING_COMPILE, plain=False)
    assert run.returncode == 0, run.stderr[-3000:]
    lines = [line for line in run.stderr.splitlines() if line.startswith("gammaswarm:")]
    assert len(lines) == 1 and "compiling a specialised run loop failed" in lines[0], run.stderr[-2000:]
    assert "a Numba that moved" in lines[0]
    want = _python(FAILING_COMPILE.replace("nc.address_of = broken", "")
                   .replace("assert not nc.specialising()", "assert nc.specialising()"), plain=False)
    assert want.returncode == 0, want.stderr[-3000:]
    assert "gammaswarm:" not in want.stderr
    assert run.stdout == want.stdout


def test_importing_the_engine_loads_no_pandas_and_leaves_numbas_cache_alone(tmp_path):
    # NUMBA_CACHE_DIR: the first cache directory Numba (and numba_compat.cache_dirs) uses
    code = ("import sys; import gammaswarm.engine; "
            "print(sorted(m for m in ('pandas', 'pyarrow', 'dask') if m in sys.modules))")
    run = _python(code, plain=False, extra_env={"NUMBA_CACHE_DIR": str(tmp_path)})
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.strip() == "[]", run.stdout
    # (Numba itself makes the cache's directory when a function is decorated)
    assert not [f for f in tmp_path.rglob("*") if f.is_file()], "importing the engine wrote to Numba's cache"
    # the cache's bookkeeping runs once a loop is looked for
    run = _python("from gammaswarm.engine import kernel_cached; kernel_cached()", plain=False,
                  extra_env={"NUMBA_CACHE_DIR": str(tmp_path)})
    assert run.returncode == 0, run.stderr[-2000:]
    assert any(tmp_path.rglob("gammaswarm-engine.hash"))


def test_the_compat_module_states_its_tested_versions_and_pyproject_bounds_numba_to_them():
    import tomllib

    from gammaswarm.engine import numba_compat as nc

    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    numba = next(d for d in deps if d.startswith("numba"))
    low, high = nc.TESTED[0], nc.TESTED[-1]
    major, minor = (int(x) for x in high.split("."))
    assert numba.replace(" ", "") == f"numba>={low},<{major}.{minor + 1}", numba
    lowest = (ROOT / ".ci" / "lowest.txt").read_text()
    assert f"numba=={low}.0" in lowest


def test_lowest_constraints_pin_every_dependency_at_its_declared_bound():
    import re
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    deps = project["dependencies"] + extras["test"] + extras["calibrate"]  # what CI installs
    pins = {}
    for line in (ROOT / ".ci" / "lowest.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, version = line.split("==")
            pins[name.lower()] = version
    for dep in deps:
        m = re.match(r"([A-Za-z0-9_.-]+)(\[[^\]]*\])?>=([0-9.]+)", dep.replace(" ", ""))
        assert m, f"{dep}: no lower bound"
        name, bound = m.group(1).lower(), m.group(3)
        assert name in pins, f"{name} is not pinned in .ci/lowest.txt"
        padded = bound + ".0" * (2 - bound.count("."))
        assert pins[name] in (bound, padded), (name, pins[name], bound)


def test_the_compat_module_is_the_only_user_of_numbas_internals():
    offenders = []
    for path in (ROOT / "gammaswarm").rglob("*.py"):
        if path.name == "numba_compat.py":
            continue
        text = path.read_text()
        for needle in ("numba.core", "numba._", "from numba import _"):
            if needle in text.replace("``numba.core``", ""):
                offenders.append(f"{path.relative_to(ROOT)}: {needle}")
    assert not offenders, offenders
