"""``labkit release``: solutions/ → lessons/ (student versions), drift check, student bundle."""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

from labkit import contract

BUNDLE_FILES = ("README.md", "environment.txt", "pyproject.toml")


def generate(root: Path) -> dict[Path, str]:
    """Every lesson file's expected text, from its solution. Raises ValueError on contract problems."""
    out, problems = {}, []
    for sol in sorted((root / "solutions").glob("*.ipynb")):
        nb = contract.read(sol)
        problems += [f"{sol.name}: {p}" for p in contract.lint(nb)]
        out[root / "lessons" / sol.name] = contract.dumps(contract.to_student(nb))
    if problems:
        raise ValueError("solutions break the notebook contract:\n  " + "\n  ".join(problems))
    return out


def drift(root: Path) -> list[str]:
    expected = generate(root)
    problems = [f"{p.relative_to(root)} differs from its solution (run `labkit release`)"
                for p, text in expected.items() if not p.exists() or p.read_text(encoding="utf-8") != text]
    stale = {p for p in (root / "lessons").glob("*.ipynb")} - set(expected)
    problems += [f"{p.relative_to(root)} has no solution notebook" for p in sorted(stale)]
    for p in expected:
        if p.exists() and contract.BEGIN in p.read_text(encoding="utf-8"):
            problems.append(f"{p.relative_to(root)} still holds solution markers")
    return problems


def release(root: Path, check: bool = False, bundle: Path | None = None) -> int:
    try:
        if check:
            problems = drift(root)
            for p in problems:
                print(f"drift: {p}", file=sys.stderr)
            print("lessons/ match solutions/" if not problems else f"{len(problems)} problem(s)")
            return 1 if problems else 0
        expected = generate(root)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 1
    (root / "lessons").mkdir(exist_ok=True)
    for path, text in expected.items():
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
            print(f"wrote {path.relative_to(root)}")
    if bundle is not None:
        write_bundle(root, Path(bundle), expected)
    return 0


def write_bundle(root: Path, dest: Path, lessons: dict) -> None:
    """What students receive: lessons, the labkit package, install files — no solutions, no hidden tests."""
    if dest.exists() and any(dest.iterdir()):
        raise ValueError(f"{dest} exists and is not empty")
    (dest / "lessons").mkdir(parents=True, exist_ok=True)
    for path, text in lessons.items():
        (dest / "lessons" / path.name).write_text(text, encoding="utf-8")
    shutil.copytree(root / "labkit", dest / "labkit", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in BUNDLE_FILES:
        if (root / name).exists():
            shutil.copy(root / name, dest / name)
    leaks = [p for p in dest.rglob("*") if p.is_file() and p.suffix in (".ipynb", ".py")
             and contract.BEGIN in p.read_text(encoding="utf-8", errors="ignore") and p.suffix == ".ipynb"]
    if leaks:
        raise ValueError(f"bundle would leak solutions: {leaks}")
    print(f"bundle written to {dest}")
