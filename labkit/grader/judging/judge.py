"""Step 5, judge: in the grader's own process, evidence vs the reference → an :class:`Outcome`.

A judge that raises is the instructor's bug: the exercise gets an error the student can act on, and the
traceback goes into the *submission's own* log (the ``log`` list its caller passes), never into state
shared with other submissions — a Dask worker grades several submissions at once in threads."""

from __future__ import annotations

import logging
import traceback

from labkit.grader.judging import score
from labkit.grader.judging.checks import Check, Context, Unusable
from labkit.grader.records.results import ExerciseStatus as S
from labkit.grader.sandboxed.probe import decode

log = logging.getLogger("labkit.grader")


def judge(exercise: str, max_points: float, fn, got: dict, ref: dict, ctx: Context, facts: list) -> score.Outcome:
    """``got``/``ref``: channel messages (``{"ok": ..., ...}``) or a probe failure ``{"ok": False, "kind": ...}``.
    ``facts``: the submission's log, where a failing judge's traceback goes."""
    if not got.get("ok"):
        kind = got.get("kind")
        msg = str(got.get("message", ""))[:400]
        if kind == "not-implemented":
            return score.zero(
                exercise,
                max_points,
                S.NOT_IMPLEMENTED,
                f"not implemented yet ({msg})" if msg else "not implemented yet",
            )
        if kind == "missing":
            return score.zero(
                exercise,
                max_points,
                S.ERROR,
                f"name {msg} was not found or your code raised "
                "KeyError for it: keep the exercise's function name and run its cell",
            )
        if kind == "timeout":
            return score.zero(
                exercise,
                max_points,
                S.TIMEOUT,
                f"calling your code {msg}: look for an endless loop or a budget that ignores the parameters cell",
            )
        if kind == "dead":
            return score.zero(exercise, max_points, S.ERROR, f"calling your code stopped the kernel ({msg})")
        if kind == "no-evidence":
            return score.zero(
                exercise,
                max_points,
                S.ERROR,
                "no result came back from your code (did a cell "
                "replace Python builtins, open() or json, or print a huge result?)",
            )
        if kind == "too-large":
            return score.zero(exercise, max_points, S.ERROR, f"your result is too large to send back ({msg})")
        line = f" at line {got.get('line')}" if got.get("line") else ""
        return score.zero(exercise, max_points, S.ERROR, f"your code raised {got.get('type', 'an error')}{line}: {msg}")
    try:
        checks = fn(decode(got["value"]), decode(ref["value"]), ctx)
        if isinstance(checks, Check):
            checks = [checks]
        checks = list(checks)
        assert all(isinstance(c, Check) for c in checks), "judge must return Check objects"
    except Unusable as exc:
        return score.from_checks(exercise, max_points, [Check(False, "your result", str(exc))])
    except Exception:
        log.error("judge of %s failed:\n%s", exercise, traceback.format_exc())
        facts.append(f"judge of {exercise} failed:\n{traceback.format_exc(limit=-3)}")
        return score.zero(
            exercise,
            max_points,
            S.ERROR,
            "the grader could not use your result (unexpected type or "
            "shape); check the exercise card for what to return",
        )
    return score.from_checks(exercise, max_points, checks)
