"""Dense stereo disparity and per-pixel confidence for low-angle sea scenes.

Plain numpy/OpenCV algorithms behind the disparity node (no rclpy here).

Conventions
-----------
* Images: u right, v down, pixels; array index ``[v, u]``.
* Cameras are described the way ``sensor_msgs/CameraInfo`` does it: K (3x3), D (distortion,
  plumb_bob / rational_polynomial), R (3x3 rectification rotation) and P (3x4 projection of the
  rectified camera).
* The *first* camera is the reference: left camera of a horizontal rig, top camera of a vertical
  rig. Disparities, validity, confidence and points are all given in the first camera's rectified
  image / ``*_optical`` frame.
* Horizontal rig: second camera to the right, ``P2[0,3] = -fx*B``, ``d = u1 - u2 = fx*B/Z > 0``.
* Vertical rig: second camera below the first (+y), ``P2[1,3] = -fy*B``, ``d = v1 - v2 = fy*B/Z > 0``.
  Both images are rotated 90 deg counter-clockwise (row v becomes column ``u' = v``), so the top image
  is the matcher's left image with positive disparity; the disparity is rotated back clockwise. The
  clockwise rotation would flip the sign (derivation: docs/stereo.md#vertical-rig-rotation).
* Disparity values follow stereo_msgs/DisparityImage as stereo_image_proc fills it:
  ``d = d_matcher - (c1 - c2)`` (principal-point offset, c = cx or cy), ``Z = f*T/d``,
  ``delta_d = 1/16`` (times the downscale factor), ``max_disparity = min_disparity + disparity_range - 1``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Literal

import cv2
import numpy as np

__all__ = [
    'StereoParams',
    'CameraModel',
    'StereoGeometry',
    'Rectifier',
    'StereoMatcher',
    'StereoResult',
    'is_rectified',
    'rectified_camera_pair',
    'to_mono8',
    'depth_from_disparity',
    'disparity_to_points',
]

_SGBM_MODES = {
    'sgbm': cv2.STEREO_SGBM_MODE_SGBM,
    'hh': cv2.STEREO_SGBM_MODE_HH,
    '3way': cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    'hh4': cv2.STEREO_SGBM_MODE_HH4,
}
DPP = 16  # OpenCV matchers return fixed-point disparities with 4 fractional bits
# Photometric check (StereoMatcher.compute, c_photo): the residual that this disparity
# error (px) explains on the local texture gradient is not held against a pixel (a
# sub-pixel error on strong texture is no mismatch), and the frame's median residual is
# taken as at least PHOTO_FLOOR grey levels (8-bit rounding plus noise; synthetic pairs
# with exact integer shifts have a median of 0).
PHOTO_SUBPIXEL = 0.25  # px of the matching frame
PHOTO_FLOOR = 2.0  # grey levels


# --------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class StereoParams:
    """Matcher and confidence parameters (names follow stereo_image_proc's disparity node).

    Defaults suit 640x360 low-angle sea images with 64 disparities. Disparity-like values
    (min_disparity, disparity_range, lr_tolerance, edge_scale) are in pixels of the
    *full-resolution* rectified image; confidence_window and texture_gradient refer to
    the matching image (reduced by downscale); photometric_tolerance multiplies the
    frame's median photometric residual (grey levels; see ``StereoMatcher.compute``,
    c_photo): the residual that gives a photometric factor of 0.5.
    """

    matcher: Literal['sgbm', 'bm'] = 'sgbm'
    sgbm_mode: Literal['sgbm', 'hh', '3way', 'hh4'] = '3way'  # 3-way: fastest, near-SGBM quality
    min_disparity: int = 0  # px, first disparity searched
    disparity_range: int = 64  # px, number of disparities searched (multiple of 16)
    correlation_window_size: int = 5  # px, block size (odd)
    P1: float = 200.0  # SGBM small-jump penalty (8*channels*block^2)
    P2: float = 800.0  # SGBM large-jump penalty (32*channels*block^2); sea is smooth
    disp12_max_diff: int = 1  # px, matcher-internal left-right check (-1 disables)
    uniqueness_ratio: float = 10.0  # %, best cost must beat the second best by this margin
    speckle_size: int = 100  # px, blobs smaller than this are invalidated (0 disables)
    speckle_range: int = 2  # px, max disparity step inside one blob
    prefilter_size: int = 9  # px, BM normalisation window (odd, 5..255)
    prefilter_cap: int = 31  # grey levels, prefilter clip (1..63)
    texture_threshold: int = 10  # BM only: minimum SAD window texture
    downscale: int = 1  # 1, 2 or 4: match on a reduced image for real time on big frames
    full_width: bool = True  # pad the pair on the left so the first disparity_range columns get matched too
    subpixel_equalize: bool = True  # undo the matcher's pull of sub-pixel values towards integers
    #   (pixel locking; see StereoMatcher._subpixel_shift)
    # confidence
    lr_check: Literal['order', 'warp', 'flipped'] = 'order'  # how LR consistency is checked
    lr_tolerance: float = 1.0  # px, LR disagreement giving an LR factor of 0.5 (warp/flipped)
    texture_gradient: float = 1.5  # grey levels/px, mean |dI/du| for a texture factor of 0.5
    confidence_window: int = 5  # px (matching frame), window of texture / edge statistics
    edge_scale: float = 2.0  # px, local second difference of d giving an edge factor of 0.5
    photometric_tolerance: float = 2.0  # x median residual (grey levels): factor 0.5; 0 = off

    def __post_init__(self) -> None:
        def bad(msg: str) -> None:
            raise ValueError(f'StereoParams: {msg}')

        if self.matcher not in ('sgbm', 'bm'):
            bad(f"matcher must be 'sgbm' or 'bm', got {self.matcher!r}")
        if self.sgbm_mode not in _SGBM_MODES:
            bad(f'sgbm_mode must be one of {sorted(_SGBM_MODES)}, got {self.sgbm_mode!r}')
        if self.downscale not in (1, 2, 4):
            bad(f'downscale must be 1, 2 or 4, got {self.downscale!r}')
        s = self.downscale
        if self.disparity_range <= 0 or self.disparity_range % (16 * s):
            bad(f'disparity_range must be a positive multiple of {16 * s} (16 x downscale), got {self.disparity_range}')
        if self.min_disparity % s:
            bad(f'min_disparity must be a multiple of downscale {s}, got {self.min_disparity}')
        b = self.correlation_window_size
        if b % 2 == 0 or not (1 <= b <= 255):
            bad(f'correlation_window_size must be odd in 1..255, got {b}')
        if self.matcher == 'bm' and b < 5:
            bad(f'correlation_window_size must be >= 5 for the bm matcher, got {b}')
        if not (0 <= self.P1 < self.P2):
            bad(f'need 0 <= P1 < P2, got P1={self.P1}, P2={self.P2}')
        if self.disp12_max_diff < -1:
            bad(f'disp12_max_diff must be >= -1, got {self.disp12_max_diff}')
        if not (0 <= self.uniqueness_ratio <= 100):
            bad(f'uniqueness_ratio must be in 0..100, got {self.uniqueness_ratio}')
        if self.speckle_size < 0 or self.speckle_range < 0:
            bad(f'speckle_size and speckle_range must be >= 0, got {self.speckle_size}, {self.speckle_range}')
        if self.prefilter_size % 2 == 0 or not (5 <= self.prefilter_size <= 255):
            bad(f'prefilter_size must be odd in 5..255, got {self.prefilter_size}')
        if not (1 <= self.prefilter_cap <= 63):
            bad(f'prefilter_cap must be in 1..63, got {self.prefilter_cap}')
        if self.texture_threshold < 0:
            bad(f'texture_threshold must be >= 0, got {self.texture_threshold}')
        if self.lr_check not in ('order', 'warp', 'flipped'):
            bad(f"lr_check must be 'order', 'warp' or 'flipped', got {self.lr_check!r}")
        if not (self.lr_tolerance > 0 and self.texture_gradient > 0 and self.edge_scale > 0):
            bad('lr_tolerance, texture_gradient and edge_scale must be > 0')
        if not (self.photometric_tolerance >= 0):  # also rejects NaN
            bad(f'photometric_tolerance must be >= 0 (0 disables), got {self.photometric_tolerance}')
        w = self.confidence_window
        if w % 2 == 0 or w < 3:
            bad(f'confidence_window must be odd and >= 3, got {w}')

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> StereoParams:
        """Build from ROS-style parameters: the field names above, plus stereo_image_proc's
        ``stereo_algorithm`` (0 = bm, 1 = sgbm) and ``full_dp`` (True = sgbm_mode 'hh',
        False keeps sgbm_mode). Unknown names raise ValueError."""
        known = {f.name for f in fields(cls)}
        kw: dict[str, object] = {}
        for key, val in values.items():
            if key == 'stereo_algorithm':
                if val not in (0, 1):
                    raise ValueError(f'StereoParams: stereo_algorithm must be 0 (bm) or 1 (sgbm), got {val!r}')
                kw['matcher'] = 'bm' if val == 0 else 'sgbm'
            elif key == 'full_dp':
                if bool(val):
                    kw['sgbm_mode'] = 'hh'
            elif key in known:
                kw[key] = val
            else:
                raise ValueError(f'StereoParams: unknown parameter {key!r}')
        return cls(**kw)  # type: ignore[arg-type]

    @property
    def max_disparity(self) -> int:
        """Largest disparity searched (px), as stereo_image_proc reports it."""
        return self.min_disparity + self.disparity_range - 1

    def create_matcher(self) -> cv2.StereoMatcher:
        """OpenCV matcher for the (possibly downscaled) matching frame."""
        s = self.downscale
        mind, ndisp = self.min_disparity // s, self.disparity_range // s
        if self.matcher == 'bm':
            m = cv2.StereoBM_create(ndisp, self.correlation_window_size)
            m.setMinDisparity(mind)
            m.setPreFilterSize(self.prefilter_size)
            m.setPreFilterCap(self.prefilter_cap)
            m.setTextureThreshold(self.texture_threshold)
            m.setUniquenessRatio(int(round(self.uniqueness_ratio)))
            m.setSpeckleWindowSize(self.speckle_size)
            m.setSpeckleRange(self.speckle_range)
            m.setDisp12MaxDiff(self.disp12_max_diff)
            return m
        return cv2.StereoSGBM_create(
            minDisparity=mind,
            numDisparities=ndisp,
            blockSize=self.correlation_window_size,
            P1=int(round(self.P1)),
            P2=int(round(self.P2)),
            disp12MaxDiff=self.disp12_max_diff,
            preFilterCap=self.prefilter_cap,
            uniquenessRatio=int(round(self.uniqueness_ratio)),
            speckleWindowSize=self.speckle_size,
            speckleRange=self.speckle_range,
            mode=_SGBM_MODES[self.sgbm_mode],
        )


# --------------------------------------------------------------------------- cameras
@dataclass(frozen=True)
class CameraModel:
    """One camera as in sensor_msgs/CameraInfo (K, D, R, P; width/height in px)."""

    K: np.ndarray
    D: np.ndarray
    R: np.ndarray
    P: np.ndarray
    width: int
    height: int

    @staticmethod
    def from_arrays(k, d, r, p, width: int, height: int) -> CameraModel:
        """Build from CameraInfo arrays (flat row-major lists or matrices); validates."""
        try:
            K = np.asarray(k, dtype=np.float64).reshape(3, 3)
            R = np.asarray(r, dtype=np.float64).reshape(3, 3)
            P = np.asarray(p, dtype=np.float64).reshape(3, 4)
            D = np.asarray(d if d is not None else [], dtype=np.float64).ravel()
        except (ValueError, TypeError) as exc:
            raise ValueError(f'camera: K must have 9, R 9 and P 12 numbers ({exc})') from None
        for name, a in (('K', K), ('D', D), ('R', R), ('P', P)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f'camera: {name} contains NaN or inf')
        if K[0, 0] <= 0 or K[1, 1] <= 0 or K[2, 2] != 1.0:
            raise ValueError(
                f'camera: K needs fx > 0, fy > 0, K[2,2] == 1 '
                f'(got fx={K[0, 0]}, fy={K[1, 1]}, K[2,2]={K[2, 2]}); uncalibrated?'
            )
        if P[0, 0] <= 0 or P[1, 1] <= 0:
            raise ValueError(f'camera: P needs P[0,0] > 0 and P[1,1] > 0 (got {P[0, 0]}, {P[1, 1]})')
        if D.size not in (0, 4, 5, 8, 12, 14):
            raise ValueError(f'camera: D must have 0, 4, 5, 8, 12 or 14 coefficients, got {D.size}')
        if int(width) <= 0 or int(height) <= 0:
            raise ValueError(f'camera: width and height must be > 0, got {width}x{height}')
        return CameraModel(K, D, R, P, int(width), int(height))


def is_rectified(K, D, R, P, atol: float = 1e-9) -> bool:
    """True when the camera's raw image already is its rectified image.

    That is D all zero, R identity and P[:3,:3] == K (the CameraInfo a driver publishes
    for rectified streams); then rectification is a pass-through.
    """
    K = np.asarray(K, dtype=np.float64).reshape(3, 3)
    R = np.asarray(R, dtype=np.float64).reshape(3, 3)
    P = np.asarray(P, dtype=np.float64).reshape(3, 4)
    D = np.asarray(D if D is not None else [], dtype=np.float64).ravel()
    scale = max(1.0, float(np.abs(K).max()))
    return (
        bool(np.all(np.abs(D) <= atol))
        and bool(np.allclose(R, np.eye(3), rtol=0.0, atol=atol))
        and bool(np.allclose(P[:3, :3], K, rtol=0.0, atol=atol * scale))
    )


def rectified_camera_pair(
    fx: float, fy: float, cx: float, cy: float, baseline: float, width: int, height: int, vertical: bool = False
) -> tuple[CameraModel, CameraModel]:
    """Ideal rectified pair (first, second): second camera right of (or below) the first.

    baseline in metres; the second camera's P carries ``-fx*B`` in P[0,3] (horizontal)
    or ``-fy*B`` in P[1,3] (vertical).
    """
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
    P1 = np.hstack([K, np.zeros((3, 1))])
    P2 = P1.copy()
    if vertical:
        P2[1, 3] = -fy * baseline
    else:
        P2[0, 3] = -fx * baseline
    first = CameraModel.from_arrays(K, np.zeros(5), np.eye(3), P1, width, height)
    second = CameraModel.from_arrays(K, np.zeros(5), np.eye(3), P2, width, height)
    return first, second


@dataclass(frozen=True)
class StereoGeometry:
    """Rectified rig geometry read from the two P matrices.

    vertical: baseline along image rows (second camera below the first).
    f: focal length (px) along the baseline direction (fx or fy of the second P),
    baseline: T (m), principal_offset: c1 - c2 (px) along the baseline direction.
    """

    vertical: bool
    f: float
    baseline: float
    principal_offset: float

    @staticmethod
    def from_projections(P1, P2) -> StereoGeometry:
        P1 = np.asarray(P1, dtype=np.float64).reshape(3, 4)
        P2 = np.asarray(P2, dtype=np.float64).reshape(3, 4)
        if P2[0, 0] <= 0 or P2[1, 1] <= 0:
            raise ValueError('stereo geometry: second camera P has fx or fy <= 0')
        tx = -(P2[0, 3] - P1[0, 3]) / P2[0, 0]
        ty = -(P2[1, 3] - P1[1, 3]) / P2[1, 1]
        if max(abs(tx), abs(ty)) == 0.0:
            raise ValueError('stereo geometry: zero baseline (P2[0,3] and P2[1,3] are both 0)')
        if min(abs(tx), abs(ty)) > 1e-3 * max(abs(tx), abs(ty)):
            raise ValueError(
                f'stereo geometry: baseline is neither horizontal nor vertical '
                f'(Tx={tx:.4g} m, Ty={ty:.4g} m); rectify the pair first'
            )
        vertical = abs(ty) > abs(tx)
        b = ty if vertical else tx
        if b <= 0:
            where = 'below' if vertical else 'to the right of'
            raise ValueError(
                f'stereo geometry: second camera must be {where} the first '
                f'(baseline {b:.4g} m from P); swap the cameras'
            )
        axis = 1 if vertical else 0
        return StereoGeometry(
            vertical=vertical,
            f=float(P2[axis, axis]),
            baseline=float(b),
            principal_offset=float(P1[axis, 2] - P2[axis, 2]),
        )


class Rectifier:
    """Undistort + rectify both raw images with maps built once (fixed-point CV_16SC2).

    A camera whose CameraInfo says it is already rectified (see ``is_rectified``) is
    passed through untouched, which costs nothing. With ``scale`` s > 1 the output is
    the rectified image reduced s times (pixel i covers full-resolution pixels
    s*i .. s*i + s-1): the raw image is box-averaged first (cv2.resize INTER_AREA) and
    remapped with maps built for the reduced cameras, so the remap runs on s^2 fewer
    pixels instead of rectifying at full size and shrinking afterwards.
    """

    def __init__(self, first: CameraModel, second: CameraModel, scale: int = 1) -> None:
        if (first.width, first.height) != (second.width, second.height):
            raise ValueError(
                f'rectifier: camera sizes differ ({first.width}x{first.height} vs {second.width}x{second.height})'
            )
        if int(scale) != scale or scale < 1:
            raise ValueError(f'rectifier: scale must be a positive integer, got {scale!r}')
        self.size = (first.width, first.height)  # (width, height) px of the input images
        self.scale = int(scale)
        self.out_size = (first.width // self.scale, first.height // self.scale)
        # full-resolution pixel centre u maps to reduced (u + 0.5)/s - 0.5
        sc = self.scale
        S = np.array([[1.0 / sc, 0.0, 0.5 / sc - 0.5], [0.0, 1.0 / sc, 0.5 / sc - 0.5], [0.0, 0.0, 1.0]])
        self._maps = [
            None
            if is_rectified(c.K, c.D, c.R, c.P)
            else cv2.initUndistortRectifyMap(S @ c.K, c.D, c.R, S @ c.P[:3, :3], self.out_size, cv2.CV_16SC2)
            for c in (first, second)
        ]

    @property
    def passthrough(self) -> bool:
        """True when neither image needs remapping."""
        return self._maps[0] is None and self._maps[1] is None

    def rectify(self, first: np.ndarray, second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rectified (and reduced) images; the inputs themselves for pass-through at scale 1."""
        out, sc = [], self.scale
        for img, maps in zip((first, second), self._maps):
            if img.shape[1] != self.size[0] or img.shape[0] != self.size[1]:
                raise ValueError(
                    f'rectifier: image is {img.shape[1]}x{img.shape[0]}, camera info says {self.size[0]}x{self.size[1]}'
                )
            if self.scale > 1:
                # crop to a multiple of the scale so box cells align with the maps
                h_s, w_s = self.out_size[1] * sc, self.out_size[0] * sc
                img = cv2.resize(img[:h_s, :w_s], self.out_size, interpolation=cv2.INTER_AREA)
            out.append(
                img
                if maps is None
                else cv2.remap(img, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            )
        return out[0], out[1]


# --------------------------------------------------------------------------- image input
def to_mono8(img: np.ndarray, name: str = 'image') -> np.ndarray:
    """Convert an image array to contiguous uint8 grey.

    Accepts HxW or HxWx{1,3,4} arrays of uint8, uint16 (mono16, full 16-bit range) or
    float32/float64 in [0, 1] (clipped). Colour order is taken as BGR(A); for matching only the
    equal treatment of both images matters.
    """
    if not isinstance(img, np.ndarray):
        raise ValueError(f'{name}: expected a numpy array, got {type(img).__name__}')
    if img.size == 0 or img.ndim not in (2, 3):
        raise ValueError(f'{name}: expected a non-empty HxW or HxWxC array, got shape {img.shape}')
    if img.ndim == 3 and img.shape[2] not in (1, 3, 4):
        raise ValueError(f'{name}: unsupported channel count {img.shape[2]} (need 1, 3 or 4)')
    if img.dtype == np.uint8:
        g = img
    elif img.dtype == np.uint16:
        g = (img >> 8).astype(np.uint8)  # keep the high byte (no rounding up)
    elif img.dtype in (np.float32, np.float64):
        if not np.all(np.isfinite(img)):
            raise ValueError(f'{name}: contains NaN or inf')
        g = cv2.convertScaleAbs(
            np.clip(img, 0.0, 1.0).astype(np.float32, copy=False), alpha=255.0
        )  # clip first: convertScaleAbs takes |x|
    else:
        raise ValueError(f'{name}: unsupported dtype {img.dtype} (need uint8, uint16 or float)')
    if g.ndim == 3:
        c = g.shape[2]
        g = g[:, :, 0] if c == 1 else cv2.cvtColor(g, cv2.COLOR_BGR2GRAY if c == 3 else cv2.COLOR_BGRA2GRAY)
    return np.ascontiguousarray(g)


# --------------------------------------------------------------------------- result
@dataclass
class StereoResult:
    """Disparity and confidence in the first camera's rectified image (full resolution).

    disparity: float32 px, ``d = d_match - (c1 - c2)``, NaN where invalid.
    valid: bool mask of disparities the matcher accepted.
    confidence: float32 in [0, 1] (see ``StereoMatcher.compute``); 0 where invalid.
    f (px), t (baseline, m), min_disparity, max_disparity (px), delta_d (px) are the
    stereo_msgs/DisparityImage fields. timings: wall time in ms of convert, rectify
    (incl. rotation / downscale), match, confidence (incl. output assembly) and total.
    """

    disparity: np.ndarray
    valid: np.ndarray
    confidence: np.ndarray
    f: float
    t: float
    min_disparity: float
    max_disparity: float
    delta_d: float
    vertical: bool
    timings: dict[str, float] = field(default_factory=dict)

    def message_disparity(self) -> np.ndarray:
        """Disparity as stereo_image_proc publishes it: invalid = min_disparity - 1."""
        out = self.disparity.copy()
        out[~self.valid] = self.min_disparity - 1.0
        return out

    def depth(self) -> np.ndarray:
        """Z along the optical axis (m), NaN where invalid: Z = f*t/d."""
        return depth_from_disparity(self.disparity, self.f, self.t)


# --------------------------------------------------------------------------- matcher
class StereoMatcher:
    """Full per-frame path: convert, rectify, (rotate), match, confidence, (rotate back).

    Built once per calibration; ``compute`` is called per synchronised pair. Keeps scratch
    buffers between frames, so one instance must not be shared by concurrent threads.
    """

    def __init__(self, params: StereoParams, first: CameraModel, second: CameraModel) -> None:
        if not isinstance(params, StereoParams):
            raise ValueError('StereoMatcher: params must be a StereoParams')
        self.params = params
        self.first, self.second = first, second
        self.geometry = StereoGeometry.from_projections(first.P, second.P)
        self.rectifier = Rectifier(first, second, scale=params.downscale)
        self._matcher = params.create_matcher()
        k = params.confidence_window // 2
        ex = np.zeros((1, 2 * k + 1), np.float32)
        ex[0, 0], ex[0, k], ex[0, -1] = 1.0, -2.0, 1.0
        self._edge_kernels = (ex, np.ascontiguousarray(ex.T))
        self._luts = self._make_luts()
        self._bufs: dict[tuple, np.ndarray] = {}
        self._order_kernels: dict[int, np.ndarray] = {}
        self._cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    # .......................................................................
    def _grids(self, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
        """Cached grids of the matching frame: 16*u + 8 (int32) and row offsets (intp)."""
        key = (h, w)
        if key not in self._cache:
            xs16 = (np.arange(w, dtype=np.int32) * DPP + DPP // 2)[None, :]
            rows = (np.arange(h, dtype=np.intp) * w)[:, None]  # intp: no index cast
            self._cache[key] = (xs16, rows)
        return self._cache[key]

    def _make_luts(self) -> tuple[np.ndarray, ...]:
        """256-entry tables so cv2.LUT turns quantised evidence into factors in one pass.

        Texture: index = 4 * mean |dI/du| (grey levels/px; 255 = 64 or more).
        LR: index = disagreement in 1/16 px (255 = no right-view match or >= 16 px).
        Order: index = 128 + gap in 1/16 px to the nearest target of a pixel further along
        the baseline (clipped to -128..127).
        Edge: index = |second difference| of d in 1/4 px (255 = 64 px or more).
        (The photometric table depends on the frame: ``_photometric_lut``.)
        """
        p = self.params
        i = np.arange(256, dtype=np.float64)
        g = i / 4.0
        tex = g * g / (g * g + p.texture_gradient**2)
        sc = float(p.downscale)  # matching-frame px -> full-resolution px
        q = i * sc / (DPP * p.lr_tolerance)
        lr = 1.0 / (1.0 + q * q)
        lr[255] = 0.0
        # visible pixels of a smooth surface have gap ~ 1 px, hidden ones gap <= 0: ramp
        # from 0 at a quarter pixel (same rounded target, as in a z-buffer) to 1 at 3/4 px
        gap = (i - 128.0) / DPP
        order = np.clip((gap - 0.25) / 0.5, 0.0, 1.0)
        e = i * sc / (4.0 * p.edge_scale)
        edge = 1.0 / (1.0 + e * e)
        # factors are kept as uint8 (1/255 steps) so that their product is computed on
        # a quarter of the memory traffic; one last table turns it into float32
        to8 = lambda f: np.rint(255.0 * f).astype(np.uint8)  # noqa: E731
        to_float = (i / 255.0).astype(np.float32)
        return to8(tex), to8(lr), to8(order), to8(edge), to_float

    def _match(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Fixed-point (1/16 px) disparity of the matching pair a (reference), b.

        OpenCV's block matchers leave the first min_disparity + disparity_range columns
        unmatched (their candidates would start left of the second image). With full_width the
        pair is padded on the left by that many replicated columns and the result cropped, so
        those columns are matched wherever the true match lies inside the second image (the
        pad is textureless, so candidates in it lose); the LR checks then reject the rest.
        """
        if not self.params.full_width:
            return self._matcher.compute(a, b)
        pad = self._matcher.getNumDisparities() + max(self._matcher.getMinDisparity(), 0)
        ap = cv2.copyMakeBorder(a, 0, 0, pad, 0, cv2.BORDER_REPLICATE)
        bp = cv2.copyMakeBorder(b, 0, 0, pad, 0, cv2.BORDER_REPLICATE)
        return np.ascontiguousarray(self._matcher.compute(ap, bp)[:, pad:])

    @staticmethod
    def _subpixel_shift(d16: np.ndarray, valid: np.ndarray) -> np.ndarray | None:
        """float32[DPP]: fixed-point disparity units to add per fractional value, or None when the
        frame cannot be equalised.

        SGBM's sub-pixel interpolation pulls values towards whole pixels (pixel locking), which
        draws a false ripple of one step per whole pixel of disparity into the water's shape. A sea
        surface spans many disparities, so its true fractional parts are uniform: each of the 16
        fixed-point fractions moves to the middle of its share of the frame's cumulative histogram,
        with the mean move set to zero (a global offset is not pixel locking and is left alone).
        Only when at least ~1000 valid pixels span >= 4 px (5-95 %): a fronto-parallel plane breaks
        the assumption. Measured effect: docs/stereo.md#sub-pixel-equalisation.
        """
        q = d16[valid][::3]  # every third valid pixel: the same histogram at a third of the cost
        if q.size < 333:
            return None
        lo, hi = np.percentile(q, (5.0, 95.0))
        if hi - lo < 4 * DPP:
            return None
        cnt = np.bincount(q & (DPP - 1), minlength=DPP).astype(np.float64)
        target = (np.cumsum(cnt) - 0.5 * cnt) / cnt.sum()  # uniform fractions, in px
        move = target - np.arange(DPP) / DPP
        move -= (cnt * move).sum() / cnt.sum()
        return (move * DPP).astype(np.float32)

    def _buf(self, name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
        """Scratch array reused across frames (fewer page faults / cache misses)."""
        key = (name, shape, np.dtype(dtype).str)
        arr = self._bufs.get(key)
        if arr is None:
            arr = self._bufs[key] = np.empty(shape, dtype)
        return arr

    def _lr_disagreement(self, d16: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """|dL(x) - dR(x - dL(x))| in 1/16 px as uint8 (255 = undefined or >= 16 px).

        Works on the fixed-point disparities: invalid pixels carry (min_disparity-1)*16,
        smaller than any valid value, so they can join the z-buffer without winning
        (their own result is meaningless; the caller zeroes them). Returns a scratch
        buffer that the next call overwrites.
        """
        h, w = d16.shape
        xs16, rows = self._grids(h, w)
        xr = self._buf('xr', (h, w), np.int32)
        np.subtract(xs16, d16, out=xr)
        xr >>= 4  # rounded target column in the second image
        bad = np.less(xr, 0, out=self._buf('bad', (h, w), bool))
        if self._matcher.getMinDisparity() < 0:
            bad |= xr >= w
        np.clip(xr, 0, w - 1, out=xr)
        flat = np.add(xr, rows, out=self._buf('flat', (h, w), np.intp)).ravel()
        at = self._buf('at', (h, w), np.int16)
        if self.params.lr_check == 'flipped':
            # True right-view disparity: run the matcher on the mirrored pair (about twice the matcher's cost).
            dr16 = cv2.flip(self._match(cv2.flip(b, 1), cv2.flip(a, 1)), 1)
            np.take(dr16.ravel(), flat, out=at.ravel())
            bad |= at < self._matcher.getMinDisparity() * DPP
        else:
            # Right-view disparity implied by the left map with z-buffering: each right
            # pixel keeps the largest (nearest) disparity that lands on it, so a left
            # pixel hidden behind a nearer surface (e.g. water behind a crest) disagrees.
            zbuf = self._buf('zbuf', (h * w,), np.int16)
            zbuf.fill(np.iinfo(np.int16).min)
            np.maximum.at(zbuf, flat, d16.ravel())
            np.take(zbuf, flat, out=at.ravel())
        cv2.absdiff(at, d16, dst=at)
        diff = cv2.convertScaleAbs(at, dst=self._buf('diff', (h, w), np.uint8))  # saturates
        np.copyto(diff, np.uint8(255), where=bad)
        return diff

    def _order_gap(self, d16: np.ndarray) -> np.ndarray:
        """Visibility-order check, uint8 index 128 + gap (1/16 px, saturated).

        gap(u) = min over u' > u of (u' - d(u')) minus (u - d(u)): where a pixel further
        along the baseline lands at or before this pixel's target in the second image,
        the second camera cannot see this pixel (it is hidden behind the nearer surface,
        e.g. water behind a crest) or its disparity is too small. Only u' up to
        u + disparity_range + 1 can do that, so a running minimum (cv2.erode with a
        1 x (range + 2) kernel) replaces a z-buffer scatter/gather. Invalid pixels
        (min_disparity - 1) land right of every valid target and never hide others.
        """
        h, w = d16.shape
        xs16 = self._grids(h, w)[0]
        # int16 holds 16*u for u < 2040 (saturating arithmetic below); float32 beyond
        dt, cvdt = (np.int16, cv2.CV_16S) if w < 2040 else (np.float32, cv2.CV_32F)
        t = self._buf('t', (h, w), dt)
        np.subtract(xs16, d16, out=t, casting='unsafe')  # 16 * target column (+8)
        span = self._matcher.getNumDisparities() + 2
        kernel = self._order_kernels.get(span)
        if kernel is None:
            kernel = self._order_kernels[span] = np.ones((1, span), np.uint8)
        nxt = cv2.erode(t[:, 1:], kernel, anchor=(0, 0))  # min over u+1 .. u+span
        gap = self._buf('gap', (h, w), dt)
        cv2.subtract(nxt, t[:, :-1], dst=gap[:, :-1], dtype=cvdt)
        gap[:, -1] = DPP  # nothing further along: visible
        q = cv2.add(gap, 128, dtype=cv2.CV_8U, dst=self._buf('order', (h, w), np.uint8))
        band = min(w, self._matcher.getMinDisparity() + self._matcher.getNumDisparities() + 1)
        if band > 0:  # target left of the second image: not visible there
            np.copyto(q[:, :band], np.uint8(0), where=t[:, :band] < 0)
        return q

    def _photometric_residual(self, a: np.ndarray, b: np.ndarray, d16: np.ndarray) -> np.ndarray:
        """Pixel-scale photometric check, uint8 index 4 * mean residual (grey levels, saturated).

        residual(u) = |hp(a)(u) - hp(b)(u - d(u))|, hp(x) = x - 7x7 box mean of x (removes
        the brightness offset between the cameras, such as their different view of the sky's
        reflection), the second image sampled bilinearly at the sub-pixel target, averaged
        over 3x3 px. The 5x5 matching window averages a 1-px strip of water that the second
        camera cannot see (just beyond a crest, where it sees the crest instead) together with
        its visible neighbours and still finds their disparity; the 3x3 residual keeps the
        strip's mismatch. Returns a scratch buffer that the next call overwrites.
        """
        h, w = d16.shape
        key = ('photo', h, w)
        if key not in self._cache:
            self._cache[key] = (
                np.broadcast_to(np.arange(w, dtype=np.float32), (h, w)).copy(),
                np.broadcast_to(np.arange(h, dtype=np.float32)[:, None], (h, w)).copy(),
            )
        xs, ys = self._cache[key]
        # high-pass as uint8 centred on 128 (saturates beyond +-127 grey levels)
        hp = []
        for name, img in (('hpa', a), ('hpb', b)):
            m = cv2.blur(img, (7, 7), dst=self._buf(name + 'm', (h, w), np.uint8), borderType=cv2.BORDER_REPLICATE)
            hp.append(cv2.addWeighted(img, 1.0, m, -1.0, 128.0, dst=self._buf(name, (h, w), np.uint8)))
        mx = np.multiply(d16, np.float32(-1.0 / DPP), out=self._buf('mx', (h, w), np.float32))
        mx += xs  # target column u - d (matching frame)
        warped = cv2.remap(
            hp[1],
            mx,
            ys,
            cv2.INTER_LINEAR,
            dst=self._buf('hpw', (h, w), np.uint8),
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )
        res = cv2.absdiff(hp[0], warped, dst=warped)
        acc = cv2.boxFilter(
            res,
            cv2.CV_16U,
            (3, 3),
            normalize=False,
            dst=self._buf('hpsum', (h, w), np.uint16),
            borderType=cv2.BORDER_REPLICATE,
        )
        return cv2.convertScaleAbs(acc, dst=self._buf('hpq', (h, w), np.uint8), alpha=4.0 / 9.0)

    def _photometric_lut(self, q: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Table index (4 x residual, see ``_photometric_residual``) -> uint8 factor.

        tolerance = photometric_tolerance x the median residual over the mask ``ref``
        (uint8, non-zero = reference pixel; grey levels, at least PHOTO_FLOOR): the residual
        of correct matches scales with sensor noise, image contrast and how differently the
        two cameras see the water (the cameras of a vertical rig differ in height, which
        raises it; docs/stereo.md#photometric-check), so a fixed grey-level tolerance would
        suit one camera only. The median is taken on every 3rd row and column (~1/9 of the
        pixels, 25k at 640x360: ample for a median, 9x less work).
        """
        qs, rs = np.ascontiguousarray(q[1::3, 1::3]), np.ascontiguousarray(ref[1::3, 1::3])
        hist = cv2.calcHist([qs], [0], rs, [256], [0, 256]).ravel()
        n = hist.sum()
        med = float(np.searchsorted(np.cumsum(hist), 0.5 * n)) / 4.0 if n > 0 else 0.0
        tol = self.params.photometric_tolerance * max(med, PHOTO_FLOOR)
        r = np.arange(256, dtype=np.float64) / (4.0 * tol)
        return np.rint(255.0 / (1.0 + r * r)).astype(np.uint8)

    def _confidence(self, a: np.ndarray, b: np.ndarray, d16: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Validity and confidence (matching frame) from the fixed-point matcher output."""
        p = self.params
        h, w = d16.shape
        valid = d16 >= self._matcher.getMinDisparity() * DPP
        win = (p.confidence_window, p.confidence_window)
        lut_tex, lut_lr, lut_order, lut_edge, lut_float = self._luts
        q8 = self._buf('q8', (h, w), np.uint8)
        f8 = self._buf('f8', (h, w), np.uint8)
        c8 = self._buf('c8', (h, w), np.uint8)
        inv255 = 1.0 / 255.0
        # texture: mean |dI/du| along the baseline (the direction matching relies on)
        gx = cv2.Sobel(a, cv2.CV_16S, 1, 0, ksize=3, dst=self._buf('gx', (h, w), np.int16))
        cv2.convertScaleAbs(gx, dst=q8, alpha=4.0 / 8.0)  # Sobel gain 8 -> 4 * grey/px
        cv2.LUT(cv2.boxFilter(q8, -1, win, dst=q8), lut_tex, dst=c8)
        # left-right consistency
        if p.lr_check == 'order':
            cv2.LUT(self._order_gap(d16), lut_order, dst=f8)
        else:
            cv2.LUT(self._lr_disagreement(d16, a, b), lut_lr, dst=f8)
        cv2.multiply(c8, f8, dst=c8, scale=inv255)
        if p.photometric_tolerance > 0:
            q = self._photometric_residual(a, b, d16)
            # q8 still holds 4 x the mean |dI/du| (texture): remove PHOTO_SUBPIXEL px of it
            cv2.subtract(q, cv2.convertScaleAbs(q8, dst=f8, alpha=PHOTO_SUBPIXEL), dst=q)
            # reference pixels: valid, textured and LR-consistent (texture x LR >= 0.5),
            # not the sky or flat water, whose residual is ~0 whatever the match
            ref = cv2.compare(c8, 128, cv2.CMP_GE, dst=self._buf('ref', (h, w), np.uint8))
            cv2.bitwise_and(ref, valid.view(np.uint8), dst=ref)
            cv2.LUT(q, self._photometric_lut(q, ref), dst=f8)
            cv2.multiply(c8, f8, dst=c8, scale=inv255)
        # disparity discontinuity / support: second differences d(u-k) - 2 d(u) + d(u+k)
        # along both axes (k = half window) are ~0 on any plane, however slanted (the sea
        # close to a low camera rises by ~B/h px per row), but equal the jump within k px of
        # a step (crest edges, where the matching window fattens the foreground) and of
        # rejected neighbours (min_disparity - 1: weak support at the rim of holes).
        ex, ey = self._edge_kernels
        sx = cv2.filter2D(d16, cv2.CV_16S, ex, dst=self._buf('hi', (h, w), np.int16), borderType=cv2.BORDER_REPLICATE)
        sy = cv2.filter2D(d16, cv2.CV_16S, ey, dst=self._buf('lo', (h, w), np.int16), borderType=cv2.BORDER_REPLICATE)
        cv2.max(
            cv2.convertScaleAbs(sx, dst=q8, alpha=0.25),
            cv2.convertScaleAbs(sy, dst=self._buf('q8b', (h, w), np.uint8), alpha=0.25),
            dst=q8,
        )
        cv2.LUT(q8, lut_edge, dst=f8)
        cv2.multiply(c8, f8, dst=c8, scale=inv255)
        np.copyto(c8, np.uint8(0), where=~valid)
        return valid, cv2.LUT(c8, lut_float)

    # .......................................................................
    def compute(self, left: np.ndarray, right: np.ndarray) -> StereoResult:
        """Disparity + confidence for one raw (or rectified) image pair.

        left/right: first (left or top) and second (right or bottom) camera images, HxW or HxWxC uint8 /
        uint16 / float in [0, 1], same size as the camera infos. Confidence (float32 in [0, 1], 1 = trustworthy,
        0 = no information) is the product of these terms, computed in the matching frame and resampled
        (nearest) with the disparity:

        * valid: the matcher accepted the pixel (uniqueness, internal LR check, speckle and BM texture filters);
        * c_tex = g^2 / (g^2 + texture_gradient^2), g = mean |dI/du| (grey levels/px, 3x3 Sobel along the
          baseline) over confidence_window: flat water gives the matcher no evidence;
        * c_lr by lr_check: 'order' (default, cheapest; ``_order_gap``) ramps from 0 at a gap <= 0.25 px to 1 at
          >= 0.75 px; 'warp' / 'flipped' (``_lr_disagreement``) give 1 / (1 + (|dL - dR| / lr_tolerance)^2);
          0 where the target falls outside the second image;
        * c_edge = 1 / (1 + (r / edge_scale)^2), r = max over both axes of |d(u-k) - 2 d(u) + d(u+k)|,
          k = confidence_window // 2, rejected pixels as min_disparity - 1: r is 0 on planes of any slant and
          large next to disparity steps (crest edges) and on the rims of holes;
        * c_photo = 1 / (1 + (r / tol)^2) (``_photometric_residual``, ``_photometric_lut``; 1 when
          photometric_tolerance is 0): the second camera must see the same water at pixel scale, which
          catches the thin strips hidden just beyond crests that the other terms miss.

        ``subpixel_equalize`` then undoes SGBM's pull towards whole pixels (``_subpixel_shift``).
        Definitions in full and the measurements behind these choices: docs/stereo.md.
        """
        t0 = time.perf_counter()
        g1, g2 = to_mono8(left, 'left image'), to_mono8(right, 'right image')
        if g1.shape != g2.shape:
            raise ValueError(f'image sizes differ: left {g1.shape[1]}x{g1.shape[0]}, right {g2.shape[1]}x{g2.shape[0]}')
        t1 = time.perf_counter()
        a, b = self.rectifier.rectify(g1, g2)  # already reduced by the downscale factor
        if self.geometry.vertical:
            # CCW: column u' = row v, so the top image becomes the matcher's left image.
            a = cv2.rotate(a, cv2.ROTATE_90_COUNTERCLOCKWISE)
            b = cv2.rotate(b, cv2.ROTATE_90_COUNTERCLOCKWISE)
        s = self.params.downscale
        t2 = time.perf_counter()
        d16 = self._match(a, b)
        t3 = time.perf_counter()
        valid, conf = self._confidence(a, b, d16)
        # finish the disparity in the (small) matching frame: full-resolution px, the
        # principal-point offset of stereo_msgs/DisparityImage, NaN where invalid
        d = d16.astype(np.float32)
        shift = self._subpixel_shift(d16, valid) if self.params.subpixel_equalize else None
        if shift is not None:
            d += shift[d16 & (DPP - 1)]
        d *= np.float32(s / DPP)
        off = self.geometry.principal_offset
        if off != 0.0:
            d -= np.float32(off)
        np.copyto(d, np.float32(np.nan), where=~valid)
        if s > 1:
            # nearest: every output pixel carries one matched sample and its confidence
            full_h, full_w = g1.shape
            size = (full_h, full_w) if self.geometry.vertical else (full_w, full_h)
            d = cv2.resize(d, size, interpolation=cv2.INTER_NEAREST)
            valid = cv2.resize(valid.view(np.uint8), size, interpolation=cv2.INTER_NEAREST).view(bool)
            conf = cv2.resize(conf, size, interpolation=cv2.INTER_NEAREST)
        if self.geometry.vertical:
            d = cv2.rotate(d, cv2.ROTATE_90_CLOCKWISE)
            conf = cv2.rotate(conf, cv2.ROTATE_90_CLOCKWISE)
            valid = cv2.rotate(valid.view(np.uint8), cv2.ROTATE_90_CLOCKWISE).view(bool)
        t4 = time.perf_counter()
        p = self.params
        return StereoResult(
            disparity=d,
            valid=valid,
            confidence=conf,
            f=self.geometry.f,
            t=self.geometry.baseline,
            min_disparity=float(p.min_disparity),
            max_disparity=float(p.max_disparity),
            delta_d=float(s) / DPP,
            vertical=self.geometry.vertical,
            timings={
                'convert_ms': (t1 - t0) * 1e3,
                'rectify_ms': (t2 - t1) * 1e3,
                'match_ms': (t3 - t2) * 1e3,
                'confidence_ms': (t4 - t3) * 1e3,
                'total_ms': (t4 - t0) * 1e3,
            },
        )


# --------------------------------------------------------------------------- geometry
def depth_from_disparity(disparity: np.ndarray, f: float, baseline: float) -> np.ndarray:
    """Range along the optical axis Z = f*B/d (m); NaN where d <= 0 or d is NaN.

    f in px (along the baseline direction), baseline in m, disparity in px.
    """
    if not (f > 0 and baseline > 0):
        raise ValueError(f'depth: need f > 0 and baseline > 0, got f={f}, baseline={baseline}')
    d = np.asarray(disparity, dtype=np.float32)
    with np.errstate(divide='ignore', invalid='ignore'):
        z = np.float32(f * baseline) / d
    z[~(d > 0)] = np.nan
    return z


def disparity_to_points(disparity: np.ndarray, P_left, baseline: float, vertical: bool = False) -> np.ndarray:
    """HxWx3 float32 points (x right, y down, z forward; m) in the first camera's
    rectified optical frame; NaN where the disparity is invalid or <= 0.

    P_left: 3x4 rectified projection of the first camera; baseline in m. The focal
    length along the baseline (fx, or fy for a vertical rig) converts disparity to Z.
    """
    P = np.asarray(P_left, dtype=np.float64).reshape(3, 4)
    d = np.asarray(disparity, dtype=np.float32)
    if d.ndim != 2 or d.size == 0:
        raise ValueError(f'disparity_to_points: need a non-empty HxW disparity, got {d.shape}')
    fx, fy, cx, cy = P[0, 0], P[1, 1], P[0, 2], P[1, 2]
    if fx <= 0 or fy <= 0:
        raise ValueError(f'disparity_to_points: P_left needs fx, fy > 0 (got {fx}, {fy})')
    z = depth_from_disparity(d, fy if vertical else fx, baseline)
    h, w = d.shape
    u = np.arange(w, dtype=np.float32)[None, :]
    v = np.arange(h, dtype=np.float32)[:, None]
    out = np.empty((h, w, 3), dtype=np.float32)
    out[..., 0] = (u - np.float32(cx)) * z / np.float32(fx)
    out[..., 1] = (v - np.float32(cy)) * z / np.float32(fy)
    out[..., 2] = z
    return out
