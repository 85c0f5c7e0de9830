"""Drawing the maze of lesson 03 with matplotlib: the env's ``render()``, Q-value bar charts next
to the maze (the seed report's §8.2), greedy paths, and the training / ablation curves.

Every function takes plain arrays (the maze grid, cells as ``(row, col)``, Q-values as an
``(n, 4)`` array in the action order LEFT, UP, RIGHT, DOWN), so it works with any agent.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from labkit.maze import ACTION_NAMES, as_maze

# cell colours: wall, free, visited (the original painted visited cells gray 0.8)
_CELL_COLOURS = ListedColormap(["#3a3a3a", "#ffffff", "#c8c8c8"])
_PATH_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:red")


def draw_maze(ax, maze, agent=None, visited=None, path=None, title: str | None = None, label_cells: dict | None = None):
    """Draw ``maze`` on the axes ``ax``: walls dark, visited cells gray, the cheese as a gold
    square, the rat as a red dot, an optional ``path`` (list of cells) as a line and
    ``label_cells`` ({cell: text}) written on cells."""
    grid = as_maze(maze)
    n_rows, n_cols = grid.shape
    shade = grid.astype(int)
    if visited is not None:
        shade = np.where(np.asarray(visited, dtype=bool) & (grid == 1), 2, shade)
    ax.imshow(shade, cmap=_CELL_COLOURS, vmin=0, vmax=2, interpolation="nearest")
    ax.set_xticks(np.arange(-0.5, n_cols, 1), minor=True)
    ax.set_yticks(np.arange(-0.5, n_rows, 1), minor=True)
    ax.grid(which="minor", color="#9a9a9a", linewidth=0.6)
    ax.tick_params(which="both", length=0, labelbottom=False, labelleft=False)
    ax.add_patch(_square(n_rows - 1, n_cols - 1, "gold"))
    if path is not None and len(path) > 0:
        rows, cols = np.asarray(path).T
        ax.plot(cols, rows, "-", color="tab:blue", linewidth=2.5, alpha=0.8)
        ax.plot(cols[0], rows[0], "s", color="tab:blue", markersize=8)
    if agent is not None:
        ax.plot(agent[1], agent[0], "o", color="tab:red", markersize=min(14, 90 / max(grid.shape)))
    for (row, col), text in (label_cells or {}).items():
        ax.text(col, row, str(text), ha="center", va="center", fontsize=10, weight="bold")
    if title:
        ax.set_title(title)
    return ax


def _square(row, col, colour):
    from matplotlib.patches import Rectangle

    return Rectangle((col - 0.4, row - 0.4), 0.8, 0.8, color=colour, zorder=2)


def maze_image(maze, agent=None, visited=None, size_px: int = 320) -> np.ndarray:
    """The maze drawn as an ``(H, W, 3)`` uint8 RGB array (what ``MazeEnv.render()`` returns)."""
    fig = Figure(figsize=(size_px / 80, size_px / 80), dpi=80)
    canvas = FigureCanvasAgg(fig)  # off-screen, whatever pyplot backend the notebook uses
    ax = fig.add_axes((0, 0, 1, 1))
    draw_maze(ax, maze, agent=agent, visited=visited)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def plot_q_values(maze, cells, q_values, titles=None) -> Figure:
    """The maze with ``cells`` numbered 1..n, and next to it one bar chart of the four Q-values
    per cell (the seed report's "Q-value for three different states"); the greedy action's bar
    is highlighted."""
    q_values = np.asarray(q_values, dtype=float).reshape(len(cells), 4)
    fig = Figure(figsize=(3.2 * (len(cells) + 1), 3.2), layout="constrained")
    axes = fig.subplots(1, len(cells) + 1)
    draw_maze(axes[0], maze, label_cells={tuple(c): i + 1 for i, c in enumerate(cells)}, title="states")
    for i, (ax, q) in enumerate(zip(axes[1:], q_values)):
        colours = ["tab:green" if a == int(np.argmax(q)) else "tab:gray" for a in range(4)]
        ax.bar(ACTION_NAMES, q, color=colours)
        ax.axhline(0.0, color="black", linewidth=0.6)
        for a, value in enumerate(q):
            ax.text(a, value, f"{value:.3f}", ha="center", va="bottom" if value >= 0 else "top", fontsize=8)
        ax.set_title(titles[i] if titles else f"state {i + 1} at {tuple(int(v) for v in cells[i])}")
        ax.set_ylabel("Q(s, a)")
    return fig


def plot_paths(maze, paths, titles=None) -> Figure:
    """One maze per path (a list of cells, e.g. a greedy rollout), the path drawn from its start."""
    fig = Figure(figsize=(3.4 * len(paths), 3.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(paths)))
    for i, (ax, path) in enumerate(zip(axes, paths)):
        title = titles[i] if titles else f"from {tuple(int(v) for v in path[0])}: {len(path) - 1} moves"
        draw_maze(ax, maze, path=path, title=title)
    return fig


def plot_curves(
    curves: dict, x_label: str = "environment steps", y_label: str = "greedy win rate", title: str | None = None
) -> Figure:
    """Line plot of named curves, ``{name: (xs, ys)}`` or ``{name: [(xs, ys), ...]}`` (several
    seeds: drawn thin, with their mean on a common grid drawn thick) — for the ablation."""
    fig = Figure(figsize=(8.4, 3.8), layout="constrained")
    ax = fig.subplots()
    for i, (name, runs) in enumerate(curves.items()):
        runs = [runs] if isinstance(runs, tuple) else list(runs)
        colour = _PATH_COLOURS[i % len(_PATH_COLOURS)]
        for xs, ys in runs:
            ax.plot(xs, ys, color=colour, alpha=0.25 if len(runs) > 1 else 1.0, linewidth=1)
        if len(runs) > 1:
            grid_x = np.linspace(0, max(float(np.max(xs)) for xs, _ in runs), 100)
            mean = np.mean([np.interp(grid_x, xs, ys) for xs, ys in runs], axis=0)
            ax.plot(grid_x, mean, color=colour, linewidth=2.5)
        ax.plot([], [], color=colour, linewidth=2.5, label=name)
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: the curves fill the axes
    if title:
        ax.set_title(title)
    return fig
