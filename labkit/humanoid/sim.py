"""Play joint trajectories on the MuJoCo humanoid: falls, forward distance, pushes, videos.

A trajectory is a (K, 20) array of joint targets at the control rate (100 Hz by default), held
between control steps (zero-order hold, as a servo bus does). The robot starts at rest in the
trajectory's first posture with its soles on the floor.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import mujoco
import numpy as np

from labkit.humanoid.robot import RobotConfig, joint_qpos_indices, load_model
from labkit.render_backend import make_renderer


@dataclass(frozen=True)
class FallLimits:
    min_height: float = 0.15  # pelvis below this (m) = fallen (standing is about 0.25 m)
    max_tilt_deg: float = 40.0  # torso tilt from vertical beyond this = fallen


@dataclass(frozen=True)
class Push:
    """A horizontal force on the torso: `force` (N, world x/y) for `duration` s from `time` s."""

    time: float
    force: tuple[float, float]
    duration: float = 0.1


@dataclass
class Rollout:
    fell: bool  # did the robot fall before the end?
    fall_time: float | None  # when (s)
    distance: float  # forward displacement of the pelvis, x (m), at the end or at the fall
    lateral: float  # sideways displacement of the pelvis (m)
    duration: float  # simulated seconds
    sim_seconds_per_second: float  # simulated time / wall-clock time (x real time)
    max_tilt_deg: float  # largest torso tilt seen (degrees)
    min_height: float  # lowest pelvis height seen (m)
    pelvis: np.ndarray = field(repr=False)  # (K, 3) pelvis position at each control step
    frames: list = field(default_factory=list, repr=False)  # RGB frames when rendering


class Simulator:
    """The humanoid on a flat floor; one instance can play many trajectories."""

    def __init__(self, robot: RobotConfig = RobotConfig(), limits: FallLimits = FallLimits()):
        self.robot, self.limits = robot, limits
        self.model = load_model(robot)
        self.data = mujoco.MjData(self.model)
        self.qadr = joint_qpos_indices(self.model)
        self.torso_id = self.model.body("torso").id
        self._renderer = None

    # --- state ----------------------------------------------------------------------------
    def reset(self, q0: np.ndarray, pelvis: np.ndarray) -> None:
        """Rest in posture q0 with the pelvis at `pelvis` (x, y, z), upright."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:3] = pelvis
        self.data.qpos[3:7] = (1, 0, 0, 0)
        self.data.qpos[self.qadr] = q0
        self.data.ctrl[:] = q0
        mujoco.mj_forward(self.model, self.data)

    def tilt_deg(self) -> float:
        """Angle between the torso's z axis and the vertical (degrees)."""
        zz = self.data.xmat[self.torso_id].reshape(3, 3)[2, 2]
        return float(np.degrees(np.arccos(np.clip(zz, -1.0, 1.0))))

    def fallen(self) -> bool:
        return self.data.qpos[2] < self.limits.min_height or self.tilt_deg() > self.limits.max_tilt_deg

    def observation(self) -> np.ndarray:
        """Proprioception a feedback policy may use: torso height, orientation (quaternion),
        torso linear and angular velocity, and the 20 joint angles (30 numbers)."""
        d = self.data
        return np.concatenate([d.qpos[2:7], d.qvel[:6], d.qpos[self.qadr]]).astype(np.float64)

    # --- playback ---------------------------------------------------------------------------
    def play(
        self,
        targets: np.ndarray,
        pelvis0: np.ndarray,
        control_dt: float = 0.01,
        push: Push | None = None,
        render_every: int = 0,
        width: int = 320,
        height: int = 240,
        stop_on_fall: bool = True,
    ) -> Rollout:
        """Drive the servos with `targets` (K, 20) and report what happened."""
        return self.run_policy(
            lambda k, sim: targets[k],
            len(targets),
            targets[0],
            pelvis0,
            control_dt,
            push,
            render_every,
            width,
            height,
            stop_on_fall,
        )

    def run_policy(
        self,
        policy: Callable[[int, "Simulator"], np.ndarray],
        n_steps: int,
        q0: np.ndarray,
        pelvis0: np.ndarray,
        control_dt: float = 0.01,
        push: Push | None = None,
        render_every: int = 0,
        width: int = 320,
        height: int = 240,
        stop_on_fall: bool = True,
    ) -> Rollout:
        """Closed loop: at control step k the servo targets are `policy(k, self)` (20,)."""
        import time

        m, d = self.model, self.data
        self.reset(np.asarray(q0, float), np.asarray(pelvis0, float))
        substeps = int(round(control_dt / m.opt.timestep))
        start_xy = d.qpos[:2].copy()
        pelvis, frames = np.zeros((n_steps, 3)), []
        fell, fall_time, k, max_tilt = False, None, 0, 0.0
        wall0 = time.perf_counter()
        for k in range(n_steps):
            d.ctrl[:] = policy(k, self)
            for _ in range(substeps):
                if push is not None:
                    on = push.time <= d.time < push.time + push.duration
                    d.xfrc_applied[self.torso_id, :2] = push.force if on else (0.0, 0.0)
                mujoco.mj_step(m, d)
            pelvis[k] = d.qpos[:3]
            max_tilt = max(max_tilt, self.tilt_deg())
            if render_every and k % render_every == 0:
                frames.append(self.render(width, height))
            if not fell and self.fallen():
                fell, fall_time = True, float(d.time)
                if stop_on_fall:
                    break
        wall = time.perf_counter() - wall0
        n_done = k + 1
        return Rollout(
            fell,
            fall_time,
            float(d.qpos[0] - start_xy[0]),
            float(d.qpos[1] - start_xy[1]),
            float(d.time),
            float(d.time / max(wall, 1e-9)),
            max_tilt,
            float(pelvis[:n_done, 2].min()),
            pelvis[:n_done],
            frames,
        )

    # --- video ------------------------------------------------------------------------------
    def render(self, width: int = 320, height: int = 240) -> np.ndarray:
        """An RGB frame (height, width, 3) from a camera that follows the robot from the side."""
        if self._renderer is None or (self._renderer.width, self._renderer.height) != (width, height):
            self._renderer = make_renderer(self.model, height, width)  # backend: labkit.render_backend
            self._camera = mujoco.MjvCamera()
            self._camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            self._camera.trackbodyid = self.torso_id
            self._camera.distance, self._camera.azimuth, self._camera.elevation = 1.2, 120.0, -15.0
        self._renderer.update_scene(self.data, self._camera)
        return self._renderer.render()


def save_video(frames: list, path: str, fps: float) -> str:
    """Write RGB frames to an H.264 mp4 with imageio's bundled ffmpeg; returns the path."""
    import imageio.v2 as imageio

    imageio.mimwrite(path, frames, fps=fps, codec="libx264", quality=7, macro_block_size=8)
    return path
