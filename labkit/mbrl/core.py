"""Lesson 04 (model-based RL and DAgger): the provided code — envs, rewards, true dynamics, rollouts.

After the U. Chile EL7021 slides (imitation learning and model-based RL, algorithms 1–6) with the
rigour of Berkeley CS285 hw1/hw4. The main task is Gymnasium's ``Pendulum-v1`` (swing up and balance
a torque-limited pendulum; observation ``[cos θ, sin θ, θ̇]``, action a torque in [-2, 2]); the MuJoCo
task is ``InvertedDoublePendulum-v5``, whose expert is an LQR controller (``labkit.mbrl.experts``).

Every policy here is **batched**: ``policy(obs)`` takes an ``(n, obs_dim)`` array of observations
and returns ``(n, act_dim)`` actions (numpy or torch), so ten evaluation episodes advance in lockstep
and a planner plans for all of them in one tensor program — on a CPU, torch's per-call overhead,
not arithmetic, is what a planner pays for, and batching pays it once for ten episodes.

Nothing here learns a model, plans, or imitates: the model loss, normalisation, multi-step rollout,
random shooting, CEM, the MBRL loop and DAgger are the graded exercises of the lesson notebook.
Plots live in ``labkit.mbrl.plots``, the LQR expert in ``labkit.mbrl.experts``, the Dyna maze in
``labkit.mbrl.dyna``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import gymnasium as gym
import numpy as np
import torch

PENDULUM = "Pendulum-v1"
MUJOCO_TASK = "InvertedDoublePendulum-v5"
EVAL_SEED = 10_000  # evaluation episodes i = 0..n-1 start from env.reset(seed=EVAL_SEED + i)

# Pendulum-v1's constants (gymnasium.envs.classic_control.pendulum, default g = 10).
PENDULUM_G, PENDULUM_M, PENDULUM_L, PENDULUM_DT = 10.0, 1.0, 1.0, 0.05
PENDULUM_MAX_SPEED, PENDULUM_MAX_TORQUE = 8.0, 2.0

Policy = Callable[[np.ndarray], "np.ndarray | torch.Tensor"]


def make_env(env_id: str = PENDULUM, seed: int | None = None, **kwargs) -> gym.Env:
    """``gym.make(env_id, **kwargs)``, reset with ``seed`` and its action space seeded with it too."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return env


def action_bounds(env_id: str = PENDULUM) -> tuple[torch.Tensor, torch.Tensor]:
    """The action box ``(low, high)`` of ``env_id`` as float32 tensors of shape ``(act_dim,)``."""
    space = gym.make(env_id).action_space
    return torch.as_tensor(space.low, dtype=torch.float32), torch.as_tensor(space.high, dtype=torch.float32)


def angle_normalize(theta: torch.Tensor) -> torch.Tensor:
    """Wrap angles to [-π, π) (gymnasium's ``angle_normalize``)."""
    return (theta + torch.pi) % (2 * torch.pi) - torch.pi


def pendulum_reward(obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    """Pendulum-v1's reward r(s, a) = -(θ² + 0.1 θ̇² + 0.001 u²), batched over any leading dims.

    ``obs`` (..., 3) = [cos θ, sin θ, θ̇], ``act`` (..., 1) → (...). θ = atan2(sin, cos) ∈ [-π, π],
    so a learned model whose (cos, sin) drift off the unit circle still gets a sensible angle; the
    torque is clipped to [-2, 2] as the env does before it scores it.
    """
    theta = torch.atan2(obs[..., 1], obs[..., 0])
    torque = act[..., 0].clamp(-PENDULUM_MAX_TORQUE, PENDULUM_MAX_TORQUE)
    return -(theta**2 + 0.1 * obs[..., 2] ** 2 + 0.001 * torque**2)


def pendulum_dynamics(obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    """Pendulum-v1's true one-step dynamics s' = f(s, a) in torch, batched: (..., 3), (..., 1) → (..., 3).

    The same semi-implicit Euler step as the env (θ̇ clipped to ±8 before θ moves). Used as the
    "perfect model" that planners are judged with, and by the MPC expert of the DAgger part.
    """
    theta, theta_dot = torch.atan2(obs[..., 1], obs[..., 0]), obs[..., 2]
    torque = act[..., 0].clamp(-PENDULUM_MAX_TORQUE, PENDULUM_MAX_TORQUE)
    accel = 3 * PENDULUM_G / (2 * PENDULUM_L) * torch.sin(theta) + 3.0 / (PENDULUM_M * PENDULUM_L**2) * torque
    new_theta_dot = (theta_dot + accel * PENDULUM_DT).clamp(-PENDULUM_MAX_SPEED, PENDULUM_MAX_SPEED)
    new_theta = theta + new_theta_dot * PENDULUM_DT
    return torch.stack([torch.cos(new_theta), torch.sin(new_theta), new_theta_dot], dim=-1)


def pendulum_obs(theta, theta_dot) -> np.ndarray:
    """Observations ``[cos θ, sin θ, θ̇]`` (float32, shape (n, 3)) from angles and angular velocities."""
    theta, theta_dot = np.broadcast_arrays(np.asarray(theta, dtype=np.float64), np.asarray(theta_dot, dtype=np.float64))
    return np.stack([np.cos(theta), np.sin(theta), theta_dot], axis=-1).reshape(-1, 3).astype(np.float32)


@dataclass
class Trajectories:
    """``n`` episodes padded to the longest, ``T`` steps: entries past an episode's end are zeros."""

    obs: np.ndarray  # (n, T, obs_dim) observation before each step
    actions: np.ndarray  # (n, T, act_dim) the action executed (clipped to the action box)
    rewards: np.ndarray  # (n, T) reward of each step
    next_obs: np.ndarray  # (n, T, obs_dim) observation after each step
    alive: np.ndarray  # (n, T) bool: True while the episode runs

    @property
    def returns(self) -> np.ndarray:
        """Undiscounted return of each episode, shape (n,)."""
        return self.rewards.sum(axis=1)

    @property
    def lengths(self) -> np.ndarray:
        """Steps of each episode, shape (n,)."""
        return self.alive.sum(axis=1)

    def transitions(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All real steps as flat arrays ``(obs (N, d), actions (N, a), next_obs (N, d))``, N = lengths.sum()."""
        return self.obs[self.alive], self.actions[self.alive], self.next_obs[self.alive]


def rollout(
    policy: Policy,
    env_id: str = PENDULUM,
    n_episodes: int = 1,
    seed: int = 0,
    max_steps: int | None = None,
    env_kwargs: dict | None = None,
) -> Trajectories:
    """Run ``n_episodes`` episodes of ``env_id`` in lockstep with a batched ``policy``.

    Episode ``i`` starts from ``env.reset(seed=seed + i)``. At each step the policy is called once on
    the observations of the episodes still running (shape (k, obs_dim), k ≤ n), so a planner plans
    for all of them at once and an expert labels exactly the states it is shown. An episode ends when
    the env terminates or truncates (its TimeLimit) or after ``max_steps``.
    """
    envs = [gym.make(env_id, **(env_kwargs or {})) for _ in range(n_episodes)]
    space = envs[0].action_space
    limit = max_steps or envs[0].spec.max_episode_steps
    obs = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(envs)]).astype(np.float32)
    running = np.ones(n_episodes, dtype=bool)
    o_list, a_list, r_list, n_list, alive_list = [], [], [], [], []
    for _ in range(limit):
        idx = np.flatnonzero(running)
        acts = np.zeros((n_episodes,) + space.shape, dtype=np.float32)
        acts[idx] = np.clip(_as_numpy(policy(obs[idx])).reshape((len(idx),) + space.shape), space.low, space.high)
        rewards, nxt = np.zeros(n_episodes), obs.copy()
        for i in idx:
            o2, r, terminated, truncated, _ = envs[i].step(acts[i])
            nxt[i], rewards[i] = o2, r
            if terminated or truncated:
                running[i] = False
        alive = np.zeros(n_episodes, dtype=bool)
        alive[idx] = True
        o_list.append(np.where(alive[:, None], obs, 0.0))
        a_list.append(acts)
        r_list.append(rewards)
        n_list.append(np.where(alive[:, None], nxt, 0.0))
        alive_list.append(alive)
        obs = nxt
        if not running.any():
            break
    for env in envs:
        env.close()

    def stack(xs, dtype):  # (T, n, ...) -> (n, T, ...)
        return np.stack(xs, axis=1).astype(dtype)

    return Trajectories(
        stack(o_list, np.float32),
        stack(a_list, np.float32),
        stack(r_list, np.float64),
        stack(n_list, np.float32),
        stack(alive_list, bool),
    )


def evaluate(
    policy: Policy, env_id: str = PENDULUM, n_episodes: int = 10, seed: int = EVAL_SEED, env_kwargs: dict | None = None
) -> np.ndarray:
    """Returns of ``n_episodes`` episodes from the env's random starts (seeds ``seed + i``), shape (n,)."""
    return rollout(policy, env_id, n_episodes, seed, env_kwargs=env_kwargs).returns


def random_policy(env_id: str = PENDULUM, seed: int = 0) -> Policy:
    """A batched policy drawing actions uniformly from the action box (its own seeded generator)."""
    space, rng = gym.make(env_id).action_space, np.random.default_rng(seed)
    return lambda obs: rng.uniform(space.low, space.high, size=(len(obs),) + space.shape).astype(np.float32)


def collect_random(
    env_id: str = PENDULUM, n_steps: int = 200, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n_steps`` transitions ``(obs, actions, next_obs)`` of the random policy (Alg. 3's π_base).

    Episodes start from seeds ``seed, seed + 1, ...`` and are cut so exactly ``n_steps`` come back.
    """
    chunks, got, episode = [], 0, 0
    while got < n_steps:
        traj = rollout(random_policy(env_id, seed + episode), env_id, 1, seed + episode, max_steps=n_steps - got)
        chunks.append(traj.transitions())
        got += len(chunks[-1][0])
        episode += 1
    return tuple(np.concatenate(parts)[:n_steps] for parts in zip(*chunks))


def normalized_return(returns, expert_return: float, random_return: float) -> float:
    """(R − R_random) / (R_expert − R_random) of the mean of ``returns``: 0 = random, 1 = expert."""
    return float((np.mean(returns) - random_return) / (expert_return - random_return))


def numpy_policy(net: torch.nn.Sequential) -> Policy:
    """The same MLP as a NumPy function: a deployed policy pays no autograd or dispatcher overhead.

    ``net`` is an ``nn.Sequential`` of ``Linear`` layers and ``Tanh`` / ``ReLU`` / ``SiLU`` activations;
    its weights are copied now (later training does not change the returned policy).
    """
    acts = {
        torch.nn.Tanh: np.tanh,
        torch.nn.ReLU: lambda x: np.maximum(x, 0.0),
        torch.nn.SiLU: lambda x: x / (1.0 + np.exp(-x)),
    }
    layers = []
    for module in net:
        if isinstance(module, torch.nn.Linear):
            layers.append((module.weight.detach().numpy().T.copy(), module.bias.detach().numpy().copy()))
        elif type(module) in acts:
            layers.append(acts[type(module)])
        else:
            raise TypeError(f"numpy_policy supports Linear, Tanh, ReLU and SiLU layers, not {type(module).__name__}")

    def act(obs):
        x = np.asarray(obs, dtype=np.float32)
        for layer in layers:
            x = x @ layer[0] + layer[1] if isinstance(layer, tuple) else layer(x)
        return x

    return act


def time_per_action(policy: Policy, obs: np.ndarray, repeats: int = 20, warmup: int = 2) -> float:
    """Median wall seconds of one ``policy(obs)`` call on one observation (``obs`` shape (obs_dim,))."""
    batch = np.asarray(obs, dtype=np.float32).reshape(1, -1)
    with torch.inference_mode():
        for _ in range(warmup):
            policy(batch)
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            policy(batch)
            times.append(time.perf_counter() - start)
    return float(np.median(times))


def _as_numpy(x) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)
