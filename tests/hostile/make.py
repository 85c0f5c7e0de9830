"""Write the hostile notebooks of ``cases.py`` into a folder (default: tests/hostile/notebooks).

Each goes to ``<folder>/<case>/01_l2_regularization.ipynb`` so the student id is the case name.
The 50 MB notebook is built at test time only (not committed).
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import nbformat

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]

from cases import CASES
from conftest import toy_solution, with_cell

from labkit import contract

STEM = "01_l2_regularization"


def _files() -> dict:
    sol = toy_solution()
    text = contract.dumps(sol)
    v3 = nbformat.writes(nbformat.convert(copy.deepcopy(sol), 3))
    other = copy.deepcopy(sol)
    other.metadata["labkit"]["lesson"] = "03_maze_dqn"
    renamed = copy.deepcopy(sol)
    for c in renamed.cells:
        c.metadata.pop("labkit", None) if contract.meta(c).get("exercise") else None
    deleted = copy.deepcopy(sol)
    deleted.cells = [c for c in deleted.cells if contract.meta(c).get("exercise") != "q2_add"]
    return {
        "invalid_json": text.replace('"cells": [', '"cells": [,', 1).encode(),
        "truncated": text.encode()[: len(text) // 2],
        "nbformat3": v3.encode(),
        "other_lesson": contract.dumps(other).encode(),
        "renamed_exercise_cell": contract.dumps(renamed).encode(),
        "deleted_exercise_cell": contract.dumps(deleted).encode(),
        "non_utf8": text.encode().replace(b"Toy", b"T\xff\xfey", 1),
        "empty": b"",
    }


def huge_outputs(mb: int = 50) -> bytes:
    nb = toy_solution()
    blob = "A" * 2**20
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs = [
                nbformat.v4.new_output("display_data", data={"image/png": blob}) for _ in range(mb // 4 + 1)
            ]
    return json.dumps(nbformat.from_dict(nb)).encode()


def build(folder: Path, with_huge: bool = False) -> dict[str, Path]:
    files = _files()
    paths = {}
    for name, (how, where, source, _expected, _status) in CASES.items():
        path = folder / name / f"{STEM}.ipynb"
        path.parent.mkdir(parents=True, exist_ok=True)
        if how == "file":
            if source == "huge_outputs":
                if not with_huge:
                    continue
                data = huge_outputs()
            else:
                data = files[source]
            path.write_bytes(data)
        else:
            nb = with_cell(toy_solution(), source, **({"after": where} if how == "after" else {"replace": where}))
            path.write_text(contract.dumps(nb), encoding="utf-8")
        paths[name] = path
    return paths


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "notebooks"
    print(f"wrote {len(build(out))} notebooks to {out}")
