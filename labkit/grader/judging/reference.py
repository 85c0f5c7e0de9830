"""The reference evidence: the solution notebook's own probes for one lesson and seed.

Judges compare a student's evidence with it (step 5). It is computed once per grading run and
cached in ``OUT/.cache`` (:func:`cached`), or read from a file that ships without the solution
notebook, e.g. in a Gradescope zip (:func:`write` / :func:`read`).
"""

from __future__ import annotations

import json
from pathlib import Path

import labkit
from labkit.grader.sandboxed.limits import Limits
from labkit.registry import sha


def compute(
    lesson,
    seed: int,
    limits: Limits | None = None,
    slot: int = 0,
    mask=(),
    solution: bytes | None = None,
    also: tuple = (),
    redraw: bool = True,
) -> dict:
    """Run the solution notebook of ``lesson`` (``solution``: its bytes, else read from ``lesson.solution``)
    and probe it: exercise -> evidence message. With ``also`` (further run seeds), the probes are redrawn
    under each in the same kernel, as a submission's are, and the answer is seed -> evidence for ``seed``
    and each of ``also``. Raises when the solution fails its own probes (the instructor's problem, never a
    student's zero).

    The reference is judged against itself under every seed: an exercise it would lose points on is
    probed again on its next draw (``redraw``; the message then carries ``"draw"``, which every
    submission of the run is probed and judged with), or, for a seed the user fixed (``redraw=False``),
    :class:`labkit.grader.sandboxed.evidence.ReferenceFails` names the exercise, the check and its message."""
    import nbformat

    from labkit.grader.sandboxed.evidence import collect

    if solution is None:
        if not lesson.solution:
            raise FileNotFoundError(
                f"the record of {lesson.stem} has no solution notebook to compute reference "
                "evidence from; read it from a file instead"
            )
        solution = Path(lesson.solution).read_bytes()
    nb = nbformat.reads(solution.decode("utf-8"), as_version=4)
    ev = collect(
        nb,
        f"{lesson.stem}.ipynb",
        lesson,
        seed,
        limits or Limits(),
        slot,
        mask,
        also=tuple(also),
        settle="redraw" if redraw else "refuse",
    )
    by_seed = checked(lesson, seed, ev)
    return by_seed if also else ev.messages


def checked(lesson, seed: int, ev) -> dict:
    """seed -> evidence of a reference run (:class:`labkit.grader.sandboxed.evidence.Evidence`); raises when the
    solution fails its own probes or a cell of it failed."""
    by_seed = {seed: ev.messages, **ev.also}
    for s, messages in by_seed.items():
        broken = {k: m for k, m in messages.items() if not m.get("ok")}
        if broken or ev.bad_cells:
            raise RuntimeError(
                f"the reference solution of {lesson.stem} does not pass its own probes (seed {s}): "
                f"{json.dumps(broken)[:800]} cells: {ev.bad_cells}"
            )
    return by_seed


def draws_of(evidence: dict) -> dict:
    """{exercise: draw} of a reference's evidence (only the exercises redrawn, :func:`compute`): which draw
    of its inputs every submission of the run is probed and judged with for that exercise."""
    return {ex: int(m["draw"]) for ex, m in (evidence or {}).items() if isinstance(m, dict) and m.get("draw")}


def job(lesson, seed: int, limits: Limits, mask=(), also: tuple = (), redraw: bool = True):
    """The reference job of ``lesson`` (:class:`labkit.grader.records.results.ReferenceJob`), solution bytes inside;
    ``also``: further seeds computed in the same run of the solution (the answer is then seed -> evidence)."""
    from labkit.grader.records.results import ReferenceJob

    if not lesson.solution:
        raise FileNotFoundError(
            f"the record of {lesson.stem} has no solution notebook to compute reference "
            "evidence from; read it from a file instead"
        )
    return ReferenceJob(lesson, seed, limits, tuple(mask), Path(lesson.solution).read_bytes(), tuple(also), redraw)


def key(lesson, seed: int) -> str:
    """What the evidence depends on: the lesson's digest (its solution, its hidden side and every labkit
    source file, :func:`labkit.grader.records.lessons.from_course`), the seed."""
    return sha(lesson.digest, seed, labkit.__version__)


def cache_path(out: Path, lesson, seed: int) -> Path:
    return Path(out) / ".cache" / f"reference-{lesson.stem}-{key(lesson, seed)}.json"


def write(path: Path, lesson, seed: int, evidence: dict) -> None:
    """The evidence as a file that says what it is evidence of (lesson, digest, seed)."""
    from labkit.grader.records.record import atomic_write

    atomic_write(
        Path(path),
        json.dumps({"lesson": lesson.stem, "seed": int(seed), "key": key(lesson, seed), "evidence": evidence}),
    )


def read(path: Path, lesson, seed: int) -> dict | None:
    """The evidence in ``path`` when it was computed for this lesson record and seed, else None."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("key") != key(lesson, seed) or not isinstance(data.get("evidence"), dict):
        return None
    return data["evidence"]
