"""Reports on paper: every lesson equation typeset (no TeX source in the HTML or the PDF text),
videos and animations printed as a poster frame plus a filmstrip.

The PDF checks here (``check_no_tex``, ``check_video_pages``) also run on every executed lesson
solution: ``test_report.check_pdf`` calls them, and tests/test_lessons.py calls it on the
solution it has just graded (so the lessons are executed once, in grading mode).
"""

from __future__ import annotations

import base64
import html
import io
import os
import re
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import nbformat
import numpy as np
import pytest
from conftest import REPO
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook, new_output
from PIL import Image
from test_report import check_pdf, colour_pixels, needs_chromium, needs_poppler

from labkit import contract
from labkit.report import pdf as pdf_backend
from labkit.report import render_html, write_report
from labkit.report.video import STRIP_FRAMES
from labkit.report.wrap import CONT_CLASS, MARK

# TeX source as it would leak into a page: a command (\frac, \underbrace, \begin), $$, or a
# $...$ piece holding TeX syntax. Python code in the lessons has none of these (checked below).
TEX_SOURCE = re.compile(r"\\[A-Za-z]{2,}|\$\$|\$[^$\n]{0,80}[\\^_{}][^$\n]{0,80}\$")
SQUARE_RGB = (200, 40, 40)  # the synthetic clip's moving square


def tex_in_text(text: str) -> list[str]:
    """Every piece of TeX source in ``text``, with a little context."""
    return [text[max(0, m.start() - 30) : m.end() + 30] for m in TEX_SOURCE.finditer(text)]


def pdf_pages_text(pdf_path) -> list[str]:
    """The text of each page of a PDF (pdftotext; pages end in form feeds)."""
    text = subprocess.run(
        ["pdftotext", "-enc", "UTF-8", str(pdf_path), "-"], capture_output=True, text=True, check=True
    ).stdout
    return text.split("\f")


def visible_html_text(page: str) -> str:
    """What a reader of the HTML sees: no style, no MathML annotations (browsers hide them), no tags."""
    page = re.sub(r"<(style|annotation)\b[^>]*>.*?</\1>", " ", page, flags=re.S)
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", page))


def code_text(page: str) -> str:
    """The text of the HTML report's code blocks (``<pre>``: cell inputs, printed outputs)."""
    import html

    page = re.sub(rf'<span class="{CONT_CLASS}"[^>]*>.*?</span>', "", page, flags=re.S)  # wrapped lines whole
    return "\n".join(
        html.unescape(re.sub(r"<[^>]+>", "", m)) for m in re.findall(r"<pre\b[^>]*>(.*?)</pre>", page, re.S)
    )


def check_no_tex(pdf_path, page: str = "") -> None:
    """No TeX command, ``$$`` or ``$..TeX..$`` in the PDF's text, except TeX that the code cells
    of the HTML report ``page`` hold verbatim (a plot title's ``$\\lambda$`` is code, not math)."""
    code = {m.group(0) for m in TEX_SOURCE.finditer(code_text(page))}
    leaks = [m.group(0) for m in TEX_SOURCE.finditer("\n".join(pdf_pages_text(pdf_path)))]
    leaks = [leak for leak in leaks if not any(leak in c or c in leak for c in code)]
    assert not leaks, f"{Path(pdf_path).name}: TeX source in the PDF text: {leaks[:5]}"


def video_frames_in_html(page: str) -> int:
    """How many print images (poster + filmstrip frames) the HTML report gives its videos."""
    return len(re.findall(r'<img\b[^>]*\bclass="labkit-video-frame', page))


def check_video_pages(pdf_path, page: str, tmp_path) -> None:
    """Each video of the HTML report prints on one page as colour images: a poster and
    ``STRIP_FRAMES`` frames that are neither blank nor black, and that change over the clip."""
    n_videos = len(re.findall(r'<div\b[^>]*\bclass="labkit-video-print"', page))
    assert "could not be decoded for print" not in page
    assert n_videos == len(re.findall(r"<video\b", page)), "a video of the report has no print frames"
    if not n_videos:
        return
    pages = [i + 1 for i, text in enumerate(pdf_pages_text(pdf_path)) if "frames evenly spaced" in text]
    assert len(pages) == n_videos, f"video notes on pages {pages}, {n_videos} video(s) in the report"
    listing = subprocess.run(
        ["pdfimages", "-list", str(pdf_path)], capture_output=True, text=True, check=True
    ).stdout.splitlines()[2:]
    for number in pages:
        rows = [r.split() for r in listing if int(r.split()[0]) == number]
        colour = [r for r in rows if int(r[6]) == 3 and int(r[3]) >= 100 and int(r[4]) >= 100]
        assert len(colour) >= STRIP_FRAMES + 1, f"page {number}: {rows}"
        prefix = tmp_path / f"video-p{number}"
        subprocess.run(
            ["pdfimages", "-f", str(number), "-l", str(number), "-png", str(pdf_path), str(prefix)], check=True
        )
        frames = [
            np.asarray(Image.open(p).convert("RGB")).astype(int) for p in sorted(tmp_path.glob(f"{prefix.name}-*.png"))
        ]
        frames = [f for f in frames if min(f.shape[:2]) >= 100]
        for k, f in enumerate(frames):
            saturated = ((f.max(axis=2) - f.min(axis=2)) > 60).mean()
            assert saturated > 0.003, f"page {number} image {k}: no colour ({saturated:.4f})"
            assert (f.max(axis=2) < 20).mean() < 0.6, f"page {number} image {k}: a black box"
        assert np.abs(frames[1] - frames[-1]).mean() > 1.0, "the filmstrip's frames are all the same"


# ---------------------------------------------------------------- every line whole on paper


class _PrintedPre(HTMLParser):
    """The text of each ``<pre>`` a printed page shows: not inside a closed ``<details>`` (beyond its
    summary), nor a style, a MathML annotation or a ``labkit-cont`` span (labkit.report.wrap's line
    continuation, dropped so that each line reads back as the notebook has it)."""

    VOID = {"br", "img", "meta", "link", "input", "hr", "source", "wbr", "area", "col", "embed", "track"}

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack: list[tuple[str, bool, bool]] = []  # (tag, hides its content, is a closed <details>)
        self.blocks: list[str] = []
        self.current: list[str] | None = None

    def hidden(self) -> bool:
        return any(h for _, h, _ in self.stack)

    def handle_starttag(self, tag, attrs):
        if tag in self.VOID:
            return
        a = dict(attrs)
        hides = tag in ("style", "script", "annotation", "template") or CONT_CLASS in (a.get("class") or "").split()
        if self.stack and self.stack[-1][2] and tag != "summary":
            hides = True  # what a closed <details> holds besides its summary is not printed
        self.stack.append((tag, hides, tag == "details" and "open" not in a))
        if tag == "pre" and not self.hidden():
            self.current = []

    def handle_endtag(self, tag):
        if tag not in (t for t, _, _ in self.stack):
            return
        while self.stack:
            name, _, _ = self.stack.pop()
            if name == "pre" and self.current is not None and not self.hidden():
                self.blocks.append("".join(self.current))
                self.current = None
            if name == tag:
                return

    def handle_data(self, data):
        if self.current is not None and not self.hidden():
            self.current.append(data)


def printed_lines(page: str) -> list[str]:
    """Every non-blank line of the code and text blocks (``<pre>``) the HTML report prints."""
    parser = _PrintedPre()
    parser.feed(page)
    return [line for block in parser.blocks for line in block.split("\n") if line.strip()]


def squeezed(text: str) -> str:
    """Text with the continuation mark and all whitespace gone: a wrapped line reads back whole."""
    return re.sub(r"\s+", "", text.replace(MARK, ""))


def lines_missing(pdf_path, page: str) -> tuple[list[str], list[str]]:
    """(the lines ``page`` prints, those that do not appear whole in the PDF's text). The text is
    read with ``pdftotext -layout``: line by line as printed (the default mode moves a trailing
    comment after a long gap into a column of its own)."""
    text = squeezed(
        subprocess.run(
            ["pdftotext", "-layout", "-enc", "UTF-8", str(pdf_path), "-"], capture_output=True, text=True, check=True
        ).stdout
    )
    lines = printed_lines(page)
    return lines, [line for line in lines if squeezed(line) not in text]


def check_lines_whole(pdf_path, page: str) -> int:
    """Every code and output line of the HTML report ``page`` appears whole in the PDF (wrapped
    lines joined); returns how many lines were checked."""
    lines, missing = lines_missing(pdf_path, page)
    assert not missing, (
        f"{Path(pdf_path).name}: {len(missing)} of {len(lines)} printed code/output lines are "
        f"not whole in the PDF, e.g. {[m[:120] for m in missing[:4]]}"
    )
    return len(lines)


# ---------------------------------------------------------------- every lesson's equations


def lesson_notebooks() -> list[Path]:
    return [
        p
        for folder in ("solutions", "lessons")
        for s in contract.LESSONS
        if (p := REPO / folder / f"{s}.ipynb").exists()
    ]


@pytest.mark.parametrize("path", lesson_notebooks(), ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_lesson_equation_typesets(path):
    """The lesson's markdown as the report renders it: every formula MathML, none as source,
    every ``\\tag`` an equation number (outputs are checked on the executed PDFs)."""
    nb = nbformat.read(str(path), as_version=4)
    markdown = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    page = render_html(nb)
    assert 'class="labkit-tex"' not in page
    assert not tex_in_text(visible_html_text(page)), tex_in_text(visible_html_text(page))[:5]
    assert page.count('<span class="labkit-eqno">') == len(re.findall(r"\\tag\s*\{", markdown))
    assert page.count("<math ") >= markdown.count("$") // 4  # a formula per pair of $, at least


def test_lesson_code_has_no_tex_lookalikes():
    """The PDF check's pattern must not fire on code: no lesson's code cell matches it."""
    for path in lesson_notebooks():
        nb = nbformat.read(str(path), as_version=4)
        for cell in nb.cells:
            if cell.cell_type == "code":
                assert not tex_in_text(cell.source), (path.name, tex_in_text(cell.source))


# ---------------------------------------------------------------- print: math and video


def clip_html(n_frames: int = 50, fps: float = 25.0) -> str:
    """lesson 02's video output (labkit.humanoid.plots.video_html), of a square moving right."""
    from labkit.humanoid.sim import save_video

    frames = []
    for k in range(n_frames):
        f = np.full((120, 160, 3), 235, np.uint8)
        f[40:80, 10 + 2 * k : 50 + 2 * k] = SQUARE_RGB
        frames.append(f)
    with tempfile.TemporaryDirectory() as tmp:
        data = base64.b64encode(Path(save_video(frames, os.path.join(tmp, "c.mp4"), fps)).read_bytes()).decode()
    return (
        f'<video width="480" controls loop autoplay muted>'
        f'<source src="data:video/mp4;base64,{data}" type="video/mp4"></video>'
    )


def lesson_formulas() -> list[str]:
    """The lessons' display equations that plain mathtext could not typeset (\\underbrace, \\tag,
    \\mathbb, \\Big, cases), as written in the notebooks."""
    found = []
    for path in lesson_notebooks()[:4]:
        nb = nbformat.read(str(path), as_version=4)
        for cell in nb.cells:
            if cell.cell_type == "markdown":
                found += [
                    m
                    for m in re.findall(r"\$\$(.+?)\$\$", cell.source, re.S)
                    if re.search(r"\\(underbrace|tag|mathbb|Big|begin\{cases)", m)
                ]
    return found


def video_notebook(extra_md: str = "") -> nbformat.NotebookNode:
    formulas = "\n\n".join(f"$${f}$$" for f in lesson_formulas())
    return new_notebook(
        cells=[
            new_markdown_cell(f"# Walking\n\n## The equations\n\n{formulas}\n\n{extra_md}"),
            new_markdown_cell("## 4. Does the learned gait walk?"),
            new_code_cell(
                "video_html(clip.frames, fps=25)",
                execution_count=1,
                outputs=[
                    new_output(
                        "execute_result",
                        execution_count=1,
                        data={"text/html": clip_html(), "text/plain": "<IPython.core.display.HTML object>"},
                    )
                ],
            ),
        ],
        metadata={"labkit": {"lesson": "02_imitation_walking", "title": "Walking", "student": "Ada"}},
    )


def test_video_keeps_its_player_and_gets_a_filmstrip():
    nb = video_notebook()
    page = render_html(nb)
    assert len(lesson_formulas()) >= 7  # lesson 01's three numbered equations, lesson 03's four
    screen = page[page.index('<div class="labkit-video-screen">') : page.index('class="labkit-video-print"')]
    assert "<video" in screen and 'poster="data:image/jpeg;base64,' in screen and "controls" in screen
    assert video_frames_in_html(page) == STRIP_FRAMES + 1
    times = [float(t) for t in re.findall(r"<figcaption>t = ([\d.]+) s</figcaption>", page)]
    assert times[0] == 0.0 and times[-1] == pytest.approx(49 / 25) and times == sorted(times)
    assert '<span class="labkit-fignum">Figure 1</span>: 4. Does the learned gait walk?' in page
    assert "media-src data:" in page  # the CSP lets the embedded clip play on screen


def test_feedback_page_has_the_same_math_and_filmstrip():
    """The grader's feedback page is render_html with verdicts: equations and video as in the report."""
    verdicts = {"student": "s1", "points": 0.0, "max_points": 1.0, "status": "graded", "checks": []}
    page = render_html(video_notebook(), verdicts=verdicts)
    assert "Grader feedback" in page and 'class="labkit-tex"' not in page
    assert not tex_in_text(visible_html_text(page))
    assert page.count('<span class="labkit-eqno">') == sum("\\tag" in f for f in lesson_formulas()) >= 7
    assert video_frames_in_html(page) == STRIP_FRAMES + 1


def test_animated_gif_and_undecodable_video():
    frames = [Image.new("RGB", (120, 90), (20 * k, 120, 200)) for k in range(12)]
    buf = io.BytesIO()
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=50, loop=0)
    gif = base64.b64encode(buf.getvalue()).decode()
    broken = '<video controls><source src="data:video/mp4;base64,AAAAbm90IGEgdmlkZW8=" type="video/mp4"></video>'
    nb = new_notebook(
        cells=[
            new_code_cell(
                "show()",
                execution_count=1,
                outputs=[
                    new_output("display_data", data={"text/html": f'<img src="data:image/gif;base64,{gif}">'}),
                    new_output("display_data", data={"text/html": broken}),
                ],
            )
        ]
    )
    page = render_html(nb)
    assert video_frames_in_html(page) == STRIP_FRAMES + 1  # the GIF's
    assert re.findall(r"<figcaption>t = ([\d.]+) s</figcaption>", page)[-1] == "0.55"
    assert "The video could not be decoded for print" in page and page.count("<video") == 1
    assert page.count('<figure class="labkit-figure"') == 2


@needs_chromium
@needs_poppler
def test_pdf_has_typeset_math_and_video_frames(tmp_path):
    path = tmp_path / "02_imitation_walking.ipynb"
    nbformat.write(video_notebook(), str(path))
    pdf = [p for p in write_report(path, pdf=True) if p.suffix == ".pdf"][0]
    pngs = check_pdf(pdf, tmp_path, n_figures=0)  # no TeX in the text; the video's page has colour frames
    text = "\n".join(pdf_pages_text(pdf))
    for number in ("(1)", "(2)", "(3)", "(4)"):
        assert number in text  # \tag numbers
    assert "𝔼" in text and "t = 0.00 s" in text and "t = 1.96 s" in text
    # the player's black box is not printed, the nine red squares are
    assert all((np.asarray(Image.open(p).convert("L")) < 15).mean() < 0.01 for p in pngs)
    assert sum(colour_pixels(p, SQUARE_RGB) for p in pngs) > 9 * 200
    shot = pdf_backend.screenshot(pdf.with_suffix(".html"), tmp_path / "screen.png", width=1000, height=2400)
    assert colour_pixels(shot, SQUARE_RGB) > 200  # on screen: the player, showing its poster frame


@needs_chromium
@needs_poppler
def test_tex_check_catches_source_left_in_the_pdf(tmp_path):
    """The check can fail: a command no converter knows prints as source, and is found."""
    path = tmp_path / "leak.ipynb"
    nbformat.write(video_notebook(extra_md="$$\\frac{a}{b} + \\notacommand{x}$$"), str(path))
    pdf = [p for p in write_report(path, pdf=True) if p.suffix == ".pdf"][0]
    with pytest.raises(AssertionError, match="notacommand"):
        check_no_tex(pdf)


# ---------------------------------------------------------------- long lines, wide tables and images

LONG_CODE = "result = train_everything(" + ", ".join(f"param_{i}={i / 7:.4f}" for i in range(16)) + ")  # LONG_CODE_END"
LONG_OUTPUT = " ".join(f"{x:.6f}" for x in np.linspace(0, 1, 30)) + " LONG_OUTPUT_END"
WIDE_COLUMNS = 18
BAND_RGB = (30, 60, 220)  # the wide image's right-hand band: printed only if the image fits the page


def wide_png() -> str:
    """A 2400 × 240 image, grey with a blue band at its right end."""
    img = np.full((240, 2400, 3), 225, np.uint8)
    img[:, 2160:] = BAND_RGB
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG")
    return base64.b64encode(buf.getvalue()).decode()


def wide_notebook() -> nbformat.NotebookNode:
    """Long code lines (one indented), a long printed line, a traceback with a long line, a table of
    WIDE_COLUMNS numbers and an image wider than the page."""
    header = "".join(f"<th>col_{c}</th>" for c in range(WIDE_COLUMNS))
    rows = "".join(
        "<tr>" + "".join(f"<td>{r}{c:02d}.{r * c:04d}</td>" for c in range(WIDE_COLUMNS)) + "</tr>" for r in range(1, 4)
    )
    tb = [
        "Traceback (most recent call last)",
        '  File "x.py", line 1, in <module>',
        "    " + LONG_CODE,
        "ValueError: " + "the value was far too long " * 6 + "TRACEBACK_END",
    ]
    code = (
        f"{LONG_CODE}\nfor k in range(3):\n    if k:\n        print({LONG_CODE.split('(', 1)[1].rsplit(')', 1)[0]!r})"
    )
    return new_notebook(
        cells=[
            new_markdown_cell("# Wide things\n\n## Long lines"),
            new_code_cell(
                code,
                execution_count=1,
                outputs=[new_output("stream", name="stdout", text=LONG_OUTPUT + "\nshort line\n")],
            ),
            new_code_cell(
                "raise ValueError(...)",
                execution_count=2,
                outputs=[new_output("error", ename="ValueError", evalue="far too long", traceback=tb)],
            ),
            new_code_cell(
                "display(HTML(table))",
                execution_count=3,
                outputs=[
                    new_output(
                        "display_data",
                        data={
                            "text/html": f"<table><thead><tr>{header}</tr></thead><tbody>{rows}</tbody></table>",
                            "text/plain": "<table>",
                        },
                    )
                ],
            ),
            new_markdown_cell("## A wide image"),
            new_code_cell(
                "plt.show()",
                execution_count=4,
                outputs=[new_output("display_data", data={"image/png": wide_png(), "text/plain": "<Figure>"})],
            ),
        ],
        metadata={"labkit": {"lesson": "01_l2_regularization", "title": "Wide things", "student": "Ada"}},
    )


def test_long_lines_break_with_a_mark():
    """Every line of every <pre> holds at most wrap.COLUMNS characters, continuations start with the
    mark, and the lines read back (marks dropped) are the notebook's own."""
    from labkit.report.wrap import COLUMNS

    nb = wide_notebook()
    page = render_html(nb)
    shown = [html.unescape(re.sub(r"<[^>]+>", "", m)) for m in re.findall(r"<pre\b[^>]*>(.*?)</pre>", page, re.S)]
    shown_lines = [line for block in shown for line in block.split("\n")]
    assert max(len(line) for line in shown_lines) <= COLUMNS
    assert sum(line.lstrip().startswith(MARK) for line in shown_lines) >= 8
    printed = printed_lines(page)
    for line in nb.cells[1].source.splitlines() + [LONG_OUTPUT, "    " + LONG_CODE]:
        assert line in printed, line
    indented = next(line for line in shown_lines if line.startswith("        print("))
    following = shown_lines[shown_lines.index(indented) + 1]
    assert following.startswith(" " * 8 + MARK + " ")  # a continuation keeps the line's indentation


def test_wrap_keeps_highlighting_and_entities():
    from labkit.report.wrap import break_points, wrap_pre_html

    inner = '<span class="n">x</span> = ' + " + ".join(f'<span class="s">"a&amp;b{i}"</span>' for i in range(12))
    wrapped = wrap_pre_html(inner, columns=30)
    assert re.sub(rf'<span class="{CONT_CLASS}"[^>]*>.*?</span>', "", wrapped, flags=re.S) == inner
    assert (
        "&amp;" in wrapped
        and wrapped.count(f'class="{CONT_CLASS}"')
        == len(break_points(html.unescape(re.sub(r"<[^>]+>", "", inner)), 30))
        >= 3
    )
    assert break_points("short", 30) == [] and break_points("x" * 70, 30) == [30, 58]  # hard cuts, 28 after the mark


def pdf_words(pdf_path) -> list[tuple[int, float, float, str]]:
    """(page, xMax, page width, word) of every word pdftotext finds, with its bounding box."""
    out = subprocess.run(["pdftotext", "-bbox", str(pdf_path), "-"], capture_output=True, text=True, check=True).stdout
    words, page, width = [], 0, 0.0
    for line in out.splitlines():
        if m := re.search(r'<page width="([\d.]+)"', line):
            page, width = page + 1, float(m.group(1))
        elif m := re.search(r'<word xMin="[\d.]+" yMin="[\d.]+" xMax="([\d.]+)" yMax="[\d.]+">(.*)</word>', line):
            words.append((page, float(m.group(1)), width, html.unescape(m.group(2))))
    return words


@needs_chromium
@needs_poppler
@pytest.mark.parametrize("feedback", [False, True], ids=["report", "feedback"])
def test_pdf_prints_every_line_and_fits_wide_outputs(tmp_path, feedback):
    """The PDF of the report (and of the grader's feedback page) holds every code and output line
    whole, the mark where a line goes on, every cell of the wide table, and the wide image's far end;
    no word lies past the right margin."""
    nb = wide_notebook()
    html_path = tmp_path / "wide.html"
    verdicts = {"student": "s1", "points": 0.0, "max_points": 1.0, "status": "graded", "checks": []}
    html_path.write_text(render_html(nb, verdicts=verdicts if feedback else None), encoding="utf-8")
    pdf = pdf_backend.html_to_pdf(html_path, tmp_path / "wide.pdf")
    pngs = check_pdf(pdf, tmp_path, n_figures=1)  # includes check_lines_whole
    page = html_path.read_text(encoding="utf-8")
    assert {LONG_CODE, LONG_OUTPUT, "    " + LONG_CODE} <= set(printed_lines(page))
    assert "TRACEBACK_END" in page and check_lines_whole(pdf, page) >= 10
    layout = subprocess.run(["pdftotext", "-layout", str(pdf), "-"], capture_output=True, text=True).stdout
    assert layout.count(MARK) >= 8
    raw = squeezed(subprocess.run(["pdftotext", "-raw", str(pdf), "-"], capture_output=True, text=True).stdout)
    cells = [f"{r}{c:02d}.{r * c:04d}" for r in range(1, 4) for c in range(WIDE_COLUMNS)]
    assert [c for c in cells if c not in raw] == [] and f"col_{WIDE_COLUMNS - 1}" in raw
    words = pdf_words(pdf)
    margin = 14 / 25.4 * 72  # the @page margin, in PDF points
    beyond = [w for w in words if w[1] > w[2] - margin / 2]
    assert words and not beyond, beyond[:5]
    assert sum(colour_pixels(p, BAND_RGB) for p in pngs) > 300  # the image's right end is on paper


@needs_chromium
@needs_poppler
def test_line_check_catches_clipped_code(tmp_path):
    """The check can fail: the same page printed the way reports used to be (no breaks, lines
    clipped at the box's edge) loses lines, and the check names them."""
    page = render_html(wide_notebook())
    page = re.sub(rf'<span class="{CONT_CLASS}"[^>]*>.*?</span>', "", page, flags=re.S)
    page = page.replace(
        "</head>", "<style>pre { white-space: pre !important; overflow: hidden !important; }</style></head>"
    )
    html_path = tmp_path / "clipped.html"
    html_path.write_text(page, encoding="utf-8")
    pdf = pdf_backend.html_to_pdf(html_path, tmp_path / "clipped.pdf")
    lines, missing = lines_missing(pdf, page)
    assert LONG_CODE in missing and LONG_OUTPUT in missing and "short line" not in missing
    with pytest.raises(AssertionError, match="not whole in the PDF"):
        check_lines_whole(pdf, page)
