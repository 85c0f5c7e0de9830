"""Which cells a graded run leaves out (labkit.grader.sandboxed.skipping, issue 35): experiment cells that
no verdict can read, and only those."""

from __future__ import annotations

import nbformat

from labkit.grader.sandboxed.skipping import hidden_names, skipped, tagged_but_run


def _nb(*cells):
    """Code cells ``(source, tags, exercise)``; exercise cells carry the contract's metadata."""
    nb = nbformat.v4.new_notebook()
    for source, tags, exercise in cells:
        cell = nbformat.v4.new_code_cell(source)
        cell.metadata["tags"] = list(tags)
        if exercise:
            cell.metadata["labkit"] = {"exercise": exercise, "points": 1}
        nb.cells.append(cell)
    return nb


EXERCISE = ("def f(x):\n    ### BEGIN SOLUTION\n    return x + OFFSET\n    ### END SOLUTION\n", (), "q1_f")
SETUP = ("import numpy as np\nOFFSET = 1", (), None)
PLOT = ("import numpy as np\nresult = f(np.arange(3))\nprint(result)", ("experiment",), None)
TABLE = ("for i in range(3):\n    print(i, result[i])", ("experiment",), None)


def test_experiments_nothing_reads_are_left_out():
    nb = _nb(SETUP, EXERCISE, PLOT, TABLE)
    assert sorted(skipped(nb, (PLOT[0], TABLE[0]), set())) == [2, 3]


def test_an_experiment_runs_when_something_that_runs_reads_it():
    reads_result = ("print(result.sum())", (), None)  # a cell the solution did not tag
    nb = _nb(SETUP, EXERCISE, PLOT, TABLE, reads_result)
    assert skipped(nb, (PLOT[0], TABLE[0]), set()) == {3: skipped(nb, (PLOT[0], TABLE[0]), set())[3]}
    offset = ("OFFSET = 2", ("experiment",), None)  # rebinds a global the exercise reads at probe time
    nb = _nb(SETUP, EXERCISE, offset, PLOT)
    assert sorted(skipped(nb, (offset[0], PLOT[0]), set())) == [3]


def test_a_name_the_hidden_side_reads_keeps_its_cell():
    hidden = hidden_names('def probe(ns, rng):\n    return ns["result"]\n', 'Recorder(ns, {"train": spy})')
    assert {"result", "train"} <= hidden
    assert "example" not in hidden_names('"""Docstring: ns["example"] is not a read."""\n')
    nb = _nb(SETUP, EXERCISE, PLOT, TABLE)
    assert sorted(skipped(nb, (PLOT[0], TABLE[0]), hidden)) == [3]  # PLOT runs; TABLE, which only reads, need not


def test_an_edited_experiment_or_a_dynamic_namespace_runs_everything_it_touches():
    edited = ("import numpy as np\nresult = f(np.arange(4))\nprint(result)", ("experiment",), None)
    nb = _nb(SETUP, EXERCISE, edited, TABLE)
    assert sorted(skipped(nb, (PLOT[0], TABLE[0]), set())) == [3]  # the edited cell runs; TABLE binds nothing read
    dynamic = ("globals()['x'] = 1", (), None)
    assert skipped(_nb(SETUP, EXERCISE, PLOT, dynamic), (PLOT[0],), set()) == {}
    assert skipped(_nb(SETUP, EXERCISE, PLOT), (), set()) == {}  # no tagged cells: nothing left out
    as_exercise = (PLOT[0], ("experiment",), "q2_plot")  # an exercise cell always runs
    assert skipped(_nb(SETUP, EXERCISE, as_exercise), (PLOT[0],), set()) == {}


def test_the_graders_own_guard_cell_is_not_the_submissions_dynamic_code():
    from labkit.grader.sandboxed.prepare import prepare

    nb = prepare(_nb(SETUP, EXERCISE, PLOT, TABLE), {}, "__labkit_guard_x")  # its first cell calls globals()
    assert len(skipped(nb, (PLOT[0], TABLE[0]), set())) == 2


def test_the_check_of_an_untouched_exercise_is_left_out_and_an_edited_ones_runs():
    check = ('check("q1_f")', ("remove-cell",), None)
    solution = {"q1_f": (["f"], EXERCISE[0])}
    left = skipped(_nb(SETUP, EXERCISE, check), (), set(), solution)
    assert list(left) == [2] and "q1_f" in left[2]
    edited = (EXERCISE[0].replace("x + OFFSET", "x - OFFSET"), (), "q1_f")
    assert skipped(_nb(SETUP, edited, check), (), set(), solution) == {}
    assert skipped(_nb(SETUP, EXERCISE, check), (), set()) == {}  # no solution given: every check runs


def test_a_check_cell_leaves_the_random_generators_as_they_were():
    import random

    import numpy as np
    import torch

    from labkit import selfcheck
    from labkit.registry import public_checks

    def draws(ns):
        """draws from every global generator"""
        ns["drawn"] = (np.random.rand(), torch.rand(1).item(), random.random())

    lesson = "01_l2_regularization"
    selfcheck.checks_for(lesson)["q_draws"] = [draws]  # a check of its own, under a name no lesson uses
    try:
        np.random.seed(3), torch.manual_seed(3), random.seed(3)
        expected = (np.random.rand(), torch.rand(1).item(), random.random())
        np.random.seed(3), torch.manual_seed(3), random.seed(3)
        ns = {}
        assert selfcheck.run_checks("q_draws", ns, lesson) == [("draws from every global generator", "passed", "")]
        assert ns["drawn"] == expected  # it did draw, and the next draws are those it would have met
        assert (np.random.rand(), torch.rand(1).item(), random.random()) == expected
    finally:
        del selfcheck._REGISTRY[public_checks(lesson)]["q_draws"]


def test_the_author_is_told_why_a_tagged_cell_still_runs():
    """``labkit author``'s experiments step: each tagged cell that runs while grading, with the names it binds
    that something running reads (the cell that reads it, or the hidden side); cells left out are not listed."""
    reads_result = ("print(result.sum())", (), None)
    experiments = (PLOT[0], TABLE[0])
    assert tagged_but_run(_nb(SETUP, EXERCISE, PLOT, TABLE), experiments, set()) == {}
    assert tagged_but_run(_nb(SETUP, EXERCISE, PLOT, TABLE, reads_result), experiments, set()) == {
        2: ["result (read by cell 4)"]
    }
    assert tagged_but_run(_nb(SETUP, EXERCISE, PLOT, TABLE), experiments, {"result"}) == {
        2: ["result (the hidden side reads it)"]
    }
    dynamic = tagged_but_run(_nb(SETUP, EXERCISE, PLOT, TABLE, ("exec('x = 1')", (), None)), experiments, set())
    assert sorted(dynamic) == [2, 3] and "dynamically" in dynamic[2][0]
