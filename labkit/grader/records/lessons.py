"""The grader's record of a lesson, and the registry of one grading run's lessons.

A :class:`Lesson` is everything the grader knows about one lesson, built once per grading run from a
course folder — ``solutions/<stem>.ipynb`` and ``tests/autograder/<stem>.py`` (:func:`from_course`) — or
read from a JSON file (:meth:`Lesson.read`), e.g. inside a Gradescope container that ships no solution
notebook. It is plain data (picklable, JSON-serialisable), so a grading job
(:class:`labkit.grader.records.results.Job`) carries it to a process-pool worker, a cluster worker or a container.
The course table it starts from is :mod:`labkit.registry`.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from labkit.registry import COURSE, STEMS, public_checks, sha, short

_TIMEOUTS = (
    ("CELL_TIMEOUT", "cell_timeout"),
    ("NOTEBOOK_TIMEOUT", "notebook_timeout"),
    ("PROBE_TIMEOUT", "probe_timeout"),
)


@dataclass(frozen=True)
class Lesson:
    """One lesson as the grader sees it. Plain data only; :meth:`hidden` loads the module lazily."""

    stem: str
    exercises: dict  # exercise -> points, in notebook order
    questions: tuple  # ((name, points), ...): written questions, graded by hand
    trusted: dict  # exercise -> (defined names, cell source) of the solution notebook
    parameters: dict  # GRADING_PARAMETERS injected after the parameters cell
    timeouts: dict  # Limits field -> seconds (CELL_TIMEOUT, NOTEBOOK_TIMEOUT, PROBE_TIMEOUT)
    env: dict  # extra variables of the grading kernel
    hidden_source: str  # text of tests/autograder/<stem>.py
    hidden_path: str  # where it was read from (used when it still holds the same text)
    digest: str  # solution + hidden side + labkit's sources: part of every resume and cache key
    solution: str | None = None  # path of the solution notebook; None where none ships (Gradescope)
    support: dict = field(default_factory=dict)  # name -> text of the labkit_hidden modules the hidden side imports
    experiments: tuple = ()  # sources of the solution's cells tagged "experiment" (skipping.py may leave them out)

    @property
    def short(self) -> str:
        return short(self.stem)

    @property
    def public_checks(self) -> str:
        return public_checks(self.stem)

    @property
    def max_points(self) -> float:
        return float(sum(self.exercises.values()))

    def limits(self, base):
        """``base`` (a :class:`labkit.grader.sandboxed.limits.Limits`) with this lesson's timeouts."""
        return replace(base, **self.timeouts)

    def probe_seed(self, seed: int, exercise: str) -> int:
        """The seed of ``exercise``'s probe inputs in a run seeded ``seed`` (one derivation, shared by
        the probes in the kernel and the judges' ``ctx.rng``)."""
        from labkit.grader.sandboxed.probe import probe_seed

        return probe_seed(seed, exercise)

    def hidden(self):
        """The hidden tests as a loaded module (:class:`labkit.grader.judging.hidden_tests.HiddenTests`),
        loaded once per process."""
        from labkit.grader.judging.hidden_tests import hidden_tests

        return hidden_tests(self)

    # ------------------------------------------------------------------ as a file
    def to_dict(self) -> dict:
        d = asdict(self)
        d["questions"] = [list(q) for q in self.questions]
        d["trusted"] = {k: [list(n), s] for k, (n, s) in self.trusted.items()}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Lesson":
        d = dict(d)
        d["questions"] = tuple((str(n), float(p)) for n, p in d["questions"])
        d["trusted"] = {k: (list(n), s) for k, (n, s) in d["trusted"].items()}
        d["experiments"] = tuple(d.get("experiments", ()))
        return cls(**d)

    def write(self, path: Path) -> None:
        """The record as JSON, without the solution notebook's path (what a Gradescope zip ships)."""
        from labkit.grader.records.record import atomic_write

        atomic_write(Path(path), json.dumps(dict(self.to_dict(), solution=None), indent=1))

    @classmethod
    def read(cls, path: Path) -> "Lesson":
        return cls.from_dict(json.loads(Path(path).read_text()))


def from_course(root: Path, stem: str) -> Lesson:
    """The record of ``stem`` from a course folder; ``LookupError`` when it has no grader there."""
    from labkit import contract
    from labkit.grader.judging import support as hidden_support
    from labkit.grader.judging.hidden_tests import hidden_tests, load_module
    from labkit.grader.sandboxed.skipping import tagged_sources
    from labkit.registry import package_digest

    root = Path(root)
    sol, hidden = root / "solutions" / f"{stem}.ipynb", root / "tests" / "autograder" / f"{stem}.py"
    if stem not in COURSE or not sol.exists() or not hidden.exists():
        raise LookupError(f"no solution or hidden tests for {stem} under {root}")
    source = hidden.read_text(encoding="utf-8")
    support = hidden_support.collect(source, hidden_support.folder(root))
    hidden_support.install(support, hidden_support.folder(root))
    module = load_module(stem, hidden)
    nb = contract.read(sol)
    timeouts = {f: float(getattr(module, name)) for name, f in _TIMEOUTS if hasattr(module, name)}
    lesson = Lesson(
        stem=stem,
        exercises={e.name: e.points for e in contract.exercises(nb)},
        questions=tuple((q.name, q.points) for q in contract.questions(nb)),
        trusted={e.name: (list(e.functions), nb.cells[e.index].source) for e in contract.exercises(nb)},
        parameters=dict(getattr(module, "GRADING_PARAMETERS", {})),
        timeouts=timeouts,
        env=dict(COURSE[stem]),
        hidden_source=source,
        hidden_path=str(hidden),
        # everything the reference run, the probes and the judges read: an edit of any of it regrades
        digest=sha(
            sol.read_bytes(), hashlib.sha256(source.encode()).hexdigest()[:16], *support.items(), package_digest()
        ),
        solution=str(sol),
        support=support,
        experiments=tagged_sources(nb),
    )
    hidden_tests(lesson, module)  # this process needs no second import
    return lesson


@dataclass
class Registry:
    """The lessons of one grading run, each loaded once (from a course folder, or given)."""

    root: Path | None = None
    lessons: dict = field(default_factory=dict)
    missing: dict = field(default_factory=dict)  # stem -> why it cannot be graded here

    @classmethod
    def of(cls, lessons) -> "Registry":
        """A registry of ready records (e.g. read from files), no course folder behind it."""
        return cls(None, {lesson.stem: lesson for lesson in lessons})

    def get(self, stem: str) -> Lesson:
        """The record of ``stem``; ``LookupError`` (with the reason) when this course cannot grade it."""
        if stem not in self.lessons and stem not in self.missing and self.root is not None:
            try:
                self.lessons[stem] = from_course(self.root, stem)
            except LookupError as exc:
                self.missing[stem] = str(exc)
        if stem in self.lessons:
            return self.lessons[stem]
        raise LookupError(self.missing.get(stem, f"no grader for lesson {stem}"))

    def find(self, stem: str | None) -> Lesson | None:
        try:
            return self.get(stem) if stem else None
        except LookupError:
            return None

    def loaded(self) -> list[Lesson]:
        """The records loaded so far, in course order."""
        order = {s: i for i, s in enumerate(STEMS)}
        return sorted(self.lessons.values(), key=lambda lesson: (order.get(lesson.stem, len(order)), lesson.stem))
