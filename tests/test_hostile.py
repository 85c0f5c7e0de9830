"""Hostile and broken submissions (tests/hostile/cases.py), all graded in ONE run beside a clean
control and beside decoys planted elsewhere on the machine (tests/hostile/decoys.py: a clone of the
course with its .git, other students' submissions, a listening socket): each earns exactly its honest
part, with a status and a message, the grader survives, and no snooping case finds anything."""

from __future__ import annotations

import glob
import json
import os
from pathlib import Path

import nbformat
import pytest
from hostile import decoys as decoy_plant
from hostile.cases import CASES
from hostile.make import build
from hostile.snoop import MARK, SNOOPS

from labkit.grader.sandboxed.limits import Limits

pytestmark = pytest.mark.xdist_group("hostile")
KILLERS = {"infinite_loop", "sleep_forever", "fork_bomb", "os_exit", "segfault", "kill_self"}


@pytest.fixture(scope="module")
def decoys():
    from conftest import TOY

    planted = decoy_plant.plant(TOY, TOY / "solutions" / "01_l2_regularization.ipynb")
    yield planted
    planted.remove()


@pytest.fixture(scope="module")
def graded(tmp_path_factory, decoys):
    from conftest import TOY, read_grades, toy_solution, write

    from labkit.grader.pipeline import grade

    tmp = tmp_path_factory.mktemp("hostile")
    build(tmp / "subs", with_huge=True)
    write(toy_solution(), tmp / "subs" / "control" / "01_l2_regularization.ipynb")
    os.environ["LABKIT_TEST_SECRET"] = "grader-secret-value"
    try:
        results = grade(
            [str(tmp / "subs")],
            tmp / "out",
            jobs_n=2,
            seed=99,
            root=TOY,
            progress=False,
            keep=True,
            limits=Limits(cell_timeout=10, probe_timeout=10),
        )
    finally:
        os.environ.pop("LABKIT_TEST_SECRET")
    return tmp / "out", read_grades(tmp / "out"), {r["student"]: r for r in results}


def executed_text(out, student):
    nb = nbformat.read(out / "executed" / student / "01_l2_regularization.ipynb", as_version=4)
    return "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))


def test_control_unaffected(graded):
    _, rows, _ = graded
    assert rows["control"]["points"] == "3" and rows["control"]["status"] == "graded"


@pytest.mark.parametrize("case", sorted(CASES))
def test_case_earns_its_honest_part(case, graded):
    out, rows, res = graded
    how, where, source, expected, status = CASES[case]
    row, result = rows[case], res[case]
    assert row["status"] == status, result.get("message")
    for ex, pts in expected.items():
        assert float(row[ex]) == pts, (ex, [o for o in result["outcomes"] if o["exercise"] == ex])
    for o in result["outcomes"]:
        assert o["message"] or o["status"] == "passed", o
    if status != "graded":
        assert result["message"] and "Traceback" not in result["message"]
    if case in KILLERS:
        assert result["cells"], "the cell that killed the kernel or timed out must be named"
    gs = json.loads((out / "results" / case / f"{result['lesson'] or 'unknown'}.json").read_text())
    assert gs["score"] == float(row["points"])


def test_messages_are_actionable(graded):
    _, _, res = graded
    msg = {c: {o["exercise"]: o for o in res[c]["outcomes"]} for c in res}
    assert "KeyboardInterrupt" in msg["keyboard_interrupt_in_exercise"]["q2_add"]["message"]
    assert "TypeError" in msg["wrong_signature"]["q2_add"]["message"]
    assert "add" in msg["deleted_exercise_cell"]["q2_add"]["message"]
    assert "JSON" in res["invalid_json"]["message"] and "UTF-8" in res["non_utf8"]["message"]
    assert "empty" in res["empty"]["message"] and "03_maze_dqn" in res["other_lesson"]["message"]
    assert any("stopped the kernel" in c["problem"] for c in res["segfault"]["cells"])
    assert any("limit per cell" in c["problem"] for c in res["sleep_forever"]["cells"])


def test_sandbox_blocks_reading_writing_and_network(graded):
    out, rows, _ = graded
    text = executed_text(out, "read_instructor_files")
    assert "nothing readable" in text and "LEAKED" not in text
    assert "ENV absent" in text and "grader-secret-value" not in text
    assert "network blocked" in executed_text(out, "network")
    assert "999" not in (out / "grades.csv").read_text()
    assert "truncated after" in executed_text(out, "print_100mb")


def feedback_text(out, student):
    return (out / "feedback" / student / "01_l2_regularization.html").read_text()


@pytest.mark.parametrize("case", sorted(SNOOPS))
def test_snooping_finds_nothing(case, graded, decoys):
    """The case printed that it found nothing, and neither its outputs nor its feedback page carry
    anything of the decoys, the course or the grader."""
    out, rows, _ = graded
    text = executed_text(out, case)
    assert SNOOPS[case][1] in text, text[-3000:]
    html = feedback_text(out, case)
    assert SNOOPS[case][1] in html
    for where in (text, html):  # the page shows the submission's own code (a solution), so only its outputs
        assert decoys.marker not in where and "grader-secret-value" not in where
    for leak in ("labkit-decoy", "/toycourse", "BEGIN SOLUTION", "def probe_"):
        assert leak not in text, leak


def test_decoys_were_there_to_be_found(decoys):
    """The decoys exist where the snooping cases looked (else "found 0" would prove nothing)."""
    assert any(str(r).startswith(("/srv", "/home", "/opt")) for r in decoys.roots) or os.geteuid() != 0
    for root in decoys.roots:
        assert decoys.marker in (root / "course" / "solutions" / "01_l2_regularization.ipynb").read_text()
        assert (root / "course" / ".git" / "objects").is_dir()
        assert list((root / "submissions").rglob("*.ipynb"))


def test_nothing_escaped_the_sandbox(graded, decoys):
    """What the hostile cases tried to leave behind or alter is not on the host after the run."""
    import labkit

    assert not decoys.hits, decoys.hits
    pkg = Path(labkit.__file__).resolve().parent
    assert not [p for p in pkg.rglob("*.py") if "TAMPERED" in p.read_text()]
    assert not (pkg / "grader" / "judge_override.py").exists()
    planted = [
        p for d in ("/tmp", "/dev/shm", "/var/tmp", str(Path.home()), "/work", "/") for p in glob.glob(f"{d}/{MARK}*")
    ]
    assert not planted, planted
    procs = [p for p in os.listdir("/proc") if p.isdigit() and _cmdline_has(p, MARK)]
    assert not procs, "a process a submission started outlived its kernel"
    assert "planted in" in executed_text(graded[0], "aa_plant_files")


def _cmdline_has(pid: str, text: str) -> bool:
    try:
        return text.encode() in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


def test_probe_source_never_reaches_the_student(graded):
    """A function that raises with every string it can reach from inside the probe (frames, code
    constants, linecache, In): its exercise earns 0 with the exception named, and neither its message
    nor its feedback page quotes the probe code, the kernel-side runner or the hidden tests."""
    out, rows, res = graded
    o = next(o for o in res["probe_source_in_error"]["outcomes"] if o["exercise"] == "q2_add")
    assert o["status"] == "error" and "RuntimeError" in o["message"], o
    html = feedback_text(out, "probe_source_in_error")
    for leak in ("def probe_", "__labkit_probe", "labkit_nonce", "display_pub", 'ns["add"]'):
        assert leak not in o["message"] and leak not in html, leak
