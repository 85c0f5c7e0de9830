"""Judge-side helpers of the kit (the grader's process): reading evidence safely, comparing lists of
tensors, combining checks, and formatting values and cases for messages.

Every helper that reads the student's evidence raises :class:`~labkit.grader.judging.checks.Unusable` with a
"your result" message when it has the wrong type or shape; the grader turns that into one failed check
(inside :func:`~labkit.grader.judging.checks.guard`) or a failed "your result" check for the exercise.
"""

from __future__ import annotations

import numpy as np

from labkit.grader.judging.checks import Check, Unusable, check, close


def value(got, key, default=None):
    """``got[key]``, or ``default`` when the evidence has no such key (or is not a dict)."""
    return got.get(key, default) if isinstance(got, dict) else default


def number_or(got, key, default=0):
    """``got[key]`` when it is a Python int or float (not a bool), else ``default``: for spy counters that a
    broken run may have left unset, e.g. ``number_or(facts, "steps")``; never raises."""
    v = value(got, key)
    return v if isinstance(v, (int, float)) and not isinstance(v, bool) else default


def list_or(got, key, default=()):
    """``got[key]`` when it is a list, else ``list(default)`` (a new empty list by default); never raises."""
    v = value(got, key)
    return v if isinstance(v, list) else list(default)


def table_checks(table, problems, prefix: str = "") -> list[Check]:
    """One check per row of ``table`` = ``{step: (property, weight, central)}`` (the steps of a loop, in
    order), failing with ``prefix + problems[step]`` for each step that ``problems`` (``{step: message}``,
    e.g. what a spy found) names: ``table_checks(LOOP, {"sync": "in 40 steps your target ..."})``."""
    return [
        check(step not in problems, what, prefix + problems.get(step, ""), weight=weight, central=central)
        for step, (what, weight, central) in table.items()
    ]


def ints(got, key) -> list[int]:
    """A list of integers from ``got[key]`` (e.g. labels per round), or ``Unusable``."""
    v = value(got, key)
    try:
        return [int(x) for x in v]
    except (TypeError, ValueError):
        raise Unusable(f"expected a list of integers for {key!r}, got {_kind(v)}") from None


def floats(got, key) -> list[float]:
    """A list of floats from ``got[key]``, or ``Unusable``."""
    v = value(got, key)
    try:
        return [float(x) for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
    except (TypeError, ValueError):
        raise Unusable(f"expected a list of numbers for {key!r}, got {_kind(v)}") from None


def number(got, key, kind=float):
    """``got[key]`` as a Python number of ``kind`` (``float`` or ``int``); a bool, a string, an array of
    several values or nothing raises ``Unusable``."""
    v = value(got, key)
    if isinstance(v, np.ndarray) and v.size == 1:
        v = v.item()
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise Unusable(f"expected a number for {key!r}, got {_kind(v)}")
    return kind(v)


def _kind(v) -> str:
    if v is None:
        return "nothing"
    if isinstance(v, np.ndarray):
        return f"an array of shape {tuple(v.shape)}"
    return f"a {type(v).__name__}"


def at(index) -> str:
    """An array index for a message: ``[2, 1]`` (not numpy's repr)."""
    return "[" + ", ".join(str(int(i)) for i in index) + "]"


def listing(values, n: int = 6) -> str:
    """A short list for a message: ``[a, b, c, …]`` (the first ``n`` items)."""
    values = list(values)
    return "[" + ", ".join(str(v) for v in values[:n]) + (", …" if len(values) > n else "") + "]"


def first_failure(checks) -> str:
    """The message of the first failed check ('' when all passed)."""
    return next((c.message for c in checks if not c.passed), "")


def all_of(checks, what: str, weight: float = 1.0, central: bool = False, suffix: str = "", rule: str = "") -> Check:
    """One check that passes when every one of ``checks`` passes; its message is the first failure's
    (plus ``suffix``, e.g. a hint that applies to all of them)."""
    checks = list(checks)
    ok = all(c.passed for c in checks)
    return check(ok, what, "" if ok else first_failure(checks) + suffix, weight=weight, central=central, rule=rule)


def same_tensors(
    got,
    ref,
    key,
    what: str,
    names=None,
    case: str = "",
    rtol: float = 1e-4,
    atol: float = 1e-6,
    describe=None,
    weight: float = 1.0,
    central: bool = False,
    suffix: str = "",
    rule: str = "",
) -> Check:
    """``got[key]`` and ``ref[key]`` hold the same tensors: a list of arrays (e.g. ``params_of(net)``)
    or a dict of them (a state dict). One check; when it fails, its message names the first tensor that
    differs (``names[i]`` for a list, the key for a dict), its element, your value and the expected one.

    ``describe(i, name, index)`` may name the element's case instead (e.g. "model 2 (xor, λ = 3), W1[0, 1]");
    ``suffix`` is appended to a failure's message (a hint, e.g. " — the target network stays in eval mode")."""
    g, r = value(got, key), ref[key]
    prefix = f"{case}: " if case else ""
    if isinstance(r, dict):
        order = list(r)
        if not isinstance(g, dict) or sorted(g) != sorted(r):
            return check(
                False,
                what,
                f"{prefix}expected tensors named {listing(order)}, your result has "
                f"{listing(sorted(g)) if isinstance(g, dict) else _kind(g)}{suffix}",
                weight=weight,
                central=central,
                rule=rule,
            )
        pairs = [(k, g[k], r[k]) for k in order]
    else:
        if not isinstance(g, list) or len(g) != len(r):
            n = len(g) if isinstance(g, list) else None
            return check(
                False,
                what,
                f"{prefix}expected {len(r)} tensors, your result has {n if n is not None else _kind(g)}{suffix}",
                weight=weight,
                central=central,
                rule=rule,
            )
        pairs = [(names[i] if names and i < len(names) else f"tensor {i}", a, b) for i, (a, b) in enumerate(zip(g, r))]
    for i, (name, a, b) in enumerate(pairs):
        where = (
            (lambda idx, i=i, name=name: describe(i, name, idx))
            if describe
            else (lambda idx, name=name: f"{name}{at(idx) if len(idx) else ''}")
        )
        c = close({"v": a}, {"v": b}, "v", what, rtol=rtol, atol=atol, case=case if describe else "", describe=where)
        if not c.passed:
            msg = c.message
            if not describe and case:
                msg = f"{case}, {msg}" if np.ndim(b) else f"{case}, {name}: {msg}"
            return check(False, what, msg + suffix, weight=weight, central=central, rule=rule)
    return check(True, what, weight=weight, central=central, rule=rule)


def step_checks(got, ref, case, loss, names, nets, describe=None) -> list[Check]:
    """The checks of an optimisation step (or several): first the loss it returned, ``got["loss"]``, which must be
    a Python float (or a list of them, when ``ref["loss"]`` is a list) close to the reference's — ``loss =
    (property, weight, central)`` —, then one ``same_tensors`` check (central) per network after the step, ``nets =
    [(key, property, weight, hint)]`` with ``names`` the tensors' names and ``hint`` appended to a failure:
    ``step_checks(got, ref, "a batch of 12", ("the loss", 1, True), ["W", "b"],
    [("net", "net after the step", 2, "")])``.
    ``describe(index)`` names a loss in a list ("call 2")."""
    (what, weight, central), v = loss, value(got, "loss")
    like_ref = (
        isinstance(v, list) and all(isinstance(x, float) for x in v)
        if isinstance(ref["loss"], list)
        else isinstance(v, float)
    )
    if like_ref:
        first = close(
            got, ref, "loss", what, rtol=1e-4, atol=1e-6, case=case, describe=describe, weight=weight, central=central
        )
    else:
        first = check(False, what, f"{case}: your loss {v!r}, expected Python float(s) (float(loss))", weight=weight)
    return [first] + [
        same_tensors(got, ref, key, what, names=names, case=case, weight=weight, central=True, suffix=hint)
        for key, what, weight, hint in nets
    ]


__all__ = [
    "value",
    "number_or",
    "list_or",
    "table_checks",
    "ints",
    "floats",
    "number",
    "at",
    "listing",
    "first_failure",
    "all_of",
    "same_tensors",
    "step_checks",
]
