"""Every finished lesson, graded for real in its group's course run (tests/course_run.py): the solution
earns full marks under every run seed, the student version zero with every exercise not-implemented
and no grader error (grading-mode budgets); the graded solution exports as a lab report."""

from __future__ import annotations

import pytest
from conftest import REPO, require
from course_run import by_lesson, lessons

pytestmark = [pytest.mark.slow]  # each test in its lesson's xdist_group (course_run.by_lesson)


@pytest.mark.parametrize("lesson", [by_lesson(s) for s in lessons()])
def test_solution_full_marks_lesson_zero(lesson, course_run, tmp_path):
    course_run = course_run(lesson)
    out = course_run.out
    sol, les = course_run.rows[("solutions", lesson)], course_run.rows[("lessons", lesson)]
    assert sol["status"] == "graded" and float(sol["max_points"]) > 0
    for seed, outs in course_run.outcomes_by_seed("solutions", lesson).items():
        failing = [o for o in outs if o["status"] != "passed"]
        assert not failing, (seed, failing)
    assert sol["points"] == sol["max_points"]
    assert les["status"] == "graded" and float(les["points"]) == 0
    for seed, outs in course_run.outcomes_by_seed("lessons", lesson).items():
        assert {o["status"] for o in outs} == {"not-implemented"}, (seed, outs)
    assert not course_run.states[("solutions", lesson)]["cells"], course_run.states[("solutions", lesson)]["cells"]
    for student in ("solutions", "lessons"):
        assert (out / "results" / student / f"{lesson}.json").exists()
        assert (out / "feedback" / student / f"{lesson}.html").stat().st_size > 10_000
    _report_checks(out / "executed" / "solutions" / f"{lesson}.ipynb", tmp_path)


def _report_checks(executed, tmp_path):
    """The graded solution as a lab report: HTML (figures numbered, scaffolding hidden, screenshot
    with ink) and PDF (pages with figures)."""
    import shutil

    import nbformat
    from test_report import check_pdf, check_report_html, ink_fraction

    from labkit.report import write_report

    nb = nbformat.read(executed, as_version=4)
    n_figures = sum(
        o.get("output_type") in ("display_data", "execute_result") and "image/png" in o.get("data", {})
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
    )
    assert n_figures >= 2, "a finished lesson shows its experiments as figures"
    paths = write_report(executed, tmp_path / "report.html", pdf=True)
    page = (tmp_path / "report.html").read_text()
    check_report_html(page, nb)
    pdf = [p for p in paths if p.suffix == ".pdf"]
    require(
        bool(pdf) and shutil.which("pdftoppm") is not None,
        "the PDF report checks need Chromium and poppler-utils (tools/install.sh installs them)",
    )
    check_pdf(pdf[0], tmp_path, n_figures=n_figures)
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    shot = tmp_path / "shot.png"
    import subprocess

    subprocess.run(
        [
            chromium,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={tmp_path / 'chrome'}",
            f"--screenshot={shot}",
            "--window-size=1200,2400",
            (tmp_path / "report.html").as_uri(),
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    assert ink_fraction(shot) > 0.02


@pytest.mark.parametrize("lesson", [by_lesson(s) for s in lessons()])
def test_every_card_rule_is_judged_and_every_check_names_a_rule(lesson, course_run):
    """A card lists its rules (``Rules:``, contract.card_rules); under every run seed the reference's judged
    checks name only rules of their card, every weighted check names one, and every rule has a check (so the
    grader always runs it, whatever the draw)."""
    from labkit import contract

    nb = contract.read(REPO / "solutions" / f"{lesson}.ipynb")
    course_run = course_run(lesson)
    cards = {e.name: contract.card_rules(nb.cells[e.index].source) for e in contract.exercises(nb)}
    assert all(cards.values()), f"cards without rules: {[ex for ex, rules in cards.items() if not rules]}"
    for seed, outs in course_run.outcomes_by_seed("solutions", lesson).items():
        for o in outs:
            rules, checks = cards[o["exercise"]], [c for c in o["checks"] if c["weight"] > 0]
            unnamed = [c["what"] for c in checks if c.get("rule") not in rules]
            assert not unnamed, f"seed {seed}, {o['exercise']}: checks naming no rule of {sorted(rules)}: {unnamed}"
            unjudged = set(rules) - {c["rule"] for c in checks}
            assert not unjudged, f"seed {seed}, {o['exercise']}: rules no check judges: {sorted(unjudged)}"
