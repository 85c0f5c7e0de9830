"""``labkit grade PATHS -o OUT --dask ADDRESS``: the same portable jobs on a Dask cluster.

The head process (:mod:`labkit.grader.pipeline`) does what it does with ``-j``: it finds the
submissions, skips those already graded (resume), keeps the tqdm bar, and alone writes records,
feedback and grades.csv, atomically. Only where the jobs run changes: :func:`pool` is a
``concurrent.futures`` executor over a ``distributed.Client``, so the pipeline submits the very
jobs it gives its process pool and waits on the same kind of futures.

On a worker, each job runs the one job function (:func:`labkit.grader.job.run`) of plain data, as on a
pool worker. What differs:

* a Dask worker runs as many jobs at once as it has threads, so each job claims its own sandbox uid
  slot while it runs (:mod:`labkit.grader.backends.uid_slots`), not one per process;
* no whole-submission SIGALRM (jobs run in worker threads); the per-cell, notebook and probe timeouts
  still bound every kernel.

A cluster node need not hold the course folder: jobs carry the lesson record (hidden tests included)
and a reference job the solution notebook's bytes.

``ADDRESS`` is a scheduler (``tcp://host:8786``) or ``local:N``: a ``LocalCluster`` of N worker
processes, one thread each, on this machine. Workers need this labkit version installed (checked
when the run starts) and the course's environment.
"""

from __future__ import annotations

import logging
from contextlib import contextmanager

from distributed import WorkerPlugin

import labkit
from labkit.grader.backends import uid_slots
from labkit.grader.backends.pool import ExecutorBackend, warm_up

PLUGIN = "labkit-grader"


def local_workers(address: str) -> int | None:
    """N for ``local:N``; None for a scheduler address. ``ValueError`` for ``local:`` without a count."""
    if not address.startswith("local:"):
        return None
    n = address.split(":", 1)[1]
    if not n.isdigit() or int(n) < 1:
        raise ValueError(f"--dask {address}: write local:N with N ≥ 1 worker processes, e.g. local:4")
    return int(n)


class WarmUp(WorkerPlugin):
    """Each worker imports what every job needs (nbformat's validator, nbclient) once, when it starts."""

    def setup(self, worker=None):
        warm_up()


# ------------------------------------------------------------------------------ worker side
def run(job):
    """The cluster's job: :func:`labkit.grader.job.run` in a uid slot claimed for this job only (a Dask
    worker runs as many jobs at once as it has threads)."""
    from labkit.grader import job as job_function

    with uid_slots.slot() as n:
        return job_function.run(job, n)


def _facts(sandboxed: bool) -> dict:
    """What the head checks of each worker before sending jobs: its labkit, and whether it can start the
    kernel's sandbox (the head's own bwrap says nothing about a cluster node's)."""
    from labkit.grader.sandboxed import sandbox
    from labkit.grader.sandboxed.limits import Limits

    facts = {"labkit": labkit.__version__, "sandbox": None}
    try:
        if sandboxed:
            sandbox.check()
        uid_slots.preflight(Limits(sandbox=sandboxed), [])  # a kernel as this node's grading uid, never root
    except sandbox.Unavailable as exc:
        facts["sandbox"] = str(exc)
    return facts


# ------------------------------------------------------------------------------ head side
class DaskPool(ExecutorBackend):
    """The pipeline's backend over a Dask client (a worker claims a uid slot per job), as
    :class:`labkit.grader.backends.pool.ProcessPool`."""

    _job = staticmethod(run)

    def __init__(self, client):
        self.client = client
        self._ex = client.get_executor(pure=False)  # two identical notebooks are still two jobs


@contextmanager
def pool(address: str, limits=None):
    """A :class:`DaskPool` on the scheduler at ``address`` (or a ``local:N`` cluster started here,
    closed on exit). Refuses workers whose labkit differs from this one (the grades would too) and,
    unless ``limits.sandbox`` is False, workers that cannot start the kernel's sandbox."""
    from distributed import Client, LocalCluster

    n = local_workers(address)
    cluster = None
    if n is not None:
        # One thread per process: N kernels at once, like -j N. No memory limit on the worker
        # process: each kernel has its own (Limits.memory_bytes), and a nanny restart would kill it.
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            memory_limit=0,
            silence_logs=logging.ERROR,
        )
    try:
        client = Client(cluster if cluster is not None else address)
    except OSError as exc:  # no scheduler there (a timeout is an OSError too)
        raise RuntimeError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        client.register_plugin(WarmUp(), name=PLUGIN)
        facts = client.run(_facts, limits is None or limits.sandbox)
        other = {w: f["labkit"] for w, f in facts.items() if f["labkit"] != labkit.__version__}
        if other:
            raise RuntimeError(
                f"Dask workers run another labkit ({other}); this is {labkit.__version__}: "
                "install the same labkit on every worker"
            )
        for w, f in facts.items():
            if f["sandbox"]:
                raise RuntimeError(f"Dask worker {w}: {f['sandbox']}")
        with DaskPool(client) as p:
            yield p
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
