"""Judge-side helpers for loops: a check table whose rows compute their own verdict, a spy's records, and the
checks of a recorded training run (``training_call`` in ``spies_training.py``: which rows each fit saw, for how
many steps, with which model, optimizer and generator)."""

import numpy as np

from labkit.grader.authoring.compare import listing, value
from labkit.grader.judging.checks import Check, Unusable, check, margins_of, with_margin


def row_checks(case, *rows) -> list[Check]:
    """One check per row ``(what, weight, central, fn)``: ``fn()`` returns a Check or ``(passed, why it failed)``,
    and the message is ``f"{case}: {why}"``; evidence of the wrong type or shape (an ``Unusable`` raised in ``fn``)
    fails that row alone, with the "your result" message."""
    out = []
    for what, weight, central, fn in rows:
        try:
            with margins_of() as margins:  # the row's bars (``within``, ``counts_within``): its margin
                got = fn()
        except Unusable as exc:
            got = (False, str(exc))
        if not isinstance(got, Check):
            got = check(got[0], what, f"{case}: {got[1]}", weight=weight, central=central)
        out += with_margin([got], margins)
    return out


def records(got, key) -> list[dict]:
    """``got[key]`` as a list of dicts (a spy's records, e.g. ``Recorder.calls[name]``), or ``Unusable``."""
    v = value(got, key)
    if not isinstance(v, list) or not all(isinstance(c, dict) for c in v):
        raise Unusable(f"no record of your {key}")
    return v


def fit_rows(got, fn, data, steps, model_key, count=False, key="fits", lr=None):
    """Two ``row_checks`` rows for the ``training_call`` records ``got[key]`` of the calls of ``fn``: "on ALL the
    data so far" (weight 1, central) — ``data()`` returns ``(arrays, rows)`` and fit j must get the first
    ``rows[j]`` rows of every array, in order, for ``steps[j]`` steps — and "one run" (weight .3): every fit
    shares one optimizer and one generator (neither None) and trains ``got[model_key]`` (an id); with ``count``
    there must also be ``len(steps)`` fits; with ``lr`` (the card's learning rate) the optimizer's must be it."""

    def aggregated():
        (arrays, rows), fits = data(), records(got, key)
        if len(fits) != len(rows):
            return False, f"{fn} was called {len(fits)} times; expected {len(rows)}, once per (re)fit"
        for j, (c, m, n) in enumerate(zip(fits, rows, steps)):
            sums = [float(x[:m].sum()) for x in arrays]
            if (
                c.get("rows") != m
                or not np.allclose(c.get("sums", []), sums, rtol=1e-4, atol=1e-3)
                or c.get("steps") != n
            ):
                return (
                    False,
                    f"fit {j} used {c.get('rows')} rows for {c.get('steps')} steps; expected the first {m} for {n}",
                )
        return True, ""

    def one_run():
        fits = records(got, key)
        lrs = sorted({c.get("lr") for c in fits}, key=str)
        if lr is not None and fits and lrs != [lr]:
            return False, f"the optimizer passed to {fn} has learning rate {listing(lrs)}; the card's is {lr:g}"
        return (
            (len(fits) == len(steps) or not count)
            and all(len({c.get(k) for c in fits}) == 1 and fits[0].get(k) != 0 for k in ("optimizer", "generator"))
            and {c.get("model") for c in fits} == {value(got, model_key)},
            f"pass the same model, optimizer=… and generator=… to every {fn} call",
        )

    return [
        (f"{fn} is called on ALL the data so far at every (re)fit", 1, True, aggregated),
        ("one model, one optimizer and one mini-batch generator for the whole run", 0.3, False, one_run),
    ]


def first_problem(*conditions) -> tuple[bool, str]:
    """``(passed, why)`` for a ``row_checks`` row made of several conditions ``(ok, message)``: passed when every
    ``ok`` holds, else the first failing condition's message: ``first_problem((a.shape == b.shape, "…"), …)``."""
    problems = [msg for ok, msg in conditions if not ok]
    return not problems, (problems or [""])[0]


__all__ = ["row_checks", "records", "fit_rows", "first_problem"]
