"""The notebook contract (labkit.contract) and `labkit release`."""

from __future__ import annotations

import shutil
import subprocess
import sys

import nbformat
import pytest
from conftest import REPO, TOY, toy_solution

from labkit import contract
from labkit.release import drift, release


def test_strip_solution_keeps_indentation_and_names_the_exercise():
    src = "def f(x):\n    '''card'''\n    ### BEGIN SOLUTION\n    y = x + 1\n    return y\n    ### END SOLUTION\n"
    out = contract.strip_solution(src, "q1_f")
    assert "    raise NotImplementedError('q1_f is not written yet: replace this line with your code')" in out
    assert "y = x + 1" not in out and "'''card'''" in out
    compile(out, "cell", "exec")


def test_strip_solution_handles_several_blocks():
    src = (
        "class A:\n    def a(self):\n        ### BEGIN SOLUTION\n        return 1\n        ### END SOLUTION\n"
        "    def b(self):\n        ### BEGIN SOLUTION\n        return 2\n        ### END SOLUTION\n"
    )
    out = contract.strip_solution(src, "q2")
    assert out.count("raise NotImplementedError") == 2 and "return" not in out
    compile(out, "cell", "exec")


def test_card_rules_are_the_dash_lines_under_rules():
    src = (
        'def f(words):\n    """Sort the words.\n\n    Rules (each one is judged):\n    - order: most frequent first,\n'
        '      ties alphabetically\n    - empty: [] gives []\n    Judged on random corpora.\n    """\n'
    )
    assert contract.card_rules(src) == {"order": "most frequent first, ties alphabetically", "empty": "[] gives []"}
    assert contract.card_rules('def f():\n    """No rules here.\n    - a: b"""\n') == {}


def test_a_recipe_hint_in_exercise_metadata_breaks_the_contract():
    nb = toy_solution()
    ex = contract.exercises(nb)[0]
    nb.cells[ex.index].metadata["labkit"]["hint"] = "use np.sum"
    assert any("hint cell" in p for p in contract.lint(nb))


def test_to_student_blanks_answers_and_outputs():
    nb = toy_solution()
    nb.cells[3].outputs = [nbformat.v4.new_output("stream", text="hi")]
    st = contract.to_student(nb)
    assert all(not c.get("outputs") for c in st.cells if c.cell_type == "code")
    assert [q.answer for q in contract.questions(st)] == [contract.ANSWER_PLACEHOLDER]
    assert all(contract.BEGIN not in c.source for c in st.cells)
    assert [e.name for e in contract.exercises(st)] == ["q1_square", "q2_add"]


def test_inject_parameters_goes_right_after_the_parameters_cell_and_replaces_old_ones():
    nb = contract.inject_parameters(toy_solution(), {"N": 3})
    nb = contract.inject_parameters(nb, {"N": 4})
    at = contract.parameters_index(nb)
    injected = [c for c in nb.cells if contract.INJECTED_TAG in contract.tags(c)]
    assert len(injected) == 1 and nb.cells[at + 1] is injected[0] and "N = 4" in injected[0].source


def test_lesson_of_metadata_then_file_name():
    nb = toy_solution()
    assert contract.lesson_of(nb) == ("01_l2_regularization", "metadata")
    nb.metadata.pop("labkit")
    stem, how = contract.lesson_of(nb, "alice/03_maze_dqn.ipynb")
    assert stem == "03_maze_dqn" and "file name" in how
    assert contract.lesson_of(nb, "x.ipynb")[0] is None


def test_lint_reports_broken_contract():
    nb = toy_solution()
    assert contract.lint(nb) == []
    nb.cells[2].metadata["tags"] = []  # no parameters cell
    nb.cells[3].source = "def square(x):\n    return x"  # no markers
    problems = contract.lint(nb)
    assert any("parameters" in p for p in problems) and any("markers" in p for p in problems)


def test_release_check_passes_on_the_repository():
    proc = subprocess.run(
        [sys.executable, "-m", "labkit", "release", "--check"], cwd=REPO, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr


def test_release_detects_drift_and_regenerates(tmp_path):
    root = tmp_path / "course"
    shutil.copytree(TOY, root)
    assert release(root) == 0 and drift(root) == []
    lesson = root / "lessons" / "01_l2_regularization.ipynb"
    lesson.write_text(lesson.read_text().replace("a+b", "a plus b"))
    assert drift(root) and release(root, check=True) == 1
    assert release(root) == 0 and drift(root) == []


def test_release_warns_about_a_lesson_without_hidden_checks(tmp_path, capsys):
    root = tmp_path / "course"
    shutil.copytree(TOY, root)
    assert release(root) == 0 and "warning" not in capsys.readouterr().err
    hidden = root / "tests" / "autograder" / "01_l2_regularization.py"
    hidden.write_text(hidden.read_text().replace("@probe(", "@kernel_helper_not_a_probe("))
    assert release(root) == 0 and "declares no @probe" in capsys.readouterr().err
    hidden.unlink()
    assert release(root) == 0 and "has no hidden checks" in capsys.readouterr().err


def test_bundle_has_no_solutions_or_hidden_tests(tmp_path):
    root = tmp_path / "course"
    shutil.copytree(TOY, root)
    shutil.copytree(REPO / "labkit", root / "labkit", ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "environment.txt"):  # the bundle ships labkit's install files
        shutil.copy(REPO / name, root / name)
    assert release(root, bundle=tmp_path / "bundle") == 0
    files = {p.relative_to(tmp_path / "bundle").parts[0] for p in (tmp_path / "bundle").rglob("*")}
    assert "lessons" in files and "labkit" in files and "solutions" not in files and "tests" not in files
    assert all(contract.BEGIN not in p.read_text() for p in (tmp_path / "bundle" / "lessons").glob("*.ipynb"))


def test_bundle_refuses_a_non_empty_folder(tmp_path):
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "x").write_text("x")
    root = tmp_path / "course"
    shutil.copytree(TOY, root)
    with pytest.raises(ValueError):
        release(root, bundle=tmp_path / "b")


def test_one_rule_decides_whether_a_written_question_is_answered():
    from labkit.report.annotate import is_unanswered

    texts = {
        None: False,
        "  \n": False,
        contract.ANSWER_PLACEHOLDER: False,
        "TODO": False,
        "*Your answer here.*": False,
        "Weight decay shrinks every weight towards zero each step.": True,
    }
    for text, answered in texts.items():
        assert contract.answered(text) is answered, text
        assert is_unanswered(text) is (not answered), text  # reports ask the same question
    nb = toy_solution()
    (q,) = contract.questions(nb)
    assert q.answered
    nb.cells[q.index + 1].source = "todo"
    assert not contract.questions(nb)[0].answered


def test_every_card_states_the_method_not_the_code():
    """Issue 34: at most 10 % of an exercise's solution lines stand in its card (tools/card_overlap.py)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("card_overlap", REPO / "tools" / "card_overlap.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    worst = {
        (path.stem, name): hit / n
        for path in sorted((REPO / "solutions").glob("*.ipynb"))
        for name, n, hit in tool.overlap(path)
        if n and hit / n > 0.10
    }
    assert not worst, worst
