"""Grading one submission as a function of plain data — the portable job.

    grade_submission(raw bytes, lesson record, seed, reference evidence) -> Graded

Steps 1–5 of :mod:`labkit.grader.pipeline` (load, prepare, execute, probe, judge) plus the
feedback page's HTML; nothing is written. It runs wherever the sandbox runs: a process-pool worker
(:mod:`labkit.grader.worker`), a cluster worker, a Gradescope container. The lesson record
(:class:`labkit.registry.Lesson`) and the reference evidence (:mod:`labkit.grader.reference`) may
come from files, so no solution notebook is needed. The caller records the result
(:func:`labkit.grader.record.write_outputs`): :meth:`Graded.state` is the JSON state record.
"""
from __future__ import annotations

import signal
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from labkit import contract
from labkit.grader import score
from labkit.grader.limits import Limits

GRADED = "graded"


@dataclass
class Graded:
    """What grading one submission found. ``state(...)`` adds who and which run it was."""

    lesson: str | None
    status: str                       # graded | invalid-notebook | unknown-lesson | timeout | grader-error
    message: str = ""                 # for the student, when the whole submission was not graded
    points: float = 0.0
    max_points: float = 0.0
    outcomes: list = field(default_factory=list)    # Outcome.to_dict() per exercise
    cells: list = field(default_factory=list)       # [{"index", "problem"}] cells skipped or cut short
    questions: list = field(default_factory=list)   # [{"name", "points", "answered"}]
    notes: list = field(default_factory=list)       # how the notebook was read (converted, lesson from name)
    exercises: dict = field(default_factory=dict)   # exercise -> points of the lesson
    seconds: dict = field(default_factory=dict)     # phases: cells, probes
    log: list = field(default_factory=list)         # instructor-side facts for grader.log
    feedback_html: str | None = None                # the feedback page (not part of the state)
    executed: str | None = None                     # the executed notebook, when asked to keep it

    def state(self, student: str, path: str, key: str, hash: str | None) -> dict:
        """The state record of ``OUT/.state`` (also what ``labkit grade`` returns per submission).
        ``hash`` is None unless the submission was graded, so a resumed run looks at it again."""
        return {"student": student, "lesson": self.lesson, "path": path, "key": key,
                "hash": hash if self.status == GRADED else None, "notes": self.notes, "exercises": self.exercises,
                "log": self.log, "outcomes": self.outcomes, "points": self.points, "max_points": self.max_points,
                "cells": self.cells, "questions": self.questions, "status": self.status, "message": self.message,
                "seconds": self.seconds}


def ungraded(lesson, status: str, message: str, stem: str | None = None, **kw) -> Graded:
    """Zero points, every exercise of ``lesson`` (a record, or None) an error with ``message``."""
    ex = lesson.exercises if lesson else {}
    return Graded(lesson.stem if lesson else stem, status, message, 0.0, float(sum(ex.values())),
                  [score.zero(e, p, "error", message).to_dict() for e, p in ex.items()],
                  questions=[{"name": n, "points": p, "answered": False} for n, p in (lesson.questions if lesson else ())],
                  exercises=dict(ex), **kw)


class Overran(BaseException):
    """Raised by SIGALRM; a BaseException so no library's ``except Exception`` swallows it."""


def grade_submission(raw: bytes, lesson, seed: int, reference: dict, *, name: str = "submission.ipynb",
                     student: str = "", limits: Limits | None = None, slot: int = 0, mask=(), keep: bool = False,
                     registry=None) -> Graded:
    """Grade the notebook ``raw`` (file name ``name``) as ``lesson`` (a record, or its stem looked up
    in ``registry``). ``reference``: exercise -> the solution's evidence for ``seed``. ``slot`` picks
    the sandbox uid; ``mask``: folders the kernel must not see. Never raises: a grader bug is a status."""
    if isinstance(lesson, str):
        lesson = registry.get(lesson)
    limits = lesson.limits(limits or Limits())
    budget = limits.notebook_timeout + (len(lesson.exercises) + 2) * limits.probe_timeout + 300

    def overran(signum, frame):  # last line of defence: no submission may hold a worker forever
        raise Overran("the whole submission overran its time budget")

    alarm = _alarm(overran, int(budget))
    log: list = []
    try:
        from labkit.grader.load import load

        loaded = load(Path(name), raw)
        if loaded.status != "ok":
            return ungraded(lesson, loaded.status, loaded.message, notes=loaded.notes)
        if loaded.lesson != lesson.stem:
            return ungraded(lesson, "wrong-lesson", f"this notebook is lesson {loaded.lesson}, graded as "
                            f"{lesson.stem}: submit the notebook of the assignment", notes=loaded.notes)
        return _grade(loaded, lesson, seed, reference, name, student, limits, slot, mask, keep, log)
    except Overran as exc:
        return ungraded(lesson, "timeout", f"{exc}; look for cells that wait forever", log=log + [f"overran: {exc}"])
    except Exception:
        return ungraded(lesson, "grader-error", "the grader failed on this submission; your instructor has the log",
                        log=log + [f"grader error:\n{traceback.format_exc()}"])
    finally:
        alarm()


def _grade(loaded, lesson, seed, reference, name, student, limits, slot, mask, keep, log) -> Graded:
    from labkit.grader.probe import redact
    from labkit.grader import judge as judge_step
    from labkit.grader.checks import Context
    from labkit.grader.evidence import collect

    ev = collect(loaded.nb, Path(name).name, lesson, seed, limits, slot, mask)
    log += ev.log
    hidden, ctx = lesson.hidden(), Context(seed, lesson.stem)
    for ex in redact(ev.messages, _sent_code(lesson, hidden)):
        log.append(f"probe {ex}: the error text quoted the probe code sent into the kernel; redacted")
    judge_step.JUDGE_ERRORS.clear()
    outcomes = [judge_step.judge(ex, pts, hidden.judge(ex) or _no_judge, ev.messages[ex], reference[ex], ctx)
                for ex, pts in lesson.exercises.items()]
    log += judge_step.JUDGE_ERRORS
    points, max_points = score.total(outcomes)
    g = Graded(lesson.stem, GRADED, "", points, max_points, [o.to_dict() for o in outcomes],
               [{"index": int(k), "problem": v} for k, v in sorted(ev.bad_cells.items())],
               [{"name": q.name, "points": q.points, "answered": q.answered} for q in contract.questions(loaded.nb)],
               loaded.notes, dict(lesson.exercises), ev.seconds, log)
    from labkit.grader.feedback_page import feedback_html

    g.feedback_html = feedback_html(ev.executed, dict(g.state(student, name, "", None), student=student))
    if keep:
        import nbformat

        g.executed = nbformat.writes(ev.executed)
    return g


_SENT: dict = {}


def _sent_code(lesson, hidden) -> frozenset:
    """The windows of everything the grader sends into this lesson's kernels (cached per lesson digest)."""
    from labkit.grader.probe import KERNEL_SIDE, secret_windows

    key = (lesson.stem, getattr(lesson, "digest", None))
    if key not in _SENT:
        probes = [hidden.probe_source(ex) for ex in lesson.exercises if hidden.probe(ex) is not None]
        sent = {d for ex in lesson.exercises for d in hidden.uses(ex)}  # reference cells that go in
        trusted = [src for ex, (_names, src) in (lesson.trusted or {}).items() if ex in sent]
        _SENT[key] = secret_windows(KERNEL_SIDE, hidden.kernel_helpers, *probes, *trusted)
    return _SENT[key]


def _alarm(handler, seconds: int):
    """SIGALRM after ``seconds`` in the main thread; elsewhere (a Dask worker thread) no alarm. Returns
    the function that cancels it."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    old = signal.signal(signal.SIGALRM, handler)
    signal.alarm(seconds)

    def cancel():
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)

    return cancel


def _no_judge(got, ref, ctx):
    raise RuntimeError("no judge for this exercise")
