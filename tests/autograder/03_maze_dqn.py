"""Hidden checks of lesson 03 (maze DQN), on the authoring kit. Instructor-only: never shipped.
Each exercise is judged alone (``uses``: q5 on the reference td_target, q8 on the reference dqn_update, q6 on the
reference q1–q5); judges redraw the probes' inputs from ``ctx.rng``. q6 trains the student's DQN watched
(``labkit.maze.TrainingWatch``: the loop steps its card names); the judge plays the exported Q-values in its own MazeEnv."""
import numpy as np

from labkit.grader.authoring import (Unusable, array, check, close, draw_weights, float_state, fmt, guard, judge, kernel,
                                     list_or, listing, number_or, probe, sequential_with, step_checks, table_checks, value)
from labkit.maze import MAZE_7X7, MazeEnv, maze_label, sample_mazes

GRADING_PARAMETERS = {"MAX_UPDATES": 6000, "LOG_EVERY": 10, "ABLATION_SEEDS": 1, "ABLATION_UPDATES": 200,
                      "UNSEEN_MAZES": 1, "ATARI_STEPS": 0}   # about 20 s of notebook on an idle 2-core laptop
CELL_TIMEOUT, NOTEBOOK_TIMEOUT, PROBE_TIMEOUT = 180, 600, 90
TRANSITION = ("obs", "actions", "rewards", "next_obs", "dones")
LAYERS = ["first layer's weight", "first layer's bias", "second layer's weight", "second layer's bias"]
BN_LAYERS = ["first Linear's weight", "first Linear's bias", "BatchNorm's weight", "BatchNorm's bias",
             "BatchNorm's running mean", "BatchNorm's running variance", "last Linear's weight", "last Linear's bias"]


@kernel
def td_cases(rng):
    """q2's three (network parameters, batch, γ) cases, as NumPy; each batch has a done = 1 and a done = 0."""
    cases = []
    for _ in range(3):
        b, n_obs, n_actions = int(rng.integers(5, 40)), int(rng.integers(3, 12)), int(rng.integers(2, 6))
        cases.append({"params": [rng.normal(0, 0.7, size=s) for s in [(16, n_obs), (16,), (n_actions, 16), (n_actions,)]],
                      "rewards": rng.normal(size=b), "next_obs": rng.normal(size=(b, n_obs)),
                      "dones": (rng.random(b) < 0.3).astype(float), "gamma": float(rng.uniform(0.5, 0.99))})
        cases[-1]["dones"][:2] = (1.0, 0.0)       # every batch holds an end of game and a step that goes on
    return cases


@kernel
def eps_inputs(rng):
    """q3's 4000 rows of Q-values and masks (at least one valid move per row; in the first 400 two actions tie for
    the maximum: np.argmax takes the first), and two generator seeds."""
    import numpy as np
    q, mask = rng.normal(size=(4000, 4)), (rng.random((4000, 4)) < 0.6).astype(np.int64)
    tie = rng.integers(0, 4, 400)
    q[np.arange(400), tie] = q[np.arange(400), (tie + rng.integers(1, 4, 400)) % 4] = 10.0
    mask[np.arange(4000), rng.integers(0, 4, 4000)] = 1
    return q, mask, int(rng.integers(2**31)), int(rng.integers(2**31))


@kernel
def q6_runs(rng):
    """q6's (maze, training seed, DQNConfig fields): a random maze with 3 updates per env step (20 is no multiple of
    3: the checks and copies fall inside an env step), then the report's 7x7 with 2 (every field passed, so an edited
    default cannot change what is judged)."""
    from labkit.maze import sample_mazes
    cfg = {"n_rats": 32, "hidden": 128, "lr": 5e-3, "gamma": 0.95, "epsilon": 0.1, "memory_factor": 32,
           "batch_size": 256, "updates_per_step": 2, "sync_every": 10, "check_every": 20, "max_updates": 8000}
    return [(maze, int(rng.integers(1000)), dict(cfg, updates_per_step=u))
            for maze, u in zip(sample_mazes(rng, 1, 5, 8)[::-1], (3, 2))]


@kernel
def random_batch(rng, b, n_actions, draw_obs):
    """(obs, actions, rewards, next_obs, dones) of b random transitions; ``draw_obs()`` draws observations."""
    import torch
    f32 = lambda a: torch.tensor(a, dtype=torch.float32)  # noqa: E731
    return (f32(draw_obs()), torch.tensor(rng.integers(0, n_actions, b), dtype=torch.int64), f32(rng.normal(size=b)),
            f32(draw_obs()), f32(rng.random(b) < 0.3))


# --- q1: the replay memory -----------------------------------------------------------------------------------------
@probe("q1_replay_memory")
def memory_of_a_stream(ns, rng):
    """Transitions (reward = index) in chunks, every other one as tensors: capacity - 2, 5 (it runs past the end:
    the wrap-around with a partial chunk) and 3, then random chunks; every stored transition after the wrap and at
    the end, 300 small samples, the default one, two under one torch seed, and a memory that is not full yet."""
    import numpy as np
    import torch
    torch.manual_seed(int(rng.integers(2**31)))
    capacity, obs_size = int(rng.integers(6, 40)), int(rng.integers(2, 9))
    memory, lengths, first, out, sizes = ns["ReplayMemory"](capacity, obs_size), [], 0, {}, [capacity - 2, 5, 3]

    def stored(tag):        # sample(capacity + 7): every stored transition, as the five fields
        for name, t in zip(("obs", "actions", "rewards", "next_obs", "dones"), memory.sample(capacity + 7)):
            out[f"{tag}_{name}"], out[f"dtype_{name}"] = torch.as_tensor(t).double(), str(torch.as_tensor(t).dtype)
    while first < 2.5 * capacity:
        k = sizes.pop(0) if sizes else int(rng.integers(1, capacity + 1))
        obs, nxt = (rng.normal(size=(k, obs_size)).astype(np.float32) for _ in range(2))
        chunk = [obs, rng.integers(0, 4, size=k), np.arange(first, first + k).astype(np.float32), nxt, rng.random(k) < 0.3]
        if len(lengths) % 2:      # every other chunk as tensors (dones as float), the others as NumPy (dones bool)
            chunk = [torch.tensor(c, dtype=torch.float32 if c.dtype == bool else None) for c in chunk]
        memory.remember(*chunk)
        lengths.append(len(memory))
        first += k
        if first == capacity + 6:
            stored("wrap")
    stored("full")
    big = ns["ReplayMemory"](64, obs_size)            # more than 50 stored: sample() draws 50
    big.remember(*(np.zeros((55, obs_size), np.float32), np.zeros(55, np.int64), np.arange(55.0), np.zeros((55, obs_size),
                                                                                                    np.float32), np.zeros(55)))
    out.update(lengths=lengths, n=first, capacity=capacity, default_len=[len(memory.sample()[2]), len(big.sample()[2])])
    out["part"] = torch.stack([torch.as_tensor(memory.sample(max(2, capacity // 3))[2]).double() for _ in range(300)])
    seed, same = int(rng.integers(2**31)), []
    for _ in range(2):
        torch.manual_seed(seed)
        same.append(torch.as_tensor(memory.sample(max(2, capacity // 3))[2]).double())
    young = ns["ReplayMemory"](capacity, obs_size)        # not full: a sample holds only what was stored
    k = int(rng.integers(2, capacity - 2))
    young.remember(rng.normal(size=(k, obs_size)).astype(np.float32), rng.integers(0, 4, size=k),
                   (100.0 + np.arange(k)).astype(np.float32), rng.normal(size=(k, obs_size)).astype(np.float32), np.zeros(k))
    return {**out, "same_seed": same, "young_k": k, "young": torch.as_tensor(young.sample(capacity)[2]).double()}


@judge("q1_replay_memory")
def memory_keeps_the_newest(got, ref, ctx):
    cap = ref["capacity"]
    stream = f"a stream of {ref['n']} transitions (reward = index) into a memory of capacity {cap}"
    wrap = f"chunks of {cap - 2}, 5 and 3 transitions (reward = index) into a memory of capacity {cap} (the 5 run " \
        "past the end of the buffer)"

    def newest(tag, case, what):
        rewards, want = array(got, f"{tag}_rewards"), array(ref, f"{tag}_rewards")
        order, ref_order = np.argsort(rewards), np.argsort(want)
        ok = rewards.shape == want.shape and np.array_equal(rewards[order], want[ref_order])
        whole = ok and all(np.allclose(array(got, f"{tag}_{k}")[order], array(ref, f"{tag}_{k}")[ref_order], atol=1e-6)
                           for k in ("obs", "actions", "next_obs", "dones"))   # a row stays one transition
        return [check(ok, what, f"{case}, sample({cap + 7}): your rewards {fmt(np.sort(rewards))}, expected the newest "
                      f"{cap}: {fmt(np.sort(want))} (overwrite the oldest first, each stored one once)", weight=2,
                      central=True)] + ([check(whole, "each sampled row is one whole transition (s, a, r, s', done)",
                                               f"{case}: a row's obs / action / next_obs / done belong to another "
                                               "transition than its reward", central=True)] if ok else [])

    def sampling():
        part, kept = array(got, "part"), np.sort(array(ref, "full_rewards"))
        repeats = sum(len(row) - len(set(row.tolist())) for row in part)
        counts = np.array([(part == r).sum() for r in kept], dtype=float)
        (n_draws, k), case = part.shape, f"300 calls of sample({part.shape[1]}) from a full memory of {cap}"
        expected, sd, inside = n_draws * k / len(kept), np.sqrt(n_draws * k / len(kept) * (1 - k / len(kept))) + 1e-9, \
            bool(np.isin(part, kept).all())
        uniform = inside and bool(np.all(np.abs(counts - expected) <= 5 * sd)) and k == max(2, len(kept) // 3)
        return [check(repeats == 0, "sample(k) draws k distinct transitions", f"{case}: {repeats} repeated "
                      "transitions, expected 0 (draw without replacement)", central=True),
                check(uniform, "sample(k) is uniform over the stored transitions", f"{case}: each stored transition "
                      f"came up {int(counts.min())} to {int(counts.max())} times, expected about {expected:.0f}" +
                      ("" if inside else ", and some were not stored any more"), central=True)]

    def seeded():
        pair = value(got, "same_seed")
        a, b = (array({"v": x}, "v") for x in (pair if isinstance(pair, list) and len(pair) == 2 else [None, None]))
        return check(a.shape == b.shape and np.array_equal(a, b), "sample draws with torch's random generator",
                     f"a full memory of {cap}, sample({max(2, cap // 3)}) twice after the same torch.manual_seed: your "
                     f"rewards {fmt(a)} then {fmt(b)}, expected the same draw twice (any draw, but from torch's "
                     "generator)", weight=0.5, central=True)

    def young():
        k, got_r = int(ref["young_k"]), np.sort(array(got, "young"))
        return check(got_r.shape == (k,) and np.array_equal(got_r, 100.0 + np.arange(k)), "a memory that is not "
                     "full samples only the transitions stored so far", f"a memory of capacity {cap} holding {k} "
                     f"transitions (rewards 100 … {100 + k - 1}), sample({cap}): your rewards {fmt(got_r)}, expected "
                     f"the {k} stored ones", central=True)

    dtypes = {k: value(got, f"dtype_{k}") for k in TRANSITION}
    want = {k: "torch.int64" if k == "actions" else "torch.float32" for k in TRANSITION}
    return [close(got, ref, "lengths", "len(memory) after each remember (never above capacity)", rtol=0, atol=0,
                  case=stream, describe=lambda i: f"after chunk {i[0] + 1}", central=True),
            close(got, ref, "default_len", "sample() draws min(50, len(memory)) transitions", rtol=0, atol=0,
                  case="sample()", describe=lambda i: f"with {(cap, 55)[i[0]]} stored", weight=0.5),
            *guard("after the wrap-around: the newest transitions", lambda: newest(
                "wrap", wrap, "after a chunk that runs past the end, the memory holds exactly the newest `capacity`"),
                weight=2, central=True),
            *guard("sample(capacity + 7) returns the newest transitions", lambda: newest(
                "full", stream, "sample(capacity + 7) returns exactly the newest `capacity` transitions"),
                weight=2, central=True),
            check(dtypes == want, "sample returns tensors of the documented dtypes", f"your dtypes {dtypes}, expected "
                  f"{want}", weight=0.5),
            *guard("sample(k) is uniform over the stored transitions", sampling, weight=2, central=True),
            *guard("sample draws with torch's random generator", seeded, weight=0.5, central=True),
            *guard("a memory that is not full", young, central=True)]


# --- q2: the TD target ---------------------------------------------------------------------------------------------
@probe("q2_td_target")
def targets_of_random_batches(ns, rng):
    import torch
    out, f32 = {}, lambda a: torch.tensor(a, dtype=torch.float32)  # noqa: E731
    for i, c in enumerate(td_cases(rng)):
        n_obs, n_actions = c["params"][0].shape[1], c["params"][3].shape[0]
        net = sequential_with(torch.nn.Linear(n_obs, 16), torch.nn.ReLU(), torch.nn.Linear(16, n_actions), params=c["params"])
        y = ns["td_target"](f32(c["rewards"]), f32(c["next_obs"]), f32(c["dones"]), net, c["gamma"])
        out[f"y{i}"], out[f"grad{i}"] = torch.as_tensor(y).detach().double(), bool(getattr(y, "requires_grad", False))
    return out


@judge("q2_td_target")
def targets_match(got, ref, ctx):
    checks = [close(got, ref, f"y{i}", f"targets of random batch #{i + 1}", rtol=1e-5, atol=1e-6, central=True,
                    case=f"batch #{i + 1} ({len(d)} transitions, {int(d.sum())} with done = 1, γ = {c['gamma']:.3f})",
                    describe=lambda idx, d=d: f"transition {idx[0]} (done = {int(d[idx[0]])})")
              for i, c in enumerate(td_cases(ctx.rng("q2_td_target"))) for d in [c["dones"]]]
    return checks + [check(not any(value(got, f"grad{i}", True) for i in range(3)), "the target carries no gradient",
                           "batch #1: your y has requires_grad = True, expected False (the target is a constant of the "
                           "regression)", central=True)]


# --- q3: ε-greedy --------------------------------------------------------------------------------------------------
@probe("q3_epsilon_greedy")
def actions_at_three_epsilons(ns, rng):
    import numpy as np
    q, mask, seed_a, seed_b = eps_inputs(rng)
    runs = {"eps0": (0.0, seed_a), "eps1": (1.0, seed_a), "eps1_again": (1.0, seed_a), "eps03": (0.3, seed_b)}
    return {k: np.asarray(ns["epsilon_greedy"](q.copy(), eps, mask.copy(), np.random.default_rng(s))).astype(np.int64)
            for k, (eps, s) in runs.items()}


@judge("q3_epsilon_greedy")
def actions_follow_epsilon(got, ref, ctx):
    q, mask, _, _ = eps_inputs(ctx.rng("q3_epsilon_greedy"))
    rows, greedy, n_valid = np.arange(len(q)), q.argmax(axis=1), mask.sum(axis=1)
    case, actions = f"{len(q)} rows of random Q-values and masks", lambda key: array(got, key, shape=(len(q),))

    def eps0():
        a = actions("eps0")
        bad = np.flatnonzero(a != greedy)
        return check(bad.size == 0, "ε = 0: every action is the greedy one (argmax Q, walls included)",
                     f"{case}, ε = 0: {bad.size} actions are not the argmax of their row" + (
                         f" (row {bad[0]}: your action {int(a[bad[0]])}, expected {int(greedy[bad[0]])})"
                         if bad.size else ""), weight=2, central=True)

    def eps1():
        a = np.clip(actions("eps1").astype(np.int64), -1, 4)
        on = (a >= 0) & (a < 4)
        invalid = int((~on).sum() + (~mask[rows[on], a[on]].astype(bool)).sum())
        counts, share = np.bincount(np.clip(a, 0, 3), minlength=4).astype(float), mask / n_valid[:, None]
        expected, sd = share.sum(axis=0), np.sqrt((share * (1 - share)).sum(axis=0))
        return [check(invalid == 0, "ε = 1: every random action is a valid move", f"{case}, ε = 1: {invalid} of your "
                      "actions hit a wall (action_mask 0), expected 0", central=True),
                check(invalid == 0 and bool(np.all(np.abs(counts - expected) <= 5 * sd + 1)), "ε = 1: uniform among "
                      f"the valid moves", f"{case}, ε = 1: your counts per action {counts.astype(int).tolist()}, "
                      f"expected about {np.round(expected).astype(int).tolist()}", central=True)]

    def eps03():
        a = actions("eps03").astype(np.int64)
        off, p_off = a != greedy, 0.3 * (1 - mask[rows, greedy] / n_valid)
        ok = abs(off.sum() - p_off.sum()) <= 5 * np.sqrt((p_off * (1 - p_off)).sum()) + 1 and \
            bool(mask[rows[off], np.clip(a[off], 0, 3)].all())
        return check(ok, "ε = 0.3: a random valid move in about 30 % of the rows, greedy otherwise", f"{case}, ε = "
                     f"0.3: {int(off.sum())} of your actions differ from the greedy one, expected about "
                     f"{p_off.sum():.0f} (one coin per row, then a uniform valid move)", weight=2, central=True)

    def same_rng():
        a, b = array(got, "eps1"), array(got, "eps1_again")
        return check(np.array_equal(a, b), "randomness comes only from the rng argument", f"{case}, ε = 1, two calls "
                     f"with generators of the same seed: {int((a != b).sum()) if a.shape == b.shape else 'all'} "
                     "actions differ, expected 0", central=True)

    parts = [(eps0, "ε = 0: greedy", 2), (eps1, "ε = 1: valid and uniform", 2), (eps03, "ε = 0.3", 2),
             (same_rng, "randomness from rng", 1)]
    return [c for fn, what, weight in parts for c in guard(what, fn, weight=weight, central=True)]


# --- q4: the completion check --------------------------------------------------------------------------------------
@probe("q4_greedy_wins")
def wins_of_known_policies(ns, rng):
    """Grader-drawn mazes, each with a shortest-path policy, three perturbed copies and a random network."""
    import numpy as np
    from labkit.maze import known_policies, sample_mazes
    return {f"{m}_{name}": np.asarray(ns["greedy_wins"](net, maze)) for m, maze in enumerate(sample_mazes(rng, 2, 4, 9))
            for name, net in known_policies(maze, rng).items()}


@judge("q4_greedy_wins")
def wins_match(got, ref, ctx):
    drawn, word = sample_mazes(ctx.rng("q4_greedy_wins"), 2, 4, 9), lambda won: "won" if won else "lost"  # noqa: E731
    names = {"shortest": "the shortest-path policy", "network": "the random network's policy"}

    def problem(key):       # '' when your won / lost of each cell is right, else where and how it differs
        m, policy = int(key.split("_")[0]), key.split("_", 1)[1]
        where = f"{maze_label(drawn[m], m)}, " + (names.get(policy) or
                                                 f"perturbed policy #{int(policy.removeprefix('perturbed')) + 1}")
        want = array(ref, key)
        try:
            wins = array(got, key, shape=want.shape).astype(bool)
        except Unusable as exc:
            return f"{where}: {exc}"
        bad = np.flatnonzero(wins != want.astype(bool))
        return bad.size and f"{where}, cell {MazeEnv(drawn[m]).free_cells[bad[0]]}: your value {word(wins[bad[0]])}, " \
            f"expected {word(want[bad[0]])} ({bad.size} of {len(wins)} cells differ)"

    def policies(kind):
        return [p for p in map(problem, sorted(k for k in ref if k.split("_", 1)[1].startswith(kind))) if p]
    return [check(not bad, f"won / lost per free cell under {words}", "; ".join(bad[:2]), weight=weight, central=True)
            for words, bad, weight in [("a shortest-path policy", policies("shortest"), 1), ("shortest-path policies "
                                       "with a few random cells (loops, wall bumps)", policies("perturbed"), 2),
                                       ("a random network's policy", policies("network"), 1)]]


# --- q5 and q8: one DQN step ---------------------------------------------------------------------------------------
@probe("q5_dqn_update", uses=["q2_td_target"])
def two_update_steps(ns, rng):
    import torch
    n_obs, n_actions = int(rng.integers(3, 10)), int(rng.integers(2, 6))
    q_net, target = (sequential_with(torch.nn.Linear(n_obs, 12), torch.nn.ReLU(), torch.nn.Linear(12, n_actions),
                                     params=lambda s: rng.normal(0, 0.5, size=s)) for _ in range(2))
    optimizer = torch.optim.SGD(q_net.parameters(), lr=float(rng.uniform(0.01, 0.3)))
    gamma, losses, sizes = float(rng.uniform(0.5, 0.99)), [], []
    for _ in range(2):
        b = int(rng.integers(4, 30))
        loss = ns["dqn_update"](q_net, target, optimizer, random_batch(rng, b, n_actions,
                                                                       lambda: rng.normal(size=(b, n_obs))), gamma)
        losses.append(loss if isinstance(loss, float) else None)
        sizes.append(b)
    return {"loss": losses, "q_net": float_state(q_net), "target": float_state(target), "sizes": sizes}


@judge("q5_dqn_update")
def update_matches(got, ref, ctx):
    case = f"two calls with SGD on random batches of {ref['sizes'][0]} and {ref['sizes'][1]} transitions"
    return step_checks(got, ref, case, ("the loss of each step (MSE before the step)", 1, True), LAYERS, [
        ("q_net", "q_net after two update steps (one SGD step per call on the mean squared error between Q(s, a) and "
                  "the TD target)", 2, ""), ("target", "the target network is untouched", 1, "")],
        describe=lambda i: f"call {i[0] + 1}")


@probe("q8_atari_update", uses=["q5_dqn_update"])
def one_batchnorm_step(ns, rng):
    import torch
    hidden, n_actions = int(rng.integers(4, 12)), int(rng.integers(2, 6))
    q_net, target = (sequential_with(torch.nn.Linear(128, hidden), torch.nn.ReLU(), torch.nn.BatchNorm1d(hidden),
                                     torch.nn.Linear(hidden, n_actions), params=lambda s: rng.normal(0, 0.2, size=s))
                     for _ in range(2))
    q_net.eval()
    target.train()        # the student's step must switch it to eval
    b = int(rng.integers(8, 24))
    batch = random_batch(rng, b, n_actions, lambda: rng.integers(0, 256, size=(b, 128)))
    loss = ns["atari_update"](q_net, target, torch.optim.SGD(q_net.parameters(), lr=float(rng.uniform(0.001, 0.05))),
                              batch, float(rng.uniform(0.9, 0.999)))
    return {"loss": loss if isinstance(loss, float) else None, "q_net": float_state(q_net),
            "target": float_state(target), "b": b, "modes": [bool(q_net.training), bool(target.training)]}


@judge("q8_atari_update")
def atari_update_matches(got, ref, ctx):
    case = f"a grader-built BatchNorm network (q_net given in eval mode, target in train mode), a batch of {ref['b']}"
    return step_checks(got, ref, case, ("the loss of the step", 0.5, False), BN_LAYERS, [
        ("q_net", "q_net's weights and BatchNorm running statistics after the step", 2,
         " — q_net trains in train mode (batch statistics)"),
        ("target", "the target network (weights and running statistics) untouched", 2,
         " — the target network computes in eval mode, so its running statistics do not move")]) + \
        [check(value(got, "modes") == [False, False], "both networks left in eval mode", f"{case}: after your step "
               f"(q_net.training, target.training) = {value(got, 'modes')}, expected [False, False]", central=True)]


# --- q6: the training loop, watched (labkit.maze.TrainingWatch), replayed here ---------------------------------------
@kernel
def edge_config(cfg):
    """q6's third run: 4 rats, 2 updates, a check after them, all three ablations on and 16 hidden units."""
    return dict(cfg, n_rats=4, check_every=2, max_updates=2, use_target=False, use_replay=False, raw_input=True,
                hidden=16)


@kernel
def far_from_cheese(seed, maze, n_rats):
    """True when every rat of MazeVectorEnv(n_rats, maze).reset(seed=seed) starts two or more moves from the cheese."""
    import numpy as np
    from labkit.maze import MazeVectorEnv
    rats = MazeVectorEnv(n_rats, maze)
    rats.reset(seed=seed)
    return bool((np.abs(rats.agent - (np.array(rats.grid.shape) - 1)).sum(axis=1) >= 2).all())


@probe("q6_train_dqn", uses=["q1_replay_memory", "q2_td_target", "q3_epsilon_greedy", "q4_greedy_wins", "q5_dqn_update"])
def train_on_two_mazes(ns, rng):
    """Two watched runs (their Q-values of every free cell, the watch's facts, the history's rows, q_net's input mode
    and first layer), then the ablations' run of one env step and one check, whose rats all start two or more moves
    from the cheese: no game has finished there."""
    import numpy as np
    import torch
    from labkit.maze import MAZE_7X7, MazeEnv, TrainingWatch
    out, runs = {}, q6_runs(rng)

    def column(rows, key):
        ok = lambda v: isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)  # noqa: E731
        return [float(r[key]) if isinstance(r, dict) and ok(r.get(key)) else None for r in rows[:400]]
    edge_seed = next(int(s) for s in rng.integers(1000, size=100) if far_from_cheese(int(s), MAZE_7X7, 4))
    for i, (maze, seed, cfg) in enumerate(runs + [(MAZE_7X7, edge_seed, edge_config(runs[1][2]))]):
        with TrainingWatch(ns) as spy:
            q_net, history = ns["train_dqn"](maze, ns["DQNConfig"](**cfg), seed=seed)
        env, h = MazeEnv(maze), history if isinstance(history, dict) else {}
        with torch.no_grad():
            q = q_net(torch.tensor(np.stack([env.observation_of(c) for c in env.free_cells])))
        rows = h.get("rows") if isinstance(h.get("rows"), list) else []
        net = [getattr(q_net, "raw_input", None), [list(p.shape) for p in q_net.parameters()][:1]]
        out.update({f"q{i}": torch.as_tensor(q).double(), f"spy{i}": spy.f, f"net{i}": net, f"history{i}": {
            "solved": h.get("solved") is True, "updates": h.get("updates"), "rows": column(rows, "update"),
            "games": column(rows, "games"), "wins": column(rows, "wins"), "win_rate": column(rows, "win_rate")}})
    return out


LOOP = {"sync": ("the target network is a copy of q_net, refreshed every sync_every gradient steps", 2, True),
        "explore": ("each environment step takes epsilon_greedy's actions with ε = cfg.epsilon", 2, True),
        "final_obs": ("a rat whose game ended is remembered with info['final_obs'] as s'", 1, True),
        "updates": ("updates_per_step dqn_update calls per environment step, on cfg.batch_size samples", 1, True),
        "stop": ("a completion check every check_every steps; stop at the first solved one", 1, True),
        "memory": ("the memory holds cfg.memory_factor × n_cells transitions", 0.5, False),
        "history": ("history reports the updates, the solved flag and one row per check (games, wins, win_rate)", 0.5,
                    False),
        "network": ("q_net is QNetwork(n_cells, cfg.hidden, cfg.raw_input)", 0.5, False)}


def loop_problems(f, h, cfg, n_cells):
    """{step of LOOP: what went wrong} for the steps that one run's watched facts ``f`` and history ``h`` contradict."""
    num, lst = (lambda k: number_or(f, k)), (lambda k: list_or(f, k))  # noqa: E731
    U, C, E, steps, syncs, per_step, gammas = (num("updates"), cfg["sync_every"], cfg["check_every"], num("steps"),
                                               lst("syncs"), sorted(lst("per_step")), lst("gammas"))
    checks = sorted(set(lst("checks")) - {0})     # a check before training is harmless
    solved_at, n_syncs, copies = value(f, "solved_at"), num("n_syncs"), num("sync_equal")
    rows = value(h, "rows") if isinstance(value(h, "rows"), list) else None
    memory = [cfg["memory_factor"] * n_cells, n_cells]
    found = {
        "sync": (num("same_object") or U > C and (not syncs or syncs[0] > C or n_syncs < (U - 1) // C - 1 or copies !=
                                                  n_syncs or any(b - a != C for a, b in zip(syncs, syncs[1:]))),
                 f"in {U} gradient steps your target network " + (f"was q_net itself in {num('same_object')} and "
                 if num("same_object") else "") + f"changed {n_syncs} times ({copies} of them to a copy of q_net) "
                 f"after steps {listing(syncs)}; expected a separate copy of q_net, refreshed every {C} steps (after "
                 f"steps {listing(range(C, U, C))})"),
        "explore": ((steps and not num("eps_calls")) or lst("epsilons") != [cfg["epsilon"]] or num("followed") != steps
                    or num("eps_rows") != steps * cfg["n_rats"],
                    f"in {steps} environment steps epsilon_greedy was called {num('eps_calls')} times (ε = "
                    f"{listing(lst('epsilons'))}, {num('eps_rows')} rats in all) and {num('followed')} steps sent its "
                    f"actions; expected one call per step with ε = {cfg['epsilon']} for all {cfg['n_rats']} rats"),
        "final_obs": (not num("wins_stored") or num("wins_final") != num("wins_stored"),
                      f"of the {num('wins_stored')} winning transitions you remembered, {num('wins_final')} have the "
                      "rat on the cheese in s'; expected all (at least one): remember info['final_obs'] for a rat "
                      "whose game ended"),
        "updates": (per_step != [cfg["updates_per_step"]] or num("batch_max") != cfg["batch_size"] or
                    gammas != [cfg["gamma"]],
                    f"{U} dqn_update calls in {steps} environment steps ({listing(per_step)} between two steps), "
                    f"batches of at most {num('batch_max')}, γ = {listing(gammas)}; expected {cfg['updates_per_step']} "
                    f"per step on batches of {cfg['batch_size']}, γ = {cfg['gamma']}"),
        "stop": (checks != list(range(E, U + 1, E)) or (solved_at is not None and U != solved_at),
                 f"completion checks after gradient steps {listing(checks)}, first solved at {solved_at}, stopped "
                 f"after {U}; expected a check every {E} steps and the stop at the first one that wins everywhere"),
        "memory": (lst("capacities") != [memory], f"ReplayMemory built with (capacity, obs_size) "
                   f"{lst('capacities')}; expected {memory} (memory_factor × n_cells)"),
        "history": (not isinstance(h, dict) or value(h, "updates") != U or rows != checks or
                    value(h, "solved") is not (solved_at is not None),
                    f"history says updates = {value(h, 'updates')}, solved = {value(h, 'solved')}, rows at "
                    f"{listing(rows or [])}; your loop made {U} updates, checks at {listing(checks)}")}
    problems = {step: message for step, (bad, message) in found.items() if bad}
    return problems if "history" in problems else {**problems, **history_counts(f, h)}


def history_counts(f, h):
    """{"history": what is wrong} when the rows' games / wins are not the rats' finished games and wins at each
    check, or a win_rate is no fraction (0.0 while no game has finished), else {}."""
    at = [a for c, a in zip(list_or(f, "checks"), list_or(f, "at_checks")) if c != 0]   # as the rows: no update-0 check
    games, wins, rates = (list_or(h, k) for k in ("games", "wins", "win_rate"))
    if games != [a[0] for a in at] or wins != [a[1] for a in at]:
        return {"history": f"history's rows say games = {listing(games)}, wins = {listing(wins)}; the rats had "
                           f"finished {listing(a[0] for a in at)} games and won {listing(a[1] for a in at)} at those "
                           "checks (count each env step's finished games before its updates)"}
    bad = [i for i, (r, a) in enumerate(zip(rates, at)) if r is None or not 0 <= r <= 1 or (a[0] == 0 and r != 0)]
    return {"history": f"history's win_rate at the checks {listing(rates)}: row {bad[0]} (after {at[bad[0]][0]} "
                       "finished games) is not a fraction of the last n_cells // 2 games (0.0 while no game has "
                       "finished)"} if bad else {}


def greedy_rat_wins(got, key, maze, name):
    """The grader's own games: the full MazeEnv rules, greedy on the exported Q-values from each free cell."""
    env, what = MazeEnv(maze), f"greedy rat wins from every free cell of {name}"
    try:
        q = array(got, key, shape=(len(env.free_cells), 4))
    except Unusable as exc:
        return check(False, what, f"{name}: {exc}", weight=2, central=True)
    if not np.isfinite(q).all():
        return check(False, what, f"{name}: the Q-values contain NaN or inf", weight=2, central=True)
    lost = []
    for i, cell in enumerate(env.free_cells):
        env.reset(options={"start": cell})
        terminated, info = False, {}
        while not terminated:
            _, _, terminated, _, info = env.step(int(np.argmax(q[env.free_cells.index(env.agent)])))
        lost += [] if info["status"] == "win" else [cell]
    return check(not lost, what, f"{name}: after training the greedy policy loses from {len(lost)} of "
                 f"{len(env.free_cells)} cells, e.g. {listing(lost, 3)}; expected 0", weight=2, central=True)


@judge("q6_train_dqn")
def trained_rat_and_loop(got, ref, ctx):
    checks, problems = [], {}
    for i, (maze, _, cfg) in enumerate(q6_runs(ctx.rng("q6_train_dqn"))):
        checks.append(greedy_rat_wins(got, f"q{i}", maze, maze_label(maze, i)))
        for step, message in loop_problems(value(got, f"spy{i}"), value(got, f"history{i}"), cfg, maze.size).items():
            problems.setdefault(step, f"{maze_label(maze, i)}: {message}")
        raw, first = (list_or(got, f"net{i}") + [None, None])[:2]
        if raw is not False or first != [[cfg["hidden"], maze.size]]:
            problems.setdefault("network", f"{maze_label(maze, i)}: your q_net has raw_input = {raw} and a first "
                                           f"layer of shape {first}; expected False and [[{cfg['hidden']}, {maze.size}]]")
    edge, f, (raw, first) = edge_config(cfg), value(got, "spy2"), (list_or(got, "net2") + [None, None])[:2]
    where = ("one env step of 4 rats that all start two or more moves from the cheese, then a check (the report's 7x7 "
             "maze, use_target = use_replay = False, raw_input = True, hidden = 16)")
    found = {"sync": (number_or(f, "same_object") != number_or(f, "updates", -1) or number_or(f, "n_syncs"),
                      f"your target network was q_net itself in {number_or(f, 'same_object')} of "
                      f"{number_or(f, 'updates')} gradient steps and changed {number_or(f, 'n_syncs')} times; expected "
                      "q_net itself at every step (use_target = False)"),
             "memory": (list_or(f, "capacities") != [[4, MAZE_7X7.size]], f"ReplayMemory built with (capacity, "
                        f"obs_size) {list_or(f, 'capacities')}; expected {[[4, MAZE_7X7.size]]} (use_replay = False: "
                        "the latest step's n_rats transitions)"),
             "network": (raw is not True or first != [[edge["hidden"], MAZE_7X7.size]], f"your q_net has raw_input = "
                         f"{raw} and a first layer of shape {first}; expected True and [[16, {MAZE_7X7.size}]]")}
    if number_or(f, "games", -1) == 0:     # no game finished before its one check
        found["history"] = (True, history_counts(f, value(got, "history2")).get("history"))
    for step, (bad, message) in found.items():
        if bad and message:
            problems.setdefault(step, f"{where}: {message}")
    return checks + table_checks(LOOP, problems)


# --- q7: the Atari-RAM network -------------------------------------------------------------------------------------
@probe("q7_atari_qnet")
def atari_net_on_random_ram(ns, rng):
    import torch
    net = ns["AtariRamQNet"](int(rng.integers(3, 10)))
    out = {"shapes": sorted(list(p.shape) for p in net.parameters()),
           "n_bn": sum(isinstance(m, torch.nn.BatchNorm1d) for m in net.modules())}
    draw_weights(net, rng)      # grader-set weights, in module order (Linear / BatchNorm1d)
    with torch.no_grad():
        for mode, n in (("eval", 6), ("train", 9)):
            getattr(net, mode)()
            out[mode] = torch.as_tensor(net(torch.tensor(rng.integers(0, 256, size=(n, 128)), dtype=torch.uint8))).double()
    return out


@judge("q7_atari_qnet")
def atari_net_matches(got, ref, ctx):
    shapes, n_bn, n_actions = value(got, "shapes"), value(got, "n_bn"), ref["shapes"][0][0] if ref["shapes"] else "?"
    return [check(shapes == ref["shapes"] and n_bn == 2, "layer sizes 128 -> 1024 -> 1024 -> n_actions with two "
                  "BatchNorm1d", f"n_actions = {n_actions}: your parameter shapes {shapes} with {n_bn} BatchNorm1d "
                  f"layers, expected {ref['shapes']} with 2")] + \
        [close(got, ref, mode, f"Q-values in {mode} mode ({stats} statistics) for grader-set weights", rtol=1e-4,
               atol=1e-5, case=f"{n} random RAM states in {mode} mode", describe=lambda i: f"state {i[0]}, action {i[1]}",
               weight=2, central=True) for mode, stats, n in (("eval", "running", 6), ("train", "batch", 9))]
