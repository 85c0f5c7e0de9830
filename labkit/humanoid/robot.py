"""A kid-size humanoid (about 0.5 m, 3 kg) built in MJCF from primitive geoms.

The 20 joints are those of the CT-213 lab's robot: per leg hip yaw / roll / pitch, knee pitch,
ankle pitch / roll; per arm shoulder pitch / roll, elbow; neck yaw / pitch. Every joint has a
position servo. Frames: x forward, y left, z up; pitch joints turn about +y (positive knee = bent),
roll joints about +x, yaw joints about +z.

The three hip axes intersect at one point and the two ankle axes at another, which is what makes
the closed-form leg inverse kinematics in :mod:`labkit.humanoid.ik` possible.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

# Order of the 20-dimensional joint vector used everywhere (datasets, targets, grading).
JOINT_NAMES = (
    "neck_yaw",
    "neck_pitch",
    "l_shoulder_pitch",
    "l_shoulder_roll",
    "l_elbow",
    "r_shoulder_pitch",
    "r_shoulder_roll",
    "r_elbow",
    "l_hip_yaw",
    "l_hip_roll",
    "l_hip_pitch",
    "l_knee",
    "l_ankle_pitch",
    "l_ankle_roll",
    "r_hip_yaw",
    "r_hip_roll",
    "r_hip_pitch",
    "r_knee",
    "r_ankle_pitch",
    "r_ankle_roll",
)
LEG_JOINTS = {
    side: [f"{side}_{j}" for j in ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")]
    for side in "lr"
}
# The five right-leg joints the lab plots.
RIGHT_LEG_PLOT = ("r_ankle_pitch", "r_ankle_roll", "r_hip_pitch", "r_hip_roll", "r_knee")


@dataclass(frozen=True)
class RobotConfig:
    thigh: float = 0.12  # hip-to-knee length (m)
    shank: float = 0.12  # knee-to-ankle length (m)
    ankle_height: float = 0.03  # ankle axis above the sole (m)
    hip_width: float = 0.045  # lateral offset of each hip from the pelvis centre (m)
    foot_size: tuple = (0.10, 0.06, 0.02)  # box foot length, width, thickness (m)
    foot_forward: float = 0.01  # foot box centre ahead of the ankle (m): more support for toes
    kp: float = 80.0  # servo stiffness (N m / rad); kp 30 lets the robot sag and fall
    kv: float = 1.5  # servo damping (N m s / rad)
    max_torque: float = 6.0  # servo torque limit (N m), a kid-size servo's order
    timestep: float = 0.002  # physics step (s); implicitfast is stable with stiff servos here
    friction: float = 1.0  # sliding friction between foot and floor


def _leg(side: str, y: float, c: RobotConfig) -> str:
    fl, fw, ft = c.foot_size
    foot_class = "foot"
    return f"""
      <body name="{side}_thigh" pos="0 {y} 0">
        <joint name="{side}_hip_yaw" axis="0 0 1" range="-0.8 0.8"/>
        <joint name="{side}_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
        <joint name="{side}_hip_pitch" axis="0 1 0" range="-1.6 0.9"/>
        <geom type="capsule" fromto="0 0 -0.015 0 0 {-c.thigh + 0.015}" size="0.022" mass="0.25"/>
        <body name="{side}_shank" pos="0 0 {-c.thigh}">
          <joint name="{side}_knee" axis="0 1 0" range="-0.05 2.3"/>
          <geom type="capsule" fromto="0 0 -0.015 0 0 {-c.shank + 0.015}" size="0.02" mass="0.15"/>
          <body name="{side}_foot" pos="0 0 {-c.shank}">
            <joint name="{side}_ankle_pitch" axis="0 1 0" range="-1.2 1.2"/>
            <joint name="{side}_ankle_roll" axis="1 0 0" range="-0.6 0.6"/>
            <geom name="{side}_sole" class="{foot_class}" type="box" mass="0.1"
                  pos="{c.foot_forward} 0 {-c.ankle_height + ft / 2}" size="{fl / 2} {fw / 2} {ft / 2}"/>
            <site name="{side}_sole_site" pos="0 0 {-c.ankle_height}" size="0.005"/>
          </body>
        </body>
      </body>"""


def _arm(side: str, y: float) -> str:
    sign = 1 if side == "l" else -1
    return f"""
      <body name="{side}_upper_arm" pos="0 {y} 0.16">
        <joint name="{side}_shoulder_pitch" axis="0 1 0" range="-2.0 2.0"/>
        <joint name="{side}_shoulder_roll" axis="1 0 0" range="{"-0.2 1.5" if sign > 0 else "-1.5 0.2"}"/>
        <geom type="capsule" fromto="0 {sign * 0.015} -0.01 0 {sign * 0.015} -0.075" size="0.016" mass="0.08"/>
        <body name="{side}_forearm" pos="0 {sign * 0.015} -0.085">
          <joint name="{side}_elbow" axis="0 1 0" range="-2.0 0.0"/>
          <geom type="capsule" fromto="0 0 -0.01 0 0 -0.075" size="0.014" mass="0.07"/>
        </body>
      </body>"""


def build_mjcf(c: RobotConfig = RobotConfig()) -> str:
    """The robot and a flat floor as an MJCF string."""
    hip_z0 = c.thigh + c.shank + c.ankle_height  # pelvis height with straight legs
    actuators = "\n".join(
        f'    <position name="{j}" joint="{j}" kp="{c.kp}" kv="{c.kv}" ctrlrange="-3 3"'
        f' forcerange="{-c.max_torque} {c.max_torque}"/>'
        for j in JOINT_NAMES
    )
    return f"""
<mujoco model="kid_humanoid">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="{c.timestep}" integrator="implicitfast"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <default>
    <joint damping="0.05" armature="0.005" limited="true"/>
    <!-- body geoms touch the floor only (contype 0): no self-collision between links -->
    <geom contype="0" conaffinity="1" rgba="0.75 0.75 0.8 1" friction="{c.friction} 0.01 0.001"/>
    <!-- feet also touch each other -->
    <default class="foot"><geom contype="2" conaffinity="3" rgba="0.2 0.3 0.7 1"/></default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.85 0.85 0.85" rgb2="0.65 0.65 0.7"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true" castshadow="false"/>
    <light pos="1 -1 2" dir="-1 1 -2" directional="true" castshadow="false" diffuse="0.3 0.3 0.3"/>
    <geom name="floor" type="plane" size="10 10 0.1" material="grid" contype="1" conaffinity="1"/>
    <body name="torso" pos="0 0 {hip_z0}">
      <freejoint name="root"/>
      <site name="imu" pos="0 0 0.08" size="0.005"/>
      <geom name="pelvis" type="box" pos="0 0 0.02" size="0.04 0.07 0.02" mass="0.4"/>
      <geom name="chest" type="box" pos="0 0 0.11" size="0.045 0.075 0.065" mass="1.0"
            rgba="0.8 0.3 0.3 1"/>
      <body name="head" pos="0 0 0.185">
        <joint name="neck_yaw" axis="0 0 1" range="-1.5 1.5"/>
        <joint name="neck_pitch" axis="0 1 0" range="-0.7 0.7"/>
        <geom type="sphere" pos="0 0 0.045" size="0.04" mass="0.2"/>
      </body>{_arm("l", 0.09)}{_arm("r", -0.09)}{_leg("l", c.hip_width, c)}{_leg("r", -c.hip_width, c)}
    </body>
  </worldbody>
  <actuator>
{actuators}
  </actuator>
</mujoco>
"""


def load_model(c: RobotConfig = RobotConfig()) -> mujoco.MjModel:
    """Compile the robot. Joint `JOINT_NAMES[i]` is driven by actuator i."""
    return mujoco.MjModel.from_xml_string(build_mjcf(c))


def joint_qpos_indices(model: mujoco.MjModel) -> np.ndarray:
    """qpos addresses of the 20 joints, in `JOINT_NAMES` order."""
    return np.array([model.jnt_qposadr[model.joint(n).id] for n in JOINT_NAMES])


def joint_dof_indices(model: mujoco.MjModel) -> np.ndarray:
    """qvel addresses of the 20 joints, in `JOINT_NAMES` order."""
    return np.array([model.jnt_dofadr[model.joint(n).id] for n in JOINT_NAMES])
