"""Public checks of lesson 03 (maze DQN): fast, fixed inputs, hints that teach. They run in the
student's kernel and prove nothing; the hidden checks at grading use other inputs."""

from labkit.selfcheck import expect, public_check


def _transitions(first, n, obs_size=3):
    """n transitions whose reward is their index (first, first+1, ...): easy to tell apart."""
    import numpy as np

    idx = np.arange(first, first + n)
    obs = np.tile(idx[:, None], (1, obs_size)).astype(np.float32)
    return obs, idx % 4, idx.astype(np.float32), obs + 0.5, (idx % 2).astype(np.float32)


@public_check("q1_replay_memory")
def memory_keeps_the_newest(ns):
    """capacity 4 after 6 transitions: the last 4 are kept (FIFO)"""
    memory = ns["ReplayMemory"](4, 3)
    memory.remember(*_transitions(0, 3))
    expect(len(memory) == 3, f"after remembering 3 transitions len(memory) should be 3, got {len(memory)}")
    memory.remember(*_transitions(3, 3))
    expect(len(memory) == 4, "len(memory) never exceeds the capacity")
    obs, actions, rewards, next_obs, dones = memory.sample(50)
    expect(len(rewards) == 4, "sample(50) from 4 stored transitions returns all 4 (min(50, len(memory)))")
    expect(
        sorted(float(r) for r in rewards) == [2.0, 3.0, 4.0, 5.0],
        "the memory must hold the 4 NEWEST transitions: overwrite the oldest first",
    )
    memory.remember(*_transitions(6, 2))
    expect(
        sorted(float(r) for r in memory.sample(50)[2]) == [4.0, 5.0, 6.0, 7.0],
        "after 8 transitions into a memory of capacity 4, it must hold the last 4: keep going round the buffer",
    )
    expect(
        all(float(o[0]) == float(r) and float(n[0]) == float(r) + 0.5 for o, r, n in zip(obs, rewards, next_obs)),
        "obs, reward and next_obs of one sampled row must come from the same transition",
    )


@public_check("q1_replay_memory")
def sample_without_replacement(ns):
    """sample(k) returns k distinct transitions as tensors of the documented dtypes, reproducible under torch's seed"""
    import torch

    memory = ns["ReplayMemory"](20, 3)
    memory.remember(*_transitions(0, 20))
    obs, actions, rewards, next_obs, dones = memory.sample(12)
    expect(
        all(isinstance(t, torch.Tensor) for t in (obs, actions, rewards, next_obs, dones)),
        "sample returns torch tensors (obs, actions, rewards, next_obs, dones)",
    )
    expect(tuple(obs.shape) == (12, 3) and tuple(rewards.shape) == (12,), "sample(12) gives obs (12, 3), rewards (12,)")
    expect(len(set(rewards.tolist())) == 12, "the 12 sampled transitions must be distinct (no replacement)")
    expect(
        actions.dtype == torch.int64 and obs.dtype == torch.float32 and dones.dtype == torch.float32,
        "dtypes: actions int64, obs / rewards / next_obs / dones float32",
    )
    draws, state = [], torch.random.get_rng_state()  # put the notebook's random state back afterwards
    for _ in range(2):
        torch.manual_seed(7)
        draws.append(memory.sample(5)[2].tolist())
    torch.random.set_rng_state(state)
    expect(
        draws[0] == draws[1],
        "two sample(5) calls after the same torch.manual_seed(7) should draw the same "
        "transitions: draw with torch's global generator (any uniform draw is fine)",
    )


@public_check("q1_replay_memory")
def sample_of_a_young_memory(ns):
    """a memory that is not full yet samples only what it stored"""
    memory = ns["ReplayMemory"](10, 3)
    memory.remember(*_transitions(1, 4))
    rewards = sorted(float(r) for r in memory.sample(10)[2])
    expect(
        rewards == [1.0, 2.0, 3.0, 4.0],
        "with 4 transitions stored in a memory of capacity 10, sample(10) must "
        "return those 4: draw among the stored rows only, not the empty slots",
    )


@public_check("q2_td_target")
def target_of_a_tiny_net(ns):
    """y = r + γ max Q_target(s'), and y = r for a transition that ended the game"""
    import torch

    net = torch.nn.Linear(2, 3, bias=False)
    with torch.no_grad():
        net.weight.copy_(torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
    y = ns["td_target"](
        torch.tensor([0.5, -0.04]), torch.tensor([[1.0, 2.0], [-1.0, -3.0]]), torch.tensor([1.0, 0.0]), net, 0.9
    )
    expect(isinstance(y, torch.Tensor) and tuple(y.shape) == (2,), "td_target returns a (B,) tensor")
    expect(abs(float(y[0]) - 0.5) < 1e-6, "a transition with done = 1 has target r: no bootstrap after the game ends")
    expect(
        abs(float(y[1]) - (-0.04 + 0.9 * -1.0)) < 1e-5,
        "for done = 0 the target is r + γ · (the LARGEST Q-value of s' over actions)",
    )
    expect(not y.requires_grad, "the target must carry no gradient: compute it under torch.no_grad()")


@public_check("q3_epsilon_greedy")
def greedy_and_random(ns):
    """ε = 0 picks argmax; ε = 1 picks uniformly among valid moves"""
    import numpy as np

    f = ns["epsilon_greedy"]
    q = np.array([[0.1, 0.9, 0.3, 0.2], [1.0, -1.0, 0.0, 0.5]] * 500)
    mask = np.array([[1, 0, 1, 1], [0, 1, 1, 0]] * 500)
    greedy = np.asarray(f(q, 0.0, mask, np.random.default_rng(0)))
    expect(greedy.shape == (1000,), "one action per row: shape (B,)")
    expect((greedy == q.argmax(axis=1)).all(), "with ε = 0 every action is argmax Q — even into a wall")
    rand = np.asarray(f(q, 1.0, mask, np.random.default_rng(1)))
    expect(mask[np.arange(1000), rand].all(), "random moves must be valid: draw only where action_mask is 1")
    first = rand[0::2]
    shares = [np.mean(first == a) for a in (0, 2, 3)]
    expect(min(shares) > 0.25, "with ε = 1 each valid move should come up about equally often")
    again = np.asarray(f(q, 1.0, mask, np.random.default_rng(1)))
    expect((again == rand).all(), "use only the rng argument for randomness (same rng seed, same actions)")


@public_check("q4_greedy_wins")
def wins_with_a_shortest_path_policy(ns):
    """a shortest-path policy wins everywhere; a loop and a wall lose where they should"""
    import numpy as np

    from labkit.maze import MAZE_7X7, MazeEnv, shortest_path_table, table_net

    table = shortest_path_table(MAZE_7X7)
    wins = np.asarray(ns["greedy_wins"](table_net(table), MAZE_7X7))
    cells = MazeEnv(MAZE_7X7).free_cells
    expect(wins.shape == (len(cells),) and wins.dtype == bool, f"return a bool array of shape ({len(cells)},)")
    expect(wins.all(), "the greedy policy that follows a shortest path wins from every free cell")
    table[6, 5] = [0, 0, 0, 1]  # next to the cheese: DOWN, into the edge of the grid
    wins = np.asarray(ns["greedy_wins"](table_net(table), MAZE_7X7))
    expect(not wins[cells.index((6, 5))], "a rat that bumps into a wall forever never wins")
    expect(wins[cells.index((5, 6))], "cells whose path avoids the bad cell still win")
    table[6, 5] = [1, 0, 0, 0]  # LEFT to (6, 4), whose greedy move is RIGHT: a two-cell loop
    wins = np.asarray(ns["greedy_wins"](table_net(table), MAZE_7X7))
    expect(
        not wins[cells.index((6, 4))] and not wins[cells.index((6, 5))],
        "a rat walking back and forth between two cells never wins: stop and count it as lost",
    )


@public_check("q5_dqn_update")
def update_lowers_the_loss(ns):
    """repeated steps on one batch lower the loss and leave the target network alone"""
    import torch

    torch.manual_seed(0)
    q_net, target = torch.nn.Linear(3, 4), torch.nn.Linear(3, 4)
    before = [p.clone() for p in target.parameters()]
    opt = torch.optim.SGD(q_net.parameters(), lr=0.1)
    batch = (
        torch.randn(8, 3),
        torch.randint(0, 4, (8,)),
        torch.randn(8),
        torch.randn(8, 3),
        torch.tensor([0.0, 1.0] * 4),
    )
    losses = [ns["dqn_update"](q_net, target, opt, batch, 0.9) for _ in range(30)]
    expect(isinstance(losses[0], float), "return the loss as a Python float (float(loss))")
    expect(losses[-1] < 0.5 * losses[0], "the loss should fall on a fixed batch: zero_grad, backward, step")
    expect(all(torch.equal(a, b) for a, b in zip(before, target.parameters())), "only q_net may change")


def _bias_net(bias):
    """Linear(2, len(bias)) with zero weights: Q(s, ·) = bias for every s."""
    import torch

    net = torch.nn.Linear(2, len(bias))
    with torch.no_grad():
        net.weight.zero_()
        net.bias.copy_(torch.tensor(bias))
    return net


@public_check("q5_dqn_update")
def loss_of_a_known_batch(ns):
    """the loss is the mean of (y - Q(s, a))² over the batch, with y from the target network"""
    import torch

    q_net, target = _bias_net([1.0, 2.0, 3.0]), _bias_net([0.0, 0.0, 0.0])
    batch = (
        torch.zeros(2, 2),
        torch.tensor([0, 2]),
        torch.tensor([0.0, 1.0]),
        torch.zeros(2, 2),
        torch.tensor([0.0, 1.0]),
    )
    loss = ns["dqn_update"](q_net, target, torch.optim.SGD(q_net.parameters(), lr=0.0), batch, 0.9)
    # Q(s, a) = 1 and 3 for the actions taken; y = 0 + 0.9 · 0 and 1: ((1 - 0)² + (3 - 1)²) / 2
    expect(
        isinstance(loss, float) and abs(loss - 2.5) < 1e-5,
        f"a batch of 2 with Q(s, a) = 1 and 3 (the actions taken) and targets 0 and 1 has loss 2.5; yours "
        f"{loss!r}: take Q of the action taken (gather), the target from target_net, the MEAN of the squares",
    )


@public_check("q5_dqn_update")
def each_step_uses_only_its_own_gradient(ns):
    """a second call steps on its own batch's gradient (no gradient left over from the first)"""
    import copy

    import torch

    torch.manual_seed(1)
    q_net, target = torch.nn.Linear(3, 2), torch.nn.Linear(3, 2)

    def make():
        return torch.randn(6, 3), torch.randint(0, 2, (6,)), torch.randn(6), torch.randn(6, 3), torch.zeros(6)

    first, second = make(), make()
    opt = torch.optim.SGD(q_net.parameters(), lr=0.1)
    ns["dqn_update"](q_net, target, opt, first, 0.9)
    fresh = copy.deepcopy(q_net)
    ns["dqn_update"](q_net, target, opt, second, 0.9)
    ns["dqn_update"](fresh, target, torch.optim.SGD(fresh.parameters(), lr=0.1), second, 0.9)
    expect(
        all(torch.allclose(a, b, atol=1e-6) for a, b in zip(q_net.parameters(), fresh.parameters())),
        "the second step moved q_net differently from the same step with a fresh optimizer: gradients of "
        "the first call were still there (clear them before backward)",
    )


@public_check("q6_train_dqn")
def solves_a_small_maze(ns):
    """trains on a random 4x4 maze until the greedy rat wins from every cell, with the card's steps"""
    from labkit.maze import TrainingWatch, random_maze

    maze = random_maze(4, seed=1)
    cfg = ns["DQNConfig"](max_updates=3000)
    with TrainingWatch(ns) as watch:
        q_net, history = ns["train_dqn"](maze, cfg, seed=0)
    f = watch.f
    expect(
        f["eps_calls"] > 0 and f["epsilons"] == [cfg.epsilon],
        f"the rats should act with epsilon_greedy(..., cfg.epsilon, ...) at every step (it was called "
        f"{f['eps_calls']} times, with ε in {sorted(f['epsilons'])})",
    )
    changes = f["syncs"] if not f["same_object"] else list(range(f["updates"]))  # q_net itself changes every step
    gaps = {b - a for a, b in zip(changes, changes[1:])}
    expect(
        f["updates"] <= cfg.sync_every or (changes and gaps <= {cfg.sync_every}),
        f"the target network should be a copy of q_net refreshed every cfg.sync_every = {cfg.sync_every} "
        f"gradient steps; in {f['updates']} steps it changed {len(changes)} times"
        + (f", {sorted(gaps)} steps apart" if gaps else ""),
    )
    expect(
        f["wins_stored"] > 0 and f["wins_final"] == f["wins_stored"],
        f"of {f['wins_stored']} winning transitions remembered, {f['wins_final']} show the rat on the cheese in s': "
        "for a rat whose game just ended, remember info['final_obs'], not the start of its next game",
    )
    expect(
        isinstance(history, dict) and {"rows", "solved", "updates", "seconds"} <= set(history),
        "return (q_net, history) with history keys rows, solved, updates, seconds",
    )
    expect(history["solved"], "a 4x4 maze is solved in a few hundred steps: check the loop (sync, check, remember)")
    expect(ns["greedy_wins"](q_net, maze).all(), "history says solved, but greedy_wins disagrees")
    row = history["rows"][-1]
    expect(
        {"update", "loss", "games", "wins", "win_rate", "greedy", "seconds"} <= set(row),
        "each row has update, loss, games, wins, win_rate, greedy, seconds",
    )


@public_check("q7_atari_qnet")
def atari_network_shapes(ns):
    """128 -> 1024 -> 1024 -> n_actions with two BatchNorm layers"""
    import torch

    net = ns["AtariRamQNet"](4)
    shapes = [tuple(p.shape) for p in net.parameters()]
    expect(
        sorted(shapes)
        == sorted([(1024, 128), (1024,), (1024,), (1024,), (1024, 1024), (1024,), (1024,), (1024,), (4, 1024), (4,)]),
        "parameters: Linear(128, 1024), BatchNorm1d(1024), Linear(1024, 1024), BatchNorm1d(1024), Linear(1024, 4)",
    )
    expect(sum(isinstance(m, torch.nn.BatchNorm1d) for m in net.modules()) == 2, "two BatchNorm1d layers")
    net.eval()
    out = net(torch.randint(0, 256, (5, 128), dtype=torch.uint8))
    expect(tuple(out.shape) == (5, 4), "uint8 RAM of shape (5, 128) gives Q-values of shape (5, 4)")


@public_check("q7_atari_qnet")
def atari_network_outputs(ns):
    """eval-mode Q-values follow the card: RAM / 255, then Linear, ReLU, BatchNorm twice, then Linear"""
    import torch
    import torch.nn.functional as F

    torch.manual_seed(0)
    net = ns["AtariRamQNet"](3)
    linears = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
    norms = [m for m in net.modules() if isinstance(m, torch.nn.BatchNorm1d)]
    expect(len(linears) == 3 and len(norms) == 2, "three Linear layers and two BatchNorm1d layers")
    with torch.no_grad():
        for bn in norms:  # running statistics far from (0, 1), so where the BatchNorm sits matters
            bn.running_mean.uniform_(-0.5, 0.5)
            bn.running_var.uniform_(0.2, 2.0)
        net.eval()
        ram = torch.randint(0, 256, (4, 128), dtype=torch.uint8)
        x = ram.float() / 255.0
        for lin, bn in zip(linears[:2], norms):
            x = F.batch_norm(F.relu(lin(x)), bn.running_mean, bn.running_var, bn.weight, bn.bias, False, 0.0, bn.eps)
        expected = linears[2](x)
        got = net(ram)
    expect(
        tuple(got.shape) == (4, 3) and torch.allclose(got, expected, atol=1e-4),
        "in eval mode the Q-values differ from the card's network: divide the bytes by 255, and keep the "
        "order Linear → ReLU → BatchNorm1d (twice), then the last Linear",
    )


@public_check("q8_atari_update")
def atari_update_modes(ns):
    """the step trains q_net's batch statistics, not the target's, and leaves both in eval mode"""
    import torch

    torch.manual_seed(0)

    def make():
        return torch.nn.Sequential(
            torch.nn.Linear(128, 8), torch.nn.ReLU(), torch.nn.BatchNorm1d(8), torch.nn.Linear(8, 3)
        )

    q_net, target = make(), make()
    target.load_state_dict(q_net.state_dict())
    target.train()
    batch = (
        torch.rand(16, 128) * 255,
        torch.randint(0, 3, (16,)),
        torch.randn(16),
        torch.rand(16, 128) * 255,
        torch.zeros(16),
    )
    loss = ns["atari_update"](q_net, target, torch.optim.SGD(q_net.parameters(), lr=0.01), batch, 0.99)
    expect(isinstance(loss, float), "return the loss as a float")
    expect(not q_net.training, "leave q_net in eval mode after the step (ready to act)")
    expect(
        float(q_net[2].running_mean.abs().sum()) > 0,
        "q_net must be in train mode during the step (its BatchNorm running averages should move)",
    )
    expect(
        float(target[2].running_mean.abs().sum()) == 0 and not target.training,
        "the target network must be in eval mode: its running averages stay as they are",
    )


@public_check("q1_replay_memory")
def sample_default_size(ns):
    """sample() without an argument draws min(50, len(memory)) transitions"""
    memory = ns["ReplayMemory"](80, 3)
    memory.remember(*_transitions(0, 70))
    n = len(memory.sample()[2])
    expect(n == 50, f"sample() returned {n} transitions from a memory of 70: the default batch_size is 50")


@public_check("q3_epsilon_greedy")
def greedy_ties_take_the_first(ns):
    """ε = 0 on tied Q-values takes the first maximum (np.argmax)"""
    import numpy as np

    q = np.array([[0.5, 2.0, 2.0, 0.1], [3.0, 0.0, 3.0, 3.0]])
    got = np.asarray(ns["epsilon_greedy"](q, 0.0, np.ones((2, 4), dtype=np.int64), np.random.default_rng(0)))
    expect(
        got.tolist() == [1, 0],
        f"rows with tied maxima [0.5, 2, 2, 0.1] and [3, 0, 3, 3]: your actions {got.tolist()}, expected the first "
        "maximum of each row (what np.argmax returns)",
    )


@public_check("q6_train_dqn")
def ablations_and_checks(ns):
    """a few updates with every ablation switched on: the switches, the check schedule and the first rows"""
    import math

    from labkit.maze import random_maze

    seen = {"capacity": [], "target_is_q": []}
    memory_cls, update = ns["ReplayMemory"], ns["dqn_update"]

    class Memory(memory_cls):
        def __init__(self, capacity, obs_size):
            seen["capacity"].append(capacity)
            super().__init__(capacity, obs_size)

    def spied_update(q_net, target_net, optimizer, batch, gamma):
        seen["target_is_q"].append(target_net is q_net)
        return update(q_net, target_net, optimizer, batch, gamma)

    cfg = ns["DQNConfig"](
        n_rats=4,
        hidden=8,
        batch_size=8,
        updates_per_step=3,
        check_every=2,
        max_updates=6,
        use_target=False,
        use_replay=False,
        raw_input=True,
    )
    ns["ReplayMemory"], ns["dqn_update"] = Memory, spied_update
    try:
        q_net, history = ns["train_dqn"](random_maze(6, seed=2), cfg, seed=0)
    finally:
        ns["ReplayMemory"], ns["dqn_update"] = memory_cls, update
    expect(
        seen["capacity"] == [4],
        f"use_replay = False with 4 rats: the memory holds 4 transitions, yours {seen['capacity']}",
    )
    expect(
        seen["target_is_q"] and all(seen["target_is_q"]),
        "use_target = False: dqn_update gets q_net itself as its target",
    )
    expect(
        getattr(q_net, "raw_input", None) is True,
        "raw_input = True: build QNetwork(n_cells, cfg.hidden, cfg.raw_input)",
    )
    updates = [row["update"] for row in history["rows"]]
    expect(
        updates == [2, 4, 6],
        f"3 updates per env step, a check every 2 gradient steps, 6 steps: checks after steps {updates}, expected "
        "[2, 4, 6] (count the gradient steps one by one, also inside an env step)",
    )
    rates = [row["win_rate"] for row in history["rows"]]
    expect(
        all(isinstance(r, float) and not math.isnan(r) for r in rates),
        f"win_rate of the rows: {rates}; while no game has finished it is 0.0, never NaN",
    )
