"""The process pool of ``labkit grade -j N``: N spawned worker processes, each with a sandbox uid slot
for its lifetime, running the one job function (:func:`labkit.grader.job.run`).

:class:`ProcessPool` is the backend the pipeline uses without ``--dask`` (the Dask one is
:class:`labkit.grader.backends.dask_cluster.DaskPool`): ``run(job)`` returns a future of the job's answer. The
head process alone writes records (:mod:`labkit.grader.pipeline`).
"""

from __future__ import annotations

import logging
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from labkit.registry import course_root

# This worker process's lifetime slot: set once by the pool's initializer (one job at a time per process).
_slot = {"n": 0, "lock": None}


def _init_worker(counter) -> None:
    """Claim a sandbox uid slot for this worker's lifetime. A lock file per slot keeps two grader runs
    on one machine (or two workers) from sharing a uid, since leftovers are killed by uid."""
    from labkit.grader.backends import uid_slots

    with counter.get_lock():
        start = counter.value
        counter.value += 1
    n, f = uid_slots._claim(start)  # the same lock files as per-job slots (Dask, Gradescope)
    _slot.update(n=n, lock=f)
    logging.basicConfig(level=logging.WARNING)


def _mask(root: Path, out: Path) -> list[str]:
    """Folders the kernel must not see: instructor files of this course and of the installed one,
    and the output folder."""
    tops = {root.resolve(), course_root()}
    return sorted({str(t / d) for t in tops for d in ("solutions", "tests")} | {str(out.resolve())})


def warm_up() -> None:
    """Import what every submission needs once per worker, not per submission (nbformat and its
    JSON-schema validator, nbclient, the feedback page's nbconvert)."""
    import nbformat

    from labkit.grader.records import feedback_page  # noqa: F401 — imported to load it (nbclient, jupyter_client)
    from labkit.grader.sandboxed import evidence  # noqa: F401 — imported to load it

    nbformat.validate(nbformat.v4.new_notebook())  # builds and caches the schema validator
    try:
        import labkit.report  # noqa: F401 — imported to load it (nbconvert, the feedback page's renderer)
    except ImportError:
        pass  # feedback_page falls back to plain nbconvert


def init(counter) -> None:
    """The pool's initializer: a uid slot, then the imports."""
    _init_worker(counter)
    warm_up()


def run(job):
    """The pool's job: :func:`labkit.grader.job.run` in this worker's lifetime slot."""
    from labkit.grader import job as job_function

    return job_function.run(job, _slot["n"])


class ExecutorBackend:
    """What the pipeline needs of a backend: ``run(job)`` -> a ``concurrent.futures`` future of the job's
    answer, and a ``with`` block that waits for the jobs at its end. ``self._ex``: the executor; ``_job``:
    the function a worker runs (the job function, reached in the way this backend gets its uid slot)."""

    _ex = None
    _job = None

    def run(self, job):
        return self._ex.submit(type(self)._job, job)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._ex.shutdown(wait=True)


class ProcessPool(ExecutorBackend):
    """``jobs_n`` spawned worker processes, each holding one uid slot for its lifetime."""

    _job = staticmethod(run)

    def __init__(self, jobs_n: int):
        ctx = mp.get_context("spawn")
        self._ex = ProcessPoolExecutor(
            max_workers=max(1, jobs_n), mp_context=ctx, initializer=init, initargs=(ctx.Value("i", 0),)
        )
