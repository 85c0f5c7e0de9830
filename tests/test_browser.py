"""The students' real client (#36): JupyterLab in Chromium, driven by Playwright.

A JupyterLab server started here serves copies of the lessons; the page runs a lesson with Kernel →
Restart Kernel and Run All Cells, saves it, closes it (kernel shut down), reopens it in a fresh page
load (no widget state: what a student sees the next day) and reads what is on screen and in the file:

* lesson 01's solution, the whole notebook at the grader's budgets;
* lesson 02's solution up to its video cell (four exercises and their checks, the training runs, the
  humanoid video), at the grader's budgets;
* lessons 03–06's solutions, each whole, at the grader's budgets;
* lesson 01's untouched student version: Run All stops at the first unwritten exercise with one line.

Skipped with the reason where Chromium or Playwright is missing; failing in CI (``CI=true``).
Playwright drives the system Chromium (``executable_path``): no ``playwright install``.
"""

from __future__ import annotations

import ast
import importlib.util
import re
import time
from pathlib import Path

import nbformat
import pytest
from conftest import REPO, require

from labkit import contract

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("browser")]

L1, L2 = "01_l2_regularization", "02_imitation_walking"
OTHERS = ("03_maze_dqn", "04_mbrl_dagger", "05_gan", "06_word2vec")  # whole, at the grader's budgets
TIMINGS: dict[str, float] = {}


def grading_parameters(stem: str) -> dict:
    """The lesson's GRADING_PARAMETERS (tests/autograder/<stem>.py), read without importing the hidden side."""
    tree = ast.parse((REPO / "tests" / "autograder" / f"{stem}.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "GRADING_PARAMETERS" for t in node.targets):
            return ast.literal_eval(node.value)
    raise LookupError(f"{stem}: no GRADING_PARAMETERS")


def lesson_copy(src: Path, dest: Path, params: dict, upto: str | None = None) -> Path:
    """A copy of a lesson notebook with no outputs, ``params`` appended to its parameters cell (what a
    student editing the budgets does), cut after the first code cell whose source contains ``upto``."""
    nb = contract.read(src)
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    at = contract.parameters_index(nb)
    nb.cells[at].source += "\n" + contract.parameters_source(params)
    if upto:
        cut = next(i for i, c in enumerate(nb.cells) if i > at and c.cell_type == "code" and upto in c.source)
        nb.cells = nb.cells[: cut + 1]
    dest.write_text(contract.dumps(nb), encoding="utf-8")
    return dest


def chromium() -> str | None:
    from labkit.report.pdf import PdfBackendMissing, find_chromium

    try:
        return str(find_chromium())
    except PdfBackendMissing:
        return None


@pytest.fixture(scope="module")
def student(tmp_path_factory):
    """A Student (tests/browser_lab.py) on a JupyterLab serving copies of the lessons, and the root folder."""
    require(importlib.util.find_spec("playwright") is not None, "playwright is not installed (environment.txt)")
    exe = chromium()
    require(exe is not None, "no Chromium-family browser (apt-get install chromium)")
    from browser_lab import Lab, Student
    from playwright.sync_api import sync_playwright

    root = tmp_path_factory.mktemp("lab")
    lesson_copy(REPO / "solutions" / f"{L1}.ipynb", root / f"{L1}.ipynb", grading_parameters(L1))
    lesson_copy(REPO / "solutions" / f"{L2}.ipynb", root / f"{L2}.ipynb", grading_parameters(L2), upto="video_html(")
    lesson_copy(REPO / "lessons" / f"{L1}.ipynb", root / f"student_{L1}.ipynb", grading_parameters(L1))
    for stem in OTHERS:
        lesson_copy(REPO / "solutions" / f"{stem}.ipynb", root / f"{stem}.ipynb", grading_parameters(stem))
    start = time.monotonic()
    lab = Lab(root, tmp_path_factory.mktemp("lab_home"), root.parent / "jupyter-lab.log")
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=exe, headless=True)
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.set_default_timeout(60_000)
            TIMINGS["start JupyterLab and Chromium"] = time.monotonic() - start
            yield Student(page, lab), root
            browser.close()
    finally:
        lab.stop()
        print("\nbrowser test timings (s): " + ", ".join(f"{k} {v:.1f}" for k, v in TIMINGS.items()))


def saved_outputs(path: Path):
    """(cell, output) for every output of every code cell of the notebook as saved on disk."""
    nb = nbformat.read(str(path), as_version=4)
    return nb, [(c, o) for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]


def text_of(output) -> str:
    if output.output_type == "stream":
        return output.text
    if output.output_type == "error":
        return "\n".join(output.traceback)
    return str(output.get("data", {}).get("text/plain", ""))


def is_check(cell_source: str) -> bool:
    return cell_source.lstrip().startswith("check(")


def run_save_reopen(student, name: str, timeout: float) -> tuple[list[dict], list[dict]]:
    """Restart and run all, save, close and shut down, reopen. Returns the rendered outputs before and after."""
    t0 = time.monotonic()
    student.open(name)
    TIMINGS[f"{name}: open"] = time.monotonic() - t0
    TIMINGS[f"{name}: restart and run all"] = student.restart_run_all(timeout)
    live = student.outputs()
    student.save()
    student.close_and_shutdown()
    t0 = time.monotonic()
    student.open(name)
    n_images = sum(1 for _, o in saved_outputs(student.lab.root / name)[1] if "image/png" in o.get("data", {}))
    student.wait_rendered(n_images)
    TIMINGS[f"{name}: reopen"] = time.monotonic() - t0
    return live, student.outputs()


def assert_reads_clean(path: Path, live: list[dict], reopened: list[dict]) -> None:
    """What item 1 of #36 asks of a finished notebook, live, reopened and in the saved file."""
    nb, outputs = saved_outputs(path)
    errors = [text_of(o)[:500] for _, o in outputs if o.output_type == "error"]
    assert not errors, errors
    tracebacks = [text_of(o)[:500] for _, o in outputs if o.output_type == "stream" and "Traceback" in o.text]
    assert not tracebacks, tracebacks
    widgets = [o for _, o in outputs if "application/vnd.jupyter.widget-view+json" in o.get("data", {})]
    assert not widgets, f"{len(widgets)} widget outputs saved: they show 'Error displaying widget' once reopened"
    for when, cells in (("live", live), ("reopened", reopened)):
        assert sum(c["widget_errors"] for c in cells) == 0, f"{when}: 'Error displaying widget' on screen"
    # figures: every saved image drawn again after the reopen
    n_images = sum(1 for _, o in outputs if "image/png" in o.get("data", {}))
    assert n_images > 0
    assert sum(c["images_loaded"] for c in reopened) >= n_images, (n_images, [c["images"] for c in reopened])
    # progress: every bar left its final line as text (in the file and on screen)
    bars = [text_of(o) for _, o in outputs if re.search(r"\d+%\|", text_of(o))]
    assert bars, "no progress bar text saved"
    assert all("100%|" in b for b in bars), bars
    assert any("100%|" in c["text"] for c in reopened)
    # every check cell says, readably, that its public checks passed (no ✗, no "Fix the first")
    checks = [c for c in reopened if is_check(c["source"])]
    assert checks
    for c in checks:
        assert re.search(r"(\d+)/\1 public checks passed", c["text"]), (c["source"], c["text"])
        assert "✗" not in c["text"] and "Fix the first" not in c["text"], c["text"]
    # the reopened cells show what the file holds
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert [c["source"] for c in reopened] == [c.source for c in code]


def test_lesson01_solution_runs_all_and_reopens_clean(student, tmp_path):
    """Lesson 01 at the grader's budgets, the whole notebook: no widget error, figures, checks, bars as text;
    then `labkit report --student` on the file JupyterLab saved."""
    s, root = student
    live, reopened = run_save_reopen(s, f"{L1}.ipynb", timeout=420)
    assert_reads_clean(root / f"{L1}.ipynb", live, reopened)
    assert "labkit ready" in reopened[0]["text"] and "MuJoCo" not in reopened[0]["text"]  # no MuJoCo in 01
    from labkit.report.cli import main

    t0 = time.monotonic()
    assert main([str(root / f"{L1}.ipynb"), "--student", "Ada Lovelace (al123)", "-o", str(tmp_path / "r.html")]) == 0
    TIMINGS["labkit report"] = time.monotonic() - t0
    page = (tmp_path / "r.html").read_text()
    assert "Ada Lovelace (al123)" in page and "not filled in" not in page
    assert "Error displaying widget" not in page and "100%|" in page
    assert contract.meta(nbformat.read(str(root / f"{L1}.ipynb"), as_version=4))["student"] == "Ada Lovelace (al123)"
    s.close_and_shutdown()


def test_lesson02_solution_up_to_the_video(student):
    """Lesson 02 up to its video cell at the grader's budgets: the same, plus the GL line and the video."""
    s, root = student
    live, reopened = run_save_reopen(s, f"{L2}.ipynb", timeout=420)
    assert_reads_clean(root / f"{L2}.ipynb", live, reopened)
    assert "MuJoCo GL" in reopened[0]["text"]
    assert reopened[-1]["videos"] >= 1, reopened[-1]["text"][:500]  # the humanoid's video player, reopened
    s.close_and_shutdown()


@pytest.mark.parametrize("stem", OTHERS)
def test_other_lessons_run_all_and_reopen_clean(student, stem):
    """Lessons 03–06, each whole at the grader's budgets: the same reading as lesson 01's (no widget error,
    figures drawn again, bars as text, every check passed), and the MuJoCo line only where MuJoCo renders."""
    s, root = student
    live, reopened = run_save_reopen(s, f"{stem}.ipynb", timeout=600)
    assert_reads_clean(root / f"{stem}.ipynb", live, reopened)
    from labkit.registry import COURSE

    renders = "MUJOCO_GL" in COURSE[stem]  # 04 renders its pendulum with MuJoCo; 03, 05 and 06 never import it
    assert "labkit ready" in reopened[0]["text"] and ("MuJoCo" in reopened[0]["text"]) == renders
    s.close_and_shutdown()


def test_untouched_lesson01_stops_at_the_first_unwritten_exercise(student):
    """Run All on the untouched student version: each check cell it reaches says "not written yet" in one
    line, and the run stops at the first cell that calls an unwritten exercise, with one line naming it."""
    s, root = student
    name = f"student_{L1}.ipynb"
    s.open(name)
    TIMINGS[f"{name}: restart and run all"] = s.restart_run_all(timeout=180)
    shown = s.outputs()
    s.save()
    nb, outputs = saved_outputs(root / name)
    code = [c for c in nb.cells if c.cell_type == "code"]
    failed = [i for i, c in enumerate(code) if any(o.output_type == "error" for o in c.outputs)]
    assert len(failed) == 1, failed  # Run All stopped there
    stop = failed[0]
    assert all(c.execution_count is None for c in code[stop + 1 :]), "cells after the error ran"
    (error,) = [o for o in code[stop].outputs if o.output_type == "error"]
    assert error.ename == "NotImplementedError" and re.match(r"q\w+ is not written yet", error.evalue)
    assert len(error.traceback) == 1 and "not written yet" in error.traceback[0], error.traceback
    assert "Traceback" not in shown[stop]["text"] and "not written yet" in shown[stop]["text"], shown[stop]["text"]
    assert not is_check(code[stop].source) and "exercise" not in contract.meta(code[stop])
    checks = [c for c in shown[:stop] if is_check(c["source"])]
    assert checks, "no check cell before the first unwritten call"
    for c in checks:
        lines = [ln for ln in c["text"].splitlines() if ln.strip()]
        assert len(lines) == 1 and "not written yet" in lines[0], c["text"]
    s.close_and_shutdown()


def test_browser_tools_named_in_environment():
    """The pinned Playwright is what this test imports; Chromium is a system package (tools/install.sh)."""
    assert re.search(r"^playwright==", (REPO / "environment.txt").read_text(), re.M)
    assert "chromium" in (REPO / "tools" / "install.sh").read_text()
