"""OUT/summary.html, the instructor's class page (labkit.grader.records.class_page; issue 24 item 2): per lesson
the histograms of totals and exercise points, the checks failed most often with their share and an
example message, who was not graded or did not submit, and the grading time per submission — one
self-contained file, checked as text and in headless Chromium (as the reports are)."""

from __future__ import annotations

import base64
import io
import re
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import toy_solution, toy_student, with_cell, write
from PIL import Image
from test_report import colour_pixels, needs_chromium

from labkit.grader.records import class_page
from labkit.report import pdf as pdf_backend

L1, L2 = "01_l2_regularization", "02_imitation_walking"
BAR_RGB = (9, 105, 218)  # the totals histogram's colour (#0969da)


def check(what, passed, message=""):
    return {"what": what, "passed": passed, "message": message, "weight": 1.0, "central": False}


def state(student, lesson, status="graded", q1=2.0, q2=1.0, failed_q1=None, seconds=(3.0, 1.0), message=""):
    """A state record as ``labkit grade`` returns it (OUT/.state/<key>.json)."""
    outcomes = []
    if status == "graded":
        outcomes = [
            {
                "exercise": "q1_penalty",
                "max_points": 2.0,
                "points": q1,
                "message": "",
                "status": "passed" if q1 == 2.0 else "failed",
                "checks": [
                    check("penalty of one model", failed_q1 is None, failed_q1 or ""),
                    check("shape (K,)", True),
                ],
            },
            {
                "exercise": "q2_grad",
                "max_points": 1.0,
                "points": q2,
                "message": "",
                "status": "passed" if q2 == 1.0 else "not-implemented",
                "checks": [],
            },
        ]
    return {
        "student": student,
        "lesson": lesson,
        "path": f"/subs/{student}.ipynb",
        "key": f"{student}-{lesson}",
        "hash": "h",
        "notes": [],
        "exercises": {"q1_penalty": 2.0, "q2_grad": 1.0},
        "log": [],
        "outcomes": outcomes,
        "points": (q1 + q2) if status == "graded" else 0.0,
        "max_points": 3.0,
        "cells": [],
        "questions": [],
        "status": status,
        "message": message,
        "seconds": {"cells": seconds[0], "probes": seconds[1]} if seconds else {},
        "answers": {},
    }


def mixed_class() -> list[dict]:
    return [
        state("ada", L1),
        state("bob", L1, q1=1.0, failed_q1="model 2 (λ = 0.3): your value 0.12, expected 0.24"),
        state("cy", L1, q1=1.0, q2=0.0, failed_q1="model 0 (λ = 1.8): your value 2.0, expected 1.0"),
        state("dee", L1, status="timeout", seconds=None, message="the whole submission overran its time budget"),
        state("eve", L1, status="grader-error", seconds=(0.5, 0.0), message="the grading process failed (OSError)"),
        state("fay", L2),  # fay submitted lesson 02 only: "not submitted" for lesson 01
        state("gus", None, status="invalid-notebook", seconds=None, message="the file could not be read"),
    ]


def data_images(page: str) -> list[np.ndarray]:
    return [
        np.asarray(Image.open(io.BytesIO(base64.b64decode(m))).convert("RGB"))
        for m in re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", page)
    ]


def section(page: str, lesson: str) -> str:
    start = page.index(f"<section id='lesson-{lesson}'>")
    return page[start : page.index("</section>", start)]


def test_page_shows_the_class_per_lesson():
    page = class_page.render(mixed_class())
    one = section(page, L1)
    assert "5 submission(s), 3 graded; mean 2.00 / 3" in one
    # plots: per lesson the totals, the exercises' points, the grading times — real PNGs, inline
    assert len(re.findall(r"<img alt=", one)) == 3 and len(re.findall(r"<img alt=", page)) == 6
    images = data_images(page)
    assert len(images) == 6 and all(img.shape[1] > 300 and img.std() > 5 for img in images)
    # the check failed most often: its share of the submissions judged on it, an example, who
    row = one[one.index("penalty of one model") :]
    row = row[: row.index("</tr>")]
    assert "2 / 3" in row and "67%" in row and "your value 0.12, expected 0.24" in row and "bob, cy" in row
    assert "shape (K,)" not in one  # passed by all: not listed
    # exercise outcomes: q2 not implemented once
    q2 = one[one.index("<code>q2_grad</code>") :]
    assert re.match(r"<code>q2_grad</code></td><td class='num'>0.67 / 1</td>(<td class='num'>\d</td>){5}", q2)
    # not graded, not submitted: the statuses with the students and the message
    assert re.search(r"timeout</span></td><td class='num'>1</td><td>dee</td>", one)
    assert "grader-error" in one and "eve" in one and "(OSError)" in one
    assert re.search(r"not submitted</span></td><td class='num'>2</td><td>fay, gus</td>", one)
    # grading time per submission: every timed submission of the lesson, slowest first
    times = one[one.index("Grading time per submission") :]
    assert "median 4.0 s, slowest 4.0 s" in times and times.index("ada") < times.index("eve")
    assert "dee" not in times  # no timing recorded for the submission that overran
    # files of no known lesson are listed, not dropped
    assert "Files of no known lesson" in page and "the file could not be read" in page


def test_page_is_self_contained():
    page = class_page.render(mixed_class())
    assert "<script" not in page.lower() and "Content-Security-Policy" in page
    for url in re.findall(r"""(?:src|href)=['"]([^'"]*)['"]""", page):
        assert url.startswith(("data:", "#")), url
    assert "url(" not in page and "@import" not in page


def test_records_with_to_state_read_the_same():
    """The pipeline may hand over typed records (labkit.grader.records.results.Scored): read through to_state."""
    plain = class_page.render(mixed_class())
    typed = class_page.render([SimpleNamespace(to_state=lambda d=d: d) for d in mixed_class()])

    def strip(p):
        return re.sub(r"written \d{4}-\d\d-\d\d \d\d:\d\d", "", p)

    assert strip(plain) == strip(typed)


def test_notes_come_after_checks_that_cost_points():
    results = [state(f"s{k}", L1, q1=1.0, failed_q1="your value 1, expected 2") for k in range(2)]
    for r in results:
        r["outcomes"][0]["checks"].append({**check("a remark", False, "NOTE_MESSAGE"), "weight": 0.0})
    one = section(class_page.render(results * 2), L1)
    assert one.index("penalty of one model") < one.index("a remark") and "(a note: no points)" in one


def test_many_students_are_counted_not_all_named():
    results = [state(f"s{k:03d}", L1, q1=1.0, failed_q1=f"case {k}: your value 1, expected 2") for k in range(40)]
    one = section(class_page.render(results), L1)
    assert "40 / 40" in one and "100%" in one and "and 32 more" in one
    assert "case 0: your value 1, expected 2" in one  # the first student's message is the example


def test_a_broken_record_costs_only_the_page(tmp_path):
    assert class_page.write(tmp_path, [{"student": "x", "lesson": L1, "outcomes": "not a list"}]) is None
    assert not (tmp_path / "summary.html").exists()
    assert class_page.write(tmp_path, mixed_class()) == tmp_path / "summary.html"


@needs_chromium
def test_page_in_chromium(tmp_path):
    """What an instructor sees: the DOM loads with every section, and the screenshot shows the plots."""
    from test_report import chromium_dom

    path = class_page.write(tmp_path, mixed_class())
    dom = chromium_dom(path)
    assert "Class summary" in dom and "Checks failed most often" in dom and "not submitted" in dom
    shot = pdf_backend.screenshot(path, tmp_path / "shot.png", width=1100, height=1400)
    assert colour_pixels(shot, BAR_RGB, tol=30) > 2000  # the totals histogram's bars are drawn


@pytest.mark.slow
def test_labkit_grade_writes_the_class_page(tmp_path, toy_grade):
    """A real run on the toy course with mixed submissions writes OUT/summary.html from its results."""
    subs = tmp_path / "subs"
    sol = toy_solution()
    write(sol, subs / "solution" / "01_l2_regularization.ipynb")
    write(toy_student(), subs / "student" / "01_l2_regularization.ipynb")
    write(
        with_cell(sol, "def add(a, b):\n    return 2.5", replace="q2_add"),
        subs / "hardcoded" / "01_l2_regularization.ipynb",
    )
    (subs / "broken").mkdir()
    (subs / "broken" / "01_l2_regularization.ipynb").write_text("{ not a notebook")
    rows, res = toy_grade([subs])
    page = (tmp_path / "out" / "summary.html").read_text(encoding="utf-8")
    one = section(page, "01_l2_regularization")
    assert f"{len(res)} submission(s)" in page and "3 graded" in one
    assert "invalid-notebook" in page and "broken" in page
    failed = [c["what"] for o in res["hardcoded"]["outcomes"] for c in o["checks"] if not c["passed"]]
    assert failed and all(what in one for what in failed)
    assert "Grading time per submission" in one and len(data_images(page)) == 3
