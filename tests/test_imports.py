"""The package's import structure: no two modules import each other (directly or through
others), and the command line loads only what a command needs, so that ``gammaswarm
--help`` starts in a blink (issue 24; docs/architecture.md, "Imports")."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "gammaswarm"

#: what the help and the version must not load (the engine, the tables, the plots, the cluster)
NOT_FOR_HELP = ("gammaswarm.engine", "numpy", "pandas", "pyarrow", "matplotlib", "numba", "dask",
                "distributed", "scipy", "SALib")
#: what ``gammaswarm run`` must not load
NOT_FOR_RUN = ("matplotlib", "dask", "distributed", "SALib")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """Every module of the package that ``name`` imports, anywhere in its body (inside
    functions and ``if TYPE_CHECKING`` too: an import circle is a design fault even when
    it happens not to break at run time), plus the packages above each, which Python
    imports first."""
    is_package = path.name == "__init__.py"
    base = name.split(".") if is_package else name.split(".")[:-1]
    found: set[str] = set()

    def add(target: str) -> None:
        parts = target.split(".")
        for i in range(1, len(parts) + 1):
            prefix = ".".join(parts[:i])
            if prefix in modules and prefix != name:
                found.add(prefix)

    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = base[:len(base) - node.level + 1]
                target = ".".join(anchor + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            add(target)
            for alias in node.names:  # ``from . import figures``: a module
                add(f"{target}.{alias.name}")
    # a module never depends on the packages it lives in: they are above it
    return {m for m in found if not name.startswith(m + ".")}


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_two_modules_import_each_other():
    modules = _modules()
    graph = {name: _imports(name, path, modules) for name, path in modules.items()}
    assert graph["gammaswarm.report.build"] >= {"gammaswarm.report.markdown", "gammaswarm.report.paired"}
    assert _circles(graph) == []


def test_the_circle_finder_sees_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _circles(graph) == [["a", "b", "c"]]


def _loaded_by(*args: str, watch: tuple[str, ...]) -> tuple[list[str], str]:
    """Run ``gammaswarm ARGS`` in a fresh interpreter; the watched modules it loaded."""
    probe = (
        "import json, sys\n"
        f"sys.argv = ['gammaswarm', *{list(args)!r}]\n"
        "from gammaswarm.cli import main\n"
        "try:\n"
        "    main()\n"
        "except SystemExit:\n"
        "    pass\n"
        f"watch = {list(watch)!r}\n"
        "print('LOADED=' + json.dumps([m for m in watch if m in sys.modules]))\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env,
                       cwd=ROOT, timeout=600)
    line = [x for x in r.stdout.splitlines() if x.startswith("LOADED=")]
    assert line, r.stdout + r.stderr
    return json.loads(line[-1][len("LOADED="):]), r.stdout + r.stderr


@pytest.mark.parametrize("args", [["--version"], ["--help"], ["run", "--help"], ["sweep", "--help"],
                                  ["report", "--help"], ["sensitivity", "--help"], ["animate", "--help"]])
def test_help_and_version_load_no_engine_and_no_tables(args):
    loaded, output = _loaded_by(*args, watch=NOT_FOR_HELP)
    assert loaded == [], output
    if args == ["run", "--help"]:  # the whole parameter list, from params.py
        assert "prior_b" in output and "ci_window" in output


def test_help_lists_every_command():
    _, output = _loaded_by("--help", watch=())
    for command in ("run", "sweep", "report", "sensitivity", "animate"):
        assert f" {command} " in output, output


def test_run_loads_no_plots_no_cluster_no_salib():
    loaded, output = _loaded_by("run", "--reps", "2", "--max-ticks", "20000", "--quiet",
                                "--set", "rates=[0.02,0.01]", watch=NOT_FOR_RUN + ("pandas",))
    assert "2 runs" in output, output
    assert loaded == ["pandas"], output  # it ran (pandas builds the tables), and nothing more
