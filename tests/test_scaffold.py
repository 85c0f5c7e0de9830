"""``labkit new NN_name`` (issue 37): a lesson that releases and grades from the start, found by the registry
without a table to edit. Written into a scratch course folder here; the same lesson graded in the real course
(solution full marks, student version 0, its mistakes, its mutant sample, its report) is the measurement in
docs/authoring.md."""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest
from conftest import REPO

from labkit import contract, registry
from labkit.scaffold import new


@pytest.fixture
def course(tmp_path):
    for folder in ("solutions", "lessons", "labkit/selfcheck", "tests/autograder", "tests/mistakes"):
        (tmp_path / folder).mkdir(parents=True)
    (tmp_path / "README.md").write_text("| lesson | what | seed |\n|---|---|---|\n| `01_x` | x | y |\n")
    yield tmp_path
    registry.refresh()  # back to the real course's lessons


def _exec(source: str) -> dict:
    ns = {"np": np}
    exec(compile(source, "<cell>", "exec"), ns)
    return ns


def test_new_writes_a_lesson_the_contract_and_the_kit_accept(course):
    written = new("97_moving_things", course, "Moving things")
    assert "97_moving_things" in registry.STEMS  # found by its notebook: no table to edit
    nb = contract.read(course / "solutions" / "97_moving_things.ipynb")
    assert contract.lint(nb) == [] and (course / "lessons" / "97_moving_things.ipynb").exists()
    assert "| `97_moving_things` | Moving things" in (course / "README.md").read_text()
    assert {p.name for p in written} >= {"97_moving_things.ipynb", "lesson97.py", "97_moving_things.py"}
    ex = contract.exercises(nb)[0]
    rules = contract.card_rules(nb.cells[ex.index].source)
    assert set(rules) == {"start", "recursion", "empty"} and ex.name in contract.hint_cells(nb)
    # the hidden side: its probe and judge on the solution pass every check, each naming a card rule
    spec = importlib.util.spec_from_file_location("hidden97", course / "tests" / "autograder" / "97_moving_things.py")
    hidden = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hidden)
    ns = _exec(nb.cells[ex.index].source)
    got = hidden.averages_of_random_series(ns, np.random.default_rng(3))
    checks = hidden.averages_match(got, got, None)
    assert all(c.passed for c in checks) and {c.rule for c in checks} == set(rules)
    # the mistakes file: its bug breaks the recursion rule, its rewrite keeps every check
    sys.path.insert(0, str(REPO / "tests"))
    from mistakes.spec import apply

    spec = importlib.util.spec_from_file_location("mistakes97", course / "tests" / "mistakes" / "lesson97.py")
    mistakes = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mistakes)
    for m in mistakes.MISTAKES:
        variant = apply(nb, m)
        mine = hidden.averages_of_random_series(_exec(variant.cells[ex.index].source), np.random.default_rng(3))
        passed = [c.passed for c in hidden.averages_match(mine, got, None)]
        assert all(passed) == bool(m.expect), (m.name, passed)


def test_new_refuses_a_bad_name_or_a_taken_number(course):
    with pytest.raises(ValueError, match="no lesson name"):
        new("7_short", course)
    new("97_moving_things", course)
    with pytest.raises(ValueError, match="taken"):
        new("97_other_things", course)


def test_author_table_reads_the_verdicts_of_one_run(course):
    """``labkit author``'s step 4 on a hand-made run: a solution that lost a point, a rule no check judges and
    a mistake kept above half each fail their row, with the case named."""
    from labkit.author import table, verdicts

    new("97_moving_things", course)
    nb = contract.read(course / "solutions" / "97_moving_things.ipynb")

    def outcome(points, status="passed", rules=("start", "recursion", "empty"), message=""):
        checks = [{"what": r, "passed": True, "weight": 1.0, "rule": r} for r in rules]
        return {
            "exercise": "q1_moving_average",
            "points": points,
            "max_points": 2.0,
            "status": status,
            "message": message,
            "checks": checks,
        }

    mistake = type("M", (), {"broken": ("q1_moving_average",), "expect": {}, "case": ("β",), "public": False})()
    states = {
        ("solutions", "97_moving_things"): {"outcomes": [outcome(1.5, "failed", rules=("start", "recursion"))]},
        ("lessons", "97_moving_things"): {"outcomes": [outcome(0, "not-implemented")]},
        ("97-swap", "97_moving_things"): {"outcomes": [outcome(1.5, "failed", message="β = 0.3: …")]},
    }
    steps = verdicts("97_moving_things", nb, states, [2024], course, {"97-swap": mistake}, {})
    verdict = {s.name.split(":")[0]: s for s in steps}
    assert not verdict["solution"].ok and "1.5/2.0" in verdict["solution"].detail
    assert verdict["student version"].ok
    assert not verdict["rules"].ok and "rule 'empty' judged by no check" in verdict["rules"].detail
    assert not verdict["mistakes"].ok and "kept 1.5/2.0" in verdict["mistakes"].detail
    assert "FAIL" in table(steps)
