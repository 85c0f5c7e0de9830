"""The maze ("qmaze") of lesson 03, after Zafrany's deep-Q maze notebook used in the Unicamp EFC4 report.

A rat walks on a grid of free (1) and wall (0) cells and looks for the cheese in the bottom-right
cell. ``MazeEnv`` is the Gymnasium environment (``gymnasium.make("labkit/Maze-v0")`` once this
module is imported, or ``gymnasium.make("labkit.maze:labkit/Maze-v0")`` without importing it);
``MazeVectorEnv`` steps many rats at once in NumPy (``gymnasium.make_vec(..., num_envs=N,
vectorization_mode="vector_entry_point")``). ``MAZE_7X7`` and ``MAZE_10X10`` are the two mazes of
the seed report; ``random_maze`` draws seeded random mazes in which every free cell reaches the
cheese. Drawing lives in ``labkit.maze.plots``.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

LEFT, UP, RIGHT, DOWN = 0, 1, 2, 3
ACTION_NAMES = ("left", "up", "right", "down")
MOVES = np.array([(0, -1), (-1, 0), (0, 1), (1, 0)], dtype=np.int64)  # (drow, dcol) per action

REWARD_WIN = 1.0  # the move that reaches the cheese
REWARD_WALL = -0.75  # a move into a wall or off the grid (the rat stays)
REWARD_VISITED = -0.25  # a move into a cell already visited in this episode
REWARD_STEP = -0.04  # any other move
LOSS_PER_CELL = -0.5  # the episode is lost once the total reward < LOSS_PER_CELL * number of cells
AGENT_MARK = 0.5  # the value of the rat's cell in the observation (free cells are 1, walls 0)


def parse_maze(text: str) -> np.ndarray:
    """``"101 / 111 / 001"`` (rows separated by ``/`` or whitespace) -> an int8 array of 0/1."""
    rows = [row for row in text.replace("/", " ").split() if row]
    return np.array([[int(ch) for ch in row] for row in rows], dtype=np.int8)


MAZE_7X7 = parse_maze("1011111 / 1110010 / 0001110 / 1111001 / 1000111 / 1011111 / 1110111")
MAZE_10X10 = parse_maze(
    "1011111111 / 1111101111 / 1111101111 / 0010010111 / 1101010001 / "
    "1101011111 / 1111111111 / 1111110000 / 1000001111 / 1111111011"
)
MAZES = {"7x7": MAZE_7X7, "10x10": MAZE_10X10}


def as_maze(maze: np.ndarray | str | list) -> np.ndarray:
    """Validate a maze (an array, nested list, ``"7x7"``/``"10x10"``, or a ``parse_maze`` string)."""
    if isinstance(maze, str):
        maze = MAZES[maze] if maze in MAZES else parse_maze(maze)
    grid = np.array(maze, dtype=np.int8)
    if grid.ndim != 2 or grid.shape[0] < 2 or grid.shape[1] < 2:
        raise ValueError(f"a maze is a 2-D grid of at least 2x2 cells, got shape {grid.shape}")
    if not np.isin(grid, (0, 1)).all():
        raise ValueError("maze cells must be 0 (wall) or 1 (free)")
    if grid[-1, -1] != 1:
        raise ValueError("the target (bottom-right) cell must be free")
    if grid.sum() < 2:
        raise ValueError("a maze needs at least one free cell besides the target")
    return grid


def cells_reaching_target(grid: np.ndarray) -> set[tuple[int, int]]:
    """Free cells connected to the target through free cells (breadth-first search)."""
    n_rows, n_cols = grid.shape
    target = (n_rows - 1, n_cols - 1)
    seen, frontier = {target}, deque([target])
    while frontier:
        row, col = frontier.popleft()
        for d_row, d_col in MOVES:
            nxt = (row + int(d_row), col + int(d_col))
            if 0 <= nxt[0] < n_rows and 0 <= nxt[1] < n_cols and grid[nxt] and nxt not in seen:
                seen.add(nxt)
                frontier.append(nxt)
    return seen


def is_solvable(maze) -> bool:
    """True when every free cell of ``maze`` can reach the target."""
    grid = as_maze(maze)
    return len(cells_reaching_target(grid)) == int(grid.sum())


def random_maze(
    n_rows: int = 7, n_cols: int | None = None, wall_fraction: float = 0.25, seed: int | None = None
) -> np.ndarray:
    """A random maze in which every free cell reaches the target; the same seed gives the same maze.

    Cells are visited in a random order and turned into walls while the free cells stay connected,
    until ``wall_fraction`` of the grid is wall (the shipped mazes have ~25 %). The top-left and
    target cells stay free.
    """
    n_cols = n_rows if n_cols is None else n_cols
    rng = np.random.default_rng(seed)
    grid = np.ones((n_rows, n_cols), dtype=np.int8)
    n_walls_wanted = int(round(wall_fraction * grid.size))
    keep_free = {(0, 0), (n_rows - 1, n_cols - 1)}
    n_walls = 0
    for flat in rng.permutation(grid.size):
        if n_walls >= n_walls_wanted:
            break
        cell = divmod(int(flat), n_cols)
        if cell in keep_free:
            continue
        grid[cell] = 0
        if len(cells_reaching_target(grid)) == int(grid.sum()):
            n_walls += 1
        else:
            grid[cell] = 1  # this wall would cut some cells off the cheese
    return grid


class MazeEnv(gym.Env):
    """A rat looks for the cheese in a grid maze (Zafrany's "qmaze", lesson 03).

    ## Description
    The maze is a grid of free (1) and wall (0) cells. The rat starts on a free cell, drawn at
    random or given through ``reset(options={"start": (row, col)})``; the cheese (the target) is
    the bottom-right cell. Default maze: the seed's 7x7 (``MAZE_7X7``); pass ``maze=`` any grid,
    ``"10x10"``, or a ``random_maze(...)``.

    ## Actions
    ``Discrete(4)``: 0 LEFT, 1 UP, 2 RIGHT, 3 DOWN. A move into a wall or off the grid leaves
    the rat where it is. ``valid_actions()`` and ``info["action_mask"]`` list the moves that do
    not hit a wall (the seed's random exploration draws only among those).

    ## Observations
    ``Box(0, 1, (n_rows * n_cols,), float32)``: the flattened maze (1 free, 0 wall) with the rat's
    cell set to 0.5, as in the original. Visited cells are not part of the observation.

    ## Rewards
    +1.0 for the move that reaches the cheese; -0.75 for a move into a wall or off the grid;
    -0.25 for a move into a cell already visited in this episode (the start cell counts as
    visited); -0.04 for any other move. (The original notebook, through a bug, charged wall moves
    -0.25 because the rat's own cell was already marked visited; this is the documented rule.)

    ## Episode end
    ``terminated`` with ``info["status"] == "win"`` when the rat reaches the cheese, or with
    ``"lose"`` when the total reward falls below -0.5 x the number of cells. Never truncated.
    ``info`` also holds ``"agent"`` (row, col), ``"total_reward"`` and ``"action_mask"``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, maze: Any = None, render_mode: str | None = None):
        self.grid = as_maze(MAZE_7X7 if maze is None else maze)
        self.n_rows, self.n_cols = self.grid.shape
        self.target = (self.n_rows - 1, self.n_cols - 1)
        self.free_cells = [(r, c) for r, c in zip(*np.nonzero(self.grid)) if (r, c) != self.target]
        self.free_cells = [(int(r), int(c)) for r, c in self.free_cells]
        self.loss_threshold = LOSS_PER_CELL * self.grid.size
        self.observation_space = spaces.Box(0.0, 1.0, (self.grid.size,), dtype=np.float32)
        self.action_space = spaces.Discrete(4)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self._free_obs = self.grid.astype(np.float32).ravel()
        self.agent: tuple[int, int] | None = None
        self.visited = np.zeros(self.grid.shape, dtype=bool)

    def observation_of(self, cell: tuple[int, int]) -> np.ndarray:
        """The observation with the rat on ``cell`` (used to query a Q-network for any cell)."""
        obs = self._free_obs.copy()
        obs[cell[0] * self.n_cols + cell[1]] = AGENT_MARK
        return obs

    def valid_actions(self, cell: tuple[int, int] | None = None) -> list[int]:
        """Actions that do not run into a wall or off the grid from ``cell`` (default: the rat's)."""
        row, col = self.agent if cell is None else cell
        return [a for a, (dr, dc) in enumerate(MOVES) if self._is_free(row + dr, col + dc)]

    def _is_free(self, row, col) -> bool:
        return 0 <= row < self.n_rows and 0 <= col < self.n_cols and bool(self.grid[row, col])

    def _info(self) -> dict:
        mask = np.zeros(4, dtype=np.int8)
        mask[self.valid_actions()] = 1
        return {"status": self.status, "agent": self.agent, "total_reward": self.total_reward, "action_mask": mask}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        start = (options or {}).get("start")
        if start is None:
            start = self.free_cells[int(self.np_random.integers(len(self.free_cells)))]
        start = (int(start[0]), int(start[1]))
        if start not in self.free_cells:
            raise ValueError(f"start {start} must be a free cell other than the target {self.target}")
        self.agent = start
        self.visited = np.zeros(self.grid.shape, dtype=bool)
        self.visited[start] = True
        self.total_reward = 0.0
        self.status = "playing"
        return self.observation_of(self.agent), self._info()

    def step(self, action):
        if self.agent is None or self.status != "playing":
            raise RuntimeError("call reset() before step() (the episode is over or never started)")
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0 LEFT, 1 UP, 2 RIGHT or 3 DOWN, got {action!r}")
        d_row, d_col = MOVES[int(action)]
        row, col = self.agent[0] + int(d_row), self.agent[1] + int(d_col)
        if not self._is_free(row, col):
            reward = REWARD_WALL
        else:
            reward = (
                REWARD_WIN if (row, col) == self.target else REWARD_VISITED if self.visited[row, col] else REWARD_STEP
            )
            self.agent = (row, col)
            self.visited[row, col] = True
        self.total_reward += reward
        if self.agent == self.target:
            self.status = "win"
        elif self.total_reward < self.loss_threshold:
            self.status = "lose"
        terminated = self.status != "playing"
        return self.observation_of(self.agent), reward, terminated, False, self._info()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from labkit.maze.plots import maze_image  # matplotlib is only needed to draw

        return maze_image(self.grid, agent=self.agent, visited=self.visited)


class MazeVectorEnv(VectorEnv):
    """``num_envs`` rats in the same maze, stepped together in NumPy (same rules as ``MazeEnv``).

    Same-step autoreset: when a rat's episode ends, the returned observation is already the first
    one of its next episode (from a random free cell); the last observation of the finished episode
    is in ``info["final_obs"]`` and its status in ``info["status"]`` ("win"/"lose", else
    "playing"). ``reset(options={"starts": cells})`` puts the rats on given cells (one per env),
    e.g. every free cell at once for a batched greedy rollout. ``info["action_mask"]`` holds the
    moves that do not hit a wall from each rat's (new) cell; ``agent`` is the ``(num_envs, 2)`` array
    of the rats' current cells (row, col).
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 16, maze: Any = None, render_mode: str | None = None):
        self.single_env = MazeEnv(maze)
        self.grid = self.single_env.grid
        self.free_cells = self.single_env.free_cells
        self.num_envs, self.render_mode = int(num_envs), None
        self.single_observation_space = self.single_env.observation_space
        self.single_action_space = self.single_env.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n_rows, n_cols = self.grid.shape
        # padded grid: a ring of wall around the maze makes "off the grid" a wall lookup
        self._padded = np.zeros((n_rows + 2, n_cols + 2), dtype=bool)
        self._padded[1:-1, 1:-1] = self.grid.astype(bool)
        self._free = np.array(self.free_cells, dtype=np.int64)
        self._rows = np.arange(self.num_envs)
        self._mask_of_cell = np.zeros(self.grid.shape + (4,), dtype=np.int8)  # valid moves per cell
        for cell in self.free_cells:
            self._mask_of_cell[cell][self.single_env.valid_actions(cell)] = 1

    def action_mask(self) -> np.ndarray:
        """``(num_envs, 4)`` int8: 1 where the move does not hit a wall (also ``info["action_mask"]``)."""
        return self._mask_of_cell[self.agent[:, 0], self.agent[:, 1]]

    def _observe(self) -> np.ndarray:
        obs = np.empty((self.num_envs, self.grid.size), dtype=np.float32)
        obs[:] = self.single_env._free_obs
        obs[self._rows, self.agent[:, 0] * self.grid.shape[1] + self.agent[:, 1]] = AGENT_MARK
        return obs

    def _restart(self, which: np.ndarray, starts: np.ndarray | None = None):
        if starts is None:
            starts = self._free[self.np_random.integers(len(self._free), size=int(which.sum()))]
        self.agent[which] = starts
        self.visited[which] = False
        self.visited[np.nonzero(which)[0], starts[:, 0], starts[:, 1]] = True
        self.total_reward[which] = 0.0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.agent = np.zeros((self.num_envs, 2), dtype=np.int64)
        self.visited = np.zeros((self.num_envs,) + self.grid.shape, dtype=bool)
        self.total_reward = np.zeros(self.num_envs, dtype=np.float64)
        starts = (options or {}).get("starts")
        if starts is not None:
            starts = np.asarray(starts, dtype=np.int64).reshape(self.num_envs, 2)
            if not all(tuple(cell) in self.free_cells for cell in starts.tolist()):
                raise ValueError("every start must be a free cell other than the target")
        self._restart(np.ones(self.num_envs, dtype=bool), starts)
        return self._observe(), {"action_mask": self.action_mask()}

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)
        if ((actions < 0) | (actions > 3)).any():
            raise ValueError("actions must be 0 LEFT, 1 UP, 2 RIGHT or 3 DOWN")
        wanted = self.agent + MOVES[actions]
        free = self._padded[wanted[:, 0] + 1, wanted[:, 1] + 1]
        self.agent[free] = wanted[free]
        r, c = self.agent[:, 0], self.agent[:, 1]
        at_target = (r == self.grid.shape[0] - 1) & (c == self.grid.shape[1] - 1)
        rewards = np.where(self.visited[self._rows, r, c], REWARD_VISITED, REWARD_STEP)
        rewards[at_target] = REWARD_WIN
        rewards[~free] = REWARD_WALL
        self.visited[self._rows, r, c] = True
        self.total_reward += rewards
        lost = ~at_target & (self.total_reward < self.single_env.loss_threshold)
        terminated = at_target | lost
        status = np.full(self.num_envs, "playing", dtype="<U7")
        status[at_target], status[lost] = "win", "lose"
        final_obs = self._observe()
        obs = final_obs
        if terminated.any():  # same-step autoreset: those rats start their next game now
            self._restart(terminated)
            obs = self._observe()
        info = {"final_obs": final_obs, "_final_obs": terminated, "status": status, "action_mask": self.action_mask()}
        return obs, rewards.astype(np.float32), terminated, np.zeros(self.num_envs, dtype=bool), info


ENV_ID = "labkit/Maze-v0"
if ENV_ID not in gym.registry:  # re-importing (autoreload) must not warn about overriding
    gym.register(id=ENV_ID, entry_point="labkit.maze:MazeEnv", vector_entry_point="labkit.maze:MazeVectorEnv")
