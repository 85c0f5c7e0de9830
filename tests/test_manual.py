"""Written answers scored side by side (issue 13, item 1): OUT/answers/ pages, OUT/manual.csv, and
a re-run that merges the entered scores into grades.csv, results.json and the feedback page without
executing any notebook; bad rows refused with the row named and nothing written."""

from __future__ import annotations

import copy
import csv
import json
import re
import shutil
from pathlib import Path

import pytest
from conftest import TOY, TOY_LESSON, read_grades, toy_solution, toy_student, write

from labkit import contract
from labkit.grader import pipeline
from labkit.grader.records import answers
from labkit.grader.records.manual_scores import ManualError

ANSWER = "Squares are never negative: $x^2 \\geq 0$ for **every** real $x$, so the penalty only grows."


def _answered(text: str):
    nb = copy.deepcopy(toy_solution())
    for cell in nb.cells:
        if contract.meta(cell).get("answer") == "w1":
            cell.source = text
    return nb


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    """One real grading run of three submissions (the only one of this module that starts kernels)."""
    root = tmp_path_factory.mktemp("manual")
    subs = root / "subs"
    write(_answered(ANSWER), subs / "alice" / f"{TOY_LESSON}.ipynb")
    write(toy_student(), subs / "bob" / f"{TOY_LESSON}.ipynb")  # the placeholder: unanswered
    write(_answered("Because."), subs / "carol" / f"{TOY_LESSON}.ipynb")
    out = root / "out"
    pipeline.grade([str(subs)], out, seed=1234, root=TOY, progress=False)
    return subs, out


@pytest.fixture
def run(graded, tmp_path, monkeypatch):
    """A copy of the graded folder, and ``again(**kw)``: the same grade command, with starting a
    worker pool (hence any kernel) made an error."""
    subs, out = graded
    mine = tmp_path / "out"
    shutil.copytree(out, mine)

    def no_pool(*a, **k):
        raise AssertionError("a worker pool was started: a notebook would have been executed")

    monkeypatch.setattr(pipeline, "_pool", no_pool)

    def again(**kw):
        results = pipeline.grade([str(subs)], mine, seed=1234, root=TOY, progress=False, **kw)
        return read_grades(mine), {r["student"]: r for r in results}

    return mine, again


def _manual(out: Path) -> list[dict]:
    with open(out / "manual.csv", newline="") as f:
        return list(csv.DictReader(f))


def _fill(out: Path, scores: dict) -> None:
    rows = _manual(out)
    for row in rows:
        if row["student"] in scores:
            row["points"], row["comment"] = scores[row["student"]]
    with open(out / "manual.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def test_answers_pages_and_manual_csv(graded):
    _, out = graded
    rows = _manual(out)
    assert list(rows[0]) == ["student", "lesson", "question", "points", "max_points", "comment"]
    assert sorted(r["student"] for r in rows) == ["alice", "bob", "carol"]
    assert {(r["lesson"], r["question"], r["points"], r["max_points"]) for r in rows} == {(TOY_LESSON, "w1", "", "2")}
    page = (out / "answers" / TOY_LESSON / "w1.html").read_text()
    assert "Why?" in page and "Model answer" in page
    assert "<strong>every</strong>" in page and "<math" in page and "x^2 \\geq 0" in page  # Markdown and math
    assert page.count("No answer given.") == 1  # bob's placeholder
    order = re.findall(
        r'<article id="answer-\d+"><div class="labkit-answers-who">answer \d+ · <code>(\w+)</code>', page
    )
    assert order == [r["student"] for r in rows]  # the page and manual.csv in the same (shuffled) order
    for n, r in enumerate(rows, start=2):
        assert f'<code>{r["student"]}</code> <span class="labkit-muted">manual.csv line {n}' in page
    grades = read_grades(out)
    assert grades["alice"]["w1 (manual)"] == "" and grades["alice"]["max_points"] == "3"


def _record(student: str):
    from labkit.grader.records.results import Result, Scored, SubmissionStatus

    return Scored(Result(student, "L", "", student, None, SubmissionStatus.GRADED))


def test_order_is_seeded_and_stable():
    fake = [_record(f"s{i:02d}") for i in range(12)]
    first = [s.result.student for s in answers.order(7, "L", "w1", fake)]
    assert first == [s.result.student for s in answers.order(7, "L", "w1", list(reversed(fake)))]
    assert first != [s.result.student for s in answers.order(8, "L", "w1", fake)]
    assert first != sorted(first)
    grown = [s.result.student for s in answers.order(7, "L", "w1", fake + [_record("new")])]
    assert [s for s in grown if s != "new"] == first  # a late submission does not reshuffle the others


def test_filled_scores_merge_without_executing(run):
    out, again = run
    _fill(out, {"alice": ("1.5", "Right idea; say why it matters for λ."), "bob": ("0", "")})
    feedback_before = (out / "feedback" / "carol" / f"{TOY_LESSON}.html").read_bytes()
    rows, res = again()

    assert (rows["alice"]["points"], rows["alice"]["max_points"], rows["alice"]["w1 (manual)"]) == ("4.5", "5", "1.5")
    assert (rows["bob"]["points"], rows["bob"]["max_points"], rows["bob"]["w1 (manual)"]) == ("0", "5", "0")
    assert (rows["carol"]["points"], rows["carol"]["max_points"], rows["carol"]["w1 (manual)"]) == ("3", "3", "")
    gs = json.loads((out / "results" / "alice" / f"{TOY_LESSON}.json").read_text())
    assert gs["score"] == 4.5 and gs["max_score"] == 5
    w1 = next(t for t in gs["tests"] if t["name"].startswith("w1"))
    assert w1["score"] == 1.5 and w1["max_score"] == 2 and w1["output"] == "Right idea; say why it matters for λ."
    page = (out / "feedback" / "alice" / f"{TOY_LESSON}.html").read_text()
    assert "Score 1.5 / 2" in page and "Right idea; say why it matters for λ." in page
    assert "4.5 / 5" in page  # the page's total counts the scored question
    assert (out / "feedback" / "carol" / f"{TOY_LESSON}.html").read_bytes() == feedback_before  # nothing to merge
    assert res["alice"]["manual"]["w1"]["points"] == 1.5

    rows_csv = {r["student"]: r for r in _manual(out)}
    assert (rows_csv["alice"]["points"], rows_csv["alice"]["comment"]) == (
        "1.5",
        "Right idea; say why it matters for λ.",
    )
    text = (out / "manual.csv").read_text()
    again()  # a third run: the instructor's entries stay as they are, the totals are not counted twice
    assert (out / "manual.csv").read_text() == text
    assert read_grades(out)["alice"]["points"] == "4.5"

    _fill(out, {"alice": ("", "")})  # a score taken back: alice's totals return to the automatic ones
    rows, _ = again()
    assert (rows["alice"]["points"], rows["alice"]["max_points"], rows["alice"]["w1 (manual)"]) == ("3", "3", "")


def test_hidden_names(run):
    out, again = run
    again(hide_names=True)
    page = (out / "answers" / TOY_LESSON / "w1.html").read_text()
    assert "answer 1" in page and "manual.csv line 2" in page
    assert not any(name in page for name in ("alice", "bob", "carol"))


@pytest.mark.parametrize(
    "student, points, expected",
    [
        ("mallory", "1", "unknown student 'mallory'"),
        ("alice", "3", "points 3 are above the question's 2"),
        ("alice", "two", "points 'two' is not a number"),
        ("alice", "-1", "must be a number from 0 to 2"),
    ],
)
def test_bad_rows_are_refused_and_nothing_is_written(run, student, points, expected):
    out, again = run
    _fill(out, {"bob": ("1", "fine")})
    rows = _manual(out)
    line = 2 + next(i for i, r in enumerate(rows) if r["student"] == ("alice" if student == "mallory" else student))
    if student == "mallory":
        rows[line - 2]["student"] = "mallory"
    rows[line - 2]["points"] = points
    with open(out / "manual.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != "grader.log"}

    with pytest.raises(ManualError) as err:
        again()
    assert f"manual.csv line {line}" in str(err.value) and expected in str(err.value)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != "grader.log"} == before


def test_cli_names_the_bad_row(run, capsys):
    from labkit.cli import main

    out, _ = run
    _fill(out, {"carol": ("2.5", "")})
    subs = Path(json.loads(next((out / ".state").glob("*.json")).read_text())["path"]).parent.parent
    assert main(["grade", str(subs), "-o", str(out), "--root", str(TOY), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "manual.csv line" in err and "carol" in err and "above the question's 2" in err
