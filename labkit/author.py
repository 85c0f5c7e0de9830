"""``labkit author NN``: one command for the author's loop (issue 37) — everything a lesson must pass, one table.

Steps, in order (each timed; a step that fails does not stop the later ones unless they need it):

1. **release** — ``lessons/`` regenerated from ``solutions/`` (the contract linted on the way);
2. **kernel labkit** — the grading kernel imports this course's labkit (else the two folders are named);
   then **experiments** — which of the solution's ``experiment`` cells a graded run leaves out, and the
   name that keeps each other one running (a report: such a cell costs time in every submission);
3. **grade** — ONE grading run of the solution, the student version, every mistake of
   ``tests/mistakes/lessonNN.py`` and a sample of mutants (``--mutants``), under the run seed and two more
   (``--also-seeds``; the notebook runs once, the probes are redrawn);
4. the verdicts, read from that run:

   * **solution** full marks under every seed; **student version** 0, every exercise not-implemented;
   * **rules** — every card lists rules, every weighted check names one, every rule is judged;
   * **mistakes** — a broken exercise keeps at most half (its message naming the ``case`` words), the
     others full marks, ``expect`` exact; ``public`` ones flagged by ``check()``;
   * **mutants** — the killed share of the sample, and no cascade.

The table goes to stdout; the run's OUT keeps everything (``--out``). Exit 0 when every step passed.
"""

from __future__ import annotations

import importlib
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from labkit import contract


@dataclass
class Step:
    name: str
    ok: bool
    detail: str
    seconds: float


def _mistakes(root: Path, stem: str) -> list:
    """The lesson's Mistake list from the course's tests/mistakes/lessonNN.py ([] when it has none)."""
    folder = root / "tests"
    if not (folder / "mistakes" / f"lesson{stem[:2]}.py").exists():
        return []
    sys.path.insert(0, str(folder))
    try:
        return list(importlib.import_module(f"mistakes.lesson{stem[:2]}").MISTAKES)
    finally:
        sys.path.remove(str(folder))


def flagged(executed: Path, exercises) -> bool:
    """Whether the check("…") cell of every one of ``exercises`` shows a ✗ in the executed notebook (the
    mistakes suite's test of "check() flags it before submission" uses this one too)."""
    try:
        nb = contract.read(executed)
    except OSError:
        return False
    for ex in exercises:
        cells = [c for c in nb.cells if c.cell_type == "code" and re.search(rf"check\(\s*['\"]{ex}['\"]", c.source)]
        if "✗" not in "".join(o.get("text", "") for c in cells for o in c.get("outputs", [])):
            return False
    return True


def _by_seed(state: dict, seeds: list) -> dict:
    return {seeds[0]: state["outcomes"], **{int(k): v for k, v in (state.get("also") or {}).items()}}


def verdicts(stem: str, solution, states: dict, seeds: list, out: Path, mistakes: dict, mutants: dict) -> list[Step]:
    """The checks of step 4 on one grading run's states ((student, lesson) -> state)."""
    steps = []
    sol = states.get(("solutions", stem))
    bad = [] if sol else ["not graded"]
    for seed, outs in (_by_seed(sol, seeds) if sol else {}).items():
        bad += [
            f"seed {seed}: {o['exercise']} {o['points']}/{o['max_points']}: {o['message'][:120]}"
            for o in outs
            if o["status"] != "passed"
        ]
    steps.append(Step("solution: full marks under every seed", not bad, "; ".join(bad[:3]) or "ok", 0))
    les = states.get(("lessons", stem))
    off = [] if les else ["not graded"]
    for seed, outs in (_by_seed(les, seeds) if les else {}).items():
        off += [f"seed {seed}: {o['exercise']} {o['status']}" for o in outs if o["status"] != "not-implemented"]
    steps.append(Step("student version: 0, every exercise not-implemented", not off, "; ".join(off[:3]) or "ok", 0))
    cards = {e.name: contract.card_rules(solution.cells[e.index].source) for e in contract.exercises(solution)}
    problems = [f"{ex}: no rules" for ex, rules in cards.items() if not rules]
    for seed, outs in (_by_seed(sol, seeds) if sol else {}).items():
        for o in outs:
            rules, checks = cards.get(o["exercise"], {}), [c for c in o["checks"] if c["weight"] > 0]
            problems += [
                f"{o['exercise']}: '{c['what']}' names no rule of its card"
                for c in checks
                if c.get("rule") not in rules
            ]
            problems += [
                f"seed {seed}, {o['exercise']}: rule '{r}' judged by no check"
                for r in sorted(set(rules) - {c.get("rule") for c in checks})
            ]
    steps.append(
        Step(
            "rules: every card rule judged, every check naming one",
            not problems,
            "; ".join(dict.fromkeys(problems)) or f"{sum(map(len, cards.values()))} rules",
            0,
        )
    )
    wrong, n_flagged, broken = [], 0, 0
    for sid, m in mistakes.items():
        state = states.get((sid, stem))
        if state is None:
            wrong.append(f"{sid}: not graded")
            continue
        correct = all(
            m.expect.get(ex) == o["max_points"] for o in state["outcomes"] for ex in m.broken if o["exercise"] == ex
        )
        for seed, outs in _by_seed(state, seeds).items():
            for o in outs:
                ex = o["exercise"]
                if ex in m.expect and o["points"] != m.expect[ex]:
                    wrong.append(f"{sid} (seed {seed}): {ex} {o['points']}, expected {m.expect[ex]}")
                elif ex in m.broken and ex not in m.expect and o["points"] > o["max_points"] / 2:
                    wrong.append(f"{sid} (seed {seed}): {ex} kept {o['points']}/{o['max_points']}")
                elif ex in m.broken and ex not in m.expect:
                    wrong += [
                        f"{sid}: the message names no '{w}'" for w in m.case if w.lower() not in o["message"].lower()
                    ]
                elif ex not in m.broken and o["points"] != o["max_points"]:
                    wrong.append(f"{sid} (seed {seed}): cascade, {ex} lost points")
        if not correct:
            broken += 1
            caught = flagged(out / "executed" / sid / f"{stem}.ipynb", m.broken)
            n_flagged += caught
            if m.public and not caught:
                wrong.append(f"{sid}: check() does not flag it (public=True)")
    share = f"check() flags {n_flagged}/{broken} broken" if broken else "no mistakes file"
    steps.append(
        Step(
            f"mistakes: {len(mistakes)} under {len(seeds)} seeds",
            not wrong and (not broken or n_flagged >= 0.9 * broken),
            "; ".join(dict.fromkeys(wrong[:4])) or share,
            0,
        )
    )
    if mutants:
        from labkit.mutants.run import classify

        points = {e.name: e.points for e in contract.exercises(solution)}
        results = classify(mutants, out, points)
        killed = sum(r.verdict == "killed" for r in results)
        cascades = [r.student for r in results if r.verdict == "cascade"]
        survivors = [f"{r.mutant.exercise}: {r.mutant.what}" for r in results if r.verdict == "survived"]
        steps.append(
            Step(
                f"mutants: {killed}/{len(results)} killed",
                not cascades,
                ("cascade: " + ", ".join(cascades)) if cascades else ("; ".join(survivors[:3]) or "all killed"),
                0,
            )
        )
    return steps


def experiments_step(root: Path, stem: str, solution) -> Step:
    """Which of the solution's ``experiment`` cells a graded run leaves out, and why each other one runs:
    a tagged cell that also binds what later code or a probe reads runs in every graded submission (split
    it: the definitions in an untagged cell, the experiment in the tagged one). A report, not a verdict."""
    from labkit.grader.records.lessons import Registry
    from labkit.grader.sandboxed import skipping

    t, lesson = time.monotonic(), Registry(root).get(stem)
    run = skipping.tagged_but_run(solution, tuple(lesson.experiments), skipping.lesson_reads(lesson))
    n = sum(c.cell_type == "code" and c.source in set(lesson.experiments) for c in solution.cells)
    first = {i: solution.cells[i].source.strip().splitlines()[0][:40] for i in run}
    detail = "; ".join(f"cell {i} ({first[i]}…) runs: {', '.join(why) or '?'}" for i, why in run.items())
    name = f"experiments: {n - len(run)} of {n} tagged cells left out while grading"
    return Step(name, True, detail or "every one left out", time.monotonic() - t)


def author(stem: str, root: Path, out: Path, jobs: int = 2, seeds=(2024, 7, 99), n_mutants: int = 3) -> list[Step]:
    """Run every step for lesson ``stem`` of the course folder ``root`` into ``out``; the steps with their times."""
    import shutil

    from labkit.grader.pipeline import grade
    from labkit.grader.sandboxed.which_labkit import LabkitMismatch, check_same_labkit
    from labkit.mutants.run import make, write_notebooks
    from labkit.release import release

    steps, t = [], time.monotonic()

    def done(name, ok, detail):
        nonlocal t
        steps.append(Step(name, ok, detail, time.monotonic() - t))
        t = time.monotonic()
        return ok

    if not done("release", release(root) == 0, "lessons/ regenerated from solutions/"):
        return steps
    try:
        done("kernel labkit", True, f"the kernel imports {check_same_labkit()}")
    except LabkitMismatch as exc:
        done("kernel labkit", False, str(exc))
        return steps
    solution = contract.read(root / "solutions" / f"{stem}.ipynb")
    steps.append(experiments_step(root, stem, solution))
    subs, out = Path(out) / "submissions", Path(out)
    shutil.rmtree(subs, ignore_errors=True)
    for folder in ("solutions", "lessons"):
        (subs / folder).mkdir(parents=True)
        shutil.copy(root / folder / f"{stem}.ipynb", subs / folder / f"{stem}.ipynb")
    mistakes = {}
    if _mistakes(root, stem):
        sys.path.insert(0, str(root / "tests"))
        try:
            from mistakes.spec import apply
        finally:
            sys.path.remove(str(root / "tests"))
        for m in _mistakes(root, stem):
            sid = f"{stem[:2]}-{m.name}"
            (subs / "mistakes" / sid).mkdir(parents=True)
            (subs / "mistakes" / sid / f"{stem}.ipynb").write_text(contract.dumps(apply(solution, m)), encoding="utf-8")
            mistakes[sid] = m
    mutants = write_notebooks(solution, stem, make(solution, None, 0, n_mutants), subs / "mutants", f"{stem[:2]}-")
    edited = {sid: (*m.edits, *m.expect) for sid, m in mistakes.items()}
    edited.update({sid: (m.exercise,) for sid, m in mutants.items()})
    graded = grade(
        [str(p) for p in sorted(subs.iterdir())],
        out / "grading",
        jobs_n=jobs,
        seed=seeds[0],
        also_seeds=seeds[1:],
        root=root,
        progress=False,
        keep=True,
        also_only=lambda student, lesson: edited.get(student),
        pages=lambda student, lesson: student in ("solutions", "lessons"),
    )
    states = {(s["student"], s["lesson"]): s for s in graded}
    n = len(states)
    done(
        f"grade: {n} notebooks under seeds {', '.join(map(str, seeds))}",
        n == 2 + len(mistakes) + len(mutants),
        f"{out / 'grading'}",
    )
    for step in verdicts(stem, solution, states, list(seeds), out / "grading", mistakes, mutants):
        steps.append(step)
    return steps


def table(steps: list[Step]) -> str:
    """The steps as a plain-text table: step, result, seconds, detail."""
    width = max(len(s.name) for s in steps)
    lines = [f"{'step':<{width}}  result  seconds  detail"]
    lines += [f"{s.name:<{width}}  {'ok' if s.ok else 'FAIL':<6}  {s.seconds:>7.1f}  {s.detail}" for s in steps]
    return "\n".join(lines)
