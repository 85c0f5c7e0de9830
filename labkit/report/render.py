"""Notebook -> self-contained lab-report HTML through nbconvert and the ``labkit`` template.

The template folder ``templates/labkit/`` (``conf.json`` + ``index.html.j2`` extending nbconvert's
``lab`` template) is registered with the exporter through ``extra_template_basedirs`` and
``template_name``. The student report (``labkit report``) and the grader's feedback HTML are the
same call; the feedback passes ``verdicts``.
"""

from __future__ import annotations

import copy
import datetime as dt
import functools
from pathlib import Path

from jinja2 import pass_context
from nbconvert.exporters import HTMLExporter
from nbconvert.filters.markdown_mistune import MarkdownWithMath
from nbconvert.preprocessors import CoalesceStreamsPreprocessor, TagRemovePreprocessor
from traitlets.config import Config

from labkit import contract
from labkit.report import annotate
from labkit.report.mathml import MathMLRenderer, caption_html
from labkit.report.wrap import wrap_pre_blocks

TEMPLATES = Path(__file__).parent / "templates"
TEMPLATE_NAME = "labkit"
STATUS_ORDER = ("passed", "failed", "error", "timeout", "not-implemented")


class LabReportExporter(HTMLExporter):
    """HTMLExporter whose markdown filter typesets math to MathML (no MathJax, no network)."""

    @pass_context
    def markdown2html(self, context, source):
        cell = context.get("cell", {})
        renderer = MathMLRenderer(
            escape=False,
            attachments=cell.get("attachments", {}),
            embed_images=self.embed_images,
            path=context.get("resources", {}).get("metadata", {}).get("path", ""),
            anchor_link_text=self.anchor_link_text,
            exclude_anchor_links=True,
            **self.lexer_options,
        )
        return MarkdownWithMath(renderer=renderer).render(source)

    def default_filters(self):
        yield from super().default_filters()
        yield ("caption_html", caption_html)


@functools.lru_cache(maxsize=1)
def make_exporter() -> LabReportExporter:
    """The exporter with the report pipeline, in order (see ``annotate``). Built once per process:
    compiling the templates is most of a render's time, and every step keeps its state in the
    per-call ``resources``, so one instance serves every report."""
    tag_remove = TagRemovePreprocessor(
        enabled=True,
        remove_cell_tags={annotate.REMOVE_CELL},
        remove_input_tags={annotate.REMOVE_INPUT},
        remove_all_outputs_tags={annotate.REMOVE_OUTPUT},
    )
    config = Config({"HTMLExporter": {"exclude_input_prompt": True, "exclude_output_prompt": True}})
    exporter = LabReportExporter(
        config=config,
        extra_template_basedirs=[str(TEMPLATES)],
        template_name=TEMPLATE_NAME,
        embed_images=True,  # markdown images become data URIs: the file stands alone
        theme="light",
    )
    for preprocessor in (
        annotate.KeepProblemsVisible(),
        tag_remove,
        CoalesceStreamsPreprocessor(),
        annotate.DecorateReport(),
    ):
        exporter.register_preprocessor(preprocessor, enabled=True)
    return exporter


def _report_date(nb) -> str:
    """The day the notebook was last executed (nbclient records it per cell), else today."""
    stamps = []
    for cell in nb.cells:
        stamp = cell.get("metadata", {}).get("execution", {}).get("iopub.status.idle")
        if isinstance(stamp, str) and len(stamp) >= 10:
            stamps.append(stamp[:10])
    return max(stamps) if stamps else dt.date.today().isoformat()


def _verdict_rows(nb, verdicts: dict) -> list[dict]:
    """The grader's checks, each with a link target: its exercise cell's anchor."""
    where = {e.name: f"labkit-cell-{e.index}" for e in contract.exercises(nb)}
    rows = []
    for check in verdicts.get("checks") or []:
        if isinstance(check, dict):
            status = str(check.get("status", ""))
            rows.append(
                {
                    **check,
                    "status": status,
                    "anchor": where.get(check.get("exercise")),
                    "status_class": status if status in STATUS_ORDER else "unknown",
                }
            )
    return rows


def _manual_questions(nb) -> list[dict]:
    rows = []
    for i, cell in enumerate(nb.cells):
        name = contract.meta(cell).get("question")
        if cell.cell_type == "markdown" and isinstance(name, str):
            answer = annotate.find_answer(nb, i)
            rows.append(
                {
                    "name": name,
                    "points": contract.meta(cell).get("points"),
                    "anchor": f"labkit-cell-{i}",
                    "answered": answer is not None and not annotate.is_unanswered(answer.source),
                }
            )
    return rows


def report_context(nb, *, verdicts=None, show_code=True, title=None) -> dict:
    """What the template shows besides the cells: title block, verdicts, code visibility."""
    meta = contract.meta(nb)
    student = meta.get("student") if isinstance(meta.get("student"), str) else None
    student = student.strip() if student and student.strip() else None
    graded_as = str(verdicts["student"]) if verdicts and verdicts.get("student") else None
    if student is None:  # feedback: the grader's id is the student (a report alone asks for a name)
        student, graded_as = graded_as, None
    return {
        "title": title or (meta.get("title") if isinstance(meta.get("title"), str) else None),
        "lesson": meta.get("lesson") if isinstance(meta.get("lesson"), str) else (verdicts or {}).get("lesson"),
        "student": student,
        "graded_as": graded_as if graded_as and graded_as != student else None,
        "date": _report_date(nb),
        "show_code": bool(show_code),
        "verdicts": verdicts or None,
        "verdict_rows": _verdict_rows(nb, verdicts) if verdicts else [],
        "manual_questions": _manual_questions(nb),
    }


def render_html(nb, *, verdicts=None, show_code=True, title=None) -> str:
    """Self-contained lab-report HTML of an executed notebook (it is not executed here).

    ``verdicts`` (the grader's feedback: totals, ``checks`` per exercise, ``cells`` problems)
    adds a verdict table at the top and each exercise's message next to its cell.
    ``show_code=False`` folds every code input into a closed ``<details>``.
    """
    return render(nb, verdicts=verdicts, show_code=show_code, title=title)


def render(nb, *, verdicts=None, show_code=True, title=None, resources=None) -> str:
    """``render_html`` plus nbconvert ``resources``, e.g. ``{"metadata": {"path": dir, "name":
    stem}}`` so that markdown images relative to the notebook get embedded."""
    context = report_context(nb, verdicts=verdicts, show_code=show_code, title=title)
    res = copy.deepcopy(resources) if resources else {}
    res.setdefault("metadata", {}).setdefault("name", context["lesson"] or "report")
    res["labkit"] = context
    body, _ = make_exporter().from_notebook_node(nb, resources=res)
    return wrap_pre_blocks(body)  # long code and output lines break with a mark instead of clipping
