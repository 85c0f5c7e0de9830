"""``labkit new NN_name``: a new lesson that already releases and grades (issue 37).

It writes, in the course folder, every file a lesson has (``docs/authoring.md`` explains each):

* ``solutions/NN_name.ipynb`` — title and objectives, the setup and parameters cells, the idea with its
  equation, one exercise (its card with rules, the solution between the markers), its hint cell and check
  cell, an experiment cell (tagged ``experiment``), a written question with its model answer, a summary;
* ``labkit/selfcheck/lessonNN.py`` — one public check on a tiny fixed case;
* ``tests/autograder/NN_name.py`` — one probe and one judge on the authoring kit, each check naming its rule;
* ``tests/mistakes/lessonNN.py`` — one classic mistake and one correct rewrite;
* ``lessons/NN_name.ipynb`` — the student version (``labkit release``);
* a row in the README's lesson table.

No other table needs a row: the registry finds the lesson by its notebook (``labkit.registry``), the
mistakes suite by its file, the mutants test has a default floor. The example exercise is a small numpy one
(an exponential moving average) to replace with the lesson's own; ``labkit author NN`` checks it all.
"""

from __future__ import annotations

import re
from pathlib import Path

import nbformat

from labkit import contract, registry
from labkit.registry import STEM, short

EXERCISE = '''def moving_average(x, beta):
    """The exponential moving average of a series: m_0 = x_0, then m_t = β·m_(t−1) + (1 − β)·x_t (equation 1).

    x: a 1-D array-like of floats; beta: a float in [0, 1), how much of the past each step keeps.
    Returns a float64 numpy array of x's length. A larger β forgets more slowly: the average is smoother
    and lags further behind the signal, which is the trade-off the experiment below shows.
    Rules (each one is judged):
    - start: the average starts at the first value itself (m_0 = x_0), not at 0
    - recursion: every later entry follows equation 1 with the β given
    - empty: an empty series gives an empty float64 array
    Judged on random series and values of β against the reference.
    """
    ### BEGIN SOLUTION
    x = np.asarray(x, dtype=np.float64)
    out = np.empty_like(x)
    for t, value in enumerate(x):
        out[t] = value if t == 0 else beta * out[t - 1] + (1 - beta) * value
    return out
    ### END SOLUTION
'''

PUBLIC = '''"""Public checks of lesson {nn} ({title}): fast, fixed inputs, hints that teach. They run in the student's
kernel and prove nothing; the hidden checks use other inputs."""

from labkit.selfcheck import expect, public_check


@public_check("q1_moving_average")
def average_of_a_step(ns):
    """the average of a step from 0 to 1 with β = 0.25"""
    import numpy as np

    got = np.asarray(ns["moving_average"]([0.0, 1.0, 1.0], 0.25), dtype=float)
    expect(got.shape == (3,), f"one average per value: shape (3,), yours {{got.shape}}")
    expect(abs(got[0]) < 1e-12, f"m_0 is the first value itself (0 here), yours {{got[0]:.4g}}")
    expect(
        np.allclose(got, [0.0, 0.75, 0.9375]),
        f"β = 0.25 keeps a quarter of the previous average and takes 3/4 of the new value: expected "
        f"[0, 0.75, 0.9375], yours {{got.round(4).tolist()}}",
    )
'''

HIDDEN = '''"""Hidden checks of lesson {nn} ({title}), on the authoring kit; instructor-only."""

from labkit.grader.authoring import check, close, judge, probe, value

GRADING_PARAMETERS = {{"STEPS": 50}}  # small budgets for the graded run (the parameters cell's names)
CELL_TIMEOUT = 60
NOTEBOOK_TIMEOUT = 300
PROBE_TIMEOUT = 30


@probe("q1_moving_average")
def averages_of_random_series(ns, rng):
    import numpy as np

    n, beta = int(rng.integers(5, 40)), float(rng.uniform(0.1, 0.95))
    x = rng.normal(size=n)
    f = ns["moving_average"]
    empty = np.asarray(f(np.zeros(0), 0.5))
    return {{"m": np.asarray(f(x, beta), dtype=np.float64), "x0": float(x[0]), "beta": beta, "n": n,
            "empty": [int(empty.size), str(empty.dtype)]}}


@judge("q1_moving_average")
def averages_match(got, ref, ctx):
    case = f"a random series of {{ref['n']}} values, β = {{ref['beta']:.3f}}"
    m = value(got, "m")
    first = float(m[0]) if getattr(m, "size", 0) else None
    return [
        check(
            first is not None and abs(first - ref["x0"]) < 1e-9,
            "the average starts at the first value",
            f"{{case}}: your m_0 {{first}}, expected x_0 = {{ref['x0']:.6g}}",
            rule="start",
        ),
        close(got, ref, "m", "the moving average", case=case, rule="recursion", weight=2),
        check(
            value(got, "empty") == [0, "float64"],
            "an empty series",
            f"an empty series: yours gave (size, dtype) {{value(got, 'empty')}}, expected [0, 'float64']",
            rule="empty",
            weight=0.5,
        ),
    ]
'''

MISTAKES = '''"""Classic mistakes of lesson {nn} ({title}): small edits of the solution's exercise cells."""

from mistakes.spec import Mistake

LESSON = "{stem}"
STEP = "        out[t] = value if t == 0 else beta * out[t - 1] + (1 - beta) * value"
SWAPPED = STEP.replace("beta * out[t - 1] + (1 - beta)", "(1 - beta) * out[t - 1] + beta")

MISTAKES = [
    Mistake(
        "average_swaps_beta",
        {{"q1_moving_average": [(STEP, SWAPPED)]}},
        case=("β",),
        why="β weighs the new value instead of the past",
    ),
    Mistake(
        "average_keeps_a_running_value",  # a correct rewrite: the same recursion, another way to write it
        {{
            "q1_moving_average": [
                (
                    "    for t, value in enumerate(x):\\n" + STEP,
                    "    running = x[0] if len(x) else 0.0\\n    for t, value in enumerate(x):\\n"
                    "        running = beta * running + (1 - beta) * value if t else value\\n        out[t] = running",
                )
            ]
        }},
        expect={{"q1_moving_average": 2}},
        public=False,
        why="an equivalent rewrite (a running variable): must keep full marks",
    ),
]
'''


def _notebook(stem: str, title: str) -> nbformat.NotebookNode:
    md, code = nbformat.v4.new_markdown_cell, nbformat.v4.new_code_cell
    nn = short(stem)
    cells = [
        md(
            f"# Lesson {nn} — {title}\n\n**You will** (the lesson's objectives: what students build and measure).\n\n"
            "**Time:** about N minutes. **Arc:** motivation → the equation → tiny data → the exercise → the "
            "experiment → summary and a written question."
        ),
        code(
            f'import labkit\nfrom labkit import check\nlabkit.setup(seed=0, lesson="{stem}")\nimport numpy as np\n'
            "import matplotlib.pyplot as plt"
        ),
        code("STEPS = 200   # length of the experiment's signal (full budget; grading injects a smaller one)"),
        md(
            "## 1. The idea\n\nA noisy signal is smoothed by averaging its past, with exponentially fading weights:\n\n"
            "$$m_0 = x_0, \\qquad m_t = \\beta\\, m_{t-1} + (1-\\beta)\\, x_t \\tag{1}$$"
        ),
        code(EXERCISE),
        md(
            "<details><summary>Hint for <code>q1_moving_average</code> (open it only if you are stuck)</summary>\n\n"
            "Convert `x` to a float64 array, allocate the output with `np.empty_like`, and fill it in one loop.\n\n"
            "</details>"
        ),
        code('check("q1_moving_average")'),
        md("## 2. The experiment: smoothing against lag"),
        code(
            "rng = np.random.default_rng(0)\nsignal = np.sin(np.linspace(0, 6, STEPS))\n"
            "noisy = signal + 0.3 * rng.normal(size=STEPS)\nbetas = [0.0, 0.5, 0.8, 0.9, 0.95, 0.99]\n"
            "errors = [np.abs(moving_average(noisy, b) - signal).mean() for b in betas]\n"
            "for b, e in zip(betas, errors):\n"
            '    print(f"β = {b}: mean distance to the clean signal {e:.3f}")\n'
            'plt.fill_between(range(STEPS), signal, alpha=0.3, label="clean")\nplt.plot(noisy, lw=1, label="noisy")\n'
            'plt.plot(moving_average(noisy, 0.9), lw=3, label="β = 0.9")\n'
            'plt.title("A moving average of a noisy sine")\nplt.legend()\nplt.show()\n'
            'plt.imshow([moving_average(noisy, b) for b in betas], aspect="auto", cmap="coolwarm")\n'
            'plt.yticks(range(len(betas)), betas)\nplt.xlabel("t")\nplt.ylabel("β")\nplt.colorbar()\n'
            'plt.title("The average of every β: smoother, and later")\nplt.show()'
        ),
        md("## 3. Summary\n\n* (what the lesson showed, in three bullets)\n\n## Written question"),
        md(
            "**W1.** From the printed distances and the figure: why can a larger β be worse, although it removes "
            "more noise?"
        ),
        md(
            "*Model answer.* (What the notebook's own figures show: the average lags the signal by about "
            "1/(1 − β) steps, which at β = 0.9 costs more than the noise it removes where the sine turns.)"
        ),
    ]
    cells[1].metadata["tags"] = [contract.HIDE_TAG]
    cells[2].metadata["tags"] = [contract.PARAMETERS_TAG, contract.HIDE_TAG]
    cells[4].metadata["labkit"] = {"exercise": "q1_moving_average", "points": 2}
    cells[5].metadata.update({"labkit": {"hint": "q1_moving_average"}, "tags": [contract.HIDE_TAG]})
    cells[6].metadata["tags"] = [contract.HIDE_TAG]
    cells[8].metadata["tags"] = ["experiment"]
    cells[10].metadata["labkit"] = {"question": "w1", "points": 2, "manual": True}
    cells[11].metadata["labkit"] = {"answer": "w1"}
    nb = nbformat.v4.new_notebook(cells=cells)
    nb.metadata.update(
        {
            "kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"},
            "labkit": {"lesson": stem, "title": f"Lesson {nn} — {title}"},
        }
    )
    return nb


def _readme_row(readme: Path, stem: str, title: str) -> bool:
    """Append the lesson's row to the README's lesson table (after its last `` `NN_…` `` row)."""
    if not readme.exists():
        return False
    lines = readme.read_text(encoding="utf-8").splitlines(keepends=True)
    rows = [i for i, line in enumerate(lines) if re.match(r"\| `\d\d_[a-z0-9_]+` \|", line)]
    if not rows or any(f"| `{stem}` |" in line for line in lines):
        return False
    lines.insert(rows[-1] + 1, f"| `{stem}` | {title} (describe what students build) | (its seed document) |\n")
    readme.write_text("".join(lines), encoding="utf-8")
    return True


def new(stem: str, root: Path, title: str | None = None) -> list[Path]:
    """Write lesson ``stem``'s files under the course folder ``root``; the paths written. Raises
    ``ValueError`` for a malformed stem or a lesson number already taken, writing nothing."""
    from labkit.release import release

    if not STEM.match(stem):
        raise ValueError(
            f"{stem!r} is no lesson name: two digits, an underscore, then snake_case (e.g. 07_value_iteration)"
        )
    nn = short(stem)
    taken = [p.stem for p in (root / "solutions").glob(f"{nn}_*.ipynb")]
    if taken:
        raise ValueError(f"lesson number {nn} is taken by {taken[0]}: choose another number")
    title = title or stem.split("_", 1)[1].replace("_", " ").capitalize()
    files = {
        root / "solutions" / f"{stem}.ipynb": contract.dumps(_notebook(stem, title)),
        root / "labkit" / "selfcheck" / f"lesson{nn}.py": PUBLIC.format(nn=nn, title=title),
        root / "tests" / "autograder" / f"{stem}.py": HIDDEN.format(nn=nn, title=title),
        root / "tests" / "mistakes" / f"lesson{nn}.py": MISTAKES.format(nn=nn, title=title, stem=stem),
    }
    clash = [str(p) for p in files if p.exists()]
    if clash:
        raise ValueError(f"these files exist already: {', '.join(clash)}")
    for path, text in files.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    written = list(files)
    if _readme_row(root / "README.md", stem, title):
        written.append(root / "README.md")
    registry.refresh(root)
    release(root)  # prints the student version it writes
    return written
