"""A verdict that holds in every real run (issue 33), on a copy of the toy course:

* the reference is judged against itself under the run seed: a drawn seed on which it would lose points is
  not graded against (the exercise is redrawn, recorded in grader.log and every results.json), a seed the
  user fixed is refused with the exercise, the check and its message;
* the caches key on every file the checks read: an edit of a ``labkit_hidden`` support module, graded again
  into the same OUT, recomputes the reference and regrades.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from conftest import TOY, TOY_LESSON, read_grades, toy_solution, write

from labkit.grader.sandboxed.probe import probe_seed

# the toy's q2 probe draws a = rng.normal(); this judge also demands a > 0 of the reference itself (a stand-in
# for an outcome check a correct solution fails on some draws: a path, a survival rate, a z-test)
PICKY_JUDGE = """

@judge("q2_add")
def add_matches(got, ref, ctx):
    from labkit.grader.authoring import check
    a = float(value(ref, "s")) - 2.0
    return [close(got, ref, "s", "sum of a random number and 2"),
            check(a > 0, "a positive draw", f"the drawn number {a:.3f} is not positive", central=True)]
"""


def picky_course(tmp_path):
    course = tmp_path / "course"
    shutil.copytree(TOY, course)
    hidden = course / "tests" / "autograder" / f"{TOY_LESSON}.py"
    hidden.write_text(hidden.read_text() + PICKY_JUDGE)
    return course


def first_draw(seed: int, draw: int = 0) -> float:
    return float(np.random.default_rng(probe_seed(seed, "q2_add", draw)).normal())


def test_a_drawn_seed_the_reference_would_lose_points_on_is_redrawn_and_recorded(tmp_path):
    from labkit.grader.pipeline import grade

    course = picky_course(tmp_path)
    seed = next(s for s in range(500) if first_draw(s) < 0 < first_draw(s, 1))
    write(toy_solution(), tmp_path / "s" / "ok" / f"{TOY_LESSON}.ipynb")
    out = tmp_path / "out"
    out.mkdir()
    (out / ".seed").write_text(str(seed))  # a seed the grader drew (the run's own), not --seed
    results = grade([str(tmp_path / "s")], out, root=course, progress=False)
    assert read_grades(out)["ok"]["points"] == "3"
    assert results[0]["draws"] == {"q2_add": 1}
    data = json.loads((out / "results" / "ok" / f"{TOY_LESSON}.json").read_text())
    assert data["extra_data"]["draws"] == {"q1_square": 0, "q2_add": 1}
    log = (out / "grader.log").read_text()
    assert f"q2_add: the reference would lose points on the first draw of its inputs under seed {seed}" in log
    assert "draw 1" in log


def test_a_fixed_seed_the_reference_would_lose_points_on_is_refused_naming_the_check(tmp_path):
    from labkit.grader.pipeline import grade
    from labkit.grader.sandboxed.evidence import ReferenceFails

    course = picky_course(tmp_path)
    seed = next(s for s in range(500) if first_draw(s) < 0)
    write(toy_solution(), tmp_path / "s" / "ok" / f"{TOY_LESSON}.ipynb")
    with pytest.raises(ReferenceFails) as err:
        grade([str(tmp_path / "s")], tmp_path / "out", root=course, seed=seed, progress=False)
    text = str(err.value)
    assert f"would lose points under seed {seed}" in text and "q2_add: 'a positive draw'" in text
    assert "is not positive" in text and "--seed" in text


SUPPORT = '''"""The toy's drawn case shapes (a support module of the hidden side)."""
SHAPE = (3, 4)
'''


def test_an_edit_of_a_support_module_recomputes_the_reference_and_regrades(tmp_path):
    from labkit.grader.pipeline import grade

    course = tmp_path / "course"
    shutil.copytree(TOY, course)
    support = course / "tests" / "autograder" / "labkit_hidden"
    support.mkdir()
    (support / "toy_cases.py").write_text(SUPPORT)
    hidden = course / "tests" / "autograder" / f"{TOY_LESSON}.py"
    text = hidden.read_text()
    hidden.write_text(
        text.replace(
            "    return rng.normal(size=(3, 4))",
            "    from labkit_hidden.toy_cases import SHAPE\n    return rng.normal(size=SHAPE)",
        )
    )
    write(toy_solution(), tmp_path / "s" / "ok" / f"{TOY_LESSON}.ipynb")
    out = tmp_path / "out"
    first = grade([str(tmp_path / "s")], out, root=course, seed=5, progress=False)
    assert first[0]["points"] == 3
    caches = set((out / ".cache").glob("reference-*.json"))
    assert len(caches) == 1
    (support / "toy_cases.py").write_text(SUPPORT.replace("(3, 4)", "(2, 5)"))
    again = grade([str(tmp_path / "s")], out, root=course, seed=5, progress=False)
    new = set((out / ".cache").glob("reference-*.json")) - caches
    assert len(new) == 1  # new reference evidence, from the edited case
    shapes = [json.loads(p.read_text())["evidence"]["q1_square"]["value"]["y"]["__nd__"][1] for p in (*caches, *new)]
    assert shapes == [[3, 4], [2, 5]]
    assert again[0]["hash"] != first[0]["hash"] and again[0]["points"] == 3  # regraded, not resumed
