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
from pathlib import Path

import matplotlib
import nbformat
import numpy as np
import pytest
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook, new_output

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from labkit import report
from labkit.report import pdf as pdf_backend

FIG_RGB = (26, 153, 51)  # the sample figure's bar colour, looked for in PDF pages and screenshots
needs_chromium = pytest.mark.skipif(
    pdf_backend.find_chromium() is None, reason="no Chromium/Chrome: install `chromium` (CI does)"
)
needs_poppler = pytest.mark.skipif(
    shutil.which("pdftoppm") is None, reason="no pdftoppm: install `poppler-utils` (CI does)"
)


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
    tb = [
        "\x1b[0;31m---------------------------------------------------------\x1b[0m",
        f"\x1b[0;31m{ename}\x1b[0m                         Traceback (most recent call last)",
        f"\x1b[0;31m{ename}\x1b[0m: {evalue}",
    ]
    return new_output("error", ename=ename, evalue=evalue, traceback=tb)


def sample_notebook(student: str | None = "Ada Lovelace (al123)"):
    """An executed-looking lesson notebook exercising everything a report must show or hide."""
    cells = [
        new_markdown_cell("# Lesson 01 — L2 regularization\n\nObjectives: see weight decay at work."),
        new_code_cell(
            "import labkit\nfrom labkit import check\nlabkit.setup(seed=0, lesson='01_l2_regularization')",
            outputs=[new_output("stream", name="stdout", text="SETUP_VERSIONS numpy 2.4\n")],
            metadata={"tags": ["remove-cell"]},
        ),
        new_code_cell("EPOCHS = 300", metadata={"tags": ["parameters", "remove-cell"]}),
        new_code_cell("EPOCHS = 3", metadata={"tags": ["injected-parameters", "remove-cell"]}),
        new_markdown_cell("Instructor note INSTRUCTOR_NOTE_SECRET", metadata={"tags": ["remove-cell"]}),
        new_markdown_cell(
            "## The idea\n\nWe minimise $\\frac{1}{N}\\sum_i (y_i - w^\\top x_i)^2 + "
            "\\lambda \\|w\\|_2^2$, i.e.\n\n$$\\hat w = (X^\\top X + \\lambda I)^{-1} X^\\top y$$"
        ),
        new_code_cell(
            'def l2_penalty(ws, lam, m):\n    """J_L2."""\n    ### BEGIN SOLUTION\n'
            "    return lam / (2 * m) * sum((w ** 2).sum() for w in ws)\n    ### END SOLUTION",
            metadata={"labkit": {"exercise": "q1_l2_penalty", "points": 2}},
        ),
        new_code_cell(
            "check('q1_l2_penalty')",
            metadata={"tags": ["remove-cell"]},
            outputs=[new_output("stream", name="stdout", text="CHECK_OUTPUT q1 passed\n")],
        ),
        new_code_cell(
            'def fit_ridge(X, y, lam):\n    """Closed form."""\n'
            "    raise NotImplementedError('q2_fit_ridge: solve the normal equations')",
            metadata={"labkit": {"exercise": "q2_fit_ridge", "points": 3}},
        ),
        new_code_cell(
            "check('q2_fit_ridge')",
            metadata={"tags": ["remove-cell"]},
            outputs=[error_output("NotImplementedError", "q2_fit_ridge: solve the normal equations")],
        ),
        new_markdown_cell("## Validation loss against λ"),
        new_code_cell(
            "fig, ax = plt.subplots()\nax.bar(...)\nax.set_title('Validation loss by $\\\\lambda$')\nplt.show()",
            outputs=[
                new_output(
                    "display_data",
                    data={"image/png": figure_png("Validation loss"), "text/plain": "<Figure size 480x280>"},
                )
            ],
        ),
        new_code_cell(
            "display(HTML(table))",
            outputs=[
                new_output(
                    "display_data",
                    data={
                        "text/html": "<table><thead><tr><th>epoch</th><th>train loss</th></tr></thead>"
                        "<tbody><tr><td>1</td><td>0.912</td></tr><tr><td>2</td><td>0.457</td></tr></tbody></table>",
                        "text/plain": "<IPython.core.display.HTML object>",
                    },
                )
            ],
        ),
        new_code_cell(
            "display(Markdown(md))",
            outputs=[
                new_output(
                    "display_data",
                    data={
                        "text/markdown": "| λ | val loss |\n|---|---|\n| 0.1 | 0.401 |\n| 1.0 | 0.655 |",
                        "text/plain": "<IPython.core.display.Markdown object>",
                    },
                )
            ],
        ),
        new_code_cell(
            "print(results)",
            outputs=[
                new_output(
                    "stream",
                    name="stdout",
                    text="Training summary\n| seed | return |\n|---|---|\n| 0 | 123.5 |\n| 1 | 130.25 |\ndone\n",
                )
            ],
        ),
        new_code_cell(
            "w = fit_ridge(X, y, 0.1)",
            outputs=[error_output("NotImplementedError", "q2_fit_ridge: solve the normal equations")],
        ),
        new_code_cell(
            "np.log(-1) / undefined_name", outputs=[error_output("NameError", "name 'undefined_name' is not defined")]
        ),
        new_code_cell(
            "SCAFFOLD_INPUT_SECRET = 1",
            metadata={"tags": ["remove-input"]},
            outputs=[new_output("stream", name="stdout", text="VISIBLE_OUTPUT_OF_REMOVE_INPUT\n")],
        ),
        new_code_cell(
            "print('x')",
            metadata={"tags": ["remove-output"]},
            outputs=[new_output("stream", name="stdout", text="HIDDEN_OUTPUT_SECRET\n")],
        ),
        new_markdown_cell(
            "**w1.** Why does a larger λ shrink the weights?",
            metadata={"labkit": {"question": "w1", "points": 2, "manual": True}},
        ),
        new_markdown_cell(
            "Because the penalty ANSWER_W1_TEXT grows with $\\|w\\|^2$.", metadata={"labkit": {"answer": "w1"}}
        ),
        new_markdown_cell(
            "**w2.** When does regularization hurt?",
            metadata={"labkit": {"question": "w2", "points": 1, "manual": True}},
        ),
        new_markdown_cell(
            "*Your answer here.* (Double-click this cell and write your answer.)", metadata={"labkit": {"answer": "w2"}}
        ),
    ]
    meta = {"lesson": "01_l2_regularization", "title": "Lesson 01 — L2 regularization"}
    if student:
        meta["student"] = student
    nb = new_notebook(
        cells=cells,
        metadata={"labkit": meta, "kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}},
    )
    for count, cell in enumerate(c for c in nb.cells if c.cell_type == "code"):
        cell.execution_count = count + 1  # as a kernel that ran every cell leaves them
    nb.cells[6].metadata["execution"] = {"iopub.status.idle": "2025-03-04T10:11:12.000Z"}
    return nb


VERDICTS = {
    "student": "al123",
    "lesson": "01_l2_regularization",
    "points": 2.0,
    "max_points": 5.0,
    "status": "graded",
    "checks": [
        {
            "exercise": "q1_l2_penalty",
            "points": 2.0,
            "max_points": 2.0,
            "status": "passed",
            "message": "All 3 checks passed.",
        },
        {
            "exercise": "q2_fit_ridge",
            "points": 0.0,
            "max_points": 3.0,
            "status": "not-implemented",
            "message": "fit_ridge still raises <NotImplementedError>.",
        },
    ],
    "cells": [{"index": 2, "problem": "PARAMS_PROBLEM: the parameters cell timed out"}],
}


def text_of(html: str) -> str:
    """Visible-ish text: tags stripped (enough to check order and presence)."""
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", html))


def chromium_dom(html_path) -> str:
    """The DOM after load, as headless Chromium has it (scripts, if any ran, changed it)."""
    browser = pdf_backend.find_chromium()
    proc = subprocess.run(
        [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-dev-shm-usage",
            "--dump-dom",
            html_path.resolve().as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    return proc.stdout


def colour_pixels(png_path, rgb=FIG_RGB, tol=40) -> int:
    """How many pixels of a PNG are close to ``rgb``."""
    from PIL import Image

    img = np.asarray(Image.open(png_path).convert("RGB")).astype(int)
    return int((np.abs(img - np.array(rgb)).max(axis=2) < tol).sum())


def ink_fraction(png_path) -> float:
    """Fraction of clearly non-white pixels (text, figures) of a PNG."""
    from PIL import Image

    img = np.asarray(Image.open(png_path).convert("L"))
    return float((img < 200).mean())


def is_figure_output(output) -> bool:
    """An image output, or an HTML one holding a video: the report numbers both as figures."""
    data = output.get("data", {})
    html_text = data.get("text/html", "")
    html_text = "".join(html_text) if isinstance(html_text, list) else html_text
    return output.get("output_type") in ("display_data", "execute_result") and (
        any(m in data for m in ("image/png", "image/jpeg", "image/svg+xml")) or "<video" in html_text
    )


def check_report_html(page: str, nb) -> None:
    """Reusable check of a rendered report against its notebook (also for real lessons): every
    cell tagged remove-cell is gone unless it raised, every exercise and question is framed,
    every image output is a numbered figure, and the page is self-contained."""
    images = 0
    for cell in nb.cells:
        tags = cell.get("metadata", {}).get("tags", [])
        raised = any(o.get("output_type") == "error" for o in cell.get("outputs", []))
        if "remove-cell" in tags and not raised:
            assert f'id="cell-id={cell.id}"' not in page, f"hidden cell {cell.id} is in the report"
            continue
        if "remove-output" not in tags:
            images += sum(is_figure_output(o) for o in cell.get("outputs", []))
        meta = cell.get("metadata", {}).get("labkit", {})
        if meta.get("exercise"):
            assert f"Exercise <code>{meta['exercise']}</code>" in page
        if meta.get("question"):
            assert f"Question <code>{meta['question']}</code>" in page
    assert page.count('<figure class="labkit-figure"') == images
    assert [int(n) for n in re.findall(r'<span class="labkit-fignum">Figure (\d+)</span>', page)] == list(
        range(1, images + 1)
    )
    assert "<script" not in page.lower() and "Content-Security-Policy" in page


def check_pdf(pdf_path, tmp_path, *, n_figures: int) -> list:
    """Reusable PDF check (also for real lessons): every page rendered by pdftoppm has ink; the
    PDF embeds ``n_figures`` figure images, none blank, on pages that render with ink; its text
    holds no TeX source; each video of the HTML next to it (``write_report`` puts it there)
    prints as colour frames on its page; every code and output line it prints appears whole in
    the PDF's text (nothing clipped at the page's edge). Returns the page PNGs, in order."""
    from PIL import Image
    from test_report_print import check_lines_whole, check_no_tex, check_video_pages, video_frames_in_html

    html_path = Path(pdf_path).with_suffix(".html")
    page_html = html_path.read_text(encoding="utf-8") if html_path.exists() else ""
    check_no_tex(pdf_path, page_html)
    check_video_pages(pdf_path, page_html, tmp_path)
    check_lines_whole(pdf_path, page_html)

    info = subprocess.run(["pdfinfo", str(pdf_path)], capture_output=True, text=True, check=True).stdout
    pages = int(re.search(r"^Pages:\s+(\d+)", info, re.M).group(1))
    subprocess.run(["pdftoppm", "-r", "60", "-png", str(pdf_path), str(tmp_path / "page")], check=True)
    pngs = sorted(tmp_path.glob("page-*.png"))
    assert len(pngs) == pages >= 1
    for png in pngs:
        assert ink_fraction(png) > 0.003, f"{png.name} is blank"
    listing = subprocess.run(
        ["pdfimages", "-list", str(pdf_path)], capture_output=True, text=True, check=True
    ).stdout.splitlines()[2:]
    figure_pages = [int(row.split()[0]) for row in listing if int(row.split()[3]) >= 100 and int(row.split()[4]) >= 100]
    assert len(figure_pages) == n_figures + video_frames_in_html(page_html), listing
    subprocess.run(["pdfimages", "-png", str(pdf_path), str(tmp_path / "img")], check=True)
    for img in tmp_path.glob("img-*.png"):
        pixels = np.asarray(Image.open(img).convert("L"))
        if min(pixels.shape) >= 100:
            assert pixels.std() > 5, f"{img.name}: a blank figure"
    for page in figure_pages:
        assert ink_fraction(pngs[page - 1]) > 0.02, f"page {page} holds a figure but shows little"
    return pngs


# ---------------------------------------------------------------- HTML content


@pytest.fixture(scope="module")
def html():
    return report.render_html(sample_notebook())


def test_report_matches_its_notebook(html):
    check_report_html(html, sample_notebook())


def test_title_block_from_metadata(html):
    assert "<title>Lesson 01 — L2 regularization</title>" in html
    head = html[html.index('<header class="labkit-title">') : html.index("</header>")]
    assert "Lesson 01 — L2 regularization" in head and "01_l2_regularization" in head
    assert "Ada Lovelace (al123)" in head and "2025-03-04" in head
    # the notebook's own "# Lesson 01 ..." line is replaced by the title block, not repeated
    assert text_of(html).count("Lesson 01 — L2 regularization") == 2  # <title> + title block


def test_missing_student_is_marked():
    page = report.render_html(sample_notebook(student=None), title="Custom title")
    assert "not filled in" in page and "Custom title" in page
    page = report.render_html(sample_notebook(student=None), verdicts=VERDICTS)
    assert "not filled in" not in page and "<dd>al123</dd>" in page


def test_scaffolding_hidden_but_tagged_outputs_kept(html):
    for secret in (
        "BEGIN SOLUTION",
        "END SOLUTION",
        "SETUP_VERSIONS",
        "labkit.setup",
        "EPOCHS = 300",
        "EPOCHS = 3",
        "CHECK_OUTPUT",
        "check(",
        "INSTRUCTOR_NOTE_SECRET",
        "SCAFFOLD_INPUT_SECRET",
        "HIDDEN_OUTPUT_SECRET",
    ):
        assert secret not in html, secret
    assert "VISIBLE_OUTPUT_OF_REMOVE_INPUT" in html  # remove-input keeps the output


def test_figures_numbered_with_plot_title_caption(html):
    assert html.count('<figure class="labkit-figure"') == 1
    cap = html[html.index("<figcaption>") : html.index("</figcaption>")]
    assert "Figure 1" in cap and "Validation loss by <math" in cap and "<mi>λ</mi>" in cap
    assert re.search(r'<img[^>]+src="data:image/png;base64,iVBOR', html)


def test_caption_falls_back_to_heading_and_metadata():
    nb = sample_notebook()
    fig = next(c for c in nb.cells if c.cell_type == "code" and "set_title" in c.source)
    fig.source = "plot_validation(results)"  # a helper: no title literal to read
    second = nbformat.from_dict(fig)
    second.id, second.metadata = "second-figure", {"labkit": {"caption": "Given caption"}}
    nb.cells.insert(nb.cells.index(fig) + 1, second)
    page = report.render_html(nb)
    caps = re.findall(r"<figcaption>(.*?)</figcaption>", page, re.S)
    assert len(caps) == 2
    assert "Figure 1" in caps[0] and "Validation loss against λ" in caps[0]
    assert "Figure 2" in caps[1] and "Given caption" in caps[1]


def test_tables_render_as_tables(html):
    body = html[html.index("<main>") :]
    assert "<th>train loss</th>" in body  # HTML output
    assert re.search(r"<th>val loss</th>", body)  # markdown output
    assert re.search(r"<th>return</th>.*<td>130.25</td>", body, re.S)  # printed pipe table
    assert "|---|" not in body and "Training summary" in body and "done" in body


def test_errors_and_unfinished_visible(html):
    assert html.count('class="labkit-error labkit-error--unfinished"') == 2  # hidden check cell + experiment
    assert "Unfinished exercise <code>q2_fit_ridge</code>" in html
    assert "still raises <code>NotImplementedError</code>" in html  # the stub itself
    assert (
        "NameError: name &#39;undefined_name&#39; is not defined" in html
        or "NameError: name 'undefined_name' is not defined" in html
    )
    attention = html[
        html.index('class="labkit-attention"') : html.index("</section>", html.index('class="labkit-attention"'))
    ]
    assert "NameError" in attention and "q2_fit_ridge" in attention and "w2" in attention


def test_cells_not_run_are_flagged():
    nb = sample_notebook()
    fig = next(c for c in nb.cells if c.cell_type == "code" and "set_title" in c.source)
    fig.outputs, fig.execution_count = [], None
    assert "1 code cell(s) were not run" in report.render_html(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    page = report.render_html(nb)
    assert "saved without outputs" in page and "this cell was not run" not in page
    assert "not run" not in report.render_html(sample_notebook())


def test_hidden_cell_errors_are_kept():
    nb = sample_notebook()
    nb.cells[1].outputs = [error_output("ModuleNotFoundError", "No module named 'mujoco'")]
    page = report.render_html(nb)
    assert "Error in the hidden setup cell" in page and "No module named" in page
    assert "labkit.setup" not in page  # its code stays hidden


def test_questions_show_answers_and_flag_unanswered(html):
    text = text_of(html)
    q1, a1 = text.index("Why does a larger λ shrink"), text.index("ANSWER_W1_TEXT")
    q2 = text.index("When does regularization hurt?")
    assert q1 < a1 < q2
    assert "Double-click this cell" not in html  # the placeholder is replaced by the flag
    assert "No answer given to <code>w2</code>" in html
    assert html.count('<span class="labkit-badge labkit-badge--unanswered">') == 2  # question head + attention


def test_answer_without_metadata_is_the_next_markdown_cell():
    nb = sample_notebook()
    for cell in nb.cells:
        cell.metadata.get("labkit", {}).pop("answer", None)
    nb.cells.pop()  # w2 now has no answer cell at all
    page = report.render_html(nb)
    assert "Answer to <code>w1</code>" in page and "ANSWER_W1_TEXT" in page
    assert "No answer given." in page


def test_math_is_typeset_without_mathjax(html):
    assert "MathJax" not in html and "$$" not in html
    assert (
        '<annotation encoding="application/x-tex">\\hat w = (X^\\top X + \\lambda I)^{-1} X^\\top y</annotation>'
        in html
    )
    assert html.count('<math display="block"') == 1
    assert html.count('<math display="inline"') == 3  # two in the text, one in a figure caption
    assert 'class="labkit-tex"' not in html  # nothing fell back to source


def test_self_contained_no_network(html):
    assert "<script" not in html.lower()
    assert "Content-Security-Policy" in html
    for url in re.findall(r'(?:src|href)="([^"]*)"', html):
        assert url.startswith(("data:", "#")), url
    assert "@import" not in html and "url(http" not in html


def test_show_code_false_folds_code():
    page = report.render_html(sample_notebook(), show_code=False)
    assert page.count('<details class="labkit-code">') >= 5
    assert "Code of <code>q1_l2_penalty</code>" in page
    assert 'details class="labkit-code" open' not in page


def test_verdicts_table_and_messages():
    page = report.render_html(sample_notebook(), verdicts=VERDICTS)
    table = page[
        page.index('class="labkit-verdicts"') : page.index("</section>", page.index('class="labkit-verdicts"'))
    ]
    assert "q1_l2_penalty" in table and "All 3 checks passed." in table and "2 / 5" in table
    assert "fit_ridge still raises &lt;NotImplementedError&gt;." in table  # escaped
    assert "graded as al123" in page
    # each message also next to its exercise cell
    cell = page[page.index("Exercise <code>q1_l2_penalty</code>") :]
    assert cell.index("All 3 checks passed.") < cell.index("Exercise <code>q2_fit_ridge</code>")
    # the grader's problem with a hidden cell is shown, with the cell, and listed
    assert page.count("PARAMS_PROBLEM") == 2 and "EPOCHS = 300" not in page


def test_student_scripts_do_not_run(tmp_path):
    nb = sample_notebook()
    nb.cells.append(
        new_code_cell(
            "display(HTML(evil))",
            outputs=[
                new_output(
                    "display_data",
                    data={
                        "text/html": "<div id='target'>SAFE</div>"
                        "<script>document.getElementById('target').textContent='PWN'+'ED'</script>"
                    },
                )
            ],
        )
    )
    out = tmp_path / "evil.html"
    out.write_text(report.render_html(nb), encoding="utf-8")
    if pdf_backend.find_chromium() is None:
        pytest.skip("no Chromium to load the page")
    dom = chromium_dom(out)
    assert "SAFE" in dom and "PWNED" not in dom


def test_plain_nbconvert_command_hides_tagged_cells(tmp_path):
    """The one-liner documented in docs/reports.md."""
    path = tmp_path / "nb.ipynb"
    nbformat.write(sample_notebook(), str(path))
    subprocess.run(
        [
            "jupyter",
            "nbconvert",
            "--to",
            "html",
            "--no-prompt",
            "--TagRemovePreprocessor.remove_cell_tags",
            "remove-cell",
            "--TagRemovePreprocessor.remove_input_tags",
            "remove-input",
            "--TagRemovePreprocessor.remove_all_outputs_tags",
            "remove-output",
            str(path),
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    page = (tmp_path / "nb.html").read_text()
    assert "SETUP_VERSIONS" not in page and "CHECK_OUTPUT" not in page and "HIDDEN_OUTPUT_SECRET" not in page
    assert "VISIBLE_OUTPUT_OF_REMOVE_INPUT" in page and "data:image/png;base64" in page


# ---------------------------------------------------------------- files, CLI, PDF, screenshot


def test_write_report_default_and_explicit_paths(tmp_path):
    path = tmp_path / "01_l2_regularization.ipynb"
    nbformat.write(sample_notebook(), str(path))
    before = path.read_bytes()
    assert report.write_report(path) == [tmp_path / "01_l2_regularization.html"]
    out = tmp_path / "sub" / "mine.html"
    assert report.write_report(path, out, show_code=False) == [out]
    assert '<details class="labkit-code">' in out.read_text()
    assert path.read_bytes() == before  # read, never executed or rewritten
    assert not list(tmp_path.glob("**/*.tmp"))


def test_main_without_pdf_backend_still_writes_html(tmp_path, monkeypatch, capsys):
    path = tmp_path / "nb.ipynb"
    nbformat.write(sample_notebook(), str(path))
    monkeypatch.setenv("LABKIT_CHROMIUM", str(tmp_path / "no-such-browser"))
    assert report.main([str(path), "--pdf", "-o", str(tmp_path / "r.html")]) == 1
    err = capsys.readouterr().err
    assert "apt-get install chromium" in err and "r.html" in err
    assert (tmp_path / "r.html").exists() and not (tmp_path / "r.pdf").exists()


def test_main_rejects_a_broken_notebook(tmp_path, capsys):
    bad = tmp_path / "bad.ipynb"
    bad.write_text("{ not json")
    assert report.main([str(bad)]) == 2
    assert "cannot read" in capsys.readouterr().err


@needs_chromium
@needs_poppler
def test_pdf_pages_show_the_figure(tmp_path):
    path = tmp_path / "01_l2_regularization.ipynb"
    nbformat.write(sample_notebook(), str(path))
    assert report.main([str(path), "-o", str(tmp_path / "out" / "report.pdf")]) == 0  # .pdf implies --pdf
    assert (tmp_path / "out" / "report.html").exists()
    pdf = tmp_path / "out" / "report.pdf"
    assert pdf.read_bytes()[:5] == b"%PDF-"
    pngs = check_pdf(pdf, tmp_path, n_figures=1)
    assert 2 <= len(pngs) <= 8  # A4 pages of this short notebook
    assert sum(colour_pixels(p) > 2000 for p in pngs) == 1  # the green bars, on one page


@needs_chromium
def test_screenshot_shows_title_and_figure(tmp_path):
    out = tmp_path / "r.html"
    out.write_text(report.render_html(sample_notebook()), encoding="utf-8")
    png = pdf_backend.screenshot(out, tmp_path / "shot.png", width=1100, height=2600)
    assert ink_fraction(png) > 0.01  # text rendered
    assert colour_pixels(png) > 5000  # the green bars of Figure 1 are on screen


def test_real_kernel_outputs(tmp_path, monkeypatch):
    """Execute a small notebook in a real kernel (inline PNG, display(HTML/Markdown), tqdm,
    tracebacks) and check the report of what the kernel really produced."""
    from nbclient import NotebookClient

    monkeypatch.delenv("MPLBACKEND", raising=False)  # another test's Agg would reach the kernel: no inline PNG

    cells = [
        new_markdown_cell("# Real run\n\n## Training curve"),
        new_code_cell(
            "import matplotlib.pyplot as plt\nfrom IPython.display import HTML, Markdown, display\n"
            "from tqdm.auto import tqdm\nfor _ in tqdm(range(3)):\n    pass\n"
            "fig, ax = plt.subplots()\nax.plot([3, 2, 1], color='#1a9933', lw=8)\n"
            "ax.set_title('Loss per epoch')\nplt.show()"
        ),
        new_code_cell(
            "display(HTML('<table><tr><th>epoch</th></tr><tr><td>7</td></tr></table>'))\n"
            "display(Markdown('| a | b |\\n|---|---|\\n| 1 | 2 |'))"
        ),
        new_code_cell(
            "def q1():\n    raise NotImplementedError('q1_demo: write it')\nq1()",
            metadata={"labkit": {"exercise": "q1_demo", "points": 1}},
        ),
        new_code_cell("1 / 0"),
    ]
    nb = new_notebook(
        cells=cells,
        metadata={
            "labkit": {"lesson": "01_l2_regularization", "title": "Real run"},
            "kernelspec": {"name": "python3", "display_name": "Python 3"},
        },
    )
    NotebookClient(
        nb, timeout=120, allow_errors=True, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    page = report.render_html(nb)
    check_report_html(page, nb)
    cap = re.findall(r"<figcaption>(.*?)</figcaption>", page, re.S)
    assert len(cap) == 1 and "Figure 1" in cap[0] and "Loss per epoch" in cap[0]
    assert "<th>epoch</th>" in page and "<th>a</th>" in page
    assert "Unfinished exercise <code>q1_demo</code>" in page and "ZeroDivisionError" in page
    assert "<script" not in page.lower()


def test_math_aliases_typeset_and_unknown_tex_shown_as_source():
    from labkit.report.mathml import math_html

    for tex in (
        r"\sum_{i\le k} \big(p(i)\big) \ge 0",
        r"\lVert w \rVert_2^2",
        r"\tfrac12 x",
        r"\begin{aligned} a &= b \\ c &= d \end{aligned}",
        r"\big\|x\big\| + \arg\max_a Q",
    ):
        assert "<math" in math_html(tex, display=True) and "labkit-tex" not in math_html(tex, display=True), tex
    shown = math_html(r"\frac{a}{b} + \notacommand{x}", display=True)
    assert "<math" not in shown and "labkit-tex" in shown and "\\notacommand{x}" in shown
