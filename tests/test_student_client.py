"""What a student's kernel and report show (#36 items 2-4), without a browser (tests/test_browser.py has one):

* progress bars are text that survives a reopen: ``labkit.setup`` makes ``tqdm.auto`` a bar drawn as one
  ``text/plain`` output updated in place, so the saved file (and the grader's copy, and the report) holds
  its final line, never a widget a reopened notebook cannot display;
* an unwritten exercise stops a cell with one line naming it, still an error output for Run All and the grader;
* ``labkit report NOTEBOOK --student NAME`` saves the name in ``metadata.labkit.student`` and shows it;
* the setup line names a MuJoCo GL backend only in lessons that render with MuJoCo.
"""

from __future__ import annotations

import ast
import re
import sys

import nbformat
import pytest
from conftest import REPO, toy_solution, write

from labkit import contract, registry

# One kernel: the setup cell of a lesson, then what the tests below read.
CELLS = [
    "import labkit\nfrom labkit import check\nlabkit.setup(seed=0, lesson='01_l2_regularization')\n"
    "import time\nfrom tqdm.auto import tqdm, trange",
    # 1: nested bars, the inner one not left
    "for i in tqdm(range(4), desc='outer'):\n"
    "    for j in trange(3, desc='inner', leave=False):\n        time.sleep(0.01)",
    # 2: a bar stopped by an error keeps where it stopped
    "for i in tqdm(range(10), desc='stops'):\n    if i == 3:\n        raise ValueError('stop')",
    # 3: disabled bar: nothing shown; a manual bar; tqdm.write
    "for i in tqdm(range(3), disable=True):\n    pass\nwith tqdm(total=5, desc='manual') as bar:\n"
    "    bar.update(5)\n    tqdm.write('written')",
    # 4: every labkit module a lesson imports, then which tqdm each holds
    "import importlib, sys\nimport tqdm.auto as ta, tqdm.autonotebook as tan, tqdm.std as ts\n"
    "for m in ('l2reg', 'maze', 'mbrl', 'humanoid', 'humanoid.pushes', 'gan', 'w2v'):\n"
    "    importlib.import_module('labkit.' + m)\n"
    "text = labkit.session._TEXT_BAR[0]\n"
    "assert tqdm is text and ta.tqdm is text and tan.tqdm is text and ta.trange is tan.trange, tqdm\n"
    "bad = [f'{n}.{k}' for n, mod in list(sys.modules.items()) if n.startswith('labkit.')\n"
    "       and not n.startswith(('labkit.grader', 'labkit.mutants'))\n"
    "       for k, v in vars(mod).items() if isinstance(v, type) and issubclass(v, ts.tqdm) and v is not text]\n"
    "print('other bars:', bad)",
    # 5: an unwritten exercise called from a demo cell
    "def l2_penalty(weights, lam, m):\n"
    "    raise NotImplementedError('q1_l2_penalty is not written yet: replace this line with your code')\n"
    "l2_penalty(None, 0.1, 10)",
    # 6: the stub at a cell's top level
    "raise NotImplementedError('q2_x is not written yet: replace this line with your code')",
    # 7: any other NotImplementedError: IPython's usual traceback
    "def f():\n    raise NotImplementedError('a library says no')\nf()",
    # 8: the check cell of the unwritten exercise: one line
    "check('q1_l2_penalty')",
]


@pytest.fixture(scope="module")
def executed():
    from nbclient import NotebookClient

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in CELLS])
    nb.metadata.kernelspec = {"name": "python3", "display_name": "Python 3", "language": "python"}
    NotebookClient(nb, allow_errors=True, timeout=300, kernel_name="python3").execute(cwd=str(REPO))
    return nb.cells


def texts(cell) -> list[str]:
    out = []
    for o in cell.outputs:
        if o.output_type == "stream":
            out.append(o.text)
        elif o.output_type in ("display_data", "execute_result"):
            out.append(o.data.get("text/plain", ""))
    return out


def test_bars_are_text_outputs_left_at_their_final_line(executed):
    every = [o for c in executed for o in c.outputs]
    assert not [o for o in every if "application/vnd.jupyter.widget-view+json" in o.get("data", {})]
    assert not [o for o in every if o.output_type == "stream" and o.name == "stderr"], "a bar drew on stderr"
    outer, *inner = [o for o in executed[1].outputs if o.output_type == "display_data"]
    assert re.match(r"outer: 100%\|█+\| 4/4 \[", outer.data["text/plain"]), outer.data
    assert len(inner) == 4 and all(o.data["text/plain"] == "" for o in inner)  # leave=False: cleared
    (stopped,) = [t for t in texts(executed[2]) if "stops" in t]
    assert " 3/10 " in stopped and "30%" in stopped  # where the error stopped it
    assert texts(executed[3])[0].startswith("manual: 100%|") and "written" in "".join(texts(executed[3]))
    assert "".join(texts(executed[4])).strip() == "other bars: []"


def test_an_unwritten_exercise_is_one_line_and_still_an_error(executed):
    for i, expected in ((5, "this cell calls l2_penalty() of q1_l2_penalty"), (6, "q2_x is not written yet")):
        (error,) = executed[i].outputs
        assert error.output_type == "error" and error.ename == "NotImplementedError"  # what the grader reads
        assert error.evalue.endswith("is not written yet: replace this line with your code")  # the stub's own
        assert len(error.traceback) == 1 and expected in error.traceback[0], error.traceback
    (other,) = executed[7].outputs
    assert other.ename == "NotImplementedError" and len(other.traceback) > 2  # IPython's traceback, unchanged
    (line,) = texts(executed[8])
    assert line.count("\n") == 1 and "q1_l2_penalty: not written yet" in line and "✗" not in line


def test_run_all_stops_at_an_unwritten_exercise():
    """The kernel's reply is an error, so a client that stops on errors (JupyterLab's Run All, nbclient
    without allow_errors) stops there."""
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in (CELLS[0], CELLS[6], "1 + 1")])
    nb.metadata.kernelspec = {"name": "python3", "display_name": "Python 3", "language": "python"}
    with pytest.raises(CellExecutionError, match="NotImplementedError"):
        NotebookClient(nb, timeout=120, kernel_name="python3").execute(cwd=str(REPO))
    assert nb.cells[2].execution_count is None


@pytest.mark.parametrize("path", sorted((REPO / "solutions").glob("*.ipynb")), ids=lambda p: p.stem)
def test_setup_cells_import_tqdm_after_labkit_setup(path):
    """`from tqdm.auto import tqdm` binds the bar class when it runs: after labkit.setup, it is the text bar."""
    for nb in (contract.read(path), contract.read(REPO / "lessons" / path.name)):
        at = contract.setup_index(nb)
        before = "\n".join(c.source for c in nb.cells[:at] if c.cell_type == "code")
        assert "tqdm" not in before
        lines = nb.cells[at].source.splitlines()
        setup = next(i for i, ln in enumerate(lines) if "labkit.setup(" in ln)
        imports = [i for i, ln in enumerate(lines) if re.search(r"\bimport\b.*\btqdm\b|\btqdm\b.*\bimport\b", ln)]
        assert all(i > setup for i in imports), (path.name, imports, setup)


def test_labkit_imports_no_tqdm_before_setup():
    """What a setup cell imports before labkit.setup (`import labkit`, `from labkit import check`) holds no bar."""
    import subprocess

    code = "import sys, labkit\nfrom labkit import check\nprint(sorted(m for m in sys.modules if m.startswith('tqdm')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.strip() == "[]"
    # and the student-side modules that draw bars import tqdm.auto where they draw them, not at import
    for path in (REPO / "labkit").rglob("*.py"):
        if {"grader", "mutants"} & set(path.relative_to(REPO / "labkit").parts):
            continue  # the instructor's tools: never imported in a lesson's kernel
        tree = ast.parse(path.read_text())
        top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
        names = [a.name for n in top for a in n.names] + [n.module or "" for n in top if isinstance(n, ast.ImportFrom)]
        assert not [n for n in names if n.startswith("tqdm")], path


@pytest.mark.parametrize("lesson", registry.STEMS)
def test_setup_line_names_mujoco_only_where_the_lesson_renders(lesson, capsys):
    import labkit

    labkit.setup(0, lesson=lesson)
    ready = capsys.readouterr().out
    assert ready.startswith("labkit ready")
    assert ("MuJoCo GL" in ready) == ("MUJOCO_GL" in registry.COURSE[lesson]), ready


def test_report_student_is_saved_in_the_notebook_and_shown(tmp_path, capsys):
    from labkit.cli import main

    nb = toy_solution()
    nb.metadata["labkit"]["student"] = ""
    path = write(nb, tmp_path / "01_l2_regularization.ipynb")
    assert main(["report", str(path), "-o", str(tmp_path / "a.html")]) == 0
    err = capsys.readouterr().err
    assert f'labkit report {path} --student "Your Name"' in err  # no name: it says how to add it
    assert "not filled in" in (tmp_path / "a.html").read_text()

    assert main(["report", str(path), "--student", "  Ada   Lovelace (al123) ", "-o", str(tmp_path / "b.html")]) == 0
    assert "saved the name 'Ada Lovelace (al123)'" in capsys.readouterr().err
    saved = nbformat.read(str(path), as_version=4)
    assert saved.metadata["labkit"]["student"] == "Ada Lovelace (al123)"
    assert saved.cells == nb.cells and saved.metadata["labkit"]["lesson"] == nb.metadata["labkit"]["lesson"]
    assert "<dd>Ada Lovelace (al123)</dd>" in (tmp_path / "b.html").read_text()

    assert main(["report", str(path), "-o", str(tmp_path / "c.html")]) == 0  # given once: kept
    assert capsys.readouterr().err == "" and "Ada Lovelace (al123)" in (tmp_path / "c.html").read_text()
    assert main(["report", str(path), "--student", " "]) == 2


def test_report_student_on_a_notebook_without_labkit_metadata(tmp_path):
    from labkit.report.cli import main

    path = tmp_path / "plain.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell("# hi")]), str(path))
    assert main([str(path), "--student", "Grace Hopper"]) == 0
    assert nbformat.read(str(path), as_version=4).metadata["labkit"] == {"student": "Grace Hopper"}


def test_a_bar_over_the_optimizer_steps_of_a_students_loop():
    """#36: a cell whose loop is the student's own function (lesson 02's 30 000-epoch fit) shows progress:
    labkit.progress.optimizer_steps counts the steps any torch optimizer takes inside the block, and only there."""
    import torch

    from labkit.progress import optimizer_steps

    w = torch.nn.Parameter(torch.zeros(3))
    opt = torch.optim.Adam([w], lr=0.1)
    with optimizer_steps(25, "fit") as bar:
        for _ in range(25):
            opt.zero_grad()
            (w - 1).pow(2).sum().backward()
            opt.step()
    assert bar.n == 25 and bar.total == 25
    opt.step()  # outside the block: no bar counts it
    assert bar.n == 25
