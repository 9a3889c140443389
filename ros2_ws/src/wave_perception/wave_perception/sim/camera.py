"""Stereo rig geometry for the simulator: rectified pinhole pair, CameraInfo matrices, frames, horizon.

Frames (REP-103):
- world: x, y horizontal, z up, z = 0 mean water level (the simulator's inertial frame).
- base_link: boat frame, x forward, y left, z up; origin at the hull centre on the waterline.
  Attitude R_world_base = Rz(yaw) Ry(pitch) Rx(roll) (roll > 0: starboard (right) side
  down; pitch > 0: bow down; yaw > 0: counter-clockwise seen from above).
- camera optical frame (*_optical): z forward along the optical axis, x right, y down.
Images: u right, v down, pixels, origin at the centre of the top-left pixel.

Rig: both cameras are rectified (identical K and orientation, R = identity). The primary
camera publishes as "left". Its partner is offset by the baseline B along
- horizontal rig: +x_optical (the right camera, to the right of the left one);
  right P = [fx 0 cx -fx*B; 0 fy cy 0; 0 0 1 0] as sensor_msgs/CameraInfo wants;
  disparity d = u_left - u_right = fx B / Z.
- vertical rig: +y_optical, i.e. the second camera is BELOW the primary (upper) camera;
  second P = [fx 0 cx 0; 0 fy cy -fy*B; 0 0 1 0]; a point appears HIGHER in the lower image,
  d = v_upper - v_lower = fy B / Z. To feed a horizontal matcher, rotate both images 90 deg
  counter-clockwise (cv2.ROTATE_90_COUNTERCLOCKWISE: new u = old v); then the upper image is
  the matcher's left image and the disparity is positive.
camera_height is the height of the rig centre (midpoint of the baseline) above the mean
water when the boat is level at zero heave, as in seed 001 ("the center of the stereo
system was located ~20 cm above the average water surface").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

RESOLUTIONS = {(640, 360), (1280, 720), (1920, 1080)}

# Optical axes expressed in base_link for a level, forward-looking camera:
# x_opt = -y_base (right), y_opt = -z_base (down), z_opt = +x_base (forward).
R_BASE_OPTICAL_LEVEL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], float)


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], float)


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], float)


def attitude_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R_world_base for REP-103 Euler angles (rad): Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


@dataclass(frozen=True)
class StereoRig:
    """Rectified stereo pair mounted on the boat.

    width, height: px; focal_px: fx = fy (px); baseline_m: m (> 0); baseline: 'horizontal' or
    'vertical' (see module docstring); mount_pitch_rad: depression of the optical axis below
    the boat's deck plane (rad, > 0 looks down); camera_height: rig centre above the
    waterline in base_link (m); mount_x: rig centre ahead of base_link origin (m).
    """

    width: int = 640
    height: int = 360
    focal_px: float = 440.0
    baseline_m: float = 0.12
    baseline: str = 'horizontal'
    mount_pitch_rad: float = math.radians(8.0)
    camera_height: float = 0.2
    mount_x: float = 0.5
    frame_left: str = 'stereo_left_optical'
    frame_right: str = 'stereo_right_optical'
    _K: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.baseline not in ('horizontal', 'vertical'):
            raise ValueError(f"baseline must be 'horizontal' or 'vertical', got {self.baseline!r}")
        if not (self.baseline_m > 0 and math.isfinite(self.baseline_m)):
            raise ValueError(f'baseline_length must be > 0 m, got {self.baseline_m!r}')
        if self.width < 64 or self.height < 48:
            raise ValueError(f'resolution {self.width}x{self.height} too small (need at least 64x48)')
        if not (self.focal_px > 0 and math.isfinite(self.focal_px)):
            raise ValueError(f'focal_px must be > 0, got {self.focal_px!r}')
        cx, cy = (self.width - 1) / 2.0, (self.height - 1) / 2.0
        object.__setattr__(self, '_K', np.array([[self.focal_px, 0, cx], [0, self.focal_px, cy], [0, 0, 1.0]]))

    # ------------------------------------------------------------- intrinsics
    @property
    def K(self) -> np.ndarray:
        """3x3 intrinsic matrix (same for both rectified cameras)."""
        return self._K.copy()

    @property
    def R(self) -> np.ndarray:
        """Rectification rotation: identity (the simulator renders rectified images)."""
        return np.eye(3)

    @property
    def P_left(self) -> np.ndarray:
        """3x4 projection matrix of the primary (left / upper) camera."""
        return np.hstack([self._K, np.zeros((3, 1))])

    @property
    def P_right(self) -> np.ndarray:
        """3x4 projection of the second camera: Tx = -fx B (horizontal) or P[1,3] = -fy B (vertical, below)."""
        p = self.P_left
        if self.baseline == 'horizontal':
            p[0, 3] = -self.focal_px * self.baseline_m
        else:
            p[1, 3] = -self.focal_px * self.baseline_m
        return p

    def camera_info(self, which: str) -> dict:
        """Fields of sensor_msgs/CameraInfo for 'left' or 'right' (lists in row-major order)."""
        if which not in ('left', 'right'):
            raise ValueError(f"camera must be 'left' or 'right', got {which!r}")
        p = self.P_left if which == 'left' else self.P_right
        return {
            'width': self.width,
            'height': self.height,
            'distortion_model': 'plumb_bob',
            'd': [0.0] * 5,
            'k': self.K.ravel().tolist(),
            'r': self.R.ravel().tolist(),
            'p': p.ravel().tolist(),
            'frame_id': self.frame_left if which == 'left' else self.frame_right,
        }

    # ------------------------------------------------------------- extrinsics
    @property
    def R_base_optical(self) -> np.ndarray:
        """Rotation taking optical-frame vectors to base_link (same for both cameras)."""
        return rot_y(self.mount_pitch_rad) @ R_BASE_OPTICAL_LEVEL

    @property
    def second_offset_optical(self) -> np.ndarray:
        """Position of the second camera in the primary camera's optical frame (m)."""
        return np.array([self.baseline_m, 0, 0]) if self.baseline == 'horizontal' else np.array([0, self.baseline_m, 0])

    def centres_base(self) -> tuple[np.ndarray, np.ndarray]:
        """Optical centres of the primary and second camera in base_link (m)."""
        mid = np.array([self.mount_x, 0.0, self.camera_height])
        off = self.R_base_optical @ self.second_offset_optical
        return mid - 0.5 * off, mid + 0.5 * off

    def lowest_camera_height(self) -> float:
        """Height (m) of the lower optical centre above the waterline with the boat level."""
        a, b = self.centres_base()
        return float(min(a[2], b[2]))

    def poses_world(self, boat_xyz: np.ndarray, R_world_base: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(C_left, C_right, R_world_optical): world positions of both optical centres and the common rotation."""
        a, b = self.centres_base()
        p = np.asarray(boat_xyz, float)
        return p + R_world_base @ a, p + R_world_base @ b, R_world_base @ self.R_base_optical

    def disparity_of_depth(self, depth: np.ndarray) -> np.ndarray:
        """Disparity (px) f B / Z for depth Z (m) along the optical axis."""
        return self.focal_px * self.baseline_m / np.asarray(depth, float)


def horizon_line(K: np.ndarray, R_world_optical: np.ndarray) -> tuple[float, float]:
    """Exact image of the sea plane's vanishing line: v = slope * u + intercept (px).

    Rays d (optical frame) with zero world-vertical component: (R^T e_z) . K^-1 [u v 1]^T = 0.
    Flat-earth horizon (the curvature dip, sqrt(2 h / R_earth) ~ 0.25 mrad at 0.2 m, is ignored,
    as in the renderer). Raises ValueError if the horizon line is (near) vertical in the image.
    """
    n_cam = R_world_optical.T @ np.array([0.0, 0.0, 1.0])
    line = np.linalg.inv(K).T @ n_cam  # l . [u, v, 1] = 0
    if abs(line[1]) < 1e-9 * max(abs(line[0]), 1e-12):
        raise ValueError('horizon is vertical in the image (camera rolled by 90 deg)')
    return float(-line[0] / line[1]), float(-line[2] / line[1])


def project(
    K: np.ndarray, R_world_optical: np.ndarray, centre: np.ndarray, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project world points (..., 3) into a camera: returns (u px, v px, depth Z m along the optical axis)."""
    pc = (np.asarray(points, float) - centre) @ R_world_optical  # = R^T (p - C) per row
    z = pc[..., 2]
    with np.errstate(divide='ignore', invalid='ignore'):
        u = K[0, 0] * pc[..., 0] / z + K[0, 2]
        v = K[1, 1] * pc[..., 1] / z + K[1, 2]
    return u, v, z


def euler_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) rad of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw
