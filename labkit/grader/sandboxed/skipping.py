"""Which cells of a submission a graded run may leave out: experiments that no verdict can depend on, and
the public checks of exercises the student left as the solution has them.

A lesson's author tags the solution's cells that only run experiments (figures, sweeps, tables) with
``experiment``; :attr:`labkit.grader.records.lessons.Lesson.experiments` keeps their sources. In a
submission, a code cell is left out of the graded run when

* its source is exactly one of those (a student who edits an experiment cell gets it run), and it is no
  exercise cell;
* no cell that runs, whether before or after it, reads a name it defines — a function defined earlier can
  read a global at probe time — and no probe or judge may read it either: every string in the hidden
  side's text that could name a global counts as read (a probe's ``ns[<name>]``, a spy's
  ``Recorder(ns, {<name>: ...})``);
* nothing that runs reaches the namespace dynamically (``globals()``, ``vars()``, ``exec``, ``eval``,
  ``locals()``, ``get_ipython``, ``__dict__``, a star import): then every cell runs.

A ``check("qN")`` cell is a candidate too when qN's exercise cell is the solution's own source: the
solution passes its public checks, ``check()`` binds no name and leaves the random generators as they
were, so its output can tell nothing that the hidden checks do not. (In a student's notebook that is an
exercise copied unchanged; in the course's planted mistakes, every exercise the mistake does not edit.)

The fixed point is computed by running everything first and dropping candidates until nothing changes
(a dropped cell's own reads no longer count). The same rule applies to the reference run, so the
reference and a submission are probed after the same kind of run. Left-out cells still run in the
student's own kernel and in the report; the feedback page says where one was left out.
"""

from __future__ import annotations

import ast
import functools
import re
import threading
from pathlib import Path

from labkit import contract

TAG = "experiment"
GRADER_TAG = "labkit-guard"  # prepare.GUARD_TAG: the cell the grader puts first (it saves pristine modules)
DYNAMIC = {"globals", "vars", "exec", "eval", "locals", "get_ipython", "__builtins__"}  # names that reach a namespace
DYNAMIC_ATTRS = {"__dict__", "__globals__", "f_globals"}
NOTICE = (
    "not run while grading: an experiment cell that no exercise, later cell or check reads (it runs in your own kernel)"
)
CHECK_NOTICE = (
    "not run while grading: the public check of {exercise}, whose cell is the solution's own code "
    "(the hidden checks below judge it)"
)
_CHECK_CELL = re.compile(r"""^\s*check\(\s*["'](\w+)["']\s*\)\s*;?\s*$""")


def tagged_sources(nb) -> tuple[str, ...]:
    """The sources of the solution's code cells tagged ``experiment``."""
    return tuple(c.source for c in nb.cells if c.cell_type == "code" and TAG in contract.tags(c))


_NS_KEY = re.compile(r"""\bns(?:\[|\.get\(|\.pop\()\s*["']([A-Za-z_]\w*)["']""")
_IN_NS = re.compile(r"""["']([A-Za-z_]\w*)["']\s+(?:not\s+)?in\s+ns\b""")
_NS_CALL = re.compile(r"""\(\s*ns\s*,\s*""")
_KEY = re.compile(r"""["']([A-Za-z_]\w*)["']\s*[:,)]""")


@functools.lru_cache(maxsize=1)
def kit_texts() -> tuple[str, ...]:
    """labkit's own modules that reach into a notebook's namespace (spies, watches): read with the hidden side."""
    root = Path(__file__).resolve().parents[2]
    texts = (p.read_text(encoding="utf-8") for p in sorted(root.rglob("*.py")) if "__pycache__" not in p.parts)
    return tuple(t for t in texts if "ns" in t)


_AST = (
    threading.Lock()
)  # CPython 3.11's ast module is not thread-safe ("recursion depth mismatch"): Dask runs jobs in threads


def lesson_reads(lesson) -> set[str]:
    """The globals a lesson's hidden side (its checks, their support modules) and labkit's spies may read."""
    return hidden_names(lesson.hidden_source, *lesson.support.values(), *kit_texts())


def hidden_names(*texts: str) -> set[str]:
    """See :func:`_hidden_names`; computed once per process for the same texts (half a second a lesson)."""
    return set(_hidden_names_cached(texts))


@functools.lru_cache(maxsize=16)
def _hidden_names_cached(texts: tuple[str, ...]) -> frozenset[str]:
    with _AST:
        return frozenset(_hidden_names(texts))


def _hidden_names(texts) -> set[str]:
    """The notebook globals the hidden side may read: ``ns["X"]``, ``ns.get("X")``, ``"X" in ns``, and the
    string keys and arguments of a call whose first argument is ``ns`` (a spy's ``Recorder(ns, {"train":
    …})``, ``hooked(ns, "Model", …)``). A probe that reads a global any other way and meets a left-out cell
    fails loudly on the reference itself (its self-judgement), never silently on a student."""
    names = set()
    for text in map(_code_only, texts):
        names |= {m.group(1) for m in _NS_KEY.finditer(text)} | {m.group(1) for m in _IN_NS.finditer(text)}
        for m in _NS_CALL.finditer(text):
            depth, end = 1, m.end()
            while end < len(text) and depth:  # the rest of the call's arguments
                depth += {"(": 1, ")": -1}.get(text[end], 0)
                end += 1
            names |= {k.group(1) for k in _KEY.finditer(text, m.end(), end)}
    return names


def _code_only(text: str | None) -> str:
    """``text`` without its docstrings and comments (their examples are not reads)."""
    try:
        tree = ast.parse(text or "")
    except SyntaxError:
        return text or ""
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
            if isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return ast.unparse(tree)


def _module_level(tree):
    """The nodes of the module's own scope (not inside a def, a class body, a lambda or a comprehension)."""
    nested = (
        ast.FunctionDef,
        ast.AsyncFunctionDef,
        ast.ClassDef,
        ast.Lambda,
        ast.ListComp,
        ast.SetComp,
        ast.DictComp,
        ast.GeneratorExp,
    )
    todo = list(ast.iter_child_nodes(tree))
    while todo:
        node = todo.pop()
        yield node
        if not isinstance(node, nested):
            todo.extend(ast.iter_child_nodes(node))


def _nested_globals(table) -> set[str]:
    """Names the nested scopes (functions, classes, lambdas, comprehensions) read from the module."""
    out = set()
    for child in table.get_children():
        out |= {s.get_name() for s in child.get_symbols() if s.is_referenced() and s.is_global()}
        out |= _nested_globals(child)
    return out


def _names(source: str):
    """(names the cell binds at module level, module names it reads before binding them — functions'
    reads of globals included —, whether it reaches the namespace dynamically, the import lines it runs);
    None when it does not parse (such a cell always runs)."""
    import symtable

    text = contract._strip_magics(source)
    try:
        tree = ast.parse(text)
        table = symtable.symtable(text, "<cell>", "exec")
    except SyntaxError:
        return None
    first_store, first_load, imports = {}, {}, set()
    dynamic = any(
        (isinstance(n, ast.Name) and n.id in DYNAMIC) or (isinstance(n, ast.Attribute) and n.attr in DYNAMIC_ATTRS)
        for n in ast.walk(tree)
    )

    def note(where, name, node):
        pos = (getattr(node, "lineno", 0), getattr(node, "col_offset", 0))
        where[name] = min(where.get(name, pos), pos)

    for node in _module_level(tree):
        if isinstance(node, ast.Name):
            note(first_store if isinstance(node.ctx, (ast.Store, ast.Del)) else first_load, node.id, node)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            note(first_store, node.name, node)
            for d in node.decorator_list:  # decorators and defaults run at module level
                for sub in ast.walk(d):
                    if isinstance(sub, ast.Name):
                        note(first_load, sub.id, sub)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            imports.add(ast.unparse(node))
            for alias in node.names:
                dynamic |= alias.name == "*"
                note(first_store, (alias.asname or alias.name).split(".")[0], node)
    for node in ast.walk(tree):  # `global x` in a function binds x in the module
        if isinstance(node, ast.Global):
            for name in node.names:
                note(first_store, name, node)
    free = {n for n, pos in first_load.items() if n not in first_store or pos < first_store[n]}
    return set(first_store), free | (_nested_globals(table) - set(first_store)), dynamic, imports


def _provides(cell, imported: set[str]) -> set[str]:
    """The names a cell binds that another running cell may read: an import that a running cell also
    runs binds the same module object either way."""
    defined, _, _, imports = cell
    same = set()
    for line in imports & imported:
        node = ast.parse(line).body[0]
        same |= {(a.asname or a.name).split(".")[0] for a in node.names}
    return defined - same


def skipped(
    nb, experiments: tuple[str, ...], hidden: set[str], solution_exercises: dict | None = None
) -> dict[int, str]:
    """cell index -> why it is left out of the graded run of ``nb`` (see the module docstring).
    ``solution_exercises``: exercise -> the solution's source of its cell (``Lesson.trusted``), for the checks
    of untouched exercises."""
    with _AST:
        return _skipped(nb, experiments, hidden, solution_exercises or {})


def untouched_checks(nb, solution_exercises: dict) -> dict[int, str]:
    """cell index -> exercise, for each ``check("qN")`` cell whose exercise cell is the solution's own source:
    its outcome is known (the solution passes its public checks) and nothing reads it (check() binds no
    name and leaves the random generators as they were)."""
    cells = {e.name: nb.cells[e.index].source for e in contract.exercises(nb)}
    out = {}
    for i, c in enumerate(nb.cells):
        m = _CHECK_CELL.match(c.source) if c.cell_type == "code" else None
        if m and m.group(1) in cells and cells[m.group(1)] == solution_exercises.get(m.group(1), (None, None))[1]:
            out[i] = m.group(1)
    return out


def tagged_but_run(nb, experiments: tuple[str, ...], hidden: set[str]) -> dict[int, list[str]]:
    """For the author (``labkit author``): cell index -> why each cell of ``nb`` whose source is one of
    ``experiments`` still runs while grading, as ``"name (read by cell j)"`` or ``"name (the hidden side
    reads it)"`` for each name it binds that something running reads; the cells left out are not listed."""
    with _AST:
        run = _fixed_point(nb, experiments, hidden, {})
    if run is None:
        return {}
    code, candidates, running, live, imported, _ = run
    tagged = [i for i in sorted(code) if code[i].source in set(experiments)]
    if any(cell[2] for cell in live.values()):
        return {
            i: ["a cell reaches the namespace dynamically (globals(), exec, a star import): every cell runs"]
            for i in tagged
        }
    out = {}
    for i in tagged:
        if i not in running:
            continue
        if i not in candidates:
            out[i] = ["it is an exercise cell or does not parse"]
            continue
        why = []
        for name in sorted(_provides(live[i], imported)):
            readers = [j for j in sorted(running) if j != i and j in live and name in live[j][1]]
            if readers:
                why.append(f"{name} (read by cell {readers[0]})")
            elif name in hidden:
                why.append(f"{name} (the hidden side reads it)")
        out[i] = why
    return out


def _fixed_point(nb, experiments, hidden, solution_exercises):
    """(code cells, candidates, running cells, parsed cells, imports run, untouched checks) of the least
    fixed point below; None when nothing is a candidate."""
    checks = untouched_checks(nb, solution_exercises)
    if not experiments and not checks:
        return None
    wanted = set(experiments)
    exercise_cells = {e.index for e in contract.exercises(nb)}
    code = {i: c for i, c in enumerate(nb.cells) if c.cell_type == "code"}
    ours = {i for i, c in code.items() if GRADER_TAG in contract.tags(c)}  # the grader's guard cell: it binds its own
    parsed = {i: (set(), set(), False, set()) if i in ours else _names(c.source) for i, c in code.items()}
    candidates = {
        i
        for i, c in code.items()
        if (c.source in wanted or i in checks) and i not in exercise_cells and parsed[i] is not None
    }
    live = {i: cell for i, cell in parsed.items() if cell is not None}
    if any(cell[2] for cell in live.values()):
        return code, candidates, set(code), live, set(), checks
    # the least fixed point: a candidate runs when a running cell (or the hidden side) reads a name it binds
    running = set(code) - candidates
    imported = set().union(*(live[i][3] for i in running if i in live))
    needed = set(hidden).union(*(live[i][1] for i in running if i in live))
    while True:
        woken = {i for i in candidates - running if _provides(live[i], imported) & needed}
        if not woken:
            return code, candidates, running, live, imported, checks
        running |= woken
        needed = needed.union(*(live[i][1] for i in woken))


def _skipped(nb, experiments, hidden, solution_exercises) -> dict[int, str]:
    """cell index -> why it is left out of the graded run of ``nb`` (see the module docstring)."""
    run = _fixed_point(nb, experiments, hidden, solution_exercises)
    if run is None:
        return {}
    _, candidates, running, _, _, checks = run
    return {i: CHECK_NOTICE.format(exercise=checks[i]) if i in checks else NOTICE for i in sorted(candidates - running)}
