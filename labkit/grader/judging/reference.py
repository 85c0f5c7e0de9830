"""The reference evidence: the solution notebook's own probes for one lesson and seed.

Judges compare a student's evidence with it (step 5). It is computed once and cached in ``OUT/.cache``
and in the user's cache folder (:func:`shared_path`: ``$LABKIT_CACHE``, else ``$XDG_CACHE_HOME/labkit`` or
``~/.cache/labkit``; ``LABKIT_CACHE=off`` turns it off), so a second grading run into another OUT reuses it;
or it is read from a file that ships without the solution notebook, e.g. in a Gradescope zip
(:func:`write` / :func:`read`). Every cached file is keyed on what the evidence depends on (:func:`key`).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict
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
    by_seed = timed(checked(lesson, seed, ev), ev)
    return by_seed if also else by_seed[seed]


TIMES = "__cell_seconds__"  # the evidence's entry (no exercise's name) holding the reference's cell times


def timed(by_seed: dict, ev) -> dict:
    """seed -> evidence with the run's cell times (cell id -> seconds) under :data:`TIMES`, from which every
    submission's cell limits are measured (:func:`labkit.grader.sandboxed.limits.measured_from`)."""
    return {s: {**messages, TIMES: {"cells": dict(ev.cell_seconds)}} for s, messages in by_seed.items()}


def cell_seconds(evidence: dict | None) -> dict:
    """cell id -> the reference's seconds for it, from its evidence (empty for evidence without them)."""
    entry = (evidence or {}).get(TIMES)
    cells = entry.get("cells") if isinstance(entry, dict) else None
    if not isinstance(cells, dict):
        return {}
    return {str(k): float(v) for k, v in cells.items() if isinstance(v, (int, float))}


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
    items = (evidence or {}).items()
    return {ex: int(m["draw"]) for ex, m in items if ex != TIMES and isinstance(m, dict) and m.get("draw")}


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


def key(lesson, seed: int, limits: Limits | None = None) -> str:
    """What the evidence depends on: the lesson's digest (its solution, its hidden side and every labkit
    source file, :func:`labkit.grader.records.lessons.from_course`), the seed, and, for a cache, the limits
    of the run that computed it (``--run-experiments`` runs cells a default run leaves out)."""
    return sha(lesson.digest, seed, labkit.__version__, *([_limits_key(limits)] if limits is not None else []))


def _limits_key(limits: Limits) -> str:
    fields = {k: v for k, v in asdict(limits).items() if k != "base_uid"}  # which uid ran it changes nothing
    return json.dumps(fields, sort_keys=True)


def cache_path(out: Path, lesson, seed: int, limits: Limits | None = None) -> Path:
    """The evidence's file in a grading run's ``OUT/.cache``."""
    limits = limits or Limits()
    return Path(out) / ".cache" / f"reference-{lesson.stem}-{key(lesson, seed, limits)}.json"


def shared_path(lesson, seed: int, limits: Limits | None = None) -> Path | None:
    """The evidence's file in the user's cache folder (shared by every OUT); None when that cache is off."""
    where = os.environ.get("LABKIT_CACHE")
    if where is not None and where.strip().lower() in ("", "0", "off", "no", "false"):
        return None
    root = Path(where) if where else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "labkit"
    limits = limits or Limits()
    return root / "references" / f"reference-{lesson.stem}-{key(lesson, seed, limits)}.json"


def cached(out: Path, lesson, seed: int, limits: Limits | None = None) -> dict | None:
    """The evidence from ``OUT/.cache``, else from the shared cache (then copied into ``OUT/.cache``)."""
    limits = limits or Limits()
    evidence = read(cache_path(out, lesson, seed, limits), lesson, seed, limits)
    shared = shared_path(lesson, seed, limits)
    if evidence is None and shared is not None:
        evidence = read(shared, lesson, seed, limits)
        if evidence is not None:
            write(cache_path(out, lesson, seed, limits), lesson, seed, evidence, limits)
    return evidence


def store(out: Path, lesson, seed: int, evidence: dict, limits: Limits | None = None) -> None:
    """The evidence into ``OUT/.cache`` and the shared cache (a shared cache that cannot be written is skipped)."""
    limits = limits or Limits()
    write(cache_path(out, lesson, seed, limits), lesson, seed, evidence, limits)
    shared = shared_path(lesson, seed, limits)
    if shared is not None:
        try:
            shared.parent.mkdir(parents=True, exist_ok=True)
            write(shared, lesson, seed, evidence, limits)
        except OSError:
            pass  # a read-only home: OUT/.cache still has it


def write(path: Path, lesson, seed: int, evidence: dict, limits: Limits | None = None) -> None:
    """The evidence as a file that says what it is evidence of (lesson, digest, seed; ``limits`` for a cache)."""
    from labkit.grader.records.record import atomic_write

    atomic_write(
        Path(path),
        json.dumps({"lesson": lesson.stem, "seed": int(seed), "key": key(lesson, seed, limits), "evidence": evidence}),
    )


def read(path: Path, lesson, seed: int, limits: Limits | None = None) -> dict | None:
    """The evidence in ``path`` when it was computed for this lesson record and seed (and limits), else None."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("key") != key(lesson, seed, limits):
        return None
    return data["evidence"] if isinstance(data.get("evidence"), dict) else None
