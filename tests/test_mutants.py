"""``labkit mutants`` on a small fixed sample of every lesson (issue 25): no mutant of one exercise docks
another (a cascade is a grader bug), and the sample's killed share stays at or above what the table in
docs/mutants.md records for it (FLOORS: measured with the same sample and seed)."""
from __future__ import annotations

import pytest
from conftest import REPO

from labkit import contract
from labkit.mutants.run import run

pytestmark = [pytest.mark.slow]
SAMPLE, SEED = 2, 0          # two mutants per exercise, the same ones every run
FLOORS = {                   # lesson -> killed / counted of that sample, as measured (docs/mutants.md)
    "01_l2_regularization": 8 / 9,
}
LESSONS = [s for s in contract.LESSONS if (REPO / "solutions" / f"{s}.ipynb").exists() and s in FLOORS]


@pytest.mark.parametrize("lesson", LESSONS)
def test_mutant_sample_is_caught_without_cascades(lesson, tmp_path):
    data = run(lesson, tmp_path / "mutants", jobs=2, max_per_exercise=SAMPLE, seed=SEED, root=REPO, progress=False)
    assert not data["cascades"], data["cascades"]
    assert not [m for m in data["mutants"] if m["verdict"] == "not-graded"], "every mutant is graded"
    share = data["killed"] / max(data["counted"], 1)
    assert share >= FLOORS[lesson], (f"{lesson}: {data['killed']}/{data['counted']} killed, below the recorded "
                                     f"{FLOORS[lesson]:.2f}; survivors in {tmp_path / 'mutants' / 'mutants.md'}")
    assert (tmp_path / "mutants" / "mutants.md").read_text().startswith(f"# Mutants of {lesson}")
