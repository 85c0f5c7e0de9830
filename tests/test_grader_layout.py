"""The grader's layout: no import circles (lazy imports inside functions count), and the course table
(:mod:`labkit.registry`, which the student side imports) imports nothing of the grader."""

from __future__ import annotations

import ast
from pathlib import Path

LABKIT = Path(__file__).resolve().parent.parent / "labkit"


def _modules() -> dict[str, Path]:
    found = {}
    for p in LABKIT.rglob("*.py"):
        parts = p.relative_to(LABKIT.parent).with_suffix("").parts
        found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return found


def _imports(name: str, path: Path, modules: dict) -> set[str]:
    """The labkit modules ``name`` imports anywhere in its file (``from a import b``: a.b when a module)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(
                    package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else [])
                )
            out |= {f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names}
    return {m for m in out if m in modules and m != name}


def _graph(within: str) -> dict[str, set[str]]:
    modules = _modules()
    return {
        n: {m for m in _imports(n, p, modules) if m.startswith(within)}
        for n, p in modules.items()
        if n.startswith(within)
    }


def _cycle(graph: dict) -> list[str] | None:
    state, stack = {}, []

    def visit(n):
        state[n] = "open"
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == "open":
                return stack[stack.index(m) :] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        state[n] = "done"
        stack.pop()
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def test_no_import_circles_in_the_grader():
    """Among the grader's modules, the course table and the notebook contract."""

    def keep(m):
        return m.startswith("labkit.grader") or m in ("labkit.registry", "labkit.contract")

    graph = {n: {m for m in deps if keep(m)} for n, deps in _graph("labkit").items() if keep(n)}
    for pkg in ("labkit.grader", "labkit.grader.authoring"):
        graph[pkg] = set()  # a package's __init__ re-exporting its own modules is not a circle
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


def test_the_course_table_imports_nothing_of_the_grader():
    deps, todo = set(), ["labkit.registry", "labkit.contract"]
    graph = _graph("labkit")
    while todo:
        for m in graph.get(todo.pop(), ()):
            if m not in deps:
                deps.add(m)
                todo.append(m)
    assert not [m for m in deps if m.startswith("labkit.grader")], sorted(deps)
    assert graph["labkit.registry"] == set()
