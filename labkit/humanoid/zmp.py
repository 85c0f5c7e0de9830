"""ZMP preview control on the cart-table model (Kajita et al., ICRA 2003) and a footstep plan.

Cart-table / linear inverted pendulum: the centre of mass (CoM) moves at a constant height z_c and
the zero-moment point is p = c - (z_c / g) c''. With the CoM jerk u as input, sampled every dt,

    x(k+1) = A x(k) + B u(k),  x = [c, c', c''],   p(k) = C x(k),

and the controller that minimises sum Q (p - p_ref)^2 + R du^2 (Katayama's incremental form) is

    u(k) = -G_i sum_{i<=k} (p(i) - p_ref(i)) - G_x x(k) - sum_{j=1..N} G_p(j) p_ref(k + j),

with gains from the discrete algebraic Riccati equation of the system augmented with the integral of
the ZMP error. The preview gains G_p(j) are negative: the future reference pulls the CoM ahead of time
(flip their sign and the ZMP diverges).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81


def solve_dare(
    a: np.ndarray, b: np.ndarray, q: np.ndarray, r: float, tol: float = 1e-13, max_iter: int = 200_000
) -> np.ndarray:
    """Stabilising solution of P = Q + A'PA - A'PB (R + B'PB)^-1 B'PA, by fixed-point iteration."""
    p = q.copy()
    for _ in range(max_iter):
        bp = b.T @ p
        p_next = q + a.T @ p @ a - (a.T @ p @ b) @ np.linalg.solve(r + bp @ b, bp @ a)
        if np.max(np.abs(p_next - p)) <= tol * max(1.0, np.max(np.abs(p))):
            return p_next
        p = p_next
    raise RuntimeError("Riccati iteration did not converge")


class PreviewController:
    """Preview controller of one horizontal axis of the cart-table model."""

    def __init__(self, dt: float, com_height: float, horizon: float = 1.6, q: float = 1.0, r: float = 1e-6):
        self.dt, self.com_height = dt, com_height
        self.a = np.array([[1, dt, dt**2 / 2], [0, 1, dt], [0, 0, 1]])
        self.b = np.array([[dt**3 / 6], [dt**2 / 2], [dt]])
        self.c = np.array([[1, 0, -com_height / GRAVITY]])
        # Augmented state [p(k), dx(k)] driven by du(k): the integrator removes steady ZMP offsets.
        a_aug = np.block([[np.eye(1), self.c @ self.a], [np.zeros((3, 1)), self.a]])
        b_aug = np.vstack([self.c @ self.b, self.b])
        q_aug = np.zeros((4, 4))
        q_aug[0, 0] = q
        p = solve_dare(a_aug, b_aug, q_aug, r)
        gain_den = r + (b_aug.T @ p @ b_aug).item()
        k = (b_aug.T @ p @ a_aug) / gain_den
        self.g_i, self.g_x = k[0, 0], k[0, 1:]
        a_cl = a_aug - b_aug @ k
        x = -a_cl.T @ p @ np.array([[1.0], [0], [0], [0]])
        self.preview_steps = int(round(horizon / dt))
        g_p = [-self.g_i]
        for _ in range(1, self.preview_steps):
            g_p.append((b_aug.T @ x).item() / gain_den)
            x = a_cl.T @ x
        self.g_p = np.array(g_p)

    def run(self, zmp_ref: np.ndarray, x0: np.ndarray | None = None):
        """Track `zmp_ref` (K,); the reference is held at its last value beyond its end.

        Returns states (K, 3) = [c, c', c''] at each sample, jerks (K,) applied from each
        sample to the next, and the resulting ZMP (K,).
        """
        n = len(zmp_ref)
        ref = np.concatenate([zmp_ref, np.full(self.preview_steps, zmp_ref[-1])])
        x = np.array([zmp_ref[0], 0.0, 0.0]) if x0 is None else np.asarray(x0, float)
        states, jerks, zmp = np.zeros((n, 3)), np.zeros(n), np.zeros(n)
        err_sum = 0.0
        for k in range(n):
            p = (self.c @ x).item()
            err_sum += p - ref[k]
            u = -self.g_i * err_sum - self.g_x @ x - self.g_p @ ref[k + 1 : k + 1 + self.preview_steps]
            states[k], jerks[k], zmp[k] = x, u, p
            x = self.a @ x + self.b[:, 0] * u
        return states, jerks, zmp


@dataclass(frozen=True)
class FootstepPlan:
    """Where each foot is and when: every step is a double-support then a single-support phase.

    step_start[i]: time step i begins; support[i]: 0 = left foot supports, 1 = right;
    swing_from[i], swing_to[i]: swing-foot ankle xy during step i; support_xy[i]: support foot xy.
    """

    step_time: float
    double_support: float
    t_begin: float  # end of the initial standing phase
    t_end: float  # end of the plan (after the final standing phase)
    step_start: np.ndarray
    support: np.ndarray
    support_xy: np.ndarray
    swing_from: np.ndarray
    swing_to: np.ndarray


def straight_walk(
    n_steps: int,
    step_length: float,
    foot_spacing: float,
    step_time: float,
    double_support: float,
    stand_before: float,
    stand_after: float,
) -> FootstepPlan:
    """A straight walk: `n_steps` steps of `step_length`, then one step bringing the feet together.

    The right foot swings first. Feet start side by side at x = 0, y = +-foot_spacing / 2, and end
    side by side at x = n_steps * step_length (the planned forward distance).
    """
    feet = np.array([[0.0, foot_spacing / 2], [0.0, -foot_spacing / 2]])  # left, right
    support, support_xy, swing_from, swing_to = [], [], [], []
    for i in range(n_steps + 1):
        swing = 1 if i % 2 == 0 else 0
        stance = 1 - swing
        target = feet[swing].copy()
        target[0] = min(i + 1, n_steps) * step_length
        support.append(stance)
        support_xy.append(feet[stance].copy())
        swing_from.append(feet[swing].copy())
        swing_to.append(target)
        feet[swing] = target
    n = n_steps + 1
    step_start = stand_before + step_time * np.arange(n)
    return FootstepPlan(
        step_time,
        double_support,
        stand_before,
        stand_before + n * step_time + stand_after,
        step_start,
        np.array(support),
        np.array(support_xy),
        np.array(swing_from),
        np.array(swing_to),
    )


def zmp_reference(plan: FootstepPlan, times: np.ndarray) -> np.ndarray:
    """Reference ZMP (len(times), 2): between the feet while standing, on the support foot in
    single support, moving linearly from the old support point to the new one in double support."""
    ds = plan.double_support * plan.step_time
    start_xy = (plan.swing_from[0] + plan.support_xy[0]) / 2
    end_xy = (plan.swing_to[-1] + plan.support_xy[-1]) / 2
    anchors_t, anchors_xy = [0.0], [start_xy]
    prev = start_xy
    for i, t0 in enumerate(plan.step_start):
        anchors_t += [t0, t0 + ds]
        anchors_xy += [prev, plan.support_xy[i]]
        prev = plan.support_xy[i]
    t_last = plan.step_start[-1] + plan.step_time
    anchors_t += [t_last, t_last + ds, plan.t_end]
    anchors_xy += [prev, end_xy, end_xy]
    anchors_xy = np.array(anchors_xy)
    return np.stack([np.interp(times, anchors_t, anchors_xy[:, k]) for k in range(2)], axis=1)
