"""Sea-horizon detection in one grey image, with optional temporal tracking.

Input: a grey image (uint8 or float, H x W) and its stamp in s (None: an independent frame).
Output: :class:`HorizonResult`: the line v = slope*u + intercept and points on it (px, origin at
the centre of the top-left pixel, u right, v down), a confidence in [0, 1], and the camera's roll
and pitch (rad) from the line and the intrinsics. ``valid`` is False when there is no horizon.

``method="gradient"`` (default) is built for low-contrast infrared and haze, where the sky/sea step
is a few grey levels over ~4 px and the seed's Canny baseline (``method="seed_canny"``: first edge
from the top in ``n_points`` columns) finds nothing or a cloud:
1. column scan: ``n_scan_columns`` strips, signed gradient along v, slow part removed, clipped at
   ``clip_sigma`` noise sigmas, so that a strong partial edge cannot outweigh a faint full-width one;
2. line search: the gradient averaged along near-horizontal lines (a restricted Radon transform
   lifts a faint straight horizon out of the noise); the first line from the top that stands out
   (``min_z``), is rougher below than above (sea under sky) and survives the sub-pixel trimmed
   least-squares refinement wins; while tracking, an ROI around the last line is searched first;
3. temporal filter: a random-walk Kalman filter per point and a line-consistency test; reset by
   :meth:`HorizonDetector.reset`, ``stamp_s=None`` or a gap over ``max_gap_s``.

Attitude, exact (the horizon is the vanishing line of the sea plane): for v = m u + q,
roll = atan2(-m fx, fy), pitch = atan2(v(cx) - cy, hypot(m fx, fy)); roll positive = right side
down, pitch positive = optical axis above the horizon, |roll| < 90 deg. The dip of the visible
horizon (0.045 deg at 2 m) is neglected. Each stage, the derivation and the measured errors on
infrared frames: docs/horizon_imu.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np


@dataclass
class HorizonParams:
    """Tuning of :class:`HorizonDetector`; pixels unless stated otherwise."""

    method: str = 'gradient'  # "gradient" (this module) or "seed_canny" (seed 001 baseline)
    n_points: int = 4  # points reported / filtered per frame (seed: n = 4)
    canny_low: float = 50.0  # seed_canny only: Canny hysteresis thresholds (grey levels)
    canny_high: float = 150.0
    n_scan_columns: int = 32  # vertical strips scanned for edge candidates
    smooth_sigma_px: float = 1.5  # Gaussian smoothing along v inside each strip
    background_sigma_px: float = 4.0  # gradient minus its Gaussian blur of this sigma (removes ramps)
    clip_sigma: float = 2.0  # per-strip gradient clipped at this many noise sigmas
    polarity: str = 'auto'  # "auto", "dark_sky" (sky darker, IR) or "bright_sky"
    slope_step_px: float = 3.0  # coarse slope grid: end-of-line displacement per step
    min_z: float = 4.0  # line-gradient peak vs. the sky above it, robust sigmas
    sky_window_px: int = 50  # rows above a candidate used as its background
    max_candidates: int = 12  # candidates refined per frame before giving up
    strong_confidence: float = 0.5  # first line from the top at least this confident wins
    max_abs_slope: float = 0.5  # |dv/du| searched (|roll| <= 26.6 deg when fx = fy)
    refine_radius_px: int = 4  # search half-height for sub-pixel peaks around the coarse line
    consistency_tol_px: float = 1.0  # line-consistency (trimmed LS) floor on the rejection threshold
    min_support_frac: float = 0.5  # share of strips that must agree with the line
    min_sky_rows: int = 3  # the line must leave this many rows of sky/sea in the frame
    texture_band_px: int = 20  # bands above / below the line compared for the sky test
    min_texture_ratio: float = 1.2  # sea band must be this much rougher than the sky band
    edge_offset_px: float = 0.0  # added to the fitted intercept (annotation convention)
    # temporal part
    temporal: bool = True  # per-point random-walk Kalman filter + ROI tracking
    process_noise_px2_per_s: float = 400.0  # random-walk variance growth of each point
    measurement_noise_px: float = 0.7  # 1-sigma of one measured point
    gate_sigma: float = 4.0  # innovations beyond this many sigma are rejected
    max_gap_s: float = 0.5  # longer gaps between frames reset the filter
    roi_margin_px: float = 20.0  # ROI half-height around the predicted line while tracking
    # camera intrinsics (px); defaults: principal point at the image centre, 50 deg horizontal FOV
    fx: float | None = None
    fy: float | None = None
    cx: float | None = None
    cy: float | None = None

    def validate(self) -> None:
        """Raise ValueError on inconsistent parameters."""
        if self.n_points < 2:
            raise ValueError(f'n_points must be >= 2, got {self.n_points}')
        if self.n_scan_columns < 4:
            raise ValueError(f'n_scan_columns must be >= 4, got {self.n_scan_columns}')
        if self.method not in ('gradient', 'seed_canny'):
            raise ValueError(f'method must be gradient or seed_canny, got {self.method!r}')
        if not 0 <= self.canny_low <= self.canny_high:
            raise ValueError(f'need 0 <= canny_low <= canny_high, got {self.canny_low}, {self.canny_high}')
        if self.polarity not in ('auto', 'dark_sky', 'bright_sky'):
            raise ValueError(f'polarity must be auto, dark_sky or bright_sky, got {self.polarity!r}')
        for name in ('smooth_sigma_px', 'slope_step_px', 'measurement_noise_px', 'max_gap_s'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
        for name in ('fx', 'fy'):
            val = getattr(self, name)
            if val is not None and not val > 0:
                raise ValueError(f'{name} must be > 0 px, got {val}')


@dataclass
class HorizonResult:
    """One frame's horizon.  When ``valid`` is False every other field is meaningless."""

    valid: bool
    points_u: np.ndarray = field(default_factory=lambda: np.zeros(0))  # px
    points_v: np.ndarray = field(default_factory=lambda: np.zeros(0))  # px
    slope: float = 0.0  # dv/du, dimensionless
    intercept: float = 0.0  # px, v of the line at u = 0
    roll: float = 0.0  # rad, positive = camera's right side down
    pitch: float = 0.0  # rad, positive = optical axis above the horizon
    confidence: float = 0.0  # [0, 1]
    n_inliers: int = 0  # strips that supported the final line
    used_roi: bool = False  # measured inside the tracking ROI (not the full frame)

    def v_at(self, u: float) -> float:
        """Row (px) of the fitted line at column u (px)."""
        return self.slope * u + self.intercept


def attitude_from_line(
    slope: float, intercept: float, fx: float, fy: float, cx: float, cy: float
) -> tuple[float, float]:
    """Exact (roll, pitch) in rad of a camera whose horizon is v = slope*u + intercept (px).

    Conventions in the module docstring: roll positive = right side down, pitch positive =
    optical axis above the horizon.  No small-angle approximation.
    """
    v_c = slope * cx + intercept
    roll = math.atan2(-slope * fx, fy)
    pitch = math.atan2(v_c - cy, math.hypot(slope * fx, fy))
    return roll, pitch


def line_from_attitude(roll: float, pitch: float, fx: float, fy: float, cx: float, cy: float) -> tuple[float, float]:
    """Exact horizon line (slope dv/du, intercept px at u=0) of a camera with this attitude (rad).

    Projects the plane at infinity of the horizontal sea plane: n . ((u-cx)/fx, (v-cy)/fy, 1) = 0
    with n = (-sin r cos p, -cos r cos p, sin p).  Requires |roll| < 90 deg.
    """
    if not abs(roll) < math.pi / 2:
        raise ValueError(f'|roll| must be < 90 deg for a line with the sky above, got {math.degrees(roll)} deg')
    nx = -math.sin(roll) * math.cos(pitch)
    ny = -math.cos(roll) * math.cos(pitch)
    nz = math.sin(pitch)
    # nx (u-cx)/fx + ny (v-cy)/fy + nz = 0  ->  v = cy - fy/ny * (nx (u-cx)/fx + nz)
    slope = -(fy / ny) * nx / fx
    intercept = cy - (fy / ny) * (nx * (-cx) / fx + nz)
    return slope, intercept


def _fit_line(u: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """Least-squares v = m u + q (closed form; np.polyfit is ~10x slower for a few points)."""
    um = float(u.mean())
    vm = float(v.mean())
    du = u - um
    m = float(np.dot(du, v - vm) / np.dot(du, du))
    return m, vm - m * um


class _PointFilter:
    """Independent 1-D random-walk Kalman filters, one per fixed column (seed stage iii)."""

    def __init__(self, u: np.ndarray) -> None:
        self.u = u
        self.x = np.zeros_like(u)
        self.P = np.full_like(u, np.inf)

    def step(self, z: np.ndarray, dt: float, q: float, r2: float, gate: float) -> np.ndarray:
        """Predict over dt s, update with measured rows z (px); returns accepted-mask."""
        init = ~np.isfinite(self.P)  # never measured: take the measurement
        prior = np.where(init, 0.0, self.P) + q * dt  # random walk: variance grows with dt
        s = prior + r2
        innov = z - self.x
        ok = init | (innov**2 <= gate**2 * s)
        k = np.where(init, 1.0, prior / s)
        self.x = np.where(ok, self.x + k * innov, self.x)
        self.P = np.where(init, np.where(ok, r2, np.inf), np.where(ok, (1.0 - k) * prior, prior))
        return ok


class HorizonDetector:
    """Finds the sea horizon v = slope*u + intercept in grey images (see module docstring)."""

    def __init__(self, params: HorizonParams | None = None) -> None:
        self.params = params or HorizonParams()
        self.params.validate()
        self.reset()

    def reset(self) -> None:
        """Forget the track: the next frame is searched on the full frame, filters restart."""
        self._last_stamp: float | None = None
        self._last_line: tuple[float, float] | None = None
        self._filter: _PointFilter | None = None

    # ---------------------------------------------------------------- public
    def detect(self, gray: np.ndarray, stamp_s: float | None = None) -> HorizonResult:
        """Detect the horizon in ``gray`` (uint8 or float, H x W) captured at ``stamp_s`` (s).

        ``stamp_s=None`` processes the frame on its own (no ROI, no temporal filter, track reset).
        """
        img = self._as_float(gray)
        h, w = img.shape
        p = self.params
        tracking = (
            p.temporal
            and stamp_s is not None
            and self._last_stamp is not None
            and self._last_line is not None
            and 0.0 <= stamp_s - self._last_stamp <= p.max_gap_s
        )
        if not tracking:
            self._filter = None
        dt = (stamp_s - self._last_stamp) if tracking else 0.0

        meas = None
        used_roi = False
        if p.method == 'seed_canny':
            meas = self._measure_seed(img)
        elif tracking:
            meas = self._measure(
                img,
                roi_line=self._last_line,
                roi_margin=p.roi_margin_px + math.sqrt(p.process_noise_px2_per_s * dt) * 3.0,
            )
            used_roi = meas is not None
        if meas is None and p.method == 'gradient':
            meas = self._measure(img, roi_line=None, roi_margin=0.0)

        if stamp_s is None or not p.temporal:
            self.reset()
        if meas is None:
            if stamp_s is not None and p.temporal:
                # keep the filter's prediction alive for a short dropout; the ROI is retried
                self._last_stamp = self._last_stamp if tracking else None
            return HorizonResult(valid=False)

        slope, intercept, n_in, conf = meas
        u_pts = (np.arange(p.n_points) + 0.5) * w / p.n_points - 0.5
        v_pts = slope * u_pts + intercept
        if p.temporal and stamp_s is not None:
            if self._filter is None:
                self._filter = _PointFilter(u_pts)
            ok = self._filter.step(v_pts, dt, p.process_noise_px2_per_s, p.measurement_noise_px**2, p.gate_sigma)
            v_f = self._filter.x.copy()
            keep = self._consistent(u_pts, v_f)
            if keep.sum() < 2 or ok.sum() < 2:
                # the filters disagree with the measurement: restart them on the measurement
                self._filter = _PointFilter(u_pts)
                self._filter.step(v_pts, 0.0, 0.0, p.measurement_noise_px**2, p.gate_sigma)
                v_f, keep = v_pts.copy(), np.ones_like(u_pts, dtype=bool)
            slope, intercept = _fit_line(u_pts[keep], v_f[keep])
            u_pts, v_pts = u_pts[keep], v_f[keep]
            self._last_stamp = stamp_s
            self._last_line = (float(slope), float(intercept))
        fx, fy, cx, cy = self._intrinsics(w, h)
        roll, pitch = attitude_from_line(float(slope), float(intercept), fx, fy, cx, cy)
        return HorizonResult(
            valid=True,
            points_u=u_pts.astype(np.float64),
            points_v=v_pts.astype(np.float64),
            slope=float(slope),
            intercept=float(intercept),
            roll=roll,
            pitch=pitch,
            confidence=float(conf),
            n_inliers=int(n_in),
            used_roi=used_roi,
        )

    # --------------------------------------------------------------- helpers
    def _intrinsics(self, w: int, h: int) -> tuple[float, float, float, float]:
        p = self.params
        fx = p.fx if p.fx is not None else (w / 2.0) / math.tan(math.radians(25.0))
        fy = p.fy if p.fy is not None else fx
        cx = p.cx if p.cx is not None else (w - 1) / 2.0
        cy = p.cy if p.cy is not None else (h - 1) / 2.0
        return fx, fy, cx, cy

    @staticmethod
    def _as_float(gray: np.ndarray) -> np.ndarray:
        arr = np.asarray(gray)
        if arr.ndim == 3 and arr.shape[2] in (3, 4):
            raise ValueError(f'gray must be a single-channel H x W image, got shape {arr.shape}')
        if arr.ndim != 2:
            raise ValueError(f'gray must be a 2-D H x W image, got {arr.ndim} dimensions')
        if arr.shape[0] < 16 or arr.shape[1] < 16:
            raise ValueError(f'gray must be at least 16 x 16 px, got {arr.shape}')
        if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)):
            raise ValueError(f'gray must be an integer or float image, got dtype {arr.dtype}')
        img = np.ascontiguousarray(arr, dtype=np.float32)
        if np.issubdtype(arr.dtype, np.floating) and not np.all(np.isfinite(img)):
            raise ValueError('gray contains NaN or infinite pixels')
        return img

    def _consistent(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Seed's line-consistency filter on the tracked points."""
        m, q = _fit_line(u, v)
        res = np.abs(v - (m * u + q))
        return res <= max(self.params.consistency_tol_px, 3.0 * self.params.measurement_noise_px)

    def _measure_seed(self, img: np.ndarray) -> tuple[float, float, int, float] | None:
        """Seed 001 baseline: Canny, first edge from the top in n_points columns, line check."""
        p = self.params
        h, w = img.shape
        img8 = np.clip(img, 0, 255).astype(np.uint8)
        edges = cv2.Canny(cv2.GaussianBlur(img8, (5, 5), 0), p.canny_low, p.canny_high)
        u = (w * np.arange(p.n_points)) // p.n_points  # u = w*i/n, i = 0 .. n-1
        cols = edges[:, u] > 0
        has = cols.any(axis=0)
        if has.sum() < 2:
            return None
        v = np.argmax(cols, axis=0).astype(float)
        uu, vv = u[has].astype(float), v[has]
        m, q = _fit_line(uu, vv)
        keep = np.abs(vv - (m * uu + q)) <= max(self.params.consistency_tol_px, 3.0)
        if keep.sum() < 2:
            return None
        m, q = _fit_line(uu[keep], vv[keep])
        if abs(m) > p.max_abs_slope:
            return None
        return m, q, int(keep.sum()), float(keep.sum()) / p.n_points

    def _measure(
        self, img: np.ndarray, roi_line: tuple[float, float] | None, roi_margin: float
    ) -> tuple[float, float, int, float] | None:
        """One-frame line measurement: (slope, intercept, inlier strips, confidence) or None."""
        p = self.params
        h, w = img.shape
        ncol = min(p.n_scan_columns, w)
        uc = (np.arange(ncol) + 0.5) * w / ncol - 0.5  # strip centres, px
        u_mid = (w - 1) / 2.0
        # strip averages (INTER_AREA = box average over w/ncol columns), then smooth along v
        strips = cv2.resize(img, (ncol, h), interpolation=cv2.INTER_AREA)
        ksz = 2 * int(math.ceil(3 * p.smooth_sigma_px)) + 1
        strips = cv2.GaussianBlur(strips, (1, ksz), 0, sigmaY=p.smooth_sigma_px, borderType=cv2.BORDER_REPLICATE)
        g = np.zeros_like(strips)
        g[1:-1] = 0.5 * (strips[2:] - strips[:-2])  # d/dv, grey levels per px
        edge = int(math.ceil(2 * p.smooth_sigma_px)) + 1  # border rows are not trusted
        g[:edge] = 0.0
        g[-edge:] = 0.0
        # remove the slowly varying part of the gradient (the sky brightens smoothly towards the
        # horizon) so that only sharp steps remain, then clip each strip's contribution at
        # clip_sigma noise sigmas: a strong cloud or wave edge across a third of the width must
        # not outweigh a faint edge that crosses the whole frame
        kb = 2 * int(math.ceil(3 * p.background_sigma_px)) + 1
        ghp = g - cv2.GaussianBlur(g, (1, kb), 0, sigmaY=p.background_sigma_px, borderType=cv2.BORDER_REPLICATE)
        ghp[:edge] = 0.0
        ghp[-edge:] = 0.0
        sig = 1.4826 * float(np.median(np.abs(ghp[edge:-edge]))) + 1e-4
        gc = np.clip(ghp, -p.clip_sigma * sig, p.clip_sigma * sig)
        # line-integrated gradient P[k, v0]: mean of gc along v = v0 + m_k (u - u_mid)
        # (a Hough/Radon transform restricted to near-horizontal lines: averaging along the
        # whole line is what lifts a faint but straight horizon above noise and clutter)
        geo = self._geometry(h, w, ncol, edge)
        pad = geo['pad']
        gp = np.zeros((h + 2 * pad, ncol), np.float32)
        gp[pad : pad + h] = gc
        if roi_line is not None:
            # tracking: only lines through rows near the predicted line at u_mid
            v_roi = roi_line[0] * u_mid + roi_line[1]
            # rows above the ROI are kept as the sky background of the z test
            lo = int(max(0, math.floor(v_roi - roi_margin - p.sky_window_px)))
            hi = int(min(h, math.ceil(v_roi + roi_margin) + 1))
            if hi - lo < 3:
                return None
            cand_lo = int(max(0, math.floor(v_roi - roi_margin)))
        else:
            lo, hi, cand_lo = 0, h, 0
        P = np.take(gp.ravel(), geo['idx'][:, lo:hi]).sum(axis=2)
        P = np.where(geo['okc'][:, lo:hi], P * geo['inv_cnt'][:, lo:hi], 0.0)
        # cumulative texture per strip, for the band means of the sky/sea test
        cs = np.zeros((h + 2 * pad + 1, ncol), np.float64)
        # texture = mean |d/du| of the lightly smoothed image, averaged per strip: waves and
        # their noise vary along u, the sky and the horizontal edges themselves (horizon, wave
        # fronts) hardly do, so one strong straight edge cannot pose as rough sea
        sm = cv2.GaussianBlur(img, (5, 5), 1.0)
        du = np.abs(cv2.Sobel(sm, cv2.CV_32F, 1, 0, ksize=3))
        texture = cv2.resize(du, (ncol, h), interpolation=cv2.INTER_AREA)
        cs[pad + 1 : pad + h + 1] = np.cumsum(texture, axis=0)
        cs[pad + h + 1 :] = cs[pad + h]
        tex = (cs, geo)
        signs = {'auto': (1.0, -1.0), 'dark_sky': (1.0,), 'bright_sky': (-1.0,)}[p.polarity]
        found = []
        for sgn in signs:
            res = self._search(sgn * P, lo, cand_lo, tex, sgn * g, uc, u_mid, h)
            if res is not None:
                found.append(
                    (
                        res,
                        self._step_strength(sgn * g, uc, res[0], res[1]),
                        self._step_strength(sgn * ghp, uc, res[0], res[1]),
                    )
                )
        if not found:
            return None
        found.sort(key=lambda f: f[0][0] * u_mid + f[0][1])
        best = found[0]
        if len(found) == 2:
            # auto mode, both polarities gave a line: the topmost one is the horizon (the other is
            # a wave or the shore), unless it is the ringing of the lower one's step in the
            # background-removed gradient (a bright sky that brightens towards a darker sea leaves
            # one a few px above the true line). Ringing has a raw step smaller than its
            # background-removed one, a real edge a larger one (docs/horizon_imu.md#polarity-and-ringing)
            (r0, raw0, hp0), (r1, _, _) = found
            gap = abs((r1[0] - r0[0]) * u_mid + r1[1] - r0[1])
            if gap <= 3.0 * p.background_sigma_px + p.refine_radius_px and raw0 < hp0:
                best = found[1]
        slope, intercept, n_in, conf = best[0]
        return slope, intercept + p.edge_offset_px, n_in, conf

    @staticmethod
    def _step_strength(g: np.ndarray, uc: np.ndarray, m: float, q: float) -> float:
        """Median over the strips of a (signed) gradient on the line v = m u + q, grey levels
        per px."""
        rows = np.clip(np.rint(m * uc + q).astype(int), 0, g.shape[0] - 1)
        return float(np.median(g[rows, np.arange(g.shape[1])]))

    def _geometry(self, h: int, w: int, ncol: int, edge: int) -> dict:
        """Cached line geometry of the coarse search (depends only on image size and params)."""
        p = self.params
        key = (h, w, ncol, edge, p.max_abs_slope, p.slope_step_px, p.min_support_frac)
        if getattr(self, '_geo_key', None) == key:
            return self._geo
        step = p.slope_step_px / (w / 2.0)
        n = int(math.floor(p.max_abs_slope / step))
        ms = np.arange(-n, n + 1) * step
        uc = (np.arange(ncol) + 0.5) * w / ncol - 0.5
        u_mid = (w - 1) / 2.0
        off = np.rint(ms[:, None] * (uc[None, :] - u_mid)).astype(np.intp)
        pad = int(np.abs(off).max()) + 1
        v0 = np.arange(h)
        rows = v0[None, :, None] + off[:, None, :] + pad  # (K, h, ncol)
        idx = rows * ncol + np.arange(ncol)[None, None, :]
        inside = np.zeros(h + 2 * pad, np.float32)
        inside[pad + edge : pad + h - edge] = 1.0
        cnt = inside[rows].sum(axis=2)
        okc = cnt >= p.min_support_frac * ncol  # the line must cross most of the frame
        self._geo = {
            'ms': ms,
            'off': off,
            'pad': pad,
            'idx': idx.astype(np.int32),
            'okc': okc,
            'inv_cnt': (1.0 / np.maximum(cnt, 1.0)).astype(np.float32),
            'inside_cum': np.concatenate([[0.0], np.cumsum(inside)]),
        }
        self._geo_key = key
        return self._geo

    def _band_texture(self, tex, k: int, v: int, a: int, b: int) -> tuple[float, int]:
        """Mean |high-passed gradient| over rows v+a .. v+b-1 along line k, and rows used."""
        cs, geo = tex
        pad = geo['pad']
        off = geo['off'][k]
        ncol = off.shape[0]
        top = np.clip(v + a + off + pad, 0, cs.shape[0] - 1)
        bot = np.clip(v + b + off + pad, 0, cs.shape[0] - 1)
        cols = np.arange(ncol)
        s = float(np.sum(cs[bot, cols] - cs[top, cols]))
        ic = geo['inside_cum']
        n = int(np.sum(ic[np.clip(bot, 0, len(ic) - 1)] - ic[np.clip(top, 0, len(ic) - 1)]))
        return (s / n if n > 0 else float('nan')), n // ncol

    def _search(self, P: np.ndarray, lo: int, cand_lo: int, tex, g: np.ndarray, uc: np.ndarray, u_mid: float, h: int):
        """Scan line-gradient peaks from the top; the first one that passes the tests wins.

        P holds the line-gradient of rows lo .. lo + P.shape[1] - 1 at u_mid; only rows from
        cand_lo on may hold the horizon (the rows above are background for the z test).
        """
        p = self.params
        ms = tex[1]['ms']
        kbest = np.argmax(P, axis=0)
        prof = P[kbest, np.arange(P.shape[1])]  # best line through each row at u_mid
        pk = np.flatnonzero((prof[1:-1] > prof[:-2]) & (prof[1:-1] >= prof[2:]) & (prof[1:-1] > 0)) + 1
        pk = pk[pk + lo >= cand_lo]
        if len(pk) == 0:
            return None
        valid = prof != 0
        if valid.sum() < 3:
            return None
        glob_med = float(np.median(prof[valid]))
        glob_mad = 1.4826 * float(np.median(np.abs(prof[valid] - glob_med))) + 1e-6
        # background of each peak = the profile rows sky_window_px .. 5 above it (robust stats)
        win = p.sky_window_px - 4
        padded = np.concatenate([np.full(p.sky_window_px, np.nan), np.where(valid, prof, np.nan)])
        windows = np.lib.stride_tricks.sliding_window_view(padded, win)[pk]  # rows i-50 .. i-5
        n_ok = np.sum(np.isfinite(windows), axis=1)
        with np.errstate(all='ignore'):
            med = np.nanmedian(np.where(n_ok[:, None] >= 8, windows, 0.0), axis=1)
            mad = 1.4826 * np.nanmedian(np.abs(np.where(n_ok[:, None] >= 8, windows, 0.0) - med[:, None]), axis=1)
        use_glob = n_ok < 8
        med = np.where(use_glob, glob_med, med)
        spread = np.where(use_glob, glob_mad, mad + 0.05 * np.abs(prof[pk]))
        zs = (prof[pk] - med) / np.maximum(spread, 1e-6)
        tested = 0
        fallback = None
        b = p.texture_band_px
        for i, z in zip(pk[zs >= p.min_z], zs[zs >= p.min_z]):
            v = int(i) + lo
            z = float(z)
            # sky/sea test: the sea below the line must be rougher than the sky above it (clouds
            # and haze layers have sky on both sides; an all-sea frame has sea on both sides)
            k = int(kbest[i])
            t_above, n_a = self._band_texture(tex, k, v, -4 - b, -4)
            t_below, n_b = self._band_texture(tex, k, v, 4, 4 + b)
            if n_a < b // 2 or n_b < b // 2:
                continue
            if t_below < p.min_texture_ratio * max(t_above, 1e-6):
                continue
            tested += 1
            if tested > p.max_candidates:
                break
            m0 = float(ms[k])
            res = self._refine(g, uc, m0, float(v) - m0 * u_mid, h, z)
            if res is None:
                continue
            if res[3] >= p.strong_confidence:
                return res
            # a weak line (few strips, low z) high in the sky is often a haze or cloud layer:
            # keep it only if no strong line follows
            if fallback is None:
                fallback = res
        return fallback

    @staticmethod
    def _peaks_near(g: np.ndarray, uc: np.ndarray, m: float, q: float, rr: int):
        """Per strip: sub-pixel row of the strongest gradient maximum within rr px of v = m u + q."""
        rows, ncol = g.shape
        cols = np.arange(ncol)
        base = np.rint(m * uc + q).astype(int)
        idx = base[None, :] + np.arange(-rr, rr + 1)[:, None]
        inside = (idx >= 1) & (idx <= rows - 2)
        idxc = np.clip(idx, 1, rows - 2)
        gv = np.where(inside, g[idxc, cols[None, :]], -np.inf)
        j = np.argmax(gv, axis=0)
        vj = idxc[j, cols]
        g0 = g[vj, cols]
        gm, gpl = g[vj - 1, cols], g[vj + 1, cols]
        den = gm - 2 * g0 + gpl
        off = np.where(den < 0, 0.5 * (gm - gpl) / np.where(den < 0, den, -1.0), 0.0)
        vr = vj + np.clip(off, -0.5, 0.5)
        # a true interior maximum, not the edge of the search window
        good = inside[j, cols] & (g0 > 0) & (g0 >= gm) & (g0 >= gpl) & (j > 0) & (j < 2 * rr)
        return vr, g0, good

    def _refine(self, g: np.ndarray, uc: np.ndarray, m0: float, q0: float, h: int, z: float):
        """Sub-pixel peaks near the line in every strip + trimmed least squares (consistency)."""
        p = self.params
        ncol = g.shape[1]
        vr, g0, good = self._peaks_near(g, uc, m0, q0, p.refine_radius_px)
        if good.sum() < 2:
            return None
        keep = good.copy()
        mm, qq = m0, q0
        for _ in range(5):
            if keep.sum() < 2:
                return None
            mm, qq = _fit_line(uc[keep], vr[keep])
            r = np.abs(vr - (mm * uc + qq))
            s = 1.4826 * float(np.median(r[keep]))
            new = good & (r <= min(max(3.0 * s, 0.5), p.consistency_tol_px))
            if np.array_equal(new, keep):
                break
            keep = new
        n_in = int(keep.sum())
        if n_in < p.min_support_frac * ncol or abs(mm) > p.max_abs_slope:
            return None
        u_mid = (uc[-1] + uc[0]) / 2.0
        v_mid = mm * u_mid + qq
        if not (p.min_sky_rows <= v_mid <= h - 1 - p.min_sky_rows):
            return None
        rms = float(np.sqrt(np.mean((vr[keep] - (mm * uc[keep] + qq)) ** 2)))
        conf = (n_in / ncol) * (1.0 - math.exp(-z / p.min_z)) * math.exp(-((rms / 2.0) ** 2))
        return float(mm), float(qq), n_in, float(min(max(conf, 0.0), 1.0))
