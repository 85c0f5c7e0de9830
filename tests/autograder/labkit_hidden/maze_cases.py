"""The cases lesson 03's grader draws (from the generator a probe is given, so its judge redraws the same ones).

Plain domain code shared by the kernel (the probes) and the grader (the judges): random networks, batches, mazes and
training settings, and the replay-memory stream q1 is fed. Nothing here implements an exercise: a student learns
from it only what the cards say is tested. Imports nothing from the grader.
"""

from __future__ import annotations

import numpy as np

from labkit.maze.env import as_maze
from labkit.maze.policies import shortest_path_table, table_net, tensor_input_net

TRANSITION = ("obs", "actions", "rewards", "next_obs", "dones")
LAYERS = ["first layer's weight", "first layer's bias", "second layer's weight", "second layer's bias"]  # q5's net
BN_LAYERS = [  # q8's net
    "first Linear's weight",
    "first Linear's bias",
    "BatchNorm's weight",
    "BatchNorm's bias",
    "BatchNorm's running mean",
    "BatchNorm's running variance",
    "last Linear's weight",
    "last Linear's bias",
]
TRAINING = {
    "n_rats": 32,
    "hidden": 128,
    "lr": 5e-3,
    "gamma": 0.95,
    "epsilon": 0.1,
    "memory_factor": 32,
    "batch_size": 256,
    "updates_per_step": 2,
    "sync_every": 10,
    "check_every": 20,
    "max_updates": 8000,
}


def td_cases(rng) -> list[dict]:
    """q2's three (network parameters, batch, γ) cases, as NumPy; each batch has a done = 1 and a done = 0."""
    cases = []
    for _ in range(3):
        b = int(rng.integers(5, 40))
        n_obs = int(rng.integers(3, 12))
        n_actions = int(rng.integers(2, 6))
        cases.append(
            {
                "params": [rng.normal(0, 0.7, size=s) for s in [(16, n_obs), (16,), (n_actions, 16), (n_actions,)]],
                "rewards": rng.normal(size=b),
                "next_obs": rng.normal(size=(b, n_obs)),
                "dones": np.concatenate([[1.0, 0.0], (rng.random(b - 2) < 0.3).astype(float)]),
                "gamma": float(rng.uniform(0.5, 0.99)),
            }
        )
        cases[-1]["dones"][:2] = (1.0, 0.0)  # every batch holds an end of game and a step that goes on
    return cases


def eps_inputs(rng):
    """q3's 4000 rows of Q-values and masks (at least one valid move per row; in the first 400 two actions tie for
    the maximum: np.argmax takes the first), and two generator seeds."""
    q = rng.normal(size=(4000, 4))
    mask = (rng.random((4000, 4)) < 0.6).astype(np.int64)
    tie = rng.integers(0, 4, 400)
    other = (tie + rng.integers(1, 4, 400)) % 4
    q[np.arange(400), tie] = 10.0
    q[np.arange(400), other] = 10.0
    mask[np.arange(4000), rng.integers(0, 4, 4000)] = 1
    return q, mask, int(rng.integers(2**31)), int(rng.integers(2**31))


def training_runs(rng) -> list:
    """q6's (maze, training seed, DQNConfig fields): a random maze with 3 updates per env step (20 is no multiple of
    3: the checks and copies fall inside an env step), then the report's 7x7 with 2 (every field passed, so an edited
    default cannot change what is judged)."""
    return [
        (maze, int(rng.integers(1000)), dict(TRAINING, updates_per_step=u))
        for maze, u in zip(sample_mazes(rng, 1, 5, 8)[::-1], (3, 2))
    ]


def ablation_config(cfg: dict) -> dict:
    """q6's third run: 4 rats, 2 updates, a check after them, all three ablations on and 16 hidden units."""
    return dict(
        cfg, n_rats=4, check_every=2, max_updates=2, use_target=False, use_replay=False, raw_input=True, hidden=16
    )


def far_start(rng, maze, n_rats: int) -> int:
    """The first of 100 drawn reset seeds whose ``n_rats`` rats all start two or more moves from the cheese (so no
    game can finish in one env step)."""
    from labkit.maze.env import MazeVectorEnv

    for seed in rng.integers(1000, size=100):
        rats = MazeVectorEnv(n_rats, maze)
        rats.reset(seed=int(seed))
        if (np.abs(rats.agent - (np.array(rats.grid.shape) - 1)).sum(axis=1) >= 2).all():
            return int(seed)
    raise ValueError("no drawn seed starts every rat away from the cheese")


def random_batch(rng, b: int, n_actions: int, draw_obs):
    """(obs, actions, rewards, next_obs, dones) of b random transitions as tensors; ``draw_obs()`` draws
    observations."""
    import torch

    def f32(a):
        return torch.tensor(a, dtype=torch.float32)

    return (
        f32(draw_obs()),
        torch.tensor(rng.integers(0, n_actions, b), dtype=torch.int64),
        f32(rng.normal(size=b)),
        f32(draw_obs()),
        f32(rng.random(b) < 0.3),
    )


def memory_stream(ReplayMemory, rng) -> dict:
    """q1's evidence of a ``ReplayMemory`` class: transitions (reward = index) in chunks, every other one as tensors,
    of capacity - 2, 5 (it runs past the end: the wrap-around with a partial chunk) and 3, then random chunks; every
    stored transition after the wrap and at the end, 300 small samples, the default one, two under one torch seed,
    and a memory that is not full yet."""
    import torch

    torch.manual_seed(int(rng.integers(2**31)))
    capacity = int(rng.integers(6, 40))
    obs_size = int(rng.integers(2, 9))
    memory = ReplayMemory(capacity, obs_size)
    lengths = []  # len(memory) after each chunk
    first = 0  # the reward (index) of the next transition
    out = {}
    sizes = [capacity - 2, 5, 3]  # the first chunks' sizes

    def stored(tag):  # sample(capacity + 7): every stored transition, as the five fields
        for name, t in zip(TRANSITION, memory.sample(capacity + 7)):
            out[f"{tag}_{name}"] = torch.as_tensor(t).double()
            out[f"dtype_{name}"] = str(torch.as_tensor(t).dtype)

    while first < 2.5 * capacity:
        k = sizes.pop(0) if sizes else int(rng.integers(1, capacity + 1))
        obs, nxt = (rng.normal(size=(k, obs_size)).astype(np.float32) for _ in range(2))
        chunk = [
            obs,
            rng.integers(0, 4, size=k),
            np.arange(first, first + k).astype(np.float32),
            nxt,
            rng.random(k) < 0.3,
        ]
        if len(lengths) % 2:  # every other chunk as tensors (dones as float), the others as NumPy (dones bool)
            chunk = [torch.tensor(c, dtype=torch.float32 if c.dtype == bool else None) for c in chunk]
        memory.remember(*chunk)
        lengths.append(len(memory))
        first += k
        if first == capacity + 6:
            stored("wrap")
    stored("full")
    big = ReplayMemory(64, obs_size)  # more than 50 stored: sample() draws 50
    zeros = np.zeros((55, obs_size), np.float32)
    big.remember(zeros, np.zeros(55, np.int64), np.arange(55.0), zeros.copy(), np.zeros(55))
    out.update(lengths=lengths, n=first, capacity=capacity, default_len=[len(memory.sample()[2]), len(big.sample()[2])])
    out["part"] = torch.stack([torch.as_tensor(memory.sample(max(2, capacity // 3))[2]).double() for _ in range(300)])
    seed = int(rng.integers(2**31))
    same = []
    for _ in range(2):
        torch.manual_seed(seed)
        same.append(torch.as_tensor(memory.sample(max(2, capacity // 3))[2]).double())
    young = ReplayMemory(capacity, obs_size)  # not full: a sample holds only what was stored
    k = int(rng.integers(2, capacity - 2))
    young.remember(
        rng.normal(size=(k, obs_size)).astype(np.float32),
        rng.integers(0, 4, size=k),
        (100.0 + np.arange(k)).astype(np.float32),
        rng.normal(size=(k, obs_size)).astype(np.float32),
        np.zeros(k),
    )
    return {**out, "same_seed": same, "young_k": k, "young": torch.as_tensor(young.sample(capacity)[2]).double()}


# --- mazes and known policies the checks run on (q4, q6) ------------------------------------------------------
def perturbed_table(table, maze, rng, max_cells: int = 4) -> np.ndarray:
    """A copy of a (n_rows, n_cols, 4) Q-table of ``maze`` in which 1 … ``max_cells`` random free cells get
    random Q-values from the numpy Generator ``rng``: a nearly right policy whose greedy walk may now loop or
    bump into a wall there."""
    t = np.array(table, dtype=float)
    free = np.argwhere(as_maze(maze) == 1)
    for r, c in free[rng.choice(len(free), size=int(rng.integers(1, max_cells + 1)), replace=False)]:
        t[r, c] = rng.normal(size=4)
    return t


def known_policies(maze, rng, n_perturbed: int = 3) -> dict:
    """Q-networks of known behaviour on ``maze``, drawn from the numpy Generator ``rng``: ``"shortest"`` (wins
    from every cell), ``"perturbed0"`` … (:func:`perturbed_table` copies: loops, wall bumps) and ``"network"``
    (a small random MLP, torch seeded from ``rng``) — inputs to test a ``greedy_wins`` against."""
    import torch

    table = shortest_path_table(maze)
    nets = {
        "shortest": table_net(table.copy()),
        **{f"perturbed{j}": table_net(perturbed_table(table, maze, rng)) for j in range(n_perturbed)},
    }
    torch.manual_seed(int(rng.integers(2**31)))
    grid = as_maze(maze)
    nets["network"] = tensor_input_net(torch.nn.Linear(grid.size, 8), torch.nn.Tanh(), torch.nn.Linear(8, 4))
    return nets


def sample_mazes(rng, n: int, low: int, high: int) -> list:
    """The report's 7x7 maze, then ``n`` random mazes of ``low`` … ``high - 1`` rows and columns drawn from the numpy
    Generator ``rng`` (rows, columns, seed per maze): the mazes a set of checks runs on."""
    from labkit.maze.env import MAZE_7X7, random_maze

    return [MAZE_7X7] + [
        random_maze(int(rng.integers(low, high)), int(rng.integers(low, high)), seed=int(rng.integers(10**6)))
        for _ in range(n)
    ]


def maze_label(maze, i: int) -> str:
    """A maze in words for a message: "the report's 7x7 maze", else "maze 3 (a random 5x6 maze)" (``i`` from 0)."""
    from labkit.maze.env import MAZE_7X7

    maze = np.asarray(maze)
    same = maze.shape == MAZE_7X7.shape and np.array_equal(maze, MAZE_7X7)
    return "the report's 7x7 maze" if same else f"maze {i + 1} (a random {maze.shape[0]}x{maze.shape[1]} maze)"
