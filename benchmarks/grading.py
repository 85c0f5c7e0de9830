"""Benchmark: the grader's own overhead per submission, and its throughput with ``-j 2`` (issue 4).

    python benchmarks/grading.py [--lessons toy,01_l2_regularization] [--copies 40] [--repeats 3]

Overhead = the full wall time of grading one submission (``grade_submission`` in this process, then
recording it as the head does: load, hidden tests, sandbox, kernel start, the notebook's cells,
probes, judging, feedback HTML, writing)
minus the time the same notebook's cells take in a plain nbclient kernel without the sandbox (same
grading parameters, same thread count; the plain kernel's start is *not* subtracted: starting a
kernel is the grader's cost). Each phase of the job (:func:`labkit.grader.job.run`) is timed exclusively (nested timed
calls subtracted) by wrapping the step functions; nothing about how they run is changed. Plain and graded
runs are interleaved ``--repeats`` times; the overhead is the median over (graded, plain run just
before it) pairs, which saw similar load, and "best" is fastest graded minus fastest plain; the
phases shown are those of the graded run with the median total. The first graded run of the process
(imports) is reported apart, since each worker of ``-j N`` pays it once per run. CPU seconds
(this process + reaped children; for the plain run the kernel's own ``process_time``) are shown
beside wall time because the shared machine's load swamps wall time. The sandboxed kernel runs
under bwrap, which is killed rather than left to reap it, so its CPU is not among the reaped
children: the graded CPU column is the grader's own (the kernel's work is in the plain run's).

Throughput: ``labkit grade -j 2`` (a fresh Python, as instructors run it) on ``--copies`` copies of
the solution notebook in a fresh output folder, reference run included.

Class run (``--class-run``): ``labkit grade -j 2`` on a class of ``--students`` (10) students × every
real lesson: students 0..N-3 submit a copy of the solution, the last two the blank lesson (a class
always has some), all in one fresh output folder with one command, reference runs included. Wall
time and CPU seconds of every process of the run (the grader, its workers and every kernel: a
cpuacct cgroup where one can be made, else reaped-children rusage) are printed beside
:data:`CLASS_BASELINE`, the same run measured before the lesson registry (issue 12).

Sandbox start (``--start-cost``; also printed after the overhead tables): the time from "here is a
notebook" to a kernel that answers, for a plain kernel (no sandbox), a kernel in a fresh sandbox
(bubblewrap, :mod:`labkit.grader.sandboxed.sandbox`) and the worker's pre-started sandboxed kernel (started
when the previous submission was done, 1 s before, as during its judging and recording), medians
of ``--start-repeats`` interleaved starts, beside :data:`START_BASELINE`, today's launcher before
bubblewrap. ``--no-prestart`` grades without the pre-started kernel (the overhead before issue 12's
item), for the before/after of the overhead table.

Lessons: ``toy`` (tests/toycourse) and every ``solutions/<stem>.ipynb`` that has hidden tests.
Prints tables; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import inspect
import json
import multiprocessing as mp
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
GOAL_OVERHEAD_S = 1.5  # issue 35: every lesson within 1.5 s of plain execution (issue 4 asked 3 s)
SEED = 11
# The class run before issue 12's registry / one-round-trip probes (commit a68a903, 2 CPUs shared).
CLASS_BASELINE = {
    "wall": 381.0,
    "cpu": 412.5,
    "submissions": 40,
    "note": "commit a68a903, 2 CPUs, load 4.1 at the end; 32 full marks, 8 zero; cpu from rusage, "
    "then complete: kernels were the workers' own children",
}
# Kernel start with the hand-written unshare/mount launcher before bubblewrap (commit a68a903, median of 8
# interleaved starts, load 3 on 2 CPUs): plain kernel 0.64 s, sandboxed 0.78 s, paired difference 0.11 s.
START_BASELINE = {"plain": 0.637, "sandboxed": 0.777, "cost": 0.107, "note": "unshare/mount launcher, a68a903"}
PHASES = [
    "load",
    "hidden tests",
    "prepare",
    "sandbox",
    "kernel start",
    "cells",
    "probes",
    "kernel stop",
    "judge",
    "feedback html",
    "record",
]


def lessons_available() -> dict[str, tuple[Path, str]]:
    """name -> (course root, lesson stem)."""
    from labkit.registry import STEMS

    found = {"toy": (REPO / "tests" / "toycourse", "01_l2_regularization")}
    for stem in STEMS:
        if (REPO / "solutions" / f"{stem}.ipynb").exists() and (REPO / "tests" / "autograder" / f"{stem}.py").exists():
            found[stem] = (REPO, stem)
    return found


def cpu_now() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


# ----------------------------------------------------------------------------- plain nbclient run
def plain_run(root: Path, stem: str) -> dict:
    """The solution's cells with grading parameters in an ordinary kernel: no sandbox, no probes."""
    import nbformat
    from jupyter_client import KernelManager
    from nbclient import NotebookClient

    from labkit import contract
    from labkit.grader.records.lessons import from_course
    from labkit.grader.sandboxed.prepare import prepare

    nb = prepare(contract.read(root / "solutions" / f"{stem}.ipynb"), from_course(root, stem).parameters)
    clock = nbformat.v4.new_code_cell("import time as __t; __cpu0, __wall0 = __t.process_time(), __t.monotonic()")
    done = nbformat.v4.new_code_cell("print(__t.process_time() - __cpu0, __t.monotonic() - __wall0)")
    nb.cells = [clock] + nb.cells + [done]
    with tempfile.TemporaryDirectory(prefix="bench-plain-") as work:
        (Path(work) / f"{stem}.ipynb").write_text(nbformat.writes(nb))
        env = dict(os.environ, OMP_NUM_THREADS="2", MKL_NUM_THREADS="2", MUJOCO_GL="egl", PYTHONHASHSEED="0")
        km = KernelManager(kernel_name="python3", transport="ipc", ip=str(Path(work) / "kernel"))  # as the grader
        client = NotebookClient(nb, km=km, timeout=900, allow_errors=True, resources={"metadata": {"path": work}})
        t0 = time.monotonic()
        try:
            with client.setup_kernel(cwd=work, env=env):
                t1 = time.monotonic()
                for i, cell in enumerate(nb.cells):
                    if cell.cell_type == "code":
                        client.execute_cell(cell, i)
        finally:
            if km.has_kernel:  # nbclient leaves a kernel it was handed running
                km.shutdown_kernel(now=True)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    if errors:
        raise RuntimeError(f"the solution of {stem} raised in a plain kernel: {errors[0].ename}: {errors[0].evalue}")
    cpu, wall = map(float, done.outputs[0].text.split())
    return {"kernel start": t1 - t0, "cells": wall, "cells cpu": cpu}


# ------------------------------------------------------------------ graded run, phases timed
class PhaseTimer:
    """Wraps functions so each call's time, minus timed calls nested in it, is added to its phase."""

    def __init__(self):
        self.seconds, self._stack, self._undo = {}, [], []

    def wrap(self, owner, name: str, phase: str) -> None:
        fn, raw = getattr(owner, name), inspect.getattr_static(owner, name)  # raw: classmethods stay such

        def timed(*args, **kw):
            self._stack.append(0.0)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kw)
            finally:
                took = time.perf_counter() - t0
                nested = self._stack.pop()
                self.seconds[phase] = self.seconds.get(phase, 0.0) + took - nested
                if self._stack:
                    self._stack[-1] += took

        setattr(owner, name, timed)
        self._undo.append((owner, name, raw))

    def restore(self) -> None:
        for owner, name, raw in reversed(self._undo):
            setattr(owner, name, raw)


def graded_run(lesson, reference: dict, out: Path, n: int) -> dict:
    """One submission of the solution notebook graded and recorded, every step timed."""
    from labkit.grader import job as job_function
    from labkit.grader import pipeline
    from labkit.grader.backends import pool as worker
    from labkit.grader.judging import hidden_tests, judge
    from labkit.grader.records import feedback_page, record
    from labkit.grader.records.lessons import Registry
    from labkit.grader.records.results import Job
    from labkit.grader.sandboxed import evidence, execute, limits, load

    sol = Path(lesson.solution)
    timer = PhaseTimer()
    for owner, name, phase in [
        (load, "load", "load"),
        (hidden_tests, "hidden_tests", "hidden tests"),
        (evidence, "prepare", "prepare"),
        (execute.Sandbox, "create", "sandbox"),
        (execute.Sandbox, "cleanup", "sandbox"),
        (execute.Session, "_start", "kernel start"),
        (execute.Session, "run_notebook", "cells"),
        (execute.Session, "run_code", "probes"),
        (execute.Session, "stop", "kernel stop"),
        (judge, "judge", "judge"),
        (feedback_page, "feedback_html", "feedback html"),
        (record, "write_outputs", "record"),
    ]:
        timer.wrap(owner, name, phase)
    try:
        c0, t0 = cpu_now(), time.perf_counter()
        job = Job(sol.read_bytes(), lesson, SEED, reference, limits.Limits(), (), sol.name, f"bench{n}")
        g = job_function.run(job, worker._slot["n"])  # the one job function, as a pool worker runs it
        run = pipeline.Run([], out, Registry.of([lesson]), limits.Limits())
        found = pipeline.Found(f"bench{n}", sol, lesson.stem, f"bench-{n}", {}, lesson, "bench")
        result = pipeline.record(run, found, g, "bench", {}).to_state()
        total, cpu = time.perf_counter() - t0, cpu_now() - c0
    finally:
        timer.restore()
    if result["status"] != "graded" or result["points"] != result["max_points"]:
        raise RuntimeError(f"the solution of {lesson.stem} did not earn full marks: {json.dumps(result)[:600]}")
    return dict(timer.seconds, total=total, cpu=cpu)


def overhead(name: str, root: Path, stem: str, repeats: int) -> dict:
    from labkit.grader.backends import pool as worker
    from labkit.grader.judging import reference
    from labkit.grader.records.lessons import from_course
    from labkit.grader.sandboxed import limits

    if worker._slot["lock"] is None:  # claim a sandbox uid slot like a worker does (other graders may run)
        worker._init_worker(mp.Value("i", 0))
    lesson = from_course(root, stem)
    with tempfile.TemporaryDirectory(prefix="bench-grade-") as out:
        ref = reference.compute(lesson, SEED, limits.Limits(), worker._slot["n"])
        cold = graded_run(lesson, ref, Path(out), 0)
        plains, graded = [], []
        for r in range(repeats):
            plains.append(plain_run(root, stem))
            graded.append(graded_run(lesson, ref, Path(out), r + 1))
            print(
                f"  {name} repeat {r + 1}/{repeats}: plain cells {plains[-1]['cells']:.2f} s, "
                f"graded {graded[-1]['total']:.2f} s",
                file=sys.stderr,
            )

    def med(rows, k):
        return statistics.median(row.get(k, 0.0) for row in rows)

    figures = {
        "plain kernel start": med(plains, "kernel start"),
        "plain cells": med(plains, "cells"),
        "plain cells cpu": med(plains, "cells cpu"),
        "graded": med(graded, "total"),
        "graded cpu": med(graded, "cpu"),
        "graded cold": cold["total"],
        "phases": {},
    }
    typical = sorted(graded, key=lambda g: g["total"])[(len(graded) - 1) // 2]  # the median run's phases sum up
    figures["phases"] = {p: typical.get(p, 0.0) for p in PHASES}
    figures["phases"]["other"] = typical["total"] - sum(figures["phases"].values())
    # each graded run is paired with the plain run just before it (similar load): median of the pairs
    figures["overhead"] = statistics.median(g["total"] - q["cells"] for g, q in zip(graded, plains))
    figures["overhead best"] = min(g["total"] for g in graded) - min(q["cells"] for q in plains)
    figures["overhead cpu"] = statistics.median(g["cpu"] - q["cells cpu"] for g, q in zip(graded, plains))
    return figures


# ------------------------------------------------------------------------------- sandbox start
def start_cost(repeats: int) -> dict:
    """Seconds until a kernel answers: plain, freshly sandboxed, pre-started (medians, interleaved)."""
    import nbformat
    from jupyter_client import KernelManager

    from labkit.grader.backends import pool as worker
    from labkit.grader.sandboxed import execute, limits

    if worker._slot["lock"] is None:
        worker._init_worker(mp.Value("i", 0))
    slot, lim = worker._slot["n"], limits.Limits()
    text = nbformat.writes(nbformat.v4.new_notebook())

    def plain():
        with tempfile.TemporaryDirectory(prefix="bench-start-") as w:
            km = KernelManager(kernel_name="python3", transport="ipc", ip=str(Path(w) / "k"))
            t0 = time.perf_counter()
            km.start_kernel(cwd=w)
            kc = km.client()
            kc.start_channels()
            kc.wait_for_ready(timeout=60)
            took = time.perf_counter() - t0
            kc.stop_channels()
            km.shutdown_kernel(now=True)
        return took

    def sandboxed(prestarted: bool):
        execute._drop_spares()
        if prestarted:  # a previous submission's sandbox, cleaned up: that starts the next kernel
            execute.PRESTART = True
            done = execute.Sandbox.create("prev.ipynb", text, lim, slot, [])
            done.cleanup()
            time.sleep(1.0)  # the previous submission is judged and recorded meanwhile
        t0 = time.perf_counter()
        sb = execute.Sandbox.create("x.ipynb", text, lim, slot, [])
        session = execute.Session(nbformat.v4.new_notebook(), sb, lim)
        session._start(session.nb)
        took = time.perf_counter() - t0
        session.stop()
        sb.cleanup(prestart=False)
        return took

    saved = execute.PRESTART
    rows = {"plain": [], "sandboxed": [], "pre-started": []}
    try:
        for _ in range(repeats):
            rows["plain"].append(plain())
            rows["sandboxed"].append(sandboxed(False))
            rows["pre-started"].append(sandboxed(True))
    finally:
        execute.PRESTART = saved
        execute._drop_spares()
    out = {k: statistics.median(v) for k, v in rows.items()}
    out["cost"] = statistics.median(b - a for a, b in zip(rows["plain"], rows["sandboxed"]))
    out["cost pre-started"] = statistics.median(b - a for a, b in zip(rows["plain"], rows["pre-started"]))
    out["repeats"], out["load"] = repeats, os.getloadavg()[0]
    return out


def print_start_cost(c: dict) -> None:
    b = START_BASELINE
    print(f"\nsandbox start per kernel (median of {c['repeats']}, load {c['load']:.1f}): until the kernel answers")
    print(f"{'':<42} {'plain':>7} {'sandboxed':>10} {'cost':>7}")
    print(f"{'before: ' + b['note']:<42} {b['plain']:>6.2f}s {b['sandboxed']:>9.2f}s {b['cost']:>6.2f}s")
    print(f"{'now: bubblewrap, fresh sandbox':<42} {c['plain']:>6.2f}s {c['sandboxed']:>9.2f}s {c['cost']:>6.2f}s")
    print(
        f"{'now: bubblewrap, pre-started':<42} {c['plain']:>6.2f}s {c['pre-started']:>9.2f}s "
        f"{c['cost pre-started']:>6.2f}s"
    )


# ---------------------------------------------------------------------------------- throughput
def throughput(root: Path, stem: str, copies: int) -> dict:
    """``labkit grade -j 2`` on ``copies`` copies of the solution, in a fresh output folder."""
    with tempfile.TemporaryDirectory(prefix="bench-class-") as tmp:
        subs = Path(tmp) / "subs"
        text = (root / "solutions" / f"{stem}.ipynb").read_text()
        for i in range(copies):
            (subs / f"s{i:03d}").mkdir(parents=True)
            (subs / f"s{i:03d}" / f"{stem}.ipynb").write_text(text)
        cmd = [
            sys.executable,
            "-m",
            "labkit",
            "grade",
            "--root",
            str(root),
            str(subs),
            "-o",
            str(Path(tmp) / "out"),
            "-j",
            "2",
            "--seed",
            str(SEED),
            "--quiet",
        ]
        c0, t0 = cpu_now(), time.perf_counter()
        proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
        wall, cpu = time.perf_counter() - t0, cpu_now() - c0
        if proc.returncode != 0:
            raise RuntimeError(f"labkit grade failed: {proc.stderr[-2000:]}")
        states = [json.loads(p.read_text()) for p in (Path(tmp) / "out" / ".state").glob("*.json")]
    full = sum(s["status"] == "graded" and s["points"] == s["max_points"] for s in states)
    return {
        "copies": copies,
        "full marks": full,
        "wall": wall,
        "cpu": cpu,
        "per submission": wall / copies,
        "per minute": 60 * copies / wall,
    }


def class_submissions(subs: Path, students: int, stems: list[str]) -> dict:
    """A class of ``students`` × ``stems`` in ``subs/<student>/<stem>.ipynb``, every notebook its own bytes, as
    a real class hands in: student i submits lesson L's i-th variant of tests/mistakes (broken ones and correct
    rewrites, cycling), student 0 the solution itself and the last two the blank lesson. Returns counts."""
    sys.path.insert(0, str(REPO / "tests"))
    import nbformat
    from mistakes.make import suites
    from mistakes.spec import apply

    from labkit import contract

    kinds = defaultdict(int)
    variants = suites()
    for stem in stems:
        solution = contract.read(REPO / "solutions" / f"{stem}.ipynb")
        mistakes = variants.get(stem, [])
        for i in range(students):
            (subs / f"s{i:02d}").mkdir(parents=True, exist_ok=True)
            if i >= students - 2:
                kind, text = "blank", (REPO / "lessons" / f"{stem}.ipynb").read_text()
            elif i == 0 or not mistakes:
                kind, text = "solution", (REPO / "solutions" / f"{stem}.ipynb").read_text()
            else:
                m = mistakes[(i - 1) % len(mistakes)]
                nb = apply(solution, m)
                if i - 1 >= len(mistakes):  # a second student with this variant: their own bytes all the same
                    nb.cells.append(nbformat.v4.new_markdown_cell(f"Student {i}'s notes."))
                kind, text = "variant", contract.dumps(nb)
            (subs / f"s{i:02d}" / f"{stem}.ipynb").write_text(text)
            kinds[kind] += 1
    return dict(kinds)


def class_run(students: int, backend: str = "-j 2") -> dict:
    """``labkit grade`` (``-j 2`` or ``--dask local:2``) on ``students`` students × the real lessons in one
    output folder, reference runs included."""
    from labkit.registry import STEMS

    stems = [s for s in STEMS if (REPO / "tests" / "autograder" / f"{s}.py").exists()]
    with tempfile.TemporaryDirectory(prefix="bench-class-run-") as tmp:
        subs = Path(tmp) / "subs"
        kinds = class_submissions(subs, students, stems)
        how = ["-j", "2"] if backend == "-j 2" else ["--dask", "local:2"]
        cmd = [sys.executable, "-m", "labkit", "grade", "--root", str(REPO), str(subs), "-o", str(Path(tmp) / "out")]
        cmd += [*how, "--seed", str(SEED), "--quiet"]
        env = {**os.environ, "LABKIT_CACHE": str(Path(tmp) / "cache")}  # a fresh machine: no cached reference
        group = _cpu_group()
        c0, t0 = cpu_now(), time.perf_counter()
        proc = subprocess.run(
            cmd,
            cwd=REPO,
            env=env,
            capture_output=True,
            text=True,
            preexec_fn=(lambda: (group / "tasks").write_text(str(os.getpid()))) if group else None,
        )
        wall, cpu = time.perf_counter() - t0, cpu_now() - c0
        if group:  # every process of the run, kernels in their bubblewrap sandboxes included
            cpu = int((group / "cpuacct.usage").read_text()) / 1e9
            _remove(group)
        if proc.returncode != 0:
            raise RuntimeError(f"labkit grade failed: {proc.stderr[-2000:]}")
        states = [json.loads(p.read_text()) for p in (Path(tmp) / "out" / ".state").glob("*.json")]
        refs = reference_seconds(states)
    full = sum(s["status"] == "graded" and s["points"] == s["max_points"] for s in states)
    zero = sum(s["status"] == "graded" and s["points"] == 0 for s in states)
    return {
        "backend": backend,
        "students": students,
        "lessons": len(stems),
        "submissions": len(states),
        "kinds": kinds,
        "full marks": full,
        "zero": zero,
        "errors": sum(s["status"] != "graded" for s in states),
        "wall": wall,
        "cpu": cpu,
        "reference wall": refs,
        "cpu from": "cgroup" if group else "rusage",
        "load": os.getloadavg()[0],
    }


def reference_seconds(states: list[dict]) -> dict:
    """lesson -> the seconds of its reference run: student s00 hands in the solution, which the reference's own
    run grades (the same bytes), so its record's phases are the reference's."""
    return {s["lesson"]: sum(s.get("seconds", {}).values()) for s in states if s["student"] == "s00"}


def at_scale(c: dict, students: int = 300, cores: int = 32) -> dict:
    """The figure for ``students`` × the lessons on ``cores`` cores, from a measured class run: every submission
    costs the run's CPU seconds per submission (the references spread over it), the work spreads over the cores
    (one kernel each), and no run is shorter than its longest reference run plus one submission."""
    n = students * c["lessons"]
    per = c["cpu"] / max(c["submissions"], 1)
    floor = max(c["reference wall"].values(), default=0.0) + c["wall"] * 2 / max(c["submissions"], 1)
    return {"submissions": n, "cores": cores, "cpu per submission": per, "wall": max(n * per / cores, floor)}


def _remove(group: Path) -> None:
    """Remove the run's cgroup once its last process (a sandbox's reaper) has left; a figure is never lost to it."""
    for _ in range(50):
        try:
            group.rmdir()
            return
        except OSError:
            time.sleep(0.2)
    print(f"note: {group} is still busy; remove it with rmdir later", file=sys.stderr)


def _cpu_group() -> Path | None:
    """A fresh cgroup-v1 cpuacct group for the run, or None. Reaped-children rusage misses kernels
    that bubblewrap's PID namespace reaps (they are never waited for by the grader's processes)."""
    group = Path("/sys/fs/cgroup/cpuacct") / f"labkit-bench-{os.getpid()}"
    try:
        group.mkdir()
        return group
    except OSError:
        return None


def print_class_run(runs: list[dict]) -> None:
    base = CLASS_BASELINE
    c0 = runs[0]
    print(
        f"\nclass run: {c0['students']} students × {c0['lessons']} lessons = {c0['submissions']} submissions "
        f"({', '.join(f'{v} {k}' for k, v in c0['kinds'].items())}), each notebook its own bytes"
    )
    print(f"{'':<16} {'wall':>9} {'cpu':>9} {'wall/nb':>8} {'cpu/nb':>7}  marks")
    if base:
        print(
            f"{'before (-j 2)':<16} {base['wall']:>8.1f}s {base['cpu']:>8.1f}s "
            f"{base['wall'] / base['submissions']:>7.2f}s {base['cpu'] / base['submissions']:>6.2f}s  ({base['note']})"
        )
    for c in runs:
        n = max(c["submissions"], 1)
        print(
            f"{c['backend']:<16} {c['wall']:>8.1f}s {c['cpu']:>8.1f}s {c['wall'] / n:>7.2f}s {c['cpu'] / n:>6.2f}s  "
            f"{c['full marks']} full, {c['zero']} zero, {c['errors']} not graded; load {c['load']:.1f} at the end, "
            f"cpu from {c['cpu from']}"
        )
    for c in runs:
        big = at_scale(c)
        print(
            f"from {c['backend']}: 300 students × {c['lessons']} lessons = {big['submissions']} submissions on "
            f"{big['cores']} cores ≈ {big['wall'] / 60:.0f} min ({big['cpu per submission']:.1f} CPU s a submission)"
        )


def main(argv=None) -> int:
    available = lessons_available()
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--lessons", default=",".join(available), help=f"comma-separated, of: {', '.join(available)}")
    p.add_argument("--copies", type=int, default=40, help="submissions per lesson in the -j 2 throughput run")
    p.add_argument("--repeats", type=int, default=3, help="interleaved plain/graded runs per lesson (medians)")
    p.add_argument("--no-throughput", action="store_true", help="only the per-submission overhead")
    p.add_argument("--class-run", action="store_true", help="only the class run (students × the real lessons)")
    p.add_argument("--students", type=int, default=30, help="students in the class run")
    p.add_argument("--backend", choices=["j2", "dask", "both"], default="both", help="the class run's backends")
    p.add_argument("--start-cost", action="store_true", help="only the sandbox start cost per kernel")
    p.add_argument("--start-repeats", type=int, default=8, help="kernel starts per kind in the start-cost table")
    p.add_argument("--no-prestart", action="store_true", help="grade without the pre-started kernel (before)")
    args = p.parse_args(argv)
    if args.no_prestart:
        from labkit.grader.sandboxed import execute

        execute.PRESTART = False
    if args.start_cost:
        c = start_cost(args.start_repeats)
        print_start_cost(c)
        print(json.dumps({"start_cost": {k: round(v, 3) for k, v in c.items()}, "baseline": START_BASELINE}))
        return 0
    if args.class_run:
        backends = {"j2": ["-j 2"], "dask": ["--dask local:2"], "both": ["-j 2", "--dask local:2"]}[args.backend]
        runs = [class_run(args.students, b) for b in backends]
        print_class_run(runs)
        rounded = [{k: round(v, 2) if isinstance(v, float) else v for k, v in c.items()} for c in runs]
        print(json.dumps({"class_run": rounded, "at_scale": [at_scale(c) for c in runs], "baseline": CLASS_BASELINE}))
        return 0
    names = [n.strip() for n in args.lessons.split(",") if n.strip()]
    unknown = [n for n in names if n not in available]
    if unknown:
        p.error(f"unknown or unfinished lesson(s) {unknown}; available: {list(available)}")
    load_before = os.getloadavg()
    results, failed = {}, {}
    for name in names:
        root, stem = available[name]
        try:  # a lesson whose solution is mid-edit must not cost the others' figures
            print(f"{name}: overhead ({args.repeats} repeats)", file=sys.stderr)
            results[name] = overhead(name, root, stem, args.repeats)
            if not args.no_throughput and args.copies > 0:
                print(f"{name}: throughput, {args.copies} copies with -j 2", file=sys.stderr)
                results[name]["throughput"] = throughput(root, stem, args.copies)
        except Exception as exc:
            failed[name] = f"{type(exc).__name__}: {exc}"[:300]
            results.pop(name, None)
            print(f"{name}: FAILED {failed[name]}", file=sys.stderr)
    load_after = os.getloadavg()
    print_tables(results, load_before, load_after)
    start = start_cost(args.start_repeats) if args.start_repeats > 0 else None
    if start:
        print_start_cost(start)
    print(
        json.dumps(
            {
                "goal_overhead_s": GOAL_OVERHEAD_S,
                "load_avg_1m": [round(load_before[0], 2), round(load_after[0], 2)],
                "cpus": os.cpu_count(),
                "repeats": args.repeats,
                "lessons": {
                    n: {
                        "overhead_s": round(r["overhead"], 2),
                        "overhead_best_s": round(r["overhead best"], 2),
                        "overhead_cpu_s": round(r["overhead cpu"], 2),
                        "graded_s": round(r["graded"], 2),
                        "plain_cells_s": round(r["plain cells"], 2),
                        "meets_goal": r["overhead"] <= GOAL_OVERHEAD_S,
                        **(
                            {
                                "copies": r["throughput"]["copies"],
                                "throughput_per_min": round(r["throughput"]["per minute"], 2),
                                "wall_s": round(r["throughput"]["wall"], 1),
                            }
                            if "throughput" in r
                            else {}
                        ),
                    }
                    for n, r in results.items()
                },
                "failed": failed,
                "prestart": not args.no_prestart,
                "start_cost": start and {k: round(v, 3) for k, v in start.items()},
            }
        )
    )
    return 0


def print_tables(results: dict, load_before, load_after) -> None:
    print(f"\nload average (1 min) {load_before[0]:.1f} before, {load_after[0]:.1f} after, on {os.cpu_count()} CPUs")
    print(
        f"\n{'lesson':<22} {'plain start':>11} {'plain cells':>11} {'graded':>8} {'cold':>7} "
        f"{'overhead':>9} {'(best)':>7} {'goal':>5} {'cells cpu':>10} {'graded cpu':>11} {'ovh cpu':>8}"
    )
    for n, r in results.items():
        print(
            f"{n:<22} {r['plain kernel start']:>10.2f}s {r['plain cells']:>10.2f}s {r['graded']:>7.2f}s "
            f"{r['graded cold']:>6.2f}s {r['overhead']:>8.2f}s {r['overhead best']:>6.2f}s "
            f"{'≤' + format(GOAL_OVERHEAD_S, 'g'):>4}s {r['plain cells cpu']:>9.2f}s {r['graded cpu']:>10.2f}s "
            f"{r['overhead cpu']:>7.2f}s"
        )
    print(
        f"\nwhere one graded submission's wall time goes (the median run, s)\n{'phase':<14}"
        + "".join(f"{n[:12]:>14}" for n in results)
    )
    for ph in PHASES + ["other"]:
        print(f"{ph:<14}" + "".join(f"{r['phases'][ph]:>14.2f}" for r in results.values()))
    print(f"{'total':<14}" + "".join(f"{r['graded']:>14.2f}" for r in results.values()))
    print(f"{'(plain cells)':<14}" + "".join(f"{r['plain cells']:>14.2f}" for r in results.values()))
    rows = [(n, r["throughput"]) for n, r in results.items() if "throughput" in r]
    if rows:
        print(
            f"\n{'throughput -j 2':<22} {'copies':>6} {'full':>5} {'wall':>8} {'per nb':>8} {'nb/min':>7} "
            f"{'cpu':>8} {'compute-bound':>14}"
        )
        for n, t in rows:
            bound = 60 * 2 / max(results[n]["plain cells"], 1e-9)  # 2 kernels busy with cells only
            print(
                f"{n:<22} {t['copies']:>6} {t['full marks']:>5} {t['wall']:>7.1f}s {t['per submission']:>7.2f}s "
                f"{t['per minute']:>7.1f} {t['cpu']:>7.1f}s {bound:>9.1f} /min"
            )


if __name__ == "__main__":
    raise SystemExit(main())
