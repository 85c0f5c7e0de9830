"""Every finished lesson, graded for real: the solution earns full marks, the student version zero
with every exercise not-implemented and no grader error (grading-mode budgets)."""
from __future__ import annotations

import pytest
from conftest import REPO, read_grades

from labkit import contract
from labkit.grader.pipeline import grade

LESSONS = [s for s in contract.LESSONS if (REPO / "solutions" / f"{s}.ipynb").exists()]


@pytest.mark.slow
@pytest.mark.parametrize("lesson", LESSONS)
def test_solution_full_marks_lesson_zero(lesson, tmp_path):
    out = tmp_path / "out"
    results = grade([str(REPO / "solutions" / f"{lesson}.ipynb"), str(REPO / "lessons" / f"{lesson}.ipynb")],
                    out, jobs_n=2, seed=7, root=REPO, progress=False, keep=True)
    rows = read_grades(out)
    by = {r["student"]: r for r in results}
    sol, les = rows["solutions"], rows["lessons"]
    assert sol["status"] == "graded" and float(sol["max_points"]) > 0
    failing = [o for o in by["solutions"]["outcomes"] if o["status"] != "passed"]
    assert not failing, failing
    assert sol["points"] == sol["max_points"]
    assert les["status"] == "graded" and float(les["points"]) == 0
    assert {o["status"] for o in by["lessons"]["outcomes"]} == {"not-implemented"}, by["lessons"]["outcomes"]
    assert not by["solutions"]["cells"], by["solutions"]["cells"]
    for student in ("solutions", "lessons"):
        assert (out / "results" / student / f"{lesson}.json").exists()
        assert (out / "feedback" / student / f"{lesson}.html").stat().st_size > 10_000
