"""Lab reports (labkit.report): HTML content, PDF pages and a browser screenshot.

The notebook is built here with nbformat (real matplotlib PNG, HTML and markdown tables,
errors, an unfinished exercise, questions), so these tests need no lesson. The PDF and the
screenshot need Chromium (CI installs it); they skip only when no browser exists at all.
"""
from __future__ import annotations

import base64
import io
import re
import shutil
import subprocess

import matplotlib
import nbformat
import numpy as np
import pytest
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook, new_output

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from labkit import report  # noqa: E402
from labkit.report import pdf as pdf_backend  # noqa: E402

FIG_RGB = (26, 153, 51)  # the sample figure's bar colour, looked for in PDF pages and screenshots
needs_chromium = pytest.mark.skipif(pdf_backend.find_chromium() is None,
                                    reason="no Chromium/Chrome: install `chromium` (CI does)")
needs_poppler = pytest.mark.skipif(shutil.which("pdftoppm") is None,
                                   reason="no pdftoppm: install `poppler-utils` (CI does)")


def figure_png(title: str) -> str:
    """A real matplotlib figure (a big green bar chart) as the base64 PNG a kernel would send."""
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=80)
    ax.bar(["λ=0", "λ=0.1", "λ=1"], [0.9, 0.4, 0.6], color=np.array(FIG_RGB) / 255)
    ax.set_title(title)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def error_output(ename: str, evalue: str):
    tb = ["\x1b[0;31m---------------------------------------------------------\x1b[0m",
          f"\x1b[0;31m{ename}\x1b[0m                         Traceback (most recent call last)",
          f"\x1b[0;31m{ename}\x1b[0m: {evalue}"]
    return new_output("error", ename=ename, evalue=evalue, traceback=tb)


def sample_notebook(student: str | None = "Ada Lovelace (al123)"):
    """An executed-looking lesson notebook exercising everything a report must show or hide."""
    cells = [
        new_markdown_cell("# Lesson 01 — L2 regularization\n\nObjectives: see weight decay at work."),
        new_code_cell("import labkit\nfrom labkit import check\nlabkit.setup(seed=0, lesson='01_l2_regularization')",
                      outputs=[new_output("stream", name="stdout", text="SETUP_VERSIONS numpy 2.4\n")],
                      metadata={"tags": ["remove-cell"]}),
        new_code_cell("EPOCHS = 300", metadata={"tags": ["parameters", "remove-cell"]}),
        new_code_cell("EPOCHS = 3", metadata={"tags": ["injected-parameters", "remove-cell"]}),
        new_markdown_cell("## The idea\n\nWe minimise $\\frac{1}{N}\\sum_i (y_i - w^\\top x_i)^2 + "
                          "\\lambda \\|w\\|_2^2$, i.e.\n\n$$\\hat w = (X^\\top X + \\lambda I)^{-1} X^\\top y$$"),
        new_code_cell("def l2_penalty(ws, lam, m):\n    \"\"\"J_L2.\"\"\"\n    return lam / (2 * m) * sum((w ** 2).sum() for w in ws)",
                      metadata={"labkit": {"exercise": "q1_l2_penalty", "points": 2}}),
        new_code_cell("check('q1_l2_penalty')", metadata={"tags": ["remove-cell"]},
                      outputs=[new_output("stream", name="stdout", text="CHECK_OUTPUT q1 passed\n")]),
        new_code_cell("def fit_ridge(X, y, lam):\n    \"\"\"Closed form.\"\"\"\n"
                      "    raise NotImplementedError('q2_fit_ridge: solve the normal equations')",
                      metadata={"labkit": {"exercise": "q2_fit_ridge", "points": 3}}),
        new_code_cell("check('q2_fit_ridge')", metadata={"tags": ["remove-cell"]},
                      outputs=[error_output("NotImplementedError", "q2_fit_ridge: solve the normal equations")]),
        new_markdown_cell("## Validation loss against λ"),
        new_code_cell("fig, ax = plt.subplots()\nax.bar(...)\nax.set_title('Validation loss by $\\\\lambda$')\nplt.show()",
                      outputs=[new_output("display_data", data={"image/png": figure_png("Validation loss"),
                                                                "text/plain": "<Figure size 480x280>"})]),
        new_code_cell("display(HTML(table))", outputs=[new_output("display_data", data={
            "text/html": "<table><thead><tr><th>epoch</th><th>train loss</th></tr></thead>"
                         "<tbody><tr><td>1</td><td>0.912</td></tr><tr><td>2</td><td>0.457</td></tr></tbody></table>",
            "text/plain": "<IPython.core.display.HTML object>"})]),
        new_code_cell("display(Markdown(md))", outputs=[new_output("display_data", data={
            "text/markdown": "| λ | val loss |\n|---|---|\n| 0.1 | 0.401 |\n| 1.0 | 0.655 |",
            "text/plain": "<IPython.core.display.Markdown object>"})]),
        new_code_cell("print(results)", outputs=[new_output("stream", name="stdout",
            text="Training summary\n| seed | return |\n|---|---|\n| 0 | 123.5 |\n| 1 | 130.25 |\ndone\n")]),
        new_code_cell("w = fit_ridge(X, y, 0.1)",
                      outputs=[error_output("NotImplementedError", "q2_fit_ridge: solve the normal equations")]),
        new_code_cell("np.log(-1) / undefined_name", outputs=[error_output("NameError", "name 'undefined_name' is not defined")]),
        new_code_cell("SCAFFOLD_INPUT_SECRET = 1", metadata={"tags": ["remove-input"]},
                      outputs=[new_output("stream", name="stdout", text="VISIBLE_OUTPUT_OF_REMOVE_INPUT\n")]),
        new_code_cell("print('x')", metadata={"tags": ["remove-output"]},
                      outputs=[new_output("stream", name="stdout", text="HIDDEN_OUTPUT_SECRET\n")]),
        new_markdown_cell("**w1.** Why does a larger λ shrink the weights?",
                          metadata={"labkit": {"question": "w1", "points": 2, "manual": True}}),
        new_markdown_cell("Because the penalty ANSWER_W1_TEXT grows with $\\|w\\|^2$.", metadata={"labkit": {"answer": "w1"}}),
        new_markdown_cell("**w2.** When does regularization hurt?",
                          metadata={"labkit": {"question": "w2", "points": 1, "manual": True}}),
        new_markdown_cell("*Your answer here.* (Double-click this cell and write your answer.)",
                          metadata={"labkit": {"answer": "w2"}}),
    ]
    meta = {"lesson": "01_l2_regularization", "title": "Lesson 01 — L2 regularization"}
    if student:
        meta["student"] = student
    nb = new_notebook(cells=cells, metadata={"labkit": meta, "kernelspec": {"name": "python3", "display_name": "Python 3",
                                                                         "language": "python"}})
    nb.cells[5].metadata["execution"] = {"iopub.status.idle": "2025-03-04T10:11:12.000Z"}
    return nb


VERDICTS = {
    "student": "al123", "lesson": "01_l2_regularization", "points": 2.0, "max_points": 5.0, "status": "graded",
    "checks": [
        {"exercise": "q1_l2_penalty", "points": 2.0, "max_points": 2.0, "status": "passed", "message": "All 3 checks passed."},
        {"exercise": "q2_fit_ridge", "points": 0.0, "max_points": 3.0, "status": "not-implemented",
         "message": "fit_ridge still raises <NotImplementedError>."},
    ],
    "cells": [{"index": 2, "problem": "PARAMS_PROBLEM: the parameters cell timed out"}],
}


def text_of(html: str) -> str:
    """Visible-ish text: tags stripped (enough to check order and presence)."""
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", html))
