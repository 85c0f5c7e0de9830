"""``labkit grade``: the declared pipeline, one submission at a time or N in parallel.

    1 load → 2 prepare → 3 execute → 4 probe → 5 judge → 6 record

This is the head process. It finds the submissions (:mod:`labkit.grader.discover`), peeks at each
one's JSON for its lesson (enough to key it for resume), loads each lesson's record once
(:mod:`labkit.registry`) and the reference evidence for the run's seed (:mod:`labkit.grader.reference`,
cached in ``OUT/.cache``), then sends plain-data jobs to worker processes (:mod:`labkit.grader.worker`):
1–5 run there, in :func:`labkit.grader.submission.grade_submission` (2–4 in :mod:`labkit.grader.evidence`
inside a sandboxed kernel, 5 in :mod:`labkit.grader.judge`). Only this process writes: 6, records,
feedback and grades.csv, each atomically (:mod:`labkit.grader.record`), the state file last. A killed
run resumes: submissions whose content hash is recorded are skipped.
"""
from __future__ import annotations

import logging
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from tqdm.auto import tqdm

import labkit
from labkit.grader import answers, discover, lms, manual_scores, record, reference, worker
from labkit.grader.limits import Limits
from labkit.grader.load import peek
from labkit.grader.submission import Graded, ungraded
from labkit.registry import Registry, course_root, sha

log = logging.getLogger("labkit.grader")


def grade(paths: list[str], out: Path, jobs_n: int = 1, seed: int | None = None, root: Path | None = None,
          limits: Limits | None = None, keep: bool = False, progress: bool = True,
          registry: Registry | None = None, dask: str | None = None, hide_names: bool = False) -> list[dict]:
    """Grade ``paths`` (files, folders, LMS zips) into ``out``; returns the state record of every submission.
    ``dask``: a Dask scheduler's address, or ``local:N``, to run the jobs on instead of ``jobs_n`` processes.
    Scores entered in ``OUT/manual.csv`` are merged (:mod:`labkit.grader.manual_scores`; a bad row raises
    ``ManualError`` before anything is written); ``hide_names``: the answers pages show no student ids."""
    registry = registry or Registry(Path(root or course_root()))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _log_to(out)
    _sweep_temp_files(out)
    limits = limits or Limits()
    seed = discover.run_seed(out, seed)
    states = record.load_states(out)
    todo, results, unread, found = [], {}, [], {}
    for sub in discover.discover(paths, out / ".lms"):
        raw = _read(sub.path)
        first = peek(sub.path, raw) if raw is not None else None
        stem = first.lesson if first else None
        ident = {"student": sub.student, "path": str(sub.path), "key": sha(sub.student, stem or sub.path.name),
                 "answers": answers.extract(first.data if first else None)}
        lesson = registry.find(stem)
        found.setdefault(sub.student, set()).update([stem] if stem else [])
        if first is None or first.status != "ok" or lesson is None:
            if first is None:
                g = ungraded(lesson, "invalid-notebook", "the file could not be read", stem)
            elif first.status != "ok":
                g = ungraded(lesson, first.status, first.message, stem, notes=first.notes)
            else:
                g = ungraded(None, "unknown-lesson", f"this notebook is lesson {stem}, which this course has no "
                             "grader for: submit the notebook of the assignment", stem, notes=first.notes)
            unread.append((g, ident))
            continue
        ident["hash"] = sha(raw, lesson.digest, seed, labkit.__version__)
        old = states.get(ident["key"])
        if old and old.get("hash") == ident["hash"]:
            results[ident["key"]] = old
            old["answers"] = ident["answers"]  # the same content (same hash): what the pages show
            continue
        todo.append((sub, lesson, ident))
    entries = manual_scores.read(out, registry, manual_scores.submitted_lessons(found, states))  # before any write
    for g, ident in unread:
        results[ident["key"]] = _record(out, g, ident, None)
    for key, st in states.items():  # keep results of earlier runs in this folder that this run did not touch
        results.setdefault(key, st)
    manual_scores.merge(out, results, entries, log)  # reused records: scores in, their files rewritten
    _write_csv(out, results, registry)
    if todo:
        mask = worker._mask(registry.root or Path(out), out)
        with _pool(jobs_n, dask, limits) as pool:
            refs = _references(pool, {lesson.stem: lesson for _, lesson, _ in todo}, seed, limits, out, mask, progress)
            futures = {pool.submit(worker.grade_job, _read(sub.path) or b"", lesson, seed, refs[lesson.stem], limits,
                                   mask, sub.path.name, sub.student, True): (lesson, ident)
                       for sub, lesson, ident in todo}
            bar = tqdm(total=len(futures), desc="grading", unit="nb", disable=not progress)
            for fut in as_completed(futures):
                lesson, ident = futures.pop(fut)
                try:
                    g = fut.result()
                except Exception as exc:  # the worker process itself died
                    g = ungraded(lesson, "grader-error", f"the grading process failed ({type(exc).__name__})")
                r = results[ident["key"]] = _record(out, g, ident, ident["hash"], keep, entries)
                _log_submission(r)
                _write_csv(out, results, registry)
                bar.set_postfix_str(f"{r['student']}: {r['points']:g}/{r['max_points']:g}")
                bar.update()
            bar.close()
    _written_answers(out, results, registry, seed, entries, hide_names)
    return sorted(results.values(), key=lambda r: (r["student"], r["lesson"] or ""))


def _pool(jobs_n: int, dask: str | None, limits: Limits):
    """Where the jobs run: ``jobs_n`` spawned worker processes, or a Dask cluster
    (:mod:`labkit.grader.dask_backend`); either way an executor of the same two jobs."""
    if dask:
        from labkit.grader import dask_backend

        return dask_backend.pool(dask, limits)
    ctx = mp.get_context("spawn")
    return ProcessPoolExecutor(max_workers=max(1, jobs_n), mp_context=ctx, initializer=worker.init,
                               initargs=(ctx.Value("i", 0),))


def _record(out: Path, g: Graded, ident: dict, hash: str | None, keep: bool = False, entries=None) -> dict:
    """Write one submission's files (state last: the resume commit point); its state record. The
    executed notebook is kept in OUT/.executed for merging manual scores into the feedback later."""
    r = g.state(ident["student"], ident["path"], ident["key"], hash)
    r["answers"] = ident.get("answers") or {}
    if keep and g.executed is not None:
        record.atomic_write(out / "executed" / r["student"] / f"{r['lesson']}.ipynb", g.executed)
    if g.executed is not None:
        manual_scores.keep_executed(out, r["key"], g.executed)
    page = g.feedback_html
    if manual_scores.apply(r, entries or {}):  # scores already entered (e.g. kept across a resubmission)
        page = manual_scores.feedback(out, r) or page
    record.write_outputs(out, r, page)
    return r


def _written_answers(out: Path, results: dict, registry: Registry, seed: int, entries: dict,
                     hide_names: bool) -> None:
    """OUT/manual.csv, OUT/answers/ and OUT/lms.csv, from the records once every score is merged."""
    rows = sorted(results.values(), key=lambda r: (r["student"], r["lesson"] or ""))
    for r in rows:
        registry.find(r.get("lesson"))  # records of earlier runs: their lessons' questions too
    lessons = registry.loaded()
    lines = manual_scores.write(out, rows, lessons, entries, seed)
    answers.write_pages(out, rows, lessons, seed, lines, hide_names)
    lms.write(out, rows, [lesson.stem for lesson in lessons])
    from labkit.grader import class_page  # OUT/summary.html: the instructor's class page (issue 24)
    class_page.write(out, rows)


def _read(path: Path) -> bytes | None:
    try:
        with open(path, "rb") as f:
            return f.read(200 * 2**20)
    except OSError:
        return None


def _references(pool, lessons: dict, seed: int, limits: Limits, out: Path, mask: list, progress: bool = True) -> dict:
    """The solution notebook's evidence per lesson for this seed, cached in OUT/.cache."""
    refs, futures = {}, {}
    for stem, lesson in sorted(lessons.items()):
        path = reference.cache_path(out, lesson, seed)
        refs[stem] = reference.read(path, lesson, seed)
        if refs[stem] is None:
            futures[pool.submit(worker.reference_job, lesson, seed, limits, mask)] = (lesson, path)
    for fut in tqdm(as_completed(futures), total=len(futures), desc="reference runs", disable=not (futures and progress)):
        lesson, path = futures[fut]
        refs[lesson.stem] = fut.result()  # a broken solution is the instructor's problem: let it raise
        reference.write(path, lesson, seed, refs[lesson.stem])
    return refs


def _write_csv(out: Path, results: dict, registry: Registry) -> None:
    lessons = registry.loaded()
    ex_cols, q_cols = [], []
    for lesson in lessons:
        ex_cols += list(lesson.exercises)
        q_cols += [name if len(lessons) == 1 else f"{lesson.short}_{name}" for name, _ in lesson.questions]
    rows = list(results.values())
    e2, _ = record.columns(rows)
    ex_cols += [e for e in e2 if e not in ex_cols]
    record.write_csv(out, rows, ex_cols, q_cols)


def _log_submission(r: dict) -> None:
    """The instructor-side facts a worker gathered (cells, probes, kernel deaths, phases) into grader.log."""
    facts = r.get("log") or []
    level = logging.WARNING if r.get("status") != "graded" else logging.INFO
    log.log(level, "%s / %s: %s, %g/%g", r.get("student"), r.get("lesson"), r.get("status"), r.get("points", 0),
            r.get("max_points", 0))
    for line in facts:
        log.log(level, "  %s / %s: %s", r.get("student"), r.get("lesson"), line)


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
