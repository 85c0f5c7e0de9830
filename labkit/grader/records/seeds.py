"""OUT/seeds.csv, written when a run is graded under further seeds (``labkit grade --also-seeds 7,99``).

Each notebook is executed once; its probes are then redrawn under every further run seed in the same
kernel and judged against the solution's evidence for that seed. A row per graded exercise gives its
points under each seed and whether they agree: an exercise whose points move with the draw has a check
that depends on it (an edge case only some draws reach), which a regrade with another seed would expose.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from labkit.grader.records.record import atomic_write


def rows(scored: list, seed: int, also: tuple) -> list[list]:
    """The table: header, then one row per exercise of every submission graded under the extra seeds."""
    out = [["student", "lesson", "exercise", "max_points", *[f"seed_{s}" for s in (seed, *also)], "same"]]
    for sc in scored:
        r = sc.result
        if not r.also:
            continue
        by_seed = [{o.exercise: o.points for o in r.outcomes}]
        by_seed += [{o.exercise: o.points for o in r.also.get(s, ())} for s in also]
        for o in r.outcomes:
            pts = [b.get(o.exercise) for b in by_seed]
            known = {v for v in pts if v is not None}  # an exercise the run did not redraw (also_only) is blank
            same = "not redrawn" if pts[1:] and all(v is None for v in pts[1:]) else "yes" if len(known) == 1 else "no"
            out.append(
                [
                    r.student,
                    r.lesson,
                    o.exercise,
                    f"{o.max_points:g}",
                    *["" if v is None else f"{v:g}" for v in pts],
                    same,
                ]
            )
    return out


def write(out: Path, scored: list, seed: int, also: tuple) -> Path:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows(scored, seed, also))
    path = Path(out) / "seeds.csv"
    atomic_write(path, buf.getvalue())
    return path
