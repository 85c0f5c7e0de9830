"""Step 1, load: bytes → a version-4 notebook and its lesson, or a clear status and zero points."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import nbformat

from labkit import contract

MAX_NOTEBOOK_BYTES = 100 * 2**20


@dataclass
class Loaded:
    nb: object | None
    lesson: str | None
    status: str           # "ok" or the reason nothing can be graded
    message: str          # for the student
    notes: list


def load(path: Path, raw: bytes, expected_lesson: str | None = None) -> Loaded:
    notes = []
    if len(raw) > MAX_NOTEBOOK_BYTES:
        return Loaded(None, expected_lesson, "invalid-notebook",
                      f"the file is {len(raw) / 2**20:.0f} MB, over the {MAX_NOTEBOOK_BYTES // 2**20} MB limit: "
                      "clear all outputs (Kernel → Restart & Clear Output), save, and resubmit", notes)
    if not raw.strip():
        return Loaded(None, expected_lesson, "invalid-notebook", "the file is empty: save the notebook in Jupyter "
                      "and submit the .ipynb file", notes)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        return Loaded(None, expected_lesson, "invalid-notebook", f"the file is not UTF-8 text (byte {exc.start}); "
                      "submit the .ipynb saved by Jupyter, not a copy edited elsewhere", notes)
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        where = f"line {exc.lineno}, column {exc.colno}" if hasattr(exc, "lineno") else "deeply nested"
        return Loaded(None, expected_lesson, "invalid-notebook", f"the file is not valid JSON ({where}); it may "
                      "be truncated. Open it in Jupyter, save it again, and resubmit", notes)
    if not isinstance(data, dict) or "cells" not in data and "worksheets" not in data:
        return Loaded(None, expected_lesson, "invalid-notebook", "the file is JSON but not a Jupyter notebook", notes)
    major = data.get("nbformat")
    try:
        nb = nbformat.reads(text, as_version=4)
        if major != 4:
            notes.append(f"converted from nbformat {major} to 4")
        nbformat.validate(nb)
    except Exception as exc:  # nbformat raises many types for malformed input
        return Loaded(None, expected_lesson, "invalid-notebook",
                      f"the notebook's structure is invalid ({type(exc).__name__}: {str(exc)[:200]}); "
                      "open it in Jupyter, save it again, and resubmit", notes)
    lesson, how = contract.lesson_of(nb, path)
    if how != "metadata":
        notes.append(f"lesson taken from {how}")
    if lesson is None:
        return Loaded(nb, None, "unknown-lesson", how, notes)
    if expected_lesson and lesson != expected_lesson:
        return Loaded(nb, lesson, "wrong-lesson", f"this is lesson {lesson}, submitted as {expected_lesson}", notes)
    return Loaded(nb, lesson, "ok", "", notes)
