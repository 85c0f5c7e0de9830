"""Grading one submission as a function of plain data: steps 1–5, nothing written.

    grade_submission(Job, slot) -> Graded

Load, prepare, execute, probe (:mod:`labkit.grader.sandboxed.evidence`, in a sandboxed kernel), judge
(:mod:`labkit.grader.judging.judge`) and score, plus the feedback page's HTML. Backends reach it through the one
job function, :func:`labkit.grader.job.run` (the ``-j`` pool, a Dask worker, a Gradescope container). The
job (:class:`labkit.grader.records.results.Job`) carries the lesson record and the reference evidence, which may
come from files, so no solution notebook is needed. The head records the answer
(:class:`labkit.grader.records.results.Result`, :mod:`labkit.grader.records.record`).

Nothing here is shared between two submissions graded at once (threads of a Dask worker): the judges'
errors go into the submission's own log; the one cache (what is sent into a lesson's kernels) is locked.
"""

from __future__ import annotations

import signal
import threading
import time
import traceback
from dataclasses import replace
from pathlib import Path

from labkit import contract
from labkit.grader.judging import score
from labkit.grader.records.results import CellProblem, FrozenMap, Graded, Job, SubmissionStatus, WrittenAnswer
from labkit.grader.sandboxed.limits import Limits


def ungraded(lesson, status: SubmissionStatus, message: str, stem: str | None = None, notes=(), log=()) -> Graded:
    """Zero points, every exercise of ``lesson`` (a record, or None) an error with ``message``."""
    ex = lesson.exercises if lesson else {}
    return Graded(
        lesson.stem if lesson else stem,
        SubmissionStatus(status),
        message,
        0.0,
        float(sum(ex.values())),
        tuple(score.zero(e, p, "error", message) for e, p in ex.items()),
        questions=tuple(WrittenAnswer(n, p, False) for n, p in (lesson.questions if lesson else ())),
        notes=tuple(notes),
        exercises=FrozenMap(ex),
        log=tuple(log),
    )


class Overran(BaseException):
    """Raised by SIGALRM; a BaseException so no library's ``except Exception`` swallows it."""


def grade_submission(job: Job, slot: int = 0) -> Graded:
    """Grade ``job.raw`` (file name ``job.name``) as ``job.lesson`` in sandbox uid slot ``slot``.
    Never raises: a grader bug is a status (and a traceback in the log)."""
    lesson = job.lesson
    limits = lesson.limits(job.limits or Limits())
    budget = limits.notebook_timeout + (len(lesson.exercises) + 2) * limits.probe_timeout + 300

    def overran(signum, frame):  # last line of defence: no submission may hold a worker forever
        raise Overran("the whole submission overran its time budget")

    alarm = _alarm(overran, int(budget))
    log: list = []  # this submission's instructor-side facts, its judges' errors among them
    try:
        from labkit.grader.sandboxed.load import load

        loaded = load(Path(job.name), job.raw)
        if not loaded.ok:
            return ungraded(lesson, loaded.status, loaded.message, notes=loaded.notes)
        if loaded.lesson != lesson.stem:
            return ungraded(
                lesson,
                SubmissionStatus.WRONG_LESSON,
                f"this notebook is lesson {loaded.lesson}, "
                f"graded as {lesson.stem}: submit the notebook of the assignment",
                notes=loaded.notes,
            )
        return _grade(loaded, job, limits, slot, log)
    except Overran as exc:
        return ungraded(
            lesson, SubmissionStatus.TIMEOUT, f"{exc}; look for cells that wait forever", log=log + [f"overran: {exc}"]
        )
    except Exception:
        return ungraded(
            lesson,
            SubmissionStatus.GRADER_ERROR,
            "the grader failed on this submission; your instructor has the log",
            log=log + [f"grader error:\n{traceback.format_exc()}"],
        )
    finally:
        alarm()


def grade_as_reference(ref_job, slot: int = 0) -> tuple:
    """One run of the solution notebook that is both a lesson's reference run (``ref_job``, a
    :class:`labkit.grader.records.results.ReferenceJob`) and the grading of ``ref_job.submission``, a submission
    whose bytes are the solution's: ``(evidence as reference.compute returns it, Graded)``. Raises as
    :func:`labkit.grader.judging.reference.compute` does (the reference is the instructor's problem)."""
    from labkit.grader.judging import reference
    from labkit.grader.sandboxed.evidence import collect
    from labkit.grader.sandboxed.load import load

    job = ref_job.submission
    lesson, log = job.lesson, []
    limits = lesson.limits(job.limits or Limits())
    loaded = load(Path(job.name), job.raw)
    if not loaded.ok or loaded.lesson != lesson.stem:
        raise RuntimeError(f"the solution of {lesson.stem} does not load as a submission: {loaded.message}")
    ev = collect(
        loaded.nb,
        Path(job.name).name,
        lesson,
        job.seed,
        limits,
        slot,
        job.mask,
        also=tuple(ref_job.also),
        settle="redraw" if ref_job.redraw else "refuse",
    )
    by_seed = reference.timed(reference.checked(lesson, job.seed, ev), ev)
    job = replace(job, reference=by_seed[job.seed], also=tuple((s, by_seed[s]) for s in ref_job.also))
    graded = _grade(loaded, job, limits, slot, log, ev)
    return (by_seed if ref_job.also else by_seed[job.seed]), graded


def _grade(loaded, job: Job, limits: Limits, slot: int, log: list, ev=None) -> Graded:
    from labkit.grader.judging import judge as judge_step
    from labkit.grader.judging.checks import Context
    from labkit.grader.judging.reference import draws_of
    from labkit.grader.records.feedback_page import feedback_html
    from labkit.grader.records.results import Result, Scored
    from labkit.grader.sandboxed.evidence import collect
    from labkit.grader.sandboxed.probe import redact

    lesson = job.lesson
    draws = {job.seed: draws_of(job.reference), **{s: draws_of(ref) for s, ref in job.also}}
    if ev is None:  # else: the run of the reference itself (grade_as_reference)
        ev = collect(
            loaded.nb,
            Path(job.name).name,
            lesson,
            job.seed,
            limits,
            slot,
            job.mask,
            also=tuple(s for s, _ in job.also),
            also_only=job.also_only,
            draws=draws,
        )
    log += ev.log
    hidden = lesson.hidden()

    def judged(seed, messages, reference):
        for ex in redact(messages, _sent_code(lesson, hidden)):
            log.append(f"probe {ex}: the error text quoted the probe code sent into the kernel; redacted")
        ctx = Context(seed, lesson.stem, draws[seed])
        return tuple(
            judge_step.judge(ex, pts, hidden.judge(ex) or _no_judge, messages[ex], reference[ex], ctx, log)
            for ex, pts in lesson.exercises.items()
            if ex in messages
        )  # extra seeds: maybe only some

    t0 = time.monotonic()
    outcomes = judged(job.seed, ev.messages, job.reference)
    also = FrozenMap({s: judged(s, ev.also[s], ref) for s, ref in job.also})  # the same notebook, other draws
    t1 = time.monotonic()
    points, max_points = score.total(outcomes)
    g = Graded(
        lesson.stem,
        SubmissionStatus.GRADED,
        points=points,
        max_points=max_points,
        outcomes=outcomes,
        cells=tuple(CellProblem(int(k), v) for k, v in sorted(ev.bad_cells.items())),
        questions=tuple(WrittenAnswer(q.name, q.points, q.answered) for q in contract.questions(loaded.nb)),
        notes=tuple(loaded.notes),
        exercises=FrozenMap(lesson.exercises),
        seconds=FrozenMap({**ev.seconds, "judges": t1 - t0}),
        log=tuple(log),
        also=also,
        draws=FrozenMap(draws[job.seed]),
    )
    page = None
    if job.page:
        try:
            page = feedback_html(ev.executed, Scored(Result.of(g, job.student, job.name, "", None)))
        except Exception as exc:  # the page shows the grade; a broken nbconvert install must not cost the grade
            why = f"the feedback page could not be rendered ({type(exc).__name__}: {str(exc)[:300]}); the grade stands"
            g = replace(g, log=(*g.log, why))
    g = replace(g, seconds=FrozenMap({**g.seconds, "page": time.monotonic() - t1}))
    executed = None
    if job.keep:
        import nbformat

        executed = nbformat.writes(ev.executed)
    return replace(g, feedback_html=page, executed=executed)


_SENT: dict = {}
_SENT_LOCK = threading.Lock()  # jobs of one Dask worker run in threads


def _sent_code(lesson, hidden) -> frozenset:
    """The windows of everything the grader sends into this lesson's kernels (cached per lesson digest)."""
    from labkit.grader.sandboxed.probe import KERNEL_SIDE, secret_windows

    key = (lesson.stem, getattr(lesson, "digest", None))
    with _SENT_LOCK:
        if key not in _SENT:
            probes = [hidden.probe_source(ex) for ex in lesson.exercises if hidden.probe(ex) is not None]
            sent = {d for ex in lesson.exercises for d in hidden.uses(ex)}  # reference cells that go in
            trusted = [src for ex, (_names, src) in (lesson.trusted or {}).items() if ex in sent]
            support = (getattr(lesson, "support", None) or {}).values()  # labkit_hidden texts go in too
            _SENT[key] = secret_windows(KERNEL_SIDE, hidden.kernel_helpers, *probes, *trusted, *support)
        return _SENT[key]


def _alarm(handler, seconds: int):
    """SIGALRM after ``seconds`` in the main thread; elsewhere (a Dask worker thread) no alarm. Returns
    the function that cancels it."""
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
