"""Grade one notebook in one sandbox: prepare → execute → probe, returning plain evidence.

Used for students' submissions and, identically, for the reference run of the solution notebook.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

import nbformat

from labkit.grader.autograder import HiddenTests
from labkit.grader.execute import Sandbox, Session
from labkit.grader.limits import Limits
from labkit.grader.prepare import prepare
from labkit.grader.probe import new_nonce, probe_code, read_channel


@dataclass
class Evidence:
    messages: dict            # exercise -> channel message (values still encoded)
    executed: object          # the executed notebook (nbformat node)
    bad_cells: dict           # cell index -> problem
    seconds: dict = field(default_factory=dict)


def collect(nb, name: str, hidden: HiddenTests, exercises: list[str], seed: int, limits: Limits,
            slot: int, mask: list) -> Evidence:
    limits = limits.override(hidden.module)
    guard = f"__labkit_guard_{new_nonce()}"
    prepared = prepare(nb, hidden.parameters, guard)
    t0 = time.monotonic()
    sandbox = Sandbox.create(name, nbformat.writes(prepared), limits, slot, mask)
    session = Session(prepared, sandbox, limits)
    messages, bad = {}, {}
    try:
        executed, bad = session.run_notebook(bad)
        t1 = time.monotonic()
        for ex in exercises:
            fn = hidden.probe(ex)
            if fn is None:
                messages[ex] = {"ok": False, "kind": "error", "type": "GraderError",
                                "message": f"no hidden probe for {ex} (instructor: add probe_{ex})"}
                continue
            if session.client is None:  # a previous probe killed the kernel: run the notebook again
                executed, bad = session.run_notebook(bad)
            nonce = new_nonce()
            state, detail, outputs = session.run_code(probe_code(fn, ex, seed, nonce, limits.evidence_bytes, guard),
                                                      limits.probe_timeout, limits.evidence_bytes + 100_000)
            if state == "ok":
                messages[ex] = read_channel(outputs, nonce, limits.evidence_bytes) or {"ok": False, "kind": "no-evidence"}
            else:
                messages[ex] = {"ok": False, "kind": state, "message": detail}
                session.stop()
        t2 = time.monotonic()
    finally:
        session.stop()
        sandbox.cleanup()
    return Evidence(messages, executed, bad, {"setup": 0.0, "cells": t1 - t0, "probes": t2 - t1})


def to_json(ev: Evidence) -> dict:
    return {"messages": ev.messages, "bad_cells": {str(k): v for k, v in ev.bad_cells.items()},
            "executed": json.loads(nbformat.writes(ev.executed)), "seconds": ev.seconds}
