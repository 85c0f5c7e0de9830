"""Write every classic-mistake variant (``lessonNN.py``) as ``<folder>/<lesson[:2]>-<name>/<lesson>.ipynb``.

``python tests/mistakes/make.py [FOLDER]`` (default ``out/mistakes``) lets an instructor open them;
the test suite builds them afresh from the current solutions (they are not committed).
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
sys.path[:0] = [str(HERE.parent)]

from labkit import contract
from mistakes.spec import Mistake, apply


def suites() -> dict[str, list[Mistake]]:
    """lesson stem -> its mistakes, for every ``lessonNN.py`` present (``LABKIT_MISTAKES=03,04`` keeps
    only those lessons: for authoring one lesson's suite without grading the others)."""
    import os

    only = [s.strip() for s in os.environ.get("LABKIT_MISTAKES", "").split(",") if s.strip()]
    out = {}
    for path in sorted(HERE.glob("lesson*.py")):
        if only and path.stem[len("lesson") :] not in only:
            continue
        mod = importlib.import_module(f"mistakes.{path.stem}")
        out[mod.LESSON] = list(mod.MISTAKES)
    return out


def student_of(lesson: str, mistake: Mistake) -> str:
    return f"{lesson[:2]}-{mistake.name}"


def build(folder: Path) -> dict[str, tuple[str, Mistake]]:
    """Write all variants; returns student id -> (lesson, mistake)."""
    made = {}
    for lesson, mistakes in suites().items():
        sol = contract.read(REPO / "solutions" / f"{lesson}.ipynb")
        for m in mistakes:
            sid = student_of(lesson, m)
            assert sid not in made, f"duplicate mistake name {sid}"
            path = Path(folder) / sid / f"{lesson}.ipynb"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(contract.dumps(apply(sol, m)), encoding="utf-8")
            made[sid] = (lesson, m)
    return made


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "folder", nargs="?", default=str(REPO / "out" / "mistakes"), help="where to write (default out/mistakes)"
    )
    folder = Path(ap.parse_args().folder)
    print(f"wrote {len(build(folder))} notebooks under {folder}")
