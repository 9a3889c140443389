"""Floating-marker wave gauges from a rectified stereo pair (seed 000, WLSS).

Algorithm module (numpy/OpenCV/scipy, no rclpy). Per frame and camera:
1. one search box per marker (given, or found in the first frame: red blobs of plausible size
   paired along the epipolar rows); boxes follow their marker (constant-velocity prediction)
   and grow while it is missing;
2. in each box: HSV segmentation (red wraps around H = 0), a 3x3 closing (fills the highlight),
   the seed's 3x3 opening (removes 1-2 px red glints); where colour does not give exactly one
   blob of plausible size, a Hough-circle fallback on a redness image (nothing: a failure);
3. a sub-pixel centroid weighted linearly in the red chroma, so an anti-aliased edge pixel counts
   with its coverage; the centre row comes from the top edge when a crest hides the bottom;
4. optimal association of candidates to tracks (linear_sum_assignment on the gated
   distance-to-prediction cost: the seed's Eq. 6 check matrix);
5. stereo: left and right on one row, Z = f B / d, X and Y from the left pixel;
6. the still-water plane (SVD fit to the markers' mean positions in a still recording) is the
   lab z = 0; fitted to the centres, so a marker's lab z is the water elevation at it;
7. gap filling (series(), or pop_final() online, max_gap + 1 frames late): gaps of up to max_gap
   frames are interpolated (STATUS_INTERPOLATED), longer ones are STATUS_LOST (NaN); online,
   pop_final() releases the frames no later call can need (memory bounded, docs/tank.md).

Frames: camera = left rectified optical frame (x right, y down, z forward, m); lab = "tank" (x
along the ground away from the cameras, y left, z up, m, origin on the plane below the baseline
midpoint). Pixels: u right, v down. A floater samples the surface at a moving point (Lagrangian
crest flattening, sim/tank.py). Measured accuracy against the simulator's truth: docs/tank.md.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

STATUS_MEASURED = 0  # found in both images this frame (wave_stereo_msgs/MarkerObservation)
STATUS_INTERPOLATED = 1  # not found, filled by interpolation over a short gap
STATUS_LOST = 2  # not found for longer than max_gap frames; NaN

__all__ = [
    'HSVThresholds',
    'TrackerParams',
    'Candidate',
    'StillWaterPlane',
    'MarkerSeries',
    'MarkerTracker',
    'segment_box',
    'detect_markers',
    'fit_still_water',
    'triangulate_rectified',
    'wlss_resolution',
    'STATUS_MEASURED',
    'STATUS_INTERPOLATED',
    'STATUS_LOST',
]


@dataclass
class HSVThresholds:
    """Red marker colour window in OpenCV HSV (H 0..179, S and V 0..255).

    Red wraps: a pixel is red if H <= hue_max_low or H >= hue_min_high.
    sat_min rejects white specular highlights (low saturation); val_min
    rejects the dim mirrored reflection of the marker in the water.
    """

    hue_max_low: int = 10
    hue_min_high: int = 170
    sat_min: int = 120
    val_min: int = 70
    val_max: int = 255

    def validate(self) -> None:
        if not (0 <= self.hue_max_low <= 179 and 0 <= self.hue_min_high <= 180):
            raise ValueError('HSVThresholds: hue limits must lie in 0..179')
        for name in ('sat_min', 'val_min', 'val_max'):
            v = getattr(self, name)
            if not (0 <= v <= 255):
                raise ValueError(f'HSVThresholds.{name} must lie in 0..255, got {v!r}')
        if self.val_min > self.val_max:
            raise ValueError('HSVThresholds: val_min > val_max')


@dataclass
class TrackerParams:
    """Tracker parameters (pixels unless stated).

    While a marker is missing its search box grows by 25 % per missed frame up to 2.5x (the gate
    by the square of that) and, after 2 missed frames, is centred on the marker's mean position.
    A marker's plausible blob area is [0.25, 3] x the area learnt at initialisation.
    """

    hsv: HSVThresholds = field(default_factory=HSVThresholds)  # red colour window
    box_half_px: int = 20  # px, half size of a search box
    open_kernel_px: int = 3  # px, size of the morphological opening (<= 1: none; 3 is the seed's 3x3)
    min_area_px: int = 3  # pixels, smallest blob kept after the opening
    gate_px: float = 12.0  # px, largest distance between a prediction and the candidate assigned to it
    max_gap: int = 5  # frames, longest gap that series() interpolates
    epipolar_tol_px: float = 2.0  # px, largest |v_left - v_right| of a stereo pair
    init_min_area_px: int = 6  # pixels, smallest blob the automatic initialisation accepts
    init_max_area_px: int = 2000  # pixels, largest blob the automatic initialisation accepts
    hough: bool = True  # Hough-circle fallback where colour does not give exactly one blob
    hough_param1: float = 60.0  # cv2.HoughCircles param1 (upper Canny threshold)
    hough_param2: float = 5.0  # cv2.HoughCircles param2 (accumulator threshold)
    hough_min_red_fraction: float = 0.3  # least fraction of a Hough circle's disc that is red in the colour mask
    redness_floor: float = 20.0  # grey levels taken off R - max(G, B) in the Hough redness image
    occlusion_correction: bool = True  # centre row from the top edge when a crest hides the sphere's bottom
    occlusion_area_ratio: float = 0.92  # occluded: visible area below this x its recent 80th percentile

    @classmethod
    def small_images(cls) -> TrackerParams:
        """Settings for ~4 px markers (TankScenario(small=True)).

        A 3x3 (or 2x2) opening erodes such markers to a few pixels and biases
        their centroids, so no opening: the area gate (>= 1/4 of the learnt
        marker area) rejects the 1-2 px red glints instead.  Boxes and gate
        halve with the image.  No occlusion correction: the top edge of a
        1.7 px-radius marker is too noisy (docs/tank.md#small-images).
        """
        return cls(
            open_kernel_px=0, min_area_px=2, init_min_area_px=4, box_half_px=10, gate_px=6.0, occlusion_correction=False
        )

    def validate(self) -> None:
        self.hsv.validate()
        if not (isinstance(self.box_half_px, int) and self.box_half_px >= 3):
            raise ValueError(f'TrackerParams.box_half_px must be an int >= 3, got {self.box_half_px!r}')
        if not (isinstance(self.max_gap, int) and self.max_gap >= 0):
            raise ValueError(f'TrackerParams.max_gap must be an int >= 0, got {self.max_gap!r}')
        for name in ('gate_px', 'epipolar_tol_px'):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f'TrackerParams.{name} must be > 0, got {v!r}')
        if not (0 <= self.open_kernel_px <= 15):
            raise ValueError(f'TrackerParams.open_kernel_px must lie in 0..15, got {self.open_kernel_px!r}')
        if not (1 <= self.init_min_area_px <= self.init_max_area_px):
            raise ValueError('TrackerParams: need 1 <= init_min_area_px <= init_max_area_px')


@dataclass
class Candidate:
    """A marker candidate in image coordinates (px); method 'colour' or 'hough'."""

    u: float
    v: float
    area: float
    radius: float
    method: str
    weight: float = float('nan')  # sum of centroid weights (visible area, px^2)
    v_top: float = float('nan')  # centre row from the top edge (see _top_edge_centre)


def _red_mask(hsv: np.ndarray, th: HSVThresholds) -> np.ndarray:
    lo = cv2.inRange(hsv, (0, th.sat_min, th.val_min), (th.hue_max_low, 255, th.val_max))
    hi = cv2.inRange(hsv, (th.hue_min_high, th.sat_min, th.val_min), (179, 255, th.val_max))
    return cv2.bitwise_or(lo, hi)


def _redness(rgb: np.ndarray, floor: float) -> np.ndarray:
    """R - max(G, B) - floor, clipped at 0 (float32): red chroma of each pixel."""
    c = rgb.astype(np.float32)
    return np.maximum(c[..., 0] - np.maximum(c[..., 1], c[..., 2]) - floor, 0.0)


_K3 = np.ones((3, 3), np.uint8)


def _clean_mask(raw: np.ndarray, params: TrackerParams) -> np.ndarray:
    """3x3 closing, then the seed's opening.

    The closing first fills the white specular spot on the sphere (no red
    there): on a 7 px marker the opening alone would eat the pixels around
    that hole and shift the centroid (docs/tank.md#marker-segmentation).
    Isolated 1-2 px red glints stay isolated through the closing and the
    opening removes them.
    """
    if params.open_kernel_px <= 1:
        return raw
    k = np.ones((params.open_kernel_px, params.open_kernel_px), np.uint8)
    closed = cv2.morphologyEx(raw, cv2.MORPH_CLOSE, _K3)
    return cv2.morphologyEx(closed, cv2.MORPH_OPEN, k)


def _chroma(rgb: np.ndarray) -> np.ndarray:
    """R - (G + B)/2 (float32): a red chroma that is *linear* in the pixel colour.

    An anti-aliased edge pixel covering a fraction c of the marker has
    chroma = c * marker + (1 - c) * background, so after subtracting the
    background level it is proportional to c.  (R - max(G, B) is not linear:
    it weighted edges affinely in c and locked centroids to pixels more,
    docs/tank.md#sub-pixel-centroids.)
    """
    c = rgb.astype(np.float32)
    return c[..., 0] - 0.5 * (c[..., 1] + c[..., 2])


def _weighted_centroid(blob: np.ndarray, raw: np.ndarray, chroma: np.ndarray) -> tuple[float, float, float] | None:
    """Intensity-weighted centroid (u, v, weight sum) of one blob in a crop.

    The blob is closed (fills the white specular hole, which has no red) and
    dilated by one pixel so the anti-aliased edge pixels take part with a
    weight proportional to their partial coverage (seed Sec. 3.2, ref. [48]):
    w = (chroma - background) / (marker - background), clipped to [0, 1],
    with the background level the median chroma outside that region and the
    marker level the 90th percentile inside the blob.
    """
    closed = cv2.morphologyEx(blob, cv2.MORPH_CLOSE, _K3)
    region = cv2.dilate(closed, _K3) > 0
    inside = chroma[blob > 0]
    if inside.size == 0:
        return None
    outside = chroma[~region]
    bg = float(np.median(outside)) if outside.size >= 8 else float(chroma[region].min())
    ref = float(np.percentile(inside, 90)) - bg
    if ref <= 0:
        return None
    w = np.clip((chroma - bg) / ref, 0.0, 1.0)
    w[(closed > 0) & (raw == 0)] = 1.0  # specular hole inside the marker
    w[~region] = 0.0
    s = float(w.sum())
    if s <= 0:
        return None
    vv, uu = np.indices(w.shape)
    return float((w * uu).sum() / s), float((w * vv).sum() / s), s, w


def _top_edge_centre(w: np.ndarray, uc: float, vc: float, r: float) -> float:
    """Centre row (px) of a disc of radius r from its top edge alone.

    In a column of coverage weights, the pixels above a row v_ref inside the
    disc sum to (v_ref + 1/2) - v_top, the sub-pixel top edge.  The three
    columns around uc give three top edges; each plus the disc's half chord
    sqrt(r^2 - du^2) estimates the centre row.  A crest that hides the
    bottom of the sphere does not move the top edge, while it lifts the
    centroid.  (Constant offsets -- shading, the highlight, an error in r --
    are calibrated away by the tracker.)
    """
    h, wd = w.shape
    v_ref = int(round(vc))
    if not (0 <= v_ref < h):
        return float('nan')
    est = []
    for ui in range(int(round(uc)) - 1, int(round(uc)) + 2):
        if not (0 <= ui < wd):
            continue
        du = ui - uc
        if abs(du) >= r:
            continue
        top = v_ref + 0.5 - float(w[: v_ref + 1, ui].sum())
        est.append(top + math.sqrt(r * r - du * du))
    return float(np.mean(est)) if est else float('nan')


def segment_box(crop: np.ndarray, params: TrackerParams, radius_px: float | None = None) -> list[Candidate]:
    """Marker candidates in one RGB search-box crop (coordinates in the crop, px).

    Colour first: if the opened HSV mask has exactly one blob of plausible
    area, that blob is the marker.  Otherwise Hough circles on the redness
    image; a circle counts only if at least hough_min_red_fraction of its disc
    is red in the raw colour mask (so white glints never count).  radius_px:
    expected marker radius (None: any blob of at least min_area_px).
    """
    if crop.ndim != 3 or crop.shape[2] != 3 or crop.dtype != np.uint8:
        raise ValueError(f'segment_box: need an RGB uint8 crop, got {crop.dtype} {crop.shape}')
    hsv = cv2.cvtColor(crop, cv2.COLOR_RGB2HSV)
    raw = _red_mask(hsv, params.hsv)
    mask = _clean_mask(raw, params)
    red = _redness(crop, params.redness_floor)
    chroma = _chroma(crop)
    if radius_px is not None:
        a_exp = math.pi * radius_px**2
        a_lo, a_hi = max(params.min_area_px, 0.25 * a_exp), 3.0 * a_exp + 4
    else:
        a_lo, a_hi = params.min_area_px, float('inf')
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    good = [i for i in range(1, n) if a_lo <= stats[i, cv2.CC_STAT_AREA] <= a_hi]
    if len(good) == 1:
        i = good[0]
        blob = (labels == i).astype(np.uint8) * 255
        c = _weighted_centroid(blob, raw, chroma)
        if c is not None:
            area = float(stats[i, cv2.CC_STAT_AREA])
            r = radius_px if radius_px is not None else math.sqrt(area / math.pi)
            return [
                Candidate(
                    c[0], c[1], area, math.sqrt(area / math.pi), 'colour', c[2], _top_edge_centre(c[3], c[0], c[1], r)
                )
            ]
    if not params.hough:
        return []
    return _hough_candidates(crop, raw, red, chroma, params, radius_px)


def _hough_candidates(
    crop: np.ndarray,
    raw: np.ndarray,
    red: np.ndarray,
    chroma: np.ndarray,
    params: TrackerParams,
    radius_px: float | None,
) -> list[Candidate]:
    r_exp = radius_px if radius_px is not None else 5.0
    rmin = max(1, int(math.floor(0.6 * r_exp)))
    rmax = max(rmin + 1, int(math.ceil(1.5 * r_exp)))
    m = float(red.max())
    if m <= 0:
        return []
    img = np.clip(red * (255.0 / m), 0, 255).astype(np.uint8)
    # Small circles: upsample x2 so the gradient Hough has enough edge pixels.
    img2 = cv2.resize(img, None, fx=2, fy=2, interpolation=cv2.INTER_LINEAR)
    img2 = cv2.GaussianBlur(img2, (3, 3), 0)
    circles = cv2.HoughCircles(
        img2,
        cv2.HOUGH_GRADIENT,
        dp=1,
        minDist=2.0 * rmin,
        param1=params.hough_param1,
        param2=params.hough_param2,
        minRadius=2 * rmin,
        maxRadius=2 * rmax,
    )
    if circles is None:
        return []
    out: list[Candidate] = []
    vv, uu = np.indices(raw.shape)
    for cx2, cy2, r2 in circles[0]:
        cx, cy, r = (cx2 - 0.5) / 2.0, (cy2 - 0.5) / 2.0, r2 / 2.0
        disc = (uu - cx) ** 2 + (vv - cy) ** 2 <= r * r
        if disc.sum() == 0:
            continue
        frac = float((raw[disc] > 0).mean())
        if frac < params.hough_min_red_fraction:
            continue
        blob = (disc & (raw > 0)).astype(np.uint8) * 255
        c = _weighted_centroid(blob, raw, chroma)
        if c is None:
            continue
        # Concentric circles on one marker: keep the first (strongest) one.
        if any(math.hypot(c[0] - o.u, c[1] - o.v) < max(r, o.radius) for o in out):
            continue
        out.append(
            Candidate(
                c[0],
                c[1],
                float(disc.sum()),
                float(r),
                'hough',
                c[2],
                _top_edge_centre(c[3], c[0], c[1], radius_px or float(r)),
            )
        )
    return out


def detect_markers(image: np.ndarray, params: TrackerParams) -> list[Candidate]:
    """Red blobs of plausible size in a whole RGB image (automatic initialisation).

    Blobs must survive the opening, have init_min..init_max area and fill at
    least half of their bounding box (round, not a streak).
    """
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f'detect_markers: need an RGB uint8 image, got {image.dtype} {image.shape}')
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    raw = _red_mask(hsv, params.hsv)
    mask = _clean_mask(raw, params)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    out = []
    for i in range(1, n):
        x, y, w, h, area = stats[i]
        if not (params.init_min_area_px <= area <= params.init_max_area_px):
            continue
        if area < 0.5 * w * h or max(w, h) > 3 * min(w, h):
            continue
        pad = 2
        x0, y0 = max(x - pad, 0), max(y - pad, 0)
        x1, y1 = min(x + w + pad, image.shape[1]), min(y + h + pad, image.shape[0])
        blob = (labels[y0:y1, x0:x1] == i).astype(np.uint8) * 255
        c = _weighted_centroid(blob, raw[y0:y1, x0:x1], _chroma(image[y0:y1, x0:x1]))
        if c is None:
            continue
        out.append(Candidate(c[0] + x0, c[1] + y0, float(area), math.sqrt(area / math.pi), 'colour'))
    return out


def triangulate_rectified(
    uv_left: np.ndarray, uv_right: np.ndarray, fx: float, fy: float, cx: float, cy: float, baseline_m: float
) -> np.ndarray:
    """Points (n, 3) in the left rectified optical frame (m) from pixel pairs (n, 2).

    Z = fx B / d with d = u_left - u_right (seed Eq. 7); X, Y from the left pixel.
    Non-positive disparities give NaN.
    """
    uvl = np.atleast_2d(np.asarray(uv_left, dtype=float))
    uvr = np.atleast_2d(np.asarray(uv_right, dtype=float))
    d = uvl[:, 0] - uvr[:, 0]
    with np.errstate(divide='ignore', invalid='ignore'):
        z = np.where(d > 0, fx * baseline_m / d, np.nan)
    x = (uvl[:, 0] - cx) * z / fx
    y = (uvl[:, 1] - cy) * z / fy
    return np.column_stack([x, y, z])


@dataclass
class StillWaterPlane:
    """Still-water plane in the left camera frame: z_lab = normal . (X - point).

    normal: unit vector pointing up (away from the water), camera frame.
    point: a point of the plane (m).  rms_m: RMS distance of the fitted points.
    R_lab_cam, origin_cam: lab frame "tank" (x along the ground away from the
    cameras, y left, z up) expressed in the camera frame; origin below the
    baseline midpoint.
    """

    normal: np.ndarray
    point: np.ndarray
    rms_m: float
    R_lab_cam: np.ndarray
    origin_cam: np.ndarray

    def elevation(self, X_cam: np.ndarray) -> np.ndarray:
        """Height (m) above the plane of camera-frame points (..., 3)."""
        return (np.asarray(X_cam, dtype=float) - self.point) @ self.normal

    def to_lab(self, X_cam: np.ndarray) -> np.ndarray:
        """Camera-frame points (..., 3) -> lab frame (..., 3), m."""
        return (np.asarray(X_cam, dtype=float) - self.origin_cam) @ self.R_lab_cam.T


def fit_still_water(points_cam: np.ndarray, baseline_m: float = 0.0) -> StillWaterPlane:
    """Least-squares (SVD) plane through >= 3 still-water marker positions (n, 3), camera frame."""
    P = np.asarray(points_cam, dtype=float)
    P = P[np.all(np.isfinite(P), axis=1)] if P.ndim == 2 else P
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 3:
        raise ValueError(f'fit_still_water: need >= 3 finite points (n, 3), got shape {np.shape(points_cam)}')
    c = P.mean(axis=0)
    _, s, vt = np.linalg.svd(P - c)
    if s[1] < 1e-6 * max(s[0], 1e-12):
        raise ValueError('fit_still_water: the points are collinear, no plane')
    n = vt[2]
    if n[1] > 0:  # up is -y (image v points down) for any sane camera roll
        n = -n
    rms = float(np.sqrt(np.mean(((P - c) @ n) ** 2)))
    # Lab frame: x = optical axis projected on the plane, z = up.
    zc = np.array([0.0, 0.0, 1.0])
    x = zc - (zc @ n) * n
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    mid = np.array([baseline_m / 2.0, 0.0, 0.0])
    origin = mid - ((mid - c) @ n) * n
    return StillWaterPlane(normal=n, point=c, rms_m=rms, R_lab_cam=np.vstack([x, y, n]), origin_cam=origin)


def wlss_resolution(
    distance_m: float, focal_px: float, baseline_m: float, beta_rad: float, alpha_rad: float = 0.0, dn_px: float = 1.0
) -> dict[str, float]:
    """Resolution of a stereo pair (seed Eq. 2-4), m.

    E_xy = D/f dn (Eq. 2); E_z = D^2/(B f) dn (Eq. 3); E_z_lab (Eq. 4, which
    reduces to Eq. 5 for alpha = 0): alpha = angle of x_cam to x_lab, beta =
    angle of y_cam to the x_lab z_lab plane (the camera depression).
    """
    for name, v in (('distance_m', distance_m), ('focal_px', focal_px), ('baseline_m', baseline_m)):
        if not (v > 0 and math.isfinite(v)):
            raise ValueError(f'wlss_resolution: {name} must be > 0, got {v!r}')
    exy = distance_m / focal_px * dn_px
    ez = distance_m**2 / (baseline_m * focal_px) * dn_px
    ezl = math.sqrt(
        (exy * math.sin(alpha_rad)) ** 2
        + (exy * math.cos(beta_rad) * math.cos(alpha_rad)) ** 2
        + (ez * math.sin(beta_rad) * math.cos(alpha_rad)) ** 2
    )
    return {'E_xy': exy, 'E_z': ez, 'E_z_lab': ezl}


@dataclass
class MarkerSeries:
    """Gap-filled marker series of a run (n frames, m markers).

    stamps_ns (n,); names (m,); uv_left / uv_right (n, m, 2) px; xyz_cam
    (n, m, 3) m left camera frame; xyz_lab (n, m, 3) m lab frame (NaN without
    a plane); elevation (n, m) m (NaN where lost or without a plane); status
    (n, m) STATUS_*; failures_left / failures_right (m,) segmentation failures
    per camera over the n_counted frames from the first frame of the run up to
    the last row here; methods: counts of 'colour' / 'hough' detections;
    radius_px (m,): apparent marker radius learnt in the left image (NaN if
    never seen).
    """

    stamps_ns: np.ndarray
    names: list[str]
    uv_left: np.ndarray
    uv_right: np.ndarray
    xyz_cam: np.ndarray
    xyz_lab: np.ndarray
    elevation: np.ndarray
    status: np.ndarray
    failures_left: np.ndarray
    failures_right: np.ndarray
    methods: dict[str, int]
    n_counted: int = 0
    radius_px: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def t(self) -> np.ndarray:
        """Seconds since the first frame."""
        return (self.stamps_ns - self.stamps_ns[0]) * 1e-9

    def failure_rate(self) -> np.ndarray:
        """(m, 2) fraction of frames with a segmentation failure (left, right)."""
        n = max(self.n_counted or len(self.stamps_ns), 1)
        return np.column_stack([self.failures_left, self.failures_right]) / n


class _Track:
    """One marker in one camera: position, velocity (px/frame), long-term mean."""

    __slots__ = ('pos', 'vel', 'missed', 'radius', 'mean', 'areas', 'k', 'n_k')

    # EMA weight of the mean position: ~2 s at 30 fps, longer than a wave.
    MEAN_ALPHA = 1.0 / 60.0

    def __init__(self, u: float, v: float, radius: float | None) -> None:
        self.pos = np.array([u, v], dtype=float)
        self.vel = np.zeros(2)
        self.missed = 0
        self.radius = radius
        self.mean = self.pos.copy()
        self.areas: list[float] = []  # recent visible areas (centroid weight sums)
        self.k = 0.0  # calibrated centroid row - top-edge centre row
        self.n_k = 0

    def occlusion_corrected_v(self, c: Candidate, ratio: float) -> float:
        """Row of the marker centre, from the top edge when the bottom is hidden.

        The visible area of an unoccluded marker is steady; when it drops
        below ratio x its recent 80th percentile a crest hides the bottom and
        the centroid is lifted, so the centre comes from the top edge plus
        the calibrated offset k (learnt on unoccluded frames).
        """
        if not (math.isfinite(c.weight) and math.isfinite(c.v_top)):
            return c.v
        self.areas.append(c.weight)
        if len(self.areas) > 150:
            del self.areas[0]
        ref = float(np.percentile(self.areas, 80))
        if c.weight >= ratio * ref:
            # Unoccluded: learn the offset (running mean, then EMA).
            self.n_k += 1
            self.k += (c.v - c.v_top - self.k) / min(self.n_k, 50)
            return c.v
        if self.n_k < 10:
            return c.v
        return c.v_top + self.k

    def predict(self) -> np.ndarray:
        # A moored marker oscillates about its mooring point: after a few
        # missed frames its mean position is a better guess than dead
        # reckoning from the last velocity.
        if self.missed <= 2:
            return self.pos + self.vel * (self.missed + 1)
        return self.mean.copy()

    def growth(self) -> float:
        """Box / gate growth factor while the marker is missing."""
        return min(1.0 + 0.25 * self.missed, 2.5)


class MarkerTracker:
    """Stereo floating-marker tracker (see module docstring).

    K_left / P_right: rectified intrinsics (3x3) and the right projection
    (3x4, P[0,3] = -fx*B).  boxes_left / boxes_right: optional (m, 2) initial
    box centres (px, same marker order in both); without them the first
    update() finds the markers (rows from the top, left to right in each row).
    plane: still-water plane; without it elevations are NaN until
    calibrate_still_water() is called.
    """

    def __init__(
        self,
        K_left: np.ndarray,
        P_right: np.ndarray,
        params: TrackerParams | None = None,
        boxes_left: np.ndarray | None = None,
        boxes_right: np.ndarray | None = None,
        names: list[str] | None = None,
        plane: StillWaterPlane | None = None,
    ) -> None:
        self.params = params or TrackerParams()
        self.params.validate()
        K = np.asarray(K_left, dtype=float)
        P = np.asarray(P_right, dtype=float)
        if K.shape != (3, 3) or P.shape != (3, 4):
            raise ValueError(f'MarkerTracker: K must be 3x3 and P_right 3x4, got {K.shape}, {P.shape}')
        if not (K[0, 0] > 0 and K[1, 1] > 0):
            raise ValueError('MarkerTracker: K has a non-positive focal length')
        self.fx, self.fy, self.cx, self.cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
        self.baseline = -P[0, 3] / P[0, 0]
        if not (self.baseline > 0):
            raise ValueError(f'MarkerTracker: P_right[0,3] must be -fx*B with B > 0, got {P[0, 3]}')
        self.plane = plane
        self._names = names
        self.tracks: list[list[_Track]] | None = None
        if (boxes_left is None) != (boxes_right is None):
            raise ValueError('MarkerTracker: give both boxes_left and boxes_right, or neither')
        if boxes_left is not None:
            bl = np.asarray(boxes_left, dtype=float).reshape(-1, 2)
            br = np.asarray(boxes_right, dtype=float).reshape(-1, 2)
            if bl.shape != br.shape or len(bl) == 0:
                raise ValueError('MarkerTracker: boxes_left and boxes_right must both be (m, 2), m >= 1')
            self.tracks = [[_Track(u, v, None) for u, v in bl], [_Track(u, v, None) for u, v in br]]
        # Per-frame buffers from frame self._base on (absolute frame indices count from the first
        # frame of the run); pop_final() releases the frames before the window it can still need.
        self._base = 0
        self._stamps: list[int] = []
        self._uv: list[np.ndarray] = []  # (2, m, 2) per frame, NaN when missing
        self._failures: list[tuple[np.ndarray, np.ndarray]] = []  # cumulative (left, right) per frame
        self._recent_stamps: deque[int] = deque(maxlen=10)  # the camera period, fill_missing_frames()
        self._last_failures: tuple[np.ndarray, np.ndarray] | None = None  # cumulative up to the newest frame
        self._method = {'colour': 0, 'hough': 0}
        self._popped = 0  # frames already returned by pop_final()

    # ---------------------------------------------------------------- set-up
    @property
    def n_markers(self) -> int:
        return 0 if self.tracks is None else len(self.tracks[0])

    @property
    def n_frames(self) -> int:
        """Frames recorded so far (processed, skipped or missing), from the first of the run."""
        return self._base + len(self._uv)

    @property
    def buffered_frames(self) -> int:
        """Frames whose pixel positions are held: all of them offline; online, 2 (max_gap + 1)
        after each pop_final(), plus the frames recorded since."""
        return len(self._uv)

    @property
    def names(self) -> list[str]:
        if self._names is not None and len(self._names) == self.n_markers:
            return list(self._names)
        return [f'M{i + 1}' for i in range(self.n_markers)]

    def initialise(self, left: np.ndarray, right: np.ndarray) -> int:
        """Find the markers in a stereo pair and create one track per marker.

        Left/right blobs are paired by linear assignment with cost |dv| (must
        be within epipolar_tol) plus the disparity (smallest positive one
        wins: the baseline disparity is smaller than the marker spacing).
        Returns the number of markers found; raises ValueError if none.
        """
        p = self.params
        cl, cr = detect_markers(left, p), detect_markers(right, p)
        if not cl or not cr:
            raise ValueError(f'MarkerTracker: no red markers found ({len(cl)} left, {len(cr)} right)')
        cost = np.full((len(cl), len(cr)), 1e9)
        for i, a in enumerate(cl):
            for j, b in enumerate(cr):
                d = a.u - b.u
                dv = abs(a.v - b.v)
                if d > 0 and dv <= 2 * p.epipolar_tol_px:
                    cost[i, j] = d + 10.0 * dv
        ri, ci = linear_sum_assignment(cost)
        pairs = [(cl[i], cr[j]) for i, j in zip(ri, ci) if cost[i, j] < 1e9]
        if not pairs:
            raise ValueError('MarkerTracker: no left/right marker pairs on common rows')
        # Order: rows from the top (clusters in v), left to right within a row.
        pairs.sort(key=lambda ab: ab[0].v)
        rows: list[list] = [[pairs[0]]]
        for ab in pairs[1:]:
            gap = ab[0].v - rows[-1][-1][0].v
            if gap > max(20.0, 4.0 * ab[0].radius):
                rows.append([ab])
            else:
                rows[-1].append(ab)
        ordered = [ab for row in rows for ab in sorted(row, key=lambda ab: ab[0].u)]
        self.tracks = [
            [_Track(a.u, a.v, a.radius) for a, _ in ordered],
            [_Track(b.u, b.v, b.radius) for _, b in ordered],
        ]
        return len(ordered)

    # ------------------------------------------------------------- per frame
    def _track_camera(self, img: np.ndarray, tracks: list[_Track]) -> np.ndarray:
        """Update one camera's tracks; returns (m, 2) centroids, NaN when missing."""
        p = self.params
        h, w = img.shape[:2]
        cands: list[Candidate] = []
        preds = np.array([t.predict() for t in tracks])
        gates = np.array([p.gate_px * t.growth() ** 2 for t in tracks])
        for t, pr in zip(tracks, preds):
            half = int(round(p.box_half_px * t.growth()))
            u0, v0 = int(round(pr[0])) - half, int(round(pr[1])) - half
            x0, y0 = max(u0, 0), max(v0, 0)
            x1, y1 = min(u0 + 2 * half + 1, w), min(v0 + 2 * half + 1, h)
            if x1 - x0 < 3 or y1 - y0 < 3:
                continue
            for c in segment_box(img[y0:y1, x0:x1], p, t.radius):
                c.u += x0
                c.v += y0
                c.v_top += y0
                # Boxes overlap near neighbours: keep one copy of a candidate.
                if not any(abs(c.u - o.u) < 1.0 and abs(c.v - o.v) < 1.0 for o in cands):
                    cands.append(c)
        out = np.full((len(tracks), 2), np.nan)
        if cands:
            cu = np.array([[c.u, c.v] for c in cands])
            cost = np.linalg.norm(preds[:, None, :] - cu[None, :, :], axis=2)
            big = 1e6
            cost_g = np.where(cost <= gates[:, None], cost, big)
            ri, ci = linear_sum_assignment(cost_g)
            for i, j in zip(ri, ci):
                if cost_g[i, j] >= big:
                    continue
                out[i] = cu[j]
                self._method[cands[j].method] += 1
                if tracks[i].radius is None and cands[j].method == 'colour':
                    tracks[i].radius = cands[j].radius  # learnt from the first blob
                if p.occlusion_correction:
                    out[i, 1] = tracks[i].occlusion_corrected_v(cands[j], p.occlusion_area_ratio)
        for i, t in enumerate(tracks):
            if np.isfinite(out[i, 0]):
                new = out[i]
                # Velocity only from consecutive detections (moored markers
                # oscillate: a stale velocity would carry the box away).
                t.vel = (new - t.pos) if t.missed == 0 else np.zeros(2)
                t.pos = new
                t.missed = 0
                t.mean += t.MEAN_ALPHA * (new - t.mean)
            else:
                t.missed += 1
                if t.missed > p.max_gap:
                    t.vel = np.zeros(2)
        return out

    def update(self, left: np.ndarray, right: np.ndarray, stamp_ns: int) -> np.ndarray:
        """Process one rectified RGB stereo pair; returns (m, 3) camera-frame points (NaN: missing)."""
        for name, im in (('left', left), ('right', right)):
            if im.ndim != 3 or im.shape[2] != 3 or im.dtype != np.uint8:
                raise ValueError(f'MarkerTracker.update: {name} must be RGB uint8, got {im.dtype} {im.shape}')
        if left.shape != right.shape:
            raise ValueError(f'MarkerTracker.update: image sizes differ {left.shape} vs {right.shape}')
        if self._recent_stamps and stamp_ns <= self._recent_stamps[-1]:
            raise ValueError(f'MarkerTracker.update: stamp {stamp_ns} ns not after {self._recent_stamps[-1]} ns')
        if self.tracks is None:
            self.initialise(left, right)
        uvl = self._track_camera(left, self.tracks[0])
        uvr = self._track_camera(right, self.tracks[1])
        self._append_frame(int(stamp_ns), np.stack([uvl, uvr]))
        return self._points(uvl, uvr)

    def skip(self, stamp_ns: int) -> None:
        """Record a frame that never arrived (a camera or transport drop) at ``stamp_ns``.

        Every marker counts as missing in it, so the series interpolates it when the gap is
        short (<= max_gap frames) and marks it LOST when not, exactly as for a marker that
        was not found; the failure counts include it.
        """
        if self._recent_stamps and stamp_ns <= self._recent_stamps[-1]:
            raise ValueError(f'MarkerTracker.skip: stamp {stamp_ns} ns not after {self._recent_stamps[-1]} ns')
        if self.tracks is None:
            raise ValueError('MarkerTracker.skip: no marker initialised yet')
        self._append_frame(int(stamp_ns), np.full((2, self.n_markers, 2), np.nan))
        for side in self.tracks:
            for t in side:
                t.missed += 1

    def _append_frame(self, stamp_ns: int, uv: np.ndarray) -> None:
        """Store one frame's stamp, (2, m, 2) positions and the running failure counts up to it
        (so that publishing a frame costs the same after an hour as after a second)."""
        missing = np.isnan(uv[:, :, 0]).astype(np.int64)  # (2, m)
        prev = self._last_failures or (np.zeros(uv.shape[1], np.int64),) * 2
        self._last_failures = (prev[0] + missing[0], prev[1] + missing[1])
        self._failures.append(self._last_failures)
        self._stamps.append(stamp_ns)
        self._recent_stamps.append(stamp_ns)
        self._uv.append(uv)

    def _release_before(self, frame: int) -> None:
        """Drop the buffered frames before absolute index ``frame`` (online use)."""
        k = frame - self._base
        if k > 0:
            del self._stamps[:k], self._uv[:k], self._failures[:k]
            self._base = frame

    def fill_missing_frames(self, stamp_ns: int) -> int:
        """Before the frame at ``stamp_ns``: record as missing (see :meth:`skip`) the frames the
        camera's period says should have come since the last one; returns how many.

        The period is the shortest stamp step of the last ten frames (frames dropped on the way
        only ever lengthen a step).
        """
        if len(self._recent_stamps) < 2 or self.tracks is None:
            return 0
        recent = np.diff(np.array(self._recent_stamps, dtype=np.int64))
        period = int(recent.min())
        if period <= 0:
            return 0
        last = self._recent_stamps[-1]
        n_missing = int(round((stamp_ns - last) / period)) - 1
        for k in range(1, n_missing + 1):
            self.skip(last + k * period)
        return max(n_missing, 0)

    def _points(self, uvl: np.ndarray, uvr: np.ndarray) -> np.ndarray:
        ok = np.isfinite(uvl[:, 0]) & np.isfinite(uvr[:, 0])
        ok &= np.abs(uvl[:, 1] - uvr[:, 1]) <= self.params.epipolar_tol_px
        X = triangulate_rectified(uvl, uvr, self.fx, self.fy, self.cx, self.cy, self.baseline)
        X[~ok] = np.nan
        return X

    # --------------------------------------------------------------- results
    def calibrate_still_water(self, first: int = 0, last: int | None = None) -> StillWaterPlane:
        """Fit the still-water plane to the markers' mean positions over frames [first, last)
        (indices from the first frame of the run; online, call it before pop_final() releases them)."""
        if not self._uv:
            raise ValueError('calibrate_still_water: no frames processed yet')
        if first < self._base:
            raise ValueError(f'calibrate_still_water: frames before {self._base} were released by pop_final()')
        uv = np.array(self._uv[first - self._base : None if last is None else max(last - self._base, 0)])
        if uv.size == 0:
            raise ValueError('calibrate_still_water: empty frame range')
        X = np.array([self._points(f[0], f[1]) for f in uv])
        with np.errstate(invalid='ignore'):
            cnt = np.isfinite(X[..., 0]).sum(axis=0)
            mean = np.where(cnt[:, None] > 0, np.nansum(X, axis=0) / np.maximum(cnt, 1)[:, None], np.nan)
        self.plane = fit_still_water(mean, self.baseline)
        return self.plane

    def series(self) -> MarkerSeries:
        """All processed frames with short gaps interpolated and long gaps LOST."""
        if not self._uv:
            raise ValueError('MarkerTracker.series: no frames processed yet')
        if self._base:
            raise ValueError(
                f'MarkerTracker.series: frames before {self._base} were released by pop_final() '
                '(use one or the other: series() offline, pop_final() online)'
            )
        return self._series(0, len(self._uv), 0)

    def pop_final(self) -> MarkerSeries | None:
        """Frames whose status can no longer change, not returned before (online use).

        Frame k is final once max_gap + 1 later frames exist: a gap through k
        has then either closed (interpolated if short) or exceeded max_gap
        (LOST).  So a node publishes with a delay of max_gap + 1 frames.
        failures_* are cumulative from the first frame to the last returned.
        Returns None when no new frame is final.  The frames no later call can
        need are then released: memory stays bounded however long the run.
        """
        n = self.n_frames
        last = n - (self.params.max_gap + 1)  # exclusive end of final frames
        if last <= self._popped:
            return None
        # A window starting max_gap + 1 frames before the first new frame sees
        # every gap that can still matter for it (any longer one is LOST either way).
        w0 = max(0, self._popped - self.params.max_gap - 1)
        out = self._series(w0, n, self._popped - w0, last - w0)
        self._popped = last
        self._release_before(max(0, last - self.params.max_gap - 1))
        return out

    def _series(self, w0: int, w1: int, keep0: int, keep1: int | None = None) -> MarkerSeries:
        """Gap-filled series over absolute frames [w0, w1), returning rows [keep0, keep1) of it."""
        b0, b1 = w0 - self._base, w1 - self._base
        uv = np.array(self._uv[b0:b1])  # (n, 2, m, 2)
        n, _, m, _ = uv.shape
        k1 = n if keep1 is None else keep1
        upto = w0 + k1  # failures counted from frame 0
        fail_l, fail_r = self._failures[upto - 1 - self._base]
        X = np.array([self._points(f[0], f[1]) for f in uv])  # (n, m, 3)
        status = np.full((n, m), STATUS_MEASURED, dtype=np.uint8)
        uvl, uvr = uv[:, 0].copy(), uv[:, 1].copy()
        idx = np.arange(n)
        for j in range(m):
            ok = np.isfinite(X[:, j, 0])
            bad = ~ok
            if not bad.any():
                continue
            # Runs of missing frames.
            edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
            starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
            for s, e in zip(starts, ends):
                inner = s > 0 and e < n and (e - s) <= self.params.max_gap
                if inner:
                    a, b = s - 1, e
                    frac = (idx[s:e] - a) / (b - a)
                    X[s:e, j] = X[a, j] + frac[:, None] * (X[b, j] - X[a, j])
                    uvl[s:e, j] = uvl[a, j] + frac[:, None] * (uvl[b, j] - uvl[a, j])
                    uvr[s:e, j] = uvr[a, j] + frac[:, None] * (uvr[b, j] - uvr[a, j])
                    status[s:e, j] = STATUS_INTERPOLATED
                else:
                    X[s:e, j] = np.nan
                    uvl[s:e, j] = np.nan
                    uvr[s:e, j] = np.nan
                    status[s:e, j] = STATUS_LOST
        if self.plane is not None:
            lab = self.plane.to_lab(X)
            elev = self.plane.elevation(X)
        else:
            lab = np.full_like(X, np.nan)
            elev = np.full((n, m), np.nan)
        sl = slice(keep0, k1)
        return MarkerSeries(
            stamps_ns=np.array(self._stamps[b0:b1], dtype=np.int64)[sl],
            names=self.names,
            uv_left=uvl[sl],
            uv_right=uvr[sl],
            xyz_cam=X[sl],
            xyz_lab=lab[sl],
            elevation=elev[sl],
            status=status[sl],
            failures_left=fail_l,
            failures_right=fail_r,
            methods=dict(self._method),
            n_counted=upto,
            radius_px=np.array([np.nan if t.radius is None else t.radius for t in self.tracks[0]]),
        )
