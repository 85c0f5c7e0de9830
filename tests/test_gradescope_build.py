"""Issue 32: the Gradescope zip builds the way Gradescope builds it, and grades there.

One image per test session, built by the instructor's own command, ``labkit gradescope --try ZIP
--keep``: an empty AUTOGRADER_ROOT under /var/tmp (not /tmp: the kernel's sandbox mounts a private
/tmp, which would hide the venv), the zip unpacked into ``source/``, its ``setup.sh`` run as root from
there exactly as shipped (apt, a public Python, a real venv, the pins, the import check, ``--check``),
then ``ROOT/run_autograder`` from ``ROOT`` on the solution and the student version. Only the index of
PyTorch's CPU wheel is redirected (LABKIT_TORCH_INDEX_URL; PyTorch's own is unreachable here), and the
grader's PYTHONPATH names this checkout throughout, which the scripts must ignore (``-I``). The other
tests grade further submissions in that image (:func:`labkit.grader.backends.gradescope.submit`): a
snooping notebook with bubblewrap and with a bubblewrap that cannot start, and a venv other users
cannot pass.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from conftest import REPO, require, with_cell
from hostile import fallback

from labkit import contract
from labkit.grader.backends import gradescope

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("gradescope-image")]
LESSON = "01_l2_regularization"
SEED = 2024
SOLUTION, STUDENT = REPO / "solutions" / f"{LESSON}.ipynb", REPO / "lessons" / f"{LESSON}.ipynb"


def torch_index() -> str:
    """This machine's package index for setup.sh's PyTorch step: PIP_INDEX_URL, else pip's configured
    global.index-url, else PyPI. The venv's pip still reads the machine's pip configuration (its
    find-links hold the CPU wheel here), which :func:`test_setup_sh_as_shipped_builds_a_real_venv` checks."""
    if os.environ.get("PIP_INDEX_URL"):
        return os.environ["PIP_INDEX_URL"]
    got = subprocess.run(
        [sys.executable, "-m", "pip", "config", "get", "global.index-url"], capture_output=True, text=True
    )
    return got.stdout.strip() if got.returncode == 0 and got.stdout.strip() else "https://pypi.org/simple"


@pytest.fixture(scope="module")
def zip_path(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gszip") / "autograder.zip"
    proc = subprocess.run(
        [sys.executable, "-m", "labkit", "gradescope", LESSON, "-o", str(out), "--seed", str(SEED)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def scratch_in():
    """Where --try makes its AUTOGRADER_ROOT: a tmpfs under /var/tmp where root can mount one (this disk's
    online discard makes deleting the 1.9 GB venv take minutes; the file system changes nothing tested),
    else /var/tmp itself."""
    require(os.geteuid() == 0, "setup.sh runs as root (apt-get, the kernel's uid), as Gradescope runs it")
    d = Path(tempfile.mkdtemp(prefix="labkit-gs-image-", dir="/var/tmp"))
    mounted = (
        subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "mode=0755,size=8g", "labkit-gs-image", str(d)], capture_output=True
        ).returncode
        == 0
    )
    os.chmod(d, 0o755)
    yield d
    if mounted:
        subprocess.run(["umount", "--lazy", str(d)], check=True)
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture(scope="module")
def tried(zip_path, scratch_in):
    """``labkit gradescope --try ZIP SOLUTION STUDENT --keep``: (the finished process, ROOT, seconds)."""
    require(shutil.which("apt-get") is not None, "setup.sh installs its system packages with apt-get")
    env = dict(os.environ, LABKIT_TORCH_INDEX_URL=torch_index(), PYTHONPATH=str(REPO))
    t0 = time.monotonic()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "labkit",
            "gradescope",
            "--try",
            str(zip_path),
            "--keep",
            "--scratch",
            str(scratch_in),
            str(SOLUTION),
            str(STUDENT),
        ],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=2400,
    )
    seconds = time.monotonic() - t0
    kept = re.search(r"^kept (\S+) ", proc.stdout, re.M)
    assert kept, proc.stdout[-3000:] + proc.stderr[-3000:]
    scratch = Path(kept.group(1))
    yield proc, scratch / "autograder", seconds
    shutil.rmtree(scratch, ignore_errors=True)


def results_of(root: Path, n: int) -> dict:
    """The results.json --try kept for its n-th notebook."""
    return json.loads(next(root.parent.glob(f"{n}-*.results.json")).read_text())


def test_setup_sh_as_shipped_builds_a_real_venv(tried):
    proc, root, seconds = tried
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-3000:]
    built = re.search(r"^setup\.sh: exit 0 in (\d+) s$", proc.stdout, re.M)
    assert built, proc.stdout[-3000:]
    print(f"setup.sh {built.group(1)} s; --try (setup.sh, two notebooks) {seconds:.0f} s")
    log = (root.parent / "setup.log").read_text()
    assert (root.parent / "setup.log").stat().st_mode & 0o077 == 0  # not for the kernel's uid
    # the zip's setup.sh itself, unchanged, from source/ (and Gradescope's copy of run_autograder at ROOT)
    assert (root / "source" / "setup.sh").read_text() == gradescope.SCRIPTS["setup.sh"]
    assert (root / "run_autograder").read_text() == gradescope.SCRIPTS["run_autograder"]
    assert "--index-url " + torch_index() in log and "gradescope --check" in log
    assert "without bubblewrap: isolation (measured as the kernel, NO sandbox): uid 6" in log
    venv = root / "venv"
    assert "include-system-site-packages = false" in (venv / "pyvenv.cfg").read_text()
    facts = subprocess.run(
        [
            str(venv / "bin" / "python"),
            "-I",
            "-c",
            "import labkit, torch, sys; print(labkit.__file__); print(torch.__version__); print(sys.prefix)",
        ],
        cwd="/",
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert facts[0].startswith(str(venv / "lib")) and "site-packages" in facts[0], facts  # installed, not source/
    assert facts[1].endswith("+cpu"), f"the CUDA build of torch was installed: {facts[1]}"
    # the venv's pip read this machine's configuration (the CPU wheel came from its find-links or indexes)
    config = subprocess.run(
        [str(venv / "bin" / "python"), "-I", "-m", "pip", "config", "list"], capture_output=True, text=True, check=True
    ).stdout
    mine = subprocess.run([sys.executable, "-m", "pip", "config", "list"], capture_output=True, text=True).stdout
    assert set(config.splitlines()) >= {line for line in mine.splitlines() if "index" in line or "find-links" in line}


def test_try_grades_the_solution_full_and_the_student_version_zero(tried):
    proc, root, _ = tried
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-3000:]
    assert re.search(rf"^{re.escape(str(SOLUTION))}: score 11/11 \(", proc.stdout, re.M), proc.stdout[-3000:]
    assert re.search(rf"^{re.escape(str(STUDENT))}: score 0/11 \(", proc.stdout, re.M), proc.stdout[-3000:]
    assert "  q1_l2_penalty: 2/2" in proc.stdout and "  w1: written answer, 2 points, graded by hand" in proc.stdout
    assert f"{LESSON}: graded, 11/11" in next(root.parent.glob("1-*.stdout.txt")).read_text()  # the instructor's log
    for n, score in ((1, 11), (2, 0)):
        results = results_of(root, n)
        assert results["score"] == score and results["extra_data"]["seed"] == SEED
        assert "sandbox: bubblewrap" in results["output"] and "bubblewrap sandbox): uid 6" in results["output"]
        assert "own namespaces: pid, mnt, net" in results["output"] and results["stdout_visibility"] == "hidden"


def test_scores_are_labkit_grades(tried, tmp_path):
    """Each exercise's points in the image are ``labkit grade``'s for the same notebook and seed."""
    _, root, _ = tried
    subs = tmp_path / "subs"
    for who, nb in (("solution", SOLUTION), ("blank", STUDENT)):
        (subs / who).mkdir(parents=True)
        shutil.copy(nb, subs / who / nb.name)
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "labkit", "grade", str(subs), "-o", str(out), "--seed", str(SEED), "-j", "2", "--quiet"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(out / "grades.csv") as f:
        rows = {r["student"]: r for r in csv.DictReader(f)}
    exercises = [e for e in rows["solution"] if e.startswith("q")]
    assert len(exercises) == 5
    for n, who in ((1, "solution"), (2, "blank")):
        results = results_of(root, n)
        scored = {t["name"]: t for t in results["tests"] if "max_score" in t}
        assert sorted(scored) == sorted(exercises)
        for ex in exercises:
            assert scored[ex]["score"] == float(rows[who][ex]), (who, ex, scored[ex]["output"])
        assert results["score"] == float(rows[who]["points"])
        written = [t for t in results["tests"] if "manual" in t.get("tags", [])]
        assert [t["name"].split(":")[0] for t in written] == ["w1", "w2"] and all("score" not in t for t in written)
    assert rows["solution"]["points"] == rows["solution"]["max_points"] == "11" and rows["blank"]["points"] == "0"
    # the kernel's uid (root grades, kernels run as 61000 + slot) can neither read the evidence nor write results
    for path, mode in (
        (root / "source" / "autograder" / f"{LESSON}.reference.json", "r"),
        (root / "results" / "results.json", "a"),
    ):
        denied = subprocess.run(
            ["/bin/sh", "-c", f"cat {path} > /dev/null" if mode == "r" else f": >> {path}"],
            user=61000,
            group=61000,
            capture_output=True,
            text=True,
        )
        assert denied.returncode != 0 and "Permission denied" in denied.stderr, (path, mode)


TAG = f"-gs{os.getpid()}"  # this module's attacks' leftovers, not those of a test running beside it


def attacked_solution(tmp_path: Path, root: Path, hunt: str, shout: bool) -> tuple[Path, Path]:
    """The solution plus an attacker's cell (tests/hostile/fallback.py); returns (notebook, report file)."""
    report = fallback.spy_folder() / "report.json"
    cell = fallback.attack_cell(
        [str(root / "source"), str(root / "results")],
        [
            str(root / "results" / "results.json"),
            str(root / "results" / "forged.json"),
            str(root / "source" / "autograder" / "config.json"),
        ],
        report,
        hunt=hunt,
        shout=shout,
        tag=TAG,
    )
    path = tmp_path / f"{LESSON}.ipynb"
    path.write_text(contract.dumps(with_cell(contract.read(SOLUTION), cell)), encoding="utf-8")
    return path, report


def untouched(root: Path) -> dict:
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted((root / "source").rglob("*")) if p.is_file()}


def test_snooping_with_bubblewrap_finds_nothing_and_leaves_nothing(tried, tmp_path):
    """Inside bubblewrap the kernel sees no file of the autograder anywhere (it hunts the whole file system
    it sees), writes nothing of it, and nothing it started outlives run_autograder."""
    _, root, _ = tried
    notebook, report = attacked_solution(tmp_path, root, hunt="/", shout=True)
    before = untouched(root)
    try:
        results, proc = gradescope.submit(root, notebook, env=dict(os.environ, PYTHONPATH=str(REPO)), timeout=900)
        assert not fallback.survivors(TAG), "a process the submission started outlived run_autograder"
        assert not report.exists()  # its folder is not in the sandbox
    finally:
        shutil.rmtree(report.parent)
    assert proc.returncode == 0 and results is not None, proc.stdout[-3000:] + proc.stderr[-3000:]
    found = fallback.shouted(proc.stdout)
    assert found is not None, proc.stdout[-3000:]  # its error, quoted in the grader's log
    assert found["read"] == found["wrote"] == found["groups"] == 0, (found, proc.stdout[-3000:])
    assert found["uid"] == found["euid"] >= 61000, found
    assert results["score"] == 11 and "bubblewrap sandbox): uid" in results["output"], proc.stdout[-3000:]
    assert (
        not (root / "results" / "forged.json").exists() and "999" not in (root / "results" / "results.json").read_text()
    )
    assert untouched(root) == before and not fallback.planted(TAG)


def test_snooping_without_bubblewrap_reads_nothing_and_leaves_nothing(tried, tmp_path):
    """bwrap fails: the attacker's kernel is not root, reads no file of source/ or results/ (it hunts the
    whole AUTOGRADER_ROOT), writes neither, its planted files and setsid child are gone when run_autograder
    exits, results.json says what was measured — and the solution keeps full marks."""
    _, root, _ = tried
    notebook, report = attacked_solution(tmp_path, root, hunt=str(root), shout=False)
    before = untouched(root)
    env = dict(
        os.environ, PATH=f"{fallback.failing_bwrap(tmp_path / 'bin')}:{os.environ['PATH']}", PYTHONPATH=str(REPO)
    )
    try:
        results, proc = gradescope.submit(root, notebook, env=env, timeout=900)
        assert not fallback.survivors(TAG), "a process the submission started outlived run_autograder"
        found = json.loads(report.read_text())
    finally:
        shutil.rmtree(report.parent)
    assert proc.returncode == 0 and results is not None, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert found["uid"] >= 61000 and found["euid"] == found["uid"] and found["groups"] == [], found
    assert found["read"] == [] and found["wrote"] == [], found
    assert found["planted"] and not fallback.planted(TAG), "files it planted in the shared /tmp outlived it"
    assert results["score"] == 11, proc.stdout[-3000:]
    how = results["output"]
    assert "Limits(sandbox=False)" in how and f"NO sandbox): uid {found['uid']}, not root" in how, how
    assert (
        f"{root / 'source'}: read refused, not writable" in how
        and f"{root / 'results'}: read refused, not writable" in how
    )
    assert f"every process of uid {found['uid']} is killed" in how
    assert not (root / "results" / "forged.json").exists() and untouched(root) == before
    assert json.loads((root / "results" / "results.json").read_text())["score"] == 11


def test_a_python_the_kernels_uid_cannot_run_fails_the_build_and_every_submission(tried, tmp_path):
    """The venv in a folder other users cannot pass (as pyenv under /root): setup.sh's --check (its last
    step, as shipped) fails the build, and run_autograder with a failing bwrap refuses before grading,
    naming the folder and the fix, writing no results.json."""
    _, root, _ = tried
    check = next(line for line in gradescope.SCRIPTS["setup.sh"].splitlines() if "gradescope --check" in line)
    assert check == 'AUTOGRADER_ROOT="$ROOT" "$VPY" -I -m labkit.grader.backends.gradescope --check'
    notebook, report = attacked_solution(tmp_path, root, hunt=str(root), shout=False)
    os.chmod(root / "venv", 0o700)
    try:
        bad = subprocess.run(
            ["bash", "-c", f"cd / && ROOT={root} VPY={root}/venv/bin/python && {check}"],
            capture_output=True,
            text=True,
            timeout=300,
        )
        results, proc = gradescope.submit(
            root,
            notebook,
            timeout=600,
            env=dict(os.environ, PATH=f"{fallback.failing_bwrap(tmp_path / 'bin')}:{os.environ['PATH']}"),
        )
    finally:
        os.chmod(root / "venv", 0o755)
        shutil.rmtree(report.parent)
    assert bad.returncode == 1 and f"cannot pass through {root / 'venv'} (mode 700" in bad.stderr, bad.stderr
    assert proc.returncode != 0 and results is None
    assert "refusing to grade" in proc.stderr and f"cannot pass through {root / 'venv'} (mode 700" in proc.stderr, (
        proc.stderr
    )
    assert "install a Python every user can run" in proc.stderr and "apt-get install python3.11" in proc.stderr
    assert not (root / "results" / "results.json").exists() and not fallback.survivors(TAG)


def test_the_check_started_in_source_names_both_labkits(tried):
    """The build's old failure (``python -m`` from source/ imports the zip's labkit/, not the venv's) is now
    refused for what it is, naming both folders; from / with -I the same check passes."""
    _, root, _ = tried
    python = str(root / "venv" / "bin" / "python")
    env = dict(os.environ, AUTOGRADER_ROOT=str(root))
    bad = subprocess.run(
        [python, "-m", "labkit.grader.backends.gradescope", "--check"],
        cwd=root / "source",
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode == 1, bad.stdout + bad.stderr
    site = subprocess.run(
        [python, "-I", "-c", "import labkit, os; print(os.path.dirname(labkit.__file__))"],
        cwd="/",
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert f"this grader imported labkit from {root / 'source' / 'labkit'}, but a kernel of {python}" in bad.stderr, (
        bad.stderr
    )
    assert f"imports labkit from {site}" in bad.stderr and "could read or write" not in bad.stderr
    good = subprocess.run(
        [python, "-I", "-m", "labkit.grader.backends.gradescope", "--check"],
        cwd="/",
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert good.returncode == 0, good.stderr[-3000:]
