"""nbconvert preprocessors that turn an executed lesson notebook into a lab report.

The pipeline (see ``render.py``) is::

    KeepProblemsVisible -> TagRemovePreprocessor -> CoalesceStreams -> DecorateReport

``KeepProblemsVisible`` runs before nbconvert's standard tag removal: a cell the author hid
(``remove-cell``: setup, parameters, check cells) that raised, or that the grader flagged, keeps
its errors and the flag, so nothing goes silently missing. ``DecorateReport`` runs on what is left
and writes the facts the template shows into ``cell.metadata.labkit_report`` and
``output.labkit_report`` (this is nbconvert's own deep copy of the notebook, never the file):
figure numbers and captions, exercise and question roles, error kinds; and the report-wide facts
into ``resources["labkit"]``.
"""

from __future__ import annotations

import re

import nbformat
from nbconvert.preprocessors import Preprocessor

from labkit import contract
from labkit.report import captions, video

REMOVE_CELL, REMOVE_INPUT, REMOVE_OUTPUT = "remove-cell", "remove-input", "remove-output"
IMAGE_TYPES = ("image/png", "image/svg+xml", "image/jpeg")
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"
_STUB = re.compile(r"^\s*raise\s+NotImplementedError\b", re.M)


def note(cell_or_output) -> dict:
    """The report's annotation dict of a cell (in its metadata) or an output (on the output)."""
    if "cell_type" in cell_or_output:
        return cell_or_output.metadata.setdefault("labkit_report", {})
    return cell_or_output.setdefault("labkit_report", {})


def _text(value) -> str:
    return "".join(value) if isinstance(value, list) else str(value)


def is_figure(output) -> bool:
    """An output the report numbers as a figure: an image, or HTML holding a video/animation."""
    if output.get("output_type") not in ("display_data", "execute_result"):
        return False
    data = output.get("data", {})
    return any(t in data for t in IMAGE_TYPES) or (
        "text/html" in data and video.has_animation(_text(data["text/html"]))
    )


def is_unanswered(text: str | None) -> bool:
    """True for a missing, blank or placeholder written answer (the contract decides, as for grading)."""
    return not contract.answered(text)


find_answer = contract.answer_cell  # the question's answer cell, as the grader finds it


def _hidden_kind(nb, index: int, cell) -> str:
    tags = contract.tags(cell)
    if contract.PARAMETERS_TAG in tags or contract.INJECTED_TAG in tags:
        return "parameters"
    if index == contract.setup_index(nb):
        return "setup"
    if re.search(r"^\s*check\(", cell.source, re.M):
        return "check"
    return "hidden"


class KeepProblemsVisible(Preprocessor):
    """Record each cell's original index; keep errors and grader problems of hidden cells."""

    def preprocess(self, nb, resources):
        verdicts = resources.get("labkit", {}).get("verdicts") or {}
        nb.metadata.pop("widgets", None)  # widget state is for a live page; reports show no widgets
        problems = {}
        for item in verdicts.get("cells") or []:
            if isinstance(item, dict) and isinstance(item.get("index"), int):
                problems.setdefault(item["index"], []).append(str(item.get("problem", "")))
        for index, cell in enumerate(nb.cells):
            info = note(cell)
            info["index"] = index
            if index in problems:
                info["problems"] = problems[index]
            if cell.cell_type != "code":
                if index in problems and REMOVE_CELL in contract.tags(cell):
                    cell.metadata["tags"] = [t for t in contract.tags(cell) if t != REMOVE_CELL]
                continue
            # progress-bar widgets need JavaScript and the kernel; a report shows none of them
            cell.outputs = [o for o in cell.outputs if WIDGET_VIEW not in o.get("data", {})]
            tags = contract.tags(cell)
            errors = [o for o in cell.outputs if o.output_type == "error"]
            if (errors or index in problems) and (REMOVE_CELL in tags or REMOVE_OUTPUT in tags):
                info["hidden"] = _hidden_kind(nb, index, cell)
                cell.metadata["tags"] = [t for t in tags if t not in (REMOVE_CELL, REMOVE_OUTPUT)]
                if REMOVE_CELL in tags:
                    cell.metadata["tags"].append(REMOVE_INPUT)
                cell.outputs = errors
        return nb, resources


class DecorateReport(Preprocessor):
    """Number figures, pair questions with answers, classify errors, attach verdicts."""

    def preprocess(self, nb, resources):
        report = resources.setdefault("labkit", {})
        verdicts = report.get("verdicts") or {}
        checks = {c.get("exercise"): c for c in verdicts.get("checks") or [] if isinstance(c, dict)}
        report["attention"] = attention = []
        self._strip_title_heading(nb, report)
        heading, figures, errors, ran, not_run = report.get("title") or "", 0, 0, 0, []
        for i, cell in enumerate(nb.cells):
            info, meta = note(cell), contract.meta(cell)
            anchor = f"labkit-cell-{info.get('index', i)}"
            info["anchor"] = anchor
            for problem in info.get("problems", []):
                attention.append({"kind": "problem", "anchor": anchor, "text": problem})
            if cell.cell_type == "markdown":
                heading = captions.last_heading(cell.source) or heading
                if isinstance(meta.get("question"), str):
                    self._question(nb, i, cell, meta, attention)
                continue
            if cell.cell_type != "code":
                continue
            if isinstance(meta.get("exercise"), str):
                self._exercise(cell, meta, checks, attention, anchor)
            cell.outputs = self._split_printed_tables(cell.outputs)
            images = [o for o in cell.outputs if is_figure(o)]
            for output in images:  # videos and animations get their print filmstrip
                if not any(t in output.data for t in IMAGE_TYPES):
                    output.data["text/html"] = video.printable(_text(output.data["text/html"]))
            given = meta.get("caption")
            given = [given] if isinstance(given, str) else given if isinstance(given, list) else None
            texts = captions.captions_for(cell.source, len(images), heading)
            for k, output in enumerate(images):
                figures += 1
                caption = str(given[k]) if given and k < len(given) else texts[k]
                note(output)["figure"] = {"number": figures, "caption": caption}
            for output in cell.outputs:
                if output.output_type == "error":
                    errors += 1
                    self._error(output, cell, info, errors, attention)
            ran += cell.execution_count is not None or bool(cell.outputs)
            # (TagRemovePreprocessor clears the execution count of remove-output cells too)
            if (
                cell.execution_count is None
                and not cell.outputs
                and cell.source.strip()
                and REMOVE_OUTPUT not in contract.tags(cell)
            ):
                info["not_run"] = True
                not_run.append(info)
        report["n_figures"] = figures
        if not_run and not ran:  # one message, not a badge on every cell
            for info in not_run:
                info.pop("not_run")
            attention.insert(
                0,
                {
                    "kind": "problem",
                    "anchor": not_run[0]["anchor"],
                    "text": "The notebook was saved without outputs: run all cells, save, and export again.",
                },
            )
        elif not_run:
            attention.append(
                {
                    "kind": "not-run",
                    "anchor": not_run[0]["anchor"],
                    "text": f"{len(not_run)} code cell(s) were not run before saving.",
                }
            )
        nb.metadata["title"] = report.get("title") or report.get("lesson") or "Lab report"  # <title>
        return nb, resources

    @staticmethod
    def _strip_title_heading(nb, report):
        """The title block replaces the notebook's own leading ``# Title`` line."""
        for cell in nb.cells:
            if cell.cell_type == "markdown" and cell.source.strip():
                h1, rest = captions.split_title_heading(cell.source)
                if h1 is not None:
                    report.setdefault("notebook_h1", h1)
                    if not report.get("title"):
                        report["title"] = h1
                    if re.sub(r"\W", "", h1).lower() == re.sub(r"\W", "", report["title"]).lower():
                        cell.source = rest
                return

    @staticmethod
    def _exercise(cell, meta, checks, attention, anchor):
        name = meta["exercise"]
        info = note(cell)
        # the instructor's solution markers are authoring scaffolding, not part of the answer
        cell.source = "\n".join(
            line for line in cell.source.split("\n") if not line.strip().startswith((contract.BEGIN, contract.END))
        )
        info["exercise"] = name
        info["points"] = meta.get("points")
        verdict = checks.get(name)
        if verdict:
            info["verdict"] = verdict
        elif _STUB.search(cell.source):
            info["unfinished"] = True
            attention.append(
                {"kind": "unfinished", "anchor": anchor, "text": f"Exercise {name} is not implemented yet."}
            )

    @staticmethod
    def _question(nb, i, cell, meta, attention):
        name = meta["question"]
        info = note(cell)
        info.update(question=name, points=meta.get("points"), manual=bool(meta.get("manual")))
        answer = find_answer(nb, i)
        answered = answer is not None and not is_unanswered(answer.source)
        info["answered"], info["answer_cell"] = answered, answer is not None
        if answer is not None:
            note(answer).update(answer=name, answered=answered)
        if not answered:
            attention.append(
                {"kind": "unanswered", "anchor": info["anchor"], "text": f"Question {name} has no answer."}
            )

    @staticmethod
    def _error(output, cell, info, number, attention):
        ename, evalue = str(output.get("ename", "Error")), str(output.get("evalue", ""))
        exercise = info.get("exercise")
        m = re.match(r"\s*(q\w+?):", evalue)
        if ename == "NotImplementedError":
            kind = "unfinished"
            exercise = m.group(1) if m else exercise
        else:
            kind = "error"
        anchor = f"labkit-error-{number}"
        note(output).update(kind=kind, exercise=exercise, anchor=anchor, hidden=info.get("hidden"))
        what = f"{ename}: {evalue}".strip().rstrip(":")
        where = f" (in a hidden {info['hidden']} cell)" if info.get("hidden") else ""
        text = (
            f"Unfinished{' ' + exercise if exercise else ''}: {what}"
            if kind == "unfinished"
            else f"Error{where}: {what}"
        )
        attention.append({"kind": kind, "anchor": anchor, "text": text[:300]})

    @staticmethod
    def _split_printed_tables(outputs):
        """Printed pipe tables -> markdown display outputs, the rest of the text unchanged."""
        result = []
        for output in outputs:
            if output.output_type != "stream" or output.name != "stdout" or "|" not in output.text:
                result.append(output)
                continue
            for kind, text in captions.split_pipe_tables(output.text):
                if kind == "table":
                    result.append(nbformat.v4.new_output("display_data", data={"text/markdown": text}))
                elif text.strip():
                    result.append(nbformat.v4.new_output("stream", name="stdout", text=text))
        return result
