"""Lesson 04's Dyna part (Alg. 6): Sutton & Barto's "Dyna Maze" (Example 8.1) as a Gymnasium env.

A 6×9 grid with a few walls; the agent starts at S = (2, 0) and must reach G = (0, 8). Actions
0..3 = up, down, right, left; a move into a wall or off the grid leaves the agent in place. Reward
1 on reaching G (the episode terminates), 0 otherwise; with γ < 1 the shortest path is optimal.
Observations are the cell index ``row * width + col`` (``Discrete(54)``), so a tabular Q and a
tabular model fit. The Dyna-Q learner is the student's exercise; this module only provides the
maze, its shortest path (BFS), a greedy-policy evaluation, and a priced maze (every (s, a) pays its own reward) in
which how often a learner updated and replayed each pair can be read off its Q.
"""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np
from gymnasium import spaces

DYNA_MAZE = np.array(
    [  # 1 = free, 0 = wall (Sutton & Barto, Figure 8.2)
        [1, 1, 1, 1, 1, 1, 1, 0, 1],
        [1, 1, 0, 1, 1, 1, 1, 0, 1],
        [1, 1, 0, 1, 1, 1, 1, 0, 1],
        [1, 1, 0, 1, 1, 1, 1, 1, 1],
        [1, 1, 1, 1, 1, 0, 1, 1, 1],
        [1, 1, 1, 1, 1, 1, 1, 1, 1],
    ],
    dtype=np.int8,
)
START, GOAL = (2, 0), (0, 8)
MOVES = ((-1, 0), (1, 0), (0, 1), (0, -1))  # up, down, right, left


class DynaMazeEnv(gym.Env):
    """The Dyna Maze; ``max_episode_steps`` truncates an episode (S&B have none; a cap keeps loops finite)."""

    metadata = {"render_modes": []}

    def __init__(self, grid: np.ndarray = DYNA_MAZE, start=START, goal=GOAL, max_episode_steps: int = 5000):
        self.grid = np.asarray(grid, dtype=np.int8)
        self.height, self.width = self.grid.shape
        self.start, self.goal = tuple(start), tuple(goal)
        self.max_episode_steps = max_episode_steps
        self.observation_space = spaces.Discrete(self.grid.size)
        self.action_space = spaces.Discrete(len(MOVES))
        self.cell, self.steps = self.start, 0

    def index(self, cell) -> int:
        """Observation (cell index) of a (row, col) cell."""
        return int(cell[0] * self.width + cell[1])

    def move(self, cell, action: int) -> tuple[int, int]:
        """The deterministic transition: the next cell from ``cell`` under ``action``."""
        r, c = cell[0] + MOVES[action][0], cell[1] + MOVES[action][1]
        if 0 <= r < self.height and 0 <= c < self.width and self.grid[r, c]:
            return (r, c)
        return tuple(cell)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.cell, self.steps = self.start, 0
        return self.index(self.cell), {}

    def step(self, action):
        self.cell = self.move(self.cell, int(action))
        self.steps += 1
        terminated = self.cell == self.goal
        truncated = not terminated and self.steps >= self.max_episode_steps
        return self.index(self.cell), float(terminated), terminated, truncated, {}


def shortest_path_length(env: DynaMazeEnv) -> int:
    """Fewest steps from start to goal (breadth-first search on the grid)."""
    dist, queue = {env.start: 0}, deque([env.start])
    while queue:
        cell = queue.popleft()
        if cell == env.goal:
            return dist[cell]
        for a in range(len(MOVES)):
            nxt = env.move(cell, a)
            if nxt not in dist:
                dist[nxt] = dist[cell] + 1
                queue.append(nxt)
    raise ValueError("the goal is unreachable")


def greedy_path_length(Q: np.ndarray, env: DynaMazeEnv, limit: int = 200) -> int | None:
    """Steps the greedy policy argmax_a Q[s, a] takes from start to goal, or None if it never arrives.

    Ties go to the lowest action index (``np.argmax``), so an all-zero Q does not reach the goal.
    """
    cell = env.start
    for step in range(1, limit + 1):
        cell = env.move(cell, int(np.argmax(Q[env.index(cell)])))
        if cell == env.goal:
            return step
    return None


class PricedMazeEnv(DynaMazeEnv):
    """The Dyna Maze where each (s, a) pays its own reward ``prices[s, a]`` (every step, the goal still ends the
    episode) and the real steps are recorded in ``visits`` as (s, a). With γ = 0 each tabular update of a pair moves
    its Q a fraction α towards its price, so how often every pair was updated can be read off Q (``update_counts``)."""

    def __init__(self, prices, start=START, max_episode_steps: int = 5000):
        super().__init__(start=start, max_episode_steps=max_episode_steps)
        self.prices, self.visits = np.asarray(prices, dtype=np.float64), []

    def step(self, action):
        s = self.index(self.cell)
        s2, _, terminated, truncated, info = super().step(action)
        self.visits.append((s, int(action)))
        return s2, float(self.prices[s, int(action)]), terminated, truncated, info


def update_counts(Q, prices, alpha: float) -> np.ndarray:
    """How many updates ``Q[s, a] += α (prices[s, a] − Q[s, a])`` from 0 leave ``Q`` (γ = 0), rounded: (n_states,
    n_actions). A value that no number of such updates gives (above the price, negative) reads as -1."""
    frac = np.asarray(Q, dtype=np.float64) / prices
    ok = (frac >= 0) & (frac < 1)
    return np.where(ok, np.rint(np.log1p(-np.clip(frac, 0, 1 - 1e-15)) / np.log1p(-alpha)), -1)


def uniform_replays(visits, n_planning: int, shape) -> tuple[np.ndarray, np.ndarray]:
    """Mean and variance of how often each (s, a) is replayed when every real step (``visits``, in order) is followed
    by ``n_planning`` draws uniform over the DISTINCT pairs seen so far (the current one included): (shape, shape)."""
    seen, mean, var = [], np.zeros(shape), np.zeros(shape)
    for s, a in visits:
        if (s, a) not in seen:
            seen.append((s, a))
        q, rows, cols = 1.0 / len(seen), *zip(*seen)
        mean[rows, cols] += n_planning * q
        var[rows, cols] += n_planning * q * (1 - q)
    return mean, var


def planning_replays(Q, visits, prices, alpha: float) -> np.ndarray:
    """How often planning replayed each (s, a) in a ``PricedMazeEnv`` run with γ = 0: the updates read off ``Q``
    (``update_counts``) minus the real steps ``visits``."""
    real = np.zeros(np.shape(prices))
    for s, a in visits:
        real[s, a] += 1
    return update_counts(Q, prices, alpha) - real
