"""TeX math in markdown -> inline SVG images, so reports typeset equations with no network.

nbconvert's HTML leaves ``$...$`` for MathJax, which loads from a CDN: offline (and in the
headless-Chromium PDF) the reader would see raw TeX. We typeset with matplotlib's mathtext
instead (already a course dependency): each formula becomes an ``<img>`` with an SVG data URI
and the TeX source as ``alt``. What mathtext cannot parse (e.g. ``aligned`` environments) is
shown as the TeX source in a ``<code>`` span: readable, never dropped.
"""
from __future__ import annotations

import base64
import functools
import html
import io
import re
import threading

import matplotlib
from matplotlib import figure, mathtext
from matplotlib.font_manager import FontProperties
from nbconvert.filters.markdown_mistune import IPythonRenderer

BODY_PT = 11.5  # inline formulas match the body text size
DISPLAY_PT = 13.0  # display formulas a little larger, like LaTeX's \[ \]
_RC_LOCK = threading.Lock()  # rc_context changes global rcParams: one formula at a time

# Common TeX that mathtext spells differently (it has no \lVert, \tfrac, ...).
_REWRITES = [
    (re.compile(r"\\[lr]?Vert(?![a-zA-Z])"), r"\\|"),
    (re.compile(r"\\[lr]vert(?![a-zA-Z])"), "|"),
    (re.compile(r"\\[td]frac(?![a-zA-Z])"), r"\\frac"),
    (re.compile(r"\\frac\s*(\d)\s*(\d)"), r"\\frac{\1}{\2}"),  # \frac12 needs braces in mathtext
    (re.compile(r"\\(?:big|Big|bigg|Bigg)[lr]?(?![a-zA-Z])"), ""),
    (re.compile(r"\\mid(?![a-zA-Z])"), "|"),
    (re.compile(r"\\(?:displaystyle|textstyle|nonumber|notag)(?![a-zA-Z])"), ""),
    (re.compile(r"\\bm\{"), r"\\boldsymbol{"),
    (re.compile(r"\\intercal(?![a-zA-Z])"), r"\\top"),
    (re.compile(r"\\coloneqq(?![a-zA-Z])"), ":="),
    (re.compile(r"\\(?:no)?limits(?![a-zA-Z])"), ""),
    (re.compile(r"\\bmod(?![a-zA-Z])"), r"\\ \\mathrm{mod}\\ "),
]
# short aliases mathtext lacks -> the names it knows
_ALIASES = {"le": "leq", "ge": "geq", "gets": "leftarrow", "iff": "Leftrightarrow", "implies": "Rightarrow",
            "land": "wedge", "lor": "vee", "lnot": "neg"}
_REWRITES.append((re.compile(r"\\(" + "|".join(_ALIASES) + r")(?![a-zA-Z])"),
                  lambda m: "\\" + _ALIASES[m.group(1)]))


def _normalise(tex: str) -> str:
    tex = " ".join(tex.split())  # mathtext is single-line
    for pattern, repl in _REWRITES:
        tex = pattern.sub(repl, tex)
    return tex.strip()


@functools.lru_cache(maxsize=2048)
def tex_to_svg(tex: str, size_pt: float = BODY_PT) -> tuple[str, float] | None:
    """``(svg_text, depth_pt)`` for one formula, or None when mathtext cannot parse it."""
    expr = _normalise(tex)
    if not expr:
        return None
    prop = FontProperties(size=size_pt)
    with _RC_LOCK, matplotlib.rc_context({"mathtext.fontset": "cm", "svg.fonttype": "path", "svg.hashsalt": "labkit"}):
        try:
            width, height, depth, _, _ = mathtext.MathTextParser("path").parse(f"${expr}$", dpi=72, prop=prop)
            fig = figure.Figure(figsize=(max(width, 1) / 72.0, max(height, 1) / 72.0))
            fig.text(0, depth / max(height, 1), f"${expr}$", fontproperties=prop)
            buf = io.StringIO()
            fig.savefig(buf, format="svg", transparent=True, metadata={"Date": None})
        except (ValueError, RuntimeError):  # mathtext's ParseFatalException is a ValueError
            return None
    return buf.getvalue(), depth


def math_html(tex: str, display: bool) -> str:
    """The HTML for one formula: an SVG ``<img>``, or the escaped TeX when it can't be typeset."""
    got = tex_to_svg(tex, DISPLAY_PT if display else BODY_PT)
    alt = html.escape(tex.strip(), quote=True)
    if got is None:
        delim = "$$" if display else "$"
        code = f'<code class="labkit-tex" title="formula shown as TeX">{delim}{alt}{delim}</code>'
        return f'<span class="labkit-math-display">{code}</span>' if display else code
    svg, depth = got
    uri = "data:image/svg+xml;base64," + base64.b64encode(svg.encode()).decode()
    if display:
        # a <span> (display:block in CSS): mistune wraps display math in <p>, where <div> is invalid
        return f'<span class="labkit-math-display"><img class="labkit-math" alt="{alt}" src="{uri}"></span>'
    return f'<img class="labkit-math" alt="{alt}" src="{uri}" style="vertical-align:-{depth:.2f}pt">'


class SvgMathRenderer(IPythonRenderer):
    """nbconvert's markdown renderer with math typeset to SVG instead of left for MathJax."""

    def block_math(self, body: str) -> str:
        return math_html(body, display=True)

    def inline_math(self, body: str) -> str:
        return math_html(body, display=False)

    def latex_environment(self, name: str, body: str) -> str:
        # equation/equation*/align-with-one-line typeset; others fall back to the TeX source
        if name.rstrip("*") in ("equation", "displaymath", "math"):
            return math_html(body, display=True)
        return math_html(f"\\begin{{{name}}}{body}\\end{{{name}}}", display=True)


_INLINE = re.compile(r"(?<![\\$])\$(.+?)(?<![\\$])\$")


def caption_html(text: str) -> str:
    """Escaped caption text with its ``$...$`` pieces typeset (plot titles often hold math)."""
    out, last = [], 0
    for m in _INLINE.finditer(text or ""):
        out += [html.escape(text[last:m.start()]), math_html(m.group(1), display=False)]
        last = m.end()
    out.append(html.escape((text or "")[last:]))
    return "".join(out)
