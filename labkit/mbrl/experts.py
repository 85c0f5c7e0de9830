"""The expert of lesson 04's DAgger part on MuJoCo: an LQR controller computed on the fly.

``LQRExpert(env_id)`` linearises the MuJoCo model about its upright equilibrium with
``mujoco.mjd_transitionFD`` (finite differences of one physics step), turns the physics step into one
env step (the control is held for ``frame_skip`` physics steps: A_env = Aⁿ, B_env = Σ_{i<n} Aⁱ B),
and solves the discrete-time Riccati equation by fixed-point iteration for the gain K of
u = −K x. Nothing is downloaded or trained. It is a batched policy on *observations*: the state
x = (qpos, qvel) is read back from the observation (angles from their sines and cosines).

Gymnasium's inverted pendulums integrate with RK4, which ``mjd_transitionFD`` does not support; the
linearisation uses a copy of the model with the Euler integrator — at the equilibrium both share
the continuous-time Jacobians, and the closed loop is checked stable on the true env by the tests.
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np

SUPPORTED = ("InvertedPendulum-v5", "InvertedDoublePendulum-v5")


def discrete_lqr(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, tol: float = 1e-10, max_iter: int = 100_000
) -> tuple[np.ndarray, np.ndarray]:
    """Gain K and cost-to-go P of x' = A x + B u, cost Σ xᵀQx + uᵀRu (discrete algebraic Riccati equation).

    Iterates P ← Q + Aᵀ P (A − B K), K = (R + Bᵀ P B)⁻¹ Bᵀ P A from P = Q until P stops changing
    (value iteration on the quadratic cost-to-go; converges when (A, B) is stabilisable).
    """
    P = Q.copy()
    for _ in range(max_iter):
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P_next = Q + A.T @ P @ (A - B @ K)
        if np.max(np.abs(P_next - P)) <= tol * max(1.0, np.max(np.abs(P))):
            return K, P_next
        P = P_next
    raise RuntimeError("the Riccati iteration did not converge: is (A, B) stabilisable?")


def linearize_env_step(env: gym.Env, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of one *env* step about ``init_qpos`` at rest with zero control; x = (qpos, qvel)."""
    base = env.unwrapped
    model = base.model.__copy__()
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER  # mjd_transitionFD has no RK4
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.ctrl[:] = base.init_qpos, 0.0, 0.0
    mujoco.mj_forward(model, data)
    nx = 2 * model.nv + model.na
    A, B = np.zeros((nx, nx)), np.zeros((nx, model.nu))
    mujoco.mjd_transitionFD(model, data, eps, True, A, B, None, None)
    powers = [np.linalg.matrix_power(A, i) for i in range(base.frame_skip + 1)]
    return powers[-1], sum(powers[:-1]) @ B


def state_from_obs(env_id: str, obs: np.ndarray) -> np.ndarray:
    """(qpos, qvel) of each row of ``obs`` (n, obs_dim) for the supported envs."""
    obs = np.asarray(obs, dtype=np.float64)
    if env_id == "InvertedPendulum-v5":  # obs = [cart x, hinge angle, their velocities]
        return obs
    if env_id == "InvertedDoublePendulum-v5":  # obs = [x, sin θ1, sin θ2, cos θ1, cos θ2, qvel (3), constraint]
        angles = np.arctan2(obs[:, 1:3], obs[:, 3:5])
        return np.concatenate([obs[:, :1], angles, obs[:, 5:8]], axis=1)
    raise ValueError(f"no LQR expert for {env_id!r}; supported: {SUPPORTED}")


class LQRExpert:
    """u = clip(−K x(obs)) with K the infinite-horizon LQR gain of the linearised env step.

    Args:
        env_id: one of ``SUPPORTED``.
        q_weight / r_weight: Q = q_weight·I on (qpos, qvel), R = r_weight·I on the control.
    Call it on a batch of observations (n, obs_dim) → actions (n, act_dim), float32.
    """

    def __init__(self, env_id: str = "InvertedDoublePendulum-v5", q_weight: float = 1.0, r_weight: float = 1.0):
        if env_id not in SUPPORTED:
            raise ValueError(f"no LQR expert for {env_id!r}; supported: {SUPPORTED}")
        env = gym.make(env_id)
        self.env_id = env_id
        self.A, self.B = linearize_env_step(env)
        nx, nu = self.B.shape
        self.K, self.P = discrete_lqr(self.A, self.B, q_weight * np.eye(nx), r_weight * np.eye(nu))
        self.low, self.high = env.action_space.low, env.action_space.high
        self.equilibrium = np.concatenate([env.unwrapped.init_qpos, np.zeros(env.unwrapped.model.nv)])
        env.close()

    def closed_loop_spectral_radius(self) -> float:
        """max |eig(A − B K)| of the linearised closed loop (< 1 means locally stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.A - self.B @ self.K))))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = state_from_obs(self.env_id, np.atleast_2d(obs)) - self.equilibrium
        return np.clip(-x @ self.K.T, self.low, self.high).astype(np.float32)


def toppling_expert(gain: float):
    """An "expert" for InvertedDoublePendulum that knocks the poles over within a few steps (its episodes end
    early, so a rollout pads them): action ``gain · sin(40 · Σ obs)``, batched, float32."""
    return lambda o: (gain * np.sin(40 * np.asarray(o, dtype=np.float64).sum(1, keepdims=True))).astype(np.float32)
