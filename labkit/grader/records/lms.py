"""LMS downloads in, grades out: Canvas and Moodle submission names, zips, and ``OUT/lms.csv``.

Student id per layout (the folder name under ``OUT/feedback/``, ``OUT/results/`` and the
``student`` column of ``grades.csv``):

* **Canvas** ("Download Submissions"): ``lastnamefirstname_USERID_SUBMISSIONID_file.ipynb``, with
  ``_LATE`` after the name for late work (``smithjane_LATE_…``) and ``-1``, ``-2`` before the
  extension for resubmissions. Student id: ``USERID``, the Canvas user id (the ``ID`` column of
  Canvas's gradebook CSV, the same in every assignment of the course).
* **Moodle** ("Download all submissions"): ``Full Name_ID_assignsubmission_file_/file.ipynb`` (one
  folder per participant), or ``Full Name_ID_assignsubmission_file_file.ipynb`` when downloaded
  without folders. Student id: ``ID``, Moodle's participant id (the ``Participant ID`` of the
  assignment's grading worksheet). Moodle numbers participants per assignment, so one student has a
  different id in each lesson's download.

When a student has several files for one lesson, the latest is graded: Canvas's highest
resubmission suffix (then the higher submission id), else the newest file; the others are listed
in ``grader.log``.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import os
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

CANVAS = re.compile(r"^(?P<name>[^_]+?)(?P<late>_LATE)?_(?P<id>\d+)_(?P<sub>\d+)_(?P<file>.+?)(?:-(?P<n>\d+))?$")
MOODLE = re.compile(r"^(?P<name>.+?)_(?P<id>\d+)_assignsubmission_file_(?P<file>.*)$")
MAX_MEMBER_BYTES = 200 * 2**20  # as the grader reads a notebook (pipeline._read)


@dataclass(frozen=True)
class LmsName:
    """What an LMS put in a submission's name."""

    layout: str  # "canvas" | "moodle"
    id: str  # the student id (Canvas user id, Moodle participant id)
    name: str  # the student's name as the LMS wrote it
    file: str  # the file name the student uploaded (resubmission suffix removed)
    late: bool = False
    resubmission: int = 0
    submission: int = 0

    def order(self) -> tuple:
        """Sort key of one student's files for a lesson: the last is the latest."""
        return (self.resubmission, self.submission)


def parse(path: Path) -> LmsName | None:
    """The LMS name of ``path`` (a Moodle folder counts), or None for any other file."""
    path = Path(path)
    m = CANVAS.match(path.stem)
    if m:
        return LmsName(
            "canvas", m["id"], m["name"], m["file"] + path.suffix, bool(m["late"]), int(m["n"] or 0), int(m["sub"])
        )
    for part, rest in ((path.parent.name, path.name), (path.name, None)):
        m = MOODLE.match(part)
        if m and (rest is not None or m["file"]):
            return LmsName("moodle", m["id"], m["name"].strip(), rest if rest is not None else m["file"])
    return None


def unpack(zip_path: Path, into: Path) -> Path:
    """The notebooks of an LMS zip, extracted once into ``into/<zip stem>-<content hash>/``; the folder.

    Only ``.ipynb`` members are written, each under its own (sanitised) relative path: no absolute
    paths, no ``..``, nothing over the grader's size limit. File times are kept (Moodle's zips carry
    the upload time), so "the latest file" means the same inside and outside the zip."""
    from labkit.registry import sha

    zip_path = Path(zip_path)
    with open(zip_path, "rb") as f:
        digest = sha(f.read())[:12]
    dest = Path(into) / f"{zip_path.stem}-{digest}"
    if (dest / ".complete").exists():
        return dest
    dest.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(zip_path) as z:
        for info in z.infolist():
            parts = [p for p in re.split(r"[\\/]+", info.filename) if p not in ("", ".")]
            if info.is_dir() or not parts or ".." in parts or not parts[-1].endswith(".ipynb"):
                continue
            if "__MACOSX" in parts or info.file_size > MAX_MEMBER_BYTES:
                continue
            target = dest.joinpath(*parts)
            target.parent.mkdir(parents=True, exist_ok=True)
            with z.open(info) as src:
                target.write_bytes(src.read(MAX_MEMBER_BYTES + 1)[:MAX_MEMBER_BYTES])
            stamp = dt.datetime(*info.date_time).timestamp()
            os.utime(target, (stamp, stamp))
    (dest / ".complete").write_text(str(zip_path))
    return dest


def latest(files: list[Path], lesson_of) -> tuple[list[Path], list[tuple[Path, list[Path]]]]:
    """LMS files, one per (student id, lesson): ``(kept, [(kept file, [superseded files])])``.
    ``lesson_of(path)`` names a file's lesson (None when unknown: such a file is kept alone)."""
    groups: dict[tuple, list] = {}
    for f in files:
        name = parse(f)
        stem = lesson_of(f)
        groups.setdefault((name.layout, name.id, stem or str(f)), []).append(f)
    kept, superseded = [], []
    for group in groups.values():
        group.sort(key=lambda f: (parse(f).order(), _mtime(f), f.name))
        kept.append(group[-1])
        if len(group) > 1:
            superseded.append((group[-1], group[:-1]))
    return sorted(kept), superseded


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError:
        return 0.0


# ------------------------------------------------------------------ grades out
CANVAS_COLUMNS = ["Student", "ID", "SIS User ID", "SIS Login ID", "Section"]
MOODLE_COLUMNS = ["Identifier", "Full name", "Grade", "Maximum Grade", "Last modified (grade)"]


def rows_by_layout(results: list) -> dict[str, dict]:
    """``{layout: {id: {"name", "lessons": {stem: (points, max_points)}}}}`` for every record
    (:class:`labkit.grader.records.results.Scored`: manual scores included) whose file came from an LMS download
    (others have no LMS id and stay out of lms.csv)."""
    table: dict[str, dict] = {}
    for s in sorted(results, key=lambda s: (s.result.student, s.result.lesson or "")):
        name = parse(Path(s.result.path or ""))
        if name is None or not s.result.lesson:
            continue
        row = table.setdefault(name.layout, {}).setdefault(name.id, {"name": name.name, "lessons": {}})
        row["lessons"][s.result.lesson] = (s.points, s.max_points)
    return table


def lms_csv(layout: str, rows: dict, lessons: list[str], when: str = "") -> str:
    """One LMS's grade import: identity columns, then one column per lesson (points, manual ones
    included once entered). See docs/instructor.md, "LMS downloads in, grades out", for why these columns.
    ``when``: Moodle's "Last modified (grade)" (its worksheet upload skips a row whose grade changed
    in Moodle after that time)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow((CANVAS_COLUMNS if layout == "canvas" else MOODLE_COLUMNS) + lessons)
    for sid, row in sorted(rows.items(), key=lambda kv: (len(kv[0]), kv[0])):
        got = row["lessons"]
        per_lesson = [f"{got[s][0]:g}" if s in got else "" for s in lessons]
        if layout == "canvas":
            w.writerow([row["name"], sid, "", "", ""] + per_lesson)
        else:  # a Moodle participant id belongs to one assignment, so one Grade per row
            points, top = got[sorted(got)[-1]]
            w.writerow([f"Participant {sid}", row["name"], f"{points:g}", f"{top:g}", when] + per_lesson)
    return buf.getvalue()


def write(out: Path, results: list, lessons: list[str]) -> list[Path]:
    """``OUT/lms.csv`` (and ``OUT/lms-moodle.csv`` when one run mixes Canvas and Moodle downloads);
    nothing when no submission came from an LMS. Returns the files written."""
    from labkit.grader.records.record import atomic_write

    table = rows_by_layout(results)
    when = dt.datetime.now().strftime("%Y-%m-%d %H:%M:%S")
    written = []
    for i, layout in enumerate(sorted(table, key=lambda k: k != "canvas")):
        path = out / ("lms.csv" if i == 0 else f"lms-{layout}.csv")
        atomic_write(path, lms_csv(layout, table[layout], lessons, when))
        written.append(path)
    return written
