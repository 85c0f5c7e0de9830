"""``labkit grade --dask`` (issue 12): the same portable jobs on a Dask cluster write the grades.csv and
results of a ``-j 2`` run with the same seed; resume skips what is recorded; sandbox uid slots are
claimed per running job, so two jobs at once never share a uid.

All grading runs use the toy course through the real ``labkit grade`` command (the mixed class of
tests/test_grader_scale.py: right, wrong, raising, kernel-killing and invalid notebooks).
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import pytest
from conftest import REPO, TOY, read_grades
from test_grader_scale import KINDS, STATUS, graded_states, make_class, results_json

from labkit.grader.backends import dask_cluster as dask_backend
from labkit.grader.backends import uid_slots

SEED = 77


def grade(subs, out, *how) -> subprocess.CompletedProcess:
    cmd = [
        sys.executable,
        "-m",
        "labkit",
        "grade",
        "--root",
        str(TOY.relative_to(REPO)),
        str(subs),
        "-o",
        str(out),
        "--seed",
        str(SEED),
        "--quiet",
        *how,
    ]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def test_dask_local_2_writes_the_csv_of_j_2_and_resumes(tmp_path):
    subs = make_class(tmp_path / "subs")
    with_pool = grade(subs, tmp_path / "out-j", "-j", "2")
    on_dask = grade(subs, tmp_path / "out-dask", "--dask", "local:2")
    assert (tmp_path / "out-dask" / "grades.csv").read_bytes() == (tmp_path / "out-j" / "grades.csv").read_bytes()
    rows = read_grades(tmp_path / "out-dask")
    for kind, (_, _, points) in KINDS.items():  # and they are the right grades, not two equal failures
        assert rows[kind]["status"] == STATUS.get(kind, "graded"), (kind, rows[kind])
        assert points is None or {e: float(rows[kind][e]) for e in points} == points, (kind, rows[kind])
    assert results_json(tmp_path / "out-dask") == results_json(tmp_path / "out-j")  # messages too
    assert on_dask.stdout.splitlines()[0] == with_pool.stdout.splitlines()[0] == f"graded {len(KINDS)} submission(s)"
    assert on_dask.stdout == with_pool.stdout.replace("out-j", "out-dask")  # the same summary table
    before = graded_states(tmp_path / "out-dask")
    assert len(before) == len(KINDS) - 1  # all but the invalid notebook went through a kernel
    grade(subs, tmp_path / "out-dask", "--dask", "local:2")  # resume: everything is recorded already
    assert graded_states(tmp_path / "out-dask") == before, "a recorded submission was graded again"
    assert not list((tmp_path / "out-dask").rglob(".*.tmp"))


def _hold_slot(seconds: float) -> int:
    with uid_slots.slot() as n:
        time.sleep(seconds)
        return n


def test_dask_workers_claim_a_slot_per_running_job():
    """Two workers of a local:2 cluster grading at once hold different uid slots (lock files shared
    with -j pool workers); a job that ends gives its slot back to its worker's next job."""
    with dask_backend.pool("local:2") as pool:
        a, b = pool.client.submit(_hold_slot, 2.0, pure=False), pool.client.submit(_hold_slot, 2.0, pure=False)
        first = {a.result(), b.result()}
        assert len(first) == 2
        again = pool.client.gather([pool.client.submit(_hold_slot, 0.1, pure=False) for _ in range(4)])
        assert set(again) <= first
        assert not hasattr(pool, "submit")  # jobs go in as records through run(job): one job function, no dispatch


def test_threads_of_one_process_hold_different_slots():
    """A Dask worker with several threads runs several jobs in one process: each gets its own slot."""
    got, start = [], threading.Barrier(3)

    def job():
        with uid_slots.slot() as n:
            start.wait(timeout=10)
            got.append(n)
            start.wait(timeout=10)

    threads = [threading.Thread(target=job) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(set(got)) == 3


def test_dask_addresses():
    assert dask_backend.local_workers("local:3") == 3
    assert dask_backend.local_workers("tcp://10.0.0.5:8786") is None
    for bad in ("local:", "local:0", "local:two"):
        with pytest.raises(ValueError, match="local:N"):
            dask_backend.local_workers(bad)
