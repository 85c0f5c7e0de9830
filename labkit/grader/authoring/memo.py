"""``by_content``: a judge-side computation done once per grading process for the same inputs.

A judge that simulates (lesson 02 walks a policy under pushes in MuJoCo) pays seconds per submission, and part
of it is the same every time: the reference's walk is judged against every student of a run, and a student whose
exercise is the solution's produces the reference's bytes. The simulation is a pure function of its inputs, so a
result keyed on a digest of the inputs' values is exact, never stale: different values are a different key.
"""

from __future__ import annotations

import functools
import hashlib
from collections import OrderedDict

import numpy as np


def _feed(h, x) -> None:
    """Every value ``x`` holds, with its type and shape, into the hash (arrays by their bytes)."""
    if isinstance(x, np.ndarray) or type(x).__module__ == "numpy":
        a = np.asarray(x)
        h.update(f"nd{a.dtype.str}{a.shape}".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    elif isinstance(x, (list, tuple)):
        h.update(f"{type(x).__name__}{len(x)}(".encode())
        for item in x:
            _feed(h, item)
        h.update(b")")
    elif isinstance(x, dict):
        h.update(f"dict{len(x)}(".encode())
        for k in sorted(x, key=repr):
            _feed(h, k)
            _feed(h, x[k])
        h.update(b")")
    elif x is None or isinstance(x, (bool, int, float, str, bytes)):
        h.update(f"{type(x).__name__}:{x!r};".encode())
    else:  # a dataclass or other plain record: its repr names every field
        h.update(f"{type(x).__qualname__}:{x!r};".encode())


def content_key(*args, **kwargs) -> str:
    """A digest of the arguments' values (numpy arrays by dtype, shape and bytes)."""
    h = hashlib.sha256()
    _feed(h, (args, kwargs))
    return h.hexdigest()


def by_content(fn=None, *, size: int = 64):
    """Decorate a pure function of plain values and arrays: a second call with equal inputs returns the first
    call's result (the ``size`` latest kept per process). A call that raises is not kept."""
    if fn is None:
        return functools.partial(by_content, size=size)
    kept: OrderedDict = OrderedDict()

    @functools.wraps(fn)
    def remembered(*args, **kwargs):
        key = content_key(*args, **kwargs)
        if key in kept:
            kept.move_to_end(key)
            return kept[key]
        out = kept[key] = fn(*args, **kwargs)
        while len(kept) > size:
            kept.popitem(last=False)
        return out

    remembered.cache_clear = kept.clear
    return remembered
