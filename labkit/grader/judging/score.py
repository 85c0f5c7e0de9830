"""The scoring rule, in one place.

* An exercise's judge returns a list of weighted checks (weights set by the lesson's author); it
  earns ``points × (weight of the passed checks) / (weight of all checks)``, rounded to 0.01.
* Some checks are *central*: they test the property that defines the exercise (the card's central
  property), or they judge one of the rules the card lists (its ``Rules:`` section; the check names
  the rule). If any such check fails, the exercise keeps **at most half** its points, however
  many minor checks pass: a card's rule is a promise, and breaking it costs at least half.
* An exercise is ``passed`` only when every check that carries weight passes, else ``failed``. A
  failed check of weight 0 is a *note* (e.g. "your notebook's own gait fell; judged on a stand-in"):
  it costs nothing and is shown in the message, after the verdict.
* A probe that raised ``NotImplementedError`` earns 0, status ``not-implemented``; one that raised
  anything else, 0, ``error``; one past its time limit or that killed the kernel, 0, ``timeout`` /
  ``error``. No partial credit from a probe that did not finish.
* Manual (written) questions are not scored here: blank columns in grades.csv, 0 of their points in
  results.json until an instructor grades them. ``max_points`` counts automated points only.
"""

from __future__ import annotations

from labkit.grader.records.results import ExerciseStatus, Outcome  # noqa: F401 — Outcome: the verdict this rule fills in (score.Outcome)

STATUSES = tuple(s.value for s in ExerciseStatus)


RULE = (
    "Each exercise's hidden checks carry weights; it earns its points times the weight of the passed "
    "checks over the weight of all its checks. If a check of the exercise's central property, or of a "
    "rule its card lists, fails, it keeps at most half its points. A probe that did not finish (error, "
    "timeout, not implemented) earns 0."
)


def _caps(c) -> bool:
    return (bool(c.central) or bool(getattr(c, "rule", ""))) and float(c.weight) > 0


def points_of(max_points: float, checks: list) -> float:
    """The scoring rule (see the module docstring and :data:`RULE`)."""
    total = sum(max(0.0, float(c.weight)) for c in checks)
    if total <= 0:
        return 0.0
    earned = max_points * sum(max(0.0, float(c.weight)) for c in checks if c.passed) / total
    if any(_caps(c) and not c.passed for c in checks):
        earned = min(earned, max_points / 2)
    return round(earned, 2)


def from_checks(exercise: str, max_points: float, checks: list) -> Outcome:
    if not checks:
        return Outcome(
            exercise, max_points, ExerciseStatus.ERROR, "the grader had nothing to check (instructor: empty judge)"
        )
    scored = [c for c in checks if c.weight > 0]
    notes = [c for c in checks if c.weight <= 0 and not c.passed]
    passed = sum(bool(c.passed) for c in scored)
    failed = sorted((c for c in scored if not c.passed), key=lambda c: (not _caps(c), -c.weight))
    status = ExerciseStatus.PASSED if not failed else ExerciseStatus.FAILED
    message = (
        f"all {len(scored)} hidden checks passed"
        if not failed
        else f"{passed}/{len(scored)} hidden checks passed. " + " ".join(f"✗ {c.what}: {c.message}" for c in failed[:4])
    )
    message += "".join(f" Note — {c.what}: {c.message}" for c in notes[:2])
    return Outcome(
        exercise, max_points, status, message, points_of(max_points, checks), tuple(c.to_dict() for c in checks)
    )


def zero(exercise: str, max_points: float, status: ExerciseStatus | str, message: str) -> Outcome:
    """0 points with ``status`` (an :class:`ExerciseStatus` or its value; anything else raises ValueError)."""
    return Outcome(exercise, max_points, ExerciseStatus(status), message, 0.0, ())


def total(outcomes: list[Outcome]) -> tuple[float, float]:
    return round(sum(o.points for o in outcomes), 2), round(sum(o.max_points for o in outcomes), 2)
