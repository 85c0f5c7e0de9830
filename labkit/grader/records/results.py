"""The typed records of a grading run: statuses, the job a worker is sent, what it sends back, and the
state record the head keeps per submission, with the manual scores as a layer merged on top.

    Job ──(one job function, :func:`labkit.grader.submission.grade_submission`)──▶ Graded
    Graded + who/which file (the head) ──▶ Result          (automatic grading, never changed after)
    Result + scores entered in manual.csv ──▶ Scored       (the merged view every file is written from)

All records are frozen. Their JSON forms (``OUT/.state/<key>.json``, what ``labkit grade`` returns) are
byte-for-byte those of earlier labkit versions, so a run resumes across versions: :meth:`Scored.to_state`
writes the keys in the same order, and :meth:`Scored.from_state` reads any earlier state file.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import StrEnum


class SubmissionStatus(StrEnum):
    """How far grading a submission got (``grades.csv``'s ``status`` column): every status the grader emits."""

    GRADED = "graded"  # every exercise judged (points may still be 0)
    INVALID_NOTEBOOK = "invalid-notebook"  # not a readable version-4 notebook (step 1, load)
    UNKNOWN_LESSON = "unknown-lesson"  # a lesson this course has no grader for
    WRONG_LESSON = "wrong-lesson"  # sent as one lesson, the notebook says it is another
    TIMEOUT = "timeout"  # the whole submission overran its time budget
    GRADER_ERROR = "grader-error"  # the grader (or its worker process) failed; grader.log says why
    MISSING = "missing"  # Gradescope: the upload holds no notebook of the lesson


class ExerciseStatus(StrEnum):
    """The outcome of one exercise (:mod:`labkit.grader.judging.score`)."""

    PASSED = "passed"
    FAILED = "failed"
    ERROR = "error"
    TIMEOUT = "timeout"
    NOT_IMPLEMENTED = "not-implemented"


class FrozenMap(Mapping):
    """A read-only dict that pickles (records travel to and from worker processes)."""

    __slots__ = ("_d",)

    def __init__(self, d=None):
        self._d = dict(d or {})

    def __getitem__(self, k):
        return self._d[k]

    def __iter__(self):
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)

    def __reduce__(self):
        return FrozenMap, (self._d,)

    def __repr__(self) -> str:
        return f"FrozenMap({self._d!r})"


def frozen_map(d=None) -> FrozenMap:
    return d if isinstance(d, FrozenMap) else FrozenMap(d)


@dataclass(frozen=True)
class Outcome:
    """One exercise's verdict; ``checks``: the judge's checks as plain dicts (``Check.to_dict``)."""

    exercise: str
    max_points: float
    status: ExerciseStatus
    message: str = ""
    points: float = 0.0
    checks: tuple = ()

    def to_dict(self) -> dict:
        return {
            "exercise": self.exercise,
            "max_points": self.max_points,
            "status": self.status.value,
            "message": self.message,
            "points": self.points,
            "checks": [dict(c) for c in self.checks],
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Outcome":
        return cls(
            d["exercise"],
            d["max_points"],
            ExerciseStatus(d["status"]),
            d.get("message", ""),
            d.get("points", 0.0),
            tuple(d.get("checks", ())),
        )


@dataclass(frozen=True)
class CellProblem:
    """A notebook cell that was skipped or cut short (it timed out or killed the kernel)."""

    index: int
    problem: str

    def to_dict(self) -> dict:
        return {"index": self.index, "problem": self.problem}


@dataclass(frozen=True)
class WrittenAnswer:
    """A written question of the submission: its points (graded by hand) and whether an answer was found."""

    name: str
    points: float
    answered: bool

    def to_dict(self) -> dict:
        return {"name": self.name, "points": self.points, "answered": self.answered}


@dataclass(frozen=True)
class Job:
    """One grading job: plain data, picklable, the same for a pool worker, a Dask worker and Gradescope.
    ``lesson``: a :class:`labkit.grader.records.lesson.Lesson`; ``reference``: exercise -> the solution's
    evidence for ``seed``; ``mask``: folders the kernel must not see; ``keep``: send the executed notebook back."""

    raw: bytes
    lesson: object
    seed: int
    reference: dict
    limits: object
    mask: tuple = ()
    name: str = "submission.ipynb"
    student: str = ""
    keep: bool = False
    also: tuple = ()  # (seed, reference) pairs: the probes redrawn and judged under further run seeds too
    also_only: tuple | None = None  # the exercises redrawn under ``also`` (None: every exercise)
    page: bool = True  # render the feedback page (a test suite's planted mistakes need none)


@dataclass(frozen=True)
class ReferenceJob:
    """The reference run of a lesson for a seed: the solution notebook's bytes travel with the job."""

    lesson: object
    seed: int
    limits: object
    mask: tuple = ()
    solution: bytes = b""
    also: tuple = ()  # further seeds probed in the same run of the solution: the answer is then seed -> evidence
    redraw: bool = True  # an exercise the solution would lose points on is redrawn (False: the seed was fixed: refuse)
    submission: object = (
        None  # a Job whose bytes are the solution's: graded by this same run (the answer: (evidence, Graded))
    )


@dataclass(frozen=True)
class Graded:
    """What grading one submission found (a worker's answer). ``outcomes``:
    :class:`labkit.grader.judging.score.Outcome`s."""

    lesson: str | None
    status: SubmissionStatus
    message: str = ""  # for the student, when the whole submission was not graded
    points: float = 0.0
    max_points: float = 0.0
    outcomes: tuple = ()
    cells: tuple = ()  # CellProblem, ...
    questions: tuple = ()  # WrittenAnswer, ...
    notes: tuple = ()  # how the notebook was read (converted, lesson from its name)
    exercises: FrozenMap = field(default_factory=frozen_map)  # exercise -> points of the lesson
    seconds: FrozenMap = field(default_factory=frozen_map)  # phases: cells, probes
    log: tuple = ()  # instructor-side facts for grader.log
    feedback_html: str | None = None  # the feedback page (not part of the state)
    executed: str | None = None  # the executed notebook (JSON text), when the job asked to keep it
    also: FrozenMap = field(default_factory=frozen_map)  # extra run seed -> outcomes (Job.also)
    draws: FrozenMap = field(default_factory=frozen_map)  # exercise -> its draw, where not the first (Job.reference)


@dataclass(frozen=True)
class Result:
    """The automatic grading of one submission as the head records it: :class:`Graded` plus who and which
    file. ``hash`` is None unless it was graded, so a resumed run looks at it again; ``answers``: the
    written answers read from the file (:func:`labkit.grader.records.answers.extract`)."""

    student: str
    lesson: str | None
    path: str
    key: str
    hash: str | None
    status: SubmissionStatus
    message: str = ""
    points: float = 0.0
    max_points: float = 0.0
    outcomes: tuple = ()
    cells: tuple = ()
    questions: tuple = ()
    notes: tuple = ()
    exercises: FrozenMap = field(default_factory=frozen_map)
    seconds: FrozenMap = field(default_factory=frozen_map)
    log: tuple = ()
    answers: FrozenMap = field(default_factory=frozen_map)
    also: FrozenMap = field(default_factory=frozen_map)  # extra run seed -> outcomes, when the run asked
    draws: FrozenMap = field(default_factory=frozen_map)  # exercise -> its draw of the probes' inputs, where not 0

    @classmethod
    def of(cls, g: Graded, student: str, path: str, key: str, hash: str | None, answers=None) -> "Result":
        return cls(
            student,
            g.lesson,
            path,
            key,
            hash if g.status == SubmissionStatus.GRADED else None,
            g.status,
            message=g.message,
            points=g.points,
            max_points=g.max_points,
            outcomes=g.outcomes,
            cells=g.cells,
            questions=g.questions,
            notes=g.notes,
            exercises=g.exercises,
            seconds=g.seconds,
            log=g.log,
            answers=frozen_map(answers),
            also=g.also,
            draws=g.draws,
        )

    @property
    def short(self) -> str:
        """``"01"``: the prefix of this lesson's columns when one grades.csv holds several lessons."""
        return (self.lesson or "").split("_", 1)[0]


@dataclass(frozen=True)
class ManualScore:
    """One written question's score as entered in ``OUT/manual.csv``."""

    points: float
    max_points: float
    comment: str = ""

    def to_dict(self) -> dict:
        return {"points": self.points, "max_points": self.max_points, "comment": self.comment}


@dataclass(frozen=True)
class Scored:
    """A :class:`Result` with the manual layer merged on top — computed, the result itself never changes.
    ``manual``: question -> :class:`ManualScore`; None when no score was ever merged into this record
    (its state file then has no ``auto``/``manual`` keys, as before the layer existed)."""

    result: Result
    manual: FrozenMap | None = None

    @property
    def points(self) -> float:
        """The automatic points plus the entered questions' points."""
        return self.result.points + sum(m.points for m in (self.manual or {}).values())

    @property
    def max_points(self) -> float:
        """The automatic maximum plus the maxima of the questions scored so far."""
        return self.result.max_points + sum(m.max_points for m in (self.manual or {}).values())

    def to_state(self) -> dict:
        """The JSON state record (``OUT/.state``; what ``labkit grade`` returns per submission)."""
        r = self.result
        state = {
            "student": r.student,
            "lesson": r.lesson,
            "path": r.path,
            "key": r.key,
            "hash": r.hash,
            "notes": list(r.notes),
            "exercises": dict(r.exercises),
            "log": list(r.log),
            "outcomes": [o.to_dict() for o in r.outcomes],
            "points": self.points,
            "max_points": self.max_points,
            "cells": [c.to_dict() for c in r.cells],
            "questions": [q.to_dict() for q in r.questions],
            "status": r.status.value,
            "message": r.message,
            "seconds": dict(r.seconds),
            "answers": dict(r.answers),
        }
        if r.draws:  # only where the reference redrew an exercise, so every other state file reads as before
            state["draws"] = dict(r.draws)
        if r.also:  # only in runs graded under further seeds, so every other state file reads as before
            state["also"] = {str(seed): [o.to_dict() for o in outs] for seed, outs in r.also.items()}
        if self.manual is not None:
            state["auto"] = {"points": r.points, "max_points": r.max_points}
            state["manual"] = {q: m.to_dict() for q, m in self.manual.items()}
        return state

    @classmethod
    def from_state(cls, d: dict) -> "Scored":
        """A state record read back (any labkit version's: keys it lacks take their defaults)."""
        auto = d.get("auto") or {"points": d.get("points", 0.0), "max_points": d.get("max_points", 0.0)}
        result = Result(
            d["student"],
            d.get("lesson"),
            d.get("path", ""),
            d["key"],
            d.get("hash"),
            SubmissionStatus(d.get("status", "grader-error")),
            message=d.get("message", ""),
            points=auto["points"],
            max_points=auto["max_points"],
            outcomes=tuple(Outcome.from_dict(o) for o in d.get("outcomes", [])),
            cells=tuple(CellProblem(**c) for c in d.get("cells", [])),
            questions=tuple(WrittenAnswer(**q) for q in d.get("questions", [])),
            notes=tuple(d.get("notes", [])),
            exercises=frozen_map(d.get("exercises")),
            seconds=frozen_map(d.get("seconds")),
            log=tuple(d.get("log", [])),
            answers=frozen_map(d.get("answers")),
            also=frozen_map({int(k): tuple(Outcome.from_dict(o) for o in v) for k, v in (d.get("also") or {}).items()}),
            draws=frozen_map(d.get("draws")),
        )
        manual = None
        if "auto" in d:
            manual = frozen_map(
                {
                    q: ManualScore(float(m["points"]), float(m["max_points"]), m.get("comment", ""))
                    for q, m in (d.get("manual") or {}).items()
                }
            )
        return cls(result, manual)

    def with_answers(self, answers) -> "Scored":
        return replace(self, result=replace(self.result, answers=frozen_map(answers)))
