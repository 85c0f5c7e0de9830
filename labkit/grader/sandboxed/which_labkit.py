"""The grader and its kernels must run the same labkit.

The grader imports labkit by its own ``sys.path`` (its working folder when started with ``python -m``,
``PYTHONPATH``); a kernel is ``sys.executable`` started from its own folder with a scrubbed environment,
so it imports the labkit installed in that interpreter. When the two differ, the probes the grader sends
meet another labkit in the kernel (``No module named labkit.gridworld``, a reference that "fails its own
probes"), and in a Gradescope container the grader's copy must stay readable to the kernel. So grading
refuses at its start, naming both folders (:func:`check_same_labkit`): ``labkit grade``, the Gradescope
zip's ``run_autograder`` and ``setup.sh``'s ``--check``, and ``labkit gradescope``'s build.
"""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

from labkit.grader.sandboxed.sandbox import Unavailable, _python_facts


class LabkitMismatch(Unavailable):
    """The kernel would import another labkit than the grader's (or none); the message names both."""


def grader_labkit() -> str:
    """The labkit package folder this process imported."""
    import labkit

    return str(Path(labkit.__file__).resolve().parent)


def kernel_labkit() -> str | None:
    """The labkit package folder a fresh interpreter of ``sys.executable`` finds when started as a kernel
    is (from ``/``, no ``PYTHON*`` variables); None if it finds none."""
    return _python_facts().get("kernel_labkit")


@functools.lru_cache(maxsize=1)
def check_same_labkit() -> str:
    """The one labkit folder of the grader and its kernels, or :class:`LabkitMismatch`: what each imports,
    and the fix. Costs one interpreter start per process (shared with the sandbox's allowlist)."""
    mine, theirs = grader_labkit(), kernel_labkit()
    if theirs is not None and os.path.realpath(theirs) == os.path.realpath(mine):
        return mine
    course = Path(mine).parent
    install = (
        f"{sys.executable} -m pip install {'-e ' if (course / '.git').exists() else ''}{course}"
        if (course / "pyproject.toml").is_file()
        else f"{sys.executable} -m pip install labkit"
    )
    kernel = f"imports labkit from {theirs}" if theirs else "cannot import labkit at all"
    raise LabkitMismatch(
        f"this grader imported labkit from {mine}, but a kernel of {sys.executable} (started as every kernel is: "
        f"from /, without PYTHON* variables) {kernel}; the grader's probes would meet another labkit. "
        f"Run the grader with that interpreter's own labkit (no PYTHONPATH, not from a folder holding a labkit/ "
        f"copy: e.g. cd / && {sys.executable} -I -m ...), or install this one into it: {install}"
    )
