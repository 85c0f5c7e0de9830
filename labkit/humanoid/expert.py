"""The walking expert: a ZMP preview-control pattern generator that produces the 20 joint targets.

Pipeline (Kajita's walking pattern generator): footstep plan -> reference ZMP -> preview control
of the cart-table model -> CoM trajectory; swing-foot trajectories between footholds; the pelvis is
placed so that the *whole-body* CoM (legs and arms included) follows the planned CoM; closed-form
leg IK turns pelvis and foot poses into joint angles. Arms swing against the legs.

The preview controller runs at 100 Hz with a constant jerk between samples, so the CoM is an exact
cubic between samples and the expert can be evaluated at any time (e.g. the lab's 8 ms samples).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from labkit.humanoid.ik import leg_ik
from labkit.humanoid.robot import JOINT_NAMES, LEG_JOINTS, RobotConfig, load_model
from labkit.humanoid.zmp import FootstepPlan, PreviewController, straight_walk, zmp_reference


@dataclass(frozen=True)
class GaitConfig:
    n_steps: int = 30  # walking steps (a final step then brings the feet together)
    step_length: float = 0.06  # forward advance per step (m); strides of 4-8 cm walk well
    step_time: float = 0.5  # duration of one step (s)
    double_support: float = 0.2  # fraction of a step with both feet down (20-25 % walks well)
    foot_lift: float = 0.025  # swing-foot apex above the floor (m)
    foot_spacing: float = 0.09  # lateral distance between the two ankles (m)
    squat: float = 0.10  # hip lowered by this fraction of the leg: keeps knees off the singularity
    sway_gain: float = 1.0  # scale of the lateral CoM sway (the sway itself is indispensable)
    stand_before: float = 1.0  # standing still before the first step (s)
    stand_after: float = 1.0  # standing still after the last step (s)
    control_dt: float = 0.01  # pattern-generator period (s): 100 Hz
    preview_horizon: float = 1.6  # preview window (s); shorter than ~1 s degrades ZMP tracking
    preview_r: float = 1e-6  # jerk weight relative to ZMP-error weight (R / Q)
    arm_swing: float = 2.0  # shoulder pitch per metre of fore-aft foot separation (rad / m)
    com_iterations: int = 5  # fixed-point iterations matching the whole-body CoM to the plan
    cycle_step: int = 10  # the lesson's gait cycle starts at this step (steady state)


# Joint angles that the gait does not use for walking (rad).
STATIC_POSE = {
    "neck_yaw": 0.0,
    "neck_pitch": 0.15,
    "l_shoulder_roll": 0.12,
    "r_shoulder_roll": -0.12,
    "l_elbow": -0.5,
    "r_elbow": -0.5,
}


def _smooth(s: np.ndarray) -> np.ndarray:
    """Cycloid profile on [0, 1]: zero velocity at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s - np.sin(2 * np.pi * s) / (2 * np.pi)


class WalkingExpert:
    """The pattern generator of one straight walk. Evaluate it at any time with `joint_targets`."""

    def __init__(self, gait: GaitConfig = GaitConfig(), robot: RobotConfig = RobotConfig()):
        self.gait, self.robot = gait, robot
        self.model = load_model(robot)
        self._data = mujoco.MjData(self.model)
        self._qadr = np.array([self.model.jnt_qposadr[self.model.joint(n).id] for n in JOINT_NAMES])
        self._leg_idx = {s: [JOINT_NAMES.index(n) for n in LEG_JOINTS[s]] for s in "lr"}
        leg = robot.thigh + robot.shank
        self.pelvis_height = robot.ankle_height + leg * (1 - gait.squat)
        self.plan: FootstepPlan = straight_walk(
            gait.n_steps,
            gait.step_length,
            gait.foot_spacing,
            gait.step_time,
            gait.double_support,
            gait.stand_before,
            gait.stand_after,
        )
        self.duration = self.plan.t_end
        self.times = np.arange(0.0, self.duration + 1e-9, gait.control_dt)
        self.planned_distance = gait.n_steps * gait.step_length
        # The cart-table height is the whole-body CoM height in the standing posture.
        self._offset = np.zeros(3)
        com0 = self._body_com(self._pelvis_and_feet(0.0, com_xy=np.zeros(2))[0], 0.0)
        self._offset = np.array([com0[0], com0[1], 0.0])  # CoM minus pelvis, first guess
        self.com_height = com0[2]
        self.zmp_ref = zmp_reference(self.plan, self.times)
        preview = PreviewController(gait.control_dt, self.com_height, gait.preview_horizon, 1.0, gait.preview_r)
        runs = [preview.run(self.zmp_ref[:, k]) for k in range(2)]
        self.com_states = np.stack([r[0] for r in runs], axis=2)  # (K, 3, 2): c, c', c''
        self.com_jerks = np.stack([r[1] for r in runs], axis=1)  # (K, 2)
        self.zmp = np.stack([r[2] for r in runs], axis=1)  # (K, 2) of the cart-table
        self._trajectory = None

    # --- trajectories in task space ---------------------------------------------------------
    def com(self, t: float) -> np.ndarray:
        """Planned CoM xy at time t (exact cubic between the 100 Hz samples)."""
        dt = self.gait.control_dt
        k = int(np.clip(np.floor(t / dt + 1e-9), 0, len(self.times) - 1))
        tau = t - k * dt
        s, u = self.com_states[k], self.com_jerks[k]
        xy = s[0] + s[1] * tau + s[2] * tau**2 / 2 + u * tau**3 / 6
        mid_y = 0.0  # straight walk along x: the feet are symmetric about y = 0
        xy[1] = mid_y + self.gait.sway_gain * (xy[1] - mid_y)
        return xy

    def feet(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Ankle positions (left, right) at time t; the feet stay flat."""
        p, g = self.plan, self.gait
        z = self.robot.ankle_height
        left = np.array([*p.swing_from[1], z]) if p.support[0] == 1 else np.array([*p.support_xy[0], z])
        right = np.array([*p.swing_from[0], z]) if p.support[0] == 0 else np.array([*p.support_xy[0], z])
        i = int(np.searchsorted(p.step_start, t, side="right")) - 1
        if i < 0:
            return left, right
        i = min(i, len(p.step_start) - 1)
        ds = p.double_support * p.step_time
        s = (t - p.step_start[i] - ds) / (p.step_time - ds)
        swing = np.array([*(p.swing_from[i] + (p.swing_to[i] - p.swing_from[i]) * _smooth(s)), z])
        if 0.0 < s < 1.0:
            swing[2] += g.foot_lift * (1 - np.cos(2 * np.pi * s)) / 2
        stance = np.array([*p.support_xy[i], z])
        return (stance, swing) if p.support[i] == 0 else (swing, stance)

    def _pelvis_and_feet(self, t: float, com_xy: np.ndarray | None = None):
        com_xy = self.com(t) if com_xy is None else com_xy
        pelvis = np.array([com_xy[0] - self._offset[0], com_xy[1] - self._offset[1], self.pelvis_height])
        return pelvis, self.feet(t)

    # --- joint space --------------------------------------------------------------------------
    def _joints(self, pelvis: np.ndarray, feet, t: float) -> np.ndarray:
        q = np.zeros(len(JOINT_NAMES))
        for name, value in STATIC_POSE.items():
            q[JOINT_NAMES.index(name)] = value
        eye = np.eye(3)
        for side, ankle, y in (("l", feet[0], self.robot.hip_width), ("r", feet[1], -self.robot.hip_width)):
            hip = pelvis + np.array([0.0, y, 0.0])
            q[self._leg_idx[side]] = leg_ik(hip, eye, ankle, eye, self.robot.thigh, self.robot.shank)
        # Arms swing opposite to the legs (left arm forward when the right foot is ahead).
        swing = self.gait.arm_swing * (feet[1][0] - feet[0][0])
        q[JOINT_NAMES.index("l_shoulder_pitch")] = -swing
        q[JOINT_NAMES.index("r_shoulder_pitch")] = swing
        return q

    def _body_com(self, pelvis: np.ndarray, t: float, feet=None) -> np.ndarray:
        feet = self.feet(t) if feet is None else feet
        d = self._data
        d.qpos[:3] = pelvis
        d.qpos[3:7] = (1, 0, 0, 0)
        d.qpos[self._qadr] = self._joints(pelvis, feet, t)
        mujoco.mj_kinematics(self.model, d)
        m = self.model.body_mass
        return (m[:, None] * d.xipos).sum(0) / m.sum()

    def pelvis_position(self, t: float) -> np.ndarray:
        """Pelvis position whose whole-body CoM matches the planned CoM at time t."""
        target = self.com(t)
        pelvis, feet = self._pelvis_and_feet(t, target)
        for _ in range(self.gait.com_iterations):
            pelvis[:2] += target - self._body_com(pelvis, t, feet)[:2]
        return pelvis

    def joint_targets(self, t: float) -> np.ndarray:
        """The 20 joint angles (rad, `JOINT_NAMES` order) at time t."""
        return self._joints(self.pelvis_position(t), self.feet(t), t)

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """The whole walk at the pattern generator's rate: times (K,), joint targets (K, 20)."""
        if self._trajectory is None:  # computed once: about a second for a 30-step walk
            self._trajectory = np.array([self.joint_targets(t) for t in self.times])
        return self.times, self._trajectory.copy()

    def initial_pelvis(self) -> np.ndarray:
        return self.pelvis_position(0.0)

    # --- the lesson's gait cycle --------------------------------------------------------------
    @property
    def cycle_period(self) -> float:
        """One gait cycle = two steps (s)."""
        return 2 * self.gait.step_time

    @property
    def cycle_start(self) -> float:
        """Time at which the lesson's steady-state cycle starts (beginning of a right-foot step)."""
        return float(self.plan.step_start[self.gait.cycle_step])

    def looped_steps(self) -> tuple[int, int]:
        """Steps [first, last) over which the walk repeats one cycle exactly (steady state):
        from two cycles after the start to two steps plus the preview horizon before the end."""
        last = self.gait.n_steps + 1 - 2 - int(np.ceil(self.gait.preview_horizon / self.gait.step_time))
        first = 4
        return first, first + 2 * ((last - first) // 2)

    def splice_cycle(self, cycle_targets: np.ndarray) -> np.ndarray:
        """The whole walk at the control rate with the steady-state steps driven by a looped cycle.

        cycle_targets: (P, 20) joint targets at times 0, dt, ..., period - dt of the cycle (P =
        period / control_dt, e.g. a network's outputs). The start-up and the stop stay the expert's.
        Returns (K, 20), the same length as `trajectory()`.
        """
        cycle_targets = np.asarray(cycle_targets, float)
        period_steps = int(round(self.cycle_period / self.gait.control_dt))
        if cycle_targets.shape != (period_steps, len(JOINT_NAMES)):
            raise ValueError(f"cycle_targets must be ({period_steps}, {len(JOINT_NAMES)}), got {cycle_targets.shape}")
        _, q = self.trajectory()
        first, last = self.looped_steps()
        k0 = int(round(self.plan.step_start[first] / self.gait.control_dt))
        n_cycles = (last - first) // 2
        q = q.copy()
        q[k0 : k0 + n_cycles * period_steps] = np.tile(cycle_targets, (n_cycles, 1))
        return q

    def gait_cycle(self, dt: float = 0.008, offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """One steady-state cycle sampled every dt from `offset`: times in [0, period) (K,), q (K, 20)."""
        t = np.arange(offset, self.cycle_period - 1e-9, dt)
        return t, np.array([self.joint_targets(self.cycle_start + s) for s in t])
