"""The shared library of checks that every lesson's hidden judges use (``tests/autograder/NN_name.py``).

A judge compares evidence from the student's kernel with the reference evidence for the same
grader-drawn inputs and returns :class:`Check` objects. Each check names the *property* it tests,
carries a weight set by the lesson's author and may be marked ``central`` (the card's defining
property: failing it keeps at most half the exercise's points — see :mod:`labkit.grader.judging.score`).
Messages name the case, the student's value and the reference's value — numbers, never code.
"""

from __future__ import annotations

import contextlib
import contextvars
from dataclasses import dataclass, field, replace

import numpy as np

from labkit.grader.sandboxed.probe import Unsupported, probe_seed


@dataclass(frozen=True)
class Check:
    passed: bool
    what: str  # the property checked, e.g. "TD target of a transition with done = 1"
    message: str = ""  # why it failed: the case, your value, the reference's value
    weight: float = 1.0  # share of the exercise's points (relative to the other checks)
    central: bool = False  # the card's central property: failing it caps the exercise at half
    rule: str = ""  # the card's rule this check judges (its "Rules:" list); a broken rule caps at half too
    # How far inside its bar the judged value was, as a share of the bar's room: 1 on target, 0 on the bar, below 0
    # failed. Set by thresholded checks (tolerances, z-tests, outcome bars); None where a check has no bar. The seed
    # benchmark reads it to calibrate a threshold; no score does.
    margin: float | None = None

    def to_dict(self) -> dict:
        d = {
            "what": self.what,
            "passed": bool(self.passed),
            "message": self.message,
            "weight": float(self.weight),
            "central": bool(self.central),
            "rule": self.rule,
        }
        if self.margin is not None:  # finite, for strict JSON: a NaN or infinite value is just far off
            m = float(self.margin)
            d["margin"] = max(-1e6, min(1e6, m)) if m == m else -1e6
        return d


_MARGINS: contextvars.ContextVar = contextvars.ContextVar("labkit_margins", default=None)


def note_margin(margin: float) -> None:
    """Record a bar's margin (see :attr:`Check.margin`) for the check being built (:func:`margins_of`)."""
    kept = _MARGINS.get()
    if kept is not None:
        m = float(margin)
        kept.append(m if m == m else float("-inf"))  # NaN: as far off as it gets


@contextlib.contextmanager
def margins_of():
    """Collect the margins noted while a check's function runs: ``with margins_of() as m: ok, why = fn()``. A
    collection inside another passes its margins on (the outer check is as tight as its tightest bar)."""
    kept: list = []
    token = _MARGINS.set(kept)
    try:
        yield kept
    finally:
        _MARGINS.reset(token)
        outer = _MARGINS.get()
        if outer is not None:
            outer.extend(kept)


def with_margin(checks: list, margins: list) -> list:
    """``checks``; one check without a margin of its own gets the tightest of ``margins`` (several checks from
    one function keep theirs: a noted bar cannot be told apart between them)."""
    if len(checks) != 1 or not margins or not isinstance(checks[0], Check) or checks[0].margin is not None:
        return checks
    return [replace(checks[0], margin=min(margins))]


def within(value: float, limit: float, scale: float, at_least: bool = False) -> bool:
    """``value <= limit`` (``>=`` with ``at_least``), noting the margin ``(limit - value) / scale`` (its sign
    flipped with ``at_least``): ``scale`` is the room a correct solution has, e.g. the tolerance added to a
    reference value."""
    if value is None or not np.isfinite(value):
        note_margin(float("-inf"))
        return False
    room = (value - limit if at_least else limit - value) / (abs(scale) or 1.0)
    note_margin(room)
    return bool(room >= 0)


class Unusable(Exception):
    """Evidence of the wrong type or shape: the judge gives up on this check."""


@dataclass(frozen=True)
class Context:
    seed: int  # the grading run's seed
    lesson: str
    draws: dict = field(default_factory=dict)  # exercise -> its draw (0 when absent; see probe_seed)

    def rng(self, name: str) -> np.random.Generator:
        """The generator the probe of exercise ``name`` was given (same seed derivation), so a judge
        can redraw the probe's inputs itself instead of trusting the kernel's copy of them."""
        return np.random.default_rng(probe_seed(self.seed, name, self.draws.get(name, 0)))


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
            raise Unusable("expected numbers but got a list of mixed values") from None
    if not isinstance(v, np.ndarray):
        raise Unusable(f"expected numbers (a float, an array or a tensor) but got {_describe(v)}")
    v = v.astype(np.float64)
    if shape is not None and tuple(v.shape) != tuple(shape):
        raise Unusable(f"expected shape {tuple(shape)} but got shape {tuple(v.shape)}")
    return v


def fmt(x) -> str:
    """A number or a short array for a message (4 significant digits)."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 0:
        return f"{float(a):.4g}"
    flat = ", ".join(f"{v:.4g}" for v in a.ravel()[:6])
    return f"[{flat}{', …' if a.size > 6 else ''}] (shape {tuple(a.shape)})"


def _where(index: tuple, shape: tuple) -> str:
    if not shape:
        return ""
    if len(shape) == 1:
        return f"element {index[0]}"
    return "element [" + ", ".join(str(i) for i in index) + "]"


def close(
    got,
    ref,
    key,
    what: str,
    rtol: float = 1e-5,
    atol: float = 1e-8,
    case: str = "",
    describe=None,
    weight: float = 1.0,
    central: bool = False,
    rule: str = "",
) -> Check:
    """``got[key]`` equals ``ref[key]`` in shape and, within tolerance, in value.

    ``case`` names the grader-drawn input in words ("a batch with 3 terminal transitions");
    ``describe(index)`` may name the worst element's case ("the transition with done = 1").
    The failure message gives that case, the student's value and the reference's value there."""
    c = dict(weight=weight, central=central, rule=rule)
    try:
        r = array(ref, key)
        g = array(got, key, shape=r.shape)
    except Unusable as exc:
        return Check(False, what, f"{case + ': ' if case else ''}{exc}", **c)
    if not np.all(np.isfinite(g)) and np.all(np.isfinite(r)):
        bad = np.unravel_index(int(np.argmax(~np.isfinite(g))), g.shape) if g.shape else ()
        where = (describe(bad) if describe else _where(bad, g.shape)) if g.shape else ""
        return Check(
            False,
            what,
            f"{case + ', ' if case else ''}{where + ': ' if where else ''}your result contains NaN or inf",
            **c,
        )
    with np.errstate(over="ignore", invalid="ignore"):  # a huge value is far off; NaN vs NaN is handled below
        excess = np.abs(g - r) / (atol + rtol * np.abs(r) + 1e-300)
    excess = np.where((g == r) | (np.isnan(g) & np.isnan(r)), 0.0, excess)  # equal infinities are on target
    margin = 1.0 - float(excess.max()) if excess.size else 1.0
    if np.allclose(g, r, rtol=rtol, atol=atol, equal_nan=True):
        return Check(True, what, margin=max(margin, 0.0), **c)
    worst = np.unravel_index(int(np.argmax(excess)), g.shape) if g.shape else ()
    where = (describe(worst) if describe else _where(worst, g.shape)) if g.shape else ""
    n_bad = int((excess > 1).sum())
    head = ", ".join(s for s in (case, where) if s)
    more = f" ({n_bad} of {g.size} values differ)" if g.size > 1 else ""
    return Check(
        False,
        what,
        f"{head + ': ' if head else ''}your value {g[worst]:.6g}, expected {r[worst]:.6g}{more}",
        margin=min(margin, 0.0),
        **c,
    )


def check(
    passed,
    what: str,
    hint: str = "",
    weight: float = 1.0,
    central: bool = False,
    rule: str = "",
    margin: float | None = None,
) -> Check:
    """A boolean property; ``hint`` is shown when it fails (name the case and the values in it)."""
    ok = bool(passed is True or (isinstance(passed, (bool, np.bool_)) and bool(passed)))
    return Check(ok, what, "" if ok else hint, weight=weight, central=central, rule=rule, margin=margin)


def guard(what: str, fn, weight: float = 1.0, central: bool = False, rule: str = "") -> list[Check]:
    """Always a list of checks: ``fn()`` may return one Check or a list of them. Evidence of the wrong
    type or shape (``Unusable``) fails this one check (with the given weight and rule) instead of the
    whole exercise. Return it from a judge as a list (``return guard(...)`` or ``checks += guard(...)``)."""
    try:
        with margins_of() as margins:
            result = fn()
    except Unusable as exc:
        return [Check(False, what, str(exc), weight=weight, central=central, rule=rule)]
    result = with_margin(result if isinstance(result, list) else [result], margins)
    return tagged(rule, result) if rule else result


def tagged(rule: str, *checks) -> list[Check]:
    """The checks (Check objects or lists of them) as one list, each naming the card's ``rule`` it judges
    (one that already names a rule keeps it). Use it on what a kit helper returns."""
    flat = [c for x in checks for c in (x if isinstance(x, (list, tuple)) else [x])]
    return [replace(c, rule=rule) if isinstance(c, Check) and not c.rule else c for c in flat]


def ruled(rules: dict[str, str], *checks) -> list[Check]:
    """The checks as one list, each naming the card rule of the first ``rules`` entry ``{words: rule}``
    whose words occur in its ``what`` (a check that already names a rule keeps it). For judges whose
    checks come from a table or a kit helper: one readable map from properties to the card's rules."""
    flat = [c for x in checks for c in (x if isinstance(x, (list, tuple)) else [x])]

    def rule_of(c):
        return c.rule or next((r for words, r in rules.items() if words in c.what), "")

    return [replace(c, rule=rule_of(c)) if isinstance(c, Check) else c for c in flat]
