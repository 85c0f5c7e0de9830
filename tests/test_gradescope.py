"""``labkit gradescope`` (issue 12): the zip Gradescope accepts — setup.sh and run_autograder at its root,
no solution notebook — run in a temporary AUTOGRADER_ROOT, scores each exercise exactly as ``labkit
grade`` does on the same notebook and seed: the solution at full marks, the blank lesson at zero.

The container is imitated as the course's test of the student bundle does (tests/test_bundle.py): a venv
with ``--system-site-packages`` in ``ROOT/venv``, into which the zip's ``requirements.txt`` (ending in
``.``) installs the *zip's* labkit, so run_autograder grades with the bundled package, away from this
checkout. ROOT lies under /var/tmp, not /tmp: the kernel's sandbox mounts a private /tmp, which would
hide a venv there (on Gradescope it is /autograder/venv).
"""
from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest
from conftest import REPO, with_cell
from hostile import fallback

from labkit.grader.backends import gradescope
from labkit.grader.sandboxed import sandbox
from labkit.grader.records.lessons import Lesson

LESSON = "01_l2_regularization"
SEED = 2024


@pytest.fixture(scope="module")
def autograder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("zip") / "autograder.zip"
    proc = subprocess.run([sys.executable, "-m", "labkit", "gradescope", LESSON, "-o", str(out), "--seed", str(SEED)],
                          cwd=REPO, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def container(autograder):
    """AUTOGRADER_ROOT with the zip in source/ and a venv holding the zip's labkit; yields a function
    that grades one notebook there (as Gradescope: a fresh submission/ and results/) -> results.json."""
    root = Path(tempfile.mkdtemp(prefix="labkit-gs-", dir="/var/tmp"))
    os.chmod(root, 0o755)
    subprocess.run(["unzip", "-q", str(autograder), "-d", str(root / "source")], check=True)  # keeps the modes
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(root / "venv")], check=True)
    pip = subprocess.run([str(root / "venv" / "bin" / "python"), "-m", "pip", "install", "-q", "-r", "requirements.txt"],
                         cwd=root / "source", capture_output=True, text=True, timeout=600)
    assert pip.returncode == 0, pip.stderr[-3000:]

    def raw(notebook: Path, path_first: str | None = None, public: bool = False) -> subprocess.CompletedProcess:
        """run_autograder on ``notebook``; ``path_first``: a folder put first on PATH (a failing bwrap);
        ``public``: where every user can run the venv's Python (fallback.public_python)."""
        for d in ("submission", "results"):
            shutil.rmtree(root / d, ignore_errors=True)
        (root / "submission").mkdir()
        shutil.copy(notebook, root / "submission" / notebook.name)
        script = root / "source" / "run_autograder"  # Gradescope copies it to ROOT/run_autograder
        # nbconvert looks for its templates under sys.prefix, the venv's; this venv borrows the
        # system's nbconvert, whose templates lie under the base prefix (a real venv has its own)
        env = dict(os.environ, AUTOGRADER_ROOT=str(root), JUPYTER_PATH=str(Path(sys.base_prefix) / "share" / "jupyter"))
        if path_first:
            env["PATH"] = f"{path_first}:{env['PATH']}"
        argv = fallback.public_python(str(root / "venv" / "bin" / "python"), [str(script)]) if public else [str(script)]
        return subprocess.run(argv, cwd=root, env=env, capture_output=True, text=True, timeout=900)

    def run(notebook: Path, **kw) -> tuple[dict, str]:
        proc = raw(notebook, **kw)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
        return json.loads((root / "results" / "results.json").read_text()), proc.stdout

    run.raw = raw
    yield run, root
    shutil.rmtree(root, ignore_errors=True)


def test_zip_has_the_scripts_at_its_root_and_no_solutions(autograder):
    with zipfile.ZipFile(autograder) as z:
        infos = {i.filename: i for i in z.infolist()}
        record = Lesson.from_dict(json.loads(z.read(f"autograder/{LESSON}.lesson.json")))
        config = json.loads(z.read("autograder/config.json"))
        requirements = z.read("requirements.txt").decode()
    for script in ("setup.sh", "run_autograder"):
        assert script in infos and (infos[script].external_attr >> 16) & 0o111, f"{script} is not an executable at the root"
    assert not [n for n in infos if n.startswith("solutions/") or "/solutions/" in n or n.endswith(".ipynb")]
    assert config == {"seed": SEED, "lessons": [LESSON], "labkit": config["labkit"]}
    assert record.solution is None and record.hidden_source == (REPO / "tests" / "autograder" / f"{LESSON}.py").read_text()
    # only exercise cells another exercise USES ship their code (01: q1 and q2 by others, q4 by q5)
    shipped = {ex for ex, (_, src) in record.trusted.items() if src}
    assert shipped == {"q1_l2_penalty", "q2_l2_penalty_grad", "q4_train"}
    assert "torch==" in requirements and requirements.rstrip().endswith(".") and "pytest" not in requirements
    for script in ("setup.sh", "run_autograder"):
        assert subprocess.run(["bash", "-n", "-c", gradescope.SCRIPTS[script]]).returncode == 0


def test_run_autograder_scores_what_labkit_grade_scores(container, tmp_path):
    run, root = container
    subs = tmp_path / "subs"
    for who, folder in (("solution", "solutions"), ("blank", "lessons")):
        (subs / who).mkdir(parents=True)
        shutil.copy(REPO / folder / f"{LESSON}.ipynb", subs / who / f"{LESSON}.ipynb")
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "labkit", "grade", str(subs), "-o", str(out), "--seed", str(SEED),
                           "-j", "2", "--quiet"], cwd=REPO, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(out / "grades.csv") as f:
        rows = {r["student"]: r for r in csv.DictReader(f)}
    exercises = [e for e in rows["solution"] if e.startswith("q")]
    assert len(exercises) == 5
    for who in ("solution", "blank"):
        results, stdout = run(subs / who / f"{LESSON}.ipynb")
        scored = {t["name"]: t for t in results["tests"] if "max_score" in t}
        assert sorted(scored) == sorted(exercises)
        for ex in exercises:
            assert scored[ex]["score"] == float(rows[who][ex]), (who, ex, scored[ex]["output"], stdout[-3000:])
        assert results["score"] == float(rows[who]["points"])
        written = [t for t in results["tests"] if "manual" in t.get("tags", [])]
        assert [t["name"].split(":")[0] for t in written] == ["w1", "w2"] and all("score" not in t for t in written)
        assert "sandbox: bubblewrap" in results["output"] and results["stdout_visibility"] == "hidden"
        assert "bubblewrap sandbox): uid 6" in results["output"] and "own namespaces: pid, mnt, net" in results["output"]
        assert results["extra_data"]["seed"] == SEED and f"{LESSON}: graded" in stdout
    assert rows["solution"]["points"] == rows["solution"]["max_points"] == "11"
    assert rows["blank"]["points"] == "0"
    # the kernel's uid (root grades, kernels run as 61000 + slot) can neither read the evidence nor write results
    for path, mode in ((root / "source" / "autograder" / f"{LESSON}.reference.json", "r"),
                       (root / "results" / "results.json", "a")):
        denied = subprocess.run(["/bin/sh", "-c", f"cat {path} > /dev/null" if mode == "r" else f": >> {path}"],
                                user=61000, group=61000, capture_output=True, text=True)
        assert denied.returncode != 0 and "Permission denied" in denied.stderr, (path, mode)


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


# ---------------------------------------------------------------- bubblewrap made to fail (issue 20)
def attacked_solution(tmp_path: Path, root: Path) -> tuple[Path, Path]:
    """The solution plus an attacker's cell (tests/hostile/fallback.py); returns (notebook, report file)."""
    from labkit import contract

    report = fallback.spy_folder() / "report.json"
    cell = fallback.attack_cell([str(root / "source")], [str(root / "results" / "results.json"),
                                str(root / "results" / "forged.json"), str(root / "source" / "autograder" / "config.json")],
                                report)
    nb = with_cell(contract.read(REPO / "solutions" / f"{LESSON}.ipynb"), cell)
    path = tmp_path / f"{LESSON}.ipynb"
    path.write_text(contract.dumps(nb), encoding="utf-8")
    return path, report


def test_fallback_refuses_a_python_the_kernels_uid_cannot_run(container, tmp_path):
    """bwrap fails and the venv's Python lies in a folder other users cannot pass (as pyenv under /root):
    run_autograder refuses before grading, naming the folder and the fix, and writes no results.json."""
    run, root = container
    notebook, report = attacked_solution(tmp_path, root)
    os.chmod(root / "venv", 0o700)
    try:
        proc = run.raw(notebook, path_first=fallback.failing_bwrap(tmp_path / "bin"))
    finally:
        os.chmod(root / "venv", 0o755)
        shutil.rmtree(report.parent)
    assert proc.returncode != 0
    assert "refusing to grade" in proc.stderr and f"cannot pass through {root / 'venv'} (mode 700" in proc.stderr, proc.stderr
    assert "install a Python every user can run" in proc.stderr and "apt-get install python3.11" in proc.stderr
    assert not (root / "results" / "results.json").exists() and not fallback.survivors()


def test_setup_checks_at_build_time_that_the_kernels_uid_can_run_python(container):
    """setup.sh's last step (``python -m labkit.grader.backends.gradescope --check``) fails the image's build when
    the kernel's uid cannot run the venv's Python, and passes (measuring the fallback too) when it can."""
    run, root = container
    check = [str(root / "venv" / "bin" / "python"), "-m", "labkit.grader.backends.gradescope", "--check"]
    assert "gradescope --check" in gradescope.SCRIPTS["setup.sh"]
    env = dict(os.environ, AUTOGRADER_ROOT=str(root))
    os.chmod(root / "venv", 0o700)
    try:
        bad = subprocess.run(check, env=env, capture_output=True, text=True, timeout=300)
    finally:
        os.chmod(root / "venv", 0o755)
    assert bad.returncode == 1 and f"cannot pass through {root / 'venv'}" in bad.stderr, bad.stderr
    good = subprocess.run(fallback.public_python(check[0], check), env=env, capture_output=True, text=True, timeout=300)
    assert good.returncode == 0, good.stderr[-3000:]
    assert "bubblewrap sandbox): uid 6" in good.stdout and "without bubblewrap: isolation (measured as the kernel, NO sandbox): uid 6" in good.stdout


def test_fallback_kernel_is_unprivileged_reads_nothing_and_leaves_nothing(container, tmp_path):
    """bwrap fails, the Python is one every user can run: the attacker's kernel is not root, reads no file
    of source/, writes neither results/ nor the data, its planted files and setsid child are gone when
    run_autograder exits, results.json says what was measured — and the solution keeps full marks."""
    run, root = container
    notebook, report = attacked_solution(tmp_path, root)
    results, stdout = run(notebook, path_first=fallback.failing_bwrap(tmp_path / "bin"), public=True)
    assert not fallback.survivors(), "a process the submission started outlived run_autograder"
    found = json.loads(report.read_text())
    shutil.rmtree(report.parent)
    assert found["uid"] != 0 and found["euid"] != 0 and found["groups"] == [], found
    assert found["read"] == [] and found["wrote"] == [], found
    assert found["planted"] and not fallback.planted(), "files it planted in the shared /tmp outlived it"
    assert results["score"] == 11, stdout[-3000:]
    how = results["output"]
    assert "Limits(sandbox=False)" in how and f"NO sandbox): uid {found['uid']}, not root" in how, how
    assert f"{root / 'source'}: read refused, not writable" in how and f"{root / 'results'}: read refused, not writable" in how
    assert f"every process of uid {found['uid']} is killed" in how
    assert json.loads((root / "results" / "results.json").read_text())["score"] == 11


def test_a_submission_without_the_lessons_notebook_gets_zero_and_says_why(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "notes.txt").write_text("forgot the notebook")
    path, why = gradescope.pick(gradescope.notebooks(tmp_path / "sub"), LESSON, 1)
    assert path is None and f"upload {LESSON}.ipynb" in why and "no .ipynb file" in why
