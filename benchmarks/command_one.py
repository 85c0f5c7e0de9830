"""Benchmark: the README's command 1 against plain execution of the same notebooks (issue 35, item 5).

    python benchmarks/command_one.py [--plain-jobs 2] [--no-plain]

1. ``labkit grade solutions lessons -o OUT -j 2``, as the README runs it, in a fresh output folder with a
   fresh reference cache (``LABKIT_CACHE``), as on a new machine: its wall time and the CPU seconds of every
   process it started (reaped children; the sandboxed kernels are bwrap's, which the grader kills rather
   than reaps, so their CPU shows only in the wall time).
2. The same 12 notebooks (every ``solutions/`` and ``lessons/`` notebook) executed plainly at full budget,
   as a student's Run All does: ``jupyter nbconvert --execute`` (no sandbox, no probes, errors allowed, so a
   student version runs every cell), ``--plain-jobs`` at a time, in the same run.

Prints both beside the goals (grading ≤ 90 s, ≤ 0.25 × the plain execution); the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
GOAL_S, GOAL_RATIO = 90.0, 0.25
# Issue 35's figures, measured before it on a quiet machine (the same two steps, 2026-12-24).
BEFORE = {"grading_s": 134.0, "plain_s": 350.0}


def children_cpu() -> float:
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return c.ru_utime + c.ru_stime


def load() -> float:
    return os.getloadavg()[0]


def command_one(tmp: Path) -> dict:
    env = dict(os.environ, LABKIT_CACHE=str(tmp / "cache"))  # a fresh shared cache: nothing reused
    cmd = [sys.executable, "-m", "labkit", "grade", "solutions", "lessons", "-o", str(tmp / "out"), "-j", "2"]
    c0, t0 = children_cpu(), time.monotonic()
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True)
    wall, cpu = time.monotonic() - t0, children_cpu() - c0
    if proc.returncode != 0:
        raise RuntimeError(f"command 1 failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    rows = (tmp / "out" / "grades.csv").read_text().splitlines()[1:]
    marks = {tuple(r.split(",")[:2]): r.split(",")[2:4] for r in rows}
    full = all(p == m for (s, _), (p, m) in marks.items() if s == "solutions")
    zero = all(float(p) == 0 for (s, _), (p, _m) in marks.items() if s == "lessons")
    return {"wall": wall, "cpu": cpu, "notebooks": len(rows), "solutions_full": full, "lessons_zero": zero}


def plain_one(nb: Path, tmp: Path) -> float:
    """One notebook executed as it ships (full budget), errors allowed; its wall seconds."""
    work = tmp / "plain" / nb.parent.name / nb.stem  # a copy in a folder of its own: what it writes stays there
    work.mkdir(parents=True)
    copy = work / nb.name
    copy.write_bytes(nb.read_bytes())
    env = dict(os.environ, MUJOCO_GL="egl", PYOPENGL_PLATFORM="egl", OMP_NUM_THREADS="2", MKL_NUM_THREADS="2")
    cmd = [sys.executable, "-m", "jupyter", "nbconvert", "--to", "notebook", "--execute", "--allow-errors"]
    cmd += ["--ExecutePreprocessor.timeout=3600", "--output", "executed", str(copy)]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"plain execution of {nb} failed:\n{proc.stderr[-2000:]}")
    return time.monotonic() - t0


def plain(tmp: Path, jobs: int) -> dict:
    notebooks = sorted((REPO / "solutions").glob("*.ipynb")) + sorted((REPO / "lessons").glob("*.ipynb"))
    c0, t0 = children_cpu(), time.monotonic()
    with ThreadPoolExecutor(jobs) as ex:
        seconds = dict(zip(notebooks, ex.map(lambda nb: plain_one(nb, tmp), notebooks)))
    return {
        "wall": time.monotonic() - t0,
        "cpu": children_cpu() - c0,
        "per_notebook": {f"{p.parent.name}/{p.stem}": round(s, 1) for p, s in seconds.items()},
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--plain-jobs", type=int, default=2, help="plain executions at a time (command 1 runs -j 2)")
    p.add_argument("--no-plain", action="store_true", help="only command 1")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-cmd1-") as t:
        tmp = Path(t)
        load0 = load()
        graded = command_one(tmp)
        load1 = load()
        flat = None if args.no_plain else plain(tmp, args.plain_jobs)
    ratio = graded["wall"] / flat["wall"] if flat else None
    print(f"load average before/after command 1: {load0:.2f} / {load1:.2f}")
    print(f"{'':34} {'now':>9} {'before':>9} {'goal':>9}")
    print(f"{'command 1, grading wall':34} {graded['wall']:>8.1f}s {BEFORE['grading_s']:>8.0f}s {GOAL_S:>8.0f}s")
    print(f"{'  CPU of its reaped processes':34} {graded['cpu']:>8.1f}s")
    if flat:
        print(f"{'plain execution, full budget, wall':34} {flat['wall']:>8.1f}s {BEFORE['plain_s']:>8.0f}s")
        print(
            f"{'ratio grading / plain':34} {ratio:>9.2f} {BEFORE['grading_s'] / BEFORE['plain_s']:>9.2f} "
            f"{GOAL_RATIO:>9.2f}"
        )
        for name, s in flat["per_notebook"].items():
            print(f"  plain {name:40} {s:7.1f}s")
    print(f"solutions at full marks: {graded['solutions_full']}; lessons at 0: {graded['lessons_zero']}")
    print(
        json.dumps(
            {
                "command_one": graded,
                "plain": flat,
                "ratio": ratio,
                "before": BEFORE,
                "goal": {"seconds": GOAL_S, "ratio": GOAL_RATIO},
            }
        )
    )
    ok = graded["wall"] <= GOAL_S and (ratio is None or ratio <= GOAL_RATIO)
    return 0 if ok and graded["solutions_full"] and graded["lessons_zero"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
