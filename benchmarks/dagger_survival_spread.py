"""Benchmark: how far apart do correct DAgger implementations land on lesson 02 q7's survival check? (issue 33)

    python benchmarks/dagger_survival_spread.py [--seeds 40]

q7 judges the student's final DAgger policy by the share of 8 grader-drawn pushes it survives, against the
reference's on the same pushes (``SURVIVAL_SLACK`` in the hidden checks). A correct DAgger may walk a round's
pushes in another order or put new data in front of the old: its policy differs from the reference's and so may
its survival. For each run seed this grades the solution and every correct rewrite of q7 in ``tests/mistakes``
(q7's probe only, under that seed's draws), walks each final policy under the judge's 8 pushes, and prints how
many pushes each rewrite survived more or fewer than the reference, with the bar's slack beside it. The
measured spread is what the slack is taken from (docs/performance.md). CPU-heavy: about 8 s per seed per notebook.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
STEM = "02_imitation_walking"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--first", type=int, default=1, help="the first run seed (then +1, +2, ...)")
    args = ap.parse_args(argv)
    sys.path[:0] = [str(REPO / "tests"), str(REPO / "benchmarks")]
    import importlib.util

    import seed_robustness as sr

    from labkit import contract
    from labkit.grader.records.lessons import Registry
    from labkit.grader.sandboxed.probe import decode
    from labkit.humanoid import pushes

    lesson = Registry(REPO).get(STEM)
    spec = importlib.util.spec_from_file_location("hidden02", REPO / "tests" / "autograder" / f"{STEM}.py")
    hidden = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hidden)
    seeds = list(range(args.first, args.first + args.seeds))
    notebooks = {"reference": contract.read(REPO / "solutions" / f"{STEM}.ipynb")}
    notebooks.update({name: nb for name, nb, edited in sr.rewrites(STEM, lesson.exercises) if "q7_dagger" in edited})
    q7 = {}
    for who, nb in notebooks.items():
        print(f"{who}: q7 under {len(seeds)} seeds", file=sys.stderr, flush=True)
        ev = sr.evidence(nb, lesson, seeds, also_only=["q7_dagger"])
        q7[who] = {s: decode(ev[s]["q7_dagger"]["value"]) for s in seeds}
    spread = Counter()
    print(f"| seed | reference | {' | '.join(w for w in notebooks if w != 'reference')} |")
    print("|---|---|" + "---|" * (len(notebooks) - 1))
    for s in seeds:
        test = pushes.push_set(q7["reference"][s]["test_seed"], n=8)  # the judge's pushes
        walked = {who: round(hidden.survives(q7[who][s], test) * 8) for who in notebooks}
        for who in notebooks:
            if who != "reference":
                spread[walked[who] - walked["reference"]] += 1
        print(f"| {s} | " + " | ".join(str(walked[w]) for w in notebooks) + " |", flush=True)
    slack = hidden.SURVIVAL_SLACK * 8
    print(
        f"\nrewrite − reference, pushes survived of 8 over {len(seeds)} seeds: "
        + ", ".join(f"{d:+d}: {n}" for d, n in sorted(spread.items()))
        + f"; the bar allows {slack:.2f} fewer (fails at {-int(slack) - 1} or below): "
        f"{sum(n for d, n in spread.items() if d < -slack)} failures"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
