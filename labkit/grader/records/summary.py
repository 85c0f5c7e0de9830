"""The table printed at the end of ``labkit grade``: counts by status, mean score per exercise."""

from __future__ import annotations

from collections import Counter, defaultdict


def summary(results: list) -> str:
    """``results``: the run's records (:class:`labkit.grader.records.results.Scored`)."""
    lines = [f"graded {len(results)} submission(s)"]
    by_status = Counter(s.result.status.value for s in results)
    lines.append("status: " + ", ".join(f"{s} {n}" for s, n in sorted(by_status.items())))
    per = defaultdict(list)
    outcome_status = Counter()
    for s in results:
        for o in s.result.outcomes:
            per[(s.result.lesson, o.exercise)].append((o.points, o.max_points))
            outcome_status[o.status.value] += 1
    if per:
        w = max(len(e) for _, e in per) + 2
        lines.append(f"{'exercise':<{w}} {'mean':>6} {'max':>5}  n")
        for (_lesson, ex), pts in sorted(per.items(), key=lambda kv: (kv[0][0] or "", kv[0][1])):
            mean = sum(p for p, _ in pts) / len(pts)
            lines.append(f"{ex:<{w}} {mean:>6.2f} {pts[0][1]:>5g}  {len(pts)}")
        lines.append("checks: " + ", ".join(f"{s} {n}" for s, n in sorted(outcome_status.items())))
    return "\n".join(lines)
