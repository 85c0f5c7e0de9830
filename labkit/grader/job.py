"""THE job function: what a worker does with one job, wherever it runs.

    run(job, slot) -> Graded          a grading job (:class:`labkit.grader.records.results.Job`)
    run(job, slot) -> evidence        a reference job (:class:`labkit.grader.records.results.ReferenceJob`;
                                      with ``also``: seed -> evidence; with ``submission``: (evidence, Graded))

The process pool (:mod:`labkit.grader.backends.pool`), a Dask worker (:mod:`labkit.grader.backends.dask_cluster`) and a
Gradescope container (:mod:`labkit.grader.backends.gradescope`) all call :func:`run`; they differ only in how they
get the sandbox uid ``slot`` (a pool worker holds one for its lifetime, the others claim one per job,
:mod:`labkit.grader.backends.uid_slots`). A job is plain data: the lesson record travels inside it, the solution
notebook's bytes inside a reference job, so the machine that runs it need not hold the course.
"""

from __future__ import annotations

from dataclasses import replace

from labkit.grader.records.results import Job, ReferenceJob


def run(job: Job | ReferenceJob, slot: int):
    """Run ``job`` in sandbox uid slot ``slot``. A grading job never raises (a grader bug is a status);
    a reference job raises when the solution fails its own probes (the instructor's problem)."""
    job = replace(job, mask=local_mask(job.mask))
    if isinstance(job, ReferenceJob) and job.submission is not None:  # the solution, submitted: one run for both
        from labkit.grader.submission import grade_as_reference

        return grade_as_reference(replace(job, submission=replace(job.submission, mask=job.mask)), slot)
    if isinstance(job, ReferenceJob):
        from labkit.grader.judging.reference import compute

        return compute(job.lesson, job.seed, job.limits, slot, job.mask, job.solution, job.also, job.redraw)
    from labkit.grader.submission import grade_submission

    return grade_submission(job, slot)


def local_mask(mask) -> tuple:
    """The head's mask plus the instructor folders of the course this labkit is installed from on *this*
    machine (a cluster node's own clone, if it has one; on the head's machine they are in it already)."""
    from labkit.registry import course_root

    root = course_root()
    return tuple(sorted(set(map(str, mask)) | {str(root / d) for d in ("solutions", "tests")}))
