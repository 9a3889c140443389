"""Wave-tank simulator for the floating-marker stereo gauge (seed 000, WLSS Test C).

Pure numpy/OpenCV, no rclpy. Renders what two rectified cameras 4 m above the water see of nine
red 40 mm floating markers moored on a 3x3 grid 11-15 m away while long-crested irregular
JONSWAP waves pass under them, and gives the truth: marker positions, the elevation at each
marker and at a resistive probe.

Frames: lab frame "tank" (REP-103, m): x horizontal away from the cameras, y left, z up, z = 0
the still-water plane, origin below the baseline midpoint; cameras at (0, +B/2, H) (left) and
(0, -B/2, H) (right), rectified (optical x right, y down, z forward), both pitched down by
pitch_deg with one rotation, so right P[0,3] = -fx B and epipolar lines are rows. Images RGB
uint8, u right, v down, pixel centres at integers. Time s from the start of the run, stamps ns.

Physics (linear, finite depth, sim/spectrum.py): eta = sum a_i cos(k_i (x cos th + y sin th) -
w_i t + phi_i), w_i^2 = g k_i tanh(k_i h). A moored marker rides on a surface particle: its
first-order horizontal excursion xi = -sum a_i coth(k_i h) sin(theta_i) makes it sample
eta(x0 + xi, t), which against a fixed probe flattens crests, sharpens troughs and raises the
mean level by sum a_i^2 k_i coth(k_i h) / 2 (seed 000 Sec. 4.2). The Eulerian surface has no
bound harmonics: the probe series is Gaussian.

Rendering: the water is drawn once per camera; per frame only patches around the markers are
redrawn: fresh noise; the shaded sphere, its lower part hidden behind a nearer crest; its
reflection; white and tiny red glints that tempt a colour segmenter. temporal_noise='full'
re-noises the whole frame instead (slower). Details: docs/sim.md#tank-scene.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from wave_perception.sim.spectrum import jonswap
from wave_perception.sim.spectrum import wavenumber as _wavenumber_w

# Canon EOS 5D Mk III + EF 50 mm (seed Table 1): 36 mm sensor width read out at
# 1920 px for movies -> fx = 50/36*1920 = 2666.7 px.  At D = 15 m this gives
# E_xy = D/f = 5.6 mm (seed Sec. 4.2) and, with B = 0.7 m and the 15 deg
# depression, E_z_lab = 3.4 cm (Eq. 5).
FULL_FOCAL_PX = 50.0 / 36.0 * 1920.0


def wavenumber(freq_hz: np.ndarray | float, depth_m: float) -> np.ndarray:
    """Wavenumber k (rad/m) of linear waves of frequency f (Hz) in depth h (m).

    w^2 = g k tanh(k h), solved by sim.spectrum.wavenumber (which takes w).
    """
    return _wavenumber_w(2.0 * np.pi * np.asarray(freq_hz, dtype=float), depth_m)


@dataclass
class TankScenario:
    """One simulated tank run (defaults: seed 000 Test C).

    Lengths in m, angles in degrees, times in s, image sizes and focal length in
    px.  Marker order follows the seed: M1-M3 on the far row (15 m), M4-M6 at
    13 m, M7-M9 at 11 m; within a row from left (+y) to right.
    small: half-resolution images (960x540, half focal length) for short bags;
        the far markers are then only ~3.5 px wide (below the seed's 4 px).
    hidden: (marker index, t_start, t_end) intervals in which that marker is
        not drawn in either image (e.g. hidden by a passing object).
    probe_offset_m: resistive gauge position relative to the mooring point of
        marker ``probe_marker`` (lab x, y).  The default puts it 0.3 m beside
        M5 along the wave crest, where the linear Eulerian elevation is the
        same as at M5's mooring point for long-crested waves.
    """

    depth_m: float = 0.32
    hs_m: float = 0.10
    tp_s: float = 1.0
    gamma: float = 3.3
    wave_dir_deg: float = 0.0
    n_components: int = 200
    f_low_factor: float = 0.5
    f_high_factor: float = 3.5
    marker_diameter_m: float = 0.04
    # Ping-pong ball (2.4 g, 40 mm) floats with ~4 mm draft: centre 16 mm up.
    marker_center_height_m: float = 0.016
    row_distances_m: tuple[float, ...] = (15.0, 13.0, 11.0)
    column_offsets_m: tuple[float, ...] = (2.0, 0.0, -2.0)
    probe_marker: int = 4
    probe_offset_m: tuple[float, float] = (0.0, 0.3)
    lagrangian: bool = True
    occlusion: bool = True
    camera_height_m: float = 4.0
    baseline_m: float = 0.70
    pitch_deg: float | None = None
    width: int = 1920
    height: int = 1080
    focal_px: float = FULL_FOCAL_PX
    small: bool = False
    fps: float = 30.0
    duration_s: float = 10.0
    start_ns: int = 0
    seed: int = 0
    noise_sigma: float = 2.0
    temporal_noise: str = 'patches'
    glint_rate: float = 0.6
    red_glint_rate: float = 0.3
    reflections: bool = True
    hidden: tuple[tuple[int, float, float], ...] = ()

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first impossible value."""

        def pos(name: str) -> None:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f'TankScenario.{name} must be a positive number, got {v!r}')

        for name in (
            'depth_m',
            'tp_s',
            'marker_diameter_m',
            'camera_height_m',
            'baseline_m',
            'focal_px',
            'fps',
            'duration_s',
        ):
            pos(name)
        if not (math.isfinite(self.hs_m) and self.hs_m >= 0):
            raise ValueError(f'TankScenario.hs_m must be >= 0, got {self.hs_m!r}')
        if self.hs_m > 0.6 * self.depth_m:
            raise ValueError(f'TankScenario.hs_m {self.hs_m} m breaks in depth {self.depth_m} m (limit 0.6 h)')
        if self.hs_m > 0:
            lp = 2 * math.pi / float(wavenumber(1.0 / self.tp_s, self.depth_m))
            if self.hs_m / lp > 1.0 / 7.0:
                raise ValueError(f'TankScenario: steepness Hs/Lp = {self.hs_m / lp:.3f} exceeds the breaking limit 1/7')
        if not (self.gamma >= 1.0 and math.isfinite(self.gamma)):
            raise ValueError(f'TankScenario.gamma must be >= 1, got {self.gamma!r}')
        if not (isinstance(self.n_components, int) and self.n_components >= 1):
            raise ValueError(f'TankScenario.n_components must be an int >= 1, got {self.n_components!r}')
        if not (0 < self.f_low_factor < 1 < self.f_high_factor):
            raise ValueError('TankScenario: need 0 < f_low_factor < 1 < f_high_factor')
        if not (0 <= self.marker_center_height_m < self.marker_diameter_m / 2 + 1e-12):
            raise ValueError('TankScenario.marker_center_height_m must lie in [0, marker radius]')
        if not self.row_distances_m or not self.column_offsets_m:
            raise ValueError('TankScenario: the marker grid needs at least one row and column')
        if any(not (d > 0) for d in self.row_distances_m):
            raise ValueError('TankScenario.row_distances_m must all be > 0 (in front of the cameras)')
        if not (0 <= self.probe_marker < self.n_markers):
            raise ValueError(
                f'TankScenario.probe_marker {self.probe_marker} is not a marker index (0..{self.n_markers - 1})'
            )
        for name in ('width', 'height'):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 16):
                raise ValueError(f'TankScenario.{name} must be an int >= 16, got {v!r}')
        if not (self.noise_sigma >= 0):
            raise ValueError(f'TankScenario.noise_sigma must be >= 0, got {self.noise_sigma!r}')
        if self.temporal_noise not in ('patches', 'full'):
            raise ValueError(f"TankScenario.temporal_noise must be 'patches' or 'full', got {self.temporal_noise!r}")
        for name in ('glint_rate', 'red_glint_rate'):
            v = getattr(self, name)
            if not (v >= 0):
                raise ValueError(f'TankScenario.{name} must be >= 0, got {v!r}')
        for h in self.hidden:
            if len(h) != 3 or not (0 <= int(h[0]) < self.n_markers) or not (h[2] >= h[1]):
                raise ValueError(
                    f'TankScenario.hidden entry {h!r} must be (marker index, t_start, t_end) with t_end >= t_start'
                )
        if self.pitch_deg is not None and not (0 < self.pitch_deg < 90):
            raise ValueError(f'TankScenario.pitch_deg must be in (0, 90), got {self.pitch_deg!r}')
        # Every marker must be in front of both cameras and inside both images.
        sim_geom = _Geometry(self)
        for cam in (0, 1):
            uv, zc = sim_geom.project(cam, sim_geom.anchors3d())
            if np.any(zc <= 0):
                raise ValueError('TankScenario: a marker is behind a camera')
            w, h = self.image_size
            m = 0.06 * min(w, h)
            bad = (uv[:, 0] < m) | (uv[:, 0] > w - 1 - m) | (uv[:, 1] < m) | (uv[:, 1] > h - 1 - m)
            if np.any(bad):
                raise ValueError(
                    f'TankScenario: marker(s) {list(np.flatnonzero(bad) + 1)} '
                    'fall outside the image; change the grid or the camera'
                )

    @property
    def n_markers(self) -> int:
        return len(self.row_distances_m) * len(self.column_offsets_m)

    @property
    def n_frames(self) -> int:
        return int(round(self.duration_s * self.fps))

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height) in px of the rendered images."""
        if self.small:
            return self.width // 2, self.height // 2
        return self.width, self.height

    @property
    def fx(self) -> float:
        return self.focal_px / 2.0 if self.small else self.focal_px

    @property
    def pitch_rad(self) -> float:
        """Camera depression angle (rad); default aims at the grid centre."""
        if self.pitch_deg is not None:
            return math.radians(self.pitch_deg)
        d = 0.5 * (min(self.row_distances_m) + max(self.row_distances_m))
        return math.atan2(self.camera_height_m, d)

    def still(self) -> TankScenario:
        """The same rig with still water (Hs = 0): a still-water recording."""
        return replace(self, hs_m=0.0)


class _Geometry:
    """Camera poses and projections of a scenario (lab frame -> rectified pixels)."""

    def __init__(self, sc: TankScenario) -> None:
        self.sc = sc
        p = sc.pitch_rad
        zc = np.array([math.cos(p), 0.0, -math.sin(p)])
        xc = np.array([0.0, -1.0, 0.0])
        yc = np.cross(zc, xc)
        self.R = np.vstack([xc, yc, zc])  # rows: camera axes in lab coordinates
        B, H = sc.baseline_m, sc.camera_height_m
        self.centres = [np.array([0.0, B / 2, H]), np.array([0.0, -B / 2, H])]
        w, h = sc.image_size
        f = sc.fx
        self.K = np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
        self.P = [np.hstack([self.K, np.zeros((3, 1))]), np.hstack([self.K, np.array([[-f * B], [0.0], [0.0]])])]

    def anchors_xy(self) -> np.ndarray:
        """(n, 2) mooring points in the lab xy plane, seed order M1..M9."""
        pts = [(d, c) for d in self.sc.row_distances_m for c in self.sc.column_offsets_m]
        return np.array(pts, dtype=float)

    def anchors3d(self) -> np.ndarray:
        a = self.anchors_xy()
        return np.column_stack([a, np.full(len(a), self.sc.marker_center_height_m)])

    def to_cam(self, cam: int, X: np.ndarray) -> np.ndarray:
        return (np.atleast_2d(X) - self.centres[cam]) @ self.R.T

    def project(self, cam: int, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel (n, 2) and depth Zc (n,) of lab points X (n, 3)."""
        Xc = self.to_cam(cam, X)
        z = Xc[:, 2]
        with np.errstate(divide='ignore', invalid='ignore'):
            u = self.K[0, 0] * Xc[:, 0] / z + self.K[0, 2]
            v = self.K[1, 1] * Xc[:, 1] / z + self.K[1, 2]
        return np.column_stack([u, v]), z


@dataclass
class TankFrame:
    """One stereo frame pair with its truth.

    left, right: RGB uint8 (h, w, 3) rectified images.  K_*, P_*: rectified
    intrinsics / projections (right P[0,3] = -fx*B).  marker_xyz: (n, 3) lab
    positions of the sphere centres (m; z = eta + centre height).  marker_eta:
    (n,) water elevation at the markers' instantaneous positions (what a
    perfect floating gauge measures, m).  marker_eta_euler: (n,) elevation at
    the fixed mooring points.  probe_xy / probe_eta: resistive gauge (m).
    marker_uv_left/right: (n, 2) projected sphere centres (px), marker_radius_px
    (n,) apparent radii in the left image, visible: (n,) False where hidden.
    """

    index: int
    stamp_ns: int
    t: float
    left: np.ndarray
    right: np.ndarray
    K_left: np.ndarray
    P_left: np.ndarray
    K_right: np.ndarray
    P_right: np.ndarray
    marker_xyz: np.ndarray
    marker_eta: np.ndarray
    marker_eta_euler: np.ndarray
    probe_xy: np.ndarray
    probe_eta: float
    marker_uv_left: np.ndarray
    marker_uv_right: np.ndarray
    marker_radius_px: np.ndarray
    visible: np.ndarray


@dataclass
class TankTruth:
    """Truth time series of a run (no rendering).  Shapes: t (n,), per marker (n, m)."""

    t: np.ndarray
    marker_xyz: np.ndarray  # (n, m, 3) m, lab
    marker_eta: np.ndarray  # (n, m) m, Lagrangian (at the moving marker)
    marker_eta_euler: np.ndarray  # (n, m) m, at the fixed mooring points
    probe_eta: np.ndarray  # (n,) m
    probe_xy: np.ndarray  # (2,) m


_BG_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


class TankSimulation:
    """Renders and gives the truth of a TankScenario.

    frames() yields TankFrame objects; truth() computes the same truth for all
    frames at once without rendering.
    """

    def __init__(self, scenario: TankScenario) -> None:
        scenario.validate()
        self.sc = scenario
        self.geom = _Geometry(scenario)
        rng = np.random.default_rng(scenario.seed)
        self._init_waves(rng)
        self.anchors_xy = self.geom.anchors_xy()
        self.probe_xy = self.anchors_xy[scenario.probe_marker] + np.asarray(scenario.probe_offset_m, dtype=float)
        self._render_rng = np.random.default_rng([scenario.seed, 1])  # reset by frames()
        self._bg: list[np.ndarray] | None = None

    # ------------------------------------------------------------------ waves
    def _init_waves(self, rng: np.random.Generator) -> None:
        sc = self.sc
        th = math.radians(sc.wave_dir_deg)
        self.dir = np.array([math.cos(th), math.sin(th)])
        n = sc.n_components
        fp = 1.0 / sc.tp_s
        flo, fhi = sc.f_low_factor * fp, sc.f_high_factor * fp
        df = (fhi - flo) / n
        # Jittered frequencies: the record does not repeat after 1/df.
        f = flo + (np.arange(n) + rng.uniform(0.05, 0.95, n)) * df
        phi = rng.uniform(0.0, 2.0 * np.pi, n)
        if sc.hs_m > 0:
            s = jonswap(f, sc.hs_m, sc.tp_s, sc.gamma)
            a = np.sqrt(2.0 * s * df)
            a *= (sc.hs_m / 4.0) / math.sqrt(0.5 * float(np.sum(a * a)))  # exact Hm0
        else:
            a = np.zeros(n)
        self.freq, self.amp, self.phase = f, a, phi
        self.omega = 2.0 * np.pi * f
        self.k = wavenumber(f, sc.depth_m)
        # Surface horizontal excursion per unit amplitude (linear theory, z = 0).
        self.coth = 1.0 / np.tanh(self.k * sc.depth_m)

    def elevation(self, xy: np.ndarray, t: float | np.ndarray) -> np.ndarray:
        """Eulerian elevation (m) at lab points xy (..., 2) and time(s) t (broadcast)."""
        xy = np.asarray(xy, dtype=float)
        s = xy @ self.dir
        t = np.asarray(t, dtype=float)
        theta = s[..., None] * self.k - np.expand_dims(t, -1) * self.omega + self.phase
        return np.cos(theta) @ self.amp

    def marker_positions(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(xy (..., m, 2), eta (..., m)) of the floating markers at time(s) t.

        First-order horizontal orbital excursion of the surface particle that
        the marker rides on, then the exact linear surface at that point.
        """
        t = np.asarray(t, dtype=float)
        s0 = self.anchors_xy @ self.dir  # (m,)
        theta = s0[:, None] * self.k - t[..., None, None] * self.omega + self.phase
        if self.sc.lagrangian:
            xi = -(np.sin(theta) @ (self.amp * self.coth))  # (..., m)
        else:
            xi = np.zeros(theta.shape[:-1])
        xy = self.anchors_xy + xi[..., None] * self.dir
        eta = self.elevation(xy, t[..., None])
        return xy, eta

    def truth(self, n_frames: int | None = None) -> TankTruth:
        """Truth series for the first n_frames frames (default: the whole run)."""
        n = self.sc.n_frames if n_frames is None else int(n_frames)
        if n < 1:
            raise ValueError(f'n_frames must be >= 1, got {n}')
        t = np.arange(n) / self.sc.fps
        m = len(self.anchors_xy)
        xyz = np.empty((n, m, 3))
        eta = np.empty((n, m))
        for lo in range(0, n, 2048):  # chunks bound the (n, m, N) phase array
            tt = t[lo : lo + 2048]
            xy, e = self.marker_positions(tt)
            xyz[lo : lo + len(tt), :, :2] = xy
            xyz[lo : lo + len(tt), :, 2] = e + self.sc.marker_center_height_m
            eta[lo : lo + len(tt)] = e
        euler = np.empty((n, m))
        probe = np.empty(n)
        for lo in range(0, n, 2048):
            tt = t[lo : lo + 2048]
            euler[lo : lo + len(tt)] = self.elevation(self.anchors_xy[None], tt[:, None])
            probe[lo : lo + len(tt)] = self.elevation(self.probe_xy, tt)
        return TankTruth(
            t=t, marker_xyz=xyz, marker_eta=eta, marker_eta_euler=euler, probe_eta=probe, probe_xy=self.probe_xy.copy()
        )

    def mean_level_rise(self) -> float:
        """Theoretical Lagrangian mean-level rise sum a^2 k coth(kh) / 2 (m)."""
        return float(0.5 * np.sum(self.amp**2 * self.k * self.coth))

    # -------------------------------------------------------------- rendering
    def _background(self, cam: int) -> np.ndarray:
        """Static view of the water (float32 RGB 0..255) for camera cam."""
        sc = self.sc
        w, h = sc.image_size
        g = self.geom
        rng = np.random.default_rng([sc.seed, 2, cam])
        u = np.arange(w, dtype=np.float32)
        v = np.arange(h, dtype=np.float32)[:, None]
        # Ray directions in the lab frame and their intersection with z = 0.
        dx = (u - g.K[0, 2]) / g.K[0, 0]
        dy = (v - g.K[1, 2]) / g.K[1, 1]
        R = g.R.astype(np.float32)
        rz = dx * R[0, 2] + dy * R[1, 2] + R[2, 2]
        rz = np.minimum(rz, -1e-3)
        lam = -sc.camera_height_m / rz
        px = g.centres[cam][0] + lam * (dx * R[0, 0] + dy * R[1, 0] + R[2, 0])
        py = g.centres[cam][1] + lam * (dx * R[0, 1] + dy * R[1, 1] + R[2, 1])
        dist = np.hypot(px, py)
        # Ripple texture: short capillary ripples in world coordinates (they
        # shrink with distance like the real surface), brighter far away where
        # the grazing reflection of the hall grows (Fresnel).
        px, py = px.astype(np.float32), py.astype(np.float32)
        tex = np.zeros_like(px, dtype=np.float32)
        for _ in range(6):
            kk = rng.uniform(15.0, 40.0)
            a = rng.uniform(0, np.pi)
            tex += np.cos(
                np.float32(kk * math.cos(a)) * px + np.float32(kk * math.sin(a)) * py + np.float32(rng.uniform(0, 6.3))
            )
        tex /= 6.0
        fres = np.clip((dist - 7.0) / 35.0, 0.0, 1.0)
        base = np.array([18.0, 32.0, 42.0], dtype=np.float32)
        img = base + (14.0 + 18.0 * fres)[..., None] * np.array([0.7, 0.9, 1.0], dtype=np.float32)
        img = img + (6.0 * tex)[..., None]
        far = dist > 45.0  # far tank wall
        img[far] = np.array([95.0, 92.0, 88.0], dtype=np.float32)
        # Fixed lamp reflections: bright warm-white streaks elongated along v.
        for _ in range(8):
            cu, cv = rng.uniform(0, w), rng.uniform(0.1 * h, 0.9 * h)
            su, sv = rng.uniform(3, 10) * w / 1920, rng.uniform(10, 40) * h / 1080
            # Drawn in a +-4 sigma window only: full-frame Gaussians are slow.
            ua, ub = max(int(cu - 4 * su), 0), min(int(cu + 4 * su) + 1, w)
            va, vb = max(int(cv - 4 * sv), 0), min(int(cv + 4 * sv) + 1, h)
            if ub <= ua or vb <= va:
                continue
            gauss = np.exp(-0.5 * (((u[ua:ub] - cu) / su) ** 2 + ((v[va:vb] - cv) / sv) ** 2))
            img[va:vb, ua:ub] += (200.0 * gauss)[..., None] * np.array([1.0, 0.97, 0.9], dtype=np.float32)
        if sc.noise_sigma > 0:
            img += rng.standard_normal(img.shape, dtype=np.float32) * np.float32(sc.noise_sigma)
        return np.clip(img, 0, 255).astype(np.uint8)

    def _ensure_background(self) -> None:
        if self._bg is None:
            sc = self.sc
            # The static background depends only on the rig and the seed:
            # runs that share them (still + wave recording) share it.
            key = (sc.image_size, sc.fx, sc.pitch_rad, sc.camera_height_m, sc.baseline_m, sc.seed, sc.noise_sigma)
            if key not in _BG_CACHE:
                if len(_BG_CACHE) >= 4:
                    _BG_CACHE.pop(next(iter(_BG_CACHE)))
                bgs = (self._background(0), self._background(1))
                for b in bgs:
                    b.flags.writeable = False
                _BG_CACHE[key] = bgs
            self._bg = list(_BG_CACHE[key])  # read-only: frames() copies them
            rng = np.random.default_rng([self.sc.seed, 3])
            # Noise bank: random windows of it give fresh per-frame noise cheaply.
            self._noise = rng.normal(0.0, max(self.sc.noise_sigma, 1e-6), (256, 256, 3)).astype(np.int16)
            if self.sc.temporal_noise == 'full':
                w, h = self.sc.image_size
                self._full_noise = []
                for _ in range(3):
                    n = rng.normal(0.0, max(self.sc.noise_sigma, 1e-6), (h, w, 3))
                    self._full_noise.append((np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8)))

    def _noise_patch(self, ph: int, pw: int) -> np.ndarray:
        nb = self._noise
        ph, pw = min(ph, nb.shape[0]), min(pw, nb.shape[1])
        r = self._render_rng
        y0 = int(r.integers(0, nb.shape[0] - ph + 1))
        x0 = int(r.integers(0, nb.shape[1] - pw + 1))
        return nb[y0 : y0 + ph, x0 : x0 + pw]

    def _occlusion_z(self, xy: np.ndarray, z_centre: np.ndarray, t: float) -> np.ndarray:
        """Lab height (m) below which each marker is hidden from the cameras.

        Line of sight from the baseline midpoint: a crest at horizontal distance
        s in front of the marker hides marker points lower than
        eta(p - s d) - s * tan(depression).  s = 0 is the waterline.
        """
        s = np.linspace(0.0, 0.6, 13)
        to_cam = -xy / np.linalg.norm(xy, axis=1, keepdims=True)  # cameras near (0, 0)
        pts = xy[:, None, :] + s[None, :, None] * to_cam[:, None, :]
        eta = self.elevation(pts, t)  # (m, 13)
        slope = (self.sc.camera_height_m - z_centre) / np.linalg.norm(xy, axis=1)
        zc = eta - s[None, :] * slope[:, None]
        if not self.sc.occlusion:
            return eta[:, 0]
        return zc.max(axis=1)

    def _draw_marker(
        self, img: np.ndarray, u: float, v: float, r: float, v_clip: float, light: np.ndarray, reflection: bool
    ) -> None:
        """Shaded, anti-aliased sphere of radius r px at (u, v), hidden below v_clip."""
        h, w = img.shape[:2]
        m = int(math.ceil(r)) + 2
        x0, x1 = max(int(u) - m, 0), min(int(u) + m + 2, w)
        y0, y1 = max(int(v) - m, 0), min(int(v) + m + 2, h)
        if x1 <= x0 or y1 <= y0:
            return
        xx = np.arange(x0, x1, dtype=np.float32)[None, :] - u
        yy = np.arange(y0, y1, dtype=np.float32)[:, None] - v
        d = np.sqrt(xx * xx + yy * yy)
        cov = np.clip(r + 0.5 - d, 0.0, 1.0)
        cov = cov * np.clip(v_clip - (yy + v) + 0.5, 0.0, 1.0)
        nx, ny = np.clip(xx / r, -1, 1), np.clip(yy / r, -1, 1)
        nz = -np.sqrt(np.clip(1.0 - nx * nx - ny * ny, 0.0, 1.0))
        ndl = np.clip(nx * light[0] + ny * light[1] + nz * light[2], 0.0, 1.0)
        hv = light + np.array([0.0, 0.0, -1.0])
        hv = hv / np.linalg.norm(hv)
        spec = np.clip(nx * hv[0] + ny * hv[1] + nz * hv[2], 0.0, 1.0) ** 60
        shade = 0.35 + 0.65 * ndl
        albedo = np.array([215.0, 28.0, 22.0], dtype=np.float32)
        col = shade[..., None] * albedo + (230.0 * spec)[..., None]
        patch = img[y0:y1, x0:x1].astype(np.float32)
        out = patch * (1.0 - cov[..., None]) + col * cov[..., None]
        img[y0:y1, x0:x1] = np.clip(out, 0, 255).astype(np.uint8)
        if reflection:
            # Mirrored image in the rippled water: dim (Fresnel ~0.2 at 75 deg
            # incidence), stretched, broken by ripples into streaks.
            ry0, ry1 = int(v_clip) + 1, min(int(v_clip + 2.2 * r) + 2, h)
            if ry1 > ry0:
                yy2 = np.arange(ry0, ry1, dtype=np.float32)[:, None] - v_clip
                d2 = np.sqrt(xx * xx + (yy2 / 1.1 - r) ** 2)
                c2 = np.clip(r + 0.5 - d2, 0.0, 1.0)
                streak = 0.5 + 0.5 * np.cos(2.7 * yy2 + self._render_rng.uniform(0, 6.3))
                c2 = 0.22 * c2 * streak
                p2 = img[ry0:ry1, x0:x1].astype(np.float32)
                o2 = p2 * (1 - c2[..., None]) + albedo * 0.8 * c2[..., None]
                img[ry0:ry1, x0:x1] = np.clip(o2, 0, 255).astype(np.uint8)

    def _draw_spot(self, img: np.ndarray, u: float, v: float, r: float, colour: np.ndarray) -> None:
        """Additive Gaussian spot (glint) of 1-sigma radius r px."""
        h, w = img.shape[:2]
        m = int(math.ceil(2.5 * r)) + 1
        x0, x1 = max(int(u) - m, 0), min(int(u) + m + 2, w)
        y0, y1 = max(int(v) - m, 0), min(int(v) + m + 2, h)
        if x1 <= x0 or y1 <= y0:
            return
        xx = np.arange(x0, x1, dtype=np.float32)[None, :] - u
        yy = np.arange(y0, y1, dtype=np.float32)[:, None] - v
        gs = np.exp(-0.5 * (xx * xx + yy * yy) / (r * r))
        p = img[y0:y1, x0:x1].astype(np.float32) + gs[..., None] * colour
        img[y0:y1, x0:x1] = np.clip(p, 0, 255).astype(np.uint8)

    def frames(
        self, n_frames: int | None = None, copy: bool = True, markers: list[int] | None = None
    ) -> Iterator[TankFrame]:
        """Yield the run's frames in order.

        copy=False yields views of two internal buffers that the next frame
        overwrites (faster; copy them if you keep them).  markers: draw only
        these marker indices (the others are absent from the images; the
        truth still covers all markers) -- for long runs of one gauge.
        """
        sc = self.sc
        n = sc.n_frames if n_frames is None else int(n_frames)
        if n < 0:
            raise ValueError(f'n_frames must be >= 0, got {n}')
        m_all = len(self.anchors_xy)
        sel = list(range(m_all)) if markers is None else [int(j) for j in markers]
        if any(not (0 <= j < m_all) for j in sel):
            raise ValueError(f'frames: marker indices must lie in 0..{m_all - 1}, got {markers!r}')
        self._ensure_background()
        g = self.geom
        bufs = [b.copy() for b in self._bg]
        dirty: list[list[tuple[int, int, int, int]]] = [[], []]
        scale = 0.5 if sc.small else 1.0
        box = int(round(40 * scale))  # half size of the re-noised patch (px)
        radius_m = sc.marker_diameter_m / 2
        # Light from above and from behind the cameras, in camera coordinates.
        light = g.R @ np.array([-0.45, 0.0, 0.89])
        light = light / np.linalg.norm(light)
        # Fresh generator per call: every frames() call renders the same run.
        self._render_rng = rr = np.random.default_rng([sc.seed, 1])
        wimg, himg = sc.image_size
        for i in range(n):
            t = i / sc.fps
            xy, eta = self.marker_positions(np.array(t))
            xyz = np.column_stack([xy, eta + sc.marker_center_height_m])
            visible = np.ones(len(xy), dtype=bool)
            for mi, t0, t1 in sc.hidden:
                if t0 <= t <= t1:
                    visible[int(mi)] = False
            zocc = np.full(m_all, np.nan)
            zocc[sel] = self._occlusion_z(xy[sel], xyz[sel, 2], t)
            uvs, radii = [], []
            for cam in (0, 1):
                img = bufs[cam]
                if sc.temporal_noise == 'full':
                    pos, neg = self._full_noise[int(rr.integers(0, 3))]
                    np.copyto(img, self._bg[cam])
                    img += np.minimum(pos, 255 - img)
                    img -= np.minimum(neg, img)
                else:
                    for y0, y1, x0, x1 in dirty[cam]:
                        img[y0:y1, x0:x1] = self._bg[cam][y0:y1, x0:x1]
                uv, zc = g.project(cam, xyz)
                clip_pts = xyz.copy()
                clip_pts[:, 2] = zocc
                uvc, _ = g.project(cam, clip_pts)
                r_px = g.K[0, 0] * radius_m / zc
                uvs.append(uv)
                radii.append(r_px)
                new_dirty = []
                for j in sel:
                    u, v = uv[j]
                    y0, y1 = max(int(v) - box, 0), min(int(v) + box + 1, himg)
                    x0, x1 = max(int(u) - box, 0), min(int(u) + box + 1, wimg)
                    if y1 <= y0 or x1 <= x0:
                        continue
                    new_dirty.append((y0, y1, x0, x1))
                    if sc.temporal_noise == 'patches' and sc.noise_sigma > 0:
                        bg = self._bg[cam][y0:y1, x0:x1].astype(np.int16)
                        nz = self._noise_patch(y1 - y0, x1 - x0)
                        hh, ww = nz.shape[:2]
                        bg[:hh, :ww] += nz
                        img[y0:y1, x0:x1] = np.clip(bg, 0, 255).astype(np.uint8)
                dirty[cam] = new_dirty
                # Water glints first: the sphere hides the water behind it,
                # so a glint never lies on top of a marker, only next to it.
                for j in sel:
                    u, v = uv[j]
                    # White glints near the marker (low saturation: they tempt
                    # a brightness detector, not a hue one).
                    for _ in range(rr.poisson(sc.glint_rate)):
                        gu = u + rr.uniform(-0.8, 0.8) * box
                        gv = v + rr.uniform(-0.8, 0.8) * box
                        self._draw_spot(
                            img,
                            gu,
                            gv,
                            rr.uniform(0.6, 1.8) * scale * 1.5,
                            np.array([230.0, 225.0, 215.0]) * rr.uniform(0.5, 1.0),
                        )
                    # Tiny red glints (marker light on ripple facets): 1-2 px.
                    for _ in range(rr.poisson(sc.red_glint_rate)):
                        gu = u + rr.uniform(-0.7, 0.7) * box
                        gv = v + rr.uniform(0.3, 0.8) * box
                        self._draw_spot(img, gu, gv, 0.5, np.array([170.0, 10.0, 5.0]) * rr.uniform(0.6, 1.0))
                for j in sel:
                    if visible[j]:
                        u, v = uv[j]
                        self._draw_marker(img, u, v, r_px[j], uvc[j, 1], light, sc.reflections)
            left, right = (bufs[0].copy(), bufs[1].copy()) if copy else (bufs[0], bufs[1])
            yield TankFrame(
                index=i,
                stamp_ns=int(sc.start_ns + round(i * 1e9 / sc.fps)),
                t=t,
                left=left,
                right=right,
                K_left=g.K.copy(),
                P_left=g.P[0].copy(),
                K_right=g.K.copy(),
                P_right=g.P[1].copy(),
                marker_xyz=xyz,
                marker_eta=eta.copy(),
                marker_eta_euler=self.elevation(self.anchors_xy, t),
                probe_xy=self.probe_xy.copy(),
                probe_eta=float(self.elevation(self.probe_xy, t)),
                marker_uv_left=uvs[0],
                marker_uv_right=uvs[1],
                marker_radius_px=radii[0],
                visible=visible,
            )


def benchmark(n_frames: int = 30, small: bool = False) -> dict[str, float]:
    """Rendering speed: {'fps': frames/s, 'width', 'height', 'setup_s'}."""
    sc = TankScenario(small=small, duration_s=max(n_frames, 1) / 30.0)
    t0 = time.perf_counter()
    sim = TankSimulation(sc)
    sim._ensure_background()
    t1 = time.perf_counter()
    for _ in sim.frames(n_frames, copy=False):
        pass
    t2 = time.perf_counter()
    w, h = sc.image_size
    return {'fps': n_frames / max(t2 - t1, 1e-9), 'width': float(w), 'height': float(h), 'setup_s': t1 - t0}
