"""Classic student mistakes (tests/mistakes/lessonNN.py), graded in the one course run
(tests/course_run.py: -j 2, three run seeds): under EVERY seed a broken exercise keeps at most half its
points and its message names the case; every other exercise keeps full marks; the public check flags
the mistake where the suite says it should. Prints the share of each lesson's suite that its public
checks catch. A verdict must not depend on the grader's draws: the seeds only redraw the probes (of the
exercises the mistake edits; the no-cascade rule is judged under the run seed)."""

from __future__ import annotations

import pytest
from course_run import by_lesson, lessons
from mistakes.make import student_of, suites

from labkit.author import flagged

pytestmark = [pytest.mark.slow]  # each test in its lesson's xdist_group (course_run.by_lesson)
ALL = [(lesson, m) for lesson, ms in suites().items() if lesson in lessons() for m in ms]


def _id(item):
    lesson, m = item
    return student_of(lesson, m)


@pytest.fixture(scope="module")
def caught(course_run):
    """lesson -> {student: whether the public check of every broken exercise shows a ✗} (printed per lesson)."""
    found = {}

    def of(lesson: str) -> dict:
        if lesson not in found:
            run = course_run(lesson)
            found[lesson] = {
                sid: _public_catches(run.out / "executed" / sid / f"{lesson}.ipynb", m.broken)
                for sid, (les, m) in run.mistakes.items()
                if les == lesson
            }
            print(f"public checks catch {sum(found[lesson].values())}/{len(found[lesson])} of {lesson}'s mistakes")
        return found[lesson]

    return of


_public_catches = flagged  # True when the check("…") cell of every broken exercise shows a ✗


@pytest.mark.parametrize("item", [by_lesson(item[0], item) for item in ALL], ids=_id)
def test_mistake_costs_only_its_exercise(item, course_run, caught):
    lesson, m = item
    sid = _id(item)
    course_run, caught = course_run(lesson), caught(lesson)
    row = course_run.rows[(sid, lesson)]
    assert row["status"] == "graded", course_run.states[(sid, lesson)].get("message")
    runs = course_run.outcomes_by_seed(sid, lesson)
    assert sorted(runs) == sorted(course_run.seeds), f"graded under seeds {sorted(runs)}, not {course_run.seeds}"
    for seed, outs in runs.items():
        for o in outs:
            ex, at = o["exercise"], f"seed {seed}: {o['exercise']}"
            if ex in m.expect:
                assert o["points"] == m.expect[ex], (at, o)
            elif ex in m.broken:
                assert o["points"] <= o["max_points"] / 2, f"{at} kept {o['points']}/{o['max_points']}: {o['message']}"
                for word in m.case:
                    assert word.lower() in o["message"].lower(), (
                        f"{at}: the message does not name {word!r}: {o['message']}"
                    )
            else:
                assert o["points"] == o["max_points"], f"cascade ({at}): correct {ex} lost points: {o['message']}"
    if m.public:
        assert caught[sid], f"the public check of {m.broken} does not flag this mistake"


@pytest.mark.parametrize("lesson", [by_lesson(s) for s in lessons() if s in suites()])
def test_public_checks_flag_nine_in_ten_mistakes_of_each_lesson(lesson, course_run, caught):
    """``check()`` flags at least 90 % of each lesson's classic mistakes before submission (the correct
    rewrites, expected at full marks, left out)."""
    run, found = course_run(lesson), caught(lesson)
    ids = [sid for sid, (les, _) in run.mistakes.items() if les == lesson]
    broken = [sid for sid in ids if not _correct(run, sid)]
    flagged = sum(found[sid] for sid in broken)
    missed = [s for s in broken if not found[s]]
    assert not broken or flagged >= 0.9 * len(broken), f"{flagged}/{len(broken)}: missed {missed}"


def _correct(course_run, sid) -> bool:
    """A correct rewrite: every exercise it edits is expected at full marks."""
    lesson, m = course_run.mistakes[sid]
    full = {o["exercise"]: o["max_points"] for o in course_run.states[(sid, lesson)]["outcomes"]}
    return all(m.expect.get(ex) == full.get(ex) for ex in m.broken)
