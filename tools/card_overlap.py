"""How much of each exercise's solution stands in its card (issue 34): a card states the method, not the code.

    python tools/card_overlap.py [--lessons 05,06] [--max 0.10]

For every exercise of every solution notebook: the solution's code lines (between the solution markers,
comments and blank lines left out) and how many of them stand in the card — the exercise cell outside
its solution blocks and its ``def``/``class`` lines (the docstring; a signature is the interface, not a
recipe) and the markdown cells between the previous exercise and this one. A line "stands" in the card
when, spaces removed, a run of at least ``SHARE`` of its text occurs in the card's text (so ``return f(x)``
stands in a card that says "as f(x)"); lines shorter than ``MIN_CHARS`` (``return x``, ``else:``) are not
counted either way. The hint cell beneath a card is not part of it: recipes belong there, collapsed.

Prints one row per exercise (lesson, exercise, solution lines, lines in the card, share) and exits 1 when
any share is above ``--max``.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

MIN_CHARS = 12  # a solution line shorter than this (spaces removed) is too generic to count
SHARE = 0.8  # a line stands in the card when this much of it occurs there in one piece


def _squash(text: str) -> str:
    return re.sub(r"\s+", "", text)


def solution_lines(source: str) -> list[str]:
    from labkit.contract import BEGIN, END

    lines, inside = [], False
    for line in source.splitlines():
        if BEGIN in line:
            inside = True
        elif END in line:
            inside = False
        elif inside:
            code = line.split("#", 1)[0] if not re.search(r"['\"].*#.*['\"]", line) else line
            if len(_squash(code)) >= MIN_CHARS:
                lines.append(code.strip())
    return lines


def stands(line: str, card: str) -> bool:
    from difflib import SequenceMatcher

    match = SequenceMatcher(None, line, card, autojunk=False).find_longest_match(0, len(line), 0, len(card))
    return match.size >= SHARE * len(line)


def card_text(nb, index: int, previous: int) -> str:
    """The exercise cell without its solution blocks, and the markdown between ``previous`` and it."""
    from labkit import contract

    own = contract.strip_solution(nb.cells[index].source, "x")
    own = "\n".join(line for line in own.splitlines() if not line.lstrip().startswith(("def ", "class ")))
    prose = [
        c.source
        for c in nb.cells[previous + 1 : index]
        if c.cell_type == "markdown" and not contract.meta(c).get("hint")
    ]
    return "\n".join([*prose, own])


def overlap(path: Path) -> list[tuple[str, int, int]]:
    """(exercise, solution lines, lines that stand in its card) for one solution notebook."""
    from labkit import contract

    nb = contract.read(path)
    rows, previous = [], -1
    for ex in contract.exercises(nb):
        card = _squash(card_text(nb, ex.index, previous))
        lines = solution_lines(nb.cells[ex.index].source)
        rows.append((ex.name, len(lines), sum(stands(_squash(line), card) for line in lines)))
        previous = ex.index
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lessons", default="", help="comma-separated lesson numbers (default: all)")
    ap.add_argument("--max", type=float, default=0.10, help="the largest share a card may hold (default 0.10)")
    args = ap.parse_args(argv)
    wanted = {s.strip() for s in args.lessons.split(",") if s.strip()}
    worst = 0.0
    print(f"{'lesson':<22} {'exercise':<26} {'lines':>5} {'in card':>7} {'share':>6}")
    for path in sorted((REPO / "solutions").glob("*.ipynb")):
        if wanted and path.stem[:2] not in wanted:
            continue
        for name, n, hit in overlap(path):
            share = hit / n if n else 0.0
            worst = max(worst, share)
            flag = "  ✗" if share > args.max else ""
            print(f"{path.stem:<22} {name:<26} {n:>5} {hit:>7} {share:>6.0%}{flag}")
    print(f"largest share {worst:.0%} (target ≤ {args.max:.0%})")
    return 1 if worst > args.max else 0


if __name__ == "__main__":
    raise SystemExit(main())
