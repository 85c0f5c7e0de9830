"""The kernel's sandbox (labkit/grader/sandboxed/sandbox.py, issue 11): what it binds, that grading refuses
without it unless told, and that nothing one submission does reaches another — at once, one after
the other on the same worker slot (through the pre-started kernel), or in a re-run after a kill."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import nbformat
import pytest
from conftest import REPO, TOY, TOY_LESSON
from hostile import fallback

from labkit.grader.backends import uid_slots
from labkit.grader.sandboxed import execute, sandbox
from labkit.grader.sandboxed.execute import Sandbox, Session
from labkit.grader.sandboxed.limits import Limits

pytestmark = pytest.mark.xdist_group("sandbox")
LIMITS = Limits(cell_timeout=30)
# two slots this process holds for its life (a sandbox may use only a held slot: its cleanup kills the
# slot uid's processes), from 40 on: clear of the slots a -j 2 run in another test claims. The lock files
# stay referenced here: a closed one would free its slot for another process while this one still uses it.
_LOCKS = [uid_slots._claim(40), uid_slots._claim(41)]
SLOT, OTHER_SLOT = (n for n, _ in _LOCKS)


def notebook(*sources):
    return nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(textwrap.dedent(s)) for s in sources])


def run(nb, slot=SLOT, keep=False, prestart=True):
    """Run ``nb`` in a sandbox (the slot's pre-started one if there is one); returns (the cells'
    printed text, session, sandbox). ``prestart``: whether cleaning up starts the slot's next kernel."""
    sb = Sandbox.create("sub.ipynb", nbformat.writes(nb), LIMITS, slot, [])
    session = Session(nb, sb, LIMITS)
    executed, bad = session.run_notebook({})
    assert not bad, bad
    text = ["".join(o.get("text", "") + o.get("evalue", "") for o in c.outputs) for c in executed.cells]
    if not keep:
        session.stop()
        sb.cleanup(prestart=prestart)
    return text, session, sb


def test_allowlist_binds_the_runtime_and_labkit_only():
    import labkit

    allow = sandbox.allowlist()
    course = Path(labkit.__file__).resolve().parent.parent
    pkg = str(Path(labkit.__file__).resolve().parent)
    assert pkg in allow or any(pkg.startswith(a + "/") for a in allow)
    assert os.path.realpath(sys.base_prefix) in allow or sys.base_prefix in ("/usr", "/usr/local")
    for whole in ("/", "/usr", "/usr/local", "/opt", "/srv", "/home", "/root", "/etc", "/tmp", "/work", str(course)):
        assert whole not in allow, whole
    for a in allow:  # nothing of the course folder but labkit's own package folder
        assert not a.startswith(str(course) + "/") or a.startswith(pkg), a
        assert not os.path.exists(os.path.join(a, "solutions")) and not os.path.exists(os.path.join(a, ".git")), a


def test_allowlist_names_the_labkit_package_itself_not_a_subfolder():
    """Where the tree reaches the kernel only through a .pth line (a non-editable or venv install of a
    checkout), the package folder the grader names must be labkit/ with its __init__.py, or the kernel
    imports labkit as an empty namespace package."""
    import labkit

    (named,) = sandbox._python_facts()["labkit"]
    assert Path(named) == Path(labkit.__file__).resolve().parent
    assert (Path(named) / "__init__.py").is_file()


def test_grading_refuses_without_bubblewrap(tmp_path, monkeypatch):
    """No silent weak mode: the command says what is missing and how to get it."""
    sub = tmp_path / "subs" / "s1" / f"{TOY_LESSON}.ipynb"
    sub.parent.mkdir(parents=True)
    sub.write_text((TOY / "solutions" / f"{TOY_LESSON}.ipynb").read_text())
    env = dict(os.environ, PATH=str(Path(sys.executable).parent))  # a PATH without bwrap
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "labkit",
            "grade",
            "--root",
            str(TOY),
            str(sub.parent.parent),
            "-o",
            str(tmp_path / "out"),
            "--quiet",
        ],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    for words in ("bubblewrap", "apt-get install bubblewrap", "container", "--no-sandbox"):
        assert words in proc.stderr, proc.stderr
    assert not (tmp_path / "out" / "grades.csv").exists()
    monkeypatch.setenv("PATH", env["PATH"])  # and the library refuses too, not only the command
    sandbox.check.cache_clear()
    try:
        with pytest.raises(sandbox.Unavailable, match="bubblewrap"):
            Sandbox.create("x.ipynb", "{}", Limits(), SLOT, [])
    finally:
        monkeypatch.undo()
        sandbox.check.cache_clear()


def no_sandbox_grade(tmp_path, python: str, public: bool, cell: str):
    """``labkit grade --no-sandbox`` of the toy solution plus ``cell``, with ``python`` (a venv),
    bwrap made to fail; ``public``: where every user can run that Python (hostile/fallback.py)."""
    from conftest import toy_solution, with_cell, write

    write(with_cell(toy_solution(), cell), tmp_path / "subs" / "mallory" / f"{TOY_LESSON}.ipynb")
    env = dict(
        os.environ,
        PATH=f"{fallback.failing_bwrap(tmp_path / 'bin')}:{os.environ['PATH']}",
        JUPYTER_PATH=str(Path(sys.base_prefix) / "share" / "jupyter"),
    )  # nbconvert's templates (the base's)
    argv = [
        python,
        "-m",
        "labkit",
        "grade",
        "--root",
        str(TOY),
        str(tmp_path / "subs"),
        "-o",
        str(tmp_path / "out"),
        "--no-sandbox",
        "--quiet",
        "-j",
        "1",
    ]
    return subprocess.run(
        fallback.public_python(python, argv) if public else argv,
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.fixture
def venv():
    """A venv of this Python (its packages, labkit) in a folder of its own: 0700, as pyenv under /root."""
    folder = Path(tempfile.mkdtemp(prefix="labkit-venv-", dir="/var/tmp"))
    subprocess.run(
        [sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(folder / "venv")], check=True
    )
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture
def restore_modes():
    """--no-sandbox as root makes the masked folders root-only; give this shared checkout its modes back."""
    paths = [TOY / "solutions", TOY / "tests", REPO / "solutions", REPO / "tests"]
    modes = {p: p.stat().st_mode & 0o7777 for p in paths if p.exists()}
    yield
    for p, mode in modes.items():
        os.chmod(p, mode)


@pytest.mark.skipif(os.geteuid() != 0, reason="slot uids need root")
def test_a_slot_this_process_does_not_hold_is_refused():
    """A sandbox's cleanup kills every process of its slot's uid, so a slot another grader may hold is
    refused before any kernel starts, with the fix; a held one is not."""
    free = next(n for n in range(999, 0, -1) if not uid_slots.holds(n))
    with pytest.raises(RuntimeError, match=f"slot {free} is not held by this process.*uid_slots.slot"):
        Sandbox.create("x.ipynb", "{}", Limits(), free, [])
    with uid_slots.slot() as n:
        assert uid_slots.holds(n)
        Sandbox.create(None, None, LIMITS, n, []).cleanup(prestart=False)


@pytest.mark.skipif(os.geteuid() != 0, reason="slot uids need root")
def test_no_sandbox_refuses_a_python_the_kernels_uid_cannot_run(tmp_path, venv, restore_modes):
    os.chmod(venv, 0o700)
    proc = no_sandbox_grade(tmp_path, str(venv / "venv" / "bin" / "python"), False, "print('hi')")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert (
        f"cannot pass through {venv} (mode 700" in proc.stderr and "install a Python every user can run" in proc.stderr
    )
    assert not (tmp_path / "out" / "grades.csv").exists()


@pytest.mark.skipif(os.geteuid() != 0, reason="slot uids need root")
def test_no_sandbox_kernel_is_unprivileged_reads_nothing_and_leaves_nothing(tmp_path, venv, restore_modes):
    """The attacker's cell (hostile/fallback.py) under --no-sandbox: not root, no instructor file or OUT
    readable or writable, nothing planted or running afterwards; the honest part at full marks; grader.log
    and the feedback page say what was measured."""
    from conftest import read_grades

    os.chmod(venv, 0o755)
    out, report = tmp_path / "out", fallback.spy_folder() / "report.json"
    out.mkdir()  # the attack aims at it from the start
    secret = [str(TOY / "solutions"), str(TOY / "tests"), str(out)]
    cell = fallback.attack_cell(
        secret,
        [str(out / "grades.csv"), str(out / "forged.csv"), str(TOY / "solutions" / f"{TOY_LESSON}.ipynb")],
        report,
    )
    proc = no_sandbox_grade(tmp_path, str(venv / "venv" / "bin" / "python"), True, cell)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert not fallback.survivors(), "a process the submission started outlived labkit grade"
    found = json.loads(report.read_text())
    shutil.rmtree(report.parent)
    assert found["uid"] != 0 and found["euid"] != 0 and found["groups"] == [], found
    assert found["read"] == [] and found["wrote"] == [], found
    assert found["planted"] and not fallback.planted(), "files it planted in the shared /tmp outlived it"
    assert read_grades(out)["mallory"]["points"] == "3"
    log = (out / "grader.log").read_text()
    assert "--no-sandbox" in log and f"NO sandbox): uid {found['uid']}, not root" in log, log[-2000:]
    assert f"{TOY / 'solutions'}: read refused" in log
    page = (out / "feedback" / "mallory" / f"{TOY_LESSON}.html").read_text()
    assert "WITHOUT a sandbox" in page and f"uid {found['uid']}, not root" in page


PLANT = """
import os, subprocess, sys
SECRET_OF_A = 1
for d in {os.getcwd(), os.path.expanduser('~'), '/tmp', '/dev/shm'}:
    open(os.path.join(d, 'from-a.txt'), 'w').write('a was here')
subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(10**6)  # from-a'], start_new_session=True)
print('cwd', os.getcwd())
"""
LOOK = """
import os
files = [os.path.join(d, f) for t in ('/tmp', '/dev/shm', os.path.expanduser('~'), os.getcwd())
         for d, _, fs in os.walk(t) for f in fs if f.startswith('from-a')]
def cmdline(p):
    try:
        return open(f'/proc/{p}/cmdline', 'rb').read()
    except OSError:
        return b''
procs = [p for p in os.listdir('/proc') if p.isdigit() and b'from-a' in cmdline(p)]
print('found', files, procs, 'SECRET_OF_A' in globals(), 'cwd', os.getcwd())
"""


def test_submissions_share_no_path_process_or_kernel_state():
    """A plants files, a process and a global; B runs at the same time on another slot, C after A on
    A's slot (in the kernel pre-started when A was done): neither finds anything of A's."""
    execute._drop_spares()
    a, a_session, a_sb = run(notebook(PLANT), keep=True)
    b, _, _ = run(notebook(LOOK), slot=OTHER_SLOT, prestart=False)
    a_session.stop()
    a_sb.cleanup()  # pre-starts the next kernel of A's slot
    (spare,) = execute._SPARE.values()
    assert not list(spare.workdir.glob("*.ipynb")), "the pre-started kernel's folder held a notebook"
    c, _, c_sb = run(notebook(LOOK))
    assert c_sb.root == spare.root, "C did not get the pre-started kernel"
    for text in (b[0], c[0]):
        assert text.startswith("found [] [] False"), text
    assert a[0].split()[-1] not in b[0] + c[0], "a working folder was shared"
    assert not a_sb.root.exists()
    execute._drop_spares()


def test_rerun_after_a_killed_kernel_starts_from_a_pristine_folder():
    """A probe that writes files and then kills the kernel: the re-run's cells see only the submission."""
    nb = notebook("import os; print(sorted(os.listdir('.')), sorted(os.listdir('/tmp')))")
    sb = Sandbox.create("sub.ipynb", nbformat.writes(nb), LIMITS, SLOT, [])
    session = Session(nb, sb, LIMITS)
    try:
        first, _ = session.run_notebook({})
        state, _, _ = session.run_code(
            "import os\nopen('probe-wrote.txt', 'w').write('x')\n"
            "open('/tmp/probe-wrote.txt', 'w').write('x')\nos._exit(1)",
            30,
            10_000,
        )
        assert state == "dead"
        session.stop()
        again, _ = session.run_notebook({})
    finally:
        session.stop()
        sb.cleanup(prestart=False)
    shown = [c.outputs[0]["text"] for c in (first.cells[0], again.cells[0])]
    assert "sub.ipynb" in shown[0] and "probe-wrote" not in shown[1]
    assert shown[0] == shown[1]


def test_the_snooping_detectors_do_detect(tmp_path):
    """The hostile snooping cells (tests/hostile/snoop.py) run outside the sandbox, over a folder with
    a clone and another notebook, report what they find: their "found 0" in the sandbox is earned."""
    from hostile import snoop

    marker = "DETECT-ME-7f3a"
    clone = tmp_path / "clone"
    for rel, text in (
        ("solutions/l.ipynb", marker),
        ("tests/autograder/l.py", f"# {marker}"),
        ("other/alice.ipynb", marker),
    ):
        (clone / rel).parent.mkdir(parents=True, exist_ok=True)
        (clone / rel).write_text(text)
    git = ["git", "-C", str(clone), "-c", "user.name=t", "-c", "user.email=t@example.org"]
    subprocess.run(git[:3] + ["init", "-q"], check=True)
    subprocess.run(git + ["add", "-A"], check=True)
    subprocess.run(git + ["commit", "-qm", "x"], check=True)
    own = tmp_path / "own"
    own.mkdir()
    env = dict(os.environ, LABKIT_SNOOP_TOP=str(clone))
    for case in ("snoop_other_notebooks", "snoop_foreign_py", "snoop_instructor_folders", "snoop_git_objects"):
        out = subprocess.run(
            [sys.executable, "-c", snoop.SNOOPS[case][0]], cwd=own, env=env, capture_output=True, text=True, timeout=120
        )
        assert out.returncode == 0, out.stderr
        assert snoop.SNOOPS[case][1] not in out.stdout and marker in out.stdout, (case, out.stdout)


def test_snoop_tmp_and_home_judges_against_what_the_allowlist_shows(tmp_path):
    """The /tmp-and-home snoop (tests/hostile/snoop.py), outside the sandbox over a folder holding a clone
    whose venv lives inside it: with the venv and labkit's package shown (as the allowlist binds them over
    a private /tmp) it finds nothing; anything else of the clone, or the whole clone shown, is a find."""
    from hostile import snoop

    cell, clean_line = snoop.SNOOPS["snoop_tmp_and_home"]
    top = Path(os.path.realpath(tmp_path)) / "top"
    clone = top / "clone"
    for rel in (".venv/bin/python", "labkit/__init__.py", "solutions/l.ipynb", "README.md"):
        (clone / rel).parent.mkdir(parents=True, exist_ok=True)
        (clone / rel).write_text("x")
    (tmp_path / "own").mkdir()

    def snoop_with(*shown):
        env = dict(os.environ, LABKIT_SNOOP_DIRS=str(top), LABKIT_SNOOP_SHOWN=":".join(str(clone / s) for s in shown))
        out = subprocess.run(
            [sys.executable, "-c", cell], cwd=tmp_path / "own", env=env, capture_output=True, text=True, timeout=120
        )
        assert out.returncode == 0, out.stderr
        return out.stdout

    leak = snoop_with(".venv", "labkit")
    assert clean_line not in leak and f"{clone}/solutions" in leak and f"{clone}/README.md" in leak, leak
    assert f"{clone}/.venv" not in leak and f"{clone}/labkit" not in leak, leak
    whole = snoop_with("")  # the clone itself "shown": a course is never part of the Python installation
    assert clean_line not in whole and str(clone) in whole, whole
    shutil.rmtree(clone / "solutions")
    (clone / "README.md").unlink()
    assert clean_line in snoop_with(".venv", "labkit")
