"""``check("q1_name")``: fast public checks that run in the student's own kernel.

They teach; they do not grade. Each lesson's checks live in ``labkit/selfcheck/lessonNN.py``
(the module :func:`labkit.registry.public_checks` names) and are registered with ``@public_check``::

    @public_check("q1_l2_penalty")
    def penalty_of_ones(ns):
        '''penalty of a 2x2 weight of ones'''          # shown as the check's title
        f = ns["l2_penalty"]                            # ns: the notebook's globals
        got = f(...)
        expect(abs(got - 0.5) < 1e-9, "Use the sum of squares of all weights, times lam/(2m).")

A failed ``expect`` prints its hint; ``NotImplementedError`` means "not written yet".
Hidden checks (other inputs, trained artefacts) run only at grading.
"""

from __future__ import annotations

import contextlib
import importlib
import inspect
import random
import sys
import traceback
from collections import defaultdict

from labkit.registry import public_checks
from labkit.session import current_lesson

_REGISTRY: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))


class CheckFailed(AssertionError):
    """A public check's expectation failed; the message is a hint for the student."""


def expect(condition, hint: str) -> None:
    if not bool(condition):
        raise CheckFailed(hint)


def public_check(exercise: str):
    """Register the decorated ``fn(ns)`` as a public check of ``exercise`` in the calling lesson module."""

    def register(fn):
        _REGISTRY[fn.__module__][exercise].append(fn)
        return fn

    return register


def checks_for(lesson: str) -> dict[str, list]:
    module = public_checks(lesson)  # the lesson registry names each lesson's module
    importlib.import_module(module)
    return _REGISTRY[module]


@contextlib.contextmanager
def _same_random_state():
    """The global generators (random, numpy's, torch's) as they were before: a check cell never changes what
    the next cell draws, so running it or not (a graded run leaves out the checks of untouched exercises,
    labkit.grader.sandboxed.skipping) computes the same notebook."""
    np, torch = sys.modules.get("numpy"), sys.modules.get("torch")
    saved = (random.getstate(), np.random.get_state() if np else None, torch.get_rng_state() if torch else None)
    try:
        yield
    finally:
        random.setstate(saved[0])
        if np is not None and saved[1] is not None:
            np.random.set_state(saved[1])
        if torch is not None and saved[2] is not None:
            torch.set_rng_state(saved[2])


def run_checks(exercise: str, ns: dict, lesson: str) -> list[tuple[str, str, str]]:
    """Run the public checks of one exercise: a list of ``(title, outcome, detail)``; the global random
    generators are left as they were."""
    with _same_random_state():
        return _run_checks(exercise, ns, lesson)


def _run_checks(exercise: str, ns: dict, lesson: str) -> list[tuple[str, str, str]]:
    results = []
    for fn in checks_for(lesson).get(exercise, []):
        title = (fn.__doc__ or fn.__name__).strip().splitlines()[0]
        try:
            fn(ns)
        except NotImplementedError:
            results.append((title, "not-implemented", "not written yet — replace the `raise NotImplementedError` line"))
            break
        except CheckFailed as exc:
            results.append((title, "failed", str(exc)))
        except KeyError as exc:
            name = exc.args[0] if exc.args else None
            if isinstance(name, str) and name not in ns:  # a definition the check needs: the others would say the same
                results.append((title, "undefined", name))
                break
            tb = traceback.extract_tb(exc.__traceback__)[-1]
            results.append((title, "error", f"your code raised KeyError: {exc} (line {tb.lineno})"))
        except Exception as exc:  # the student's code raised: show where, briefly
            tb = traceback.extract_tb(exc.__traceback__)[-1]
            results.append((title, "error", f"your code raised {type(exc).__name__}: {exc} (line {tb.lineno})"))
        else:
            results.append((title, "passed", ""))
    return results


def check(exercise: str, lesson: str | None = None) -> None:
    """Run the public checks of ``exercise`` on the notebook's current definitions and print them.

    Returns nothing, so a ``check(...)`` cell shows only the printed verdicts (no stray ``True``);
    :func:`run_checks` gives the outcomes to code that needs them."""
    lesson = lesson or current_lesson()
    if lesson is None:
        print("check(): run the setup cell (labkit.setup(..., lesson=...)) first.")
        return None
    ns = inspect.currentframe().f_back.f_globals
    results = run_checks(exercise, ns, lesson)
    if not results:
        print(f"check({exercise!r}): no public checks with this name in lesson {lesson}.")
        return None
    last = results[-1]
    if last[1] == "not-implemented" and len(results) == 1:
        print(
            f"{exercise}: not written yet — replace the `raise NotImplementedError` line in its cell, run that cell, "
            "then run this check again."
        )
        return None
    if last[1] == "undefined":
        print(f"{exercise}: `{last[2]}` is not defined — run the exercise cell above first (and keep its name).")
        return None
    mark = {"passed": "✓", "failed": "✗", "error": "✗", "not-implemented": "…"}
    for title, outcome, detail in results:
        print(f"  {mark[outcome]} {title}" + (f" — {detail}" if detail else ""))
    n = sum(r[1] == "passed" for r in results)
    total = len(checks_for(lesson).get(exercise, []))
    if n == total:
        tail = "Hidden checks with other inputs run at grading."
    elif any(r[1] in ("failed", "error") for r in results):
        tail = "Fix the first ✗ and run the check again."
    else:
        tail = "Finish the exercise (the … line) and run the check again."
    print(f"{exercise}: {n}/{total} public checks passed. {tail}")
