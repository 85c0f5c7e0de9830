"""Judge-side audits of lesson 03's random draws: the replay memory's contents and samples (q1) and ε-greedy's
actions (q3), from the evidence of the grader's probes (``labkit_hidden.maze_cases``) and the reference's.

Each returns the kit's checks (``labkit.grader.authoring``): what is kept, what a sample may hold, and the counts a
uniform draw gives, within 5 standard deviations (the verdict must not depend on the run's seed). Nothing here
draws, stores or chooses an action: it holds no exercise's solution. The grader's q1 and q3 judges call it.
"""

from __future__ import annotations

import functools

import numpy as np

from labkit.grader.authoring import array, check, close, fmt, guard, value
from labkit_hidden.maze_cases import TRANSITION


def memory_checks(got, ref) -> list:
    """q1's checks of a memory fed :func:`labkit_hidden.maze_cases.memory_stream` (``got``) against the reference's."""
    cap = ref["capacity"]
    stream = f"a stream of {ref['n']} transitions (reward = index) into a memory of capacity {cap}"
    wrap = (
        f"chunks of {cap - 2}, 5 and 3 transitions (reward = index) into a memory of capacity {cap} (the 5 run "
        "past the end of the buffer)"
    )

    def newest(tag, case, what):
        rewards = array(got, f"{tag}_rewards")
        want = array(ref, f"{tag}_rewards")
        order = np.argsort(rewards)
        ref_order = np.argsort(want)
        ok = rewards.shape == want.shape and np.array_equal(rewards[order], want[ref_order])
        whole = ok and all(
            np.allclose(array(got, f"{tag}_{k}")[order], array(ref, f"{tag}_{k}")[ref_order], atol=1e-6)
            for k in ("obs", "actions", "next_obs", "dones")
        )  # a row stays one transition
        kept = check(
            ok,
            what,
            f"{case}, sample({cap + 7}): your rewards {fmt(np.sort(rewards))}, expected the newest "
            f"{cap}: {fmt(np.sort(want))} (overwrite the oldest first, each stored one once)",
            weight=2,
            central=True,
        )
        if not ok:
            return [kept]
        rows = check(
            whole,
            "each sampled row is one whole transition (s, a, r, s', done)",
            f"{case}: a row's obs / action / next_obs / done belong to another transition than its reward",
            central=True,
        )
        return [kept, rows]

    def sampling():
        part = array(got, "part")
        kept = np.sort(array(ref, "full_rewards"))
        repeats = sum(len(row) - len(set(row.tolist())) for row in part)
        counts = np.array([(part == r).sum() for r in kept], dtype=float)
        n_draws, k = part.shape
        case = f"300 calls of sample({part.shape[1]}) from a full memory of {cap}"
        expected = n_draws * k / len(kept)
        sd = np.sqrt(n_draws * k / len(kept) * (1 - k / len(kept))) + 1e-9
        inside = bool(np.isin(part, kept).all())
        uniform = inside and bool(np.all(np.abs(counts - expected) <= 5 * sd)) and k == max(2, len(kept) // 3)
        room = 1 - float(np.max(np.abs(counts - expected) / (5 * sd)))  # the share of the 5 sd left unused
        return [
            check(
                repeats == 0,
                "sample(k) draws k distinct transitions",
                f"{case}: {repeats} repeated transitions, expected 0 (draw without replacement)",
                central=True,
            ),
            check(
                uniform,
                "sample(k) is uniform over the stored transitions",
                f"{case}: each stored transition "
                f"came up {int(counts.min())} to {int(counts.max())} times, expected about {expected:.0f}"
                + ("" if inside else ", and some were not stored any more"),
                central=True,
                margin=room if inside else -1.0,
            ),
        ]

    def seeded():
        pair = value(got, "same_seed")
        a, b = (array({"v": x}, "v") for x in (pair if isinstance(pair, list) and len(pair) == 2 else [None, None]))
        return check(
            a.shape == b.shape and np.array_equal(a, b),
            "sample draws with torch's random generator",
            f"a full memory of {cap}, sample({max(2, cap // 3)}) twice after the same torch.manual_seed: your "
            f"rewards {fmt(a)} then {fmt(b)}, expected the same draw twice (any draw, but from torch's "
            "generator)",
            weight=0.5,
            central=True,
        )

    def young():
        k = int(ref["young_k"])
        got_r = np.sort(array(got, "young"))
        return check(
            got_r.shape == (k,) and np.array_equal(got_r, 100.0 + np.arange(k)),
            "a memory that is not full samples only the transitions stored so far",
            f"a memory of capacity {cap} holding {k} "
            f"transitions (rewards 100 … {100 + k - 1}), sample({cap}): your rewards {fmt(got_r)}, expected "
            f"the {k} stored ones",
            central=True,
        )

    def after_chunk(i):
        return f"after chunk {i[0] + 1}"

    def with_stored(i):
        return f"with {(cap, 55)[i[0]]} stored"

    dtypes = {k: value(got, f"dtype_{k}") for k in TRANSITION}
    want = {k: "torch.int64" if k == "actions" else "torch.float32" for k in TRANSITION}
    return [
        close(
            got,
            ref,
            "lengths",
            "len(memory) after each remember (never above capacity)",
            rtol=0,
            atol=0,
            case=stream,
            describe=after_chunk,
            central=True,
        ),
        close(
            got,
            ref,
            "default_len",
            "sample() draws min(50, len(memory)) transitions",
            rtol=0,
            atol=0,
            case="sample()",
            describe=with_stored,
            weight=0.5,
        ),
        *guard(
            "after the wrap-around: the newest transitions",
            functools.partial(
                newest,
                "wrap",
                wrap,
                "after a chunk that runs past the end, the memory holds exactly the newest `capacity`",
            ),
            weight=2,
            central=True,
        ),
        *guard(
            "sample(capacity + 7) returns the newest transitions",
            functools.partial(
                newest, "full", stream, "sample(capacity + 7) returns exactly the newest `capacity` transitions"
            ),
            weight=2,
            central=True,
        ),
        check(
            dtypes == want,
            "sample returns tensors of the documented dtypes",
            f"your dtypes {dtypes}, expected {want}",
            weight=0.5,
        ),
        *guard("sample(k) is uniform over the stored transitions", sampling, weight=2, central=True),
        *guard("sample draws with torch's random generator", seeded, weight=0.5, central=True),
        *guard("a memory that is not full", young, central=True),
    ]


def epsilon_checks(got, q, mask) -> list:
    """q3's checks of the actions ``got`` that epsilon_greedy chose for the rows ``q`` / ``mask`` of
    :func:`labkit_hidden.maze_cases.eps_inputs` at ε = 0, 1 (twice, one generator seed) and 0.3."""
    rows = np.arange(len(q))
    greedy = q.argmax(axis=1)
    n_valid = mask.sum(axis=1)
    case = f"{len(q)} rows of random Q-values and masks"

    def actions(key):
        return array(got, key, shape=(len(q),))

    def eps0():
        a = actions("eps0")
        bad = np.flatnonzero(a != greedy)
        return check(
            bad.size == 0,
            "ε = 0: every action is the greedy one (argmax Q, walls included)",
            f"{case}, ε = 0: {bad.size} actions are not the argmax of their row"
            + (f" (row {bad[0]}: your action {int(a[bad[0]])}, expected {int(greedy[bad[0]])})" if bad.size else ""),
            weight=2,
            central=True,
        )

    def eps1():
        a = np.clip(actions("eps1").astype(np.int64), -1, 4)
        on = (a >= 0) & (a < 4)
        invalid = int((~on).sum() + (~mask[rows[on], a[on]].astype(bool)).sum())
        counts = np.bincount(np.clip(a, 0, 3), minlength=4).astype(float)
        share = mask / n_valid[:, None]  # each row's probability of each action
        expected = share.sum(axis=0)
        sd = np.sqrt((share * (1 - share)).sum(axis=0))
        return [
            check(
                invalid == 0,
                "ε = 1: every random action is a valid move",
                f"{case}, ε = 1: {invalid} of your actions hit a wall (action_mask 0), expected 0",
                central=True,
            ),
            check(
                invalid == 0 and bool(np.all(np.abs(counts - expected) <= 5 * sd + 1)),
                "ε = 1: uniform among the valid moves",
                f"{case}, ε = 1: your counts per action {counts.astype(int).tolist()}, "
                f"expected about {np.round(expected).astype(int).tolist()}",
                central=True,
                margin=1 - float(np.max(np.abs(counts - expected) / (5 * sd + 1))),
            ),
        ]

    def eps03():
        a = actions("eps03").astype(np.int64)
        off = a != greedy
        p_off = 0.3 * (1 - mask[rows, greedy] / n_valid)  # each row's probability of a non-greedy action
        ok = abs(off.sum() - p_off.sum()) <= 5 * np.sqrt((p_off * (1 - p_off)).sum()) + 1 and bool(
            mask[rows[off], np.clip(a[off], 0, 3)].all()
        )
        return check(
            ok,
            "ε = 0.3: a random valid move in about 30 % of the rows, greedy otherwise",
            f"{case}, ε = "
            f"0.3: {int(off.sum())} of your actions differ from the greedy one, expected about "
            f"{p_off.sum():.0f} (one coin per row, then a uniform valid move)",
            weight=2,
            central=True,
        )

    def same_rng():
        a = array(got, "eps1")
        b = array(got, "eps1_again")
        return check(
            np.array_equal(a, b),
            "randomness comes only from the rng argument",
            f"{case}, ε = 1, two calls "
            f"with generators of the same seed: {int((a != b).sum()) if a.shape == b.shape else 'all'} "
            "actions differ, expected 0",
            central=True,
        )

    parts = [
        (eps0, "ε = 0: greedy", 2),
        (eps1, "ε = 1: valid and uniform", 2),
        (eps03, "ε = 0.3", 2),
        (same_rng, "randomness from rng", 1),
    ]
    return [c for fn, what, weight in parts for c in guard(what, fn, weight=weight, central=True)]
