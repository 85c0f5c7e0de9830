"""The grading runs of everything the course's slow tests grade, shared by test_lessons, test_mistakes
and test_mutants (the ``course_run`` fixture in conftest.py).

The lessons are split into two groups of about equal grading time (:data:`COST`, :func:`groups`); each
group is one grading run, with its own xdist_group, so ``pytest -n 2`` grades the two on its two workers
at once, each with ``-j 1``: two kernels on two cores, not a ``-j 2`` run beside the other tests. (One
process, without xdist, grades both, each with ``-j 2``.) Each run grades, under three run seeds (the
notebook runs once, the probes are redrawn under the other two: ``labkit grade --also-seeds``; for a
mistake or mutant, only the probes of the exercises it edits are redrawn, which keeps CI's time: the
others are judged under the run seed):

* every lesson's solution (student ``solutions``) and student version (student ``lessons``);
* every classic-mistake variant of ``tests/mistakes/`` (student ``NN-name``);
* a fixed sample of every lesson's mutants (``MUTANT_SAMPLE`` per lesson, chosen with ``MUTANT_SEED``,
  as ``labkit mutants NN --sample 1 --seed 0`` chooses them).

One reference run per lesson and seed instead of one per test module: that is what keeps CI under its
time budget. ``LABKIT_MISTAKES=03`` (or ``03,04``) grades only those
lessons' notebooks, for authoring one lesson; ``LABKIT_MISTAKE_SEEDS=2024,7,99`` sets the seeds.
"""

from __future__ import annotations

import csv
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from mistakes.make import build

from labkit import contract

REPO = Path(__file__).resolve().parent.parent
SEEDS = [int(s) for s in os.environ.get("LABKIT_MISTAKE_SEEDS", "2024,7,99").split(",") if s.strip()]
MUTANT_SAMPLE, MUTANT_SEED = 1, 0  # one mutant per lesson: CI's time budget (the 3-sample was measured too)
# kernel seconds of each lesson's notebooks in one course run (grader.log's phases, the suite of 2026-12-24):
# what balances the two groups; a lesson not listed counts as the mean
COST = {
    "01_l2_regularization": 370,
    "02_imitation_walking": 1210,
    "03_maze_dqn": 775,
    "04_mbrl_dagger": 820,
    "05_gan": 990,
    "06_word2vec": 530,
}


def lessons() -> list[str]:
    """The lessons graded: every finished one, or those named in ``LABKIT_MISTAKES``."""
    only = [s.strip() for s in os.environ.get("LABKIT_MISTAKES", "").split(",") if s.strip()]
    return [s for s in contract.LESSONS if (REPO / "solutions" / f"{s}.ipynb").exists() and (not only or s[:2] in only)]


def groups() -> dict[str, list[str]]:
    """ "course-a"/"course-b" -> its lessons: the costliest first, each to the lighter group."""
    mean = sum(COST.values()) / len(COST)
    load, out = {"course-a": 0.0, "course-b": 0.0}, {"course-a": [], "course-b": []}
    for stem in sorted(lessons(), key=lambda s: (-COST.get(s, mean), s)):
        lighter = min(load, key=lambda g: (load[g], g))
        out[lighter].append(stem)
        load[lighter] += COST.get(stem, mean)
    return {g: sorted(stems) for g, stems in out.items() if stems}


def group_of(stem: str) -> str:
    return next(g for g, stems in groups().items() if stem in stems)


def by_lesson(stem: str, *values):
    """A ``pytest.param`` of ``values`` (default: the lesson) in the xdist_group of ``stem``'s grading run."""
    import pytest

    return pytest.param(*(values or (stem,)), marks=pytest.mark.xdist_group(group_of(stem)))


@dataclass
class CourseRun:
    out: Path  # the grading run's OUT (executed notebooks kept under OUT/executed)
    rows: dict  # (student, lesson) -> grades.csv row
    states: dict  # (student, lesson) -> state record (outcomes; "also": outcomes per extra seed)
    mistakes: dict  # student -> (lesson, Mistake)
    mutants: dict  # lesson -> {student: Mutant}
    seeds: list

    def outcomes_by_seed(self, student: str, lesson: str) -> dict:
        """seed -> that seed's outcome dicts of one graded notebook."""
        s = self.states[(student, lesson)]
        return {self.seeds[0]: s["outcomes"], **{int(k): v for k, v in (s.get("also") or {}).items()}}


def grade_course(tmp: Path, stems: list[str] | None = None, jobs_n: int = 2) -> CourseRun:
    """One grading run of ``stems`` (default: every lesson) with ``jobs_n`` processes."""
    from labkit.grader.pipeline import grade
    from labkit.mutants.run import make, write_notebooks

    stems = stems or lessons()
    subs = tmp / "subs"
    for folder in ("solutions", "lessons"):
        (subs / folder).mkdir(parents=True)
        for stem in stems:
            shutil.copy(REPO / folder / f"{stem}.ipynb", subs / folder / f"{stem}.ipynb")
    made = {sid: lm for sid, lm in build(tmp / "all-mistakes").items() if lm[0] in stems}
    for sid in made:
        shutil.copytree(tmp / "all-mistakes" / sid, subs / "mistakes" / sid)
    mutants = {}
    for stem in stems:
        solution = contract.read(REPO / "solutions" / f"{stem}.ipynb")
        sample = make(solution, None, MUTANT_SEED, MUTANT_SAMPLE)
        mutants[stem] = write_notebooks(solution, stem, sample, subs / "mutants", prefix=f"{stem[:2]}-")
    out = tmp / "out"
    edited = {sid: (*m.edits, *m.expect) for sid, (_, m) in made.items()}
    edited.update({sid: (m.exercise,) for by_student in mutants.values() for sid, m in by_student.items()})
    states = grade(
        [str(subs / f) for f in ("solutions", "lessons", "mistakes", "mutants")],
        out,
        jobs_n=jobs_n,
        seed=SEEDS[0],
        also_seeds=SEEDS[1:],
        root=REPO,
        progress=False,
        keep=True,
        also_only=lambda student, lesson: edited.get(student),
        pages=lambda student, lesson: student in ("solutions", "lessons"),  # no test reads a variant's page
        # the solutions' executed notebooks become reports (test_lessons): their experiments run; every
        # other notebook leaves out what no verdict reads, judged against a reference that ran them all
        experiments=lambda student, lesson: student == "solutions",
    )
    with open(out / "grades.csv", newline="") as f:
        rows = {(r["student"], r["lesson"]): r for r in csv.DictReader(f)}
    return CourseRun(out, rows, {(s["student"], s["lesson"]): s for s in states}, made, mutants, SEEDS)
