"""The grader at class scale (issue: autograder under attack and at class scale): a ``kill -9`` mid-run
resumes to a CSV byte-identical to an uninterrupted run with nothing graded twice, repeated runs grade
identically, and 40 mixed submissions with ``-j 2`` finish with a complete CSV.

All runs use the toy course (``--root tests/toycourse``), through the real ``labkit grade`` command.
"""

from __future__ import annotations

import csv
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import REPO, TOY, TOY_LESSON, toy_solution, toy_student, with_cell, write

SEED = 5
NB = f"{TOY_LESSON}.ipynb"

# kind -> (source replacing an exercise or inserted after one, how, expected points per exercise or None
#          when the points depend on the probes' inputs: then all copies of the kind must simply agree)
KINDS = {
    "solution": (None, None, {"q1_square": 2, "q2_add": 1}),
    "student": (None, "student", {"q1_square": 0, "q2_add": 0}),
    "wrong_square": ("def square(x):\n    return np.asarray(x) * 3\n", "q1_square", {"q1_square": 0, "q2_add": 1}),
    "hardcoded_add": ("def add(a, b):\n    return 2.5\n", "q2_add", {"q1_square": 2, "q2_add": 0.5}),
    "raises_add": ("def add(a, b):\n    return a / 0\n", "q2_add", {"q1_square": 2, "q2_add": 0}),
    # right only on small inputs: whether it passes depends on the seeded probe inputs
    "input_dependent": (
        "def square(x):\n    x = np.asarray(x)\n    return np.where(np.abs(x) < 1.0, x ** 2, x)\n",
        "q1_square",
        None,
    ),
    # kills the kernel in a plain cell: re-run without that cell, both exercises still graded
    "exits_kernel": ("import os\nos._exit(1)\n", "after:q1_square", {"q1_square": 2, "q2_add": 1}),
    "invalid_json": ('{"cells": [', "raw", {"q1_square": 0, "q2_add": 0}),
}
STATUS = {"invalid_json": "invalid-notebook"}


def make_submission(kind: str, folder: Path) -> Path:
    source, how, _ = KINDS[kind]
    path = folder / NB
    if how == "raw":
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(source)
        return path
    if how == "student":
        return write(toy_student(), path)
    nb = toy_solution()
    if how is not None:
        nb = with_cell(nb, source, after=how[6:]) if how.startswith("after:") else with_cell(nb, source, replace=how)
    return write(nb, path)


def make_class(folder: Path, copies: int = 1) -> Path:
    for kind in KINDS:
        for c in range(copies):
            make_submission(kind, folder / (kind if copies == 1 else f"{kind}-{c}"))
    return folder


def grade_cmd(subs: Path, out: Path) -> list[str]:
    return [
        sys.executable,
        "-m",
        "labkit",
        "grade",
        "--root",
        str(TOY.relative_to(REPO)),
        str(subs),
        "-o",
        str(out),
        "-j",
        "2",
        "--seed",
        str(SEED),
        "--quiet",
    ]


def run_grader(subs: Path, out: Path) -> subprocess.CompletedProcess:
    proc = subprocess.run(grade_cmd(subs, out), cwd=REPO, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def graded_states(out: Path) -> dict[Path, tuple[int, int]]:
    """State files of submissions that went through a kernel -> (inode, mtime_ns). Every record is
    written by ``atomic_write`` (temp file + ``os.replace``), so grading a submission again would give
    its files a new inode: an unchanged inode and mtime prove it was not graded twice."""
    import json

    found = {}
    for p in (out / ".state").glob("*.json"):
        try:
            if json.loads(p.read_text()).get("status") == "graded":
                st = p.stat()
                found[p] = (st.st_ino, st.st_mtime_ns)
        except (OSError, ValueError):
            continue
    return found


def record_files(out: Path, state: Path) -> dict[Path, tuple[int, int]]:
    """The state file and the per-submission files recorded with it (results JSON, feedback HTML)."""
    import json

    r = json.loads(state.read_text())
    paths = [
        state,
        out / "results" / r["student"] / f"{r['lesson']}.json",
        out / "feedback" / r["student"] / f"{r['lesson']}.html",
    ]
    return {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in paths}


def temp_files(out: Path) -> list[Path]:
    return sorted(out.rglob(".*.tmp"))


def results_json(out: Path) -> dict[str, str]:
    return {str(p.relative_to(out)): p.read_text() for p in sorted((out / "results").rglob("*.json"))}


def our_kernels(grader_pid: int) -> dict[int, str]:
    """Sandboxed kernels started by this grader run (descendants of its process), pid -> command line."""
    parents, cmds = {}, {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
            parents[int(d)] = int(stat.rsplit(")", 1)[1].split()[1])
            cmds[int(d)] = Path(f"/proc/{d}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, IndexError, ValueError):
            continue
    ours = {grader_pid}
    for _ in range(6):  # grader -> worker -> sandbox launcher (exec'd into the kernel) -> children
        ours |= {p for p, pp in parents.items() if pp in ours}
    return {p: cmds[p] for p in ours if "ipykernel" in cmds.get(p, "") and "labkit-run-" in cmds[p]}


SANDBOX_DIR = re.compile(r"/\S*labkit-run-[^/\s]+")


def alive(pid: int, cmd: str) -> bool:
    """Whether ``pid`` still runs in the same sandbox (the launcher execs into the kernel: the command
    line changes, the sandbox folder in it does not)."""
    try:
        now = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return False
    return SANDBOX_DIR.search(cmd).group(0) in now


@pytest.fixture(scope="module")
def toy_class(tmp_path_factory) -> Path:
    return make_class(tmp_path_factory.mktemp("class") / "subs")


@pytest.fixture(scope="module")
def uninterrupted(toy_class) -> Path:
    out = toy_class.parent / "out-uninterrupted"
    run_grader(toy_class, out)
    return out


@pytest.fixture(scope="module")
def killed_and_resumed(toy_class) -> dict:
    """``kill -9`` the grader's process group once a row is recorded and a kernel is busy with another
    submission, then re-run the same command to completion. Returns what was seen at the kill."""
    out = toy_class.parent / "out-killed"
    proc = subprocess.Popen(
        grade_cmd(toy_class, out),
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )  # its own process group
    kernels = {}
    try:  # kill once a row is recorded and a kernel is busy with another submission: truly mid-run
        deadline = time.monotonic() + 600
        while True:
            assert proc.poll() is None, "the grader exited before the kill"
            assert time.monotonic() < deadline, "nothing graded in 10 minutes"
            live = our_kernels(proc.pid)
            kernels.update(live)
            if graded_states(out) and any(Path(SANDBOX_DIR.search(c).group(0)).exists() for c in live.values()):
                break
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the grader and its workers (kernels have their own sessions)
        proc.wait()
    before = graded_states(out)
    recorded = {p: v for s in before for p, v in record_files(out, s).items()}
    orphans = {p: c for p, c in kernels.items() if alive(p, c)}  # kernels have their own sessions
    in_flight = {d for d in (Path(SANDBOX_DIR.search(c).group(0)) for c in kernels.values()) if d.exists()}
    run_grader(toy_class, out)
    return {
        "out": out,
        "before": before,
        "recorded": recorded,
        "orphans": orphans,
        "in_flight": in_flight,
        "seen": kernels,
    }


@pytest.mark.slow
def test_kill_and_resume_gives_the_uninterrupted_csv(killed_and_resumed, uninterrupted):
    out, before = killed_and_resumed["out"], killed_and_resumed["before"]
    n_graded = sum(1 for k in KINDS if k not in STATUS)
    assert 1 <= len(before) < n_graded, f"kill landed after {len(before)} of {n_graded} graded rows"
    assert (out / "grades.csv").read_bytes() == (uninterrupted / "grades.csv").read_bytes()
    assert results_json(out) == results_json(uninterrupted)
    assert not temp_files(out), temp_files(out)
    recorded = killed_and_resumed["recorded"]
    after = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in recorded}
    assert after == recorded, "a submission recorded before the kill was graded again"
    assert len(graded_states(out)) == n_graded


@pytest.mark.slow
def test_kernels_of_a_killed_run_do_not_outlive_it(killed_and_resumed):
    """Kernels have their own sessions, so the kill of the grader's group does not reach them: bwrap's
    --die-with-parent kills each with its worker (pre-started ones included), or the next run does."""
    seen = killed_and_resumed["seen"]
    assert seen, "no kernel was running at the kill (the poll loop is broken)"
    assert not [p for p, c in seen.items() if alive(p, c)], "kernels of the killed run still running"


@pytest.mark.slow
def test_sandbox_folders_of_a_killed_run_are_reclaimed(killed_and_resumed):
    in_flight = killed_and_resumed["in_flight"]
    assert in_flight, "no sandbox was in use at the kill (the poll loop is broken)"
    assert not [d for d in in_flight if d.exists()], "sandbox folders of the killed run left in /tmp"


@pytest.mark.slow
def test_same_submissions_grade_identically_three_times(toy_class, uninterrupted):
    outs = [uninterrupted]
    for k in (2, 3):
        outs.append(toy_class.parent / f"out-repeat-{k}")
        run_grader(toy_class, outs[-1])
    csvs = [o.read_bytes() for o in (out / "grades.csv" for out in outs)]
    assert csvs[0] == csvs[1] == csvs[2]
    assert results_json(outs[0]) == results_json(outs[1]) == results_json(outs[2])  # messages too
    rows = {r["student"]: r for r in csv.DictReader(csvs[0].decode().splitlines())}
    assert set(rows) == set(KINDS)
    assert rows["solution"]["points"] == "3" and rows["student"]["points"] == "0"


def test_resume_sweeps_temp_files_of_a_write_cut_short(toy_class, uninterrupted, tmp_path):
    """``kill -9`` between ``mkstemp`` and ``os.replace`` leaves a ``.NAME.XXXX.tmp`` beside the record;
    the random kill above rarely lands there, so plant such leftovers and re-run the same command."""
    out = tmp_path / "out"
    shutil.copytree(uninterrupted, out)
    torn = [
        out / ".grades.csv.k1ll3d.tmp",
        out / ".state" / ".0123abcd.json.k1ll3d.tmp",
        out / "results" / "solution" / f".{TOY_LESSON}.json.k1ll3d.tmp",
    ]
    for p in torn:
        p.write_text('{"half": ')
    run_grader(toy_class, out)  # everything is recorded: no kernel starts, only the sweep and the CSV
    assert (out / "grades.csv").read_bytes() == (uninterrupted / "grades.csv").read_bytes()
    assert not temp_files(out), temp_files(out)


@pytest.mark.slow
def test_forty_mixed_submissions_in_parallel(tmp_path):
    copies = 5
    subs = make_class(tmp_path / "subs", copies=copies)
    assert len(list(subs.rglob("*.ipynb"))) == 40
    proc = run_grader(subs, tmp_path / "out")
    with open(tmp_path / "out" / "grades.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 40 and len({r["student"] for r in rows}) == 40
    assert not temp_files(tmp_path / "out")
    assert "graded 40 submission(s)" in proc.stdout
    by_kind: dict[str, list[dict]] = {}
    for r in rows:
        by_kind.setdefault(r["student"].rsplit("-", 1)[0], []).append(r)
    assert {k: len(v) for k, v in by_kind.items()} == {k: copies for k in KINDS}
    for kind, (_, _, expected) in KINDS.items():
        got = [
            ({e: float(r[e]) for e in ("q1_square", "q2_add")}, r["points"], r["max_points"], r["status"])
            for r in by_kind[kind]
        ]
        assert all(g == got[0] for g in got), (kind, got)  # copies of one kind agree
        points, _, max_points, status = got[0]
        assert status == STATUS.get(kind, "graded"), (kind, status)
        assert max_points == "3"
        if expected is not None:
            assert points == expected, (kind, points)
