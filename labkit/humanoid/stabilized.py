"""A state-feedback walking expert and its demonstrations, for behavioural cloning under pushes.

The pattern generator alone is time-indexed: it replays the same joint targets whatever the robot
does, so a push it did not plan for topples it. The *stabilised* expert adds an ankle strategy:
ankle pitch and roll targets move with the torso's tilt and tilt rate (gains tuned on this robot by
a grid search over pushes). It is a policy `observation -> 20 joint targets`, which behavioural
cloning can imitate from its rollouts.

Observation (5 numbers): gait phase in [0, 1), torso roll, torso pitch (rad), roll rate,
pitch rate (rad/s, body frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from labkit.humanoid.expert import WalkingExpert
from labkit.humanoid.robot import JOINT_NAMES
from labkit.humanoid.sim import Push, Rollout, Simulator

OBS_NAMES = ("phase", "roll", "pitch", "roll_rate", "pitch_rate")


@dataclass(frozen=True)
class StabilizerGains:
    pitch: float = -0.5  # ankle pitch per rad of torso pitch
    pitch_rate: float = 0.05  # ankle pitch per rad/s of pitch rate
    roll: float = -0.5  # ankle roll per rad of torso roll
    roll_rate: float = 0.05  # ankle roll per rad/s of roll rate


def torso_attitude(sim: Simulator) -> np.ndarray:
    """[roll, pitch, roll rate, pitch rate] of the torso (rad, rad/s)."""
    w, x, y, z = sim.data.qpos[3:7]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    return np.array([roll, pitch, sim.data.qvel[3], sim.data.qvel[4]])


class StabilizedExpert:
    """Pattern-generator targets plus ankle feedback on the torso attitude."""

    def __init__(self, expert: WalkingExpert | None = None, gains: StabilizerGains = StabilizerGains()):
        self.expert = expert or WalkingExpert()
        self.gains = gains
        _, self.pattern = self.expert.trajectory()
        self.control_dt = self.expert.gait.control_dt
        first, last = self.expert.looped_steps()
        self.k_begin = int(round(self.expert.plan.step_start[first] / self.control_dt))
        self.k_end = int(round(self.expert.plan.step_start[last] / self.control_dt))
        self._ankles = {s: (JOINT_NAMES.index(f"{s}_ankle_pitch"), JOINT_NAMES.index(f"{s}_ankle_roll")) for s in "lr"}

    def observation(self, k: int, sim: Simulator) -> np.ndarray:
        """The 5-number observation at control step k (see the module docstring)."""
        t = k * self.control_dt - self.expert.cycle_start
        phase = (t / self.expert.cycle_period) % 1.0
        return np.concatenate([[phase], torso_attitude(sim)])

    def act(self, k: int, obs: np.ndarray) -> np.ndarray:
        """The expert's 20 joint targets at control step k given the observation."""
        roll, pitch, roll_rate, pitch_rate = obs[1:5]
        g = self.gains
        a = self.pattern[min(k, len(self.pattern) - 1)].copy()
        for pitch_i, roll_i in self._ankles.values():
            a[pitch_i] += g.pitch * pitch + g.pitch_rate * pitch_rate
            a[roll_i] += g.roll * roll + g.roll_rate * roll_rate
        return a

    def rollout(
        self,
        policy: Callable[[np.ndarray], np.ndarray] | None = None,
        simulator: Simulator | None = None,
        push: Push | None = None,
        record: bool = False,
        **play_kwargs,
    ) -> tuple[Rollout, dict]:
        """Walk: the stabilised expert drives, except `policy(obs) -> (20,)` (when given) drives
        the steady-state steps. With record=True also returns the steady-state observations,
        the targets that drove the robot and the expert's targets for the same observations
        (what DAgger would label)."""
        sim = simulator or Simulator(self.expert.robot)
        log = {"obs": [], "action": [], "expert_action": []}

        def drive(k, s):
            obs = self.observation(k, s)
            expert_action = self.act(k, obs)
            inside = self.k_begin <= k < self.k_end
            action = np.asarray(policy(obs), float) if (policy is not None and inside) else expert_action
            if record and inside:
                log["obs"].append(obs)
                log["action"].append(action)
                log["expert_action"].append(expert_action)
            return action

        result = sim.run_policy(
            drive,
            len(self.pattern),
            self.pattern[0],
            self.expert.initial_pelvis(),
            self.control_dt,
            push=push,
            **play_kwargs,
        )
        widths = {"obs": len(OBS_NAMES), "action": len(JOINT_NAMES), "expert_action": len(JOINT_NAMES)}
        return result, {k: np.array(v, float).reshape(len(v), widths[k]) for k, v in log.items()}

    def demonstrations(
        self, n_rollouts: int = 4, push_newtons: float = 0.0, seed: int = 0, simulator: Simulator | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(observations (M, 5), expert targets (M, 20)) from `n_rollouts` walks of the stabilised
        expert, each pushed once at a random time and direction with `push_newtons` (0: no push)."""
        rng = np.random.default_rng(seed)
        sim = simulator or Simulator(self.expert.robot)
        obs, act = [], []
        for _ in range(n_rollouts):
            push = None
            if push_newtons > 0:
                angle = rng.uniform(0, 2 * np.pi)
                t = rng.uniform(self.k_begin, self.k_end - 100) * self.control_dt
                push = Push(t, (push_newtons * np.cos(angle), push_newtons * np.sin(angle)), 0.1)
            result, log = self.rollout(simulator=sim, push=push, record=True)
            if not result.fell:  # a fallen demonstration teaches the fall
                obs.append(log["obs"])
                act.append(log["expert_action"])
        if not obs:
            raise RuntimeError(f"every pushed demonstration fell: use a push below {push_newtons} N")
        return np.concatenate(obs), np.concatenate(act)
