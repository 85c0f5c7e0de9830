"""The mutation operators of ``labkit mutants`` (issue 25): each makes the edit it names, only on the
solution lines, and every mutant still parses."""

from __future__ import annotations

import ast

from labkit.mutants.operators import mutants, solution_lines

CELL = '''import torch

def f(x, w, lr=0.1):
    """card: not mutated"""
    y = 3 * x + 1
    ### BEGIN SOLUTION
    z = (x - w).pow(2).mean(dim=1)
    if z.sum() < 2.0 and lr > 0:
        z = z[1:]
    with torch.no_grad():
        w -= lr * z.detach()
    opt.zero_grad()
    return torch.clamp(z, w)
    ### END SOLUTION
'''


def _whats(op):
    return [m.what for m in mutants("q1", CELL) if m.operator == op]


def test_only_solution_lines_are_mutated():
    lines = solution_lines(CELL)
    assert lines == set(range(7, 14))
    ms = mutants("q1", CELL)
    assert ms and all(m.line in lines for m in ms)
    assert all("y = 3 * x + 1" in m.source and "lr=0.1" in m.source for m in ms)  # outside the markers
    for m in ms:
        ast.parse(m.source)
    assert len({m.source for m in ms}) == len(ms)


def test_each_operator_makes_its_edit():
    assert "`-` → `+`" in _whats("arith") and "`*` → `/`" in _whats("arith") and "`-=` → `+=`" in _whats("arith")
    assert "`<` → `<=`" in _whats("compare") and "`>` → `>=`" in _whats("compare")
    assert "`and` → `or`" in _whats("bool")
    assert "`2.0` → `3.0`" in _whats("const") and "`1` → `2`" in _whats("const")
    assert "`mean` → `sum`" in _whats("reduce") and "`sum` → `mean`" in _whats("reduce")
    assert "`dim=1` → `dim=0`" in _whats("dim")
    assert "slice bound `1` + 1" in _whats("slice")
    assert {"`.detach()` removed", "`with torch.no_grad():` removed", "`.zero_grad()` dropped"} <= set(
        _whats("autograd")
    )
    assert "arguments `z` and `w` swapped" in _whats("args")
    assert "statement dropped" in _whats("drop")


def test_a_mutant_changes_exactly_its_site():
    m = next(m for m in mutants("q1", CELL) if m.what == "`mean` → `sum`")
    assert m.source == CELL.replace(".pow(2).mean(dim=1)", ".pow(2).sum(dim=1)")
    m = next(m for m in mutants("q1", CELL) if m.what == "`with torch.no_grad():` removed")
    assert "    if True:\n        w -= lr * z.detach()" in m.source


def test_no_markers_no_mutants():
    assert mutants("q1", "def f(x):\n    return x + 1\n") == []


STUDENT = '''def g(counts, power=0.75):
    """card"""
    ### BEGIN SOLUTION
    if len(counts) == 0:
        return np.array([], dtype=np.int64)
    p = np.asarray(counts, dtype=np.float64) ** power
    return torch.as_tensor(p).squeeze(-1).long() if p.ndim else p
    ### END SOLUTION
'''


def test_students_faults_are_operators_too():
    """Issue 34: the faults students make (a guard dropped, a dtype dropped, squeeze() for squeeze(-1), a
    parameter replaced by its default) mutate exactly their site."""
    made = {(m.operator, m.what): m.source for m in mutants("q2", STUDENT)}
    assert made[("guard", "guard `if len(counts) == 0:` removed")] == STUDENT.replace(
        "if len(counts) == 0:\n        return np.array([], dtype=np.int64)", "pass"
    )
    assert made[("dtype", "`dtype=np.int64` dropped")] == STUDENT.replace(
        "np.array([], dtype=np.int64)", "np.array([])"
    )
    assert made[("dtype", "`.long(…)` removed")] == STUDENT.replace(".squeeze(-1).long()", ".squeeze(-1)")
    assert made[("squeeze", "`squeeze(…)` → `squeeze()`")] == STUDENT.replace("squeeze(-1)", "squeeze()")
    assert made[("default", "parameter `power` replaced by its default `0.75`")] == STUDENT.replace(
        "** power", "** 0.75"
    )
    assert ("guard", "`… if p.ndim else p` → `p`") in made
    for source in made.values():
        ast.parse(source)


def test_a_mutant_that_ran_out_of_time_is_no_cascade(tmp_path):
    """Issue 37: a mutant whose cell hit the time limit docks what the limit cut short; the report says
    "time limit", not "cascade" (which means a missing ``uses``)."""
    import json

    import nbformat

    from labkit.mutants.operators import Mutant
    from labkit.mutants.run import classify, report

    grading = tmp_path / "grading"
    (grading / ".state").mkdir(parents=True)
    (grading / "grades.csv").write_text(
        "student,lesson,points,max_points,status,q1,q2\nm000-q1,L,0,3,graded,0,0\nm001-q1,L,1,3,graded,0,1\n"
    )
    problem = "this cell ran longer than the 5 s limit per cell"
    (grading / ".state" / "a.json").write_text(
        json.dumps({"student": "m000-q1", "cells": [{"index": 4, "problem": problem}]})
    )
    made = {
        "m000-q1": Mutant("q1", "const", 3, "`1` → `2`", "x"),
        "m001-q1": Mutant("q1", "const", 3, "`2` → `3`", "y"),
    }
    results = classify(made, grading, {"q1": 1.0, "q2": 2.0})
    assert [r.time_limit for r in results] == [problem, ""] and all(r.docked for r in results)
    cell = nbformat.v4.new_code_cell("def f():\n    ### BEGIN SOLUTION\n    return 1\n    ### END SOLUTION\n")
    cell.metadata["labkit"] = {"exercise": "q1", "points": 1}
    data = report("L", results, nbformat.v4.new_notebook(cells=[cell]), tmp_path, 0)
    assert [c["student"] for c in data["cascades"]] == ["m001-q1"] and data["time_limit"][0]["student"] == "m000-q1"
