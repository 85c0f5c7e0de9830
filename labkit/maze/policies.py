"""Known policies for a maze, as Q-networks: what checks of ``greedy_wins`` (lesson 03, q4) feed it.

``shortest_path_table`` is a Q-table whose greedy move follows a shortest path to the cheese (``perturbed_table``:
the same with a few random cells; ``known_policies``: a set of both and a random network);
``table_net`` wraps such a table as a torch Module; ``tensor_input_net`` is an ``nn.Sequential`` that
also takes NumPy observations. Torch is imported only when a network is built, so ``labkit.maze``
stays torch-free.
"""
from __future__ import annotations

import numpy as np

from labkit.maze.env import MOVES, as_maze


def shortest_path_table(maze) -> np.ndarray:
    """A (n_rows, n_cols, 4) Q-table: minus the distance to the cheese of the cell each move leads to
    (BFS from the target), -10⁷ for a move into a wall; its greedy move steps along a shortest path."""
    grid = as_maze(maze)
    n_rows, n_cols = grid.shape
    dist = np.full(grid.shape, 10**6)
    dist[-1, -1], frontier = 0, [(n_rows - 1, n_cols - 1)]
    while frontier:
        nxt = []
        for r, c in frontier:
            for dr, dc in MOVES:
                rr, cc = r + int(dr), c + int(dc)
                if 0 <= rr < n_rows and 0 <= cc < n_cols and grid[rr, cc] and dist[rr, cc] > dist[r, c] + 1:
                    dist[rr, cc] = dist[r, c] + 1
                    nxt.append((rr, cc))
        frontier = nxt
    table = np.zeros(grid.shape + (4,))
    for r in range(n_rows):
        for c in range(n_cols):
            for a, (dr, dc) in enumerate(MOVES):
                rr, cc = r + int(dr), c + int(dc)
                inside = 0 <= rr < n_rows and 0 <= cc < n_cols and grid[rr, cc]
                table[r, c, a] = -dist[rr, cc] if inside else -10**7
    return table


def perturbed_table(table, maze, rng, max_cells: int = 4) -> np.ndarray:
    """A copy of a (n_rows, n_cols, 4) Q-table of ``maze`` in which 1 … ``max_cells`` random free cells get
    random Q-values from the numpy Generator ``rng``: a nearly right policy whose greedy walk may now loop or
    bump into a wall there."""
    t, free = np.array(table, dtype=float), np.argwhere(as_maze(maze) == 1)
    for r, c in free[rng.choice(len(free), size=int(rng.integers(1, max_cells + 1)), replace=False)]:
        t[r, c] = rng.normal(size=4)
    return t


def table_net(table):
    """A stand-in Q-network (a torch Module): the Q-values of the rat's cell (the observation's 0.5),
    looked up in a (n_rows, n_cols, 4) table such as :func:`shortest_path_table`'s."""
    import torch

    class TableNet(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.register_buffer("table", torch.as_tensor(table, dtype=torch.float32).reshape(-1, 4))

        def forward(self, obs):
            obs = torch.as_tensor(obs, dtype=torch.float32)
            return self.table[(obs == 0.5).float().argmax(dim=-1)]

    return TableNet()


def known_policies(maze, rng, n_perturbed: int = 3) -> dict:
    """Q-networks of known behaviour on ``maze``, drawn from the numpy Generator ``rng``: ``"shortest"`` (wins
    from every cell), ``"perturbed0"`` … (:func:`perturbed_table` copies: loops, wall bumps) and ``"network"``
    (a small random MLP, torch seeded from ``rng``) — inputs to test a ``greedy_wins`` against."""
    import torch
    table = shortest_path_table(maze)
    nets = {"shortest": table_net(table.copy()),
            **{f"perturbed{j}": table_net(perturbed_table(table, maze, rng)) for j in range(n_perturbed)}}
    torch.manual_seed(int(rng.integers(2**31)))
    grid = as_maze(maze)
    nets["network"] = tensor_input_net(torch.nn.Linear(grid.size, 8), torch.nn.Tanh(), torch.nn.Linear(8, 4))
    return nets


def tensor_input_net(*layers):
    """``nn.Sequential(*layers)`` that also accepts NumPy observations (like the lesson's QNetwork)."""
    import torch

    class ToTensor(torch.nn.Module):
        def forward(self, obs):
            return torch.as_tensor(obs, dtype=torch.float32)

    return torch.nn.Sequential(ToTensor(), *layers)


def sample_mazes(rng, n: int, low: int, high: int) -> list:
    """The report's 7x7 maze, then ``n`` random mazes of ``low`` … ``high - 1`` rows and columns drawn from the numpy
    Generator ``rng`` (rows, columns, seed per maze): the mazes a set of checks runs on."""
    from labkit.maze.env import MAZE_7X7, random_maze
    return [MAZE_7X7] + [random_maze(int(rng.integers(low, high)), int(rng.integers(low, high)),
                                     seed=int(rng.integers(10**6))) for _ in range(n)]


def maze_label(maze, i: int) -> str:
    """A maze in words for a message: "the report's 7x7 maze", else "maze 3 (a random 5x6 maze)" (``i`` from 0)."""
    from labkit.maze.env import MAZE_7X7
    maze = np.asarray(maze)
    same = maze.shape == MAZE_7X7.shape and np.array_equal(maze, MAZE_7X7)
    return "the report's 7x7 maze" if same else f"maze {i + 1} (a random {maze.shape[0]}x{maze.shape[1]} maze)"
