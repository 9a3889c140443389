"""Tilt of a body against gravity, in the forms the horizon, the IMU and the cameras give it.

Conventions: bodies are REP-103 FLU frames; roll positive = right side down, pitch positive =
nose down (REP-103) unless a function says "pitch_up" (the horizon message's convention:
positive = optical axis above the horizon). The camera body has x along the optical axis.
The "up vector" of a body is world +z expressed in that body (unit, (N, 3)).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def up_from_rpy(roll, pitch) -> np.ndarray:
    """Up vectors of bodies with REP-103 roll and pitch (rad)."""
    roll, pitch = np.asarray(roll, float), np.asarray(pitch, float)
    return np.stack([-np.sin(pitch), np.sin(roll) * np.cos(pitch), np.cos(roll) * np.cos(pitch)], axis=-1)


def rpy_from_up(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(roll, pitch) REP-103 of up vectors (inverse of :func:`up_from_rpy`)."""
    up = np.asarray(up, float)
    return np.arctan2(up[..., 1], up[..., 2]), np.arcsin(np.clip(-up[..., 0], -1.0, 1.0))


def camera_up_from_horizon(roll, pitch_up) -> np.ndarray:
    """Up vectors of the camera body from HorizonLine roll and pitch (pitch positive = looking up)."""
    return up_from_rpy(roll, -np.asarray(pitch_up, float))


def imu_up_from_quaternions(quat_xyzw) -> np.ndarray:
    """Up vectors of the IMU body from sensor_msgs/Imu orientations (ENU/FLU, x y z w)."""
    return Rotation.from_quat(np.asarray(quat_xyzw, float)).inv().apply([0.0, 0.0, 1.0])


def camera_attitude_from_imu(quat_xyzw, mount_roll: float, mount_pitch: float) -> tuple[float, float]:
    """Camera (roll, pitch_up) in the horizon convention from one IMU orientation (ENU/FLU).

    mount_roll, mount_pitch: rad, the camera body in the IMU body (R_imu_cam = Ry(pitch) Rx(roll),
    REP-103; what ``./wave calibrate camera-imu`` writes as camera_imu_roll/pitch_offset).
    """
    r_imu_cam = Rotation.from_euler('ZYX', [0.0, mount_pitch, mount_roll])
    up_cam = r_imu_cam.inv().apply(imu_up_from_quaternions(quat_xyzw))
    roll, pitch_down = rpy_from_up(up_cam)
    return float(roll), float(-pitch_down)
