"""Steps 2–4 for one notebook in one sandbox: prepare → execute → probe, returning plain evidence.

Used for students' submissions and, identically, for the reference run of the solution notebook.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import nbformat

from labkit.grader.sandboxed import skipping
from labkit.grader.sandboxed.execute import Sandbox, Session
from labkit.grader.sandboxed.limits import Limits
from labkit.grader.sandboxed.prepare import prepare
from labkit.grader.sandboxed.probe import Probe, batch_code, batches, new_nonce, read_batch, read_channel, trusted_for


@dataclass
class Evidence:
    messages: dict  # exercise -> channel message (values still encoded)
    executed: object  # the executed notebook (nbformat node)
    bad_cells: dict  # cell index -> problem
    seconds: dict = field(default_factory=dict)
    log: list = field(default_factory=list)  # instructor-side facts for grader.log
    also: dict = field(default_factory=dict)  # extra run seed -> messages, when asked (collect's ``also``)
    cell_seconds: dict = field(default_factory=dict)  # cell id -> seconds it ran (the reference's: Limits.measured)


def collect(
    nb,
    name: str,
    lesson,
    seed: int,
    limits: Limits,
    slot: int = 0,
    mask: list | tuple = (),
    also: tuple = (),
    also_only=None,
    draws: dict | None = None,
    settle: str | None = None,
) -> Evidence:
    """Run ``nb`` (file name ``name``) for ``lesson`` (a :class:`labkit.grader.records.lessons.Lesson`) and probe each
    of its exercises. While one is probed, the solution's cells of those it uses (``lesson.trusted``,
    ``uses`` of the hidden tests) are bound in the kernel. ``also``: further run seeds whose probes are
    redrawn in the same executed kernel (the cells do not depend on the run seed; only probe inputs do);
    ``also_only``: the exercises redrawn under them (None: all). ``draws``: run seed -> {exercise: draw}
    (which draw of its inputs each exercise is probed with; the reference's, :func:`settle_draws`).

    ``settle`` (the reference run only): the notebook is the solution, judged against itself under each
    seed; an exercise that would lose points is ``"redraw"``-n (its probe run again on the next draw, up to
    :data:`MAX_REDRAWS`; the message records ``"draw"``) or, with ``"refuse"`` (a seed the user fixed),
    raises :class:`ReferenceFails` naming the exercise, the check and its message."""
    hidden = lesson.hidden()
    limits = lesson.limits(limits)
    guard = f"__labkit_guard_{new_nonce()}"
    prepared = prepare(nb, lesson.parameters, guard)
    t0 = time.monotonic()
    sandbox = Sandbox.create(name, nbformat.writes(prepared), limits, slot, list(mask), env=lesson.env)
    session = Session(prepared, sandbox, limits)
    if not limits.experiments:  # experiments no verdict reads are left out (the reference's run the same way)
        session.skip = skipping.skipped(
            prepared, tuple(lesson.experiments), skipping.lesson_reads(lesson), lesson.trusted
        )
    messages, bad, facts, also_messages = {}, {}, list(sandbox.notes), {}  # --no-sandbox is recorded in grader.log
    cell_seconds: dict = {}
    try:
        executed, bad = session.run_notebook(bad)  # the run the feedback page shows
        t1 = time.monotonic()
        facts += _cell_facts(executed, bad) + [_cell_profile(session.seconds)]
        ids = {i: c.get("id") for i, c in enumerate(prepared.cells)}
        cell_seconds = {ids[i]: t for i, t in session.seconds.items() if i != "start" and ids.get(i)}
        draws = draws or {}
        messages, bad = _probe_all(session, lesson, hidden, seed, limits, guard, bad, facts, draws=draws.get(seed))
        if settle:
            messages, bad = _settle(session, lesson, hidden, seed, limits, guard, bad, facts, messages, settle)
        for extra in also:  # the same executed kernel, its probes redrawn under another run seed
            facts.append(f"probes redrawn under seed {extra}")
            also_messages[extra], bad = _probe_all(
                session, lesson, hidden, extra, limits, guard, bad, facts, also_only, draws.get(extra)
            )
            if settle:
                also_messages[extra], bad = _settle(
                    session, lesson, hidden, extra, limits, guard, bad, facts, also_messages[extra], settle
                )
        t2 = time.monotonic()
    finally:
        session.stop()
        sandbox.cleanup()
    seconds = {"cells": t1 - t0, "probes": t2 - t1}
    facts.append("phases: " + ", ".join(f"{k} {v:.1f} s" for k, v in seconds.items()))
    return Evidence(messages, executed, bad, seconds, facts, also_messages, cell_seconds)


MAX_REDRAWS = 5  # a reference that loses points on this many draws in a row is a check to fix, not bad luck


class ReferenceFails(RuntimeError):
    """The reference solution loses points under a run seed (and, where redrawing was allowed, every redraw)."""


def self_judged(lesson, hidden, seed: int, messages: dict, draws: dict) -> dict:
    """exercise -> (check, message) of the first failing check, for each exercise whose evidence, judged
    against itself, would lose points (the reference's outcome checks: paths, survival, statistics)."""
    from labkit.grader.judging.checks import Context
    from labkit.grader.judging.judge import judge

    ctx, lost, log = Context(seed, lesson.stem, dict(draws)), {}, []
    for ex, pts in lesson.exercises.items():
        m, fn = messages.get(ex), hidden.judge(ex)
        if fn is None or not isinstance(m, dict) or not m.get("ok"):
            continue
        before = len(log)
        out = judge(ex, pts, fn, m, m, ctx, log)
        if len(log) > before:  # the judge itself raised: an instructor's bug no redraw can help, reported
            continue  # per submission as before (its traceback in that submission's log)
        if out.points < pts - 1e-9:
            failed = next((c for c in out.checks if not c.get("passed")), {})
            lost[ex] = (failed.get("what") or out.status, failed.get("message") or out.message)
    return lost


def _settle(
    session, lesson, hidden, seed: int, limits: Limits, guard: str, bad: dict, facts: list, messages: dict, settle: str
):
    """The reference's own verdict under ``seed``: exercises that would lose points are redrawn (or refused)."""
    draws = {}
    for attempt in range(1, MAX_REDRAWS + 1):
        lost = self_judged(lesson, hidden, seed, messages, draws)
        if not lost:
            return messages, bad
        if settle != "redraw":
            raise ReferenceFails(
                _lost_text(lesson, seed, lost) + "; this seed was fixed (--seed): choose another, or "
                "leave --seed out so that the grader redraws such an exercise (docs/instructor.md)"
            )
        for ex, (what, why) in lost.items():
            facts.append(
                f"reference {ex} under seed {seed}, draw {draws.get(ex, 0)}: would lose points on "
                f"'{what}' ({why[:200]}); probing draw {attempt}"
            )
            draws[ex] = attempt
        again, bad = _probe_all(session, lesson, hidden, seed, limits, guard, bad, facts, only=set(lost), draws=draws)
        for ex, m in again.items():
            messages[ex] = dict(m, draw=attempt) if isinstance(m, dict) else m
            if not (isinstance(m, dict) and m.get("ok")):  # the solution fails its own probe on this draw
                raise ReferenceFails(
                    f"the reference solution of {lesson.stem} fails its own probe of {ex} under seed "
                    f"{seed}, draw {attempt}: {m}"
                )
    lost = self_judged(lesson, hidden, seed, messages, draws)
    if lost:
        raise ReferenceFails(
            _lost_text(lesson, seed, lost) + f", on {MAX_REDRAWS + 1} draws in a row: the check is "
            "not calibrated for the reference (benchmarks/seed_robustness.py)"
        )
    return messages, bad


def _lost_text(lesson, seed: int, lost: dict) -> str:
    return f"the reference solution of {lesson.stem} would lose points under seed {seed}: " + "; ".join(
        f"{ex}: '{what}' — {why[:300]}" for ex, (what, why) in lost.items()
    )


def _probe_all(
    session,
    lesson,
    hidden,
    seed: int,
    limits: Limits,
    guard: str,
    bad: dict,
    facts: list,
    only=None,
    draws: dict | None = None,
):
    """Every exercise's (``only``: those named) evidence under run seed ``seed``, in notebook order: batched where the
    ``uses`` allow it, then one at a time once a batch stopped (a probe that kills the kernel or hangs costs only
    itself; the notebook is run again in a new kernel for those left). ``draws``: exercise -> its draw."""
    messages, helpers, probes, draws = {}, hidden.kernel_helpers, [], draws or {}
    exercises = [ex for ex in lesson.exercises if only is None or ex in only]
    for ex in exercises:
        fn = hidden.probe(ex)
        if fn is None:
            messages[ex] = {
                "ok": False,
                "kind": "error",
                "type": "GraderError",
                "message": f"no hidden probe for {ex} (instructor: declare one with @probe({ex!r}))",
            }
        else:
            probes.append(
                Probe(
                    ex,
                    fn,
                    new_nonce(),
                    trusted_for(ex, hidden.uses(ex), lesson.trusted),
                    hidden.probe_source(ex),
                    draws.get(ex, 0),
                )
            )
    rest = []
    for batch in batches(probes, hidden.uses):
        if rest:  # a batch stopped: what is left goes one probe at a time, as below
            rest += batch
            continue
        if session.client is None:
            facts.append("re-running the notebook in a new kernel for the remaining probes")
            _, bad = session.run_notebook(bad)
        rest = _probe_batch(
            session, batch, seed, limits, guard, helpers, messages, facts, getattr(lesson, "support", None)
        )
    for probe in rest:  # one at a time: a probe that kills the kernel or hangs costs only itself
        if session.client is None:  # a previous probe killed the kernel: run the notebook again
            facts.append("re-running the notebook in a new kernel for the remaining probes")
            _, bad = session.run_notebook(bad)
        tp = time.monotonic()
        state, detail, outputs = session.run_code(
            batch_code([probe], seed, limits.evidence_bytes, guard, helpers, None, getattr(lesson, "support", None)),
            limits.probe_timeout,
            limits.evidence_bytes + 100_000,
        )
        if state == "ok":
            m = read_channel(outputs, probe.nonce, limits.evidence_bytes) or {"ok": False, "kind": "no-evidence"}
        else:
            m = {"ok": False, "kind": state, "message": detail}
            session.stop()
        messages[probe.exercise] = m
        facts.append(_fact(probe.exercise, m, time.monotonic() - tp))
    return {ex: messages[ex] for ex in exercises}, bad


def _probe_batch(
    session,
    batch: list,
    seed: int,
    limits: Limits,
    guard: str,
    helpers: str,
    messages: dict,
    facts: list,
    support: dict | None = None,
) -> list:
    """Send ``batch`` in one execute request (each probe timed in the kernel); record the evidence of
    those that finished. Returns the probes still to run: empty unless the kernel died or the batch
    overran, in which case the kernel is stopped and they are probed one at a time."""
    state, detail, outputs = session.run_code(
        batch_code(batch, seed, limits.evidence_bytes, guard, helpers, limits.probe_timeout, support),
        limits.probe_timeout * len(batch) + 5,
        (limits.evidence_bytes + 100_000) * len(batch),
    )
    got, seconds = read_batch(outputs, [p.nonce for p in batch], limits.evidence_bytes)
    rest = []
    for probe, m, took in zip(batch, got, seconds):
        if m is None and state == "ok":
            m = {"ok": False, "kind": "no-evidence"}
        if m is None:
            rest.append(probe)
            continue
        messages[probe.exercise] = m
        facts.append(_fact(probe.exercise, m, took))
    if state != "ok":
        facts.append(f"probes sent together stopped ({state}: {detail}); {len(rest)} left to probe one at a time")
        session.stop()
    return rest


def _fact(exercise: str, m: dict, seconds) -> str:
    took = f" in {seconds:.1f} s" if isinstance(seconds, (int, float)) else ""
    return f"probe {exercise}: {'ok' if m.get('ok') else m.get('kind')}{took}" + (
        "" if m.get("ok") else f" ({m.get('type', '')}: {str(m.get('message', ''))[:300]})"
    )


def _cell_profile(seconds: dict, top: int = 5) -> str:
    """grader.log's line on where the cells' time went: the kernel start, the slowest cells, the rest."""
    cells = sorted(((t, i) for i, t in seconds.items() if i != "start"), reverse=True)
    slowest = ", ".join(f"{i} {t:.1f} s" for t, i in cells[:top])
    rest = sum(t for t, _ in cells[top:])
    return (
        f"cell times: kernel start {seconds.get('start', 0.0):.1f} s; slowest cells {slowest or 'none'}; "
        f"{max(len(cells) - top, 0)} others {rest:.1f} s"
    )


def _cell_facts(executed, bad: dict) -> list[str]:
    """Cells that raised, timed out or killed the kernel, one line each."""
    facts = [f"cell {i}: {problem}" for i, problem in sorted(bad.items())]
    for i, cell in enumerate(executed.cells):
        for o in cell.get("outputs", []) if cell.cell_type == "code" else []:
            if o.get("output_type") == "error":
                facts.append(f"cell {i} raised {o.get('ename')}: {str(o.get('evalue'))[:200]}")
    return facts
