"""Long lines of ``<pre>`` blocks (code inputs, printed outputs, tracebacks) broken with a visible mark.

A browser prints a ``<pre>`` line wider than the page clipped at the box's edge, so a printed report
used to lose a third of its code. CSS cannot put a mark where it wraps a line, so the report breaks
lines itself: every line longer than ``COLUMNS`` characters is cut (at a space or punctuation when one
is near the end, else exactly at the width) and goes on in a ``<span class="labkit-cont">`` that
holds the newline, the line's own indentation and the mark ``↪``. The span is ``user-select: none``,
so text copied from the HTML is the original line; tests read a line back by dropping the span.
``COLUMNS`` fits an A4 page at the print CSS's code size (report.css); ``pre-wrap`` there is the
safety net for a wider font.
"""

from __future__ import annotations

import html
import re
import unicodedata

COLUMNS = 92
MARK = "↪"
CONT_CLASS = "labkit-cont"
_BREAK_AFTER = set(" ,;)]}")  # a cut after these reads naturally
_PRE = re.compile(r"(<pre\b[^>]*>)(.*?)(</pre>)", re.S | re.I)
_TOKEN = re.compile(r"<[^>]*>|&[#\w]+;|.", re.S)


def _width(ch: str) -> int:
    return 2 if unicodedata.east_asian_width(ch) in ("W", "F") else 1


def break_points(line: str, columns: int = COLUMNS) -> list[int]:
    """Indices of ``line`` (plain text) where a continuation starts; empty when the line fits.
    Each continuation is indented like the line and starts with the mark, so it holds less."""
    indent = len(line) - len(line.lstrip(" "))
    indent = indent if indent < columns // 2 else 0
    cuts, start, room = [], 0, columns
    while True:
        col, end = 0, None
        for i in range(start, len(line)):
            col += _width(line[i]) if line[i] != "\t" else 4
            if col > room:
                end = i
                break
        if end is None:
            return cuts
        soft = max((j + 1 for j in range(max(start + 1, end - 24), end) if line[j] in _BREAK_AFTER), default=None)
        start = soft if soft and soft > start else max(end, start + 1)
        cuts.append(start)
        room = columns - indent - 2  # the continuation's indentation and "↪ "


def _continuation(indent: int) -> str:
    return f'<span class="{CONT_CLASS}" aria-hidden="true">\n{" " * indent}{MARK} </span>'


def wrap_pre_html(inner: str, columns: int = COLUMNS) -> str:
    """The content of one ``<pre>`` (highlighting spans and entities kept) with its long lines broken."""
    tokens = _TOKEN.findall(inner)
    chars = [html.unescape(t) if not t.startswith("<") else None for t in tokens]
    out, line_start = [], 0
    while line_start <= len(tokens):
        try:
            line_end = chars.index("\n", line_start)
        except ValueError:
            line_end = len(tokens)
        positions = [k for k in range(line_start, line_end) if chars[k] is not None]
        text = "".join(chars[k] for k in positions)
        cuts = {positions[i] for i in break_points(text, columns)}
        indent = len(text) - len(text.lstrip(" "))
        indent = indent if indent < columns // 2 else 0
        for k in range(line_start, min(line_end + 1, len(tokens))):
            if k in cuts:
                out.append(_continuation(indent))
            out.append(tokens[k])
        line_start = line_end + 1
    return "".join(out)


def wrap_pre_blocks(page: str, columns: int = COLUMNS) -> str:
    """Every ``<pre>`` of an HTML page with its long lines broken (see the module docstring)."""
    body = re.search(r"<body\b", page, re.I)  # the head's styles may mention a pre block
    start = body.start() if body else 0
    return page[:start] + _PRE.sub(lambda m: m.group(1) + wrap_pre_html(m.group(2), columns) + m.group(3), page[start:])
