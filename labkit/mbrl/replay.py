"""Trusted re-runs of planner evidence on the pendulum: a closed-loop MPC run under the true dynamics, replaying
executed actions from their starts, and recovering the first action's sampling distribution of a sampling
planner (CEM) from the candidates it tried. Plain domain code: nothing here plans or fits a model."""
from __future__ import annotations

import numpy as np
import torch

from labkit.mbrl.core import action_bounds, pendulum_dynamics, pendulum_reward


def mpc_rollout(plan, starts, n_steps: int):
    """Closed-loop MPC from the pendulum states ``starts`` (B, 3) under the true dynamics: at step t the action is
    ``plan(states, t)`` (B, 1) clipped to the action bounds. Returns (visited states (B, T, 3), actions (B, T, 1))."""
    low, high = action_bounds()
    s, visited, executed = torch.as_tensor(starts), [], []
    for t in range(n_steps):
        a = plan(s, t).clamp(low, high)
        visited.append(s), executed.append(a)
        s = pendulum_dynamics(s, a)
    return torch.stack(visited, 1), torch.stack(executed, 1)


def replay(starts, actions, visited=None, atol: float = 1e-3):
    """Replay action sequences ``actions`` (B, T, 1), clipped to [-2, 2], from ``starts`` (B, 3) under the true
    dynamics in float32. Returns (the first step t at which ``visited[:, t]`` is not the replayed state — None if
    every step matches or ``visited`` is None —, the return of each sequence up to there)."""
    s, total = torch.as_tensor(starts, dtype=torch.float32), 0.0
    for t in range(actions.shape[1]):
        a = torch.as_tensor(actions[:, t], dtype=torch.float32).clamp(-2, 2)
        if visited is not None and not np.allclose(s.numpy(), visited[:, t], atol=atol):
            return t, np.asarray(total)
        total, s = total + pendulum_reward(s, a).numpy(), pendulum_dynamics(s, a)
    return None, np.asarray(total)


def first_action_fit(rows, actions, eps, n_candidates: int, n_iters: int, n_starts: int, low=-2.0, high=2.0):
    """The (mean, std) a sampling planner drew each start's first action from, per iteration: (n_iters, n_starts, 2).

    ``rows`` (which start each candidate row belongs to) and ``actions`` (N, 1) are the candidates' first actions,
    iteration after iteration (``FirstStepSpy``); ``eps()`` the standard-normal draws of each iteration's first
    action (a list of (n_candidates,) arrays, called once the counts match). Unclipped candidates must be exactly
    mean + std · eps. Returns (fit, "") or (None, why not)."""
    rows = np.asarray(rows, dtype=int)
    if len(rows) != n_iters * n_starts * n_candidates or actions.shape != (len(rows), 1):
        return None, (f"{len(rows)} candidate rows from the {n_starts} starts in all; expected {n_iters} iterations × "
                      f"{n_starts} starts × {n_candidates}")
    draws, out = eps(), np.zeros((n_iters, n_starts, 2))
    for i, b in np.ndindex(n_iters, n_starts):
        block = slice(i * n_starts * n_candidates, (i + 1) * n_starts * n_candidates)
        a = actions[block, 0][rows[block] == b]
        inside = (a > low + 1e-5) & (a < high - 1e-5)
        if len(a) != n_candidates or inside.sum() < 3:
            return None, f"iteration {i + 1}: start {b} got {len(a)} candidates, expected {n_candidates}"
        X = np.stack([np.ones(inside.sum()), draws[i][inside]], 1)
        out[i, b], *_ = np.linalg.lstsq(X, a[inside], rcond=None)
        if np.abs(X @ out[i, b] - a[inside]).max() > 1e-4:
            return None, (f"iteration {i + 1}, start {b}: your candidates are not mean + std · eps with eps = torch.randn("
                          "n_candidates, horizon, act_dim, generator=generator), one draw per iteration")
    return out, ""
