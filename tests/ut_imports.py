"""The package's import graph is a DAG: no module of ``astrosins`` imports, directly or through
others, a module that imports it back — counting imports inside functions too, so a cycle cannot
hide in a deferred import. Every module imports on its own in a fresh interpreter."""

from __future__ import annotations

import ast
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import astrosins

PACKAGE_DIR = Path(astrosins.__file__).parent
MODULES = sorted(f"astrosins.{p.stem}" for p in PACKAGE_DIR.glob("*.py") if p.stem != "__init__")
# A fresh interpreter imports numpy, the native module and, for plots, matplotlib: seconds at most.
IMPORT_TIMEOUT_S = 120
# Interpreters started at once (the machine is shared; each holds numpy and the native module).
PARALLEL_IMPORTS = 4


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def imports_of(source: str, known: set[str]) -> set[str]:
    """The ``astrosins`` modules a source imports anywhere (module level or in functions), except
    under ``if TYPE_CHECKING:``. ``from astrosins import x`` names the submodule ``x`` when it is one,
    else the package itself."""
    out: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name == "astrosins" or a.name.startswith("astrosins."))
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "astrosins":
                for a in node.names:
                    sub = f"astrosins.{a.name}"
                    out.add(sub if sub in known else "astrosins")
            elif node.module.startswith("astrosins."):
                out.add(node.module)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(source))
    return out


def import_graph() -> dict[str, set[str]]:
    known = {*MODULES, "astrosins._native"}
    graph: dict[str, set[str]] = {}
    for path in PACKAGE_DIR.glob("*.py"):
        name = "astrosins" if path.stem == "__init__" else f"astrosins.{path.stem}"
        graph[name] = imports_of(path.read_text(encoding="utf-8"), known) - {name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph as a path ``[a, b, …, a]``, or None (depth-first search, three colours)."""
    state: dict[str, int] = {}  # 1 = on the current path, 2 = done
    path: list[str] = []

    def dfs(u: str) -> list[str] | None:
        state[u] = 1
        path.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return [*path[path.index(v) :], v]
            if v not in state and (c := dfs(v)) is not None:
                return c
        path.pop()
        state[u] = 2
        return None

    for node in sorted(graph):
        if node not in state and (c := dfs(node)) is not None:
            return c
    return None


def test_cycle_finder_finds_a_cycle_and_accepts_a_dag() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_reader_sees_imports_inside_functions_and_skips_type_checking() -> None:
    src = (
        "from typing import TYPE_CHECKING\n"
        "from astrosins import io, __version__\n"
        "if TYPE_CHECKING:\n    from astrosins.sins import SinsConfig\n"
        "def f():\n    from astrosins.estimate import run\n    import astrosins.metrics\n"
    )
    known = {"astrosins.io", "astrosins.sins", "astrosins.estimate", "astrosins.metrics"}
    assert imports_of(src, known) == {"astrosins.io", "astrosins", "astrosins.estimate", "astrosins.metrics"}


def test_the_package_import_graph_is_acyclic() -> None:
    graph = import_graph()
    # The graph is read, not empty: the dispatcher depends on the configuration it dispatches with.
    assert "astrosins.config" in graph["astrosins.estimate"]
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " → ".join(cycle or [])


def _import_alone(module: str) -> str | None:
    cmd = [sys.executable, "-c", f"import {module}"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=IMPORT_TIMEOUT_S, check=False)
    if r.returncode == 0:
        return None
    return r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit code {r.returncode}"


def test_every_module_imports_in_a_fresh_interpreter() -> None:
    # A module that only imports after another one was loaded first hides a cycle or a missing import.
    with ThreadPoolExecutor(max_workers=PARALLEL_IMPORTS) as pool:
        results = dict(zip(MODULES, pool.map(_import_alone, MODULES), strict=True))
    failed = {m: err for m, err in results.items() if err is not None}
    assert not failed, failed
