"""TeX math in markdown -> MathML, so reports typeset equations with no network and no script.

nbconvert's HTML leaves ``$...$`` for MathJax, which loads from a CDN: offline (and in the
headless-Chromium PDF) the reader would see raw TeX. We convert at export time with
``latex2mathml`` (pure Python) and let the browser lay the MathML out natively (Chromium,
Firefox and Safari do; MathML Core). Each formula keeps its TeX as an ``application/x-tex``
annotation, which browsers do not display. What the converter cannot handle (it raises, or a
TeX command survives into the output) is shown as the TeX source in a ``<code>`` span:
readable, never dropped. docs/reports.md says why this engine (coverage and time, measured).

Fixes on top of the converter, each for something the lessons write:

* ``\\tag{n}`` becomes a right-aligned equation number beside the formula (as in LaTeX);
* ``mathvariant`` (``\\mathbb``, ``\\mathcal``, ``\\mathbf``, ...) becomes the Unicode
  mathematical letters: Chromium renders only ``mathvariant="normal"``;
* ``\\max_a``, ``\\lim_n``, ... put their limits under the operator in display math
  (``movablelimits``), as TeX does;

and two layout details MathML Core leaves out: ``columnalign`` of ``cases`` / ``aligned`` cells
(as CSS ``text-align``), and primes set beside their base rather than as superscripts.
"""

from __future__ import annotations

import functools
import html
import re
import unicodedata
from xml.etree import ElementTree as ET

from latex2mathml.converter import convert_to_element
from nbconvert.filters.markdown_mistune import IPythonRenderer

MATHML_NS = "http://www.w3.org/1998/Math/MathML"

_TAG = re.compile(r"\\tag\*?\s*\{([^{}]*)\}")
# Before conversion: TeX that latex2mathml spells differently or drops into the output as text.
_REWRITES = [
    (re.compile(r"\\(?:label)\s*\{[^{}]*\}"), ""),
    (re.compile(r"\\(?:nonumber|notag)(?![a-zA-Z])"), ""),
    (re.compile(r"\\arg(?![a-zA-Z])"), r"\\operatorname{arg}"),
    # \big\| and friends: after a size command the converter takes a delimiter character only
    (re.compile(r"(\\[bB]igg?[lr]?)\s*\\(?:\||[lr]?Vert(?![a-zA-Z]))"), "\\1\u2016"),
    (re.compile(r"(\\[bB]igg?[lr]?)\s*\\[lr]?vert(?![a-zA-Z])"), r"\1|"),
]
# Operators whose sub/superscripts TeX sets as limits in display style.
_LIMIT_OPS = {
    "max",
    "min",
    "lim",
    "sup",
    "inf",
    "liminf",
    "limsup",
    "det",
    "gcd",
    "Pr",
    "arg max",
    "arg min",
    "argmax",
    "argmin",
}
_PRIMES = {"\u2032", "\u2033", "\u2034"}
_LIMIT_TAGS = {"msub": "munder", "msup": "mover", "msubsup": "munderover"}
# mathvariant -> the words Unicode uses in the names of its mathematical letters
_VARIANTS = {
    "bold": "BOLD",
    "italic": "ITALIC",
    "bold-italic": "BOLD ITALIC",
    "double-struck": "DOUBLE-STRUCK",
    "script": "SCRIPT",
    "bold-script": "BOLD SCRIPT",
    "fraktur": "FRAKTUR",
    "bold-fraktur": "BOLD FRAKTUR",
    "sans-serif": "SANS-SERIF",
    "bold-sans-serif": "SANS-SERIF BOLD",
    "sans-serif-italic": "SANS-SERIF ITALIC",
    "sans-serif-bold-italic": "SANS-SERIF BOLD ITALIC",
    "monospace": "MONOSPACE",
}
# letters Unicode had before the mathematical block (the block has holes where these are)
_OLDER = {
    ("SCRIPT", "CAPITAL"): "SCRIPT CAPITAL",
    ("SCRIPT", "SMALL"): "SCRIPT SMALL",
    ("FRAKTUR", "CAPITAL"): "BLACK-LETTER CAPITAL",
    ("DOUBLE-STRUCK", "CAPITAL"): "DOUBLE-STRUCK CAPITAL",
    ("ITALIC", "SMALL"): None,
}


def _styled_char(ch: str, words: str) -> str:
    """``ch`` in the Unicode mathematical style ``words`` (e.g. 'DOUBLE-STRUCK'), else ``ch``."""
    try:
        name = unicodedata.name(ch)
    except ValueError:
        return ch
    rest = name.replace("LATIN ", "").replace("GREEK ", "").replace(" LETTER", "")
    candidates = [f"MATHEMATICAL {words} {rest}"]
    kind, _, letter = rest.partition(" ")
    older = _OLDER.get((words, kind))
    if older:
        candidates.append(f"{older} {letter}")
    if (words, rest) == ("ITALIC", "SMALL H"):
        candidates.append("PLANCK CONSTANT")
    for candidate in candidates:
        try:
            return unicodedata.lookup(candidate)
        except KeyError:
            continue
    return ch


def _fix_tree(root: ET.Element) -> bool:
    """Post-process the converter's tree in place; False when TeX source leaked into it."""
    for el in root.iter():
        if el.text:
            el.text = html.unescape(el.text)  # the converter stores entities as text
            if "\\" in el.text:
                return False
        variant = el.attrib.get("mathvariant")
        if variant in _VARIANTS and el.text:
            el.text = "".join(_styled_char(c, _VARIANTS[variant]) for c in el.text)
            del el.attrib["mathvariant"]
    for el in root.iter():
        if el.tag == "mtd" and el.attrib.get("columnalign") in ("left", "right"):
            el.set("style", f"text-align: {el.attrib['columnalign']}")  # MathML Core drops columnalign
        if el.tag == "msup" and len(el) == 2 and (el[1].text or "").strip() in _PRIMES and not len(el[1]):
            el.tag, el[1].tag = "mrow", "mo"  # s' is s followed by ′: the glyph is already raised
        if el.tag in _LIMIT_TAGS and len(el) and el[0].tag == "mo" and (el[0].text or "").strip() in _LIMIT_OPS:
            el.tag = _LIMIT_TAGS[el.tag]
            el[0].set("movablelimits", "true")  # under in display style, beside it inline
    return True


@functools.lru_cache(maxsize=4096)
def tex_to_mathml(tex: str, display: bool) -> tuple[str, str | None] | None:
    """``(math_element_html, tag)`` for one formula, or None when it cannot be typeset."""
    tags = _TAG.findall(tex)
    expr = _TAG.sub("", tex)
    for pattern, repl in _REWRITES:
        expr = pattern.sub(repl, expr)
    expr = expr.strip()
    if not expr or len(tags) > 1:
        return None
    try:
        root = convert_to_element(expr, xmlns=MATHML_NS, display="block" if display else "inline")
    except Exception:  # the converter raises many types on input it does not know
        return None
    if not _fix_tree(root):
        return None
    # <semantics>: the rendering, then the TeX source (copied with the formula, never shown)
    semantics = ET.Element("semantics")
    semantics.extend(list(root))
    for child in list(root):
        root.remove(child)
    annotation = ET.SubElement(semantics, "annotation", encoding="application/x-tex")
    annotation.text = " ".join(tex.split())
    root.append(semantics)
    ET.register_namespace("", MATHML_NS)
    return ET.tostring(root, encoding="unicode", short_empty_elements=False), (tags[0].strip() if tags else None)


def math_html(tex: str, display: bool) -> str:
    """The HTML for one formula: MathML, or the escaped TeX when it can't be typeset."""
    got = tex_to_mathml(tex, display)
    if got is None:
        delim = "$$" if display else "$"
        code = (
            f'<code class="labkit-tex" title="formula shown as TeX">{delim}'
            f"{html.escape(tex.strip(), quote=True)}{delim}</code>"
        )
        return f'<span class="labkit-math-display">{code}</span>' if display else code
    mathml, tag = got
    if not display:
        return mathml
    # a <span> (display:block in CSS): mistune wraps display math in <p>, where <div> is invalid
    number = f'<span class="labkit-eqno">({html.escape(tag)})</span>' if tag else ""
    return f'<span class="labkit-math-display">{mathml}{number}</span>'


class MathMLRenderer(IPythonRenderer):
    """nbconvert's markdown renderer with math converted to MathML instead of left for MathJax."""

    def block_math(self, body: str) -> str:
        return math_html(body, display=True)

    def inline_math(self, body: str) -> str:
        return math_html(body, display=False)

    def latex_environment(self, name: str, body: str) -> str:
        if name.rstrip("*") in ("equation", "displaymath", "math"):
            return math_html(body, display=True)
        return math_html(f"\\begin{{{name}}}{body}\\end{{{name}}}", display=True)


_INLINE = re.compile(r"(?<![\\$])\$(.+?)(?<![\\$])\$")


def caption_html(text: str) -> str:
    """Escaped caption text with its ``$...$`` pieces typeset (plot titles often hold math)."""
    out, last = [], 0
    for m in _INLINE.finditer(text or ""):
        out += [html.escape(text[last : m.start()]), math_html(m.group(1), display=False)]
        last = m.end()
    out.append(html.escape((text or "")[last:]))
    return "".join(out)
