"""A Pendulum-v1 policy as a table: its actions on a (θ, θ̇) grid of states, and a batched policy that
interpolates such a table — so a policy can be rolled out where only its table can travel (plain numbers
out of a sandboxed kernel, a results file), with no torch module or pickled code.
"""

from __future__ import annotations

import numpy as np

from labkit.mbrl.core import PENDULUM_MAX_SPEED, Policy, pendulum_obs

GRID = (61, 49)  # points in θ ∈ [-π, π] and in θ̇ ∈ [-8, 8]


def _axes(shape=GRID) -> tuple[np.ndarray, np.ndarray]:
    return np.linspace(-np.pi, np.pi, shape[0]), np.linspace(-PENDULUM_MAX_SPEED, PENDULUM_MAX_SPEED, shape[1])


def grid_obs(shape=GRID) -> np.ndarray:
    """The grid's observations ``[cos θ, sin θ, θ̇]``, float32 (shape[0]·shape[1], 3), θ-major: export a policy
    as ``policy(grid_obs())``."""
    thetas, dots = np.meshgrid(*_axes(shape), indexing="ij")
    return pendulum_obs(thetas.ravel(), dots.ravel())


def grid_policy(actions, shape=GRID) -> Policy:
    """A batched numpy policy (n, 3) → (n, 1) float32 that interpolates ``actions`` (one per row of
    ``grid_obs(shape)``) bilinearly in (θ, θ̇); θ comes from atan2 and θ̇ is clipped to the grid."""
    table = np.asarray(actions, dtype=np.float64).reshape(shape)
    thetas, dots = _axes(shape)

    def act(obs):  # Python-float bounds keep float32 observations float32 until the divisions
        th = np.arctan2(obs[:, 1], obs[:, 0])
        td = np.clip(obs[:, 2], -PENDULUM_MAX_SPEED, PENDULUM_MAX_SPEED)
        fi = (th + np.pi) / (thetas[1] - thetas[0])  # fractional grid indices
        fj = (td + PENDULUM_MAX_SPEED) / (dots[1] - dots[0])
        i = np.clip(np.floor(fi).astype(int), 0, shape[0] - 2)
        j = np.clip(np.floor(fj).astype(int), 0, shape[1] - 2)
        u, v = fi - i, fj - j
        val = (
            (1 - u) * (1 - v) * table[i, j]
            + u * (1 - v) * table[i + 1, j]
            + (1 - u) * v * table[i, j + 1]
            + u * v * table[i + 1, j + 1]
        )
        return val[:, None].astype(np.float32)

    return act
