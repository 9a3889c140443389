"""Camera-IMU alignment from the sea horizon: mounting roll/pitch and clock offset.

The horizon gives the camera's tilt against gravity in every frame; the IMU gives its own.
Both see the same boat motion, so

1. the clock offset is the lag that best lines up the two roll (and pitch) signals: both are
   low-passed (the camera rate's Nyquist limit is shared), the IMU signal is interpolated at
   the camera stamps shifted by each candidate lag, and the normalised correlation of the
   detrended signals is maximised (grid, then parabolic refinement);
2. the mounting rotation R_imu_cam is the least-squares rotation between the two "up"
   vectors (world +z in each body frame), u_cam = R_imu_cam^T u_imu, over all frames at
   that lag (Wahba's problem, solved by SVD). Its roll and pitch are reported.

Frames and conventions: the IMU body and the camera body are REP-103 FLU frames (the camera
body has x along the optical axis, y left, z up: the optical frame rotated so). Angles are
ZYX Euler, roll positive = right side down, pitch positive = nose (optical axis) down. The
horizon message's pitch (positive = optical axis above the horizon) is the negative of that.
Stamps: camera stamps as published; IMU stamps on the IMU's clock, so that
``t_imu = t_camera + time_offset``. Measured accuracy: docs/horizon_imu.md#camera-imu-alignment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt
from scipy.spatial.transform import Rotation

from wave_perception.geometry.attitude import camera_up_from_horizon, imu_up_from_quaternions, rpy_from_up


@dataclass(frozen=True)
class AlignmentResult:
    """What the alignment found, and how well the model then fits."""

    roll_offset: float  # rad, roll of the camera body in the IMU body frame
    pitch_offset: float  # rad, pitch of the camera body in the IMU body frame (positive = looks down)
    yaw_offset: float  # rad, weakly observable (only through the boat's tilting); not a calibration
    time_offset: float  # s, IMU clock minus camera clock
    correlation: float  # normalised correlation at the best lag, in [-1, 1]
    residual_rms: float  # rad, angle between measured and predicted camera up vectors after the fit
    n_frames: int  # horizon frames used in the final fit
    n_rejected: int = 0  # horizon frames rejected as outliers

    def to_json(self) -> dict:
        return {
            'roll_offset_deg': math.degrees(self.roll_offset),
            'pitch_offset_deg': math.degrees(self.pitch_offset),
            'time_offset_s': self.time_offset,
            'yaw_offset_deg': math.degrees(self.yaw_offset),
            'correlation': self.correlation,
            'residual_rms_deg': math.degrees(self.residual_rms),
            'n_frames': self.n_frames,
            'n_rejected': self.n_rejected,
        }


def _lowpass(x: np.ndarray, rate_hz: float, cutoff_hz: float) -> np.ndarray:
    if cutoff_hz >= 0.45 * rate_hz or len(x) < 16:
        return x
    sos = butter(2, cutoff_hz, fs=rate_hz, output='sos')
    return sosfiltfilt(sos, x, axis=0)


def _tilt_signals(up: np.ndarray) -> np.ndarray:
    """Two tilt components (rad) of up vectors: roll and pitch, (N, 2)."""
    return np.stack(rpy_from_up(up), axis=-1)


def estimate_time_offset(
    t_cam: np.ndarray,
    up_cam: np.ndarray,
    t_imu: np.ndarray,
    up_imu: np.ndarray,
    max_offset_s: float = 0.5,
    step_s: float = 0.002,
    cutoff_hz: float | None = None,
) -> tuple[float, float]:
    """(lag, correlation): t_imu = t_cam + lag maximises the tilt-signal correlation."""
    rate_cam = 1.0 / float(np.median(np.diff(t_cam)))
    rate_imu = 1.0 / float(np.median(np.diff(t_imu)))
    cutoff = cutoff_hz or 0.4 * rate_cam
    cam = _lowpass(_tilt_signals(up_cam), rate_cam, cutoff)
    imu = _lowpass(_tilt_signals(up_imu), rate_imu, cutoff)
    lags = np.arange(-max_offset_s, max_offset_s + step_s / 2, step_s)
    scores = np.full(len(lags), -np.inf)
    for k, lag in enumerate(lags):
        t = t_cam + lag
        inside = (t >= t_imu[0]) & (t <= t_imu[-1])
        if inside.sum() < 10:
            continue
        a = cam[inside] - cam[inside].mean(axis=0)
        b = np.stack([np.interp(t[inside], t_imu, imu[:, j]) for j in range(2)], axis=-1)
        b -= b.mean(axis=0)
        scores[k] = float((a * b).sum() / math.sqrt((a * a).sum() * (b * b).sum() + 1e-30))
    best = int(np.argmax(scores))
    if not np.isfinite(scores[best]):
        raise ValueError('camera and IMU recordings do not overlap in time')
    lag = float(lags[best])
    if 0 < best < len(lags) - 1 and np.isfinite(scores[best - 1]) and np.isfinite(scores[best + 1]):
        y0, y1, y2 = scores[best - 1], scores[best], scores[best + 1]
        denom = y0 - 2 * y1 + y2
        if denom < 0:
            lag += 0.5 * step_s * (y0 - y2) / denom
    return lag, float(scores[best])


def fit_mounting(
    up_cam: np.ndarray, up_imu: np.ndarray, reject_sigma: float = 3.0, iterations: int = 4
) -> tuple[Rotation, float, np.ndarray]:
    """R_imu_cam minimising sum |u_cam - R^T u_imu|^2 (SVD), with outlier frames rejected.

    A horizon detector occasionally locks onto a wrong edge; such frames are dropped when
    their angle residual exceeds ``reject_sigma`` robust sigmas (1.4826 MAD, at least 0.05
    deg) and the fit is repeated. Returns (rotation, rms residual of the kept frames in rad,
    kept mask).
    """
    keep = np.ones(len(up_cam), bool)
    for _ in range(iterations):
        # u_imu = R u_cam: Kabsch with a = u_imu, b = u_cam
        rot, _ = Rotation.align_vectors(up_imu[keep], up_cam[keep])
        pred = rot.inv().apply(up_imu)
        angle = np.arccos(np.clip(np.einsum('ij,ij->i', pred, up_cam), -1.0, 1.0))
        sigma = max(1.4826 * float(np.median(np.abs(angle[keep] - np.median(angle[keep])))), math.radians(0.05))
        new_keep = angle <= np.median(angle[keep]) + reject_sigma * sigma
        if new_keep.sum() < 10 or np.array_equal(new_keep, keep):
            break
        keep = new_keep
    return rot, float(np.sqrt(np.mean(angle[keep] ** 2))), keep


def align(
    t_cam: np.ndarray,
    horizon_roll: np.ndarray,
    horizon_pitch: np.ndarray,
    t_imu: np.ndarray,
    imu_quat_xyzw: np.ndarray,
    max_offset_s: float = 0.5,
) -> AlignmentResult:
    """Full alignment from horizon attitudes (HorizonLine convention) and IMU orientations."""
    t_cam, t_imu = np.asarray(t_cam, float), np.asarray(t_imu, float)
    if len(t_cam) < 20:
        raise ValueError(f'need at least 20 frames with a valid horizon, got {len(t_cam)}')
    if len(t_imu) < 20:
        raise ValueError(f'need at least 20 IMU samples, got {len(t_imu)}')
    if np.any(np.diff(t_cam) <= 0) or np.any(np.diff(t_imu) <= 0):
        raise ValueError('camera and IMU stamps must increase')
    up_cam = camera_up_from_horizon(horizon_roll, horizon_pitch)
    up_imu = imu_up_from_quaternions(imu_quat_xyzw)
    from scipy.spatial.transform import Slerp

    slerp = Slerp(t_imu, Rotation.from_quat(imu_quat_xyzw))
    frames = np.ones(len(t_cam), bool)
    # lag and mounting depend on each other only through the outlier frames: alternate twice
    for _ in range(2):
        lag, corr = estimate_time_offset(t_cam[frames], up_cam[frames], t_imu, up_imu, max_offset_s)
        t = t_cam + lag
        inside = (t >= t_imu[0]) & (t <= t_imu[-1])
        up_imu_at = slerp(t[inside]).inv().apply([0.0, 0.0, 1.0])
        rot, rms, keep = fit_mounting(up_cam[inside], up_imu_at)
        frames = np.zeros(len(t_cam), bool)
        frames[np.flatnonzero(inside)[keep]] = True
    yaw, pitch, roll = rot.as_euler('ZYX')
    return AlignmentResult(float(roll), float(pitch), float(yaw), lag, corr, rms, int(keep.sum()), int((~keep).sum()))
