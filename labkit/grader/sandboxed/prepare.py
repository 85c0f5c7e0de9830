"""Step 2, prepare: strip outputs and the student's own injected cells; inject grading parameters
after the ``parameters`` cell, and a guard cell first that saves pristine builtins, numpy and torch
under a per-run name so probes can undo a submission's monkeypatching before calling its code."""

from __future__ import annotations

import nbformat

from labkit import contract

GUARD_TAG = "labkit-guard"
_GUARD = """import builtins as _b, numpy as _np, torch as _t
globals()[{name!r}] = {{_m: dict(vars(_m)) for _m in (_b, _np, _np.random, _t, _t.Tensor, _t.nn.Module)}}
del _b, _np, _t"""


def prepare(nb, parameters: dict, guard: str | None = None):
    nb = contract.clear_outputs(nb)
    nb.cells = [c for c in nb.cells if GUARD_TAG not in contract.tags(c)]
    nb = contract.inject_parameters(nb, parameters)
    if guard:
        cell = nbformat.v4.new_code_cell(_GUARD.format(name=guard))
        cell.metadata["tags"] = [GUARD_TAG, contract.HIDE_TAG]
        nb.cells.insert(0, cell)
    return nb
