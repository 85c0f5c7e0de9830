"""Step 6, record: grades.csv, Gradescope results.json, feedback HTML — all written atomically."""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path

from labkit.grader.records.results import ExerciseStatus, Scored

FIXED = ["student", "lesson", "points", "max_points", "status"]


def atomic_write(path: Path, data: str | bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def gradescope(s: Scored) -> dict:
    """The Gradescope results.json of one submission (``OUT/results/<student>/<lesson>.json``)."""
    r = s.result
    tests = [
        {
            "name": o.exercise,
            "score": o.points,
            "max_score": o.max_points,
            "status": "passed" if o.status == ExerciseStatus.PASSED else "failed",
            "output": f"[{o.status}] {o.message}",
            "visibility": "visible",
        }
        for o in r.outcomes
    ]
    manual = s.manual or {}  # scores entered in manual.csv (labkit.grader.records.manual_scores)
    tests += [
        {
            "name": f"{q.name} (written, graded by hand)",
            "score": manual[q.name].points if q.name in manual else 0,
            "max_score": q.points,
            "output": (manual[q.name].comment or "scored by your instructor")
            if q.name in manual
            else "graded by your instructor",
            "visibility": "visible",
        }
        for q in r.questions
    ]
    lines = [r.message] if r.message else []
    lines += [f"cell {c.index}: {c.problem}" for c in r.cells]
    # which draw of each exercise's inputs was judged (0 = the run seed's first; a redraw where the reference
    # itself would have lost points on the first: labkit.grader.judging.reference.compute)
    extra = {"draws": {o.exercise: int(r.draws.get(o.exercise, 0)) for o in r.outcomes}}
    return {
        "score": s.points,
        "max_score": s.max_points,
        "output": "\n".join(lines),
        "tests": tests,
        "visibility": "visible",
        "stdout_visibility": "hidden",
        "extra_data": extra,
    }


def columns(results: list[Scored]) -> tuple[list[str], list[str]]:
    ex, qs = [], []
    for s in results:
        ex += [o.exercise for o in s.result.outcomes if o.exercise not in ex]
        qs += [q.name for q in s.result.questions if q.name not in qs]
    return ex, qs


def grades_csv(results: list[Scored], exercise_columns: list[str], question_columns: list[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(FIXED + exercise_columns + [f"{q} (manual)" for q in question_columns])
    for s in sorted(results, key=lambda s: (s.result.student, s.result.lesson or "")):
        r = s.result
        got = {o.exercise: o.points for o in r.outcomes}
        manual = {k: m.points for q, m in (s.manual or {}).items() for k in (q, f"{r.short}_{q}")}  # "01_w1"
        w.writerow(
            [r.student, r.lesson or "", f"{s.points:g}", f"{s.max_points:g}", r.status.value]
            + [f"{got[e]:g}" if e in got else "" for e in exercise_columns]
            + [f"{manual[q]:g}" if q in manual else "" for q in question_columns]
        )
    return buf.getvalue()


def write_outputs(out: Path, s: Scored, feedback_html: str | None) -> None:
    """Per-submission files; the state file is written last — it is the resume commit point."""
    student, lesson, key = s.result.student, s.result.lesson or "unknown", s.result.key
    if feedback_html is not None:
        atomic_write(out / "feedback" / student / f"{lesson}.html", feedback_html)
    atomic_write(out / "results" / student / f"{lesson}.json", json.dumps(gradescope(s), indent=2))
    atomic_write(out / ".state" / f"{key}.json", json.dumps(s.to_state()))


def load_states(out: Path) -> dict[str, Scored]:
    """The state records of earlier runs in ``out`` (resume), by key."""
    states = {}
    for p in sorted((out / ".state").glob("*.json")):
        try:
            s = Scored.from_state(json.loads(p.read_text()))
            states[s.result.key] = s
        except (ValueError, KeyError, TypeError, OSError):
            continue  # a torn file cannot exist (atomic writes), but never trust disk blindly
    return states


def write_csv(out: Path, results: list[Scored], exercise_columns: list[str], question_columns: list[str]) -> None:
    atomic_write(out / "grades.csv", grades_csv(results, exercise_columns, question_columns))
