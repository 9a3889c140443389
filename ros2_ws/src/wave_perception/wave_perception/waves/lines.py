"""Wave-crest lines from a stereo disparity map (or its confidence map, or the grey image).

Seed 001: seen from a low camera, a wave crest hides the water behind it from one of the two
cameras, so the disparity map has an occlusion hole (invalid disparity) just above every
significant crest in the image, or a near-to-far disparity jump where the water behind is still
matched.  The crest is the lower boundary of the hole or jump.  :meth:`WaveLineDetector.detect`:

1. edge map below the horizon: hole and jump edges (``disparity``), or Canny on the confidence map
   (where confidence rises downwards) or on the grey image (``confidence``, ``rgb``);
2. Hough segments refitted by total least squares to their edge pixels, collinear ones merged and
   grown over their edge runs (compiled: :mod:`line_segments`);
3. horizon filter; direction filter against the tracked dominant direction (deep-water crests run
   nearly parallel; angles from the horizon's normal, so camera roll is not a new wave direction);
4. per line: range and bearing on the sea plane, hole area and size class (relative to the recent
   holes), crest height above the trough in front, score.  Lines shorter than
   ``min_crest_length_m`` on the sea are dropped: near the camera 30 px are a few cm of water.

Range: an affine fit of the disparity 2-6 px below (in front of) the line, read 1 px below it (the
rows at the boundary carry the far side's lower disparity); without disparity h / tan(depression).
Off by default, each for a measured cost: ridges of crests that hide nothing, jumps measured over
the sea's own gradient, ``max_range_m``, ``min_crest_height_m``.  Pixels: rectified left image,
u right, v down; Hough as OpenCV (u cos theta + v sin theta = rho, theta in [0, pi)).  Ranges in m
from the camera on the mean water plane, bearings in rad (base_link, 0 ahead, + port); attitude
and sea-plane geometry: :mod:`wave_perception.geometry.sea_plane`.  Measurements: docs/waves.md.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from wave_perception.geometry.sea_plane import (
    CameraModel,
    attitude_from_horizon,
    camera_rotation,
    horizon_from_attitude,
    project_sea_point,
    range_from_disparity,
    sea_point,
)
from wave_perception.stereo.matcher import StereoGeometry
from wave_perception.waves import line_segments

# WaveLine.msg constants
SIZE_UNKNOWN, SIZE_SMALL, SIZE_MEDIUM, SIZE_LARGE = 0, 1, 2, 3
RANGE_NONE, RANGE_FROM_DISPARITY, RANGE_FROM_HORIZON = 0, 1, 2
# WaveLineArray.msg constants
SOURCE_DISPARITY, SOURCE_CONFIDENCE, SOURCE_RGB = 0, 1, 2
SOURCES = {'disparity': SOURCE_DISPARITY, 'confidence': SOURCE_CONFIDENCE, 'rgb': SOURCE_RGB}


# --------------------------------------------------------------------------- results
@dataclass
class DetectedLine:
    """One crest line; fields and units as wave_stereo_msgs/WaveLine."""

    u1: float  # px
    v1: float  # px
    u2: float  # px
    v2: float  # px
    rho: float  # px, Hough normal distance from the image origin
    theta: float  # rad, Hough normal angle from +u towards +v, [0, pi)
    range: float = float('nan')  # m, horizontal range of the midpoint on the sea plane
    range_std: float = float('nan')  # m
    bearing: float = float('nan')  # rad, base_link, 0 ahead, + port
    range_source: int = RANGE_NONE
    occlusion_area: float = 0.0  # px^2, hole right behind the crest (0 = none found)
    size_class: int = SIZE_UNKNOWN
    score: float = 0.0  # [0, 1]
    crest_height: float = float('nan')  # m, crest above the trough in front of it (NaN = unknown)
    # m, along the heading from the camera to where the crest line crosses the boat's track (NaN:
    # unknown, or the crest runs within 30 deg of the heading)
    track_range: float = float('nan')

    @property
    def length(self) -> float:
        """px, segment length."""
        return math.hypot(self.u2 - self.u1, self.v2 - self.v1)


@dataclass
class DetectionResult:
    """All lines of one image; fields as wave_stereo_msgs/WaveLineArray (header.stamp = stamp_s)."""

    stamp_s: float | None
    source: int
    dominant_theta: float  # rad, image Hough angle of the tracked dominant crest direction (NaN)
    horizon_used: bool
    camera_height: float  # m
    lines: list[DetectedLine] = field(default_factory=list)
    n_candidates: int = 0  # lines before the horizon and direction filters
    n_rejected_direction: int = 0


# --------------------------------------------------------------------------- parameters
@dataclass
class WaveLineParams:
    """Detector parameters (px unless stated)."""

    source: str = 'disparity'  # 'disparity' | 'confidence' | 'rgb'
    # --- holes and edges
    confidence_threshold: float = 0.2  # confidence below this = invalid / low-confidence hole
    hole_min_area: int = 30  # px^2, smaller invalid regions are matcher noise
    drop_holes_touching_horizon: bool = False  # with a horizon: also drop invalid regions that reach it (far field)
    #   (off: near the horizon the crest shadows join that region, docs/waves.md#holes-that-reach-the-horizon;
    #   without a horizon, regions touching the image top, the sky, are always dropped)
    jump_min_px: float = 0.2  # px, minimum near-to-far disparity step (0 disables jumps)
    jump_rel: float = 0.08  # step must also exceed this fraction of the near disparity
    #   (set for the matcher's sub-pixel equalisation: docs/waves.md#jump-thresholds)
    jump_over_sea_gradient: bool = False  # measure the step beyond a flat sea's own row-to-row growth
    #   (off: it costs recall and TTI on wavy seas, docs/waves.md#jump-over-the-sea-gradient)
    ridge_prominence_m: float = 0.0  # m, disparity source: mark crest ridges this prominent (0 = off)
    #   (elevation maxima standing this far above the troughs on both sides along a column: crests
    #   that hide no water; off: its lines cost the 2 s TTI, docs/waves.md#ridges)
    ridge_smooth_px: int = 4  # px, half-width of the horizontal average of the elevation for ridges
    ridge_max_gap_px: int = 3  # px, invalid rows a ridge's column profile may skip
    blur_sigma: float = 1.0  # px, Gaussian blur before Canny (confidence / rgb)
    canny_low: float = 40.0  # Canny hysteresis thresholds on 8-bit images
    canny_high: float = 120.0
    edge_orientation_tol_deg: float = 45.0  # confidence/rgb: keep edges whose gradient is within
    #   this angle of the horizon normal (crests run roughly along the horizon); 90 keeps all
    # --- Hough
    hough_mode: str = 'probabilistic'  # 'standard' | 'probabilistic'
    rho_res: float = 1.0  # px
    theta_res_deg: float = 0.5  # deg
    votes: int = 30  # accumulator threshold (edge pixels on the line)
    min_length: float = 30.0  # px, shortest segment kept
    max_gap: float = 16.0  # px, largest gap inside one segment
    max_hough_lines: int = 60  # strongest peaks (standard) / longest segments (probabilistic) kept
    fit_band_px: float = 2.0  # px, edge pixels within this distance refine a segment
    # --- collinear merge
    merge_theta_deg: float = 4.0
    merge_rho_px: float = 4.0  # perpendicular distance of the other segment's endpoints
    merge_gap_px: float = 40.0  # along-line gap between the segments
    max_lines: int = 30
    max_range_m: float = 0.0  # m, with a horizon: water farther than this on the sea plane is not searched; 0 = all
    #   (a speed option, off: with the compiled stages it saves little, docs/waves.md#max-range)
    min_crest_length_m: float = 3.0  # m, shortest line on the sea plane (px length x range / fx); 0 = off
    #   (about 1/5 of the dominant wavelength, 14 m at Tp 3 s; docs/waves.md#min-crest-length)
    # --- crest height (from the disparity in front of the line)
    crest_height_window_m: float = 7.0  # m, the trough is sought this far in front of the crest
    #   (about half the dominant wavelength, 14 m at Tp 3 s)
    crest_height_rows: int = 96  # px, at most this many rows below the line are read
    min_crest_height_m: float = 0.0  # m, lines whose crest height is known and lower are dropped; 0 = off
    #   (off: it costs recall, per line the heights of low and scored crests overlap; the tracker
    #   leaves low lines out instead, docs/waves.md#crest-height)
    # --- horizon
    horizon_margin_px: float = 2.0  # lines must lie this far below the horizon
    # --- direction filter
    direction_filter: bool = True
    direction_tol_deg: float = 15.0  # max |theta - dominant| (axial)
    direction_gain: float = 0.2  # per-frame gain of the running circular mean (0..1]
    direction_reset_frames: int = 10  # frames with candidates but no accepted line -> re-acquire
    # --- size classes
    size_metric: str = 'area'  # 'area' (seed) | 'area_range2' (area * (range/10 m)^2)
    size_quantiles: tuple[float, float] = (
        1.0 / 3.0,
        2.0 / 3.0,
    )  # two floats: hole-size quantiles between small / medium / large
    size_history: int = 60  # holes remembered for the quantiles
    size_min_history: int = 3  # fewer holes -> SIZE_UNKNOWN
    # --- ranging
    disparity_band_px: tuple[float, float] = (
        2.0,
        6.0,
    )  # px, two floats: the band of rows below the line whose disparity ranges it
    #   (a wider band trades accuracy at 3-5 s for coverage at 2 s: docs/waves.md#disparity-band-and-read-offset)
    disparity_read_px: float = 1.0  # px, the band's disparity fit is read this far below the line
    #   (the rows next to the line carry the far side's lower disparity: read on the line, ranges
    #   come out too far; docs/waves.md#disparity-band-and-read-offset)
    disparity_min_samples: int = 5
    disparity_std_px: float = 0.3  # px, 1-sigma disparity noise
    line_std_px: float = 1.0  # px, 1-sigma crest position along v
    horizon_std_px: float = 0.5  # px, 1-sigma horizon position
    nominal_attitude_std_deg: float = 2.0  # deg, attitude 1-sigma when no horizon is given
    height_std_m: float = 0.05  # m, camera height 1-sigma (heave)
    score_full_length_px: float = 150.0  # segments at least this long get full length credit

    def validate(self) -> None:
        """Raise ValueError naming the first bad parameter."""
        if self.source not in SOURCES:
            raise ValueError(f'params: source must be one of {sorted(SOURCES)}, got {self.source!r}')
        if self.hough_mode not in ('standard', 'probabilistic'):
            raise ValueError(f"params: hough_mode must be 'standard' or 'probabilistic', got {self.hough_mode!r}")
        if self.size_metric not in ('area', 'area_range2'):
            raise ValueError(f"params: size_metric must be 'area' or 'area_range2', got {self.size_metric!r}")
        for name in (
            'rho_res',
            'theta_res_deg',
            'min_length',
            'max_gap',
            'fit_band_px',
            'direction_tol_deg',
            'score_full_length_px',
            'merge_theta_deg',
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f'params: {name} must be > 0, got {getattr(self, name)}')
        if self.votes < 1 or self.max_lines < 1 or self.size_history < 1:
            raise ValueError('params: votes, max_lines and size_history must be >= 1')
        if not 0.0 < self.direction_gain <= 1.0:
            raise ValueError(f'params: direction_gain must be in (0, 1], got {self.direction_gain}')
        for name in ('size_quantiles', 'disparity_band_px'):
            if len(getattr(self, name)) != 2:
                raise ValueError(f'params: {name} must be two numbers, got {getattr(self, name)}')
        q1, q2 = self.size_quantiles
        if not 0.0 < q1 < q2 < 1.0:
            raise ValueError(f'params: size_quantiles must satisfy 0 < q1 < q2 < 1, got {self.size_quantiles}')
        if not self.max_range_m >= 0:
            raise ValueError(f'params: max_range_m must be >= 0 (0 = no limit), got {self.max_range_m}')
        if not self.ridge_prominence_m >= 0:
            raise ValueError(f'params: ridge_prominence_m must be >= 0 (0 = off), got {self.ridge_prominence_m}')
        if self.ridge_smooth_px < 0 or self.ridge_max_gap_px < 0:
            raise ValueError(
                f'params: ridge_smooth_px and ridge_max_gap_px must be >= 0, got '
                f'{self.ridge_smooth_px}, {self.ridge_max_gap_px}'
            )
        if not (self.crest_height_window_m > 0 and self.crest_height_rows >= 4 and self.min_crest_height_m >= 0):
            raise ValueError(
                f'params: need crest_height_window_m > 0, crest_height_rows >= 4 and '
                f'min_crest_height_m >= 0, got {self.crest_height_window_m}, '
                f'{self.crest_height_rows}, {self.min_crest_height_m}'
            )
        if not self.min_crest_length_m >= 0:
            raise ValueError(f'params: min_crest_length_m must be >= 0, got {self.min_crest_length_m}')
        if not (self.merge_rho_px >= 0 and self.merge_gap_px >= 0):
            raise ValueError(
                f'params: merge_rho_px and merge_gap_px must be >= 0, got {self.merge_rho_px}, {self.merge_gap_px}'
            )
        if self.disparity_min_samples < 3:
            raise ValueError(
                f'params: disparity_min_samples must be >= 3 (an affine fit), got {self.disparity_min_samples}'
            )
        b0, b1 = self.disparity_band_px
        if not 0 <= b0 <= b1:
            raise ValueError(f'params: disparity_band_px must satisfy 0 <= lo <= hi, got {self.disparity_band_px}')
        if not 0 <= self.disparity_read_px <= b1:
            raise ValueError(
                f'params: disparity_read_px must lie in [0, {b1}] (no farther below the line '
                f'than the band reaches), got {self.disparity_read_px}'
            )


# --------------------------------------------------------------------------- the detector's camera
def camera_from_projections(
    left_p,
    right_p,
    baseline_m: float,
    camera_height_m: float,
    nominal_roll: float = 0.0,
    nominal_pitch: float = 0.0,
) -> CameraModel:
    """The rectified first camera over the sea from the pair's 3x4 projections (CameraInfo.p, 12
    numbers row-major; right_p None: a horizontal rig): the pinhole of the first P, disparity along v
    when the second camera sits below the first.  baseline_m: m (DisparityImage.t); camera_height_m:
    m above mean water; nominal attitude in rad (geometry.sea_plane conventions)."""
    axis = 'u'
    if right_p is not None:
        axis = 'v' if StereoGeometry.from_projections(left_p, right_p).vertical else 'u'
    p = [float(x) for x in left_p]
    return CameraModel(
        p[0], p[5], p[2], p[6], abs(float(baseline_m)), float(camera_height_m), nominal_roll, nominal_pitch, axis
    )


# --------------------------------------------------------------------------- helpers
def _axial_diff(a, b):
    """Smallest difference of axial angles (period pi), rad, in [-pi/2, pi/2)."""
    return (np.asarray(a) - b + np.pi / 2) % np.pi - np.pi / 2


def _hough_from_points(u1: float, v1: float, u2: float, v2: float) -> tuple[float, float]:
    """(rho, theta) of the line through two points, OpenCV convention, theta in [0, pi)."""
    nu, nv = -(v2 - v1), (u2 - u1)
    theta = math.atan2(nv, nu)
    if theta < 0:
        theta += math.pi
    if theta >= math.pi:
        theta -= math.pi
    rho = u1 * math.cos(theta) + v1 * math.sin(theta)
    return rho, theta


class _Segment:
    """A crest segment (px, crop coordinates): endpoints ordered by u, length, edge coverage."""

    __slots__ = ('p0', 'p1', 'length', 'coverage')

    def __init__(self, row: np.ndarray):
        self.p0 = np.array([row[line_segments.P0U], row[line_segments.P0V]])
        self.p1 = np.array([row[line_segments.P1U], row[line_segments.P1V]])
        self.length = float(row[line_segments.LENGTH])
        self.coverage = float(row[line_segments.COVERAGE])


# --------------------------------------------------------------------------- detector
class WaveLineDetector:
    """Hough crest-line detector with a tracked dominant direction and size-class history.

    State kept between calls: the dominant direction (unit vector of the doubled angle) and the
    last ``size_history`` hole sizes.  :meth:`reset` clears both.
    """

    def __init__(self, params: WaveLineParams | None = None):
        self.params = params or WaveLineParams()
        self.params.validate()
        self._dom: np.ndarray | None = None  # (cos 2a, sin 2a), a = theta relative to horizon normal
        self._frames_without = 0
        self._sizes: deque[float] = deque(maxlen=self.params.size_history)
        self.last_edges: np.ndarray | None = None  # bool edge map of the last call (debugging;
        #   rows from last_row0 down: the detector works below the horizon only)
        self.last_row0 = 0
        self.last_holes: np.ndarray | None = None  # bool hole mask of the last call (conf.)
        self._normal = np.array([0.0, 1.0])

    def reset(self) -> None:
        """Forget the dominant direction and the hole-size history."""
        self._dom = None
        self._frames_without = 0
        self._sizes.clear()

    @property
    def dominant_relative(self) -> float:
        """rad, tracked dominant angle relative to the horizon normal (+ pi/2), NaN until known."""
        if self._dom is None:
            return float('nan')
        return float((math.atan2(self._dom[1], self._dom[0]) / 2.0) % math.pi)

    # ------------------------------------------------------------------ edges
    def _check_inputs(self, image, mask, disparity):
        if not isinstance(image, np.ndarray) or image.size == 0:
            raise ValueError('image: expected a non-empty numpy array')
        src = self.params.source
        if src == 'rgb':
            if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (1, 3, 4)):
                raise ValueError(f"image: expected HxW or HxWx{{1,3,4}} for source 'rgb', got {image.shape}")
        elif image.ndim != 2:
            raise ValueError(f'image: expected a 2-D {src} map, got shape {image.shape}')
        if not np.issubdtype(image.dtype, np.number):
            raise ValueError(f'image: expected a numeric array, got dtype {image.dtype}')
        hw = image.shape[:2]
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != hw:
                raise ValueError(f'mask: shape {mask.shape} does not match image {hw}')
        if disparity is not None:
            disparity = np.asarray(disparity)
            if disparity.shape != hw:
                raise ValueError(f'disparity: shape {disparity.shape} does not match image {hw}')
        return mask, disparity

    def _holes(self, invalid: np.ndarray, below: np.ndarray | None, top_band: np.ndarray):
        """Connected invalid regions that qualify as occlusion holes: (labels, areas, keep mask)."""
        p = self.params
        if below is not None:
            invalid = invalid & below
        n, labels, stats, _ = cv2.connectedComponentsWithStats(invalid.view(np.uint8), connectivity=8)
        areas = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
        ok = areas >= p.hole_min_area
        ok[0] = False
        if below is None or p.drop_holes_touching_horizon:
            # without a horizon the invalid region at the image top is the sky: its lower edge is
            # the horizon, not a crest
            ok[np.unique(labels[top_band])] = False
        ok[0] = False
        return labels, areas, ok

    def _edges(self, image, mask, below, top_band, vh, ridge_scale):
        """Edge map (bool), labels, areas, ok-labels, and the disparity map used for ranging.
        vh: horizon row of each column (px); ridge_scale: m px^2 of elevation per (row x 1/d)."""
        p = self.params
        src = p.source
        h, w = image.shape[:2]
        if src == 'disparity':
            d = np.ascontiguousarray(image, dtype=np.float32)
            with np.errstate(invalid='ignore'):
                valid = d > 0  # False for NaN too
            if mask is not None:
                valid &= (mask >= p.confidence_threshold) if mask.dtype.kind == 'f' else mask.astype(bool)
            invalid = ~valid
            labels, areas, ok = self._holes(invalid, below, top_band)
            below_or_all = np.ones((h, w), bool) if below is None else below
            edges = line_segments.disparity_edges(
                d,
                valid,
                labels,
                ok,
                below_or_all,
                float(p.jump_min_px),
                float(p.jump_rel),
                vh,
                bool(p.jump_over_sea_gradient),
            )
            if p.ridge_prominence_m > 0:
                # crests that hide nothing (near ones, seen from above) leave no hole or jump
                edges |= line_segments.elevation_ridges(
                    d,
                    valid,
                    below_or_all,
                    vh,
                    ridge_scale,
                    float(p.ridge_prominence_m),
                    int(p.ridge_smooth_px),
                    int(p.ridge_max_gap_px),
                )
            hole = None  # not materialised (saves a full-image lookup)
            dmap = np.where(valid, d, np.nan) if mask is not None else d
            return edges, labels, areas, ok, hole, dmap
        if src == 'confidence':
            c = image.astype(np.float32, copy=False)
            c = np.where(np.isfinite(c), c, 0.0)
            c8 = np.clip(c * 255.0, 0, 255).astype(np.uint8)
            if p.blur_sigma > 0:
                c8 = cv2.GaussianBlur(c8, (0, 0), p.blur_sigma)
            edges = cv2.Canny(c8, p.canny_low, p.canny_high) > 0
            gx = cv2.Sobel(c8, cv2.CV_32F, 1, 0, ksize=3)
            gy = cv2.Sobel(c8, cv2.CV_32F, 0, 1, ksize=3)
            g_n = gx * self._normal[0] + gy * self._normal[1]  # along the horizon normal (down)
            # confidence rises downwards: the lower boundary of a low-confidence area
            edges &= g_n > math.cos(math.radians(p.edge_orientation_tol_deg)) * np.hypot(gx, gy)
            labels, areas, ok = self._holes(c < p.confidence_threshold, below, top_band)
            return edges, labels, areas, ok, ok[labels], None
        g = image
        if g.ndim == 3:
            if g.shape[2] == 1:
                g = g[..., 0]
            elif g.dtype == np.uint8:
                g = cv2.cvtColor(np.ascontiguousarray(g[..., :3]), cv2.COLOR_BGR2GRAY)
            else:
                g = g[..., :3].astype(np.float32).mean(axis=2)
        if g.dtype != np.uint8:
            g = g.astype(np.float32)
            g = np.where(np.isfinite(g), g, 0.0)
            lo, hi = float(g.min()), float(g.max())
            g = ((g - lo) * (255.0 / max(hi - lo, 1e-12))).astype(np.uint8)
        if p.blur_sigma > 0:
            g = cv2.GaussianBlur(g, (0, 0), p.blur_sigma)
        edges = cv2.Canny(g, p.canny_low, p.canny_high) > 0
        if p.edge_orientation_tol_deg < 90.0:
            gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
            gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
            g_n = np.abs(gx * self._normal[0] + gy * self._normal[1])  # either sign
            edges &= g_n >= math.cos(math.radians(p.edge_orientation_tol_deg)) * np.hypot(gx, gy)
        return edges, None, None, None, None, None

    # ------------------------------------------------------------------ lines
    def _segments(self, edges: np.ndarray) -> list[_Segment]:
        """Hough segments refitted to the edge pixels, merged, grown and merged again."""
        p = self.params
        vs, us = np.nonzero(edges)
        if vs.size < 2:
            return []
        pts = np.stack([us, vs], 1).astype(np.float64)
        # disparity: the crest boundary lies between the hole row and the valid row
        v_shift = 0.5 if p.source == 'disparity' else 0.0
        pts[:, 1] -= v_shift
        e8 = edges.view(np.uint8)
        theta_res = math.radians(p.theta_res_deg)
        merge = (
            p.fit_band_px,
            p.max_gap,
            p.min_length,
            math.radians(p.merge_theta_deg),
            p.merge_rho_px,
            p.merge_gap_px,
        )
        if p.hough_mode == 'probabilistic':
            raw = cv2.HoughLinesP(e8, p.rho_res, theta_res, p.votes, minLineLength=p.min_length, maxLineGap=p.max_gap)
            raw = np.zeros((0, 4)) if raw is None else raw.reshape(-1, 4).astype(np.float64)
            # the longest segments only: a cluttered edge map (grey image) yields hundreds
            raw = raw[np.argsort(-np.hypot(raw[:, 2] - raw[:, 0], raw[:, 3] - raw[:, 1]))][: p.max_hough_lines]
            raw[:, [1, 3]] -= v_shift
            rows = line_segments.segments_from_probabilistic(pts, np.ascontiguousarray(raw), *merge)
        else:
            raw = cv2.HoughLines(e8, p.rho_res, theta_res, p.votes)
            raw = np.zeros((0, 2)) if raw is None else raw.reshape(-1, 2)[: p.max_hough_lines]
            rows = line_segments.segments_from_standard(
                pts, np.ascontiguousarray(raw, dtype=np.float64), v_shift, *merge
            )
        return [_Segment(r) for r in rows]

    # ------------------------------------------------------------------ main entry
    def detect(
        self,
        image: np.ndarray,
        mask: np.ndarray | None = None,
        *,
        camera: CameraModel,
        horizon: tuple[float, float] | None = None,
        stamp_s: float | None = None,
        disparity: np.ndarray | None = None,
        heave: float = 0.0,
    ) -> DetectionResult:
        """Find crest lines in one image.

        image: disparity (float px, NaN or <= 0 invalid) for source 'disparity'; confidence
        (float, 1 = trustworthy, 0 = unknown) for 'confidence'; grey or BGR for 'rgb'.
        mask: optional, same HxW: bool validity, or a float confidence map (disparity source:
        pixels with confidence < confidence_threshold count as invalid).
        camera: intrinsics, baseline and height.  horizon: (slope, intercept) of v = slope*u +
        intercept in px, or None.  stamp_s: capture time (s), carried through.  disparity: optional
        disparity map for ranging when the source is 'confidence' or 'rgb'.  heave: m, camera
        above its calm-sea height (positive up), used by horizon-based ranges.
        IMU reference: pass horizon=horizon_from_attitude(roll, pitch, camera) computed from the
        IMU attitude of the camera, and the IMU heave.
        """
        if not math.isfinite(heave):
            raise ValueError(f'heave: must be finite, got {heave}')
        p = self.params
        if not isinstance(camera, CameraModel):
            raise ValueError('camera: expected a wave_lines.CameraModel')
        if stamp_s is not None and not math.isfinite(stamp_s):
            raise ValueError(f'stamp_s: must be finite, got {stamp_s}')
        mask, disparity = self._check_inputs(image, mask, disparity)
        r0 = 0
        if horizon is not None:
            slope, intercept = float(horizon[0]), float(horizon[1])
            roll, pitch = attitude_from_horizon(slope, intercept, camera)  # of the full image
            # work on the rows below the horizon only (the sky costs time and holds no crest);
            # the crop shifts v, so the camera's cy and the horizon's intercept shift with it
            w_full = image.shape[1]
            v_top = min(intercept, slope * (w_full - 1) + intercept) + p.horizon_margin_px
            if p.max_range_m > 0:
                # the water beyond max_range_m lies above the image of a circle of that radius on
                # the sea: start at its highest point inside the image
                fov = math.atan2(max(camera.cx, w_full - camera.cx), camera.fx) * 1.2
                b = np.linspace(-fov, fov, 33)
                uc, vc = project_sea_point(
                    p.max_range_m * np.cos(b), p.max_range_m * np.sin(b), camera, roll, pitch, heave
                )
                inside = np.isfinite(vc) & (uc >= 0) & (uc <= w_full - 1)
                if inside.any():
                    v_top = max(v_top, float(vc[inside].min()))
            r0 = int(min(max(math.floor(v_top), 0), max(image.shape[0] - 2, 0)))
            if r0 > 0:
                image = image[r0:]
                mask = None if mask is None else mask[r0:]
                disparity = None if disparity is None else disparity[r0:]
                camera = replace(camera, cy=camera.cy - r0)
                intercept -= r0
        h, w = image.shape[:2]
        if horizon is not None:
            vh = slope * np.arange(w) + intercept + p.horizon_margin_px  # per column
            rows = np.arange(h)[:, None]
            below = rows >= vh[None, :]
            top_band = below & (rows < vh[None, :] + 2.0)
            top_band[0] |= below[0]
            att_std = math.atan(p.horizon_std_px / camera.fy)
        else:
            roll, pitch = camera.nominal_roll, camera.nominal_pitch
            below = None
            top_band = np.zeros((h, w), bool)
            top_band[0] = True
            att_std = math.radians(p.nominal_attitude_std_deg)

        # unit normal of the horizon in the image, pointing down (towards the sea)
        hs, hi = (slope, intercept) if horizon is not None else horizon_from_attitude(roll, pitch, camera)
        self._normal = np.array([-hs, 1.0]) / math.hypot(hs, 1.0)
        # elevation of a pixel up to a constant: -scale (v - v_horizon) / d, the drop below the camera
        ridge_scale = camera.disparity_focal * camera.baseline * math.cos(pitch) / (camera.fy * math.hypot(1.0, hs))
        edges, labels, areas, ok, hole, dmap = self._edges(
            image, mask, below, top_band, hs * np.arange(w, dtype=np.float64) + hi, ridge_scale
        )
        if below is not None:
            edges &= below
        self.last_edges = edges
        self.last_row0 = r0
        self.last_holes = hole
        if dmap is None and disparity is not None:
            dd = disparity.astype(np.float32)
            dmap = np.where(np.isfinite(dd) & (dd > 0), dd, np.nan).astype(np.float32)

        segs = self._segments(edges)
        n_cand = len(segs)

        # horizon filter
        if horizon is not None:
            segs = [
                s
                for s in segs
                if s.p0[1] >= slope * s.p0[0] + intercept + p.horizon_margin_px - 1e-9
                and s.p1[1] >= slope * s.p1[0] + intercept + p.horizon_margin_px - 1e-9
            ]
        hz_theta = math.atan2(1.0, -hs)  # Hough angle of the horizon's normal
        geo = []
        for s in segs:
            rho, theta = _hough_from_points(s.p0[0], s.p0[1], s.p1[0], s.p1[1])
            rel = (theta - (hz_theta - math.pi / 2)) % math.pi
            base = s.coverage * min(1.0, s.length / p.score_full_length_px)
            geo.append((s, rho, theta, rel, base))

        # direction filter against the tracked dominant direction
        n_rej = 0
        tol = math.radians(p.direction_tol_deg)
        if p.direction_filter and geo:
            rels = np.array([g[3] for g in geo])
            wts = np.array([max(g[4], 1e-6) for g in geo])
            if self._dom is None:
                # acquire: the direction with the largest score-weighted support within tol
                sup = [(wts * (np.abs(_axial_diff(rels, r)) <= tol)).sum() for r in rels]
                ref = rels[int(np.argmax(sup))]
            else:
                ref = self.dominant_relative
            dev = np.abs(_axial_diff(rels, ref))
            acc = dev <= tol
            n_rej = int((~acc).sum())
            if acc.any():
                self._frames_without = 0
                z = (wts[acc] * np.exp(2j * rels[acc])).sum() / wts[acc].sum()
                zf = np.array([z.real, z.imag])
                if self._dom is None:
                    self._dom = zf / max(np.hypot(*zf), 1e-12)
                else:
                    g = p.direction_gain
                    m = (1 - g) * self._dom + g * zf / max(np.hypot(*zf), 1e-12)
                    self._dom = m / max(np.hypot(*m), 1e-12)
            else:
                self._frames_without += 1
                if self._frames_without >= p.direction_reset_frames:
                    self._dom = None
                    self._frames_without = 0
            geo = [(g[0], g[1], g[2], g[3], g[4] * (1.0 - 0.5 * d / tol)) for g, a, d in zip(geo, acc, dev) if a]

        cand = [
            DetectedLine(
                u1=float(s.p0[0]),
                v1=float(s.p0[1]),
                u2=float(s.p1[0]),
                v2=float(s.p1[1]),
                rho=float(rho),
                theta=float(theta),
                score=float(np.clip(score, 0.0, 1.0)),
            )
            for s, rho, theta, rel, score in geo
        ]
        self._ranges(cand, camera, roll, pitch, att_std, dmap, heave)
        rot = camera_rotation(roll, pitch)
        lines: list[DetectedLine] = []
        for ln, (s, *_rest) in zip(cand, geo):
            if p.min_crest_length_m > 0 and math.isfinite(ln.range):
                # the line's length on the sea plane at its own range: a few px near the camera
                # are a few cm of water, not a crest
                if s.length * ln.range / camera.fx < p.min_crest_length_m:
                    continue
            if dmap is not None:
                ln.crest_height = self._crest_height(ln, dmap, camera, rot, heave)
                if p.min_crest_height_m > 0 and ln.crest_height < p.min_crest_height_m:
                    continue  # False for NaN: a line of unknown height is kept
            if labels is not None:
                ln.occlusion_area = line_segments.hole_area_behind(
                    labels, areas, ok, float(s.p0[0]), float(s.p0[1]), float(s.p1[0]), float(s.p1[1])
                )
            lines.append(ln)
        # size classes relative to the recent hole sizes (this frame included)
        metric = [self._size_metric(ln) for ln in lines]
        for m in metric:
            if m is not None:
                self._sizes.append(m)
        if len(self._sizes) >= p.size_min_history:
            q1, q2 = np.quantile(np.asarray(self._sizes), p.size_quantiles)
            for ln, m in zip(lines, metric):
                if m is not None:
                    ln.size_class = SIZE_SMALL if m <= q1 else (SIZE_MEDIUM if m <= q2 else SIZE_LARGE)
        lines.sort(key=lambda ln: -ln.score)
        lines = lines[: p.max_lines]
        if r0:
            for ln in lines:  # back to full-image rows
                ln.v1 += r0
                ln.v2 += r0
                ln.rho, ln.theta = _hough_from_points(ln.u1, ln.v1, ln.u2, ln.v2)

        dom = float('nan')
        if self._dom is not None:
            dom = (self.dominant_relative + hz_theta - math.pi / 2) % math.pi
        return DetectionResult(
            stamp_s=stamp_s,
            source=SOURCES[p.source],
            dominant_theta=dom,
            horizon_used=horizon is not None,
            camera_height=camera.camera_height + heave,
            lines=lines,
            n_candidates=n_cand,
            n_rejected_direction=n_rej,
        )

    # ------------------------------------------------------------------ per-line quantities
    def _size_metric(self, ln: DetectedLine):
        if ln.occlusion_area <= 0:
            return None
        if self.params.size_metric == 'area_range2':
            if not math.isfinite(ln.range):
                return None
            return ln.occlusion_area * (ln.range / 10.0) ** 2
        return ln.occlusion_area

    def _crest_height(
        self, ln: DetectedLine, dmap: np.ndarray, camera: CameraModel, rot: np.ndarray, heave: float
    ) -> float:
        """m, the line's crest above the trough within crest_height_window_m in front of it
        (:func:`line_segments.crest_height`); NaN without a range or enough valid disparity."""
        p = self.params
        if not (math.isfinite(ln.range) and ln.range > 0):
            return float('nan')
        top_rows = 3
        h = camera.camera_height + heave
        # rows down to the flat sea's image of range - window (small-angle bound), then the cap
        near = max(ln.range - p.crest_height_window_m, 0.25)
        n_rows = int(
            min(p.crest_height_rows, max(math.ceil(camera.fy * h * (1.0 / near - 1.0 / ln.range)), 0) + top_rows + 1)
        )
        ok, height = line_segments.crest_height(
            dmap,
            ln.u1,
            ln.v1,
            ln.u2,
            ln.v2,
            rot,
            camera.fx,
            camera.fy,
            camera.cx,
            camera.cy,
            camera.disparity_focal * camera.baseline,
            h,
            ln.range,
            p.crest_height_window_m,
            n_rows,
            top_rows,
        )
        return float(height) if ok else float('nan')

    def _ranges(
        self,
        lines: list[DetectedLine],
        camera: CameraModel,
        roll: float,
        pitch: float,
        att_std: float,
        dmap: np.ndarray | None,
        heave: float = 0.0,
    ) -> None:
        """Range, range_std, bearing and range_source of each line's midpoint (from disparity: of
        the point disparity_read_px below it; see the module docstring), in place; all lines in
        one pass of the camera geometry."""
        if not lines:
            return
        p = self.params
        ends = np.array([(ln.u1, ln.v1, ln.u2, ln.v2) for ln in lines])
        um, vm = 0.5 * (ends[:, 0] + ends[:, 2]), 0.5 * (ends[:, 1] + ends[:, 3])
        rng_h, bearing_h, dep = sea_point(um, vm, camera, roll, pitch, heave)
        d_mid = np.full(len(lines), np.nan)
        res_std = np.zeros(len(lines))
        if dmap is not None:
            for i, (u1, v1, u2, v2) in enumerate(ends):
                ok, d_i, r_i = line_segments.disparity_at_line(
                    dmap,
                    u1,
                    v1,
                    u2,
                    v2,
                    float(p.disparity_band_px[0]),
                    float(p.disparity_band_px[1]),
                    int(p.disparity_min_samples),
                    float(p.disparity_read_px),
                )
                if ok and d_i > 0:
                    d_mid[i], res_std[i] = d_i, r_i
        rng_d, bearing_d = range_from_disparity(um, vm + p.disparity_read_px, d_mid, camera, roll, pitch)
        # Z = fB/d -> sigma_Z = Z^2 sigma_d / (fB); sigma_d: matcher noise or the fit residual,
        # whichever is larger (matcher errors are correlated along a line)
        std_d = rng_d**2 * np.maximum(p.disparity_std_px, res_std) / (camera.disparity_focal * camera.baseline)
        # range = h / tan(delta): dR/ddelta = -h / sin^2(delta); dR/dh = R / h
        h = camera.camera_height + heave
        sig_delta = math.hypot(math.atan(p.line_std_px / camera.fy), att_std)
        with np.errstate(divide='ignore', invalid='ignore'):
            std_h = np.hypot(h / np.sin(dep) ** 2 * sig_delta, rng_h / h * p.height_std_m)
        # the crest's direction on the sea plane, from its two ends (independent of the camera height)
        r1, b1, _ = sea_point(ends[:, 0], ends[:, 1], camera, roll, pitch, heave)
        r2, b2, _ = sea_point(ends[:, 2], ends[:, 3], camera, roll, pitch, heave)
        tx, ty = r2 * np.cos(b2) - r1 * np.cos(b1), r2 * np.sin(b2) - r1 * np.sin(b1)
        for i, ln in enumerate(lines):
            if np.isfinite(d_mid[i]):
                ln.range, ln.range_std, ln.bearing = float(rng_d[i]), float(std_d[i]), float(bearing_d[i])
                ln.range_source = RANGE_FROM_DISPARITY
            else:
                ln.bearing = float(bearing_h[i])
                if math.isfinite(float(rng_h[i])) and dep[i] > 0:
                    ln.range, ln.range_std = float(rng_h[i]), float(std_h[i])
                    ln.range_source = RANGE_FROM_HORIZON
            norm = math.hypot(tx[i], ty[i])
            if ln.range_source != RANGE_NONE and norm > 0 and abs(ty[i]) >= 0.5 * norm:
                mx, my = ln.range * math.cos(ln.bearing), ln.range * math.sin(ln.bearing)
                ln.track_range = float(mx - my * tx[i] / ty[i])


# --------------------------------------------------------------------------- synthetic scene + benchmark
def synthetic_sea_disparity(
    width: int = 640,
    height: int = 360,
    v_horizon: float = 180.0,
    slope_a: float = 0.12,
    crests=((220.0, 8.0, 40.0, 500.0), (260.0, 16.0, 120.0, 560.0), (320.0, 30.0, 60.0, 600.0)),
    noise_px: float = 0.05,
    seed: int = 0,
) -> np.ndarray:
    """Sea-plane disparity d = slope_a*(v - v_horizon) (px), NaN above the horizon, with an
    occlusion hole (NaN) of the given height just above each horizontal crest.

    crests: (v_crest px, hole_height px, u_start px, u_end px) tuples.
    """
    v = np.arange(height, dtype=np.float32)[:, None]
    d = np.broadcast_to(slope_a * (v - v_horizon), (height, width)).astype(np.float32)
    rng = np.random.default_rng(seed)
    d = d + rng.normal(0.0, noise_px, d.shape).astype(np.float32)
    d[d <= 0] = np.nan
    uu = np.arange(width)[None, :]
    for vc, hh, ua, ub in crests:
        m = (v < vc) & (v >= vc - hh) & (uu >= ua) & (uu <= ub)
        d[m] = np.nan
    return d


def warm_up(params: WaveLineParams | None = None) -> float:
    """Compile (or load from numba's on-disk cache) the detector's kernels by running it on a
    synthetic frame with these parameters, in both Hough modes; returns the time taken (s).
    Seconds when nothing is cached, well under one when it is (docs/waves.md#compiled-stages)."""
    t0 = time.perf_counter()
    cam = CameraModel(fx=500.0, fy=500.0, cx=320.0, cy=180.0, baseline=0.12, camera_height=1.0)
    d = synthetic_sea_disparity()
    confidence = np.where(np.isfinite(d), 1.0, 0.0).astype(np.float32)
    base = replace(params or WaveLineParams(), source='disparity')
    for mode in ('probabilistic', 'standard'):
        det = WaveLineDetector(replace(base, hough_mode=mode))
        det.detect(d, confidence, camera=cam, horizon=(0.0, 180.0))
        det.detect(d, camera=cam)
    # the per-line kernels run only for lines that survive: these parameters may leave none
    line_segments.disparity_at_line(d, 40.0, 219.5, 500.0, 219.5, 2.0, 6.0, 5, 1.0)
    labels = np.zeros(d.shape, np.int32)
    line_segments.hole_area_behind(labels, np.zeros(1), np.zeros(1, bool), 40.0, 219.5, 500.0, 219.5)
    valid = np.isfinite(d)
    line_segments.elevation_ridges(d, valid, valid, np.full(d.shape[1], 180.0), 0.12, 0.08, 4, 3)
    line_segments.crest_height(
        d, 40.0, 219.5, 500.0, 219.5, camera_rotation(0.0, 0.0), 500.0, 500.0, 320.0, 180.0, 60.0, 1.0, 10.0, 7.0, 40, 3
    )
    return time.perf_counter() - t0
