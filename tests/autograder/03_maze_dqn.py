"""Hidden checks of lesson 03 (maze DQN), on the authoring kit; instructor-only. Each exercise is judged alone
(``uses``: q5 on the reference td_target, q8 on the reference dqn_update, q6 on the reference q1–q5); judges redraw
the probes' inputs (``labkit_hidden.maze_cases``) from ``ctx.rng``. q6 trains the student's DQN watched
(TrainingWatch; ``labkit_hidden.maze_audit``: the loop steps its facts contradict) and plays the exported Q-values in
its own MazeEnv."""

import numpy as np

from labkit.grader.authoring import (
    Unusable,
    array,
    check,
    close,
    draw_weights,
    float_state,
    guard,
    judge,
    list_or,
    listing,
    probe,
    ruled,
    sequential_with,
    step_checks,
    table_checks,
    value,
)
from labkit.maze import MAZE_7X7, MazeEnv
from labkit_hidden.maze_audit import LOOP, ablation_problems, loop_problems, network_problem
from labkit_hidden.maze_cases import (
    BN_LAYERS,
    LAYERS,
    ablation_config,
    eps_inputs,
    maze_label,
    sample_mazes,
    td_cases,
    training_runs,
)
from labkit_hidden.maze_draws import epsilon_checks, memory_checks

GRADING_PARAMETERS = {
    "MAX_UPDATES": 1000,
    "LOG_EVERY": 10,
    "ABLATION_SEEDS": 1,
    "ABLATION_UPDATES": 200,
    "UNSEEN_MAZES": 0,
    "ATARI_STEPS": 0,
}  # ~12 s of notebook; the solution's mazes need ≤ 760 steps,
# and 1000 caps what a loop that never solves them costs (no check reads the notebook's own runs)
CELL_TIMEOUT = 180
NOTEBOOK_TIMEOUT = 600
PROBE_TIMEOUT = 90


# --- q1: the replay memory -----------------------------------------------------------------------------------------
@probe("q1_replay_memory")
def memory_of_a_stream(ns, rng):
    from labkit_hidden.maze_cases import memory_stream

    return memory_stream(ns["ReplayMemory"], rng)


# Each exercise's map from its checks' properties to the card's rules (the first words found in a check's name).
Q1_RULES = {
    "len(memory)": "length",
    "sample() draws min": "batch_size",
    "draws k distinct": "batch_size",
    "runs past the end": "fifo",
    "returns exactly the newest": "fifo",
    "one whole transition": "whole_rows",
    "documented dtypes": "dtypes",
    "is uniform over": "uniform",
    "not full samples only": "uniform",
    "torch's random generator": "torch_seeded",
}
Q3_RULES = {
    "ε = 0.3": "per_row",
    "ε = 0:": "greedy",
    "valid move": "valid",
    "uniform among the valid": "valid",
    "only from the rng": "rng_only",
}
Q4_RULES = {"with a few random cells": "loops", "a shortest-path policy": "shortest", "random network": "network"}
Q5_RULES = {"the loss of each step": "loss", "q_net after": "step", "target network is untouched": "target_untouched"}
Q6_RULES = {
    "greedy rat wins": "solves",
    "QNetwork(": "network",
    "epsilon_greedy's actions": "acting",
    "final_obs": "terminal",
    "memory holds": "memory",
    "dqn_update calls per environment step": "updates",
    "target network is a copy": "target_sync",
    "completion check every": "checks",
    "history reports": "history",
}
Q7_RULES = {"layer sizes": "layers", "in eval mode": "eval_mode", "in train mode": "train_mode"}
Q8_RULES = {
    "the loss of the step": "loss",
    "q_net's weights and BatchNorm": "step",
    "the target network": "target_eval",
    "left in eval mode": "modes",
}


@judge("q1_replay_memory")
def memory_keeps_the_newest(got, ref, ctx):
    return ruled(Q1_RULES, memory_checks(got, ref))


# --- q2: the TD target ---------------------------------------------------------------------------------------------
@probe("q2_td_target")
def targets_of_random_batches(ns, rng):
    import torch

    from labkit_hidden.maze_cases import td_cases

    def f32(a):
        return torch.tensor(a, dtype=torch.float32)

    out = {}
    for i, c in enumerate(td_cases(rng)):
        n_obs = c["params"][0].shape[1]
        n_actions = c["params"][3].shape[0]
        layers = (torch.nn.Linear(n_obs, 16), torch.nn.ReLU(), torch.nn.Linear(16, n_actions))
        net = sequential_with(*layers, params=c["params"])
        y = ns["td_target"](f32(c["rewards"]), f32(c["next_obs"]), f32(c["dones"]), net, c["gamma"])
        out[f"y{i}"] = torch.as_tensor(y).detach().double()
        out[f"grad{i}"] = bool(getattr(y, "requires_grad", False))
    return out


def transition_of(dones):
    """``describe`` of a TD target: its transition, and whether it ends the game."""

    def describe(idx):
        return f"transition {idx[0]} (done = {int(dones[idx[0]])})"

    return describe


@judge("q2_td_target")
def targets_match(got, ref, ctx):
    checks, ended = [], []
    for i, c in enumerate(td_cases(ctx.rng("q2_td_target"))):
        d = c["dones"]
        ended += [(i, j, c["rewards"][j], len(d)) for j in np.flatnonzero(d == 1)]
        checks.append(
            close(
                got,
                ref,
                f"y{i}",
                f"targets of random batch #{i + 1}",
                rtol=1e-5,
                atol=1e-6,
                rule="target",
                case=f"batch #{i + 1} ({len(d)} transitions, {int(d.sum())} with done = 1, γ = {c['gamma']:.3f})",
                describe=transition_of(d),
            )
        )
    no_grad = not any(value(got, f"grad{i}", True) for i in range(3))

    def reward_only():  # where the game ended, y = r exactly: nothing is bootstrapped after the end
        def y(i, j, b):
            return float(array(got, f"y{i}", shape=(b,))[j])

        bad = [(i, j, r, b) for i, j, r, b in ended if abs(y(i, j, b) - r) > 1e-5 * (1 + abs(r))]
        i, j, r, b = bad[0] if bad else (0, 0, 0.0, 0)
        where = f"batch #{i + 1}, transition {j} (done = 1, r = {r:.4g})"
        mine = y(i, j, b) if bad else r
        return check(
            not bad, "y = r where the game ended", f"{where}: your y {mine:.6g}, expected {r:.6g}", rule="done"
        )

    return checks + [
        *guard("y = r where the game ended", reward_only, rule="done"),
        check(
            no_grad,
            "the target carries no gradient",
            "batch #1: your y has requires_grad = True, expected False (the target is a constant of the regression)",
            rule="no_gradient",
        ),
    ]


# --- q3: ε-greedy --------------------------------------------------------------------------------------------------
@probe("q3_epsilon_greedy")
def actions_at_three_epsilons(ns, rng):
    import numpy as np

    from labkit_hidden.maze_cases import eps_inputs

    q, mask, seed_a, seed_b = eps_inputs(rng)
    runs = {"eps0": (0.0, seed_a), "eps1": (1.0, seed_a), "eps1_again": (1.0, seed_a), "eps03": (0.3, seed_b)}
    return {
        k: np.asarray(ns["epsilon_greedy"](q.copy(), eps, mask.copy(), np.random.default_rng(s))).astype(np.int64)
        for k, (eps, s) in runs.items()
    }


@judge("q3_epsilon_greedy")
def actions_follow_epsilon(got, ref, ctx):
    q, mask, _, _ = eps_inputs(ctx.rng("q3_epsilon_greedy"))
    return ruled(Q3_RULES, epsilon_checks(got, q, mask))


# --- q4: the completion check --------------------------------------------------------------------------------------
@probe("q4_greedy_wins")
def wins_of_known_policies(ns, rng):
    import numpy as np  # grader-drawn mazes, each with a shortest-path policy, 3 perturbed copies, a random net

    from labkit_hidden.maze_cases import known_policies, sample_mazes

    return {
        f"{m}_{name}": np.asarray(ns["greedy_wins"](net, maze))
        for m, maze in enumerate(sample_mazes(rng, 2, 4, 9))
        for name, net in known_policies(maze, rng).items()
    }


def won_or_lost(won):
    return "won" if won else "lost"


@judge("q4_greedy_wins")
def wins_match(got, ref, ctx):
    drawn = sample_mazes(ctx.rng("q4_greedy_wins"), 2, 4, 9)
    names = {"shortest": "the shortest-path policy", "network": "the random network's policy"}

    def problem(key):  # '' when your won / lost of each cell is right, else where and how it differs
        m = int(key.split("_")[0])  # the maze's index; the policy's name
        policy = key.split("_", 1)[1]
        where = f"{maze_label(drawn[m], m)}, " + (
            names.get(policy) or f"perturbed policy #{int(policy.removeprefix('perturbed')) + 1}"
        )
        want = array(ref, key)
        try:
            wins = array(got, key, shape=want.shape).astype(bool)
        except Unusable as exc:
            return f"{where}: {exc}"
        bad = np.flatnonzero(wins != want.astype(bool))
        return bad.size and (
            f"{where}, cell {MazeEnv(drawn[m]).free_cells[bad[0]]}: your value "
            f"{won_or_lost(wins[bad[0]])}, expected {won_or_lost(want[bad[0]])} ({bad.size} of "
            f"{len(wins)} cells differ)"
        )

    def policies(kind):
        return [p for p in map(problem, sorted(k for k in ref if k.split("_", 1)[1].startswith(kind))) if p]

    kinds = [
        ("a shortest-path policy", policies("shortest"), 1),
        ("shortest-path policies with a few random cells (loops, wall bumps)", policies("perturbed"), 2),
        ("a random network's policy", policies("network"), 1),
    ]
    return ruled(
        Q4_RULES,
        [
            check(not bad, f"won / lost per free cell under {words}", "; ".join(bad[:2]), weight=weight)
            for words, bad, weight in kinds
        ],
    )


# --- q5 and q8: one DQN step ---------------------------------------------------------------------------------------
@probe("q5_dqn_update", uses=["q2_td_target"])
def two_update_steps(ns, rng):
    import functools

    import torch

    from labkit_hidden.maze_cases import random_batch

    n_obs = int(rng.integers(3, 10))
    n_actions = int(rng.integers(2, 6))
    q_net, target = (
        sequential_with(
            torch.nn.Linear(n_obs, 12),
            torch.nn.ReLU(),
            torch.nn.Linear(12, n_actions),
            params=lambda s: rng.normal(0, 0.5, size=s),
        )
        for _ in range(2)
    )
    optimizer = torch.optim.SGD(q_net.parameters(), lr=float(rng.uniform(0.01, 0.3)))
    gamma = float(rng.uniform(0.5, 0.99))
    losses = []
    sizes = []
    for _ in range(2):
        b = int(rng.integers(4, 30))
        batch = random_batch(rng, b, n_actions, functools.partial(rng.normal, size=(b, n_obs)))
        loss = ns["dqn_update"](q_net, target, optimizer, batch, gamma)
        losses.append(loss if isinstance(loss, float) else None)
        sizes.append(b)
    return {"loss": losses, "q_net": float_state(q_net), "target": float_state(target), "sizes": sizes}


def call_number(i):
    return f"call {i[0] + 1}"


@judge("q5_dqn_update")
def update_matches(got, ref, ctx):
    case = f"two calls with SGD on random batches of {ref['sizes'][0]} and {ref['sizes'][1]} transitions"
    return ruled(
        Q5_RULES,
        step_checks(
            got,
            ref,
            case,
            ("the loss of each step (MSE before the step)", 1, True),
            LAYERS,
            [
                (
                    "q_net",
                    "q_net after two update steps (one SGD step per call on the mean squared error between Q(s, a) and "
                    "the TD target)",
                    2,
                    "",
                ),
                ("target", "the target network is untouched", 1, ""),
            ],
            describe=call_number,
        ),
    )


@probe("q8_atari_update", uses=["q5_dqn_update"])
def one_batchnorm_step(ns, rng):
    import functools

    import torch

    from labkit_hidden.maze_cases import random_batch

    hidden = int(rng.integers(4, 12))
    n_actions = int(rng.integers(2, 6))
    q_net, target = (
        sequential_with(
            torch.nn.Linear(128, hidden),
            torch.nn.ReLU(),
            torch.nn.BatchNorm1d(hidden),
            torch.nn.Linear(hidden, n_actions),
            params=lambda s: rng.normal(0, 0.2, size=s),
        )
        for _ in range(2)
    )
    q_net.eval()
    target.train()  # the student's step must switch it to eval
    b = int(rng.integers(8, 24))
    batch = random_batch(rng, b, n_actions, functools.partial(rng.integers, 0, 256, size=(b, 128)))
    loss = ns["atari_update"](
        q_net,
        target,
        torch.optim.SGD(q_net.parameters(), lr=float(rng.uniform(0.001, 0.05))),
        batch,
        float(rng.uniform(0.9, 0.999)),
    )
    return {
        "loss": loss if isinstance(loss, float) else None,
        "q_net": float_state(q_net),
        "target": float_state(target),
        "b": b,
        "modes": [bool(q_net.training), bool(target.training)],
    }


@judge("q8_atari_update")
def atari_update_matches(got, ref, ctx):
    case = f"a grader-built BatchNorm network (q_net given in eval mode, target in train mode), a batch of {ref['b']}"
    networks = [
        (
            "q_net",
            "q_net's weights and BatchNorm running statistics after the step",
            2,
            " — q_net trains in train mode (batch statistics)",
        ),
        (
            "target",
            "the target network (weights and running statistics) untouched",
            2,
            " — the target network computes in eval mode, so its running statistics do not move",
        ),
    ]
    steps = step_checks(got, ref, case, ("the loss of the step", 0.5, False), BN_LAYERS, networks)
    modes = check(
        value(got, "modes") == [False, False],
        "both networks left in eval mode",
        f"{case}: after your step (q_net.training, target.training) = {value(got, 'modes')}, expected [False, False]",
        central=True,
    )
    return ruled(Q8_RULES, steps + [modes])


# --- q6: the training loop, watched (labkit.maze.TrainingWatch), replayed here ---------------------------------------
@probe(
    "q6_train_dqn", uses=["q1_replay_memory", "q2_td_target", "q3_epsilon_greedy", "q4_greedy_wins", "q5_dqn_update"]
)
def train_on_two_mazes(ns, rng):
    """Two watched runs, then the ablations' one env step and check with every rat 2+ moves from the cheese."""
    import numpy as np
    import torch

    from labkit.maze import MAZE_7X7, MazeEnv, TrainingWatch
    from labkit.maze.watch import history_summary
    from labkit_hidden.maze_cases import ablation_config, far_start, training_runs

    out = {}
    runs = training_runs(rng)
    edge_seed = far_start(rng, MAZE_7X7, 4)
    for i, (maze, seed, cfg) in enumerate(runs + [(MAZE_7X7, edge_seed, ablation_config(runs[1][2]))]):
        with TrainingWatch(ns) as spy:
            q_net, history = ns["train_dqn"](maze, ns["DQNConfig"](**cfg), seed=seed)
        env = MazeEnv(maze)
        with torch.no_grad():
            q = q_net(torch.tensor(np.stack([env.observation_of(c) for c in env.free_cells])))
        net = [getattr(q_net, "raw_input", None), [list(p.shape) for p in q_net.parameters()][:1]]
        out.update(
            {
                f"q{i}": torch.as_tensor(q).double(),
                f"spy{i}": spy.f,
                f"net{i}": net,
                f"history{i}": history_summary(history),
            }
        )
    return out


def greedy_rat_wins(got, key, maze, name):
    """The grader's own games: the full MazeEnv rules, greedy on the exported Q-values from each free cell."""
    env = MazeEnv(maze)
    what = f"greedy rat wins from every free cell of {name}"
    try:
        q = array(got, key, shape=(len(env.free_cells), 4))
    except Unusable as exc:
        return check(False, what, f"{name}: {exc}", weight=2, central=True)
    if not np.isfinite(q).all():
        return check(False, what, f"{name}: the Q-values contain NaN or inf", weight=2, central=True)
    lost = []
    for cell in env.free_cells:
        env.reset(options={"start": cell})
        terminated = False
        info = {}
        while not terminated:
            _, _, terminated, _, info = env.step(int(np.argmax(q[env.free_cells.index(env.agent)])))
        if info["status"] != "win":
            lost.append(cell)
    return check(
        not lost,
        what,
        f"{name}: after training the greedy policy loses from {len(lost)} of "
        f"{len(env.free_cells)} cells, e.g. {listing(lost, 3)}; expected 0",
        weight=2,
        central=True,
    )


@judge("q6_train_dqn")
def trained_rat_and_loop(got, ref, ctx):
    checks = []
    problems = {}
    runs = training_runs(ctx.rng("q6_train_dqn"))
    for i, (maze, _, cfg) in enumerate(runs):
        checks.append(greedy_rat_wins(got, f"q{i}", maze, maze_label(maze, i)))
        found = loop_problems(value(got, f"spy{i}"), value(got, f"history{i}"), cfg, maze.size)
        found["network"] = network_problem(list_or(got, f"net{i}"), cfg["hidden"], maze.size, False)
        problems.update(
            {step: f"{maze_label(maze, i)}: {m}" for step, m in found.items() if m and step not in problems}
        )
    edge = ablation_config(runs[1][2])
    where = (
        "one env step of 4 rats that all start two or more moves from the cheese, then a check (the report's 7x7 "
        "maze, use_target = use_replay = False, raw_input = True, hidden = 16)"
    )
    for step, message in ablation_problems(
        value(got, "spy2"), value(got, "history2"), list_or(got, "net2"), edge, MAZE_7X7.size
    ).items():
        problems.setdefault(step, f"{where}: {message}")
    return ruled(Q6_RULES, checks + table_checks(LOOP, problems))


# --- q7: the Atari-RAM network -------------------------------------------------------------------------------------
@probe("q7_atari_qnet")
def atari_net_on_random_ram(ns, rng):
    import torch

    net = ns["AtariRamQNet"](int(rng.integers(3, 10)))
    out = {
        "shapes": sorted(list(p.shape) for p in net.parameters()),
        "n_bn": sum(isinstance(m, torch.nn.BatchNorm1d) for m in net.modules()),
    }
    draw_weights(net, rng)  # grader-set weights, in module order (Linear / BatchNorm1d)
    with torch.no_grad():
        for mode, n in (("eval", 6), ("train", 9)):
            getattr(net, mode)()
            out[mode] = torch.as_tensor(
                net(torch.tensor(rng.integers(0, 256, size=(n, 128)), dtype=torch.uint8))
            ).double()
    return out


def state_and_action(i):
    return f"state {i[0]}, action {i[1]}"


@judge("q7_atari_qnet")
def atari_net_matches(got, ref, ctx):
    shapes = value(got, "shapes")
    n_bn = value(got, "n_bn")
    n_actions = ref["shapes"][0][0] if ref["shapes"] else "?"
    layers = check(
        shapes == ref["shapes"] and n_bn == 2,
        "layer sizes 128 -> 1024 -> 1024 -> n_actions with two BatchNorm1d",
        f"n_actions = {n_actions}: your parameter shapes {shapes} with {n_bn} BatchNorm1d "
        f"layers, expected {ref['shapes']} with 2",
    )
    q_values = [
        close(
            got,
            ref,
            mode,
            f"Q-values in {mode} mode ({stats} statistics) for grader-set weights",
            rtol=1e-4,
            atol=1e-5,
            case=f"{n} random RAM states in {mode} mode",
            describe=state_and_action,
            weight=2,
            central=True,
        )
        for mode, stats, n in (("eval", "running", 6), ("train", "batch", 9))
    ]
    return ruled(Q7_RULES, [layers] + q_values)
