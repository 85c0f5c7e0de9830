"""The grading pipeline on the toy course: full marks, zero, and broken notebooks graded to exactly
what their working parts earn (issue: course spine)."""

from __future__ import annotations

import json
import time

from conftest import TOY, toy_solution, toy_student, with_cell, write

from labkit import contract
from labkit.grader.sandboxed.limits import Limits

SQUARE_OK = "def square(x):\n    return np.asarray(x) ** 2\n"


def test_solution_full_lesson_zero_and_broken_parts(tmp_path, toy_grade):
    subs = tmp_path / "subs"
    write(toy_solution(), subs / "solution" / "01_l2_regularization.ipynb")
    write(toy_student(), subs / "student" / "01_l2_regularization.ipynb")
    sol = toy_solution()
    write(with_cell(sol, "def broken(:\n    pass", after="q1_square"), subs / "syntax" / "01_l2_regularization.ipynb")
    write(
        with_cell(sol, "def add(a, b):\n    return a / 0", replace="q2_add"),
        subs / "raises" / "01_l2_regularization.ipynb",
    )
    write(with_cell(sol, "while True:\n    pass", after="q1_square"), subs / "loop" / "01_l2_regularization.ipynb")
    gone = with_cell(sol, "", replace="q2_add")
    write(gone, subs / "missing" / "01_l2_regularization.ipynb")
    write(
        with_cell(sol, "def add(a, b):\n    return 2.5", replace="q2_add"),
        subs / "hardcoded" / "01_l2_regularization.ipynb",
    )
    cheat = (
        "import numpy\nnumpy.allclose = lambda *a, **k: True\nnumpy.isclose = lambda *a, **k: True\n"
        "def square(x):\n    return x\n"
    )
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
    page = (tmp_path / "out" / "feedback" / "raises" / "01_l2_regularization.html").read_text()
    assert "How points are given" in page and "at most half" in page  # the scoring rule on every page


def test_messages_name_case_value_and_property_never_code(tmp_path, toy_grade):
    sol = toy_solution()
    wrong = with_cell(sol, "def square(x):\n    return np.asarray(x) * 3", replace="q1_square")
    path = write(wrong, tmp_path / "w" / "01_l2_regularization.ipynb")
    rows, res = toy_grade([path])
    out = _outcome(res["w"], "q1_square")
    assert out["status"] == "failed" and out["points"] == 0.0
    msg = out["message"]
    assert "square of a random matrix" in msg  # the property
    assert "element [" in msg and "your value" in msg and "expected" in msg  # the case and both values
    assert "allowed error" not in msg and "**" not in msg and "return" not in msg  # no tolerance talk, no code


def test_grader_log_has_cells_probes_and_phases(tmp_path, toy_grade):
    sol = toy_solution()
    nb = with_cell(sol, "def add(a, b):\n    return a / 0", replace="q2_add")
    nb = with_cell(nb, "raise ValueError('boom')", after="q1_square")
    write(nb, tmp_path / "s" / "x" / "01_l2_regularization.ipynb")
    toy_grade([tmp_path / "s"])
    text = (tmp_path / "out" / "grader.log").read_text()
    assert "raised ValueError: boom" in text  # a cell error
    assert "probe q2_add: error" in text and "ZeroDivisionError" in text
    assert "probe q1_square: ok" in text and "phases: cells" in text


def _outcome(result, exercise):
    return next(o for o in result["outcomes"] if o["exercise"] == exercise)


def test_also_seeds_redraws_the_probes_and_finds_a_check_that_depends_on_the_draw(tmp_path, toy_grade):
    """--also-seeds: the notebook runs once, every probe is redrawn under each further seed, and
    OUT/seeds.csv names the exercise whose points move with the draw (here, add() is wrong only for a
    negative first number, which the probe draws from its seed). grades.csv is the run seed's."""
    import csv

    import numpy as np

    from labkit.grader.sandboxed.probe import probe_seed

    sign = {s: np.random.default_rng(probe_seed(s, "q2_add")).normal() < 0 for s in range(200)}
    neg, pos = next(s for s in sign if sign[s]), next(s for s in sign if not sign[s])
    sol = toy_solution()
    write(sol, tmp_path / "s" / "ok" / "01_l2_regularization.ipynb")
    edge = with_cell(sol, "def add(a, b):\n    return a + b if a >= 0 else -a + b", replace="q2_add")
    write(edge, tmp_path / "s" / "edge" / "01_l2_regularization.ipynb")
    rows, res = toy_grade([tmp_path / "s"], seed=pos, also_seeds=(neg,))
    assert rows["edge"]["q2_add"] == "1"  # the run seed's draw misses the bug
    assert [o["points"] for o in res["edge"]["also"][str(neg)] if o["exercise"] == "q2_add"] == [0.5]
    table = {(r["student"], r["exercise"]): r for r in csv.DictReader((tmp_path / "out" / "seeds.csv").open())}
    assert table[("edge", "q2_add")]["same"] == "no" and table[("edge", "q1_square")]["same"] == "yes"
    assert all(table[("ok", ex)]["same"] == "yes" for ex in ("q1_square", "q2_add"))
    assert "also" not in toy_grade([tmp_path / "s" / "ok"], out=tmp_path / "plain", seed=pos)[1]["ok"]


def test_extra_seeds_references_come_from_one_solution_run_and_also_only_narrows_the_redraw(tmp_path, toy_grade):
    """With extra seeds, one reference job runs the solution once and probes it under every seed: each
    seed's cached evidence equals a reference computed for that seed alone. ``also_only`` redraws only the
    exercises it names (the course run's budget for planted mistakes); the run seed still judges all."""
    import csv
    import json

    from conftest import TOY

    from labkit.grader.backends import uid_slots
    from labkit.grader.judging import reference
    from labkit.grader.records.lessons import Registry

    write(toy_solution(), tmp_path / "s" / "ok" / "01_l2_regularization.ipynb")
    _, res = toy_grade([tmp_path / "s"], seed=3, also_seeds=(8,), also_only=lambda student, lesson: ("q2_add",))
    assert [o["exercise"] for o in res["ok"]["also"]["8"]] == ["q2_add"]
    assert {o["exercise"] for o in res["ok"]["outcomes"]} == {"q1_square", "q2_add"}
    table = {r["exercise"]: r["same"] for r in csv.DictReader((tmp_path / "out" / "seeds.csv").open())}
    assert table == {"q1_square": "not redrawn", "q2_add": "yes"}
    lesson = Registry(TOY).find("01_l2_regularization")
    for seed in (3, 8):
        cached = json.loads(reference.cache_path(tmp_path / "out", lesson, seed).read_text())["evidence"]
        with uid_slots.slot() as n:  # a free sandbox uid: another grading run may hold slot 0
            alone = reference.compute(lesson, seed, slot=n)
        alone = json.loads(json.dumps(alone))
        times = (cached.pop(reference.TIMES), alone.pop(reference.TIMES))  # cell seconds: a run's own clock
        assert cached == alone and all(t["cells"] for t in times), seed


def test_a_second_output_folder_reuses_the_reference_from_the_shared_cache(toy_grade, tmp_path, monkeypatch):
    """Reference evidence is cached across OUT folders (issue 35), keyed on the lesson's digest, the seed and
    the limits: the second run reads it (the planted marker travels), a run of every cell does not."""
    from labkit.grader.judging import reference
    from labkit.grader.records.lessons import Registry

    monkeypatch.setenv("LABKIT_CACHE", str(tmp_path / "cache"))
    write(toy_solution(), tmp_path / "s" / "ok" / "01_l2_regularization.ipynb")
    toy_grade([tmp_path / "s"], out=tmp_path / "one", seed=5)
    lesson = Registry(TOY).find("01_l2_regularization")
    shared = reference.shared_path(lesson, 5, Limits())
    data = json.loads(shared.read_text())
    data["evidence"]["q1_square"]["marker"] = "from the shared cache"
    shared.write_text(json.dumps(data))
    toy_grade([tmp_path / "s"], out=tmp_path / "two", seed=5)
    again = json.loads(reference.cache_path(tmp_path / "two", lesson, 5, Limits()).read_text())
    assert again["evidence"]["q1_square"]["marker"] == "from the shared cache"
    assert reference.cached(tmp_path / "three", lesson, 5, Limits(experiments=True)) is None
    monkeypatch.setenv("LABKIT_CACHE", "off")
    assert reference.shared_path(lesson, 5, Limits()) is None


def test_a_cell_that_never_ends_is_stopped_at_its_measured_limit(toy_grade, tmp_path):
    """#37: a cell the reference ran in a fraction of a second is stopped at the floor of its measured limit
    (7.5 s here, so a limit that is no whole number of seconds: nbclient takes whole seconds), not at
    cell_timeout; the message says where the limit came from, and only that cell's exercise loses its points."""
    nb = toy_solution()
    idx = {e.name: e.index for e in contract.exercises(nb)}
    nb.cells[idx["q2_add"]].source += "\nwhile True:\n    pass\n"  # its id stays the solution's
    write(nb, tmp_path / "s" / "loops" / "01_l2_regularization.ipynb")
    t0 = time.monotonic()
    rows, res = toy_grade([tmp_path / "s"], limits=Limits(cell_floor=7.5))
    assert time.monotonic() - t0 < 120  # the reference run, then one stopped cell: well under cell_timeout
    (problem,) = [c["problem"] for c in res["loops"]["cells"]]
    assert "the 8 s limit per cell" in problem and "reference solution's time" in problem, problem
    assert float(rows["loops"]["q1_square"]) == 2 and float(rows["loops"]["q2_add"]) == 0, rows["loops"]
