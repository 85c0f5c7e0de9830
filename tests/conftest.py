"""Shared fixtures: the toy course, notebook builders, and a grading helper."""

from __future__ import annotations

import copy
import csv
import os
import sys
import tempfile
from pathlib import Path

import nbformat
import pytest

from labkit import contract

REPO = Path(__file__).resolve().parent.parent
TOY = Path(__file__).resolve().parent / "toycourse"
TOY_LESSON = "01_l2_regularization"
# the reference cache every grading run of this test session shares (xdist workers too: one run's uid), never the
# developer's own ~/.cache/labkit (labkit.grader.judging.reference.shared_path)
os.environ.setdefault(
    "LABKIT_CACHE",
    str(Path(tempfile.gettempdir()) / f"labkit-tests-{os.environ.get('PYTEST_XDIST_TESTRUNUID') or os.getpid()}"),
)
# the hidden side's library (tests/autograder/labkit_hidden), for the tests of its cases and audits
sys.path.insert(0, str(REPO / "tests" / "autograder"))


def require(available: bool, reason: str) -> None:
    """A test's system prerequisite (a browser, poppler, Xvfb): skip with the reason on a developer's
    machine, fail in CI (``CI=true``), where tools/install.sh has installed them all."""
    if available:
        return
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail(f"CI must have it: {reason}")
    pytest.skip(reason)


def toy_solution():
    return contract.read(TOY / "solutions" / f"{TOY_LESSON}.ipynb")


def toy_student():
    return contract.to_student(toy_solution())


def with_cell(nb, source: str, after: str | None = None, replace: str | None = None):
    """A copy of nb with a code cell inserted after the exercise ``after`` (or replacing ``replace``'s code)."""
    nb = copy.deepcopy(nb)
    idx = {e.name: e.index for e in contract.exercises(nb)}
    if replace:
        nb.cells[idx[replace]].source = source
        return nb
    at = idx[after] + 1 if after else len(nb.cells)
    nb.cells.insert(at, nbformat.v4.new_code_cell(source))
    return nb


def write(nb, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(contract.dumps(nb), encoding="utf-8")
    return path


def read_grades(out: Path) -> dict[str, dict]:
    with open(out / "grades.csv") as f:
        return {r["student"]: r for r in csv.DictReader(f)}


@pytest.fixture
def toy_grade(tmp_path):
    """grade(paths, **kw) on the toy course into tmp_path/out; returns (rows by student, results)."""
    from labkit.grader.pipeline import grade

    def run(paths, out=None, **kw):
        out = out or tmp_path / "out"
        kw.setdefault("seed", 1234)
        results = grade([str(p) for p in paths], out, root=TOY, progress=False, **kw)
        return read_grades(out), {r["student"]: r for r in results}

    return run


@pytest.fixture(scope="session")
def course_run(tmp_path_factory):
    """lesson -> the grading run of its group (tests/course_run.py): solutions, student versions, mistake
    variants and mutant samples of that group's lessons under three seeds, graded once per session. Under
    xdist each worker grades only the group its tests belong to (``by_lesson``'s xdist_group), with -j 1."""
    from course_run import grade_course, group_of, groups

    runs = {}

    def of(lesson: str):
        group = group_of(lesson)
        if group not in runs:
            jobs = 1 if os.environ.get("PYTEST_XDIST_WORKER") else 2
            runs[group] = grade_course(tmp_path_factory.mktemp(group), groups()[group], jobs)
        return runs[group]

    return of
