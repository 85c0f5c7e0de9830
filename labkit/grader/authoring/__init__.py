"""The authoring kit: everything a lesson's hidden checks (``tests/autograder/NN_name.py``) import.

    from labkit.grader.authoring import probe, judge, kernel          # declaring
    from labkit.grader.authoring import close, check, guard, array     # checks (labkit.grader.judging.checks)
    from labkit.grader.authoring import within, by_content             # outcome bars, judge-side memo
    from labkit.grader.authoring import same_tensors, value, all_of    # judge-side helpers
    from labkit.grader.authoring import OptimizerSpy, Recorder         # kernel-side spies (for reading)

* :mod:`~labkit.grader.authoring.declare` — ``@probe(exercise, uses=...)``, ``@judge(exercise)``,
  ``@kernel`` (helpers that travel into the student's kernel).
* :mod:`labkit.grader.judging.checks` — :class:`Check` (weight, central, rule), ``close``, ``check``, ``guard``,
  ``array``, ``fmt``, :class:`Context` (``ctx.seed``, ``ctx.rng(exercise)``); ``tagged(rule, checks)`` and
  ``ruled({words: rule}, checks)`` name the card's rule of checks a helper made.
* :mod:`~labkit.grader.authoring.compare` — safe evidence readers (``value``, ``ints``, ``floats``,
  ``number``; ``number_or``/``list_or`` return a default instead of raising), ``same_tensors`` (lists
  of tensors / state dicts, naming the first difference), ``all_of``, ``first_failure``, ``at``,
  ``listing``, ``table_checks`` (a table of loop steps + the problems a spy found → checks), ``step_checks``
  (an optimisation step's returned loss and the networks' tensors after it).
* :mod:`~labkit.grader.authoring.spies` — the spies. That file is sent as text with every probe and
  defined in the probe's scope: in a probe, call ``OptimizerSpy(...)`` by name. Importing the names
  here only documents and lints them. Besides the spies (``keep``: first few distinct values;
  ``hooked``: subclass a class of ``ns`` with method hooks) it holds small torch helpers for probes
  (``sequential_with``, ``float_state``, ``draw_weights``).

* :mod:`~labkit.grader.authoring.spies_training` — kernel-side spies for training runs and planners, sent
  after ``spies.py``: ``training_call`` (a Recorder summary of a fit call), ``recorded`` (patch a method
  to log its calls), ``FirstStepSpy`` (dynamics recording a planner's first-step candidates).
* :mod:`~labkit.grader.authoring.memo` — ``by_content`` (a pure judge-side computation, e.g. a simulation, done
  once per grading process for equal input values).
* :mod:`~labkit.grader.authoring.loops` — ``row_checks`` (a table of rows that compute their own
  verdict), ``records`` (a spy's list of dicts), ``fit_rows`` (the checks of recorded training calls),
  ``first_problem`` (several conditions, the first failing one's message).

``docs/authoring.md`` explains each with a worked example.
"""

from labkit.grader.authoring.compare import (
    all_of,
    at,
    first_failure,
    floats,
    ints,
    list_or,
    listing,
    number,
    number_or,
    same_tensors,
    step_checks,
    table_checks,
    value,
)
from labkit.grader.authoring.declare import judge, kernel, probe
from labkit.grader.authoring.loops import first_problem, fit_rows, records, row_checks
from labkit.grader.authoring.memo import by_content
from labkit.grader.authoring.spies import (
    EnvRecorder,
    OptimizerSpy,
    Recorder,
    draw_weights,
    float_state,
    grad_norm,
    hooked,
    keep,
    optimizer_lrs,
    params_of,
    patched,
    sequential_with,
    swapped,
)
from labkit.grader.authoring.spies_training import FirstStepSpy, recorded, training_call
from labkit.grader.judging.checks import (
    Check,
    Context,
    Unusable,
    array,
    check,
    close,
    fmt,
    guard,
    ruled,
    tagged,
    within,
)

__all__ = [
    "by_content",
    "within",
    "probe",
    "judge",
    "kernel",
    "Check",
    "Context",
    "Unusable",
    "array",
    "check",
    "close",
    "fmt",
    "guard",
    "tagged",
    "ruled",
    "value",
    "ints",
    "floats",
    "number",
    "at",
    "listing",
    "first_failure",
    "all_of",
    "same_tensors",
    "OptimizerSpy",
    "Recorder",
    "swapped",
    "patched",
    "optimizer_lrs",
    "EnvRecorder",
    "params_of",
    "grad_norm",
    "number_or",
    "list_or",
    "table_checks",
    "keep",
    "hooked",
    "sequential_with",
    "float_state",
    "draw_weights",
    "row_checks",
    "records",
    "fit_rows",
    "training_call",
    "recorded",
    "FirstStepSpy",
    "first_problem",
    "step_checks",
]
