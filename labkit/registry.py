"""The course table: the course's lessons (:data:`COURSE`, :data:`STEMS`) and the names derived from a
lesson's stem. Static and cheap, and imported by the student side (which public-check module
``check(...)`` imports), the notebook contract and the grader alike — so it imports nothing of labkit.

The grader's full record of a lesson (points, hidden tests, the solution's cells) is
:class:`labkit.grader.records.lessons.Lesson`, built from a course folder by
:class:`labkit.grader.records.lessons.Registry`.

Adding a lesson: add its stem to :data:`COURSE` (with the kernel variables it needs), then write the
files listed in ``docs/authoring.md``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

# stem -> extra environment of the grading kernel. MuJoCo picks its OpenGL backend at import; the
# sandboxed kernel has no display, so lessons that render with MuJoCo get headless EGL.
_MUJOCO = {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
COURSE: dict[str, dict] = {
    "01_l2_regularization": {},
    "02_imitation_walking": _MUJOCO,
    "03_maze_dqn": {},
    "04_mbrl_dagger": _MUJOCO,
    "05_gan": {},
    "06_word2vec": {},
}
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


def tree_digest(folder: Path, suffixes=(".py", ".json", ".xml", ".txt", ".css", ".j2", ".md")) -> str:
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
