"""A small AST mutator for the solution lines of exercise cells (between the solution markers).

Each mutant is one local edit of the cell's text, found on the parsed AST and applied at the node's
exact columns, so comments and layout stay as the author wrote them. Operators (the classic
mutation-testing set, plus the deep-learning mistakes students make):

=============  =============================================================
``arith``      ``+``↔``-``, ``*``↔``/``, ``//``→``/``, ``**``→``*``
``compare``    ``<``↔``<=``, ``>``↔``>=``, ``==``↔``!=``
``bool``       ``and``↔``or``, ``True``↔``False``, ``not x``→``x``, ``-x``→``x``
``const``      integers ``n``→``n + 1`` (``1``→``2``, ``0``→``1``), floats ``x``→``x × 1.5`` (``0.0``→``1.0``)
``reduce``     ``mean``↔``sum``, ``max``↔``min``, ``argmax``↔``argmin``
``dim``        ``dim=``/``axis=`` *k* → another axis
``slice``      a slice bound shifted by one
``drop``       a statement replaced by ``pass``
``autograd``   ``.detach()`` removed, ``with torch.no_grad():`` removed, ``.zero_grad()`` dropped
``args``       the first two positional arguments of a call swapped
``guard``      an edge-case branch dropped: a guard ``if`` (its body returns, raises or skips) removed,
               ``a if c else b`` → ``b``
``dtype``      a ``dtype=`` argument dropped, ``.astype(t)`` / ``.long()`` / ``.float()`` removed
``squeeze``    ``squeeze(d)`` → ``squeeze()``, ``flatten(d)`` → ``flatten()``
``default``    a parameter replaced by its default value where it is used (``power`` → ``0.75``)
=============  =============================================================

The last four are the faults students make (taken from the course's own mistake notebooks), where the
classic operators are the faults a typo makes.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

from labkit.contract import BEGIN, END

_ARITH = {ast.Add: "-", ast.Sub: "+", ast.Mult: "/", ast.Div: "*", ast.FloorDiv: "/", ast.Pow: "*"}
_COMPARE = {ast.Lt: "<=", ast.LtE: "<", ast.Gt: ">=", ast.GtE: ">", ast.Eq: "!=", ast.NotEq: "=="}
_REDUCE = {
    "mean": "sum",
    "sum": "mean",
    "max": "min",
    "min": "max",
    "argmax": "argmin",
    "argmin": "argmax",
    "amax": "amin",
    "amin": "amax",
}


@dataclass(frozen=True)
class Mutant:
    exercise: str
    operator: str
    line: int  # 1-based line in the cell
    what: str  # e.g. "`+` → `-`"
    source: str  # the whole mutated cell

    @property
    def key(self) -> str:
        return f"{self.exercise}:{self.line}:{self.operator}:{self.what}"


def solution_lines(source: str) -> set[int]:
    """1-based line numbers strictly between each BEGIN/END SOLUTION pair."""
    inside, lines = False, set()
    for i, text in enumerate(source.splitlines(), 1):
        if BEGIN in text:
            inside = True
        elif END in text:
            inside = False
        elif inside:
            lines.add(i)
    return lines


class _Sites(ast.NodeVisitor):
    """Collects ``(operator, node, start, end, replacement, what)`` edits on solution lines."""

    def __init__(self, source: str, lines: set[int]):
        self.src, self.lines, self.edits = source, lines, []
        self.offsets = [0]
        for text in source.splitlines(keepends=True):
            self.offsets.append(self.offsets[-1] + len(text))

    def pos(self, line, col):
        return self.offsets[line - 1] + col

    def seg(self, node):
        return self.src[self.pos(node.lineno, node.col_offset) : self.pos(node.end_lineno, node.end_col_offset)]

    def ours(self, node) -> bool:
        return all(n in self.lines for n in range(node.lineno, node.end_lineno + 1))

    def add(self, op, node, start, end, new, what):
        if self.ours(node):
            self.edits.append((op, node.lineno, start, end, new, what))

    def between(self, left, right, token):
        """The span of ``token`` in the text between two sibling nodes."""
        a, b = self.pos(left.end_lineno, left.end_col_offset), self.pos(right.lineno, right.col_offset)
        i = self.src.find(token, a, b)
        return (i, i + len(token)) if i >= 0 else None

    # ----------------------------------------------------------------- operators
    def visit_BinOp(self, node):
        new = _ARITH.get(type(node.op))
        old = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.FloorDiv: "//", ast.Pow: "**"}.get(
            type(node.op)
        )
        span = self.between(node.left, node.right, old) if new else None
        if span:
            self.add("arith", node, *span, new, f"`{old}` → `{new}`")
        self.generic_visit(node)

    def visit_AugAssign(self, node):
        new = _ARITH.get(type(node.op))
        old = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}.get(type(node.op))
        span = self.between(node.target, node.value, old + "=") if new and old else None
        if span:
            self.add("arith", node, *span, new + "=", f"`{old}=` → `{new}=`")
        self.add("drop", node, *self.stmt_span(node), "pass", "statement dropped")
        self.generic_visit(node)

    def visit_Compare(self, node):
        left = node.left
        for op, right in zip(node.ops, node.comparators):
            new = _COMPARE.get(type(op))
            old = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}.get(type(op))
            span = self.between(left, right, old) if new else None
            if span:
                self.add("compare", node, *span, new, f"`{old}` → `{new}`")
            left = right
        self.generic_visit(node)

    def visit_BoolOp(self, node):
        old, new = ("and", "or") if isinstance(node.op, ast.And) else ("or", "and")
        span = self.between(node.values[0], node.values[1], f" {old} ")
        if span:
            self.add("bool", node, *span, f" {new} ", f"`{old}` → `{new}`")
        self.generic_visit(node)

    def visit_UnaryOp(self, node):
        if isinstance(node.op, (ast.Not, ast.USub)):
            self.add(
                "bool",
                node,
                self.pos(node.lineno, node.col_offset),
                self.pos(node.end_lineno, node.end_col_offset),
                self.seg(node.operand),
                f"`{self.seg(node)}` → `{self.seg(node.operand)}`",
            )
        self.generic_visit(node)

    def visit_Constant(self, node):
        v, new = node.value, None
        if isinstance(v, bool):
            new = repr(not v)
        elif isinstance(v, int):
            new = repr(v + 1)
        elif isinstance(v, float):
            new = repr(1.0 if v == 0 else v * 1.5)
        if new is not None:
            self.add(
                "const",
                node,
                self.pos(node.lineno, node.col_offset),
                self.pos(node.end_lineno, node.end_col_offset),
                new,
                f"`{self.seg(node)}` → `{new}`",
            )

    def visit_Call(self, node):
        self._casts(node)
        f = node.func
        if isinstance(f, ast.Attribute):
            end = self.pos(f.end_lineno, f.end_col_offset)
            if f.attr in _REDUCE:
                self.add("reduce", node, end - len(f.attr), end, _REDUCE[f.attr], f"`{f.attr}` → `{_REDUCE[f.attr]}`")
            if f.attr == "detach" and not node.args:
                self.add(
                    "autograd",
                    node,
                    self.pos(node.lineno, node.col_offset),
                    self.pos(node.end_lineno, node.end_col_offset),
                    self.seg(f.value),
                    "`.detach()` removed",
                )
        for kw in node.keywords:
            if kw.arg in ("dim", "axis") and isinstance(kw.value, (ast.Constant, ast.UnaryOp)):
                text = self.seg(kw.value)
                new = {"0": "1", "1": "0", "-1": "0", "2": "1", "-2": "-1"}.get(text.replace(" ", ""))
                if new:
                    self.add(
                        "dim",
                        kw.value,
                        self.pos(kw.value.lineno, kw.value.col_offset),
                        self.pos(kw.value.end_lineno, kw.value.end_col_offset),
                        new,
                        f"`{kw.arg}={text}` → `{kw.arg}={new}`",
                    )
        if len(node.args) >= 2 and not any(isinstance(a, ast.Starred) for a in node.args[:2]):
            a, b = node.args[:2]
            sa, sb = self.seg(a), self.seg(b)
            if sa != sb and a.lineno == b.end_lineno:
                self.add(
                    "args",
                    node,
                    self.pos(a.lineno, a.col_offset),
                    self.pos(b.end_lineno, b.end_col_offset),
                    f"{sb}, {sa}",
                    f"arguments `{sa}` and `{sb}` swapped",
                )
        self.generic_visit(node)

    # ------------------------------------------------------- students' faults
    def visit_If(self, node):
        body = node.body
        guard = len(body) == 1 and isinstance(body[0], (ast.Return, ast.Raise, ast.Continue, ast.Break))
        if guard and not node.orelse:
            self.add("guard", node, *self.stmt_span(node), "pass", f"guard `if {self.seg(node.test)}:` removed")
        self.generic_visit(node)

    def visit_IfExp(self, node):
        self.add(
            "guard",
            node,
            *self.span(node),
            self.seg(node.orelse),
            f"`… if {self.seg(node.test)} else {self.seg(node.orelse)}` → `{self.seg(node.orelse)}`",
        )
        self.generic_visit(node)

    def _casts(self, node):
        f = node.func
        for kw in node.keywords:
            if kw.arg == "dtype":
                self.add("dtype", node, *self.keyword_span(node, kw), "", f"`dtype={self.seg(kw.value)}` dropped")
        if isinstance(f, ast.Attribute) and (
            (f.attr == "astype" and len(node.args) == 1) or (f.attr in ("long", "float", "double") and not node.args)
        ):
            self.add("dtype", node, *self.span(node), self.seg(f.value), f"`.{f.attr}(…)` removed")
        if isinstance(f, ast.Attribute) and f.attr in ("squeeze", "flatten") and node.args:
            end = self.pos(node.end_lineno, node.end_col_offset)
            self.add(
                "squeeze",
                node,
                end - len(self.seg(node)) + len(self.seg(f)),
                end,
                "()",
                f"`{f.attr}(…)` → `{f.attr}()`",
            )

    def visit_FunctionDef(self, node):
        args = node.args.args + node.args.kwonlyargs
        defaults = dict(
            zip([a.arg for a in node.args.args[len(node.args.args) - len(node.args.defaults) :]], node.args.defaults)
        )
        defaults.update({a.arg: d for a, d in zip(node.args.kwonlyargs, node.args.kw_defaults) if d is not None})
        plain = {
            k: self.seg(v)
            for k, v in defaults.items()
            if isinstance(v, ast.Constant) and v.value is not None and not isinstance(v.value, bool)
        }
        if plain and args:
            for sub in ast.walk(node):
                if isinstance(sub, ast.Name) and isinstance(sub.ctx, ast.Load) and sub.id in plain:
                    self.add(
                        "default",
                        sub,
                        *self.span(sub),
                        plain[sub.id],
                        f"parameter `{sub.id}` replaced by its default `{plain[sub.id]}`",
                    )
        self.generic_visit(node)

    def span(self, node):
        return self.pos(node.lineno, node.col_offset), self.pos(node.end_lineno, node.end_col_offset)

    def keyword_span(self, call, kw):
        """The text of ``, dtype=…`` (or ``dtype=…, `` when it comes first) inside ``call``."""
        start, end = self.span(kw)
        before = self.src.rfind(",", self.pos(call.lineno, call.col_offset), start)
        items = call.args + call.keywords
        first = all(self.span(x)[0] >= start for x in items)
        if not first and before >= 0:
            return before, end
        after = self.src.find(",", end, self.pos(call.end_lineno, call.end_col_offset))
        return (start, after + 1 + (self.src[after + 1 : after + 2] == " ")) if after >= 0 else (start, end)

    def visit_Slice(self, node):
        for bound in (node.lower, node.upper):
            if bound is not None:
                text = self.seg(bound)
                self.add(
                    "slice",
                    bound,
                    self.pos(bound.lineno, bound.col_offset),
                    self.pos(bound.end_lineno, bound.end_col_offset),
                    f"({text}) + 1",
                    f"slice bound `{text}` + 1",
                )
        self.generic_visit(node)

    def stmt_span(self, node):
        return self.pos(node.lineno, node.col_offset), self.pos(node.end_lineno, node.end_col_offset)

    def visit_Expr(self, node):
        if isinstance(node.value, ast.Call):
            f = node.value.func
            what = (
                "`.zero_grad()` dropped"
                if isinstance(f, ast.Attribute) and f.attr == "zero_grad"
                else "statement dropped"
            )
            self.add("autograd" if "zero_grad" in what else "drop", node, *self.stmt_span(node), "pass", what)
        self.generic_visit(node)

    def visit_Assign(self, node):
        self.add("drop", node, *self.stmt_span(node), "pass", "statement dropped")
        self.generic_visit(node)

    def visit_With(self, node):
        items = [self.seg(i.context_expr) for i in node.items]
        if len(items) == 1 and "no_grad" in items[0]:
            start = self.pos(node.lineno, node.col_offset)
            head_end = (
                self.src.index(
                    ":", self.pos(node.items[-1].context_expr.end_lineno, node.items[-1].context_expr.end_col_offset)
                )
                + 1
            )
            self.add("autograd", node, start, head_end, "if True:", f"`with {items[0]}:` removed")
        self.generic_visit(node)


def mutants(exercise: str, source: str) -> list[Mutant]:
    """Every mutant of the solution lines of one exercise cell that still parses, in source order."""
    lines = solution_lines(source)
    if not lines:
        return []
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return []
    sites = _Sites(source, lines)
    sites.visit(tree)
    out, seen = [], set()
    for op, line, start, end, new, what in sorted(sites.edits, key=lambda e: (e[2], e[0])):
        text = source[:start] + new + source[end:]
        if text == source or text in seen:
            continue
        try:
            ast.parse(text)
        except SyntaxError:
            continue
        seen.add(text)
        out.append(Mutant(exercise, op, line, what, text))
    return out
