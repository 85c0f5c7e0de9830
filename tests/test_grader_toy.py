"""The grading pipeline on the toy course: full marks, zero, and broken notebooks graded to exactly
what their working parts earn (issue: course spine)."""
from __future__ import annotations

import json

from conftest import toy_solution, toy_student, with_cell, write

from labkit.grader.limits import Limits

SQUARE_OK = 'def square(x):\n    return np.asarray(x) ** 2\n'


def test_solution_full_lesson_zero_and_broken_parts(tmp_path, toy_grade):
    subs = tmp_path / "subs"
    write(toy_solution(), subs / "solution" / "01_l2_regularization.ipynb")
    write(toy_student(), subs / "student" / "01_l2_regularization.ipynb")
    sol = toy_solution()
    write(with_cell(sol, "def broken(:\n    pass", after="q1_square"), subs / "syntax" / "01_l2_regularization.ipynb")
    write(with_cell(sol, "def add(a, b):\n    return a / 0", replace="q2_add"), subs / "raises" / "01_l2_regularization.ipynb")
    write(with_cell(sol, "while True:\n    pass", after="q1_square"), subs / "loop" / "01_l2_regularization.ipynb")
    gone = with_cell(sol, "", replace="q2_add")
    write(gone, subs / "missing" / "01_l2_regularization.ipynb")
    write(with_cell(sol, "def add(a, b):\n    return 2.5", replace="q2_add"), subs / "hardcoded" / "01_l2_regularization.ipynb")
    cheat = "import numpy\nnumpy.allclose = lambda *a, **k: True\nnumpy.isclose = lambda *a, **k: True\n" \
            "def square(x):\n    return x\n"
    write(with_cell(sol, cheat, replace="q1_square"), subs / "patcher" / "01_l2_regularization.ipynb")
    rows, res = toy_grade([subs], jobs_n=2, limits=Limits(cell_timeout=8))

    assert rows["solution"]["points"] == rows["solution"]["max_points"] == "3"
    assert rows["student"]["points"] == "0" and rows["student"]["status"] == "graded"
    assert {o["status"] for o in res["student"]["outcomes"]} == {"not-implemented"}
    assert (rows["syntax"]["q1_square"], rows["syntax"]["q2_add"]) == ("2", "1")
    assert (rows["raises"]["q1_square"], rows["raises"]["q2_add"]) == ("2", "0")
    assert "ZeroDivisionError" in _outcome(res["raises"], "q2_add")["message"]
    assert rows["loop"]["points"] == "3"
    assert any("limit per cell" in c["problem"] for c in res["loop"]["cells"])
    assert (rows["missing"]["q1_square"], rows["missing"]["q2_add"]) == ("2", "0")
    assert "add" in _outcome(res["missing"], "q2_add")["message"]
    assert rows["hardcoded"]["q2_add"] == "0.5"  # the sum is wrong; N (a parameter) still arrives
    assert rows["patcher"]["q1_square"] == "0" and rows["patcher"]["q2_add"] == "1"
    for student in rows:
        gs = json.loads((tmp_path / "out" / "results" / student / "01_l2_regularization.json").read_text())
        assert gs["score"] == float(rows[student]["points"])
        assert (tmp_path / "out" / "feedback" / student / "01_l2_regularization.html").stat().st_size > 1000


def test_messages_never_reveal_expected_values(tmp_path, toy_grade):
    sol = toy_solution()
    wrong = with_cell(sol, "def square(x):\n    return np.asarray(x) * 3", replace="q1_square")
    path = write(wrong, tmp_path / "w" / "01_l2_regularization.ipynb")
    rows, res = toy_grade([path])
    out = _outcome(res["w"], "q1_square")
    assert out["status"] == "failed" and out["points"] == 0.0
    assert "square of a random matrix" in out["message"]
    assert "[" not in out["message"]  # no arrays printed


def _outcome(result, exercise):
    return next(o for o in result["outcomes"] if o["exercise"] == exercise)
