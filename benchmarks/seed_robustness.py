"""Benchmark: does every hidden check hold for correct code under any run seed? (issue 33)

    python benchmarks/seed_robustness.py [--seeds 200] [--lessons 01,04] [--first 1] [--rewrites]
        [--rewrite-seeds 50] [--json FILE]

For each lesson the solution notebook runs once in a sandboxed kernel, exactly as the grader's reference run
does; its probes are then drawn under ``--seeds`` run seeds (``--first``, ``--first + 1``, ...) in that same
kernel (the probes' inputs are all a run seed changes) and every seed's evidence is judged against itself,
with the draws' redraw turned off: the count printed per check is how often the grader would have had to
redraw an exercise, or, under a fixed ``--seed``, refused. With ``--rewrites`` the course's correct rewrites
(``tests/mistakes``, the variants expected at full marks) are graded the same way against the reference of each seed:
a failure there would dock a correct student. ``--rewrite-seeds N`` grades the rewrites under the first N seeds;
under every seed after the first, a rewrite's probes are redrawn only for the exercises its edit reaches (the edited
ones and those that use them): the others run the solution's own code on the reference's draws.

Each check that has a bar (``Check.margin``: a tolerance, a z-test, an outcome threshold) also gets its worst
margin over the seeds, for the reference and for the rewrites: how close correct code came to losing the point.

The table: lesson, exercise, check, failures of the reference (and of each rewrite) out of the seeds, and the
first failing case's message, so a threshold can be widened from what the reference actually does. Target:
0 everywhere (docs/performance.md). CPU-heavy: about the reference's probe time × seeds per lesson.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tests"))


def judged(lesson, hidden, seed: int, got: dict, ref: dict, only=None) -> dict:
    """exercise -> [(check, passed, message, margin)] of ``got`` judged against ``ref`` under ``seed`` (first
    draws); ``only``: the exercises judged (None: all)."""
    from labkit.grader.judging.checks import Context
    from labkit.grader.judging.judge import judge

    out, log = {}, []
    for ex, pts in lesson.exercises.items():
        fn, g, r = hidden.judge(ex), got.get(ex, {}), ref.get(ex, {})
        if fn is None or (only is not None and ex not in only):
            continue
        o = judge(ex, pts, fn, g, r, Context(seed, lesson.stem), log)
        checks = [(c["what"], bool(c["passed"]), c.get("message", ""), c.get("margin")) for c in o.checks]
        out[ex] = checks or [(f"probe ({o.status})", o.points >= pts - 1e-9, o.message, None)]
    return out


def evidence(nb, lesson, seeds: list[int], also_only=None) -> dict:
    """seed -> the probes' evidence of ``nb``, one kernel for all seeds (under the seeds after the first, only the
    exercises ``also_only`` when given)."""
    from labkit.grader.backends import uid_slots
    from labkit.grader.sandboxed.evidence import collect
    from labkit.grader.sandboxed.limits import Limits

    with uid_slots.slot() as slot:  # a sandbox uid no other grading run on the machine holds
        ev = collect(
            nb, f"{lesson.stem}.ipynb", lesson, seeds[0], Limits(), slot, also=tuple(seeds[1:]), also_only=also_only
        )
    if ev.bad_cells:
        raise RuntimeError(f"{lesson.stem}: cells failed: {ev.bad_cells}")
    return {seeds[0]: ev.messages, **ev.also}


def rewrites(stem: str, points: dict) -> list:
    """The correct rewrites of a lesson in tests/mistakes (the variants whose ``expect`` gives every edited exercise
    its full ``points``), as (name, notebook)."""
    import importlib

    from mistakes import spec

    from labkit import contract

    try:
        module = importlib.import_module(f"mistakes.lesson{stem[:2]}")
    except ImportError:
        return []
    nb = contract.read(REPO / "solutions" / f"{stem}.ipynb")
    return [
        (m.name, spec.apply(nb, m), tuple(m.edits))
        for m in module.MISTAKES
        if all(m.expect.get(ex) == points.get(ex) for ex in m.edits)
    ]


def affected(hidden, exercises, edited) -> set:
    """The exercises whose probes can see an edit of ``edited``: those and every exercise that uses one of them. The
    others run the solution's own code on the same draws, so their verdict is the reference's."""
    return {ex for ex in exercises if ex in edited or set(hidden.uses(ex)) & set(edited)}


def property_of(what: str) -> str:
    """A check's property without its trailing case in brackets, which varies by seed: "planning draws every
    stored (s, a) uniformly (z = 6, 412 draws)" -> "planning draws every stored (s, a) uniformly"."""
    return re.sub(r"\s*\([^()]*\)\s*$", "", what)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--first", type=int, default=1, help="the first run seed (then +1, +2, ...)")
    ap.add_argument("--lessons", default="", help="comma-separated lesson numbers (default: all)")
    ap.add_argument("--rewrites", action="store_true", help="also the correct rewrites in tests/mistakes (*_ok)")
    ap.add_argument(
        "--rewrite-seeds",
        type=int,
        default=0,
        help="the first N seeds for the rewrites (default: all); a rewrite's exercises that no edit reaches are "
        "judged under the first seed only (their probes run the solution's code)",
    )
    ap.add_argument("--json", help="write the counts here too")
    args = ap.parse_args(argv)

    from labkit import contract
    from labkit.grader.records.lessons import Registry

    registry = Registry(REPO)
    wanted = [s.strip() for s in args.lessons.split(",") if s.strip()]
    from labkit.registry import STEMS

    stems = [s for s in STEMS if (not wanted or s[:2] in wanted) and (REPO / "solutions" / f"{s}.ipynb").exists()]
    seeds = list(range(args.first, args.first + args.seeds))
    rows, worst = [], {}
    counts = defaultdict(lambda: defaultdict(int))  # (stem, ex, check) -> who -> failures
    margins = defaultdict(dict)  # (stem, ex, check) -> who -> the worst margin over the seeds (Check.margin)
    for stem in stems:
        lesson, t0 = registry.get(stem), time.monotonic()
        hidden = lesson.hidden()
        ref = evidence(contract.read(REPO / "solutions" / f"{stem}.ipynb"), lesson, seeds)
        subjects = [("reference", ref, seeds, None)]
        if args.rewrites:
            rw_seeds = seeds[: args.rewrite_seeds or len(seeds)]
            for name, nb, edited in rewrites(stem, lesson.exercises):
                reach = sorted(affected(hidden, lesson.exercises, edited))
                subjects.append((name, evidence(nb, lesson, rw_seeds, also_only=reach), rw_seeds, reach))
        for who, by_seed, its_seeds, reach in subjects:
            for s in its_seeds:
                only = None if s == its_seeds[0] else reach
                for ex, checks in judged(lesson, hidden, s, by_seed[s], ref[s], only).items():
                    for what, passed, message, margin in checks:
                        key = (stem, ex, property_of(what))
                        counts[key][who] += 0 if passed else 1
                        if margin is not None:
                            margins[key][who] = min(margin, margins[key].get(who, margin))
                        if not passed:
                            worst.setdefault(key, f"{who}, seed {s}: {message[:160]}")
        mine = {k: by for k, by in counts.items() if k[0] == stem}
        bad = {k: by for k, by in mine.items() if any(by.values())}
        print(
            f"{stem}: {len(subjects)} notebook(s) × {len(seeds)} seeds"
            + (f" (rewrites: {len(subjects[1][2])})" if len(subjects) > 1 else "")
            + f" in {time.monotonic() - t0:.0f} s; "
            f"{len(mine)} checks, {len(bad)} failed for correct code at least once",
            flush=True,
        )
        for (_, ex, what), by in bad.items():  # as it goes: a long run is readable before it ends
            print(f"  {ex}: {what}: {dict(by)} — first: {worst.get((stem, ex, what), '')}", flush=True)
    for key, by in counts.items():
        rows.append(
            (*key, by.get("reference", 0), sum(v for w, v in by.items() if w != "reference"), worst.get(key, ""))
        )
    n_rw = {stem: len(rewrites(stem, registry.get(stem).exercises)) if args.rewrites else 0 for stem in stems}
    print(
        "\n| lesson | checks | seeds | reference: checks failed (failures) | "
        f"rewrites ({'—' if not args.rewrites else 'n'}): checks failed (failures) |"
    )
    print("|---|---|---|---|---|")
    for stem in stems:
        mine = [r for r in rows if r[0] == stem]
        ref_bad, rw_bad = [r for r in mine if r[3]], [r for r in mine if r[4]]
        print(
            f"| {stem} | {len(mine)} | {len(seeds)} | {len(ref_bad)} ({sum(r[3] for r in mine)}) | "
            + (f"{n_rw[stem]}: {len(rw_bad)} ({sum(r[4] for r in mine)})" if args.rewrites else "—")
            + " |"
        )
    failing = [r for r in rows if r[3] or r[4]]
    if failing:
        print(f"\n| lesson | exercise | check | reference fails / {len(seeds)} | rewrites fail | first failing case |")
        print("|---|---|---|---|---|---|")
        for stem, ex, what, ref_fails, rw_fails, first in failing:
            print(f"| {stem[:2]} | {ex} | {what} | {ref_fails} | {rw_fails if args.rewrites else '—'} | {first} |")
    # a tolerance of the reference judged against itself is exactly on target (margin 1): the rows that tell
    # something are the bars a correct notebook did not meet dead on (outcomes, z-tests, a rewrite's tolerances)
    barred = [k for k in counts if margins.get(k) and min(margins[k].values()) < 1 - 1e-9]
    barred.sort(key=lambda k: min(margins[k].values()))
    if barred:
        print(
            "\nChecks with a bar (a tolerance, a z-test, an outcome threshold) that correct code did not meet dead on, "
            "tightest first: the worst margin over the seeds (1 on target, 0 on the bar, below 0 failed)\n"
        )
        print(
            f"| lesson | exercise | check | reference fails / {len(seeds)} | reference's worst margin | rewrites fail "
            "| rewrites' worst margin |"
        )
        print("|---|---|---|---|---|---|---|")
        for key in barred:
            by, m = counts[key], margins[key]
            others = [v for w, v in m.items() if w != "reference"]
            print(
                f"| {key[0][:2]} | {key[1]} | {key[2]} | {by.get('reference', 0)} | "
                + (f"{m['reference']:.3g} | " if "reference" in m else "— | ")
                + (f"{sum(v for w, v in by.items() if w != 'reference')} | " if args.rewrites else "— | ")
                + (f"{min(others):.3g} |" if others else "— |")
            )
    print(
        f"\n{len(rows)} checks over {len(stems)} lessons and {len(seeds)} seeds (first {args.first}): "
        f"{len(failing)} failed for correct code at least once" + ("" if failing else " (none: the table lists none)")
    )
    if args.json:
        by_check = {" / ".join(k): m for k, m in margins.items()}
        Path(args.json).write_text(json.dumps({"seeds": seeds, "rows": rows, "margins": by_check}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
