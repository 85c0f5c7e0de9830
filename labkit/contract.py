"""The notebook contract: the one place that knows how a labkit notebook is laid out.

Release, ``check``, grade and report all go through this module (see ``docs/authoring.md``).

* Notebook metadata ``{"labkit": {"lesson": "<stem>", "title": "..."}}`` names the lesson.
* The first code cell is the setup cell (it calls ``labkit.setup``); tag ``remove-cell``.
* One code cell tagged ``parameters`` (papermill's convention) holds every budget; grading
  injects a cell tagged ``injected-parameters`` right after it.
* Exercise cells carry ``{"labkit": {"exercise": "q1_name", "points": 2}}``; solution lines sit
  between ``### BEGIN SOLUTION`` and ``### END SOLUTION``.
* An exercise's card (its docstring) states the method and lists its rules under ``Rules ...:``
  (``- name: text`` lines); each hidden check names the rule it judges (``rule=``). A recipe hint
  sits in a markdown cell ``{"labkit": {"hint": "q1_name"}}`` beneath the exercise, collapsed.
* Written questions are markdown cells with ``{"labkit": {"question": "w1", "points": 2,
  "manual": true}}``; the student answers in the next markdown cell, tagged
  ``{"labkit": {"answer": "w1"}}``.
"""

from __future__ import annotations

import ast
import copy
import re
from dataclasses import dataclass
from pathlib import Path

import nbformat

from labkit import registry
from labkit.registry import STEMS as LESSONS  # noqa: F401 — the course's lessons (kept for callers)

BEGIN, END = "### BEGIN SOLUTION", "### END SOLUTION"
ANSWER_PLACEHOLDER = "*Your answer here.* (Double-click this cell and write your answer.)"
PARAMETERS_TAG, INJECTED_TAG = "parameters", "injected-parameters"
HIDE_TAG = "remove-cell"


@dataclass(frozen=True)
class Exercise:
    name: str  # e.g. "q1_l2_penalty"
    points: float
    index: int  # cell index in the notebook
    functions: tuple  # top-level def/class names defined in the cell


@dataclass(frozen=True)
class Question:
    name: str
    points: float
    index: int
    text: str
    answer: str | None  # the answer cell's text, None when the answer cell is missing

    @property
    def answered(self) -> bool:
        return answered(self.answer)


def meta(cell) -> dict:
    """The cell's (or notebook's) ``labkit`` metadata dict, ``{}`` when absent or malformed."""
    m = cell.get("metadata", {}).get("labkit", {})
    return m if isinstance(m, dict) else {}


def tags(cell) -> list:
    t = cell.get("metadata", {}).get("tags", [])
    return list(t) if isinstance(t, list) else []


def lesson_of(nb, path: str | Path | None = None) -> tuple[str | None, str]:
    """``(stem, how)``: the lesson from metadata, else from the file name, else ``(None, why)``."""
    stem = meta(nb).get("lesson")
    if isinstance(stem, str) and stem in registry.STEMS:
        return stem, "metadata"
    if path is not None:
        name = Path(path).name
        for s in registry.STEMS:  # anywhere in the name: LMS downloads put the student's name first
            if s in name or s[3:] in name:
                return s, f"file name ({name}); the notebook's metadata.labkit.lesson was missing"
    return None, f"unknown lesson: metadata.labkit.lesson is {stem!r}; expected one of {', '.join(registry.STEMS)}"


def defined_names(source: str) -> tuple:
    """Top-level function and class names in a code cell (empty when it doesn't parse)."""
    try:
        tree = ast.parse(_strip_magics(source))
    except SyntaxError:
        return ()
    return tuple(n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)))


def _strip_magics(source: str) -> str:
    return "\n".join("" if line.lstrip().startswith(("%", "!")) else line for line in source.splitlines())


def _points(m: dict) -> float:
    pts = m.get("points", 0)
    return float(pts) if isinstance(pts, (int, float)) and not isinstance(pts, bool) else 0.0


def exercises(nb) -> list[Exercise]:
    out = []
    for i, cell in enumerate(nb.cells):
        m = meta(cell)
        if cell.cell_type == "code" and isinstance(m.get("exercise"), str):
            out.append(Exercise(m["exercise"], _points(m), i, defined_names(cell.source)))
    return out


def questions(nb) -> list[Question]:
    out = []
    for i, cell in enumerate(nb.cells):
        m = meta(cell)
        if cell.cell_type == "markdown" and isinstance(m.get("question"), str):
            answer = answer_cell(nb, i)
            out.append(Question(m["question"], _points(m), i, cell.source, None if answer is None else answer.source))
    return out


def answer_cell(nb, i: int):
    """The answer cell of the question at cell ``i``: the cell tagged ``labkit.answer``, else the
    markdown cell right after the question (a notebook whose answer cell lost its metadata)."""
    name = meta(nb.cells[i]).get("question")
    for cell in nb.cells:
        if cell.cell_type == "markdown" and meta(cell).get("answer") == name:
            return cell
    if i + 1 < len(nb.cells):
        nxt = nb.cells[i + 1]
        if nxt.cell_type == "markdown" and not meta(nxt).get("question"):
            return nxt
    return None


_PLACEHOLDER_WORDS = re.compile(r"your answer here|write your answer|^\s*todo\b", re.I)


def answered(text: str | None) -> bool:
    """Whether a written answer is there: not missing, blank, the release's placeholder, or a short
    text that is still a placeholder ("TODO", "your answer here"). Grading and reports both ask this."""
    if text is None or not text.strip():
        return False
    if " ".join(text.split()) == " ".join(ANSWER_PLACEHOLDER.split()):
        return False
    return not (len(text.strip()) < 80 and bool(_PLACEHOLDER_WORDS.search(text)))


def parameters_index(nb) -> int | None:
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code" and PARAMETERS_TAG in tags(cell):
            return i
    return None


def setup_index(nb) -> int | None:
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            return i if "labkit.setup(" in cell.source or re.search(r"\bsetup\(", cell.source) else None
    return None


# ---------------------------------------------------------------- solutions -> lessons
_BLOCK = re.compile(r"^([ \t]*)" + re.escape(BEGIN) + r"[^\n]*\n.*?^[ \t]*" + re.escape(END) + r"[^\n]*$", re.S | re.M)


def strip_solution(source: str, exercise: str) -> str:
    """Replace every solution block by ``raise NotImplementedError(...)`` at the same indentation (the
    message says only that the exercise is unwritten: the method is the card's, the recipe the hint cell's)."""
    msg = f"{exercise} is not written yet: replace this line with your code"
    return _BLOCK.sub(lambda m: f"{m.group(1)}raise NotImplementedError({msg!r})", source)


_RULES_HEAD = re.compile(r"^\s*Rules\b[^\n]*:\s*$")
_RULE_LINE = re.compile(r"^(\s*)-\s*([a-z][a-z0-9_]*):\s*(\S.*)$")


def card_rules(source: str) -> dict[str, str]:
    """The rules an exercise card lists: the ``- name: text`` lines under a line ``Rules ...:`` of the
    cell's source (a line indented deeper than its rule continues it), up to the first other line."""
    rules, name, depth, inside = {}, None, 0, False
    for line in source.splitlines():
        if not inside:
            inside = bool(_RULES_HEAD.match(line))
            continue
        m = _RULE_LINE.match(line)
        if m:
            depth, name = len(m.group(1)), m.group(2)
            rules[name] = m.group(3).strip()
        elif name and line.strip() and len(line) - len(line.lstrip()) > depth:
            rules[name] += " " + line.strip()
        else:
            break
    return rules


def hint_cells(nb) -> dict[str, int]:
    """exercise -> index of its hint cell (markdown, ``labkit.hint``)."""
    return {meta(c)["hint"]: i for i, c in enumerate(nb.cells) if c.cell_type == "markdown" and meta(c).get("hint")}


def to_student(nb):
    """The student version of a solution notebook: solutions stripped, answers blanked, no outputs."""
    nb = copy.deepcopy(nb)
    nb.metadata.setdefault("labkit", {}).setdefault("student", "")  # students fill in their name for reports
    for cell in nb.cells:
        m = meta(cell)
        if cell.cell_type == "code":
            if BEGIN in cell.source:
                cell.source = strip_solution(cell.source, m.get("exercise", "exercise"))
            cell.outputs, cell.execution_count = [], None
        elif cell.cell_type == "markdown" and m.get("answer"):
            cell.source = ANSWER_PLACEHOLDER
        cell.metadata.pop("execution", None)
        cell.pop("attachments", None) if cell.cell_type == "markdown" and m.get("answer") else None
    return nb


def clear_outputs(nb):
    nb = copy.deepcopy(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
            cell.metadata.pop("execution", None)
    return nb


def parameters_source(params: dict) -> str:
    lines = ["# Parameters injected by labkit (grading or test budgets)"]
    lines += [f"{k} = {v!r}" for k, v in params.items()]
    return "\n".join(lines)


def inject_parameters(nb, params: dict):
    """A copy of ``nb`` with a cell tagged ``injected-parameters`` right after the parameters cell.

    Any injected cell already present (e.g. left by a previous run) is dropped first.
    """
    nb = copy.deepcopy(nb)
    nb.cells = [c for c in nb.cells if INJECTED_TAG not in tags(c)]
    at = parameters_index(nb)
    if at is None:
        at = setup_index(nb)
    cell = nbformat.v4.new_code_cell(parameters_source(params))
    cell.metadata["tags"] = [INJECTED_TAG, HIDE_TAG]
    nb.cells.insert(0 if at is None else at + 1, cell)
    return nb


def lint(nb) -> list[str]:
    """Problems that break the contract (empty when the notebook follows it)."""
    problems = []
    stem = meta(nb).get("lesson")
    if stem not in registry.STEMS:
        problems.append(f"metadata.labkit.lesson is {stem!r}, expected one of {registry.STEMS}")
    if not meta(nb).get("title"):
        problems.append("metadata.labkit.title is missing")
    si = setup_index(nb)
    if si is None:
        problems.append("the first code cell must be the setup cell calling labkit.setup(...)")
    elif HIDE_TAG not in tags(nb.cells[si]):
        problems.append("the setup cell must be tagged remove-cell")
    if sum(PARAMETERS_TAG in tags(c) for c in nb.cells) != 1:
        problems.append("exactly one code cell must be tagged 'parameters'")
    names = [e.name for e in exercises(nb)]
    if len(names) != len(set(names)):
        problems.append(f"duplicate exercise names: {names}")
    for e in exercises(nb):
        src = nb.cells[e.index].source
        if BEGIN not in src or END not in src or src.count(BEGIN) != src.count(END):
            problems.append(f"{e.name}: solution markers missing or unbalanced")
        if not e.functions:
            problems.append(f"{e.name}: the exercise cell defines no function or class")
        if e.points <= 0:
            problems.append(f"{e.name}: points must be > 0")
        if "hint" in meta(nb.cells[e.index]):
            problems.append(f"{e.name}: a recipe hint belongs in a hint cell beneath the card, not in metadata")
    for c in nb.cells:
        if c.cell_type == "code" and re.search(r"^\s*check\(", c.source, re.M) and HIDE_TAG not in tags(c):
            problems.append(f"check cell must be tagged remove-cell: {c.source[:40]!r}")
    tagged = {meta(c).get("answer") for c in nb.cells if c.cell_type == "markdown"}
    for q in questions(nb):
        if q.name not in tagged:
            problems.append(f"question {q.name}: no answer cell tagged labkit.answer={q.name!r}")
    return problems


def read(path: str | Path):
    return nbformat.read(str(path), as_version=4)


def dumps(nb) -> str:
    return nbformat.writes(nb) + "\n"
