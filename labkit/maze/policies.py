"""Policies for a maze, as Q-networks (lesson 03: the public checks of ``greedy_wins``, the grader's known policies).

``shortest_path_table`` is a Q-table whose greedy move follows a shortest path to the cheese;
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
                table[r, c, a] = -dist[rr, cc] if inside else -(10**7)
    return table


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


def tensor_input_net(*layers):
    """``nn.Sequential(*layers)`` that also accepts NumPy observations (like the lesson's QNetwork)."""
    import torch

    class ToTensor(torch.nn.Module):
        def forward(self, obs):
            return torch.as_tensor(obs, dtype=torch.float32)

    return torch.nn.Sequential(ToTensor(), *layers)
