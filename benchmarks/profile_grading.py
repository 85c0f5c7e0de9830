"""Benchmark: where a graded submission's time goes, per lesson (issue 35, item 1).

    python benchmarks/profile_grading.py [--lessons 01,05] [--mistakes 3] [-j 1] [--out DIR]
    python benchmarks/profile_grading.py --from OUT [OUT ...]    # the profile of grading runs already made

Grades, in one run with the reference cache off (so the reference runs are timed too): every chosen lesson's
solution, its student version and ``--mistakes`` of its planted mistakes (tests/mistakes, a fixed draw), under
seed 2024 with seeds 7 and 99 redrawn for the exercises a mistake edits, as the test suite grades them. It
reads grader.log's per-submission lines (kernel start, the slowest cells, the phases) and the records'
phases (judges, feedback page) and prints, per lesson, the mean seconds of a mistake variant by kind of
cell (the grader's guard cell, the setup cell, exercise cells, check cells, other cells), the sandbox and
kernel overhead, the probes, the judges and the page, then the five slowest cells. The class page is timed
once for the whole run.
"""

from __future__ import annotations

import argparse
import os
import random
import re
import shutil
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tests"))
SEEDS = (2024, 7, 99)


def cell_kinds(stem: str) -> dict[int, str]:
    """Prepared-notebook cell index -> kind, from the solution (a mistake variant has the same cells)."""
    from labkit import contract
    from labkit.grader.sandboxed.prepare import prepare
    from labkit.grader.sandboxed.skipping import _CHECK_CELL, TAG

    nb = prepare(contract.read(REPO / "solutions" / f"{stem}.ipynb"), {}, "g")
    exercises = {e.index for e in contract.exercises(nb)}
    kinds = {}
    for i, c in enumerate(nb.cells):
        if c.cell_type != "code":
            continue
        if i == 0:
            kinds[i] = "guard (imports torch)"
        elif "labkit.setup(" in c.source:
            kinds[i] = "setup"
        elif i in exercises:
            kinds[i] = "exercise"
        elif _CHECK_CELL.match(c.source):
            kinds[i] = "check"
        elif TAG in contract.tags(c):
            kinds[i] = "experiment (run)"
        else:
            kinds[i] = "other"
    return kinds


_TIMES = re.compile(
    r"INFO\s+(\S+) / (\S+): cell times: kernel start ([\d.]+) s; slowest cells (.*?); (\d+) others ([\d.]+) s"
)


def build(subs: Path, stems: list[str], per_lesson: int) -> dict:
    from mistakes.make import build as build_mistakes

    for folder in ("solutions", "lessons"):
        (subs / folder).mkdir(parents=True)
        for stem in stems:
            shutil.copy(REPO / folder / f"{stem}.ipynb", subs / folder / f"{stem}.ipynb")
    made = build_mistakes(subs.parent / "all-mistakes")
    rng = random.Random(0)
    for stem in stems:
        ids = sorted(sid for sid, (lesson, _) in made.items() if lesson == stem)
        for sid in rng.sample(ids, min(per_lesson, len(ids))):
            shutil.copytree(subs.parent / "all-mistakes" / sid, subs / "mistakes" / sid)
    return made


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lessons", default="", help="comma-separated lesson numbers (default: all)")
    ap.add_argument("--mistakes", type=int, default=3, help="planted mistakes graded per lesson")
    ap.add_argument("-j", type=int, default=1, help="grading processes (1: no contention in the figures)")
    ap.add_argument("--out", default="", help="keep the grading run here (default: a temporary folder)")
    ap.add_argument("--from", dest="runs", nargs="+", help="profile these grading runs' OUT folders instead")
    args = ap.parse_args()
    if args.runs:
        import json

        states = [json.loads(p.read_text()) for out in args.runs for p in sorted(Path(out, ".state").glob("*.json"))]
        text = "".join((Path(out) / "grader.log").read_text() for out in args.runs)
        stems = sorted({s["lesson"] for s in states if s.get("lesson")})
        args.j, args.mistakes = "as run", "every"
        return report(text, states, stems, None, None, args)
    os.environ["LABKIT_CACHE"] = "off"  # time the reference runs too
    from labkit import contract
    from labkit.grader.pipeline import grade
    from labkit.grader.records import class_page

    only = {s.strip() for s in args.lessons.split(",") if s.strip()}
    stems = [
        s for s in contract.LESSONS if (REPO / "solutions" / f"{s}.ipynb").exists() and (not only or s[:2] in only)
    ]
    root = Path(args.out or tempfile.mkdtemp(prefix="labkit-profile-"))
    shutil.rmtree(root, ignore_errors=True)
    made = build(root / "subs", stems, args.mistakes)
    edited = {sid: (*m.edits, *m.expect) for sid, (_, m) in made.items()}
    t0 = time.monotonic()
    states = grade(
        [str(root / "subs" / f) for f in ("solutions", "lessons", "mistakes")],
        root / "out",
        jobs_n=args.j,
        seed=SEEDS[0],
        also_seeds=SEEDS[1:],
        root=REPO,
        progress=True,
        keep=True,
        also_only=lambda student, lesson: edited.get(student),
        pages=lambda student, lesson: student in ("solutions", "lessons"),
    )
    wall = time.monotonic() - t0
    t1 = time.monotonic()
    class_page.render(states)  # what the run wrote as OUT/summary.html, rendered again to time it
    page_s = time.monotonic() - t1
    report((root / "out" / "grader.log").read_text(), states, stems, wall, page_s, args)


def report(text: str, states: list, stems: list[str], wall, class_page_s, args) -> None:
    rows = defaultdict(lambda: defaultdict(float))
    slow = defaultdict(lambda: defaultdict(list))
    counts = defaultdict(int)
    kinds = {stem: cell_kinds(stem) for stem in stems}
    other_phases = {(s["student"], s["lesson"]): s.get("seconds") or {} for s in states}
    for m in _TIMES.finditer(text):
        student, stem, start, top, _, rest = m.groups()
        key = stem if student not in ("solutions", "lessons") else f"{stem} ({student})"
        counts[key] += 1
        r = rows[key]
        r["kernel start"] += float(start)
        listed = 0.0
        for i, t in re.findall(r"(\d+) ([\d.]+) s", top):
            kind = kinds[stem].get(int(i), "other")
            r[kind] += float(t)
            listed += float(t)
            slow[key][f"cell {i} ({kind})"].append(float(t))
        r["other"] += float(rest)
        ph = other_phases.get((student, stem), {})
        r["sandbox, kernel client"] += max(float(ph.get("cells", 0)) - float(start) - listed - float(rest), 0.0)
        for phase in ("probes", "judges", "page"):
            r[phase] += float(ph.get(phase, 0.0))
    columns = ["kernel start", "guard (imports torch)", "setup", "exercise", "check", "other", "experiment (run)"]
    columns += ["sandbox, kernel client", "probes", "judges", "page"]
    print(f"\nProfile of a graded submission, mean seconds (-j {args.j}; {args.mistakes} mistakes per lesson)\n")
    print("| submission | n | " + " | ".join(columns) + " | total |")
    print("|---" * (len(columns) + 3) + "|")
    for key in sorted(rows):
        n, r = counts[key], rows[key]
        cells = [f"{r.get(c, 0.0) / n:.2f}" for c in columns]
        print(f"| {key} | {n} | " + " | ".join(cells) + f" | {sum(r.values()) / n:.1f} |")
    print("\nSlowest cells of a mistake variant (mean s):")
    for key in sorted(k for k in slow if "(" not in k):
        top = sorted(((sum(v) / len(v), c) for c, v in slow[key].items()), reverse=True)[:5]
        print(f"  {key}: " + ", ".join(f"{c} {t:.2f}" for t, c in top))
    if wall is not None:
        print(f"\nwhole run: {wall:.0f} s wall for {len(states)} notebooks; class page {class_page_s:.2f} s")


if __name__ == "__main__":
    main()
