"""``labkit grade``: the declared pipeline. :data:`STAGES` is the whole run, one small function per stage,
in the order they run; read this file top to bottom.

One submission's path: :func:`discover` finds the file and peeks at it for its lesson and content hash;
:func:`resume` skips it when that hash is recorded already; :func:`grade_jobs` sends it as a
:class:`labkit.grader.records.results.Job` to a backend (the ``-j`` process pool, :mod:`labkit.grader.backends.pool`,
or a Dask cluster, :mod:`labkit.grader.backends.dask_cluster`), whose worker runs the one job function
(:func:`labkit.grader.job.run` → :func:`labkit.grader.submission.grade_submission`: load → prepare →
execute → probe in a sandboxed kernel, :mod:`labkit.grader.sandboxed.evidence`; judge,
:mod:`labkit.grader.judging.judge`; score, :mod:`labkit.grader.judging.score`) and sends back a
:class:`~labkit.grader.records.results.Graded`;
:func:`record` turns it into the submission's :class:`~labkit.grader.records.results.Result`, merges the manual
scores on top (:mod:`labkit.grader.records.manual_scores`) and writes its feedback page, results.json and state
file (:mod:`labkit.grader.records.record`), then grades.csv is rewritten. Only this (head) process writes, every
file atomically, the state file last: a killed run resumes with nothing lost.
"""

from __future__ import annotations

import logging
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, field, replace
from pathlib import Path

from tqdm.auto import tqdm

import labkit
from labkit.grader.backends import pool
from labkit.grader.judging import reference
from labkit.grader.records import answers, lms, manual_scores
from labkit.grader.records import discover as finding
from labkit.grader.records import record as files
from labkit.grader.records.lessons import Registry
from labkit.grader.records.results import Graded, Job, Result, Scored, SubmissionStatus
from labkit.grader.sandboxed.limits import Limits, measured_from
from labkit.grader.sandboxed.load import peek
from labkit.grader.submission import ungraded
from labkit.registry import course_root, sha

log = logging.getLogger("labkit.grader")


@dataclass(frozen=True)
class Found:
    """A submission as the head first sees it: who, which file, its lesson, its resume key and hash."""

    student: str
    path: Path
    stem: str | None  # the lesson the file says it is (metadata, else its name)
    key: str
    answers: dict
    lesson: object = None  # the lesson's record; None when the file cannot be graded
    hash: str | None = None  # content + lesson + seed + labkit: equal hash, same grades
    unreadable: Graded | None = None  # why it cannot be graded (zero points), when it cannot


@dataclass
class Run:
    """One ``labkit grade`` run: its settings, and what the stages hand on to each other."""

    paths: list
    out: Path
    registry: Registry
    limits: Limits
    seed: int | None = None
    jobs_n: int = 1
    dask: str | None = None
    keep: bool = False
    progress: bool = True
    hide_names: bool = False
    also_seeds: tuple = ()  # further run seeds the probes are redrawn and judged under
    also_only: object = None  # (student, lesson) -> exercises those seeds redraw; None: all
    pages: object = None  # (student, lesson) -> whether to write its feedback page; None: every page
    experiments: object = None  # (student, lesson) -> True: run every cell of it (no experiment left out)
    seed_fixed: bool = False  # --seed given: a reference that loses points refuses, no redraw
    earlier: dict = field(default_factory=dict)  # key -> Scored: state records of earlier runs in OUT
    found: list = field(default_factory=list)  # Found, in discovery order
    todo: list = field(default_factory=list)  # Found still to grade
    entries: dict = field(default_factory=dict)  # the rows of OUT/manual.csv (manual_scores.Entry)
    records: dict = field(default_factory=dict)  # key -> Scored: what the files are written from

    def sorted(self) -> list[Scored]:
        return sorted(self.records.values(), key=lambda s: (s.result.student, s.result.lesson or ""))


# ------------------------------------------------------------------------------ the stages, in order
def open_output(run: Run) -> None:
    """OUT, this run's grader.log, what a killed write left behind swept, the run's seed, earlier records."""
    run.out.mkdir(parents=True, exist_ok=True)
    _log_to(run.out)
    _sweep_temp_files(run.out)
    run.seed_fixed = run.seed is not None
    run.seed = finding.run_seed(run.out, run.seed)
    run.earlier = files.load_states(run.out)


def discover(run: Run) -> None:
    """The submissions under the paths (:mod:`labkit.grader.records.discover`), each peeked at for its lesson."""
    for sub in finding.discover(run.paths, run.out / ".lms"):
        raw = _read(sub.path)
        first = peek(sub.path, raw) if raw is not None else None
        stem = first.lesson if first else None
        lesson = run.registry.find(stem)
        found = Found(
            sub.student,
            sub.path,
            stem,
            sha(sub.student, stem or sub.path.name),
            answers.extract(first.data if first else None),
            lesson,
        )
        if first is None:
            found = _unreadable(
                found, ungraded(lesson, SubmissionStatus.INVALID_NOTEBOOK, "the file could not be read", stem)
            )
        elif not first.ok:
            found = _unreadable(found, ungraded(lesson, first.status, first.message, stem, notes=first.notes))
        elif lesson is None:
            found = _unreadable(
                found,
                ungraded(
                    None,
                    SubmissionStatus.UNKNOWN_LESSON,
                    f"this notebook is lesson "
                    f"{stem}, which this course has no grader for: submit the notebook "
                    "of the assignment",
                    stem,
                    notes=first.notes,
                ),
            )
        else:
            found = replace(
                found,
                hash=sha(
                    raw, lesson.digest, run.seed, labkit.__version__, *run.also_seeds, *(_also_only(run, found) or ())
                ),
            )
        run.found.append(found)


def resume(run: Run) -> None:
    """Submissions whose content hash is recorded keep their record (their answers as read now); the rest
    are to grade."""
    for f in run.found:
        if f.unreadable is not None:
            continue
        old = run.earlier.get(f.key)
        if old is not None and old.result.hash == f.hash:
            run.records[f.key] = old.with_answers(f.answers)
        else:
            run.todo.append(f)


def read_manual_scores(run: Run) -> None:
    """OUT/manual.csv, every row checked before anything is written (a bad row raises ``ManualError``)."""
    found: dict = {}
    for f in run.found:
        found.setdefault(f.student, set()).update([f.stem] if f.stem else [])
    run.entries = manual_scores.read(run.out, run.registry, manual_scores.submitted_lessons(found, run.earlier))


def record_unreadable(run: Run) -> None:
    """Files that cannot be graded: zero points with the reason, recorded at once (never resumed)."""
    for f in run.found:
        if f.unreadable is not None:
            run.records[f.key] = record(run, f, f.unreadable, hash=None, entries={})


def merge_manual_scores(run: Run) -> None:
    """Earlier records join this run's; the scores entered in manual.csv are merged into the reused ones
    (their files rewritten where the merged view changed); grades.csv."""
    for key, s in run.earlier.items():
        run.records.setdefault(key, s)
    manual_scores.merge(run.out, run.records, run.entries, log)
    _write_csv(run)


def grade_jobs(run: Run) -> None:
    """The jobs on the backend; each answer recorded (manual scores merged) the moment it arrives. A lesson's
    jobs are sent as soon as its reference evidence is there (cached in OUT/.cache, else one reference
    run of the solution for every seed), so the pool never waits for the slowest lesson's reference."""
    if not run.todo:
        return
    from labkit.grader.sandboxed.which_labkit import check_same_labkit

    check_same_labkit()  # the kernels must import the labkit this grader runs (a clear refusal, not a broken reference)
    mask = pool._mask(run.registry.root or run.out, run.out)
    with _pool(run) as backend:
        lessons = {f.lesson.stem: f.lesson for f in run.todo}
        refs = {stem: _cached_references(run, lesson) for stem, lesson in lessons.items()}
        waiting, jobs = (
            {},
            {},
        )  # reference future -> (lesson, its seeds, the solution's own submission); grading -> Found
        for stem, lesson in sorted(lessons.items()):
            missing = [s for s in (run.seed, *run.also_seeds) if refs[stem].get(s) is None]
            if missing:
                job = reference.job(lesson, missing[0], run.limits, mask, tuple(missing[1:]), redraw=not run.seed_fixed)
                same = (
                    _solution_submitted(run, lesson, job.solution) if len(missing) == 1 + len(run.also_seeds) else None
                )
                if same is not None:  # the solution's bytes, submitted: its reference run grades it too
                    job = replace(job, submission=_job(run, same, {}, mask), limits=_limits(run, same))
                waiting[backend.run(job)] = (lesson, missing, same, job.limits)
        bar = tqdm(total=len(run.todo), desc="grading", unit="nb", disable=not run.progress)
        for stem in lessons:
            if stem not in {w[0].stem for w in waiting.values()}:
                jobs.update(_send(run, backend, stem, refs[stem], mask))
        try:
            while waiting or jobs:
                done, _ = wait([*waiting, *jobs], return_when=FIRST_COMPLETED)
                for fut in done:
                    if fut in waiting:
                        lesson, seeds, same, ref_limits = waiting.pop(fut)
                        answer = fut.result()  # a broken solution raises
                        if same is not None:
                            answer, graded = answer
                            _record_answer(run, same, _Done(graded), bar)
                        refs[lesson.stem].update(_new_references(run, lesson, seeds, answer, ref_limits))
                        bar.set_postfix_str(f"reference {lesson.stem} ready")
                        jobs.update(
                            _send(
                                run,
                                backend,
                                lesson.stem,
                                refs[lesson.stem],
                                mask,
                                skip=() if same is None else (same.key,),
                            )
                        )
                    else:
                        _record_answer(run, jobs.pop(fut), fut, bar)
        except BaseException:
            for fut in [*waiting, *jobs]:
                fut.cancel()
            raise
        finally:
            bar.close()


def write_pages(run: Run) -> None:
    """OUT/manual.csv, OUT/answers/ and OUT/lms.csv, from the records once every score is merged."""
    rows = run.sorted()
    for s in rows:
        run.registry.find(s.result.lesson)  # records of earlier runs: their lessons' questions too
    lessons = run.registry.loaded()
    lines = manual_scores.write(run.out, rows, lessons, run.entries, run.seed)
    answers.write_pages(run.out, rows, lessons, run.seed, lines, run.hide_names)
    lms.write(run.out, rows, [lesson.stem for lesson in lessons])
    from labkit.grader.records import class_page  # OUT/summary.html: the instructor's class page (issue 24)

    class_page.write(run.out, rows)
    if run.also_seeds:  # OUT/seeds.csv: does any exercise's score move with the grader's draws?
        from labkit.grader.records import seeds

        seeds.write(run.out, rows, run.seed, run.also_seeds)


STAGES = [
    open_output,
    discover,
    resume,
    read_manual_scores,
    record_unreadable,
    merge_manual_scores,
    grade_jobs,
    write_pages,
]


def grade_records(
    paths: list[str],
    out: Path,
    jobs_n: int = 1,
    seed: int | None = None,
    root: Path | None = None,
    limits: Limits | None = None,
    keep: bool = False,
    progress: bool = True,
    registry: Registry | None = None,
    dask: str | None = None,
    hide_names: bool = False,
    also_seeds=(),
    also_only=None,
    pages=None,
    experiments=None,
) -> list[Scored]:
    """Grade ``paths`` (files, folders, LMS zips) into ``out``: every stage of :data:`STAGES` in turn.
    ``dask``: a Dask scheduler's address, or ``local:N``, to run the jobs on instead of ``jobs_n`` processes;
    ``keep``: executed notebooks in OUT/executed; ``hide_names``: the answers pages show no student ids;
    ``also_seeds``: further run seeds each notebook's probes are redrawn and judged under, in the same
    executed kernel (OUT/seeds.csv: the points per exercise under each seed; grades.csv is the run seed's);
    ``also_only``: (student, lesson) -> the exercises those seeds redraw, None for all (the course's own
    tests redraw only the exercise a planted mistake edits, to keep CI's time); ``pages``: (student, lesson) ->
    whether to render its feedback page, None for all (the tests render none for planted mistakes);
    ``experiments``: (student, lesson) -> True to run every cell of it, experiments included (the tests'
    solutions, whose executed notebooks become reports).
    Returns every submission's record, manual scores merged, sorted by student and lesson."""
    run = Run(
        list(paths),
        Path(out),
        registry or Registry(Path(root or course_root())),
        limits or Limits(),
        seed,
        jobs_n,
        dask,
        keep,
        progress,
        hide_names,
        tuple(int(s) for s in also_seeds if int(s) != seed),
        also_only,
        pages,
        experiments,
    )
    for stage in STAGES:
        stage(run)
    return run.sorted()


def grade(paths: list[str], out: Path, *args, **kw) -> list[dict]:
    """:func:`grade_records` (same arguments), each record as its JSON state (what ``OUT/.state`` holds)."""
    return [s.to_state() for s in grade_records(paths, out, *args, **kw)]


# ------------------------------------------------------------------------------ what the stages share
def record(run: Run, f: Found, g: Graded, hash: str | None, entries: dict) -> Scored:
    """One submission's record and files (state last: the resume commit point). The executed notebook is
    kept in OUT/.executed so manual scores can be merged into the feedback page later."""
    s = Scored(Result.of(g, f.student, str(f.path), f.key, hash, f.answers))
    if run.keep and g.executed is not None:
        files.atomic_write(run.out / "executed" / f.student / f"{s.result.lesson}.ipynb", g.executed)
    if g.executed is not None:
        manual_scores.keep_executed(run.out, f.key, g.executed)
    page = g.feedback_html
    merged = manual_scores.apply(s, entries)  # scores already entered (e.g. kept across a resubmission)
    if manual_scores.changed(s, merged):
        page = manual_scores.feedback(run.out, merged) or page
    files.write_outputs(run.out, merged, page)
    return merged


def _unreadable(f: Found, g: Graded) -> Found:
    return replace(f, unreadable=g)


def _pool(run: Run):
    """Where the jobs run: ``jobs_n`` spawned worker processes, or a Dask cluster; either way
    ``run(job)`` gives a future of the job's answer."""
    if run.dask:
        from labkit.grader.backends import dask_cluster as dask_backend

        return dask_backend.pool(run.dask, run.limits)
    return pool.ProcessPool(run.jobs_n)


def _cached_references(run: Run, lesson) -> dict:
    """seed -> the solution's evidence for the run seed and each extra seed, those cached in OUT/.cache or the
    user's cache folder (:func:`labkit.grader.judging.reference.cached`)."""
    found = {s: reference.cached(run.out, lesson, s, run.limits) for s in (run.seed, *run.also_seeds)}
    # evidence with redrawn exercises was computed where redrawing was allowed; a fixed seed must refuse instead
    return {s: ev for s, ev in found.items() if ev is not None and not (run.seed_fixed and reference.draws_of(ev))}


def _new_references(run: Run, lesson, seeds: list, answer: dict, limits) -> dict:
    """A reference job's answer for ``seeds`` as seed -> evidence (asked for one seed, the answer is its
    evidence), each cached in OUT/.cache and the user's cache folder under the ``limits`` it ran with."""
    by_seed = answer if len(seeds) > 1 else {seeds[0]: answer}
    for s in seeds:
        reference.store(run.out, lesson, s, by_seed[s], limits)
        for ex, draw in reference.draws_of(by_seed[s]).items():
            log.warning(
                "%s %s: the reference would lose points on the first draw of its inputs under seed %s; "
                "every submission is probed and judged on draw %s (the inputs of '%s#%s')",
                lesson.stem,
                ex,
                s,
                draw,
                ex,
                draw,
            )
    return by_seed


def _job(run: Run, f: Found, refs: dict, mask: list) -> Job:
    """The grading job of ``f`` (``refs``: seed -> reference evidence; empty for the reference run's own submission)."""
    return Job(
        _read(f.path) or b"",
        f.lesson,
        run.seed,
        refs.get(run.seed, {}),
        _limits(run, f, refs.get(run.seed)),
        tuple(mask),
        f.path.name,
        f.student,
        True,
        tuple((s, refs.get(s, {})) for s in run.also_seeds),
        _also_only(run, f),
        run.pages is None or bool(run.pages(f.student, f.stem)),
    )


def _send(run: Run, backend, stem: str, refs: dict, mask: list, skip=()) -> dict:
    """Grading future -> Found, for every submission of lesson ``stem`` (its reference evidence in ``refs``), less
    those in ``skip`` (graded by the reference run itself)."""
    return {backend.run(_job(run, f, refs, mask)): f for f in run.todo if f.lesson.stem == stem and f.key not in skip}


def _solution_submitted(run: Run, lesson, solution: bytes) -> Found | None:
    """The first submission of ``lesson`` whose bytes are its solution's (redrawn under every extra seed), if any."""
    for f in run.todo:
        if f.lesson.stem == lesson.stem and _also_only(run, f) is None and _read(f.path) == solution:
            return f
    return None


class _Done:
    """An answer already at hand, read as a future's (``_record_answer``)."""

    def __init__(self, value):
        self.value = value

    def result(self):
        return self.value


def _record_answer(run: Run, f: Found, fut, bar) -> None:
    try:
        g = fut.result()
    except Exception as exc:  # the worker process itself died
        g = ungraded(f.lesson, SubmissionStatus.GRADER_ERROR, f"the grading process failed ({type(exc).__name__})")
    s = run.records[f.key] = record(run, f, g, f.hash, run.entries)
    _log_submission(s)
    _write_csv(run)
    bar.set_postfix_str(f"{s.result.student}: {s.points:g}/{s.max_points:g}")
    bar.update()


def _limits(run: Run, f: Found, ref: dict | None = None):
    """The run's limits for ``f``, every cell run where ``experiments`` asks for it, each cell's time limit
    measured from the reference's run of it (``ref``: its evidence; limits.py's TIME_FACTOR)."""
    wanted = run.experiments is not None and bool(run.experiments(f.student, f.stem))
    limits = replace(run.limits, experiments=True) if wanted else run.limits
    return measured_from(limits, reference.cell_seconds(ref))


def _also_only(run: Run, f: Found) -> tuple | None:
    """The exercises of ``f`` the extra seeds redraw (``also_only``), None for all."""
    if not run.also_seeds or run.also_only is None:
        return None
    chosen = run.also_only(f.student, f.stem)
    return None if chosen is None else tuple(chosen)


def _write_csv(run: Run) -> None:
    lessons = run.registry.loaded()
    ex_cols, q_cols = [], []
    for lesson in lessons:
        ex_cols += list(lesson.exercises)
        q_cols += [name if len(lessons) == 1 else f"{lesson.short}_{name}" for name, _ in lesson.questions]
    rows = list(run.records.values())
    e2, _ = files.columns(rows)
    ex_cols += [e for e in e2 if e not in ex_cols]
    files.write_csv(run.out, rows, ex_cols, q_cols)


def _log_submission(s: Scored) -> None:
    """The instructor-side facts a worker gathered (cells, probes, kernel deaths, phases) into grader.log."""
    r = s.result
    level = logging.WARNING if r.status != SubmissionStatus.GRADED else logging.INFO
    log.log(level, "%s / %s: %s, %g/%g", r.student, r.lesson, r.status.value, s.points, s.max_points)
    for line in r.log:
        log.log(level, "  %s / %s: %s", r.student, r.lesson, line)


def _read(path: Path) -> bytes | None:
    try:
        with open(path, "rb") as f:
            return f.read(200 * 2**20)
    except OSError:
        return None


def _sweep_temp_files(out: Path) -> None:
    """Remove what an atomic write cut short by ``kill -9`` left behind (``.NAME.*.tmp``)."""
    for p in out.rglob(".*.tmp"):
        if p.is_file():
            p.unlink(missing_ok=True)


def _log_to(out: Path) -> None:
    for h in list(log.handlers):  # one log file: this run's
        log.removeHandler(h)
        h.close()
    handler = logging.FileHandler(out / "grader.log")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
