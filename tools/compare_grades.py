"""Prove that a grader change moves no score: grade the same notebooks with two versions of the course
and compare their ``grades.csv`` byte for byte.

    python tools/compare_grades.py BEFORE AFTER [-o DIR] [--seed S] [--lessons 01,03] [-j N] [--reuse-before]

AFTER ``-`` grades BEFORE only (a baseline to compare later runs with ``--reuse-before``).

BEFORE and AFTER are git refs (a commit, a branch) or folders holding a checkout. The notebooks graded
are the BEFORE tree's ``solutions/``, ``lessons/`` and every variant of its ``tests/mistakes/`` (built
from its solutions), so both versions grade exactly the same bytes; each version grades them with its
own grader and hidden checks (``python -m labkit grade`` run inside that tree, one ``-j N`` run each).
Exit 0 when the two CSVs are identical; otherwise the differing rows are printed and the exit is 1.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def checkout(ref: str, where: Path) -> Path:
    """A folder holding the course at ``ref`` (used as it is when ``ref`` is a folder)."""
    if Path(ref).is_dir():
        return Path(ref).resolve()
    if where.exists():
        subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(where)], check=False)
        shutil.rmtree(where, ignore_errors=True)
    subprocess.run(
        ["git", "-C", str(REPO), "worktree", "add", "--detach", "--force", str(where), ref],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return where


def notebooks(tree: Path, into: Path, lessons: list[str]) -> None:
    """Copy the tree's solutions and lessons and write its mistake variants under ``into``."""

    def keep(stem):
        return not lessons or stem[:2] in lessons

    for folder in ("solutions", "lessons"):
        for nb in sorted((tree / folder).glob("*.ipynb")):
            if keep(nb.stem):
                (into / folder).mkdir(parents=True, exist_ok=True)
                shutil.copy(nb, into / folder / nb.name)
    env = {**os.environ, "PYTHONPATH": str(tree), "LABKIT_MISTAKES": ",".join(lessons)}
    subprocess.run(
        [sys.executable, str(tree / "tests" / "mistakes" / "make.py"), str(into / "mistakes")],
        check=True,
        cwd=tree,
        env=env,
    )


def python_for(tree: Path, work: Path) -> str:
    """An interpreter whose ``import labkit`` is ``tree``'s — in the grader AND in its sandboxed kernels.

    The kernels do not see PYTHONPATH (their environment is scrubbed) and would import the installed
    (editable) labkit, i.e. whatever the working tree holds at that moment; a venv over the system
    site-packages with a ``.pth`` naming ``tree`` puts the tree first on every process's path."""
    venv = work / f"venv-{tree.name}"
    if not (venv / "bin" / "python").exists():
        subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    site = next((venv / "lib").glob("python3*/site-packages"))
    (site / "zz-labkit-tree.pth").write_text(str(tree) + "\n")
    return str(venv / "bin" / "python")


def grade(tree: Path, subs: Path, out: Path, seed: int, jobs: int, lessons=()) -> bytes:
    shutil.rmtree(out, ignore_errors=True)
    # the venv has no share/jupyter of its own: nbconvert's templates are under the base prefix
    env = {
        **os.environ,
        "PYTHONPATH": str(tree),
        "JUPYTER_PATH": os.pathsep.join(
            filter(None, [str(Path(sys.base_prefix) / "share" / "jupyter"), os.environ.get("JUPYTER_PATH", "")])
        ),
    }
    paths = [subs / "solutions", subs / "lessons", subs / "mistakes"]
    if lessons:  # only these lessons' notebooks (of a baseline graded whole)
        paths = [p for p in sorted(subs.glob("*/*/*.ipynb")) + sorted(subs.glob("*/*.ipynb")) if p.stem[:2] in lessons]
    cmd = [
        python_for(tree, out.parent),
        "-m",
        "labkit",
        "grade",
        *map(str, paths),
        "-o",
        str(out),
        "-j",
        str(jobs),
        "--seed",
        str(seed),
        "--root",
        str(tree),
    ]
    print("+", " ".join(cmd), f"(in {tree})", flush=True)
    subprocess.run(cmd, check=True, cwd=tree, env=env)
    return (out / "grades.csv").read_bytes()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("-o", "--output", default="/tmp/compare-grades")
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--lessons", default="", help="comma-separated lesson numbers (default: all)")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument(
        "--reuse-before",
        action="store_true",
        help="keep DIR's notebooks and BEFORE grades from an earlier run (grade only AFTER)",
    )
    args = ap.parse_args(argv)
    work = Path(args.output)
    work.mkdir(parents=True, exist_ok=True)
    lessons = [s.strip() for s in args.lessons.split(",") if s.strip()]
    reuse = args.reuse_before and (work / "out-before" / "grades.csv").exists()
    before = None if reuse else checkout(args.before, work / "tree-before")
    after = checkout(args.after, work / "tree-after") if args.after != "-" else None
    subs = work / "notebooks"
    if reuse:
        a = (work / "out-before" / "grades.csv").read_bytes()
    else:
        shutil.rmtree(subs, ignore_errors=True)
        notebooks(before, subs, lessons)
        a = grade(before, subs, work / "out-before", args.seed, args.jobs)
    if args.after == "-":
        return 0
    subset = lessons if args.reuse_before else []
    b = grade(
        after, subs, work / ("out-after" + ("-" + "-".join(subset) if subset else "")), args.seed, args.jobs, subset
    )
    if subset:  # a lesson's rows of a whole baseline: compare its fields, not the whole file's bytes
        return _compare_rows(a, b, subset)
    if a == b:
        print(f"identical: {len(a.splitlines()) - 1} grades.csv rows, {len(a)} bytes (seed {args.seed})")
        return 0
    ra, rb = a.decode().splitlines(), b.decode().splitlines()
    print(f"DIFFERENT: {len(ra) - 1} rows before, {len(rb) - 1} after")
    for line in sorted(set(ra) ^ set(rb)):
        print(("- " if line in ra else "+ ") + line)
    return 1


def _compare_rows(a: bytes, b: bytes, lessons) -> int:
    import csv
    import io

    def rows(data):
        out = {}
        for r in csv.DictReader(io.StringIO(data.decode())):
            if (r.get("lesson") or "")[:2] in lessons or not r.get("lesson"):
                out[(r["student"], r["lesson"])] = {k: v for k, v in r.items() if v != ""}
        return out

    ra, rb = rows(a), rows(b)
    ra = {k: v for k, v in ra.items() if k in rb or (k[1] or "")[:2] in lessons}
    bad = sorted(k for k in set(ra) | set(rb) if ra.get(k) != rb.get(k))
    for k in bad:
        print(f"- {k}: {ra.get(k)}\n+ {k}: {rb.get(k)}")
    print(
        ("identical" if not bad else f"DIFFERENT ({len(bad)} rows)")
        + f": {len(rb)} rows of lesson(s) {','.join(lessons)} compared field by field with the baseline"
    )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
