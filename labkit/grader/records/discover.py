"""Finding submissions and naming their students; the run's seed.

Files and folders as given, zips as downloaded from an LMS, whose names give the student id
(:mod:`labkit.grader.records.lms`: Canvas's user id, Moodle's participant id); otherwise the id is the
file name's prefix before the lesson's stem, else the folder's name.
"""

from __future__ import annotations

import json
import logging
import re
import secrets
from dataclasses import dataclass
from pathlib import Path

from labkit import contract
from labkit.grader.records import lms, record
from labkit.registry import STEMS

log = logging.getLogger("labkit.grader")


@dataclass
class Submission:
    path: Path
    student: str


def student_id(path: Path) -> str:
    from_lms = lms.parse(path)
    if from_lms is not None:
        return from_lms.id
    name = path.stem
    for stem in STEMS:
        if stem in name:
            prefix = name.split(stem)[0].strip("_- .")
            name = prefix or path.resolve().parent.name
            break
    return re.sub(r"[^A-Za-z0-9._-]", "_", name)[:80] or "unknown"


def discover(paths: list[str], unpack_to: Path | None = None) -> list[Submission]:
    """The submissions under ``paths``; a ``.zip`` is unpacked into ``unpack_to`` (default: beside
    it). Of an LMS student's several files for one lesson only the latest is returned; the others
    are listed in grader.log."""
    found = []
    for p in map(Path, paths):
        if p.is_file() and p.suffix.lower() == ".zip":
            p = lms.unpack(p, unpack_to or p.parent)
        if p.is_dir():
            found += [f for f in sorted(p.rglob("*.ipynb")) if ".ipynb_checkpoints" not in f.parts]
        else:
            found.append(p)
    from_lms = [f for f in found if lms.parse(f) is not None]
    kept, superseded = lms.latest(from_lms, _lesson_of)
    for chosen, others in superseded:
        log.info(
            "%s / %s: graded the latest file %s; not graded: %s",
            student_id(chosen),
            _lesson_of(chosen),
            chosen.name,
            ", ".join(o.name for o in others),
        )
    lms_set = set(from_lms)
    found = [f for f in found if f not in lms_set] + kept
    subs, seen = [], {}
    for f in found:
        sid = student_id(f)
        n = seen[(sid, f.name)] = seen.get((sid, f.name), 0) + 1
        subs.append(Submission(f, sid if n == 1 else f"{sid}-{n}"))
    return subs


def _lesson_of(path: Path) -> str | None:
    """A file's lesson as grading will read it (metadata, else the uploaded file's name), for telling
    one student's files apart; None when neither says."""
    try:
        data = json.loads(Path(path).read_bytes()[: lms.MAX_MEMBER_BYTES])
        meta = data if isinstance(data, dict) and isinstance(data.get("metadata"), dict) else {}
    except (OSError, ValueError, RecursionError):
        meta = {}
    uploaded = lms.parse(path)
    return contract.lesson_of(meta, Path(uploaded.file) if uploaded else path)[0]


def run_seed(out: Path, seed: int | None) -> int:
    """The per-run seed of the probes' inputs: chosen once per output folder, so a resumed or repeated
    run in the same folder grades identically; ``--seed`` fixes it."""
    path = out / ".seed"
    if seed is None and path.exists():
        return int(path.read_text().strip())
    seed = secrets.randbelow(2**31) if seed is None else int(seed)
    record.atomic_write(path, str(seed))
    return seed
