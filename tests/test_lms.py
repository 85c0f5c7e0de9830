"""LMS downloads in, grades out (issue 13, item 2): Canvas zips and Moodle folders graded under the
LMS's student id, the latest of a student's files graded (the others in grader.log), and OUT/lms.csv
in each LMS's grade-import form."""

from __future__ import annotations

import csv
import io
import os
import zipfile
from pathlib import Path

import pytest
from conftest import TOY_LESSON, toy_solution, toy_student, with_cell, write

from labkit import contract
from labkit.grader.records import discover, lms


@pytest.mark.parametrize(
    "name, layout, sid, who, uploaded, late, n",
    [
        (
            "smithjane_12345_67890_01_l2_regularization.ipynb",
            "canvas",
            "12345",
            "smithjane",
            "01_l2_regularization.ipynb",
            False,
            0,
        ),
        (
            "smithjane_LATE_12345_67891_01_l2_regularization-2.ipynb",
            "canvas",
            "12345",
            "smithjane",
            "01_l2_regularization.ipynb",
            True,
            2,
        ),
        ("doejohn_777_888_my lab.ipynb", "canvas", "777", "doejohn", "my lab.ipynb", False, 0),
        ("Jane Smith_4242_assignsubmission_file_/lab1.ipynb", "moodle", "4242", "Jane Smith", "lab1.ipynb", False, 0),
        ("Jane Smith_4242_assignsubmission_file_lab1.ipynb", "moodle", "4242", "Jane Smith", "lab1.ipynb", False, 0),
    ],
)
def test_lms_names(name, layout, sid, who, uploaded, late, n):
    got = lms.parse(Path("download") / name)
    assert (got.layout, got.id, got.name, got.file, got.late, got.resubmission) == (layout, sid, who, uploaded, late, n)
    assert discover.student_id(Path("download") / name) == sid


@pytest.mark.parametrize(
    "name, sid", [("alice/01_l2_regularization.ipynb", "alice"), ("bob_01_l2_regularization.ipynb", "bob")]
)
def test_other_names_keep_their_ids(name, sid):
    assert lms.parse(Path(name)) is None and discover.student_id(Path(name)) == sid


def _nb_bytes(nb) -> bytes:
    return contract.dumps(nb).encode()


def test_canvas_zip_and_moodle_folder(tmp_path, toy_grade):
    wrong_add = with_cell(toy_solution(), "def add(a, b):\n    return a - b", replace="q2_add")
    canvas = tmp_path / "submissions.zip"
    with zipfile.ZipFile(canvas, "w") as z:
        z.writestr(f"smithjane_12345_67890_{TOY_LESSON}.ipynb", _nb_bytes(toy_student()))  # first try
        z.writestr(f"smithjane_12345_67890_{TOY_LESSON}-1.ipynb", _nb_bytes(toy_solution()))  # resubmitted
        z.writestr(f"doejohn_LATE_777_888_{TOY_LESSON}.ipynb", _nb_bytes(wrong_add))
        z.writestr("../evil.ipynb", _nb_bytes(toy_solution()))  # never extracted
    moodle = tmp_path / "moodle"
    older = write(toy_student(), moodle / "Ann Lee_4242_assignsubmission_file_" / "draft.ipynb")
    write(toy_solution(), moodle / "Ann Lee_4242_assignsubmission_file_" / "final.ipynb")  # names no lesson
    os.utime(older, (1_000_000, 1_000_000))
    rows, res = toy_grade([canvas, moodle])
    out = tmp_path / "out"

    assert set(rows) == {"12345", "777", "4242"}
    assert rows["12345"]["points"] == "3"  # the resubmission, not the first try
    assert rows["777"]["q1_square"] == "2" and rows["777"]["q2_add"] != "1" and rows["4242"]["points"] == "3"
    assert (out / "feedback" / "12345" / f"{TOY_LESSON}.html").exists()
    assert Path(res["12345"]["path"]).name == f"smithjane_12345_67890_{TOY_LESSON}-1.ipynb"
    assert not (tmp_path / "evil.ipynb").exists() and not list(out.rglob("evil.ipynb"))
    log = (out / "grader.log").read_text()
    assert (
        f"12345 / {TOY_LESSON}: graded the latest file smithjane_12345_67890_{TOY_LESSON}-1.ipynb; "
        f"not graded: smithjane_12345_67890_{TOY_LESSON}.ipynb" in log
    )
    assert f"4242 / {TOY_LESSON}: graded the latest file final.ipynb; not graded: draft.ipynb" in log

    canvas_rows = list(csv.DictReader(io.StringIO((out / "lms.csv").read_text())))
    assert list(canvas_rows[0]) == ["Student", "ID", "SIS User ID", "SIS Login ID", "Section", TOY_LESSON]
    assert [(r["ID"], r["Student"], r[TOY_LESSON]) for r in canvas_rows] == [
        ("777", "doejohn", rows["777"]["points"]),
        ("12345", "smithjane", "3"),
    ]
    moodle_rows = list(csv.DictReader(io.StringIO((out / "lms-moodle.csv").read_text())))
    assert list(moodle_rows[0])[:5] == ["Identifier", "Full name", "Grade", "Maximum Grade", "Last modified (grade)"]
    (m,) = moodle_rows
    assert (m["Identifier"], m["Full name"], m["Grade"], m["Maximum Grade"], m[TOY_LESSON]) == (
        "Participant 4242",
        "Ann Lee",
        "3",
        "3",
        "3",
    )
    assert m["Last modified (grade)"][:2] == "20"  # a date Moodle's worksheet upload can read

    rows2, _ = toy_grade([canvas, moodle])  # the zip is unpacked once; a re-run grades nothing again
    assert rows2 == rows
    assert len([p for p in (out / ".lms").iterdir() if p.is_dir()]) == 1
