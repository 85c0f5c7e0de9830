"""Grader mechanisms without notebooks' worth of time: the scoring rule, messages, trusted
dependencies (a bug costs only its own exercise) and shared ``kernel_*`` probe helpers."""

from __future__ import annotations

import copy
import dataclasses
import shutil

import nbformat
import numpy as np
from conftest import TOY, read_grades, toy_solution, with_cell, write

from labkit import contract
from labkit.grader.judging.checks import Check, check, close
from labkit.grader.judging.score import from_checks, points_of


def test_weighted_rule_and_central_cap():
    minor = [Check(True, "shape", weight=1), Check(True, "dtype", weight=1)]
    central_fail = [Check(False, "value", weight=2, central=True)]
    assert points_of(4, minor + central_fail) == 2.0  # 2/4 of the weight, also the cap
    heavy_pass = [Check(True, "a", weight=9), Check(False, "b", weight=1, central=True)]
    assert points_of(4, heavy_pass) == 2.0  # 3.6 by weight, capped at half
    assert points_of(3, [Check(True, "a", weight=3), Check(False, "b", weight=1)]) == 2.25
    assert points_of(2, [Check(True, "a")]) == 2.0
    out = from_checks("q", 4, heavy_pass)
    assert out.status == "failed" and out.message.index("✗ b") > 0
    assert out.checks[1]["central"] is True and out.checks[0]["weight"] == 9
    noted = from_checks("q", 3, [Check(True, "gait walks", weight=3), Check(False, "own gait", "it fell", weight=0)])
    assert noted.status == "passed" and noted.points == 3 and "Note — own gait: it fell" in noted.message


def test_close_names_the_case_and_both_values():
    got, ref = {"y": np.array([1.0, 2.0, 5.0])}, {"y": np.array([1.0, 2.0, 3.0])}
    c = close(got, ref, "y", "TD target", case="a batch with done = 1", describe=lambda i: f"transition {i[0]}")
    assert not c.passed
    assert c.message == "a batch with done = 1, transition 2: your value 5, expected 3 (1 of 3 values differ)"
    assert close(got, {"y": np.zeros(2)}, "y", "TD target").message == "expected shape (2,) but got shape (3,)"
    assert check(np.bool_(True), "x").passed and not check(1, "x").passed


def _course(tmp_path):
    """The toy course with a q2 that *uses* q1: sum_squares(x) = square(x).sum()."""
    root = tmp_path / "course"
    shutil.copytree(TOY, root)
    nb = toy_solution()
    idx = {e.name: e.index for e in contract.exercises(nb)}
    nb.cells[idx["q2_add"]].source = (
        'def add(a, b):\n    """square(a) summed, plus b"""\n    ### BEGIN SOLUTION\n'
        "    return float(np.sum(square(a))) + b\n    ### END SOLUTION"
    )
    write(nb, root / "solutions" / "01_l2_regularization.ipynb")
    hidden = root / "tests" / "autograder" / "01_l2_regularization.py"
    hidden.write_text(
        hidden.read_text().replace("float(rng.normal())", "kernel_vector(rng)")
        + '''

USES = {"q2_add": ["q1_square"]}


def kernel_vector(rng):
    """A helper the probes share (defined in the probe's scope in the kernel)."""
    return rng.normal(size=5)
'''
    )
    return root, nb


def test_trusted_dependency_bug_costs_only_its_own_exercise(tmp_path):
    from labkit.grader.pipeline import grade

    root, sol = _course(tmp_path)
    subs = tmp_path / "subs"
    idx = {e.name: e.index for e in contract.exercises(sol)}
    wrong_q1 = copy.deepcopy(sol)
    wrong_q1.cells[idx["q1_square"]].source = "def square(x):\n    return np.asarray(x) * 3"
    write(wrong_q1, subs / "badq1" / "01_l2_regularization.ipynb")
    wrong_q2 = copy.deepcopy(sol)
    wrong_q2.cells[idx["q2_add"]].source = "def add(a, b):\n    return float(np.sum(square(a)))"
    write(wrong_q2, subs / "badq2" / "01_l2_regularization.ipynb")
    write(sol, subs / "good" / "01_l2_regularization.ipynb")
    # a student q1 that *raises* must not take q2 down either; and q1 is probed after q2 ran with the
    # reference bound, so the student's own square is back in place for its own probe
    raising = copy.deepcopy(sol)
    raising.cells[idx["q1_square"]].source = "def square(x):\n    raise RuntimeError('oops')"
    raising.cells.insert(idx["q2_add"] + 1, nbformat.v4.new_code_cell("assert add(np.ones(2), 1.0) is not None"))
    write(raising, subs / "raises" / "01_l2_regularization.ipynb")
    grade([str(subs)], tmp_path / "out", root=root, progress=False, seed=7, jobs_n=2)
    rows = read_grades(tmp_path / "out")
    assert (rows["good"]["q1_square"], rows["good"]["q2_add"]) == ("2", "1")
    assert (rows["badq1"]["q1_square"], rows["badq1"]["q2_add"]) == ("0", "1")
    assert (rows["badq2"]["q1_square"], rows["badq2"]["q2_add"]) == ("2", "0.5")  # its N check passes
    assert (rows["raises"]["q1_square"], rows["raises"]["q2_add"]) == ("0", "1")


def test_registry_records_each_lesson_once_with_its_facts(tmp_path):
    from labkit import registry
    from labkit.grader.records.lessons import Lesson, Registry
    from labkit.grader.sandboxed.limits import Limits

    assert (
        registry.public_checks("03_maze_dqn") == "labkit.selfcheck.lesson03" and registry.short("03_maze_dqn") == "03"
    )
    assert registry.COURSE["02_imitation_walking"]["MUJOCO_GL"] == "egl" and not registry.COURSE["01_l2_regularization"]
    reg = Registry(TOY)
    lesson = reg.get("01_l2_regularization")
    assert reg.get("01_l2_regularization") is lesson  # loaded once per run
    assert lesson.exercises == {"q1_square": 2.0, "q2_add": 1.0} and lesson.questions == (("w1", 2.0),)
    assert lesson.trusted["q1_square"][0] == ["square"] and "def square" in lesson.trusted["q1_square"][1]
    assert lesson.limits(Limits()).cell_timeout == Limits().cell_timeout  # the toy declares no timeouts
    timed = dataclasses.replace(lesson, timeouts={"probe_timeout": 7.0})
    assert timed.limits(Limits()).probe_timeout == 7.0
    lesson.write(tmp_path / "lesson.json")
    back = Lesson.read(tmp_path / "lesson.json")
    assert back == dataclasses.replace(lesson, solution=None)
    assert reg.find("02_imitation_walking") is None and "no solution" in reg.missing["02_imitation_walking"]


def test_a_submission_grades_from_files_without_solution_or_hidden_file(tmp_path, monkeypatch):
    """The portable job: the record and the reference evidence read from files (what a Gradescope zip
    ships), the hidden tests' file gone; same points as ``labkit grade``; the head alone writes."""
    import multiprocessing

    from labkit.grader import job as job_function
    from labkit.grader.backends import pool as worker
    from labkit.grader.judging import reference
    from labkit.grader.pipeline import grade
    from labkit.grader.records.lessons import Lesson, from_course
    from labkit.grader.records.results import Job, Result, Scored, SubmissionStatus
    from labkit.grader.sandboxed.limits import Limits

    sol = toy_solution()
    idx = {e.name: e.index for e in contract.exercises(sol)}
    sol.cells[idx["q2_add"]].source = "def add(a, b):\n    return 2.5"
    sub = write(sol, tmp_path / "subs" / "ann" / "01_l2_regularization.ipynb")
    grade([str(sub)], tmp_path / "out", root=TOY, progress=False, seed=3)
    rows = read_grades(tmp_path / "out")
    lesson = from_course(TOY, "01_l2_regularization")
    (ref_file,) = (tmp_path / "out" / ".cache").glob("reference-*.json")
    lesson.write(tmp_path / "ship" / "lesson.json")
    shipped = dataclasses.replace(Lesson.read(tmp_path / "ship" / "lesson.json"), hidden_path=str(tmp_path / "gone.py"))
    evidence = reference.read(ref_file, shipped, 3, Limits())  # a cache's key holds the limits it ran under
    assert evidence is not None and reference.read(ref_file, shipped, 4, Limits()) is None  # another seed's
    assert reference.read(ref_file, shipped, 3, Limits(experiments=True)) is None  # a run of every cell
    if worker._slot["lock"] is None:
        worker._init_worker(multiprocessing.Value("i", 0))
    g = job_function.run(Job(sub.read_bytes(), shipped, 3, evidence, Limits(), (), sub.name, "ann"), worker._slot["n"])
    assert g.status == SubmissionStatus.GRADED and g.feedback_html and not (tmp_path / "ship" / "feedback").exists()
    assert {o.exercise: f"{o.points:g}" for o in g.outcomes} == {
        "q1_square": rows["ann"]["q1_square"],
        "q2_add": rows["ann"]["q2_add"],
    }
    state = Scored(Result.of(g, "ann", str(sub), "k", "h")).to_state()
    assert state["hash"] == "h" and state["questions"] == [{"name": "w1", "points": 2.0, "answered": True}]
    from labkit.grader.records import feedback_page

    def broken(*a, **k):  # e.g. nbconvert's "lab" template missing from this Python's share/jupyter
        raise ValueError("No template sub-directory with name 'lab' found")

    monkeypatch.setattr(feedback_page, "feedback_html", broken)
    unpaged = job_function.run(
        Job(sub.read_bytes(), shipped, 3, evidence, Limits(), (), sub.name, "ann"), worker._slot["n"]
    )
    assert unpaged.status == SubmissionStatus.GRADED and unpaged.feedback_html is None  # the page alone is lost
    assert [o.points for o in unpaged.outcomes] == [o.points for o in g.outcomes]
    assert any("feedback page could not be rendered (ValueError" in line for line in unpaged.log)
    monkeypatch.undo()
    wrong = job_function.run(Job(b'{"cells": [', shipped, 3, evidence, Limits(), (), sub.name), worker._slot["n"])
    assert wrong.status == "invalid-notebook" and Result.of(wrong, "ann", "p", "k", "h").hash is None


def test_the_lessons_kernel_environment_reaches_the_kernel(tmp_path):
    from labkit.grader.pipeline import grade
    from labkit.grader.records.lessons import Registry, from_course

    lesson = dataclasses.replace(from_course(TOY, "01_l2_regularization"), env={"LABKIT_LESSON_ENV": "from-record"})
    nb = toy_solution()
    nb.cells.append(
        nbformat.v4.new_code_cell("import os\nprint('ENV=' + os.environ.get('LABKIT_LESSON_ENV', 'unset'))")
    )
    write(nb, tmp_path / "subs" / "e" / "01_l2_regularization.ipynb")
    grade([str(tmp_path / "subs")], tmp_path / "out", progress=False, seed=1, keep=True, registry=Registry.of([lesson]))
    executed = (tmp_path / "out" / "executed" / "e" / "01_l2_regularization.ipynb").read_text()
    assert "ENV=from-record" in executed


def test_a_batch_reads_each_probes_first_message_after_the_one_before():
    """All of a submission's probes run in one request, so student code may see every nonce: what a
    probe publishes under an *earlier* probe's nonce (after that one's evidence) is ignored."""
    import json

    from labkit.grader.sandboxed.probe import MIME, Probe, batches, read_batch

    def msg(nonce, value):
        return {
            "output_type": "display_data",
            "data": {MIME: json.dumps({"ok": True, "value": value})},
            "metadata": {"labkit_nonce": nonce, "labkit_seconds": 0.5},
        }

    outputs = [
        msg("n2", "early forgery of 2"),
        msg("n1", "real 1"),
        msg("n1", "forged 1 by probe 2"),
        msg("n2", "real 2"),
    ]
    got, seconds = read_batch(outputs, ["n1", "n2", "n3"], 10_000)
    assert [m and m["value"] for m in got] == ["real 1", "real 2", None] and seconds[:2] == [0.5, 0.5]
    probes = [Probe(e, None, e, []) for e in ("q1", "q2", "q3", "q4")]
    uses = {"q3": ["q4"]}  # q3 binds q4's reference: q4 must not share q3's request
    assert [[p.exercise for p in b] for b in batches(probes, lambda e: uses.get(e, []))] == [["q1", "q2", "q3"], ["q4"]]


def test_probes_in_one_round_trip_a_hanging_or_killing_probe_costs_only_itself(tmp_path, toy_grade):
    from labkit.grader.sandboxed.limits import Limits

    sol = toy_solution()
    hangs = "def square(x):\n    while True:\n        pass\n"  # stopped by its own timer in the kernel
    evades = (
        "def square(x):\n    while True:\n        try:\n            while True:\n                pass\n"
        "        except BaseException:\n            pass\n"
    )  # eats the timer: the batch times out
    kills = "def square(x):\n    import os\n    os._exit(3)\n"  # the kernel dies mid-batch
    for name, src in (("hangs", hangs), ("evades", evades), ("kills", kills)):
        write(with_cell(sol, src, replace="q1_square"), tmp_path / "s" / name / "01_l2_regularization.ipynb")
    write(sol, tmp_path / "s" / "fine" / "01_l2_regularization.ipynb")
    rows, res = toy_grade([tmp_path / "s"], jobs_n=2, limits=Limits(probe_timeout=4))
    for name, status in (("hangs", "timeout"), ("evades", "timeout"), ("kills", "error")):
        assert (rows[name]["q1_square"], rows[name]["q2_add"]) == ("0", "1"), name
        assert _outcome(res[name], "q1_square")["status"] == status, name
    assert rows["fine"]["points"] == "3"
    log = "\n".join(res["hangs"]["log"])
    assert "probe q1_square: timeout" in log and "re-running" not in log  # one kernel, one round trip
    assert "probes sent together stopped (timeout" in "\n".join(res["evades"]["log"])
    assert "probes sent together stopped (dead" in "\n".join(res["kills"]["log"])
    assert "re-running the notebook" in "\n".join(res["kills"]["log"])


def _outcome(result, exercise):
    return next(o for o in result["outcomes"] if o["exercise"] == exercise)


def test_cell_limits_are_measured_from_the_reference():
    """#37: a cell the reference ran may take TIME_FACTOR times its time (at least CELL_FLOOR, at most
    cell_timeout); a cell it never ran keeps cell_timeout; the notebook's limit adds them up."""
    from labkit.grader.judging import reference
    from labkit.grader.sandboxed.limits import (
        CELL_FLOOR,
        MUTANT_TIMES,
        NOTEBOOK_FLOOR,
        TIME_FACTOR,
        Limits,
        measured_from,
    )

    base = Limits(cell_timeout=180, notebook_timeout=900)
    assert measured_from(base, {}) is base and base.cell_limit("a") == 180 and base.notebook_limit(["a"]) == 900
    limits = measured_from(base, {"fast": 0.2, "slow": 6.0, "huge": 100.0})
    assert limits.cell_limit("fast") == CELL_FLOOR and limits.cell_limit("slow") == TIME_FACTOR * 6.0
    assert limits.cell_limit("huge") == 180 and limits.cell_limit("a student's own cell") == 180
    assert limits.notebook_limit(["fast", "slow"]) == NOTEBOOK_FLOOR + TIME_FACTOR * 6.2
    assert limits.notebook_limit(["fast", "new"]) == NOTEBOOK_FLOOR + TIME_FACTOR * 0.2 + 180
    assert limits.notebook_limit(["huge"] * 10) == 900  # never above the instructor's limit
    tight = measured_from(Limits(**MUTANT_TIMES), {"fast": 0.2, "slow": 6.0})  # labkit mutants' own pace
    assert tight.cell_limit("fast") == MUTANT_TIMES["cell_floor"] and tight.cell_limit("slow") == 30.0
    evidence = reference.timed({3: {"q1": {"ok": True, "draw": 2}}}, type("Ev", (), {"cell_seconds": {"c1": 0.5}}))
    assert reference.cell_seconds(evidence[3]) == {"c1": 0.5} and reference.draws_of(evidence[3]) == {"q1": 2}
    assert reference.cell_seconds({"q1": {"ok": True}}) == {} and reference.cell_seconds(None) == {}


def test_by_content_computes_once_per_value_and_never_keeps_a_failure():
    import numpy as np
    import pytest

    from labkit.grader.authoring import by_content

    calls = []

    @by_content(size=2)
    def total(a, scale=1.0):
        calls.append(1)
        if scale < 0:
            raise ValueError("negative")
        return float(np.sum(a) * scale)

    a = np.arange(4.0)
    assert total(a) == total(a.copy()) == 6.0 and len(calls) == 1  # equal values: one computation
    assert total(a.astype(np.float32)) == 6.0 and len(calls) == 2  # another dtype is another input
    assert total(a + 1) == 10.0 and len(calls) == 3  # another value
    b = a.copy()
    b[0] = 1e-300  # a change below any printed precision is still a change
    assert total(b) == 6.0 and len(calls) == 4
    for _ in range(2):
        with pytest.raises(ValueError):
            total(a, scale=-1.0)
    assert len(calls) == 6  # a call that raised was not kept


def test_a_thresholded_check_says_how_far_inside_its_bar_it_was_its_margin():
    import numpy as np

    from labkit.grader.authoring import close, guard, row_checks
    from labkit.grader.authoring.stats import counts_within
    from labkit.grader.judging.checks import check, within

    ref = {"x": np.array([1.0, 2.0])}
    on_target = close({"x": np.array([1.0, 2.0])}, ref, "x", "x", rtol=0, atol=0.1)
    near = close({"x": np.array([1.05, 2.0])}, ref, "x", "x", rtol=0, atol=0.1)
    off = close({"x": np.array([1.3, 2.0])}, ref, "x", "x", rtol=0, atol=0.1)
    assert on_target.margin == 1.0 and abs(near.margin - 0.5) < 1e-9 and off.margin < 0 and not off.passed
    # a row's bars (within, counts_within) are its margin; the tightest one when it has several
    rows = row_checks(
        "case",
        ("a bar", 1, True, lambda: (within(12, 16, scale=16), "why")),
        ("two bars", 1, True, lambda: (within(2, 4, 4) and counts_within([10, 10], [10, 12], [4, 4])[0], "why")),
        ("no bar", 1, True, lambda: (True, "why")),
    )
    assert rows[0].margin == 0.25 and abs(rows[1].margin - min(0.5, (6 - 1) / 6)) < 1e-9 and rows[2].margin is None
    assert guard("g", lambda: check(within(5, 4, 2), "g", "why"))[0].margin == -0.5  # failed: below 0
    assert guard("g", lambda: check(True, "g"))[0].margin is None
    assert within(float("nan"), 1, 1) is False
    huge = close({"x": np.array([1e308, 2.0])}, ref, "x", "x", rtol=0, atol=1e-300)
    assert not huge.passed and huge.to_dict()["margin"] == -1e6  # strict JSON: finite
    assert "margin" in on_target.to_dict() and "margin" not in check(True, "p").to_dict()
