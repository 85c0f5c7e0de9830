"""Step 4, probe: call the student's exercise functions in the kernel, read back plain data.

Each probe gets its own nonce; the evidence comes back as one display message of the MIME type
``MIME`` carrying that nonce, in the probe cell's own outputs only. A submission's probes go to the
kernel in one execute request where they can (:func:`batch_code`, :func:`batches`). The grader reads at most
``evidence_bytes`` of it and decodes JSON (never pickle, never eval).
"""

from __future__ import annotations

import base64
import inspect
import json
import secrets
import textwrap
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

KERNEL_SIDE = (Path(__file__).with_name("kernel_side.py")).read_text()
# the labkit a probe imports, fresh from its files (the kernel imports this same one: which_labkit checks it)
LABKIT_DIR = str(Path(__file__).resolve().parent.parent.parent)
_DTYPES = {"|b1": np.bool_, "<i8": np.int64, "<f8": np.float64}


class Unsupported:
    """A value the kernel could not send as plain data (its type name only)."""

    def __init__(self, what: str):
        self.what = str(what)[:100]

    def __repr__(self):
        return f"<unsupported {self.what}>"


def probe_seed(seed: int, exercise: str, draw: int = 0) -> int:
    """The seed of ``exercise``'s probe inputs under run seed ``seed``. ``draw`` > 0: the ``draw``-th
    redraw, used when the reference solution itself would lose points on the first draw (the inputs then
    come from the name ``"<exercise>#<draw>"``; :func:`labkit.grader.sandboxed.evidence.collect`'s ``settle``)."""
    name = exercise if not draw else f"{exercise}#{int(draw)}"
    return int(seed) * 1_000_003 + zlib.crc32(name.encode()) % 1_000_003


MIME = "text/x-labkit-evidence"


def trusted_for(exercise: str, uses: list[str], sources: dict) -> list:
    """``[(names, source), ...]``: the reference exercise cells to bind while probing ``exercise``, in
    notebook order. ``sources``: exercise -> (defined names, cell source) of the solution notebook."""
    out = []
    for dep in sources:  # dict order = notebook order, so a cell's own dependencies come first
        if dep in uses and dep != exercise:
            names, src = sources[dep]
            own = set(sources.get(exercise, ((), ""))[0])
            out.append(([n for n in names if n not in own], src))
    return out


@dataclass(frozen=True)
class Probe:
    """One exercise's probe call, ready to send: the kernel side runs it and publishes under ``nonce``."""

    exercise: str
    fn: object
    nonce: str
    trusted: list
    source: str = ""  # the probe's text as sent (decorators dropped); default: inspect's
    draw: int = 0  # which draw of the exercise's inputs (0: the first; see probe_seed)

    def call(
        self, seed: int, cap: int, guard: str, helpers: str, timeout: float | None = None, support: dict | None = None
    ) -> str:
        """The call's text. Every argument is a literal of the call itself, so student code run by an earlier
        probe of the same request cannot change what a later one is sent (``support``: the labkit_hidden texts)."""
        src = self.source or textwrap.dedent(inspect.getsource(self.fn))
        seeded = probe_seed(seed, self.exercise, self.draw)
        return (
            f"__labkit_probe({src!r}, {self.fn.__name__!r}, {seeded}, {self.nonce!r}, "
            f"{cap}, {guard!r}, {list(self.trusted)!r}, {helpers!r}, {timeout!r}, {dict(support or {})!r}, "
            f"{LABKIT_DIR!r})"
        )


def probe_code(
    fn, exercise: str, seed: int, nonce: str, cap: int, guard: str, trusted: list | None = None, helpers: str = ""
) -> str:
    """One probe in one execute request; its time limit is the grader's (the cell's timeout)."""
    return batch_code([Probe(exercise, fn, nonce, list(trusted or []))], seed, cap, guard, helpers, None)


def batch_code(
    probes: list, seed: int, cap: int, guard: str, helpers: str, timeout: float | None, support: dict | None = None
) -> str:
    """Several probes in one execute request (one round trip), one after the other, each publishing its
    own evidence message; ``timeout``: each probe's own limit, kept by a timer in the kernel;
    ``support``: the lesson's labkit_hidden texts (:mod:`labkit.grader.judging.support`)."""
    calls = "\n".join(p.call(seed, cap, guard, helpers, timeout, support) for p in probes)
    return f"{KERNEL_SIDE}\n{calls}\ndel __labkit_probe\n"


def batches(probes: list, uses) -> list[list]:
    """``probes`` in order, cut so that no exercise is probed in the same request after one that binds
    its reference (``uses(e)``): every nonce of a request is visible to the student code it runs, and an
    exercise's evidence must not be forgeable by code that had the reference of that exercise at hand."""
    out, bound = [], set()
    for p in probes:
        if not out or p.exercise in bound:
            out.append([])
            bound = set()
        out[-1].append(p)
        bound |= set(uses(p.exercise))
    return out


def new_nonce() -> str:
    return secrets.token_hex(16)


def _ours(o) -> bool:
    return o.get("output_type") == "display_data" and MIME in o.get("data", {})


def read_channel(outputs: list, nonce: str, cap: int) -> dict | None:
    """The evidence message (values still encoded) among the probe cell's outputs, or None when it is
    missing, oversized or not our format."""
    raws = [o for o in outputs if _ours(o) and o.get("metadata", {}).get("labkit_nonce") == nonce]
    return _parse(raws[-1]["data"][MIME], cap) if raws else None


def read_batch(outputs: list, nonces: list[str], cap: int) -> tuple[list, list]:
    """The evidence of a batch, in order: for each nonce, the first message with it *after* the one
    accepted for the nonce before (so what a later probe publishes under an earlier nonce is ignored).
    Returns ``(messages, seconds)``; a probe whose message never came has None (the batch stopped)."""
    messages, seconds, i = [None] * len(nonces), [None] * len(nonces), 0
    for o in outputs:
        if i < len(nonces) and _ours(o) and o.get("metadata", {}).get("labkit_nonce") == nonces[i]:
            messages[i] = _parse(o["data"][MIME], cap) or {"ok": False, "kind": "no-evidence"}
            seconds[i] = o.get("metadata", {}).get("labkit_seconds")
            i += 1
    return messages, seconds


def _parse(raw, cap: int) -> dict | None:
    if not isinstance(raw, str) or len(raw) > cap:
        return None
    try:
        msg = json.loads(raw)
    except (ValueError, RecursionError):
        return None
    if not isinstance(msg, dict) or not isinstance(msg.get("ok"), bool):
        return None
    if msg["ok"]:
        try:
            decode(msg.get("value"))  # validate now; judges decode their own copy
        except (ValueError, TypeError, KeyError, RecursionError):
            return None
    return msg


def decode(x, depth: int = 0):
    if depth > 40:
        raise ValueError("too deep")
    if isinstance(x, list):
        return [decode(v, depth + 1) for v in x]
    if isinstance(x, dict):
        if set(x) == {"__nd__"}:
            dtype, shape, b64 = x["__nd__"]
            if dtype not in _DTYPES or not all(isinstance(s, int) and s >= 0 for s in shape):
                raise ValueError("bad array")
            buf = base64.b64decode(b64, validate=True)
            arr = np.frombuffer(buf, dtype=_DTYPES[dtype])
            if arr.size != int(np.prod(shape, dtype=np.int64)):
                raise ValueError("bad array size")
            return arr.reshape(shape).copy()
        if set(x) == {"__unsupported__"}:
            return Unsupported(x["__unsupported__"])
        return {str(k): decode(v, depth + 1) for k, v in x.items()}
    return x


# ------------------------------------------------------------------ what a message may not quote
_WINDOW = 24  # characters of probe code (whitespace, quotes and backslashes dropped) that count as quoting


def _squash(text: str) -> str:
    import re

    return re.sub(r"[\s\\'\"]+", "", str(text))


def secret_windows(*texts: str) -> frozenset:
    """Every ``_WINDOW``-character slice of the code the grader sends into the kernel (probe functions,
    ``kernel_*`` helpers, the trusted reference cells, the kernel-side runner)."""
    out = set()
    for t in texts:
        sq = _squash(t)
        out.update(sq[i : i + _WINDOW] for i in range(0, max(0, len(sq) - _WINDOW + 1)))
    return frozenset(out)


def quotes_secret(message: str, windows: frozenset) -> bool:
    sq = _squash(message)
    return any(sq[i : i + _WINDOW] in windows for i in range(0, max(0, len(sq) - _WINDOW + 1)))


def redact(messages: dict, windows: frozenset) -> list[str]:
    """Student code runs inside the probes and may raise with text it read from the probe (its frames,
    IPython's caches): error texts that quote what the grader sent are replaced before any judge or
    feedback page sees them. Returns the exercises redacted (for grader.log)."""
    hit = []
    for ex, m in messages.items():
        if not isinstance(m, dict) or m.get("ok"):
            continue
        for key in ("message", "type"):
            if isinstance(m.get(key), str) and quotes_secret(m[key], windows):
                m[key] = (
                    "(not shown: the message quoted the grader's probe code)" if key == "message" else "an exception"
                )
                hit.append(ex)
    return sorted(set(hit))
