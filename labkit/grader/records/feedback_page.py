"""The student's feedback page: the executed notebook with the verdict table (nbconvert HTML)."""

from __future__ import annotations

import html
import re

from labkit.grader.records.results import Scored


def verdicts(s: Scored) -> dict:
    """What the report template's verdict table shows (plain data)."""
    r = s.result
    return {
        "student": r.student,
        "lesson": r.lesson,
        "points": s.points,
        "max_points": s.max_points,
        "status": r.status.value,
        "checks": [
            {
                "exercise": o.exercise,
                "points": o.points,
                "max_points": o.max_points,
                "status": o.status.value,
                "message": o.message,
            }
            for o in r.outcomes
        ],
        "cells": [c.to_dict() for c in r.cells],
        "manual": {q: m.to_dict() for q, m in (s.manual or {}).items()},  # written questions scored in manual.csv
        "rule": _rule(),
    }


def _rule() -> str:
    from labkit.grader.judging.score import RULE

    return RULE


def feedback_html(executed_nb, s: Scored) -> str:
    try:
        from labkit.report import render_html
    except ImportError:
        return _fallback(executed_nb, s)
    return render_html(executed_nb, verdicts=verdicts(s), show_code=True)


def _fallback(nb, s: Scored) -> str:
    from nbconvert import HTMLExporter

    body, _ = HTMLExporter(template_name="lab").from_notebook_node(nb)
    rows = "".join(
        f"<tr><td>{html.escape(o.exercise)}</td><td>{o.points:g}/{o.max_points:g}</td>"
        f"<td>{html.escape(o.status.value)}</td><td>{html.escape(o.message)}</td></tr>"
        for o in s.result.outcomes
    )
    table = (
        f"<h2>{html.escape(s.result.student)} · {html.escape(str(s.result.lesson))}: "
        f"{s.points:g}/{s.max_points:g}</h2><table border=1>{rows}</table>"
    )
    m = re.search(r"<body[^>]*>", body)
    return body[: m.end()] + table + body[m.end() :] if m else table + body
