"""``labkit gradescope`` (issue 12): the zip Gradescope accepts — setup.sh and run_autograder at its root,
no solution notebook — and what needs no image: the sandbox's fallback choice, the submission's
notebook, and (issue 32) the refusal to grade when the grader's labkit is not its kernels' one.

The zip built and graded as Gradescope does (its setup.sh as shipped, run_autograder per submission,
solution, student version and snooping notebooks, with and without bubblewrap): tests/test_gradescope_build.py.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conftest import REPO, TOY

from labkit import cli
from labkit.grader.backends import gradescope
from labkit.grader.records.lessons import Lesson
from labkit.grader.sandboxed import sandbox, which_labkit

LESSON = "01_l2_regularization"
SEED = 2024


@pytest.fixture(scope="module")
def autograder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("zip") / "autograder.zip"
    proc = subprocess.run(
        [sys.executable, "-m", "labkit", "gradescope", LESSON, "-o", str(out), "--seed", str(SEED)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def test_zip_has_the_scripts_at_its_root_and_no_solutions(autograder):
    with zipfile.ZipFile(autograder) as z:
        infos = {i.filename: i for i in z.infolist()}
        record = Lesson.from_dict(json.loads(z.read(f"autograder/{LESSON}.lesson.json")))
        config = json.loads(z.read("autograder/config.json"))
        requirements = z.read("requirements.txt").decode()
    for script in ("setup.sh", "run_autograder"):
        assert script in infos and (infos[script].external_attr >> 16) & 0o111, (
            f"{script} is not an executable at the root"
        )
    assert not [n for n in infos if n.startswith("solutions/") or "/solutions/" in n or n.endswith(".ipynb")]
    assert config == {"seed": SEED, "lessons": [LESSON], "labkit": config["labkit"]}
    assert (
        record.solution is None and record.hidden_source == (REPO / "tests" / "autograder" / f"{LESSON}.py").read_text()
    )
    # only exercise cells another exercise USES ship their code (01: q1 and q2 by others, q4 by q5)
    shipped = {ex for ex, (_, src) in record.trusted.items() if src}
    assert shipped == {"q1_l2_penalty", "q2_l2_penalty_grad", "q4_train"}
    assert "torch==" in requirements and requirements.rstrip().endswith(".") and "pytest" not in requirements
    for script in ("setup.sh", "run_autograder"):
        assert subprocess.run(["bash", "-n", "-c", gradescope.SCRIPTS[script]]).returncode == 0


def test_without_bubblewrap_the_container_is_the_sandbox(monkeypatch):
    def refuse():
        raise sandbox.Unavailable("bwrap: No permissions to create new namespace")

    monkeypatch.setattr(sandbox, "check", refuse)
    limits, how = gradescope.sandbox_limits()
    assert limits.sandbox is False
    assert "Limits(sandbox=False)" in how and "the container is the sandbox" in how and "namespace" in how
    assert "unprivileged" not in how and "unable to read" not in how  # what the kernel gets is measured, not said
    monkeypatch.undo()
    limits, how = gradescope.sandbox_limits()
    assert limits.sandbox is True and how.startswith("sandbox: bubblewrap")


def test_a_submission_without_the_lessons_notebook_gets_zero_and_says_why(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "notes.txt").write_text("forgot the notebook")
    path, why = gradescope.pick(gradescope.notebooks(tmp_path / "sub"), LESSON, 1)
    assert path is None and f"upload {LESSON}.ipynb" in why and "no .ipynb file" in why


# ---------------------------------------------------------------- the grader's labkit is its kernels' (issue 32)
def test_this_checkout_grades_with_the_labkit_its_kernels_import():
    assert which_labkit.kernel_labkit() == str(REPO / "labkit") == which_labkit.grader_labkit()
    assert which_labkit.check_same_labkit() == str(REPO / "labkit")


@pytest.fixture
def other_labkit(tmp_path) -> Path:
    """A copy of labkit elsewhere, to put on PYTHONPATH: the grader imports it, its kernels do not."""
    shutil.copytree(REPO / "labkit", tmp_path / "other" / "labkit", ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path / "other"


def test_run_autograder_refuses_a_labkit_its_kernels_do_not_import(other_labkit, tmp_path):
    """What setup.sh's --check met when started in source/: the grader's labkit is not the interpreter's.
    It refuses before it touches anything, naming both folders and the fix."""
    root = tmp_path / "root"
    (root / "source" / gradescope.DATA).mkdir(parents=True)
    env = dict(os.environ, PYTHONPATH=str(other_labkit), AUTOGRADER_ROOT=str(root))
    for argv in (["--check"], []):
        proc = subprocess.run(
            [sys.executable, "-m", "labkit.grader.backends.gradescope", *argv],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 1, (argv, proc.stdout, proc.stderr)
        err = proc.stderr
        assert err.startswith(
            "labkit autograder: refusing to grade: this grader imported labkit from "
            f"{other_labkit / 'labkit'}, but a kernel of {sys.executable}"
        ), err
        assert f"imports labkit from {REPO / 'labkit'}" in err and "-I -m" in err and "pip install" in err
        assert not (root / "results").exists() and (root / "source" / gradescope.DATA).stat().st_mode & 0o777 != 0o700


def test_labkit_grade_refuses_a_labkit_its_kernels_do_not_import(other_labkit, tmp_path):
    """The second report: PYTHONPATH reaches the grader, not its kernels. Exit 2 before any grading,
    with both folders named (no 'reference does not pass its own probes', no empty grader.log)."""
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "labkit",
            "grade",
            "--root",
            str(TOY),
            str(TOY / "solutions"),
            "-o",
            str(tmp_path / "out"),
            "--quiet",
            "--no-sandbox",
        ],
        cwd=tmp_path,
        env=dict(os.environ, PYTHONPATH=str(other_labkit)),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert proc.stderr.startswith(f"labkit grade: this grader imported labkit from {other_labkit / 'labkit'}"), (
        proc.stderr
    )
    assert f"imports labkit from {REPO / 'labkit'}" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()


def test_a_kernel_without_labkit_is_named_too(monkeypatch):
    monkeypatch.setattr(which_labkit, "kernel_labkit", lambda: None)
    which_labkit.check_same_labkit.cache_clear()
    try:
        with pytest.raises(which_labkit.LabkitMismatch, match="cannot import labkit at all") as err:
            which_labkit.check_same_labkit()
        assert isinstance(err.value, sandbox.Unavailable) and str(REPO / "labkit") in str(err.value)
    finally:
        which_labkit.check_same_labkit.cache_clear()


# ---------------------------------------------------------------- labkit gradescope --try: what it refuses
def test_try_refuses_without_root_and_bad_arguments(autograder, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    assert cli.main(["gradescope", "--try", str(autograder)]) == 2
    err = capsys.readouterr().err
    assert "labkit gradescope --try: " in err and "as root" in err and "container" in err
    monkeypatch.undo()
    if os.geteuid() != 0:
        return  # the rest is checked before any root-only step, but after the root check
    (tmp_path / "junk.zip").write_text("not a zip")
    with zipfile.ZipFile(tmp_path / "other.zip", "w") as z:
        z.writestr("README.md", "hello")
    for argv, expected in (
        (["--try", str(tmp_path / "nope.zip")], "no such zip"),
        (["--try", str(tmp_path / "junk.zip")], "not a readable zip file"),
        (["--try", str(tmp_path / "other.zip")], "no setup.sh, run_autograder, autograder/config.json"),
        (["--try", str(autograder), str(tmp_path / "missing.ipynb")], "no such notebook"),
        (["--try", str(autograder), "-o", "x.zip"], "-o and --seed are for building"),
        ([LESSON], "name the LESSON(s) and the zip to write"),
    ):
        assert cli.main(["gradescope", *argv]) == 2, argv
        assert expected in capsys.readouterr().err, argv


def test_try_defaults_to_the_lessons_solution_and_student_notebooks(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # not a course clone: the clone labkit is installed from
    assert gradescope.default_notebooks([LESSON]) == [
        REPO / "solutions" / f"{LESSON}.ipynb",
        REPO / "lessons" / f"{LESSON}.ipynb",
    ]
    with pytest.raises(ValueError, match="run in a course clone, or name the notebooks"):
        gradescope.default_notebooks(["99_nothing"])
