"""Classic student mistakes (tests/mistakes/lessonNN.py), every lesson's variants graded in ONE run
(-j 2): a broken exercise keeps at most half its points and its message names the case; every other
exercise keeps full marks; the public check flags the mistake where the suite says it should.
Prints the share of each lesson's suite that its public checks catch.

Graded under three run seeds (``LABKIT_MISTAKE_SEEDS``, default 2024,7,99): each notebook runs once and
its probes are redrawn under every further seed (``labkit grade --also-seeds``); every variant is held
to the same rules under each seed — a verdict must not depend on the grader's draws."""
from __future__ import annotations

import os
import re

import nbformat
import pytest
from mistakes.make import build, suites

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("mistakes")]
ALL = [(lesson, m) for lesson, ms in suites().items() for m in ms]
SEEDS = [int(s) for s in os.environ.get("LABKIT_MISTAKE_SEEDS", "2024,7,99").split(",") if s.strip()]


def _id(item):
    lesson, m = item
    return f"{lesson[:2]}-{m.name}"


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    from conftest import REPO, read_grades

    from labkit.grader.pipeline import grade

    tmp = tmp_path_factory.mktemp("mistakes")
    made = build(tmp / "subs")
    results = grade([str(tmp / "subs")], tmp / "out", jobs_n=2, seed=SEEDS[0], root=REPO, progress=False,
                    keep=True, also_seeds=SEEDS[1:])
    by = {r["student"]: r for r in results}
    caught = {sid: _public_catches(tmp / "out" / "executed" / sid / f"{lesson}.ipynb", m.broken)
              for sid, (lesson, m) in made.items()}
    lines = ["public checks catch (share of each lesson's mistakes):"]
    for lesson in sorted({lesson for lesson, _ in made.values()}):
        ids = [sid for sid, (les, _) in made.items() if les == lesson]
        lines.append(f"  {lesson}: {sum(caught[s] for s in ids)}/{len(ids)}")
    print("\n".join(lines))
    (tmp / "out" / "public_catch.txt").write_text("\n".join(lines) + "\n")
    return read_grades(tmp / "out"), by, caught


def _public_catches(executed, broken) -> bool:
    """True when the check("…") cell of every broken exercise shows a failed (✗) public check."""
    try:
        nb = nbformat.read(executed, as_version=4)
    except OSError:
        return False
    for ex in broken:
        cells = [c for c in nb.cells if c.cell_type == "code" and re.search(rf"check\(\s*['\"]{ex}['\"]", c.source)]
        text = "".join(o.get("text", "") for c in cells for o in c.get("outputs", []))
        if "✗" not in text:
            return False
    return True


@pytest.mark.parametrize("item", ALL, ids=_id)
def test_mistake_costs_only_its_exercise(item, graded):
    rows, by, caught = graded
    lesson, m = item
    sid = _id(item)
    row, result = rows[sid], by[sid]
    assert row["status"] == "graded", result.get("message")
    runs = {SEEDS[0]: result["outcomes"], **{int(k): v for k, v in (result.get("also") or {}).items()}}
    assert sorted(runs) == sorted(SEEDS), f"graded under seeds {sorted(runs)}, not {SEEDS}"
    for seed, outs in runs.items():
        for o in outs:
            ex, at = o["exercise"], f"seed {seed}: {o['exercise']}"
            if ex in m.expect:
                assert o["points"] == m.expect[ex], (at, o)
            elif ex in m.broken:
                assert o["points"] <= o["max_points"] / 2, f"{at} kept {o['points']}/{o['max_points']}: {o['message']}"
                for word in m.case:
                    assert word.lower() in o["message"].lower(), f"{at}: the message does not name {word!r}: {o['message']}"
            else:
                assert o["points"] == o["max_points"], f"cascade ({at}): correct {ex} lost points: {o['message']}"
    if m.public:
        assert caught[sid], f"the public check of {m.broken} does not flag this mistake"
