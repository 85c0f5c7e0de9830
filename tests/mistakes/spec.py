"""A classic student mistake: one (or two independent) small edits of the solution's exercise cells.

Each lesson's mistakes live in ``tests/mistakes/lessonNN.py`` as ``MISTAKES = [Mistake(...), ...]``;
``tests/test_mistakes.py`` builds every variant from the *current* solution notebook and grades them
all in one run. What a variant must earn follows from its edits:

* every exercise it edits (``broken``) keeps at most half its points, and its message contains each
  of the ``case`` words (the grader-drawn case that failed is named);
* every other exercise keeps full marks (no cascades: trusted dependencies do their job);
* when ``public`` is true, the broken exercise's own ``check("…")`` cell already shows a ✗.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Mistake:
    name: str  # e.g. "td_target_ignores_done" (becomes the student id)
    edits: dict  # exercise -> [(old, new), ...]: text replaced in that exercise's cell
    case: tuple = ()  # words the broken exercise's message must contain (case-insensitive)
    public: bool = True  # the exercise's public check catches it before submission
    why: str = ""  # the mistake in words, for the instructor reading the suite
    expect: dict = field(default_factory=dict)  # exercise -> exact points, where "≤ half" is not enough

    @property
    def broken(self) -> tuple:
        return tuple(self.edits)


def apply(nb, mistake: Mistake):
    """A copy of the solution notebook ``nb`` with the mistake's edits; each ``old`` must occur exactly
    once in its exercise cell (so a solution edit that invalidates a mistake fails loudly)."""
    import copy

    from labkit import contract

    nb = copy.deepcopy(nb)
    cells = {e.name: nb.cells[e.index] for e in contract.exercises(nb)}
    for exercise, pairs in mistake.edits.items():
        if exercise not in cells:
            raise KeyError(f"{mistake.name}: no exercise {exercise} in the solution")
        cell = cells[exercise]
        for old, new in pairs:
            n = cell.source.count(old)
            if n != 1:
                raise ValueError(f"{mistake.name}: {old!r} occurs {n} times in {exercise} (expected once)")
            cell.source = cell.source.replace(old, new)
    return nb
