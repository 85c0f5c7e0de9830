"""``labkit mutants`` (issue 25). Every lesson's fixed mutant sample (``labkit mutants NN --sample 1
--seed 0``) is graded in its group's course run (tests/course_run.py): no mutant of one exercise docks
another (a cascade is a grader bug; judged under the run seed, the extra seeds redraw only the mutated
exercise), and each lesson's killed share stays at or above FLOORS, measured on the same sample
(probably-equivalent mutants are not separated out here, so the floors count them as survivors). One
small end-to-end run of the command's own pipeline (grading, equivalence re-collection, report) on
lesson 01."""

from __future__ import annotations

import pytest
from conftest import REPO
from course_run import by_lesson, lessons

from labkit import contract
from labkit.mutants.run import classify, run, table

pytestmark = [pytest.mark.slow]  # the sample tests in their lesson's xdist_group (course_run.by_lesson)
FLOORS = {  # lesson -> killed / graded of its CI sample, as measured (docs/mutants.md); a new lesson: all of it
    "01_l2_regularization": 1 / 1,
    "02_imitation_walking": 1 / 1,
    "03_maze_dqn": 1 / 1,
    "04_mbrl_dagger": 1 / 1,
    "05_gan": 1 / 1,
    "06_word2vec": 1 / 1,
}


@pytest.mark.parametrize("lesson", [by_lesson(s) for s in lessons()])
def test_mutant_sample_is_caught_without_cascades(lesson, course_run):
    course_run = course_run(lesson)
    made = course_run.mutants[lesson]
    points = {e.name: e.points for e in contract.exercises(contract.read(REPO / "solutions" / f"{lesson}.ipynb"))}
    results = classify(made, course_run.out, points)
    assert len(made) >= 1 and not [r for r in results if r.verdict == "not-graded"], "every mutant is graded"
    for sid, m in made.items():  # no cascade (the extra seeds redraw only the mutated exercise)
        for seed, outs in course_run.outcomes_by_seed(sid, lesson).items():
            docked = {
                o["exercise"]: o["points"]
                for o in outs
                if o["exercise"] != m.exercise and o["points"] < o["max_points"]
            }
            assert not docked, f"seed {seed}: a mutant of {m.exercise} ({m.what}) docked {docked}"
    killed = sum(r.verdict == "killed" for r in results)
    print(
        f"{lesson}: {killed}/{len(results)} of the CI mutant sample killed; "
        + "; ".join(f"{r.student} {r.verdict}" for r in results)
    )
    floor = FLOORS.get(lesson, 1.0)
    assert killed / len(results) >= floor - 1e-9, (
        f"{lesson}: {killed}/{len(results)} killed, below the recorded {floor:.2f}: "
        + "; ".join(f"{r.mutant.what} {r.verdict}" for r in results)
    )


def test_mutants_command_grades_classifies_and_reports(tmp_path):
    data = run("01_l2_regularization", tmp_path / "mutants", jobs=2, seed=0, root=REPO, progress=False, sample=1)
    assert data["counted"] + sum(t["equivalent"] for t in data["table"]) == len(data["mutants"]) == 1
    assert not data["cascades"] and data["killed"] == data["counted"], data["mutants"]
    assert {t["exercise"] for t in data["table"]} == set(
        contract.LESSONS
        and [e.name for e in contract.exercises(contract.read(REPO / "solutions" / "01_l2_regularization.ipynb"))]
    )
    text = (tmp_path / "mutants" / "mutants.md").read_text()
    assert text.startswith("# Mutants of 01_l2_regularization") and "| exercise | made |" in text
    assert table([], ["q1_l2_penalty"])[0]["share_killed"] is None
