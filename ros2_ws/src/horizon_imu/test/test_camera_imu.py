"""Camera-IMU alignment on scripted boat motion with known mounting and clock offset."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from horizon_imu.camera_imu import align


def _scene(mount_roll_deg, mount_pitch_deg, clock_offset_s, noise_deg=0.05, outliers=0.1, seed=0, duration=30.0):
    """Boat motion (sum of sines), IMU body = boat; camera body = boat rotated by the mounting."""
    rng = np.random.default_rng(seed)

    def boat(t):
        roll = np.radians(3.0) * np.sin(2 * np.pi * t / 3.1 + 0.3) + np.radians(1.0) * np.sin(2 * np.pi * t / 1.7)
        pitch = np.radians(2.0) * np.sin(2 * np.pi * t / 2.3 + 1.0) + np.radians(0.7) * np.sin(2 * np.pi * t / 1.3)
        yaw = 0.4 + 0.02 * t
        return Rotation.from_euler('ZYX', np.stack([yaw, pitch, roll], -1))

    mount = Rotation.from_euler('ZYX', [0.0, math.radians(mount_pitch_deg), math.radians(mount_roll_deg)])
    t_imu = np.arange(0, duration, 1 / 50)
    q_imu = boat(t_imu).as_quat()  # IMU stamps on its own clock
    t_cam = np.arange(0.5, duration - 0.5, 1 / 10)
    r_cam = boat(t_cam + clock_offset_s) * mount  # the same instant, seen by the camera
    up = r_cam.inv().apply([0, 0, 1])
    roll = np.arctan2(up[:, 1], up[:, 2]) + np.radians(noise_deg) * rng.standard_normal(len(t_cam))
    pitch_down = np.arcsin(-up[:, 0]) + np.radians(noise_deg) * rng.standard_normal(len(t_cam))
    bad = rng.random(len(t_cam)) < outliers  # the detector locked onto a wrong edge
    pitch_down[bad] += np.radians(rng.uniform(1, 4, bad.sum()))
    return t_cam, roll, -pitch_down, t_imu, q_imu


@pytest.mark.parametrize('mount_roll,mount_pitch,offset', [(1.0, 9.5, 0.08), (-2.0, 4.0, -0.15), (0.0, 0.0, 0.0)])
def test_recovers_mounting_and_clock_offset(mount_roll, mount_pitch, offset):
    result = align(*_scene(mount_roll, mount_pitch, offset))
    assert math.degrees(result.roll_offset) == pytest.approx(mount_roll, abs=0.05)
    assert math.degrees(result.pitch_offset) == pytest.approx(mount_pitch, abs=0.05)
    assert result.time_offset == pytest.approx(offset, abs=0.005)
    assert result.n_rejected > 0  # the scripted outliers were found


def test_outliers_would_bias_a_plain_fit():
    """Without the rejection the wrong-edge frames pull the pitch by more than the 0.2 deg target."""
    from scipy.spatial.transform import Slerp

    from horizon_imu.camera_imu import camera_up_from_horizon, fit_mounting

    t_cam, roll, pitch, t_imu, q = _scene(1.0, 9.5, 0.08, outliers=0.2)
    up_imu = Slerp(t_imu, Rotation.from_quat(q))(t_cam + 0.08).inv().apply([0, 0, 1])
    up_cam = camera_up_from_horizon(roll, pitch)
    plain, _, kept_plain = fit_mounting(up_cam, up_imu, reject_sigma=np.inf)
    robust, _, kept = fit_mounting(up_cam, up_imu)
    assert kept_plain.all() and not kept.all()
    assert abs(math.degrees(plain.as_euler('ZYX')[1]) - 9.5) > 0.2
    assert math.degrees(robust.as_euler('ZYX')[1]) == pytest.approx(9.5, abs=0.05)


def test_bad_input():
    t_cam, roll, pitch, t_imu, q = _scene(0, 0, 0)
    with pytest.raises(ValueError, match='at least 20 frames'):
        align(t_cam[:5], roll[:5], pitch[:5], t_imu, q)
    with pytest.raises(ValueError, match='increase'):
        align(t_cam[::-1], roll, pitch, t_imu, q)
    with pytest.raises(ValueError, match='overlap'):
        align(t_cam + 1000.0, roll, pitch, t_imu, q)
