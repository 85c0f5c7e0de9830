"""The student bundle (`labkit release --bundle DIR`) stands alone: lessons, labkit, a pinned install
file without test tooling, a README written for students; no solutions, no hidden tests. One test
installs it into a fresh virtual environment and runs lesson 01's setup cell and check() there.

The venv is created with ``--system-site-packages``: filled from scratch, the same install took
5.4 min wall (40 s CPU) on the shared 2-core machine for 128 packages and 1.6 GB (torch ~0.8 GB
unpacked, from a local wheel; a student downloads it), far too slow for the suite. The bundle's own install step still
runs for real: its ``pip install -r requirements.txt`` builds and installs the *bundled* labkit into the venv, pip
resolves every pin and labkit's declared dependencies (``pip check``), and the lesson then imports
labkit from the venv, not from this checkout.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from conftest import REPO

from labkit import contract, release

LESSON = "01_l2_regularization"
# Commands and paths only an instructor has: none of them may appear in the student README.
INSTRUCTOR = [
    r"labkit\s+(grade|release|gradescope)",
    r"--bundle",
    r"solutions/?",
    r"tests/",
    r"autograder",
    r"pytest",
    r"environment\.txt",
    r"grades\.csv",
]


@pytest.fixture(scope="module")
def bundle(tmp_path_factory) -> Path:
    """`labkit release --bundle` run on a copy of the course (with its solutions and hidden tests in it,
    so that leaving them out is what is tested; the copy keeps the checkout's lessons/ untouched)."""
    course = tmp_path_factory.mktemp("course")
    for name in ("solutions", "lessons", "labkit", "tests/autograder"):
        shutil.copytree(REPO / name, course / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("pyproject.toml", "environment.txt"):
        shutil.copy(REPO / name, course / name)
    dest = tmp_path_factory.mktemp("bundle") / "course-bundle"
    run = subprocess.run(
        [sys.executable, "-m", "labkit", "release", "--root", str(course), "--bundle", str(dest)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    return dest


def test_bundle_holds_lessons_and_no_solutions_or_hidden_tests(bundle):
    assert sorted(p.name for p in bundle.iterdir()) == [
        "README.md",
        "labkit",
        "lessons",
        "pyproject.toml",
        "requirements.txt",
    ]
    assert not (bundle / "solutions").exists() and not (bundle / "tests").exists()
    expected = release.generate(REPO)
    assert sorted(p.name for p in (bundle / "lessons").iterdir()) == sorted(p.name for p in expected)
    for path, text in expected.items():
        assert (bundle / "lessons" / path.name).read_text(encoding="utf-8") == text
    hidden = {p.read_bytes() for p in (REPO / "tests" / "autograder").glob("*.py")}
    solutions = {p.read_bytes() for p in (REPO / "solutions").glob("*.ipynb")}
    for p in bundle.rglob("*"):
        if p.is_file():
            data = p.read_bytes()
            assert data not in hidden and data not in solutions, p
            assert contract.BEGIN.encode() not in data or p.suffix == ".py", p  # the contract module names it


def test_readme_is_for_students_and_names_no_instructor_command(bundle):
    readme = (bundle / "README.md").read_text(encoding="utf-8")
    for pattern in INSTRUCTOR:
        assert not re.search(pattern, readme), f"the student README names {pattern!r}"
    for step in (
        "python3 -m venv .venv",
        "pip install -r requirements.txt",
        f"jupyter lab lessons/{LESSON}.ipynb",
        'check("q',
        f"labkit report lessons/{LESSON}.ipynb",
        "What to hand in",
        "metadata",
    ):
        assert step in readme, f"the student README does not say {step!r}"
    for path in (REPO / "lessons").glob("*.ipynb"):
        assert f"lessons/{path.name}" in readme  # every lesson listed
    torch = re.search(r"^torch==(\S+)", (REPO / "environment.txt").read_text(), re.M).group(1)
    assert f"torch=={torch} --index-url https://download.pytorch.org/whl/cpu" in readme


def test_requirements_are_the_course_pins_without_test_tooling(bundle):
    reqs = [ln for ln in (bundle / "requirements.txt").read_text().splitlines() if ln and not ln.startswith("#")]
    specs = [ln.split("#")[0].strip() for ln in reqs]
    assert not any(re.match(r"pytest", s) for s in specs)
    assert specs[-1] == "."  # the bundle's own labkit, installed (not editable: the lesson never sees a clone)
    course = [ln.split("#")[0].strip() for ln in (REPO / "environment.txt").read_text().splitlines()]
    from labkit.release import _instructor_only

    course = [s for s in course if s and s != "-e ." and not _instructor_only(re.split(r"[\s<>=!~;\[]", s)[0])]
    assert specs[:-1] == course  # every other pin kept, in order (no pytest, no grading cluster)
    assert not any(s.startswith(("dask", "distributed", "ruff")) for s in specs)


@pytest.mark.slow
def test_bundle_installs_in_a_venv_and_runs_lesson_01(bundle, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True, timeout=300)
    py = venv / "bin" / "python"
    report = tmp_path / "install.json"
    # the README's install step, verbatim, from the bundle folder (the CPU-torch line is already satisfied)
    pip = subprocess.run(
        [str(py), "-m", "pip", "install", "--report", str(report), "-r", "requirements.txt"],
        cwd=bundle,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert pip.returncode == 0, pip.stdout[-3000:] + pip.stderr[-3000:]
    installed = {i["metadata"]["name"].lower(): i for i in json.loads(report.read_text())["install"]}
    assert installed["labkit"]["download_info"]["url"] == bundle.as_uri()
    assert not any(name.startswith("pytest") for name in installed)
    requires = installed["labkit"]["metadata"].get("requires_dist", [])
    assert not any("pytest" in r for r in requires if "extra ==" not in r)  # no test tooling in the install
    assert list(venv.glob("lib/python*/site-packages/labkit/bundle_readme.md"))  # package data installed too
    check = subprocess.run([str(py), "-m", "pip", "check"], capture_output=True, text=True, timeout=300)
    assert check.returncode == 0, check.stdout + check.stderr  # every declared dependency resolved

    # lesson 01 as a student opens it: a kernel of the venv's Python, started in lessons/
    lesson = nbformat.read(bundle / "lessons" / f"{LESSON}.ipynb", as_version=4)
    solution = contract.read(REPO / "solutions" / f"{LESSON}.ipynb")
    stub = next(lesson.cells[e.index].source for e in contract.exercises(lesson) if e.name == "q1_l2_penalty")
    mine = next(solution.cells[e.index].source for e in contract.exercises(solution) if e.name == "q1_l2_penalty")
    setup = next(c.source for c in lesson.cells if c.cell_type == "code")
    nb = nbformat.v4.new_notebook(metadata=lesson.metadata)
    nb.cells = [
        nbformat.v4.new_code_cell(s)
        for s in (
            setup,
            "import labkit, sys; print('labkit from', labkit.__file__); print('python', sys.executable)",
            stub,
            'check("q1_l2_penalty")',
            mine,
            'check("q1_l2_penalty")',
        )
    ]
    path = tmp_path / "setup_and_check.ipynb"
    nbformat.write(nb, path)
    lessons = bundle / "lessons"
    env = {**os.environ, "PATH": f"{venv / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}", "VIRTUAL_ENV": str(venv)}
    env.pop("PYTHONPATH", None)  # as after `source .venv/bin/activate`: nothing of this checkout on the path
    code = (
        "import sys, nbformat; from nbclient import NotebookClient\n"
        "nb = nbformat.read(sys.argv[1], as_version=4)\n"
        "NotebookClient(nb, timeout=300, kernel_name='python3', resources={'metadata': {'path': sys.argv[2]}})"
        ".execute()\nnbformat.write(nb, sys.argv[1])\n"
    )
    run = subprocess.run(
        [str(py), "-c", code, str(path), str(lessons)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=lessons,
        env=env,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    out = ["".join(o.get("text", "") for o in c.outputs) for c in nbformat.read(path, as_version=4).cells]
    assert "labkit ready" in out[0]
    assert f"labkit from {venv}" in out[1] and f"python {venv}" in out[1], out[1]
    assert "not written yet" in out[3] and "✓" not in out[3], out[3]
    assert re.search(r"q1_l2_penalty: (\d+)/\1 public checks passed", out[5]), out[5]


def test_the_bundle_holds_no_grader_only_module_and_lesson_code_never_imports_the_grader(tmp_path):
    """Issue 33: code only hidden checks import (cases, audits, diagnoses) lives in tests/autograder/labkit_hidden,
    never in the shipped package; ``write_bundle`` refuses a bundle that would carry such a module."""
    assert release.grader_only_code(REPO, REPO / "labkit", sorted((REPO / "lessons").glob("*.ipynb"))) == []
    course = tmp_path / "course"
    pkg = course / "labkit"
    (pkg / "maze").mkdir(parents=True)
    (course / "tests" / "autograder").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "maze" / "__init__.py").write_text("from labkit.maze.env import MazeEnv\n")
    (pkg / "maze" / "env.py").write_text("class MazeEnv: ...\n")
    (pkg / "session.py").write_text("from labkit.maze import MazeEnv\n")  # shipped code that uses the env
    (pkg / "maze" / "cases.py").write_text("from labkit.maze.draws import draw\n")  # a case module and what it uses
    (pkg / "maze" / "draws.py").write_text("def draw(rng): ...\n")
    (pkg / "maze" / "audit.py").write_text("from labkit.grader.authoring import check\n")
    (course / "tests" / "autograder" / "03_maze_dqn.py").write_text(
        "from labkit.maze import MazeEnv\nfrom labkit.maze.cases import x\nimport labkit.maze.audit\n"
    )
    problems = release.grader_only_code(course, pkg, [])
    assert problems == [
        "labkit.maze.audit is imported only by hidden checks",
        "labkit.maze.cases is imported only by hidden checks",
        "labkit.maze.draws is imported only by hidden checks",
        "labkit.maze.audit (lesson code) imports the grader",
    ], problems
