"""Every ``labkit`` command that needs an optional extra names it and exits 2 — never a traceback
(issue 24 item 3). Each case runs the real command in a fresh Python with the extra's module blocked
(``sys.modules[name] = None``, as if ``pip install labkit`` had left it out)."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest
from conftest import REPO

from labkit import cli

NB = str(REPO / "lessons" / "01_l2_regularization.ipynb")


def run_blocked(blocked: list[str], argv: list[str], cwd) -> subprocess.CompletedProcess:
    code = (
        "import sys\n"
        f"for name in {blocked!r}:\n    sys.modules[name] = None\n"
        "from labkit.cli import main\n"
        f"sys.exit(main({argv!r}))\n"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd, timeout=120)


@pytest.mark.parametrize(
    "argv, blocked, extra",
    [
        (["report", NB, "-o", "r.html"], ["nbconvert"], "reports"),
        (["report", NB, "-o", "r.html", "--pdf"], ["latex2mathml"], "reports"),
        (["grade", NB, "-o", "out"], ["nbclient"], "grader"),
        (["grade", NB, "-o", "out"], ["nbconvert"], "reports"),  # the feedback pages are reports
        (["grade", NB, "-o", "out", "--dask", "local:1"], ["distributed"], "dask"),
        (["gradescope", "01_l2_regularization", "-o", "a.zip"], ["jupyter_client"], "grader"),
    ],
    ids=["report", "report-pdf", "grade-grader", "grade-reports", "grade-dask", "gradescope"],
)
def test_missing_extra_is_named_exit_2(tmp_path, argv, blocked, extra):
    proc = run_blocked(blocked, argv, tmp_path)
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert f'pip install "labkit[{extra}]"' in proc.stderr
    assert "Traceback" not in proc.stderr and "ModuleNotFoundError" not in proc.stderr
    assert list(tmp_path.iterdir()) == []  # refused before writing anything


def test_module_missing_deeper_is_named_too(tmp_path):
    """A package found missing only once the command runs (here nbconvert's own dependency): its
    name and an install command, exit 2, no traceback."""
    proc = run_blocked(["mistune"], ["report", NB, "-o", "r.html"], tmp_path)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "'mistune'" in proc.stderr and "pip install" in proc.stderr and "Traceback" not in proc.stderr


def test_installed_extras_are_not_refused():
    """With the course's environment every extra a command needs is there: no false refusal."""
    for cmd in ("release", "grade", "gradescope", "report"):
        assert cli.missing_extras(argparse.Namespace(cmd=cmd, dask=None)) == [], cmd
    assert set(cli.EXTRAS) <= {"grader", "reports", "dask", "atari", "lab", "dev"}
    pyproject = (REPO / "pyproject.toml").read_text()
    for extra in cli.EXTRAS:
        assert f"\n{extra} = [" in pyproject, extra  # each named extra exists, so the hint installs it
