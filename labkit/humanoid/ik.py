"""Closed-form inverse kinematics of a 6-joint leg (Kajita et al., *Introduction to Humanoid Robotics*, 2.5).

Leg chain from the pelvis: hip yaw (z) -> hip roll (x) -> hip pitch (y) -> knee pitch (y) ->
ankle pitch (y) -> ankle roll (x). The hip axes meet at the hip point and the ankle axes at the
ankle point, so the ankle position fixes the knee and ankle angles, and the remaining hip rotation
is read off a rotation matrix.
"""

from __future__ import annotations

import numpy as np


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def leg_ik(
    hip_pos: np.ndarray, body_rot: np.ndarray, ankle_pos: np.ndarray, foot_rot: np.ndarray, thigh: float, shank: float
) -> np.ndarray:
    """Joint angles [hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll] (rad).

    hip_pos: world position of the hip point (3,); body_rot: pelvis orientation (3, 3);
    ankle_pos: world position of the ankle point (3,); foot_rot: foot orientation (3, 3).
    An out-of-reach target gets a straight knee (the closest pose) rather than NaNs.
    """
    # Hip seen from the ankle, in the foot frame.
    r = foot_rot.T @ (hip_pos - ankle_pos)
    dist = np.linalg.norm(r)
    cos_knee = (dist**2 - thigh**2 - shank**2) / (2 * thigh * shank)
    knee = np.arccos(np.clip(cos_knee, -1.0, 1.0))
    # Angle at the ankle between the shank and the ankle-to-hip line (law of sines).
    alpha = np.arcsin(np.clip(thigh / dist * np.sin(np.pi - knee), -1.0, 1.0))
    ankle_roll = np.arctan2(r[1], r[2])
    # Keep the roll in (-pi/2, pi/2]: a hip below the ankle is the same line, flipped.
    if ankle_roll > np.pi / 2:
        ankle_roll -= np.pi
    elif ankle_roll < -np.pi / 2:
        ankle_roll += np.pi
    ankle_pitch = -np.arctan2(r[0], np.sign(r[2]) * np.hypot(r[1], r[2])) - alpha
    # What remains for the hip: R_body^T R_foot R_x(-roll) R_y(-(knee + ankle pitch)).
    rem = body_rot.T @ foot_rot @ rot_x(-ankle_roll) @ rot_y(-knee - ankle_pitch)
    hip_yaw = np.arctan2(-rem[0, 1], rem[1, 1])
    hip_roll = np.arctan2(rem[2, 1], -rem[0, 1] * np.sin(hip_yaw) + rem[1, 1] * np.cos(hip_yaw))
    hip_pitch = np.arctan2(-rem[2, 0], rem[2, 2])
    return np.array([hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll])


def leg_fk(
    hip_pos: np.ndarray, body_rot: np.ndarray, q: np.ndarray, thigh: float, shank: float
) -> tuple[np.ndarray, np.ndarray]:
    """Ankle position and foot orientation for leg angles q (the inverse of :func:`leg_ik`)."""
    r_thigh = body_rot @ rot_z(q[0]) @ rot_x(q[1]) @ rot_y(q[2])
    knee_pos = hip_pos + r_thigh @ np.array([0, 0, -thigh])
    r_shank = r_thigh @ rot_y(q[3])
    ankle_pos = knee_pos + r_shank @ np.array([0, 0, -shank])
    return ankle_pos, r_shank @ rot_y(q[4]) @ rot_x(q[5])
