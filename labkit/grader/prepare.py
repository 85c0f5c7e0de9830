"""Step 2, prepare: strip outputs and the student's own injected cells; inject grading parameters."""
from __future__ import annotations

from labkit import contract


def prepare(nb, parameters: dict):
    nb = contract.clear_outputs(nb)
    for cell in nb.cells:
        cell.pop("attachments", None) if cell.cell_type == "code" else None
    return contract.inject_parameters(nb, parameters)
