"""The hidden checks of a lesson: ``tests/autograder/<stem>.py``, loaded as a module by file path.

Besides its ``@probe(exercise)`` / ``@judge(exercise)`` pairs (:mod:`labkit.grader.authoring.declare`), a
module declares:

* ``GRADING_PARAMETERS``, and optionally ``CELL_TIMEOUT`` / ``NOTEBOOK_TIMEOUT`` / ``PROBE_TIMEOUT``
  (read into the lesson's record, :class:`labkit.grader.records.lessons.Lesson`);
* ``USES = {"q6_train_dqn": ["q1_replay_memory", "q2_td_target", ...]}``: the other exercises each
  exercise's code calls. While exercise E is probed, the grader binds the reference implementations
  of those (the solution notebook's own exercise cells) in the kernel, so a bug costs only its own
  exercise (:func:`labkit.grader.sandboxed.probe.trusted_for`).
* module-level functions and classes named ``kernel_*`` (spies, small helpers): their source is sent
  with every probe and defined in the probe's scope, so probes can share them.

The record carries the module's text, so a worker without the course folder (a cluster node, a
container) loads the same module: from the record's path when that file still holds the same text,
else from a private copy written once per process.
"""

from __future__ import annotations

import importlib.util
import inspect
import sys
import tempfile
import textwrap
import threading
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from labkit.grader.authoring import declare

# Caches of this process, shared by the threads of a Dask worker: filled under _LOCK, never changed after.
_LOADED: dict = {}  # (stem, digest) -> HiddenTests
_PRIVATE: list = []  # this process's folder for hidden tests that came as text only
_LOCK = threading.RLock()


KIT_KERNEL = "\n\n".join(
    ((Path(__file__).resolve().parent.parent / "authoring") / f).read_text(encoding="utf-8")
    for f in ("spies.py", "spies_training.py")
)  # the kit's kernel-side files


@dataclass
class HiddenTests:
    lesson: str
    module: ModuleType

    def _tagged(self, tag: str, exercise: str):
        return next((v for v in vars(self.module).values() if callable(v) and getattr(v, tag, None) == exercise), None)

    def probe(self, exercise: str):
        """The function declared ``@probe(exercise)``, None when there is none."""
        return self._tagged(declare.PROBE, exercise)

    def judge(self, exercise: str):
        """The function declared ``@judge(exercise)``, None when there is none."""
        return self._tagged(declare.JUDGE, exercise)

    def probe_source(self, exercise: str) -> str:
        """The probe's source as it is sent into the kernel: its own text, decorator lines dropped."""
        fn = self.probe(exercise)
        src = self._sources.get(getattr(fn, "__name__", ""))
        return src if src is not None else textwrap.dedent(inspect.getsource(fn))

    def declared_uses(self) -> dict:
        declared = {k: list(v) for k, v in getattr(self.module, "USES", {}).items()}
        for v in vars(self.module).values():
            if callable(v) and getattr(v, declare.PROBE, None):
                declared.setdefault(getattr(v, declare.PROBE), []).extend(getattr(v, declare.USES, ()))
        return declared

    def uses(self, exercise: str) -> list[str]:
        """The exercises ``exercise`` depends on, transitively (``@probe(..., uses=...)`` or ``USES``)."""
        declared = self.declared_uses()
        seen, todo = [], list(declared.get(exercise, []))
        while todo:
            e = todo.pop(0)
            if e != exercise and e not in seen:
                seen.append(e)
                todo += list(declared.get(e, []))
        return seen

    @property
    def _sources(self) -> dict:
        if "_src" not in self.__dict__:
            try:
                text = Path(self.module.__file__).read_text(encoding="utf-8")
                self.__dict__["_src"] = declare.top_level_sources(text)
            except (OSError, SyntaxError, TypeError):
                self.__dict__["_src"] = {}
        return self.__dict__["_src"]

    @property
    def kernel_helpers(self) -> str:
        """What is sent with every probe: the kit's kernel library, then the module's ``@kernel``
        functions and classes (legacy modules: those named ``kernel_*``), decorator lines dropped."""
        objs = [
            (k, v)
            for k, v in vars(self.module).items()
            if (getattr(v, declare.KERNEL, False) or k.startswith("kernel_"))
            and (inspect.isfunction(v) or inspect.isclass(v))
            and getattr(v, "__module__", "") == self.module.__name__
        ]
        own = [self._sources.get(k) or textwrap.dedent(inspect.getsource(v)) for k, v in objs]
        return "\n\n".join([KIT_KERNEL, *own])


def load_module(stem: str, path: Path) -> ModuleType:
    """Import ``path`` as the hidden-tests module of ``stem`` (its name starts with a digit)."""
    spec = importlib.util.spec_from_file_location(f"labkit_autograder_{stem}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # inspect.getsource of a kernel_* class looks its module up there
    # compiled here, not by the loader: no __pycache__ is written into the course's tests/ (or a clone of it)
    exec(compile(Path(path).read_text(encoding="utf-8"), str(path), "exec"), module.__dict__)
    return module


def hidden_tests(lesson, module: ModuleType | None = None) -> HiddenTests:
    """The hidden tests of a :class:`labkit.grader.records.lessons.Lesson`, loaded once per process (``module``: the
    one the registry just imported for this record)."""
    from labkit.grader.judging import support

    key = (lesson.stem, lesson.digest)
    with _LOCK:
        if key not in _LOADED and module is not None:
            _LOADED[key] = HiddenTests(lesson.stem, module)
        if key not in _LOADED:
            support.install(getattr(lesson, "support", None) or {})
            path = Path(lesson.hidden_path) if lesson.hidden_path else None
            try:
                same = path is not None and path.read_text(encoding="utf-8") == lesson.hidden_source
            except OSError:
                same = False
            if not same:  # 0700 folder: a sandboxed kernel (another uid) cannot read it
                if not _PRIVATE:
                    _PRIVATE.append(Path(tempfile.mkdtemp(prefix="labkit-hidden-")))
                path = _PRIVATE[0] / f"{lesson.stem}-{lesson.digest}.py"
                path.write_text(lesson.hidden_source, encoding="utf-8")
            _LOADED[key] = HiddenTests(lesson.stem, load_module(lesson.stem, path))
        return _LOADED[key]
