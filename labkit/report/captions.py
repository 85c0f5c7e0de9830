"""Text helpers for the report: figure captions from plotting code, headings, printed tables."""

from __future__ import annotations

import ast
import re

_TITLE_CALLS = {"suptitle": "figure", "set_title": "axes", "title": "axes"}
_HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.+?)\s*#*\s*$", re.M)
_PIPE_ROW = re.compile(r"^\s*\|.*\|\s*$")
_PIPE_RULE = re.compile(r"^\s*\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")


def _literal(node) -> str | None:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def plot_titles(source: str) -> tuple[list[str], list[str]]:
    """``(figure_titles, axes_titles)``: string literals passed to ``suptitle`` and to
    ``set_title`` / ``plt.title`` / any ``title=`` keyword, in source order.

    f-strings and variables are skipped: a caption must not guess at runtime values.
    """
    try:
        code = "\n".join("" if line.lstrip().startswith(("%", "!")) else line for line in source.splitlines())
        tree = ast.parse(code)
    except SyntaxError:
        return [], []
    found: list[tuple[int, int, str, str]] = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
        if name in _TITLE_CALLS and node.args and _literal(node.args[0]):
            found.append((node.lineno, node.col_offset, _TITLE_CALLS[name], _literal(node.args[0])))
        for kw in node.keywords:
            if kw.arg in ("title", "suptitle") and _literal(kw.value):
                kind = "figure" if kw.arg == "suptitle" else "axes"
                found.append((node.lineno, node.col_offset, kind, _literal(kw.value)))
    found.sort()
    return ([t for *_, k, t in found if k == "figure"], [t for *_, k, t in found if k == "axes"])


def captions_for(source: str, n_images: int, fallback: str) -> list[str]:
    """One caption per image output of a code cell: plot titles when they can be matched to the
    images, else the preceding heading (``fallback``, may be empty)."""
    figure_titles, axes_titles = plot_titles(source)
    for titles in (figure_titles, axes_titles):
        if titles and len(titles) == n_images:
            return [" ".join(t.split()) for t in titles]
    if n_images == 1 and (figure_titles or axes_titles):
        titles = figure_titles[:1] or axes_titles[:4]
        return ["; ".join(" ".join(t.split()) for t in titles)]
    return [fallback] * n_images


def last_heading(markdown: str) -> str | None:
    """The text of the last markdown heading in a cell, markup stripped, or None."""
    found = _HEADING.findall(markdown)
    if not found:
        return None
    text = found[-1][1]
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)  # links -> their text
    return re.sub(r"[*_`]", "", text).strip() or None


def split_title_heading(markdown: str) -> tuple[str | None, str]:
    """``(h1_text, rest)`` when the cell starts with a level-1 heading, else ``(None, markdown)``."""
    lines = markdown.lstrip("\n").split("\n")
    m = re.match(r"^#\s+(.+?)\s*#*\s*$", lines[0]) if lines else None
    if not m:
        return None, markdown
    return m.group(1).strip(), "\n".join(lines[1:]).lstrip("\n")


def split_pipe_tables(text: str) -> list[tuple[str, str]]:
    """Split printed text into ``("text", ...)`` and ``("table", ...)`` pieces, where a table is a
    GitHub-style pipe table (a header row, a ``|---|`` rule, rows), so printed training tables
    render as HTML tables. Returns ``[("text", text)]`` when there is none."""
    lines = text.split("\n")
    pieces: list[tuple[str, str]] = []
    buf: list[str] = []
    i = 0
    while i < len(lines):
        if (
            i + 1 < len(lines)
            and _PIPE_ROW.match(lines[i])
            and _PIPE_RULE.match(lines[i + 1])
            and lines[i].count("|") >= 2
        ):
            j = i + 2
            while j < len(lines) and _PIPE_ROW.match(lines[j]):
                j += 1
            if buf:
                pieces.append(("text", "\n".join(buf) + "\n"))
                buf = []
            pieces.append(("table", "\n".join(line.strip() for line in lines[i:j]) + "\n"))
            i = j
            continue
        buf.append(lines[i])
        i += 1
    rest = "\n".join(buf)
    if rest.strip():
        pieces.append(("text", rest))
    return pieces or [("text", text)]
