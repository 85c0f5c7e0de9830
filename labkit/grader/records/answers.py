"""Written answers side by side: ``OUT/answers/<lesson>/<question>.html``.

One page per written question: the question, the model answer from the solution notebook, then
every student's answer to it (Markdown and math rendered by the lab report's own renderer,
unanswered ones marked), in an order shuffled by the run's seed — stable across re-runs, so the
instructor's place in it does not move — with each answer's line in ``OUT/manual.csv``, where its
score goes (:mod:`labkit.grader.records.manual_scores`). ``hide_names`` shows "answer 7" instead of the
student id. The answers come from the submissions as the head reads them (:func:`extract`) and are
kept in the state records, so a re-run builds the pages without executing anything.
"""

from __future__ import annotations

import html
from pathlib import Path

from labkit import contract
from labkit.registry import sha


def extract(data: dict | None) -> dict:
    """``{question: {"text", "answered", "question", "attachments"}}`` of a notebook's parsed JSON
    (the head's peek); ``{}`` when it cannot be read as a version-4 notebook."""
    if not isinstance(data, dict) or data.get("nbformat") != 4 or not isinstance(data.get("cells"), list):
        return {}
    import nbformat
    from nbformat.v4.rwbase import rejoin_lines

    try:
        nb = rejoin_lines(nbformat.from_dict(data))  # the file's JSON keeps sources as lists of lines
        found = {}
        for q in contract.questions(nb):
            cell = contract.answer_cell(nb, q.index)
            attachments = cell.get("attachments") if cell is not None else None
            found[q.name] = {
                "text": q.answer,
                "answered": q.answered,
                "question": q.text,
                "attachments": attachments if isinstance(attachments, dict) else {},
            }
        return found
    except (AttributeError, KeyError, TypeError):  # a hand-edited notebook: cells without the usual keys
        return {}


def order(seed: int, lesson: str, question: str, results: list) -> list:
    """The records (:class:`labkit.grader.records.results.Scored`) of ``lesson`` in this question's shuffled order:
    seeded by the run, each student's place fixed by a hash (a new submission does not reshuffle the others)."""
    mine = [s for s in results if s.result.lesson == lesson]
    return sorted(mine, key=lambda s: (sha(seed, lesson, question, s.result.student), s.result.student))


def model_answers(lesson) -> dict:
    """``{question: (question text, model answer)}`` from the lesson's solution notebook (empty where
    none ships, e.g. a record read from a Gradescope zip)."""
    if not lesson.solution or not Path(lesson.solution).exists():
        return {}
    nb = contract.read(lesson.solution)
    return {q.name: (q.text, q.answer) for q in contract.questions(nb)}


def _render(text: str, attachments: dict | None = None) -> str:
    """Markdown + math -> HTML with the lab report's exporter (the same MathML as reports)."""
    from labkit.report.render import make_exporter

    return make_exporter().markdown2html({"cell": {"attachments": attachments or {}}, "resources": {}}, text)


def _css() -> str:
    from labkit.report.render import TEMPLATES

    return (TEMPLATES / "labkit" / "static" / "report.css").read_text(encoding="utf-8")


PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; img-src data:; style-src 'unsafe-inline'">
<title>{title}</title><style>{css}
.labkit-answers-list > article {{ border-top: 1px solid #ccc; margin-top: 14px; padding-top: 6px; }}
.labkit-answers-who {{ font-weight: 600; font-size: 14px; }}
</style></head>
<body><div class="labkit-report">
<header class="labkit-title"><div class="labkit-kicker">Written answers · <code>{lesson}</code></div>
<h1 class="labkit-title-text">Question <code>{question}</code> · {points} pts</h1>
<p class="labkit-muted">{count} submissions, {answered} answered, in the run's shuffled order. Scores go in
<code>manual.csv</code> (the line is given with each answer); re-run the same <code>labkit grade</code> command to
merge them.</p></header>
<section class="labkit-question"><div class="labkit-question-head">Question</div>{question_html}</section>
<section class="labkit-answer"><div class="labkit-answer-head">Model answer (solution)</div>{model_html}</section>
<section class="labkit-answers-list">
{answers}
</section></div></body></html>
"""


def page(lesson, question: str, points: float, ranked: list, lines: dict, model: tuple | None, hide_names: bool) -> str:
    """The HTML page of one question. ``ranked``: the lesson's records in order; ``lines``: student
    -> line of manual.csv."""
    items, answered = [], 0
    q_text = (
        model[0]
        if model
        else next((s.result.answers[question].get("question") for s in ranked if s.result.answers.get(question)), "")
        or ""
    )
    for n, s in enumerate(ranked, 1):
        student = s.result.student
        got = s.result.answers.get(question) or {}
        who = f"answer {n}" if hide_names else f"answer {n} · <code>{html.escape(student)}</code>"
        where = f"manual.csv line {lines[student]}" if student in lines else ""
        scored = (s.manual or {}).get(question)
        score = (
            (
                f" · scored {scored.points:g}/{scored.max_points:g}"
                + (f": {html.escape(scored.comment)}" if scored.comment else "")
            )
            if scored
            else ""
        )
        if got.get("answered"):
            answered += 1
            body = f'<div class="labkit-answer">{_render(got["text"], got.get("attachments"))}</div>'
        else:
            body = '<div class="labkit-answer labkit-answer--missing">No answer given.</div>'
        items.append(
            f'<article id="answer-{n}"><div class="labkit-answers-who">{who} '
            f'<span class="labkit-muted">{where}{score}</span></div>{body}</article>'
        )
    model_html = (
        _render(model[1])
        if model and contract.answered(model[1])
        else '<p class="labkit-muted">No model answer in the solution notebook.</p>'
    )
    return PAGE.format(
        title=html.escape(f"{lesson} {question}: answers"),
        css=_css(),
        lesson=html.escape(lesson),
        question=html.escape(question),
        points=f"{points:g}",
        count=len(ranked),
        answered=answered,
        question_html=_render(q_text),
        model_html=model_html,
        answers="\n".join(items),
    )


def write_pages(
    out: Path, results: list, lessons: list, seed: int, lines: dict, hide_names: bool = False
) -> list[Path]:
    """Every lesson's question pages; ``lines``: (student, lesson, question) -> manual.csv line."""
    from labkit.grader.records.record import atomic_write

    written = []
    for lesson in lessons:
        if not lesson.questions:
            continue
        models = model_answers(lesson)
        for question, points in lesson.questions:
            ranked = order(seed, lesson.stem, question, results)
            if not ranked:
                continue
            mine = {s: n for (s, le, q), n in lines.items() if le == lesson.stem and q == question}
            path = out / "answers" / lesson.stem / f"{question}.html"
            atomic_write(path, page(lesson.stem, question, points, ranked, mine, models.get(question), hide_names))
            written.append(path)
    return written
