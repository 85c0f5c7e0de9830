"""The course table: the course's lessons (:data:`COURSE`, :data:`STEMS`) and the names derived from a
lesson's stem. Static and cheap, and imported by the student side (which public-check module
``check(...)`` imports), the notebook contract and the grader alike — so it imports nothing of labkit.

The grader's full record of a lesson (points, hidden tests, the solution's cells) is
:class:`labkit.grader.records.lessons.Lesson`, built from a course folder by
:class:`labkit.grader.records.lessons.Registry`.

Adding a lesson: ``labkit new NN_name`` writes its files; a lesson found in the course folder
(``solutions/NN_name.ipynb`` or ``lessons/NN_name.ipynb``) joins :data:`COURSE` by itself, its grading
kernel's extra variables read from the notebook's ``metadata.labkit.env`` — there is no table to edit.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

# stem -> extra environment of the grading kernel. MuJoCo picks its OpenGL backend at import; the
# sandboxed kernel has no display, so lessons that render with MuJoCo get headless EGL.
_MUJOCO = {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
_BUILT_IN: dict[str, dict] = {
    "01_l2_regularization": {},
    "02_imitation_walking": _MUJOCO,
    "03_maze_dqn": {},
    "04_mbrl_dagger": _MUJOCO,
    "05_gan": {},
    "06_word2vec": {},
}
STEM = re.compile(r"^\d\d_[a-z][a-z0-9_]*$")  # a lesson's stem: two digits, then a snake_case name


def _found(root: Path) -> dict[str, dict]:
    """Lessons of the course folder ``root`` beyond the built-in six: stem -> its kernel's extra variables
    (``metadata.labkit.env`` of its notebook; ``{}`` when absent or unreadable)."""
    import json

    out = {}
    for folder in ("solutions", "lessons"):
        for path in sorted((root / folder).glob("[0-9][0-9]_*.ipynb")):
            if path.stem in _BUILT_IN or path.stem in out or not STEM.match(path.stem):
                continue
            try:
                env = json.loads(path.read_text(encoding="utf-8")).get("metadata", {}).get("labkit", {}).get("env", {})
            except (OSError, ValueError, AttributeError):
                env = {}
            out[path.stem] = {str(k): str(v) for k, v in env.items()} if isinstance(env, dict) else {}
    return out


COURSE: dict[str, dict] = dict(sorted({**_BUILT_IN, **_found(Path(__file__).resolve().parent.parent)}.items()))
STEMS = tuple(COURSE)


def refresh(root: Path | None = None) -> None:
    """Find the course's lessons again (after ``labkit new`` wrote one): :data:`COURSE` in place, :data:`STEMS`."""
    global STEMS
    found = dict(sorted({**_BUILT_IN, **_found(Path(root) if root else course_root())}.items()))
    COURSE.clear()
    COURSE.update(found)
    STEMS = tuple(COURSE)


def short(stem: str) -> str:
    """``"03"`` for ``"03_maze_dqn"``: the prefix of the lesson's CSV columns and public-check module."""
    return stem.split("_", 1)[0]


def public_checks(stem: str) -> str:
    """The module of the lesson's public checks (``check("q…")``, shipped to students)."""
    return f"labkit.selfcheck.lesson{short(stem)}"


def course_root() -> Path:
    """The course folder labkit is installed from (a clone of the course repository)."""
    return Path(__file__).resolve().parent.parent


def tree_digest(folder: Path, suffixes=(".py", ".json", ".xml", ".txt", ".css", ".j2", ".md", ".npz")) -> str:
    """A content hash of every source and data file under ``folder`` (names and bytes; caches skipped)."""
    h = hashlib.sha256()
    for p in sorted(Path(folder).rglob("*")):
        if p.is_file() and p.suffix in suffixes and "__pycache__" not in p.parts:
            h.update(p.relative_to(folder).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:24]


_PACKAGE_DIGEST: list = []


def package_digest() -> str:
    """:func:`tree_digest` of this labkit package (once per process): part of every lesson's digest, so an edit
    of any code a probe, a judge or the reference run reads (spies, envs, the grader) recomputes and regrades."""
    if not _PACKAGE_DIGEST:
        _PACKAGE_DIGEST.append(tree_digest(Path(__file__).resolve().parent))
    return _PACKAGE_DIGEST[0]


def sha(*parts) -> str:
    """A short content hash of ``parts`` (bytes or anything ``str``-able): resume and cache keys."""
    h = hashlib.sha256()
    for p in parts:
        h.update(p if isinstance(p, bytes) else str(p).encode())
        h.update(b"\0")
    return h.hexdigest()[:24]
