"""Declaring a lesson's hidden checks: which function probes an exercise, which judges it, what it uses,
and which helpers travel into the student's kernel.

The grader finds these by the tags the decorators set (:class:`labkit.grader.judging.hidden_tests.HiddenTests`),
never by name. A probe and every ``@kernel`` helper are sent into the kernel *as source text* (read from
the hidden module's file, decorator lines dropped), so they must be self-contained: import inside the
function, use only the names the kit's kernel library defines (:mod:`labkit.grader.authoring.spies`)
and other ``@kernel`` helpers.
"""

from __future__ import annotations

import ast
import functools

from labkit.grader.judging.checks import ruled

PROBE, JUDGE, USES, KERNEL = "__labkit_probe__", "__labkit_judge__", "__labkit_uses__", "__labkit_kernel__"


def probe(exercise: str, uses=()):
    """``@probe("q4_train", uses=["q1_l2_penalty"])`` on ``def f(ns, rng) -> plain data``.

    Runs inside the student's kernel after the notebook; ``ns`` is the notebook's globals, ``rng`` a numpy
    Generator seeded per run and exercise (the judge gets the same one from ``ctx.rng(exercise)``).
    ``uses``: the other exercises this exercise's code calls; while it is probed, the solution's own
    versions of those are bound in ``ns`` (so a bug elsewhere costs nothing here)."""

    def mark(fn):
        setattr(fn, PROBE, exercise)
        setattr(fn, USES, tuple(uses))
        return fn

    return mark


def judge(exercise: str, rules: dict | None = None):
    """``@judge("q4_train")`` on ``def f(got, ref, ctx) -> list[Check]``, run in the grader's process.

    ``got``: the student's evidence (what the probe returned, decoded), ``ref``: the solution's for the
    same inputs; ``got`` is always a dict (evidence that is not one arrives as ``{}``, so every lookup
    fails as "no value came back" instead of raising). ``rules={words: rule}`` names the card's rule of
    every returned check that names none itself, by the first words found in its property
    (:func:`labkit.grader.judging.checks.ruled`): one map per exercise, beside its judge."""

    def mark(fn):
        @functools.wraps(fn)
        def judged(got, ref, ctx):
            out = fn(got if isinstance(got, dict) else {}, ref, ctx)
            return ruled(rules, out) if rules else out

        setattr(judged, JUDGE, exercise)
        return judged

    return mark


def kernel(obj):
    """``@kernel`` on a module-level function or class of the hidden module: its source is sent with
    every probe and defined in the probe's scope (shared spies, input draws). It stays an ordinary
    function in the grader too, so a judge can call it — e.g. to redraw a probe's inputs from
    ``ctx.rng(exercise)`` instead of trusting the kernel's copy of them."""
    setattr(obj, KERNEL, True)
    return obj


def top_level_sources(text: str) -> dict[str, str]:
    """``{name: source}`` of every top-level ``def``/``class`` in a module's text, without decorator lines
    (what travels into the kernel: there the decorators' names do not exist)."""
    lines = text.splitlines(keepends=True)
    out = {}
    for node in ast.parse(text).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out[node.name] = "".join(lines[node.lineno - 1 : node.end_lineno])
    return out
