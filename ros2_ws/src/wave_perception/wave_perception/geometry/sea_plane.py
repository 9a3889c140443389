"""Where pixel rays of a camera over the sea meet the mean water plane, and back.

Shared by the wave-line detector, the tracker, their evaluation and the motion reference.
The camera attitude is (roll, pitch) with the conventions of the horizon message
(``horizon_imu.horizon.attitude_from_line``): pitch positive = optical axis above the horizontal,
roll positive = the camera's right side down. A pixel ray r = ((u-cx)/fx, (v-cy)/fy, 1) in the
optical frame (x right, y down, z forward) is rotated into a levelled REP-103 frame L (x forward
horizontal, y left, z up, origin at the camera): D = Ry(-pitch) Rx(roll) M r with M = optical->FLU
axes. The depression below the horizon is delta = atan2(-Dz, hypot(Dx, Dy)); a ray with delta > 0
meets the mean water plane (at z = -h, h = camera_height + heave) at horizontal range
h / tan(delta) and bearing atan2(Dy, Dx) (0 = ahead, positive to port). Exact, no small-angle
approximation: with a horizon line the attitude comes from that line (``attitude_from_horizon``),
so delta is the exact angle of the ray below the imaged horizon and the boat's pitch and roll
cancel. The dip of the visible horizon (acos(R/(R+h)), 0.045 deg at h = 2 m) is neglected, as in
the horizon module. base_link is taken aligned with the camera (no yaw offset; ranges are from
the camera). Image coordinates: rectified left image, u right, v down, px.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

# optical (x right, y down, z forward) -> FLU (x forward, y left, z up)
_M_OPT_TO_FLU = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


# --------------------------------------------------------------------------- camera geometry
@dataclass(frozen=True)
class CameraModel:
    """Rectified left camera over the sea.

    fx, fy, cx, cy: px (pinhole of the rectified image).  baseline: m, stereo baseline.
    camera_height: m, optical centre above the mean water plane.
    nominal_roll, nominal_pitch: rad, the camera's attitude on a calm sea (used when neither a
    horizon nor an IMU attitude is given; conventions in the module docstring).
    disparity_axis: 'u' for a horizontal rig (Z = fx*B/d), 'v' for a vertical rig (Z = fy*B/d).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    baseline: float
    camera_height: float
    nominal_roll: float = 0.0
    nominal_pitch: float = 0.0
    disparity_axis: str = 'u'

    def __post_init__(self) -> None:
        for name in ('fx', 'fy', 'cx', 'cy', 'baseline', 'camera_height', 'nominal_roll', 'nominal_pitch'):
            val = getattr(self, name)
            if not isinstance(val, (int, float, np.floating, np.integer)) or not math.isfinite(val):
                raise ValueError(f'camera: {name} must be a finite number, got {val!r}')
        for name in ('fx', 'fy', 'baseline', 'camera_height'):
            if getattr(self, name) <= 0:
                raise ValueError(f'camera: {name} must be > 0, got {getattr(self, name)}')
        if self.disparity_axis not in ('u', 'v'):
            raise ValueError(f"camera: disparity_axis must be 'u' or 'v', got {self.disparity_axis!r}")

    @property
    def disparity_focal(self) -> float:
        """px, focal length along the disparity axis."""
        return self.fx if self.disparity_axis == 'u' else self.fy


def camera_rotation(roll: float, pitch: float) -> np.ndarray:
    """3x3 rotation taking optical-frame vectors into the levelled FLU frame (x fwd, y left, z up).

    roll: rad, positive = camera's right side down; pitch: rad, positive = optical axis up.
    """
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, -sp], [0.0, 1.0, 0.0], [sp, 0.0, cp]])  # Ry(-pitch): nose up
    return ry @ rx @ _M_OPT_TO_FLU


def attitude_from_horizon(slope: float, intercept: float, camera: CameraModel) -> tuple[float, float]:
    """Exact (roll, pitch) in rad of the camera whose sea horizon is v = slope*u + intercept (px)."""
    if not (math.isfinite(slope) and math.isfinite(intercept)):
        raise ValueError(f'horizon: slope and intercept must be finite, got ({slope}, {intercept})')
    v_c = slope * camera.cx + intercept
    roll = math.atan2(-slope * camera.fx, camera.fy)
    pitch = math.atan2(v_c - camera.cy, math.hypot(slope * camera.fx, camera.fy))
    return roll, pitch


def horizon_from_attitude(roll: float, pitch: float, camera: CameraModel) -> tuple[float, float]:
    """Exact horizon line (slope dv/du, intercept px at u = 0) of a camera with this attitude (rad)."""
    if not abs(roll) < math.pi / 2:
        raise ValueError(f'attitude: |roll| must be < 90 deg, got {math.degrees(roll)} deg')
    nx = -math.sin(roll) * math.cos(pitch)
    ny = -math.cos(roll) * math.cos(pitch)
    nz = math.sin(pitch)
    slope = -(camera.fy / ny) * nx / camera.fx
    intercept = camera.cy - (camera.fy / ny) * (nx * (-camera.cx) / camera.fx + nz)
    return slope, intercept


def _level_rays(u, v, camera: CameraModel, roll: float, pitch: float) -> np.ndarray:
    """Pixel rays (optical z component 1) rotated into the levelled frame, shape (..., 3)."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    r = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones_like(u)], -1)
    return r @ camera_rotation(roll, pitch).T


def sea_point(u, v, camera: CameraModel, roll: float, pitch: float, heave: float = 0.0):
    """Where pixel rays meet the mean water plane.

    u, v: px (scalars or arrays); roll, pitch: rad (camera attitude, module conventions);
    heave: m, camera displacement above its calm-sea height (positive up).
    Returns (range m, bearing rad, depression rad): horizontal range from the camera
    = h / tan(depression), h = camera_height + heave; bearing in base_link (0 ahead, + port);
    depression below the horizontal (positive below).  range is NaN where the ray does not go
    down (at or above the horizon).
    """
    d = _level_rays(u, v, camera, roll, pitch)
    horiz = np.hypot(d[..., 0], d[..., 1])
    depression = np.arctan2(-d[..., 2], horiz)
    h = camera.camera_height + heave
    with np.errstate(divide='ignore', invalid='ignore'):
        rng = np.where(depression > 0, h / np.tan(depression), np.nan)
    bearing = np.arctan2(d[..., 1], d[..., 0])
    return rng, bearing, depression


def project_sea_point(x, y, camera: CameraModel, roll: float, pitch: float, heave: float = 0.0, z=0.0):
    """Pixel (u, v) of a point (x fwd, y left, z up; m, levelled frame, origin under the camera
    on the mean water plane) seen by the camera at height camera_height + heave. NaN behind."""
    p = np.stack(
        np.broadcast_arrays(
            np.asarray(x, float), np.asarray(y, float), np.asarray(z, float) - (camera.camera_height + heave)
        ),
        -1,
    )
    o = p @ camera_rotation(roll, pitch)  # = R^T p for each row
    with np.errstate(divide='ignore', invalid='ignore'):
        zz = np.where(o[..., 2] > 0, o[..., 2], np.nan)
        return camera.cx + camera.fx * o[..., 0] / zz, camera.cy + camera.fy * o[..., 1] / zz


def range_from_disparity(u, v, d, camera: CameraModel, roll: float, pitch: float):
    """Horizontal range (m) and bearing (rad) of pixels with disparity d (px) in base_link.

    Z = f*B/d along the optical axis, the 3-D point is Z * ((u-cx)/fx, (v-cy)/fy, 1); its
    horizontal distance in the levelled frame is the range.  NaN where d <= 0 or NaN.
    """
    d = np.asarray(d, dtype=np.float64)
    with np.errstate(divide='ignore', invalid='ignore'):
        z = np.where(d > 0, camera.disparity_focal * camera.baseline / d, np.nan)
    p = _level_rays(u, v, camera, roll, pitch) * z[..., None]
    return np.hypot(p[..., 0], p[..., 1]), np.arctan2(p[..., 1], p[..., 0])


# --------------------------------------------------------------------------- the sea plane in a disparity map
def _grid(shape: tuple[int, int], step: int, v_from: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Pixel centres (u, v) of every step-th pixel from row v_from down."""
    h, w = shape
    v0 = int(min(max(math.ceil(v_from), 0), h))
    vv, uu = np.mgrid[v0:h:step, 0:w:step]
    return uu.ravel().astype(np.float64), vv.ravel().astype(np.float64)


def camera_height_from_disparity(
    disparity: np.ndarray,
    camera: CameraModel,
    roll: float,
    pitch: float,
    step: int = 4,
    min_disparity_px: float = 1.0,
) -> float:
    """m, the height above the mean water plane that the frame's disparity puts the camera at; NaN if
    fewer than 100 water pixels.

    On the plane z = -h of the levelled frame a pixel ray D (optical z component 1) meets the water at
    depth Z = -h / D_z, so d = -f B D_z / h and each valid pixel below the horizon gives
    h = -f B D_z / d. The median over every step-th pixel: waves put the visible water a little above
    the mean plane (its troughs are hidden), and a crest pixel reads low.
    """
    d = np.asarray(disparity, np.float64)
    u, v = _grid(d.shape, step)
    dz = _level_rays(u, v, camera, roll, pitch)[:, 2]
    dv = d[v.astype(int), u.astype(int)]
    ok = np.isfinite(dv) & (dv >= min_disparity_px) & (dz < -1e-3)
    if ok.sum() < 100:
        return math.nan
    return float(np.median(-camera.disparity_focal * camera.baseline * dz[ok] / dv[ok]))


def fit_sea_plane_disparity(
    disparity: np.ndarray, step: int = 6, max_disparity_px: float = math.inf, iterations: int = 4
) -> tuple[float, float, float] | None:
    """(a, b, c) px of d = a u + b v + c, the disparity of the sea plane fitted robustly to a map's
    valid pixels below max_disparity_px; None if fewer than 100 of them.

    A plane's disparity is affine in the pixel: d = -(f B / h) n . K^-1 (u, v, 1), n its up normal
    in the optical frame. Least squares, then each iteration keeps the pixels within 2.5 robust
    sigmas of the fit (crests stand above it, mismatches anywhere).
    """
    d = np.asarray(disparity, np.float64)
    u, v = _grid(d.shape, step)
    dv = d[v.astype(int), u.astype(int)]
    ok = np.isfinite(dv) & (dv > 0) & (dv < max_disparity_px)
    if ok.sum() < 100:
        return None
    a_mat = np.stack([u[ok], v[ok], np.ones(int(ok.sum()))], 1)
    y = dv[ok]
    keep = np.ones(y.size, bool)
    coef = np.zeros(3)
    for _ in range(max(1, iterations)):
        if keep.sum() < 100:
            return None
        a_k = a_mat[keep]
        coef = np.linalg.solve(a_k.T @ a_k, a_k.T @ y[keep])  # 3 unknowns: the normal equations
        res = y - a_mat @ coef
        sigma = 1.4826 * float(np.median(np.abs(res[keep]))) + 1e-6
        keep = np.abs(res) <= 2.5 * sigma
    return float(coef[0]), float(coef[1]), float(coef[2])


#: m, the camera height assumed until the sea plane has given one (wave_lines' camera_height 0)
DEFAULT_CAMERA_HEIGHT_M = 0.5


class CameraHeightFilter:
    """The camera's height above mean water, from every frame's estimate: the median of the last
    ``window`` finite ones (m); a slow drift (load, fuel) follows, heave averages out."""

    def __init__(self, window: int = 50) -> None:
        if window < 1:
            raise ValueError(f'camera height window must be >= 1 frame, got {window}')
        self._values: deque[float] = deque(maxlen=int(window))

    def add(self, height_m: float) -> None:
        if math.isfinite(height_m) and height_m > 0:
            self._values.append(float(height_m))

    @property
    def value(self) -> float:
        """m, NaN before the first finite estimate."""
        return float(np.median(self._values)) if self._values else math.nan
