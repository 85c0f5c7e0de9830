"""The scoring rule, in one place.

* An exercise's judge returns a list of checks; it earns ``points × passed / total``, rounded to
  0.01, and is ``passed`` only when every check passes, else ``failed``.
* A probe that raised ``NotImplementedError`` earns 0, status ``not-implemented``; one that raised
  anything else, 0, ``error``; one past its time limit or that killed the kernel, 0, ``timeout`` /
  ``error``. No partial credit from a probe that did not finish.
* Manual (written) questions are not scored here: blank columns in grades.csv, 0 of their points in
  results.json until an instructor grades them. ``max_points`` counts automated points only.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

STATUSES = ("passed", "failed", "error", "timeout", "not-implemented")


@dataclass
class Outcome:
    exercise: str
    max_points: float
    status: str
    message: str = ""
    points: float = 0.0
    checks: list = field(default_factory=list)   # [{"what", "passed", "message"}]

    def to_dict(self) -> dict:
        return asdict(self)


def from_checks(exercise: str, max_points: float, checks: list) -> Outcome:
    if not checks:
        return Outcome(exercise, max_points, "error", "the grader had nothing to check (instructor: empty judge)")
    passed = sum(bool(c.passed) for c in checks)
    points = round(max_points * passed / len(checks), 2)
    failed = [c for c in checks if not c.passed]
    status = "passed" if not failed else "failed"
    message = (f"all {len(checks)} hidden checks passed" if not failed else
               f"{passed}/{len(checks)} hidden checks passed. " +
               " ".join(f"✗ {c.what}: {c.message}" for c in failed[:4]))
    return Outcome(exercise, max_points, status, message, points,
                   [{"what": c.what, "passed": bool(c.passed), "message": c.message} for c in checks])


def zero(exercise: str, max_points: float, status: str, message: str) -> Outcome:
    assert status in STATUSES
    return Outcome(exercise, max_points, status, message, 0.0, [])


def total(outcomes: list[Outcome]) -> tuple[float, float]:
    return round(sum(o.points for o in outcomes), 2), round(sum(o.max_points for o in outcomes), 2)
