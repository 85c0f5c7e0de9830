"""Sandbox uid slots claimed per job, for graders that are not a ``-j`` pool worker.

A ``-j`` pool worker claims one slot for its lifetime (:mod:`labkit.grader.backends.pool`): it grades one
submission at a time. A Dask worker runs as many jobs at once as it has threads, and a Gradescope
container or ``labkit gradescope``'s build grades in the calling process, so there each job holds a
slot only while it runs (:func:`slot`). Both kinds use the same lock files (``/tmp/labkit-slots/N.lock``),
so no two kernels on one machine ever share a uid, whoever started them: leftovers are killed by uid.
"""

from __future__ import annotations

import fcntl
import threading
from contextlib import contextmanager
from pathlib import Path

LOCK_DIR = Path("/tmp/labkit-slots")
SLOTS = 1000

_free: list = []  # (slot, open lock file) this process holds and no job uses now
_guard = threading.Lock()


def holds(slot: int) -> bool:
    """Whether this process holds ``slot``'s lock: only then may it start kernels as its uid, since a
    sandbox's cleanup kills every process of that uid (another run's kernels, were it not held)."""
    from labkit.grader.sandboxed.execute import HELD_SLOTS

    return slot in HELD_SLOTS


def _claim(start: int = 0) -> tuple[int, object]:
    """The first slot from ``start`` on that no process on this machine holds; its leftovers (a killed
    run's) are removed. Used per job here and, once per lifetime, by ``-j`` pool workers."""
    LOCK_DIR.mkdir(mode=0o755, exist_ok=True)
    for n in ((start + i) % SLOTS for i in range(SLOTS)):
        f = open(LOCK_DIR / f"{n}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _reclaim(n)
        from labkit.grader.sandboxed.execute import HELD_SLOTS

        HELD_SLOTS.add(n)
        return n, f
    raise RuntimeError(f"all {SLOTS} sandbox uid slots of this machine are in use")


def _reclaim(slot: int) -> None:
    """The slot's lock is ours, so no live run uses its uid: kill what a killed run left running as
    that uid and delete its sandbox folders."""
    import os
    import shutil
    import tempfile

    from labkit.grader.sandboxed.execute import Sandbox
    from labkit.grader.sandboxed.limits import Limits

    uid = Limits().base_uid + slot
    if os.geteuid() != 0:
        return
    Sandbox(Path("/nonexistent"), uid, uid, Limits()).kill_leftovers()
    for d in Path(tempfile.gettempdir()).glob("labkit-run-*"):
        try:
            if d.stat().st_uid == uid:
                shutil.rmtree(d, ignore_errors=True)
        except OSError:
            pass


@contextmanager
def slot():
    """A uid slot for one job, held by this process until the job ends (then reused by its next job)."""
    with _guard:
        held = _free.pop() if _free else None
    if held is None:
        held = _claim()
    try:
        yield held[0]
    finally:
        with _guard:
            _free.append(held)


def preflight(limits, mask) -> str:
    """At the start of a run: a throwaway sandbox on a slot of its own, measured; the sentence, or
    :class:`Unavailable` with what is wrong and the fix."""
    from labkit.grader.sandboxed.execute import Sandbox

    with slot() as n:
        sb = Sandbox.create(None, None, limits, n, list(mask))
        sb.cleanup(prestart=False)
    return sb.isolation
