"""What hidden-check judges use (``tests/autograder/NN_name.py``): checks that compare evidence
from the student's kernel with the reference, with messages that never reveal expected values."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labkit.grader.probe import Unsupported


@dataclass(frozen=True)
class Check:
    passed: bool
    what: str          # what was checked, e.g. "J_L2 of random weights"
    message: str = ""  # why it failed: actionable, without the expected value


class Unusable(Exception):
    """Evidence of the wrong type or shape: the judge gives up on this check."""


@dataclass(frozen=True)
class Context:
    seed: int
    lesson: str

    def rng(self, name: str = "") -> np.random.Generator:
        import zlib

        return np.random.default_rng([self.seed, zlib.crc32(name.encode())])


def _describe(v) -> str:
    if isinstance(v, Unsupported):
        return f"a {v.what} object"
    if isinstance(v, np.ndarray):
        return f"an array of shape {tuple(v.shape)}"
    return f"a {type(v).__name__}"


def array(got, key=None, shape=None) -> np.ndarray:
    """The evidence at ``got[key]`` as a float64 array (checked shape), else ``Unusable``."""
    v = got
    if key is not None:
        if not isinstance(got, dict) or key not in got:
            raise Unusable(f"no value for {key!r} came back from your code")
        v = got[key]
    if isinstance(v, (bool, int, float)) and not isinstance(v, bool):
        v = np.asarray(float(v))
    elif isinstance(v, list):
        try:
            v = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise Unusable(f"expected numbers but got a list of mixed values") from None
    if not isinstance(v, np.ndarray):
        raise Unusable(f"expected numbers (a float, an array or a tensor) but got {_describe(v)}")
    v = v.astype(np.float64)
    if shape is not None and tuple(v.shape) != tuple(shape):
        raise Unusable(f"expected shape {tuple(shape)} but got shape {tuple(v.shape)}")
    return v


def close(got, ref, key, what: str, rtol: float = 1e-5, atol: float = 1e-8) -> Check:
    """``got[key]`` equals ``ref[key]`` in shape and, within tolerance, in value."""
    try:
        r = array(ref, key)
        g = array(got, key, shape=r.shape)
    except Unusable as exc:
        return Check(False, what, str(exc))
    if not np.all(np.isfinite(g)) and np.all(np.isfinite(r)):
        return Check(False, what, "your result contains NaN or inf")
    if np.allclose(g, r, rtol=rtol, atol=atol, equal_nan=True):
        return Check(True, what)
    err = float(np.max(np.abs(g - r) / (atol + rtol * np.abs(r) + 1e-300)))
    return Check(False, what, f"values differ from the reference beyond tolerance (worst element off by "
                              f"{err:.3g}× the allowed error)")


def check(passed, what: str, hint: str = "") -> Check:
    return Check(bool(passed is True or (isinstance(passed, (bool, np.bool_)) and bool(passed))), what,
                 "" if passed else hint)
