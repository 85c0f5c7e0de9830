"""Step 1, load: bytes → a version-4 notebook and its lesson, or a clear status and zero points.

:func:`peek` is the head process's cheap first look (size, text, JSON, the lesson's name), enough to
key a submission for resume; :func:`load` (the same checks, then nbformat's parse and validation)
runs once per submission, in the process that grades it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from labkit import contract
from labkit.grader.records.results import SubmissionStatus

MAX_NOTEBOOK_BYTES = 100 * 2**20


@dataclass
class Loaded:
    nb: object | None
    lesson: str | None
    status: SubmissionStatus | None  # None: readable; else why nothing can be graded
    message: str  # for the student
    notes: list = field(default_factory=list)
    data: dict | None = None  # the parsed JSON (peek only)

    @property
    def ok(self) -> bool:
        return self.status is None


def peek(path: Path, raw: bytes) -> Loaded:
    """Everything :func:`load` checks short of nbformat: ``ok`` with the lesson, else ``status``
    unknown-lesson, or invalid-notebook with the student's message. ``nb`` stays None."""

    def bad(message: str) -> Loaded:
        return Loaded(None, contract.lesson_of({}, path)[0], SubmissionStatus.INVALID_NOTEBOOK, message)

    if len(raw) > MAX_NOTEBOOK_BYTES:
        return bad(
            f"the file is {len(raw) / 2**20:.0f} MB, over the {MAX_NOTEBOOK_BYTES // 2**20} MB limit: "
            "clear all outputs (Kernel → Restart & Clear Output), save, and resubmit"
        )
    if not raw.strip():
        return bad("the file is empty: save the notebook in Jupyter and submit the .ipynb file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        return bad(
            f"the file is not UTF-8 text (byte {exc.start}); submit the .ipynb saved by Jupyter, not a "
            "copy edited elsewhere"
        )
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        where = f"line {exc.lineno}, column {exc.colno}" if hasattr(exc, "lineno") else "deeply nested"
        return bad(
            f"the file is not valid JSON ({where}); it may be truncated. Open it in Jupyter, save it "
            "again, and resubmit"
        )
    if not isinstance(data, dict) or "cells" not in data and "worksheets" not in data:
        return bad("the file is JSON but not a Jupyter notebook")
    notes = [] if data.get("nbformat") == 4 else [f"converted from nbformat {data.get('nbformat')} to 4"]
    lesson, how = contract.lesson_of(data if isinstance(data.get("metadata"), dict) else {}, path)
    if how != "metadata":
        notes.append(f"lesson taken from {how}")
    if lesson is None:
        return Loaded(None, None, SubmissionStatus.UNKNOWN_LESSON, how, notes, data)
    return Loaded(None, lesson, None, "", notes, data)


def load(path: Path, raw: bytes) -> Loaded:
    first = peek(path, raw)
    if not first.ok:
        return first
    import nbformat
    from nbformat.reader import get_version

    try:  # nbformat.reads without parsing the JSON a second time
        major, minor = get_version(first.data)
        nb = nbformat.convert(nbformat.versions[major].to_notebook_json(first.data, minor=minor), 4)
        nbformat.validate(nb)
    except Exception as exc:  # nbformat raises many types for malformed input
        return Loaded(
            None,
            first.lesson,
            SubmissionStatus.INVALID_NOTEBOOK,
            f"the notebook's structure is invalid ({type(exc).__name__}: {str(exc)[:200]}); "
            "open it in Jupyter, save it again, and resubmit",
            first.notes,
        )
    return Loaded(nb, first.lesson, None, "", first.notes)
