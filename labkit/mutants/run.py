"""``labkit mutants LESSON``: how much of a lesson's wrong code its hidden checks catch.

1. **make**: every mutant of the solution's exercise cells (:mod:`labkit.mutants.operators`; only the
   lines between the solution markers), at most ``max_per_exercise`` per exercise (a seeded sample);
2. **grade**: all of them in ONE ``labkit grade`` run (``OUT/grading``, same pipeline, same sandbox);
3. **classify** each mutant by the points of the exercise it mutated: *killed* when that exercise keeps
   at most half its points, else *survived*; a survivor whose probe evidence equals the solution's on the
   probes' own inputs (re-collected, compared to 1e-9) and whose public check still passes is *probably
   equivalent* — listed, not counted. Any other exercise that lost points is a *cascade*: a grader bug
   (a dependency missing from ``uses``);
4. **report**: ``OUT/mutants.md`` (per exercise: made / equivalent / killed / survived / share killed,
   the survivors as diffs, the cascades) and ``OUT/mutants.json``.
"""

from __future__ import annotations

import csv
import difflib
import json
import random
from dataclasses import asdict, dataclass, field
from pathlib import Path

from labkit import contract
from labkit.mutants.operators import Mutant, mutants


@dataclass
class Result:
    mutant: Mutant
    student: str
    points: float | None = None  # of the mutated exercise
    max_points: float = 0.0
    verdict: str = ""  # killed | survived | equivalent | not-graded
    docked: dict = field(default_factory=dict)  # other exercise -> points lost (a cascade)
    time_limit: str = ""  # the cell limit the mutant ran into: what it docked is the time limit's, not a cascade


def make(solution, max_per_exercise: int | None, seed: int, sample: int | None = None) -> list[Mutant]:
    """The mutants of every exercise cell, sampled to at most ``max_per_exercise`` each (seeded), then
    to at most ``sample`` for the whole lesson (seeded: a fixed sample, e.g. the one CI grades)."""
    out = []
    for ex in contract.exercises(solution):
        ms = mutants(ex.name, solution.cells[ex.index].source)
        if max_per_exercise is not None and len(ms) > max_per_exercise:
            keep = sorted(random.Random(f"{seed}:{ex.name}").sample(range(len(ms)), max_per_exercise))
            ms = [ms[i] for i in keep]
        out += ms
    if sample is not None and len(out) > sample:
        keep = sorted(random.Random(f"{seed}:sample").sample(range(len(out)), sample))
        out = [out[i] for i in keep]
    return out


def write_notebooks(solution, lesson: str, ms: list[Mutant], folder: Path, prefix: str = "") -> dict[str, Mutant]:
    """Each mutant as ``folder/<prefix>mNNN-<exercise>/<lesson>.ipynb``; returns student id -> mutant."""
    import copy

    index = {e.name: e.index for e in contract.exercises(solution)}
    made = {}
    for i, m in enumerate(ms):
        nb = copy.deepcopy(solution)
        nb.cells[index[m.exercise]].source = m.source
        sid = f"{prefix}m{i:03d}-{m.exercise}"
        path = folder / sid / f"{lesson}.ipynb"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(contract.dumps(nb), encoding="utf-8")
        made[sid] = m
    return made


def classify(made: dict[str, Mutant], grading: Path, points: dict[str, float]) -> list[Result]:
    with open(grading / "grades.csv", newline="") as f:
        rows = {r["student"]: r for r in csv.DictReader(f)}
    limits = _time_limits(grading)
    results = []
    for sid, m in made.items():
        r, res = rows.get(sid), Result(m, sid, max_points=points[m.exercise], time_limit=limits.get(sid, ""))
        if r is None or r.get("status") != "graded" or r.get(m.exercise, "") == "":
            res.verdict = "not-graded"
        else:
            res.points = float(r[m.exercise])
            res.verdict = "killed" if res.points <= points[m.exercise] / 2 else "survived"
            res.docked = {
                e: round(p - float(r[e]), 2)
                for e, p in points.items()
                if e != m.exercise and r.get(e, "") != "" and float(r[e]) < p
            }
        results.append(res)
    return results


def _time_limits(grading: Path) -> dict[str, str]:
    """student -> the first time-limit problem of a cell in its graded run (OUT/.state), for those that had one."""
    import json

    out = {}
    for path in sorted((grading / ".state").glob("*.json")):
        try:
            state = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        hit = [c.get("problem", "") for c in state.get("cells") or [] if "limit" in str(c.get("problem", ""))]
        if hit:
            out[state.get("student", "")] = hit[0]
    return out


def _same(a, b) -> bool:
    import numpy as np

    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and (
            a.dtype == b.dtype == object or bool(np.allclose(a, b, rtol=1e-9, atol=1e-12, equal_nan=True))
        )
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        return abs(a - b) <= 1e-12 + 1e-9 * abs(b)
    return type(a) is type(b) and a == b


def _public_passes(executed: Path, exercise: str) -> bool:
    """True when the exercise's ``check("…")`` cell in the executed notebook shows no ✗."""
    import re

    try:
        nb = contract.read(executed)
    except (OSError, ValueError):
        return False
    text = "".join(
        o.get("text", "")
        for c in nb.cells
        if c.cell_type == "code" and re.search(rf"check\(\s*['\"]{exercise}['\"]", c.source)
        for o in c.get("outputs", [])
    )
    return "✗" not in text


def mark_equivalent(results: list[Result], lesson, grading: Path, seed: int, progress: bool = True) -> None:
    """Survivors whose evidence matches the solution's on the probes' inputs (and whose public check
    passes) become ``equivalent``: they changed no output the checks could see."""
    from tqdm.auto import tqdm

    from labkit.grader.backends import uid_slots
    from labkit.grader.judging import reference
    from labkit.grader.sandboxed.evidence import collect
    from labkit.grader.sandboxed.limits import MUTANT_TIMES, Limits
    from labkit.grader.sandboxed.probe import decode

    ref = reference.cached(grading, lesson, seed, Limits(**MUTANT_TIMES)) or {}  # the limits run() graded with
    survivors = [r for r in results if r.verdict == "survived"]
    for r in tqdm(survivors, desc="equivalence", unit="mutant", disable=not (progress and survivors)):
        ex = r.mutant.exercise
        executed = grading / "executed" / r.student / f"{lesson.stem}.ipynb"
        if ex not in ref or not _public_passes(executed, ex):
            continue
        nb = contract.read(grading.parent / "notebooks" / r.student / f"{lesson.stem}.ipynb")
        with uid_slots.slot() as slot:  # a uid no other kernel on this machine holds (another run's, say)
            ev = collect(nb, f"{lesson.stem}.ipynb", lesson, seed, Limits(), slot)
        got = ev.messages.get(ex, {})
        if got.get("ok") and _same(decode(got.get("value")), decode(ref[ex].get("value"))):
            r.verdict = "equivalent"


def diff(solution_cell: str, m: Mutant) -> str:
    lines = difflib.unified_diff(
        solution_cell.splitlines(),
        m.source.splitlines(),
        m.exercise + " (solution)",
        f"{m.exercise} (mutant: {m.operator}, line {m.line})",
        n=1,
        lineterm="",
    )
    return "\n".join(list(lines)[2:])


def table(results: list[Result], exercises) -> list[dict]:
    rows = []
    for ex in exercises:
        rs = [r for r in results if r.mutant.exercise == ex]
        n = {v: sum(r.verdict == v for r in rs) for v in ("killed", "survived", "equivalent", "not-graded")}
        counted = n["killed"] + n["survived"]
        rows.append(
            {"exercise": ex, "made": len(rs), **n, "share_killed": round(n["killed"] / counted, 3) if counted else None}
        )
    return rows


def report(stem: str, results: list[Result], solution, out: Path, seed: int) -> dict:
    cells = {e.name: solution.cells[e.index].source for e in contract.exercises(solution)}
    rows = table(results, list(cells))
    cascades = [r for r in results if r.docked and not r.time_limit]
    timed = [r for r in results if r.time_limit]
    lines = [
        f"# Mutants of {stem} (seed {seed})",
        "",
        "| exercise | made | probably equivalent | killed | survived | killed share |",
        "|---|---|---|---|---|---|",
    ]
    for t in rows:
        share = "—" if t["share_killed"] is None else f"{100 * t['share_killed']:.0f} %"
        lines.append(
            f"| {t['exercise']} | {t['made']} | {t['equivalent']} | {t['killed']} | {t['survived']} | {share} |"
        )
    killed, counted = sum(t["killed"] for t in rows), sum(t["killed"] + t["survived"] for t in rows)
    lines += [
        "",
        f"**{killed} of {counted} counted mutants killed** "
        f"({100 * killed / max(counted, 1):.0f} %); cascades: {len(cascades)}",
        "",
    ]
    for title, verdict in (
        ("Survivors", "survived"),
        ("Probably equivalent", "equivalent"),
        ("Not graded", "not-graded"),
    ):
        chosen = [r for r in results if r.verdict == verdict]
        if chosen:
            lines += [f"## {title}", ""]
            for r in chosen:
                got = "" if r.points is None else f" — kept {r.points:g} of {r.max_points:g}"
                lines += [
                    f"### {r.student}: {r.mutant.what}{got}",
                    "```diff",
                    diff(cells[r.mutant.exercise], r.mutant),
                    "```",
                    "",
                ]
    if cascades:
        lines += ["## Cascades (a mutant of one exercise docked another: a grader bug)", ""]
        lines += [f"- {r.student} ({r.mutant.what}): {r.docked}" for r in cascades]
    if timed:
        lines += ["## Time limit (a cell ran out of time: what it docked is the limit's, not a cascade)", ""]
        lines += [f"- {r.student} ({r.mutant.what}): {r.time_limit}; docked {r.docked or 'nothing'}" for r in timed]
    data = {
        "lesson": stem,
        "seed": seed,
        "table": rows,
        "killed": killed,
        "counted": counted,
        "cascades": [{"student": r.student, "docked": r.docked} for r in cascades],
        "time_limit": [{"student": r.student, "problem": r.time_limit, "docked": r.docked} for r in timed],
        "mutants": [
            {
                **asdict(r.mutant),
                "student": r.student,
                "verdict": r.verdict,
                "points": r.points,
                "max_points": r.max_points,
                "docked": r.docked,
            }
            for r in results
        ],
    }
    for d in data["mutants"]:
        d.pop("source")
    (out / "mutants.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    (out / "mutants.json").write_text(json.dumps(data, indent=1), encoding="utf-8")
    return data


def run(
    stem: str,
    out: Path,
    jobs: int = 2,
    max_per_exercise: int | None = None,
    seed: int = 0,
    root: Path | None = None,
    progress: bool = True,
    sample: int | None = None,
) -> dict:
    """Make, grade, classify and report the mutants of lesson ``stem``; returns the report's data."""
    from labkit.grader.pipeline import grade
    from labkit.grader.records.lessons import Registry
    from labkit.grader.sandboxed.limits import MUTANT_TIMES, Limits
    from labkit.registry import course_root

    root = Path(root or course_root())
    registry = Registry(root)
    lesson = registry.find(stem)
    if lesson is None:
        raise ValueError(f"no lesson {stem!r} in this course (solution, hidden tests and registry row needed)")
    solution = contract.read(root / "solutions" / f"{stem}.ipynb")
    out = Path(out)
    ms = make(solution, max_per_exercise, seed, sample)
    made = write_notebooks(solution, stem, ms, out / "notebooks")
    grading = out / "grading"
    grade(
        [str(out / "notebooks")],
        grading,
        jobs_n=jobs,
        seed=seed,
        root=root,
        limits=Limits(**MUTANT_TIMES),  # a mutant is the solution but for one edit: it keeps the solution's pace
        keep=True,
        progress=progress,
        registry=registry,
    )
    points = {e.name: e.points for e in contract.exercises(solution)}
    results = classify(made, grading, points)
    mark_equivalent(results, lesson, grading, seed, progress)
    return report(stem, results, solution, out, seed)
