"""Packaging by the convention: the wheel built from the repo installs with the dependencies it
declares (pyproject.toml, constrained by the environment.txt lock) into a fresh venv, and every labkit
module imports there; the torch-free instructor side (contract, release, reports, grader load /
score / record, `labkit release --check`) runs on Python 3.11, 3.12 and 3.13 without torch, MuJoCo
or Gymnasium installed.

These create virtual environments and install from pip's configured indexes (about a minute each
on a warm pip cache; see the README's Requirements)."""

from __future__ import annotations

import glob
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from conftest import REPO, require

PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
LESSON_ONLY = {"torch", "mujoco", "gymnasium"}  # what only the lessons import; the instructor side must not
VERSIONS = ("3.11", "3.12", "3.13")


def run(cmd, **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=600, **kw)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))}\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    return proc


def name_of(requirement: str) -> str:
    return re.split(r"[\s<>=!~\[;]", requirement.strip(), maxsplit=1)[0].lower()


def find_python(version: str) -> str | None:
    """An interpreter of this version: pyenv's (the course machines have all three), else PATH's
    python3.X (pyenv's shims are on PATH but fail for versions not selected, hence the probe)."""
    if sys.version_info[:2] == tuple(map(int, version.split("."))):
        return sys.executable
    candidates = sorted(glob.glob(os.path.expanduser(f"~/.pyenv/versions/{version}.*/bin/python")))[::-1]
    candidates += [p for p in [shutil.which(f"python{version}")] if p]
    for candidate in candidates:
        probe = subprocess.run(
            [candidate, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"], capture_output=True, text=True
        )
        if probe.returncode == 0 and probe.stdout.strip() == version:
            return candidate
    return None


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """labkit's wheel, built from a copy of the package files (the working tree stays clean)."""
    src, dist = tmp_path_factory.mktemp("src"), tmp_path_factory.mktemp("dist")
    shutil.copytree(REPO / "labkit", src / "labkit", ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, src / name)
    run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", dist, src])
    (built,) = dist.glob("labkit-*.whl")
    return built


@pytest.fixture(scope="module")
def lock(tmp_path_factory) -> Path:
    """environment.txt as pip constraints: the tested versions, without its `-e .` line."""
    lines = [
        ln
        for ln in (REPO / "environment.txt").read_text().splitlines()
        if ln.strip() and not ln.lstrip().startswith(("#", "-e", "."))
    ]
    path = tmp_path_factory.mktemp("lock") / "constraints.txt"
    path.write_text("\n".join(lines) + "\n")
    return path


def fresh_venv(python: str, where: Path) -> Path:
    run([python, "-m", "venv", where])  # no system site-packages: only what is installed next
    return where / "bin" / "python"


IMPORT_ALL = r"""
import importlib, pkgutil, sys
import labkit
skip = set(sys.argv[1:])
failed = {}
for m in pkgutil.walk_packages(labkit.__path__, "labkit."):
    if m.name == "labkit.__main__" or m.name.split(".")[1] in skip or m.name in skip:
        continue
    try:
        importlib.import_module(m.name)
    except Exception as exc:
        failed[m.name] = f"{type(exc).__name__}: {exc}"
assert not failed, failed
print(len([m for m in sys.modules if m.startswith("labkit")]), "labkit modules imported")
"""

PUBLIC_CHECK = r"""
import sys
import labkit
from labkit import contract
from labkit.selfcheck import run_checks
nb = contract.read(sys.argv[1])
ns = {}
setup_cell = next(c for c in nb.cells if c.cell_type == "code")   # imports torch, labkit.l2reg, ...
exec(compile(setup_cell.source, "setup", "exec"), ns)
(q1,) = [e for e in contract.exercises(nb) if e.name == "q1_l2_penalty"]
exec(compile(nb.cells[q1.index].source, "q1", "exec"), ns)
results = run_checks("q1_l2_penalty", ns, "01_l2_regularization")
assert results and all(r[1] == "passed" for r in results), results
print("public check q1_l2_penalty:", len(results), "passed")
"""


def test_wheel_installs_with_declared_dependencies_and_imports(wheel, lock, tmp_path):
    """Every module imports from a wheel install with [grader,reports]: nothing undeclared is needed."""
    py = fresh_venv(sys.executable, tmp_path / "venv")
    run([py, "-m", "pip", "install", "-q", f"{wheel}[grader,reports]", "-c", lock])
    # dask_backend needs the [dask] extra (tests/test_dask.py covers it in the course environment)
    out = run([py, "-c", IMPORT_ALL, "labkit.grader.backends.dask_cluster"], cwd=tmp_path).stdout
    assert "labkit modules imported" in out
    out = run([py, "-c", PUBLIC_CHECK, REPO / "solutions" / "01_l2_regularization.ipynb"], cwd=tmp_path).stdout
    assert "passed" in out
    labkit = tmp_path / "venv" / "bin" / "labkit"  # the console script
    assert "release" in run([labkit, "--help"]).stdout
    run([labkit, "release", "--check", "--root", REPO])


INSTRUCTOR = r"""
import importlib.util, json, sys, tempfile
from pathlib import Path
root = Path(sys.argv[1])
for name in ("torch", "mujoco", "gymnasium"):
    assert importlib.util.find_spec(name) is None, f"{name} is installed: this run must be torch-free"
from labkit import contract, release
from labkit.cli import main
from labkit.grader.sandboxed import load
from labkit.grader.records import record
from labkit.grader.judging import score
from labkit.grader.records.results import Result, Scored, SubmissionStatus
from labkit.report import render_html
lesson = "01_l2_regularization"
path = root / "solutions" / f"{lesson}.ipynb"
nb = contract.read(path)
exercises = contract.exercises(nb)
student = contract.to_student(nb)
assert exercises and len(contract.exercises(student)) == len(exercises)
assert release.drift(root) == [], release.drift(root)
assert main(["release", "--check", "--root", str(root)]) == 0
loaded = load.load(path, path.read_bytes())
assert loaded.ok and loaded.lesson == lesson, loaded.status
outcomes = [score.zero(e.name, e.points, "not-implemented", "not written yet") for e in exercises]
points, max_points = score.total(outcomes)
assert points == 0 and max_points == sum(e.points for e in exercises)
result = Scored(Result("s1", lesson, str(path), "k1", None, SubmissionStatus.GRADED, "", points, max_points,
                       tuple(outcomes)))
out = Path(tempfile.mkdtemp())
record.write_outputs(out, result, "<html></html>")
record.write_csv(out, [result], *record.columns([result]))
assert json.loads((out / "results" / "s1" / f"{lesson}.json").read_text())["max_score"] == max_points
assert (out / "grades.csv").read_text().startswith("student,lesson,points")
page = render_html(nb)
assert "<html" in page.lower() and len(page) > 10_000
print("instructor side ok on", sys.version.split()[0], "torch loaded:", "torch" in sys.modules)
"""


def torch_free_requirements() -> list[str]:
    """What the instructor side needs: the declared dependencies minus the lessons-only ones, plus
    the [grader] and [reports] extras (with their declared ranges)."""
    extras = PYPROJECT["project"]["optional-dependencies"]
    reqs = PYPROJECT["project"]["dependencies"] + extras["grader"] + extras["reports"]
    return [r for r in reqs if name_of(r) not in LESSON_ONLY]


@pytest.mark.parametrize("version", VERSIONS)
def test_torch_free_instructor_side(version, wheel, tmp_path):
    python = find_python(version)
    require(python is not None, f"no Python {version}: install it (e.g. `pyenv install {version}`)")
    py = fresh_venv(python, tmp_path / "venv")
    run([py, "-m", "pip", "install", "-q", "--no-deps", wheel])
    run([py, "-m", "pip", "install", "-q", *torch_free_requirements()])
    out = run([py, "-c", INSTRUCTOR, REPO], cwd=tmp_path).stdout
    assert f"instructor side ok on {version}" in out and "torch loaded: False" in out
    labkit = tmp_path / "venv" / "bin" / "labkit"
    run([labkit, "release", "--check", "--root", REPO])
    run(
        [
            py,
            "-c",
            IMPORT_ALL,
            "l2reg",
            "maze",
            "mbrl",
            "humanoid",
            "gan",
            "w2v",
            "labkit.grader.backends.dask_cluster",
        ],
        cwd=tmp_path,
    )


def test_declared_ranges_admit_the_lock():
    """environment.txt (the lock) satisfies every declared range, so `pip install -r environment.txt`
    and a plain `pip install labkit[...]` agree on what works."""
    from packaging.requirements import Requirement

    pins = {}
    for ln in (REPO / "environment.txt").read_text().splitlines():
        if "==" in ln and not ln.lstrip().startswith("#"):
            name, version = ln.split("#")[0].strip().split("==")
            pins[name.lower()] = version
    extras = PYPROJECT["project"]["optional-dependencies"]
    declared = PYPROJECT["project"]["dependencies"] + [
        r for v in extras.values() for r in v if not r.startswith("labkit")
    ]
    for text in declared:
        req = Requirement(text)
        if req.name.lower() in pins:
            assert req.specifier.contains(pins[req.name.lower()], prereleases=True), (text, pins[req.name.lower()])
    missing = {name_of(r) for r in PYPROJECT["project"]["dependencies"]} - set(pins)
    assert not missing, f"declared but not pinned in environment.txt: {missing}"
