"""The code lints and is formatted (issue 33: code that reads like code): ``ruff check .`` and
``ruff format --check .`` pass in the repository root, under pyproject.toml's ``[tool.ruff]`` (line length 120;
the notebooks excluded). Ruff is pinned in environment.txt; without it the test skips here and fails in CI."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import pytest
from conftest import REPO, require


@pytest.mark.parametrize("command", [["check", "."], ["format", "--check", "."]], ids=["check", "format"])
def test_ruff(command):
    require(importlib.util.find_spec("ruff") is not None, "ruff is not installed: pip install -r environment.txt")
    run = subprocess.run(
        [sys.executable, "-m", "ruff", *command], cwd=REPO, capture_output=True, text=True, timeout=300
    )
    passed = run.returncode == 0
    assert passed, f"ruff {' '.join(command)} failed (exit {run.returncode}):\n{run.stdout}{run.stderr}"
