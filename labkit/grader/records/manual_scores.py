"""Scores of written questions, entered by hand in ``OUT/manual.csv`` and merged on a re-run.

``labkit grade`` writes ``manual.csv`` (``student, lesson, question, points, max_points, comment``),
one row per submission × written question, in the order of the answers pages
(:mod:`labkit.grader.records.answers`). The instructor fills ``points`` (and ``comment``) and runs the same
command again. Then, before anything is written, every row is checked (:func:`read`): a known
student with a submission of that lesson, a question of that lesson, points a number from 0 to the
question's points. A bad row stops the run with an error naming its line (:class:`ManualError`).
Good rows are a layer on top of each automatic result, never written into it (:func:`apply`
computes the merged view, :class:`labkit.grader.records.results.Scored`):

* ``manual``: ``{question: ManualScore(points, max_points, comment)}`` of the entered rows;
* ``points``/``max_points``: the automatic totals plus the entered questions' points and maxima — a
  question counts towards ``max_points`` once it is scored. (The state file keeps the automatic totals
  under ``auto``.)

Records whose merged view changed get their results.json, feedback page and state rewritten
(:func:`refresh`); the feedback page is re-rendered from the executed notebook the head keeps in
``OUT/.executed/`` — no notebook is executed again. Rows left blank stay blank; a re-run rewrites
``manual.csv`` with every entered value kept and rows added for new submissions.
"""

from __future__ import annotations

import csv
import gzip
import io
import math
from dataclasses import dataclass
from pathlib import Path

from labkit.grader.records import answers, record
from labkit.grader.records.results import ManualScore, Scored, SubmissionStatus, frozen_map

COLUMNS = ["student", "lesson", "question", "points", "max_points", "comment"]


class ManualError(ValueError):
    """A row of manual.csv that cannot be merged; the message names the line and what to fix."""


@dataclass(frozen=True)
class Entry:
    points: float | None  # None: not scored yet (a comment alone is kept, not merged)
    comment: str
    line: int


def read(out: Path, registry, submitted: dict) -> dict:
    """The rows of ``OUT/manual.csv`` (none when it does not exist): ``{(student, lesson, question):
    Entry}``. ``submitted``: student -> the lessons they submitted. Raises :class:`ManualError` on the first bad row."""
    path = Path(out) / "manual.csv"
    if not path.exists():
        return {}
    text = path.read_text(encoding="utf-8-sig")  # a spreadsheet may add a BOM
    first = text.split("\n", 1)[0]
    delimiter = ";" if first.count(";") > first.count(",") else ","  # a spreadsheet in a comma-decimal locale
    rows = csv.DictReader(io.StringIO(text), delimiter=delimiter)
    missing = [c for c in COLUMNS if c not in (rows.fieldnames or [])]
    if missing:
        raise ManualError(
            f"{path}: the header lacks {', '.join(missing)} (expected {', '.join(COLUMNS)}); "
            "fix it or delete the file to have it written again"
        )
    entries = {}
    for line, row in enumerate(rows, start=2):
        if not any((v or "").strip() for v in row.values() if isinstance(v, str)):
            continue  # a blank line a spreadsheet left
        key, entry = _check(path, line, row, registry, submitted, delimiter)
        if key in entries and (entries[key].points, entries[key].comment) != (entry.points, entry.comment):
            raise ManualError(
                f"{path} line {line}: {key[0]} / {key[1]} / {key[2]} is also on line "
                f"{entries[key].line}; keep one of the two rows"
            )
        entries[key] = entry
    return entries


def _check(path, line, row, registry, submitted, delimiter):
    student, lesson, question = ((row.get(c) or "").strip() for c in ("student", "lesson", "question"))
    where = f"{path} line {line} ({student or '?'} / {lesson or '?'} / {question or '?'})"
    if student not in submitted:
        raise ManualError(
            f"{where}: unknown student {student!r}: no submission of this run or of earlier runs "
            "in this folder has that id"
        )
    record_ = registry.find(lesson)
    if record_ is None:
        raise ManualError(f"{where}: unknown lesson {lesson!r}")
    if lesson not in submitted[student]:
        raise ManualError(f"{where}: {student} has no submission of {lesson}")
    top = dict(record_.questions).get(question)
    if top is None:
        names = ", ".join(n for n, _ in record_.questions) or "none"
        raise ManualError(f"{where}: {lesson} has no written question {question!r} (its questions: {names})")
    raw = (row.get("points") or "").strip()
    comment = (row.get("comment") or "").strip()
    if not raw:
        return (student, lesson, question), Entry(None, comment, line)
    try:
        points = float(raw.replace(",", ".") if delimiter == ";" else raw)
    except ValueError:
        raise ManualError(f"{where}: points {raw!r} is not a number") from None
    if not math.isfinite(points) or points < 0:
        raise ManualError(f"{where}: points {raw!r} must be a number from 0 to {top:g}")
    if points > top:
        raise ManualError(f"{where}: points {points:g} are above the question's {top:g}")
    return (student, lesson, question), Entry(points, comment, line)


def submitted_lessons(found: dict, states: dict) -> dict:
    """student -> lessons submitted, from this run's submissions (``found``) and the state records."""
    out = {s: set(lessons) for s, lessons in found.items()}
    for st in states.values():
        out.setdefault(st.result.student, set()).update([st.result.lesson] if st.result.lesson else [])
    return out


def apply(s: Scored, entries: dict) -> Scored:
    """The merged view of ``s``'s automatic result and the scores entered for its student and lesson
    (a new record; ``s`` is unchanged). A record once merged keeps its (possibly empty) layer."""
    r = s.result
    layer = {}
    for q in r.questions:
        e = entries.get((r.student, r.lesson, q.name))
        if e is not None and e.points is not None:
            layer[q.name] = ManualScore(e.points, float(q.points), e.comment)
    return Scored(r, frozen_map(layer) if layer or s.manual is not None else None)


def changed(before: Scored, after: Scored) -> bool:
    """Whether the merge changed what the files show (scores, totals)."""
    return (dict(before.manual or {}), before.points, before.max_points) != (
        dict(after.manual or {}),
        after.points,
        after.max_points,
    )


def executed_path(out: Path, key: str) -> Path:
    return Path(out) / ".executed" / f"{key}.ipynb.gz"


def keep_executed(out: Path, key: str, executed: str) -> None:
    """The executed notebook the feedback page is rendered from, so scores can be merged later."""
    record.atomic_write(executed_path(out, key), gzip.compress(executed.encode("utf-8"), 6))


def feedback(out: Path, s: Scored) -> str | None:
    """The feedback page of ``s`` rendered again from its executed notebook; None if none is kept."""
    path = executed_path(out, s.result.key)
    if not path.exists():
        return None
    import nbformat

    from labkit.grader.records.feedback_page import feedback_html

    return feedback_html(nbformat.reads(gzip.decompress(path.read_bytes()).decode("utf-8"), as_version=4), s)


def refresh(out: Path, s: Scored, log=None) -> None:
    """Rewrite ``s``'s results.json, feedback page (when it has one) and state after a merge."""
    page = feedback(out, s)
    if page is None and s.result.status == SubmissionStatus.GRADED and log is not None:
        log.warning(
            "%s / %s: feedback page not updated with the manual scores (no executed notebook kept in "
            "OUT/.executed; delete its OUT/.state file to grade it again)",
            s.result.student,
            s.result.lesson,
        )
    record.write_outputs(out, s, page)


def merge(out: Path, results: dict, entries: dict, log=None) -> int:
    """Replace each record of ``results`` (key -> :class:`Scored`) by its merged view; :func:`refresh` the
    files of those that changed. How many changed."""
    n = 0
    for key, s in list(results.items()):
        if not s.result.lesson:
            continue
        merged = apply(s, entries)
        if changed(s, merged):
            results[key] = merged
            refresh(out, merged, log)
            n += 1
    return n


def rows(results: list[Scored], lessons: list, entries: dict, seed: int) -> list[list[str]]:
    """manual.csv's rows: per lesson and question, every submission in the answers pages' order, with
    what was entered (scores, and comments alone) kept."""
    table = []
    for lesson in lessons:
        for question, top in lesson.questions:
            for s in answers.order(seed, lesson.stem, question, results):
                e = entries.get((s.result.student, lesson.stem, question))
                points = "" if e is None or e.points is None else f"{e.points:g}"
                table.append([s.result.student, lesson.stem, question, points, f"{top:g}", e.comment if e else ""])
    return table


def write(out: Path, results: list[Scored], lessons: list, entries: dict, seed: int) -> dict:
    """``OUT/manual.csv`` (rewritten only when its content changes); returns (student, lesson,
    question) -> its line, for the answers pages."""
    table = rows(results, lessons, entries, seed)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    w.writerows(table)
    path = Path(out) / "manual.csv"
    old = path.read_text(encoding="utf-8-sig") if path.exists() else None
    if table and buf.getvalue() != old:
        record.atomic_write(path, buf.getvalue())
    return {(row[0], row[1], row[2]): n for n, row in enumerate(table, start=2)}


def summary(results: list[Scored]) -> dict:
    """Counts for the end-of-run line: written answers, and how many of them are scored."""
    total = sum(len(s.result.questions) for s in results if s.result.lesson)
    scored = sum(len(s.manual or {}) for s in results)
    return {"answers": total, "scored": scored}
