"""``OUT/summary.html``: the instructor's page of a grading run — how the class did, per lesson.

For each lesson: a histogram of the totals and one per exercise of its points, each exercise's
outcomes, the checks failed most often (share of the submissions judged on them, one example message,
who), the submissions that were not graded (timeout, error, …) and the students who did not submit the
lesson at all, with names, and the grading time of each submission. One self-contained file: the plots
are matplotlib PNGs inlined as ``data:`` URIs, the style is inline, there is no script and a
Content-Security-Policy lets it load nothing, so it opens offline and can be mailed.

:func:`write` takes the run's results as :func:`labkit.grader.pipeline.grade` has them (state dicts, or
the typed records of :mod:`labkit.grader.records.results`); :func:`_view` is the one place their fields are read.
"""

from __future__ import annotations

import base64
import datetime as dt
import html
import io
import logging
from collections import Counter, defaultdict
from pathlib import Path

FILE_NAME = "summary.html"
TOP_CHECKS = 12  # failed checks listed per lesson
NAMES_SHOWN = 8  # students named per row before "and N more"
_NOT_SUBMITTED = "not submitted"


def _view(r) -> dict:
    """One submission's fields as plain data, whatever record type the pipeline hands over (a rename of a
    field is a one-line change here)."""
    if hasattr(r, "to_state"):
        r = r.to_state()
    elif not isinstance(r, dict):
        r = {
            k: getattr(r, k)
            for k in (
                "student",
                "lesson",
                "status",
                "message",
                "points",
                "max_points",
                "outcomes",
                "seconds",
                "exercises",
            )
            if hasattr(r, k)
        }
    outcomes = []
    for o in r.get("outcomes") or ():
        o = o.to_dict() if hasattr(o, "to_dict") else dict(o)
        outcomes.append(
            {
                "exercise": str(o.get("exercise")),
                "status": str(o.get("status", "")),
                "points": float(o.get("points") or 0),
                "max_points": float(o.get("max_points") or 0),
                "message": str(o.get("message") or ""),
                "checks": [dict(c) for c in o.get("checks") or ()],
            }
        )
    status = r.get("status")
    return {
        "student": str(r.get("student", "")),
        "lesson": r.get("lesson") or None,
        "status": str(getattr(status, "value", status) or ""),
        "message": str(r.get("message") or ""),
        "points": float(r.get("points") or 0),
        "max_points": float(r.get("max_points") or 0),
        "outcomes": outcomes,
        "exercises": dict(r.get("exercises") or {}),
        "seconds": {k: float(v) for k, v in dict(r.get("seconds") or {}).items() if isinstance(v, (int, float))},
    }


# ---------------------------------------------------------------- the figures


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _figure(width: float, height: float):
    from matplotlib.figure import Figure  # no pyplot: no global backend state in the grader

    return Figure(figsize=(width, height))


def _hist(ax, values: list[float], top: float, title: str, xlabel: str, colour: str) -> None:
    """A histogram of ``values`` on [0, top] with integer-ish bins; the mean marked."""
    import numpy as np

    top = max(top, max(values, default=0), 1e-9)
    bins = np.linspace(0, top, int(min(max(top, 4), 20)) + 1)
    ax.hist(values, bins=bins, color=colour, edgecolor="white")
    if values:
        mean = float(np.mean(values))
        ax.axvline(mean, color="#1f2328", lw=1.2, ls="--")
        ax.text(mean, ax.get_ylim()[1] * 0.95, f" mean {mean:.3g}", va="top", fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel("submissions", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.yaxis.get_major_locator().set_params(integer=True)


def totals_figure(graded: list[dict], max_points: float, lesson: str) -> str:
    fig = _figure(6.4, 2.6)
    _hist(
        fig.add_subplot(),
        [g["points"] for g in graded],
        max_points,
        f"{lesson}: total points of {len(graded)} graded submission(s)",
        "points",
        "#0969da",
    )
    return _png(fig)


def exercises_figure(graded: list[dict], exercises: dict) -> str:
    n = len(exercises)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig = _figure(2.4 * cols, 2.0 * rows)
    for k, (name, top) in enumerate(exercises.items()):
        pts = [o["points"] for g in graded for o in g["outcomes"] if o["exercise"] == name]
        _hist(fig.add_subplot(rows, cols, k + 1), pts, float(top), f"{name} ({top:g} pts)", "points", "#1a7f37")
    fig.tight_layout()
    return _png(fig)


def time_figure(times: list[float]) -> str:
    fig = _figure(6.4, 2.2)
    _hist(fig.add_subplot(), times, max(times, default=1), "grading time per submission", "seconds", "#9a6700")
    return _png(fig)


# ---------------------------------------------------------------- the facts


def _names(students) -> str:
    students = sorted(set(students))
    shown = ", ".join(html.escape(s) for s in students[:NAMES_SHOWN])
    more = len(students) - NAMES_SHOWN
    return shown + (f" <span class='muted'>and {more} more</span>" if more > 0 else "")


def failed_checks(graded: list[dict]) -> list[dict]:
    """The checks failed most often: per (exercise, check), how many of the submissions judged on it
    failed it, the share, one example message and who. Exercises that did not finish (error, timeout,
    not implemented) have no checks: they are counted in the exercise outcomes. Notes (checks of weight 0)
    come after the checks that cost points."""
    judged, failed, example, notes = Counter(), defaultdict(list), {}, set()
    for g in sorted(graded, key=lambda g: g["student"]):
        seen, lost = set(), set()  # a check may run on several cases: a submission counts once
        for o in g["outcomes"]:
            for c in o["checks"]:
                key = (o["exercise"], str(c.get("what", "")))
                seen.add(key)
                if float(c.get("weight", 1) or 0) == 0:
                    notes.add(key)  # a note: shown to the student, costs nothing
                if not c.get("passed", True):
                    lost.add(key)
                    example.setdefault(key, str(c.get("message") or ""))
        judged.update(seen)
        for key in lost:
            failed[key].append(g["student"])
    rows = [
        {
            "exercise": e,
            "what": w,
            "failed": len(who),
            "judged": judged[(e, w)],
            "share": len(who) / judged[(e, w)],
            "example": example[(e, w)],
            "students": who,
            "note": (e, w) in notes,
        }
        for (e, w), who in failed.items()
    ]
    return sorted(rows, key=lambda r: (r["note"], -r["failed"], -r["share"], r["exercise"], r["what"]))[:TOP_CHECKS]


def _seconds(g: dict) -> float | None:
    return sum(g["seconds"].values()) if g["seconds"] else None


def lessons_of(results: list[dict]) -> dict:
    """lesson -> its submissions; unreadable files and unknown lessons under None."""
    by = defaultdict(list)
    for r in results:
        by[r["lesson"]].append(r)
    return by


# ---------------------------------------------------------------- the page

CSS = """
body { font-family: "DejaVu Sans", "Liberation Sans", Arial, sans-serif; color: #1f2328; margin: 0; }
main { max-width: 960px; margin: 0 auto; padding: 20px 28px 40px; font-size: 14px; line-height: 1.45; }
h1 { font-size: 26px; margin: 0 0 4px; } h2 { font-size: 20px; margin: 28px 0 6px; border-bottom: 2px solid #1f2328; }
h3 { font-size: 15px; margin: 16px 0 4px; }
.muted { color: #59636e; } img { max-width: 100%; height: auto; display: block; margin: 6px 0; }
table { border-collapse: collapse; margin: 6px 0 12px; font-size: 13px; width: 100%;
  border-top: 2px solid #1f2328; border-bottom: 2px solid #1f2328; }
th, td { text-align: left; padding: 3px 8px; vertical-align: top; overflow-wrap: anywhere; }
thead th { border-bottom: 1px solid #1f2328; } tbody tr:nth-child(odd) { background: #f6f8fa; }
td.num, th.num { text-align: right; white-space: nowrap; font-variant-numeric: tabular-nums; }
td code { white-space: nowrap; }
.msg { font-family: "DejaVu Sans Mono", monospace; font-size: 12px; white-space: pre-wrap; }
.bad { color: #cf222e; font-weight: 600; }
nav a { margin-right: 14px; }
@media print { main { max-width: none; padding: 0; } h2 { break-before: page; } tr, img { break-inside: avoid; } }
"""


def _table(head: list[str], rows: list[list[str]], num: set[int] = frozenset()) -> str:
    th = "".join(f"<th class='num'>{h}</th>" if i in num else f"<th>{h}</th>" for i, h in enumerate(head))
    body = "".join(
        "<tr>"
        + "".join(f"<td class='num'>{c}</td>" if i in num else f"<td>{c}</td>" for i, c in enumerate(row))
        + "</tr>"
        for row in rows
    )
    return f"<table><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>"


def _lesson_section(lesson: str, subs: list[dict], everyone: set[str]) -> str:
    e = html.escape
    graded = [g for g in subs if g["status"] == "graded"]
    exercises = next((g["exercises"] for g in subs if g["exercises"]), {})
    max_points = max((g["max_points"] for g in graded), default=sum(exercises.values()))
    out = [
        f"<section id='lesson-{e(lesson)}'><h2>{e(lesson)}</h2>",
        f"<p>{len(subs)} submission(s), {len(graded)} graded"
        + (f"; mean {sum(g['points'] for g in graded) / len(graded):.2f} / {max_points:g}" if graded else "")
        + "</p>",
    ]
    if graded:
        out.append(
            f"<img alt='histogram of the totals of {e(lesson)}' src='{totals_figure(graded, max_points, lesson)}'>"
        )
    if graded and exercises:
        out.append("<h3>Points per exercise</h3>")
        out.append(f"<img alt='histograms of the points per exercise' src='{exercises_figure(graded, exercises)}'>")
        statuses = ("passed", "failed", "error", "timeout", "not-implemented")
        rows = []
        for name, top in exercises.items():
            got = [o for g in graded for o in g["outcomes"] if o["exercise"] == name]
            count = Counter(o["status"] for o in got)
            mean = sum(o["points"] for o in got) / len(got) if got else 0.0
            rows.append([f"<code>{e(name)}</code>", f"{mean:.2f} / {top:g}"] + [str(count.get(s, 0)) for s in statuses])
        out.append(_table(["exercise", "mean"] + list(statuses), rows, num=set(range(1, 7))))
    checks = failed_checks(graded)
    out.append("<h3>Checks failed most often</h3>")
    if checks:
        rows = [
            [
                f"<code>{e(c['exercise'])}</code>",
                e(c["what"]) + (" <span class='muted'>(a note: no points)</span>" if c["note"] else ""),
                f"{c['failed']} / {c['judged']}",
                f"{100 * c['share']:.0f}%",
                f"<span class='msg'>{e(c['example'])}</span>",
                _names(c["students"]),
            ]
            for c in checks
        ]
        out.append(_table(["exercise", "check", "failed", "share", "example message", "students"], rows, num={2, 3}))
    else:
        out.append("<p class='muted'>No check failed.</p>")
    by_status = defaultdict(list)
    for g in subs:
        if g["status"] != "graded":
            by_status[g["status"]].append(g)
    missing = sorted(everyone - {g["student"] for g in subs})
    out.append("<h3>Not graded, not submitted</h3>")
    rows = [
        [
            f"<span class='bad'>{e(status)}</span>",
            str(len(gs)),
            _names(g["student"] for g in gs),
            f"<span class='msg'>{e(gs[0]['message'])}</span>",
        ]
        for status, gs in sorted(by_status.items())
    ]
    if missing:
        rows.append(
            [
                f"<span class='bad'>{_NOT_SUBMITTED}</span>",
                str(len(missing)),
                _names(missing),
                "<span class='muted'>graded in this run for another lesson, no notebook of this one</span>",
            ]
        )
    out.append(
        _table(["status", "n", "students", "message (first)"], rows, num={1})
        if rows
        else "<p class='muted'>Every submission was graded; every student of this run submitted.</p>"
    )
    timed = sorted(((t, g) for g in subs if (t := _seconds(g)) is not None), key=lambda tg: (-tg[0], tg[1]["student"]))
    out.append("<h3>Grading time per submission</h3>")
    if timed:
        times = [t for t, _ in timed]
        out.append(
            f"<p>median {sorted(times)[len(times) // 2]:.1f} s, slowest {times[0]:.1f} s, "
            f"total {sum(times):.0f} s (kernel time: the cells and the probes)</p>"
        )
        out.append(f"<img alt='histogram of the grading times' src='{time_figure(times)}'>")
        phases = sorted({p for _, g in timed for p in g["seconds"]})
        rows = [
            [e(g["student"]), e(g["status"])] + [f"{g['seconds'].get(p, 0):.1f}" for p in phases] + [f"{t:.1f}"]
            for t, g in timed
        ]
        out.append(
            _table(
                ["student", "status"] + [f"{e(p)} s" for p in phases] + ["total s"],
                rows,
                num=set(range(2, 3 + len(phases))),
            )
        )
    else:
        out.append("<p class='muted'>No timings recorded.</p>")
    out.append("</section>")
    return "\n".join(out)


def render(results) -> str:
    """The page's HTML for the run's ``results`` (see the module docstring)."""
    subs = [_view(r) for r in results]
    everyone = {s["student"] for s in subs}
    by = lessons_of(subs)
    lessons = sorted(k for k in by if k)
    e = html.escape
    overview = _table(
        ["lesson", "submissions", "graded", "mean points", "not graded", "not submitted"],
        [
            [
                f"<a href='#lesson-{e(k)}'>{e(k)}</a>",
                str(len(by[k])),
                str(sum(g["status"] == "graded" for g in by[k])),
                (lambda gs: f"{sum(g['points'] for g in gs) / len(gs):.2f}" if gs else "–")(
                    [g for g in by[k] if g["status"] == "graded"]
                ),
                str(sum(g["status"] != "graded" for g in by[k])),
                str(len(everyone - {g["student"] for g in by[k]})),
            ]
            for k in lessons
        ],
        num={1, 2, 3, 4, 5},
    )
    parts = [
        f"<h1>Class summary</h1><p class='muted'>{len(subs)} submission(s) of {len(everyone)} student(s), "
        f"{len(lessons)} lesson(s) · written {dt.datetime.now().strftime('%Y-%m-%d %H:%M')}</p>",
        overview,
    ]
    if by.get(None):
        rows = [
            [
                e(g["student"]),
                f"<span class='bad'>{e(g['status'])}</span>",
                f"<span class='msg'>{e(g['message'])}</span>",
            ]
            for g in sorted(by[None], key=lambda g: g["student"])
        ]
        parts.append("<h2>Files of no known lesson</h2>" + _table(["student", "status", "message"], rows))
    parts += [_lesson_section(k, by[k], everyone) for k in lessons]
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        "<meta http-equiv='Content-Security-Policy' "
        "content=\"default-src 'none'; img-src data:; style-src 'unsafe-inline'\">"
        f"<title>Class summary</title><style>{CSS}</style></head><body><main>{''.join(parts)}</main></body></html>"
    )


def write(out, results) -> Path | None:
    """Write ``OUT/summary.html`` for the run's ``results`` (atomically); returns its path. The grades are
    written before this page: a failure here is logged to grader.log and costs only the page."""
    from labkit.grader.records import record

    path = Path(out) / FILE_NAME
    try:
        record.atomic_write(path, render(results))
    except Exception:  # the page is a report on the run, never a reason to fail it
        logging.getLogger("labkit.grader").exception("the class page %s could not be written", path)
        return None
    return path
