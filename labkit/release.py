"""``labkit release``: solutions/ → lessons/ (student versions), drift check, student bundle."""

from __future__ import annotations

import re
import shutil
import string
import sys
from pathlib import Path

from labkit import contract

# Packages of environment.txt a student never needs (besides pytest and its plugins): the grading cluster, the linter,
# the browser tests' driver.
INSTRUCTOR_ONLY = frozenset({"dask", "distributed", "ruff", "playwright"})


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
    problems = [
        f"{p.relative_to(root)} differs from its solution (run `labkit release`)"
        for p, text in expected.items()
        if not p.exists() or p.read_text(encoding="utf-8") != text
    ]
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
    for warning in ungraded_lessons(root, expected):
        print(f"warning: {warning}", file=sys.stderr)
    if bundle is not None:
        write_bundle(root, Path(bundle), expected)
    return 0


def ungraded_lessons(root: Path, expected: dict) -> list[str]:
    """A lesson released without hidden checks grades every submission as ungradable: say so at release."""
    out = []
    for path in expected:
        hidden = root / "tests" / "autograder" / f"{path.stem}.py"
        if not hidden.exists():
            out.append(f"{path.stem} has no hidden checks ({hidden.relative_to(root)}): `labkit grade` cannot grade it")
        elif not re.search(r"^@probe\(", hidden.read_text(encoding="utf-8"), re.M):
            out.append(f"{path.stem}: {hidden.relative_to(root)} declares no @probe: no exercise of it earns points")
    return out


def student_requirements(root: Path) -> str:
    """The bundle's ``requirements.txt``: environment.txt's pins minus test tooling (pytest and its
    plugins) and instructor-only packages, with ``-e .`` (the course's editable labkit) replaced by
    ``.``, a plain install of the bundle's own labkit. The other pins stay, grader dependencies such
    as nbclient included: the report exporter needs them, and pinned they install the tested set."""
    kept = [
        "# What the lessons need, pinned as tested: `pip install -r requirements.txt` from this folder",
        "# (the course's tested pins, without its test tooling; the last line is this folder's labkit).",
    ]
    for line in (root / "environment.txt").read_text(encoding="utf-8").splitlines():
        spec = line.split("#", 1)[0].strip()
        if not spec:
            continue
        if spec in ("-e .", "-e ./", "."):
            spec = "."
        elif _instructor_only(re.split(r"[\s<>=!~;\[]", spec, maxsplit=1)[0]):
            continue
        kept.append(spec if "#" not in line else f"{spec:<22}# {line.split('#', 1)[1].strip()}")
    return "\n".join(kept) + "\n"


def _instructor_only(name: str) -> bool:
    name = name.lower().replace("_", "-")
    return name == "pytest" or name.startswith("pytest-") or name in INSTRUCTOR_ONLY


def student_readme(root: Path, lessons: dict, requirements: str) -> str:
    """The bundle's README, from the template ``labkit/bundle_readme.md``: install in a venv, open a
    lesson, check(), report, what to hand in. It names no instructor command."""
    rows, stems = [], sorted(p.stem for p in lessons)
    for path in sorted(lessons, key=lambda p: p.name):
        nb = contract.read(root / "solutions" / path.name)
        title = nb.metadata.get("labkit", {}).get("title") or path.stem
        rows.append(f"| {title} | `lessons/{path.name}` |")
    torch_pin = next(
        (ln.split("==", 1)[1].split()[0] for ln in requirements.splitlines() if ln.startswith("torch==")), ""
    )
    template = string.Template((Path(__file__).with_name("bundle_readme.md")).read_text(encoding="utf-8"))
    return template.substitute(
        course="labkit",
        lesson_rows="\n".join(rows),
        python="3.11",
        torch=torch_pin,
        first=stems[0] if stems else "01_l2_regularization",
    )


# The packages lessons import: lesson code. It must never import the grader (labkit.grader, the instructor's tools,
# ships with labkit as a tool, as does its authoring kit, but nothing a lesson runs may depend on it).
LESSON_CODE = ("l2reg", "humanoid", "maze", "mbrl", "gan", "w2v", "selfcheck", "session.py", "render_backend.py")


def _imports(text: str) -> set[str]:
    import ast

    try:
        tree = ast.parse(text)
    except SyntaxError:
        return set()
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    return out


def grader_only_code(root: Path, package: Path, notebooks: list) -> list[str]:
    """What a student bundle must not hold (``package``: its labkit folder): a module outside ``labkit.grader``
    that the hidden checks (``root/tests/autograder``) import and no shipped code does (no other labkit module,
    no lesson notebook), and lesson code that imports the grader. Returns one line per problem."""

    def dotted(p: Path) -> str:
        parts = p.relative_to(package.parent).with_suffix("").parts
        return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)

    modules = {dotted(p): p for p in package.rglob("*.py")}
    shipped = {name: _imports(p.read_text(encoding="utf-8")) for name, p in modules.items()}
    for nb in notebooks:
        shipped[str(nb)] = _imports(
            "\n".join(
                c.source
                for c in contract.read(nb).cells
                if c.cell_type == "code" and not c.source.lstrip().startswith(("%", "!"))
            )
        )
    hidden = set().union(
        *(_imports(p.read_text(encoding="utf-8")) for p in (root / "tests" / "autograder").rglob("*.py"))
    )
    only: set = set()  # hidden-only modules, to a fixed point: what only they import is hidden-only too
    while True:
        wanted = hidden.union(*(shipped[m] for m in only))
        more = {
            name
            for name in modules
            if name in wanted
            and not name.startswith("labkit.grader")
            and not any(name in used for who, used in shipped.items() if who != name and who not in only)
        }
        if more <= only:
            break
        only |= more
    problems = [f"{name} is imported only by hidden checks" for name in sorted(only)]
    for name, p in sorted(modules.items()):
        rel = p.relative_to(package).parts
        if rel[0] in LESSON_CODE and any(m == "labkit.grader" or m.startswith("labkit.grader.") for m in shipped[name]):
            problems.append(f"{name} (lesson code) imports the grader")
    return problems


def write_bundle(root: Path, dest: Path, lessons: dict) -> None:
    """What students receive: lessons/, the labkit package, requirements.txt, pyproject.toml (to install
    labkit) and a README written for students — no solutions, no hidden tests, no test tooling."""
    if dest.exists() and any(dest.iterdir()):
        raise ValueError(f"{dest} exists and is not empty")
    (dest / "lessons").mkdir(parents=True, exist_ok=True)
    for path, text in lessons.items():
        (dest / "lessons" / path.name).write_text(text, encoding="utf-8")
    shutil.copytree(root / "labkit", dest / "labkit", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    shutil.copy(root / "pyproject.toml", dest / "pyproject.toml")
    requirements = student_requirements(root)
    (dest / "requirements.txt").write_text(requirements, encoding="utf-8")
    (dest / "README.md").write_text(student_readme(root, lessons, requirements), encoding="utf-8")
    leaks = [p for p in dest.rglob("*.ipynb") if contract.BEGIN in p.read_text(encoding="utf-8", errors="ignore")]
    leaks += [dest / d for d in ("solutions", "tests") if (dest / d).exists()]
    if leaks:
        raise ValueError(f"bundle would leak solutions or hidden tests: {leaks}")
    problems = grader_only_code(root, dest / "labkit", list((dest / "lessons").glob("*.ipynb")))
    if problems:
        shutil.rmtree(dest)
        raise ValueError(
            "bundle would ship grader-only code: " + "; ".join(problems) + " (move it to "
            "tests/autograder/labkit_hidden, docs/authoring.md)"
        )
    print(f"bundle written to {dest}")
