"""Trusted re-runs of planner evidence on the pendulum: a closed-loop MPC run under the true dynamics, replaying
executed actions from their starts, and recovering the first action's sampling distribution of a sampling
planner (CEM) from the candidates it tried (``cem_first_actions``: with the card's draws). Plain domain code: nothing
here plans or fits a model."""

from __future__ import annotations

import numpy as np
import torch

from labkit.mbrl.core import action_bounds, pendulum_dynamics, pendulum_reward


def mpc_rollout(plan, starts, n_steps: int):
    """Closed-loop MPC from the pendulum states ``starts`` (B, 3) under the true dynamics: at step t the action is
    ``plan(states, t)`` (B, 1) clipped to the action bounds. Returns (visited states (B, T, 3), actions (B, T, 1))."""
    low, high = action_bounds()
    s = torch.as_tensor(starts)
    visited = []
    executed = []
    for t in range(n_steps):
        a = plan(s, t).clamp(low, high)
        visited.append(s)
        executed.append(a)
        s = pendulum_dynamics(s, a)
    return torch.stack(visited, 1), torch.stack(executed, 1)


def replay(starts, actions, visited=None, atol: float = 1e-3):
    """Replay action sequences ``actions`` (B, T, 1), clipped to [-2, 2], from ``starts`` (B, 3) under the true
    dynamics in float32. Returns (the first step t at which ``visited[:, t]`` is not the replayed state — None if
    every step matches or ``visited`` is None —, the return of each sequence up to there)."""
    s = torch.as_tensor(starts, dtype=torch.float32)
    total = 0.0
    for t in range(actions.shape[1]):
        a = torch.as_tensor(actions[:, t], dtype=torch.float32).clamp(-2, 2)
        if visited is not None and not np.allclose(s.numpy(), visited[:, t], atol=atol):
            return t, np.asarray(total)
        total = total + pendulum_reward(s, a).numpy()
        s = pendulum_dynamics(s, a)
    return None, np.asarray(total)


def first_action_fit(rows, actions, eps, n_candidates: int, n_iters: int, n_starts: int, low=-2.0, high=2.0):
    """The (mean, std) a sampling planner drew each start's first action from, per iteration: (n_iters, n_starts, 2).

    ``rows`` (which start each candidate row belongs to) and ``actions`` (N, 1) are the candidates' first actions,
    iteration after iteration (``FirstStepSpy``); ``eps()`` the standard-normal draws of each iteration's first
    action (a list of (n_candidates,) arrays, called once the counts match). Unclipped candidates must be exactly
    mean + std · eps. Returns (fit, "") or (None, why not)."""
    rows = np.asarray(rows, dtype=int)
    if len(rows) != n_iters * n_starts * n_candidates or actions.shape != (len(rows), 1):
        return None, (
            f"{len(rows)} candidate rows from the {n_starts} starts in all; expected {n_iters} iterations × "
            f"{n_starts} starts × {n_candidates}"
        )
    draws = eps()
    out = np.zeros((n_iters, n_starts, 2))
    for i, b in np.ndindex(n_iters, n_starts):
        block = slice(i * n_starts * n_candidates, (i + 1) * n_starts * n_candidates)
        a = actions[block, 0][rows[block] == b]
        inside = (a > low + 1e-5) & (a < high - 1e-5)
        if len(a) != n_candidates or inside.sum() < 3:
            return None, f"iteration {i + 1}: start {b} got {len(a)} candidates, expected {n_candidates}"
        X = np.stack([np.ones(inside.sum()), draws[i][inside]], 1)
        out[i, b], *_ = np.linalg.lstsq(X, a[inside], rcond=None)
        if np.abs(X @ out[i, b] - a[inside]).max() > 1e-4:
            return None, (
                f"iteration {i + 1}, start {b}: your candidates are not mean + std · eps with eps = torch.randn("
                "n_candidates, horizon, act_dim, generator=generator), one draw per iteration"
            )
    return out, ""


def cem_first_actions(spy: dict, seed: int, n_candidates: int, n_iters: int, horizon: int, n_starts: int = 3, **_):
    """``first_action_fit`` of a CEM run from ``n_starts`` states whose generator was seeded ``seed``, watched by a
    first-step spy (``spy``: its ``rows`` and ``actions``): the card's eps (one ``torch.randn(n_candidates, horizon, 1,
    generator=…)`` per iteration) redrawn. Extra keyword arguments (the run's other settings) are ignored."""
    rows = np.asarray(spy.get("rows", []), dtype=int)
    actions = np.asarray(spy["actions"], dtype=np.float64) if "actions" in spy else np.zeros((0, 1))

    def eps():
        g = torch.Generator().manual_seed(seed)
        return [torch.randn(n_candidates, horizon, 1, generator=g)[:, 0, 0].double().numpy() for _ in range(n_iters)]

    return first_action_fit(rows, actions, eps, n_candidates, n_iters, n_starts)


def sampling_refit(mine, best, fmt=str) -> list[tuple[bool, str]]:
    """Two ``first_action_fit`` results (yours, the reference's) compared: ``(passed, why)`` for the first iteration's
    (mean, std), then for iteration 2's mean and its std (the refit to the elites), naming the worst start; ``fmt``
    writes an array in a message."""
    gap = np.abs(mine - best)
    worst = gap[1].argmax(0)  # the start of iteration 2 that is furthest off, per statistic
    refit = [
        (
            gap[1, :, j].max() < 1e-4,
            f"start {worst[j]}: the {stat} of the first action iteration 2 samples from is "
            f"{mine[1, worst[j], j]:.4g}, expected {best[1, worst[j], j]:.4g}",
        )
        for j, stat in enumerate(("mean", "std"))
    ]
    return [
        (
            gap[0].max() < 1e-4,
            f"your first-action (mean, std) per start in iteration 1 {fmt(mine[0])}, expected {fmt(best[0])}",
        ),
        *refit,
    ]
