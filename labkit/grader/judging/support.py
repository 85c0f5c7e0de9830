"""The hidden side's own library: ``tests/autograder/labkit_hidden/*.py``, imported as ``labkit_hidden.<name>``.

Code that only hidden checks use (a lesson's drawn cases, its audits and property tables, replays of a
student's run) lives there, beside the hidden modules, never in the shipped ``labkit`` package: a student
bundle does not carry it and no lesson imports it. A lesson's record carries the text of every support
module its hidden module imports (:func:`collect`, transitively), so a worker without the course folder (a
cluster node, a Gradescope container) loads the same code, and the lesson's digest covers it.

* In the grader's process, :func:`install` serves those texts as ``labkit_hidden.<name>`` (a finder on
  ``sys.meta_path``), for the hidden module and its judges.
* In the student's kernel, the probe runner serves the same texts, fresh for every probe and before anything
  the notebook left in ``sys.modules`` (:mod:`labkit.grader.sandboxed.kernel_side`): a notebook cannot rebind
  what a probe imports from there, nor from ``labkit`` itself, which is loaded fresh from its files too.
"""

from __future__ import annotations

import ast
import importlib.machinery
import sys
import threading
from pathlib import Path

PACKAGE = "labkit_hidden"
_LOCK = threading.RLock()


def folder(course: Path) -> Path:
    """Where a course keeps its support modules."""
    return Path(course) / "tests" / "autograder" / PACKAGE


def imported(text: str) -> set[str]:
    """The support modules ``text`` imports (``from labkit_hidden.x import ...``, ``import labkit_hidden.x``,
    ``from labkit_hidden import x``), at any depth of the module (probes import inside their body)."""
    out = set()
    try:
        tree = ast.parse(text)
    except SyntaxError:
        return out
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[1] for a in node.names if a.name.startswith(PACKAGE + ".")}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == PACKAGE:
                out |= {a.name for a in node.names}
            elif node.module.startswith(PACKAGE + "."):
                out.add(node.module.split(".")[1])
    return out


def collect(text: str, where: Path) -> dict[str, str]:
    """``{name: source}`` of the support modules ``text`` needs (what they import included), sorted by name;
    ``LookupError`` names a module that is not in ``where``."""
    found, todo = {}, sorted(imported(text))
    while todo:
        name = todo.pop()
        if name in found:
            continue
        path = Path(where) / f"{name}.py"
        if not path.is_file():
            raise LookupError(f"the hidden checks import {PACKAGE}.{name}, which is not in {where}")
        found[name] = path.read_text(encoding="utf-8")
        todo += sorted(imported(found[name]) - set(found))
    return dict(sorted(found.items()))


class _Finder:
    """Serves ``labkit_hidden`` and its modules from texts (``origin``: the file they came from, where known)."""

    def __init__(self):
        self.texts: dict[str, tuple[str, str]] = {}  # name -> (source, origin)
        self.where: list[str] = []  # the course's folder, where known: its other modules import as usual

    def find_spec(self, fullname, path=None, target=None):
        parts = fullname.split(".")
        if parts[0] != PACKAGE or len(parts) > 2:
            return None
        if len(parts) == 1:
            spec = importlib.machinery.ModuleSpec(fullname, self, origin=PACKAGE, is_package=True)
            spec.submodule_search_locations = list(self.where)
            return spec
        if parts[1] not in self.texts:
            return None
        return importlib.machinery.ModuleSpec(fullname, self, origin=self.texts[parts[1]][1])

    def create_module(self, spec):
        return None

    def exec_module(self, module):
        name = module.__spec__.name
        if name == PACKAGE:
            return
        source, origin = self.texts[name.split(".")[1]]
        module.__file__ = origin
        exec(compile(source, origin, "exec"), module.__dict__)


_FINDER = _Finder()


def install(texts: dict[str, str], where: Path | None = None) -> None:
    """Serve ``texts`` as ``labkit_hidden.<name>`` in this process. A module whose text changed is imported
    anew (a hidden module imported before keeps the objects it bound)."""
    with _LOCK:
        for name, source in texts.items():
            origin = str(Path(where) / f"{name}.py") if where else f"<{PACKAGE}/{name}.py>"
            if _FINDER.texts.get(name, ("",))[0] != source:
                sys.modules.pop(f"{PACKAGE}.{name}", None)
                _FINDER.texts[name] = (source, origin)
        if where and str(where) not in _FINDER.where:
            _FINDER.where.append(str(where))
            package = sys.modules.get(PACKAGE)
            if package is not None and str(where) not in list(getattr(package, "__path__", [str(where)])):
                package.__path__.append(str(where))
        if _FINDER not in sys.meta_path:
            sys.meta_path.insert(0, _FINDER)
