"""Stereo renderer of the simulated sea with real occlusion (a "voxel space" column walk).

Per frame (both cameras share one rotation, see camera.py):
1. eta and its slopes on a Cartesian grid around the rig, one matrix product (SeaSurface.grid);
   spacing ~1/10 of the shortest wavelength that carries more than 0.5 % of the variance.
2. Each camera is rendered as a *level* virtual camera (same centre, yaw and focal length, no
   roll or pitch): each column is then a vertical plane, and walking out along its ground line
   while keeping the running minimum of the projected row v = cy + f (h - eta) / Z gives the
   visible surface with exact occlusion (hits refined between the bracketing samples). Cost
   O(width x steps), in numba loops (_kernels.py); the two cameras render in two threads.
3. Shading: Schlick-Fresnel mix of a sky gradient and the water colour, a texture tied to the water's
   world position (the same for both cameras, 2-8 px on screen at every range), sun glint, whitecaps.
4. The rotation homography K R K^-1 maps the level canvas into the real camera; inverse depth is
   interpolated bilinearly (exact for planes) and gives depth Z and disparity f B / Z. The
   horizon is the exact, anti-aliased image of the sea plane's vanishing line (flat earth).

Truth of the left camera per frame: disparity (float32 px) and depth Z (m), NaN on the sky, the
horizon row and depth discontinuities; occlusion (bool: left water pixels hidden from the other
camera by nearer water, the strips behind crests a matcher cannot match, seed 001);
out_of_frame (bool: the point falls outside the other image); crests (CrestLine list).

Limits, measured with the speed in docs/sim.md: the texture is point-sampled (back faces seen
from crest height look different to the two cameras); a low vertical rig has a disparity
gradient of B/h px per px along the matching direction; the sea is flat beyond max_range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from wave_perception.sim import _kernels as _k
from wave_perception.sim.camera import StereoRig, horizon_line, project
from wave_perception.sim.surface import SeaSurface

CREST_PIECE_TOL_PX = 1.0  # px, largest deviation of a ridge point from its crest piece's straight line
CREST_MIN_PIECE_PX = 6.0  # px, shortest crest piece reported
BACK_FACE_RISE_TOL_M = 0.001  # m, a rise of the surface behind a ridge that ends its back face


def _split_polyline(q: np.ndarray, tol: float) -> list[tuple[int, int]]:
    """Douglas-Peucker: index ranges (a, b), inclusive, of pieces of the ordered points q (N, 2)
    whose points all lie within tol of the chord q[a] -> q[b]."""
    out: list[tuple[int, int]] = []
    stack = [(0, len(q) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            out.append((a, b))
            continue
        d = q[b] - q[a]
        n = math.hypot(d[0], d[1])
        r = q[a + 1 : b] - q[a]
        dist = np.abs(r[:, 0] * d[1] - r[:, 1] * d[0]) / n if n > 1e-9 else np.hypot(r[:, 0], r[:, 1])
        k = int(np.argmax(dist))
        if dist[k] <= tol:
            out.append((a, b))
        else:
            m = a + 1 + k
            stack.append((m, b))
            stack.append((a, m))
    return sorted(out)


@dataclass(frozen=True)
class RenderOptions:
    """Renderer settings. samples_per_px: march samples per image row of a flat sea (>= 1);
    max_range: m, farthest rendered water before the flat far-sea fill (None: where the
    significant wave height is < 1 px tall, clipped to [30, 300] m); grid_spacing: m (None: from
    the spectrum); max_grid_points: cap on the surface grid size; texture_px: dominant
    texture period on screen (px); texture_contrast: relative albedo modulation."""

    samples_per_px: float = 1.25
    max_range: float | None = None
    grid_spacing: float | None = None
    max_grid_points: int = 160_000
    texture_px: float = 6.0
    texture_contrast: float = 0.3
    texture_seed: int = 12345
    sun_glint: bool = True
    sun_elevation_deg: float = 35.0
    sun_azimuth_deg: float = 200.0
    whitecaps: bool = True
    whitecap_slope: float = 0.45
    sky_horizon_rgb: tuple[float, float, float] = (215.0, 222.0, 230.0)
    sky_zenith_rgb: tuple[float, float, float] = (70.0, 120.0, 190.0)
    water_rgb: tuple[float, float, float] = (12.0, 45.0, 60.0)
    rms_roughness: float = 0.04  # rad, unresolved facet tilt: caps the Fresnel reflectance
    threads: int = 2  # render the two cameras in parallel threads (1: sequential)
    texture_follows_water: bool = True  # texture at the particles' mean positions (moves with the orbital motion)


@dataclass
class CrestLine:
    """A straight piece of a crest of the simulated surface, as the left camera sees it.

    The crest's ridge (StereoRenderer._crests) is followed where the left camera sees it; a
    curved ridge gives several pieces (StereoRenderer._finish_crests). Image coordinates are of
    the left image; ranges and lengths are horizontal, on the sea plane.
    """

    u1: float  # px, left end of the piece in the left image (u1 <= u2)
    v1: float  # px, row of the left end
    u2: float  # px, right end
    v2: float  # px, row of the right end
    range: float  # m, horizontal distance from the left optical centre to the piece's middle ridge point
    bearing: float  # rad in base_link (0 ahead, > 0 to port)
    crest_elevation: float  # m above mean water, highest point of the piece
    height: float  # m, prominence along the view: crest minus the higher trough (lowest point before a higher crest)
    length: float  # m on the sea plane
    shadow_length: float  # m of water behind the crest (line of sight through the midpoint) hidden from the left camera
    shadow_length_other: float  # m, the same for the other camera
    occluded_px: int  # occlusion-mask pixels in the 8 px band just beyond the crest in the image
    hides_from_other: bool  # occluded_px >= 3: the crest makes an occlusion hole for the matcher
    midpoint_world: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, world ridge point under the piece's middle
    wave_id: int = -1  # id of the matching centreline TruthWave, -1 if none
    ridge_points: np.ndarray | None = field(default=None, repr=False)  # (N, 7) m: visible edge xyz, height, ridge xyz


@dataclass
class StereoRender:
    """Output of StereoRenderer.render (see module docstring for the truth definitions)."""

    left: np.ndarray  # (H, W, 3) uint8 RGB, primary camera
    right: np.ndarray  # (H, W, 3) uint8 RGB, second camera (right or lower)
    disparity: np.ndarray  # (H, W) float32 px, NaN invalid
    depth: np.ndarray  # (H, W) float32 m, NaN invalid
    depth_right: np.ndarray  # (H, W) float32 m, second camera
    occlusion: np.ndarray  # (H, W) bool
    out_of_frame: np.ndarray  # (H, W) bool
    water: np.ndarray  # (H, W) bool, left pixel shows water (alpha > 0.5)
    horizon: tuple[float, float]  # (slope, intercept) of v = slope u + intercept, left image
    crests: list[CrestLine] = field(default_factory=list)


def _bilinear_tab_1_32() -> np.ndarray:
    """(1024, 4) float32 bilinear weights on a 1/32 px grid, index fy*32 + fx, order (y0x0, y0x1, y1x0, y1x1)
    (the weights cv2.remap uses for float64 images; the colour canvas is looked up with them)."""
    t = np.arange(32, dtype=np.float32) / np.float32(32.0)
    w0, w1 = np.float32(1.0) - t, t
    fy, fx = np.divmod(np.arange(1024), 32)
    return np.ascontiguousarray(np.stack([w0[fy] * w0[fx], w0[fy] * w1[fx], w1[fy] * w0[fx], w1[fy] * w1[fx]], axis=1))


_WTAB = _bilinear_tab_1_32()


def _make_tile(seed: int, n: int = 512) -> np.ndarray:
    """Periodic band-limited noise tile (float32, std 1), dominant period ~6 texels."""
    rng = np.random.default_rng(seed)
    white = rng.standard_normal((n, n))
    fx = np.fft.fftfreq(n)
    fr = np.hypot(fx[None, :], fx[:, None])
    band = np.exp(-0.5 * ((np.log(np.maximum(fr, 1e-6)) - math.log(1 / 6.0)) / 0.35) ** 2)
    t = np.real(np.fft.ifft2(np.fft.fft2(white) * band))
    t = t / t.std()
    return np.tanh(0.8 * t).astype(np.float32) / np.float32(np.tanh(0.8 * t).std())


class StereoRenderer:
    """Renders left/right images and per-pixel truth of a SeaSurface seen by a StereoRig.

    texture_yaw: rad, fixed world orientation of the texture's anisotropy (the boat heading).
    """

    LAMBDA_TEX = 6.0  # texels per dominant texture period in the tile

    def __init__(
        self, surface: SeaSurface, rig: StereoRig, options: RenderOptions = RenderOptions(), texture_yaw: float = 0.0
    ) -> None:
        self.surface = surface
        self.rig = rig
        self.o = options
        self.texture_yaw = texture_yaw
        c = surface.components
        self.hs = c.hm0 if len(c) else 0.0
        # m, wavelength of the most energetic component (how far a crest's back face can reach)
        self.peak_wavelength = float(2 * math.pi / max(c.k[int(np.argmax(c.amplitude))], 1e-6)) if len(c) else 10.0
        f = rig.focal_px
        if options.max_range is not None:
            self.max_range = float(options.max_range)
        else:
            self.max_range = float(np.clip(f * max(self.hs, 1e-3) / 1.0, 30.0, 300.0))
        if options.grid_spacing is not None:
            self.spacing0 = float(options.grid_spacing)
        else:
            self.spacing0 = self._spacing_from_spectrum()
        self.tile = _make_tile(options.texture_seed)
        self.crest_min_height: float | None = None  # m, smallest crest of the truth; None: 0.1 hs
        self.r_ref = 0.25  # m, range of texture octave 0
        self._sun = np.array(
            [
                math.cos(math.radians(options.sun_elevation_deg)) * math.cos(math.radians(options.sun_azimuth_deg)),
                math.cos(math.radians(options.sun_elevation_deg)) * math.sin(math.radians(options.sun_azimuth_deg)),
                math.sin(math.radians(options.sun_elevation_deg)),
            ]
        )

    def _spacing_from_spectrum(self) -> float:
        c = self.surface.components
        if len(c) == 0 or c.m0 <= 0:
            return 1.0
        k = c.k
        var = c.amplitude**2 / 2
        order = np.argsort(-k)  # shortest waves first
        cum = np.cumsum(var[order]) / var.sum()
        idx = int(np.searchsorted(cum, 0.005))
        kcut = k[order][min(idx, len(k) - 1)]
        return float(np.clip(2 * math.pi / kcut / 10.0, 0.02, 5.0))

    # ------------------------------------------------------------------ geometry
    def _level_frame(self, R_wc: np.ndarray):
        z = R_wc[:, 2]
        fh = np.array([z[0], z[1], 0.0])
        n = np.linalg.norm(fh)
        if n < 0.2:
            raise ValueError(
                'camera looks too steeply up or down for the renderer (optical axis within 11 deg of vertical)'
            )
        zl = fh / n
        xl = np.array([zl[1], -zl[0], 0.0])
        yl = np.array([0.0, 0.0, -1.0])
        R_wl = np.stack([xl, yl, zl], axis=1)
        return R_wl, R_wl.T @ R_wc  # M: real optical -> level optical

    def _canvas(self, M: np.ndarray, top_margin_px: float):
        rig = self.rig
        W, H, f = rig.width, rig.height, rig.focal_px
        Kinv = np.linalg.inv(rig.K)
        n = 64
        us = np.concatenate(
            [np.linspace(-0.5, W - 0.5, n), np.full(n, W - 0.5), np.linspace(W - 0.5, -0.5, n), np.full(n, -0.5)]
        )
        vs = np.concatenate(
            [np.full(n, -0.5), np.linspace(-0.5, H - 0.5, n), np.full(n, H - 0.5), np.linspace(H - 0.5, -0.5, n)]
        )
        d = M @ (Kinv @ np.stack([us, vs, np.ones_like(us)]))
        # Keep the parts of the border at or below the top margin (the rest sees only sky).
        tmax = math.tan(math.radians(78.0))
        ok = d[2] > 1e-6
        ul = np.full_like(us, np.nan)
        vl = np.full_like(us, np.nan)
        ul[ok] = f * d[0, ok] / d[2, ok]
        vl[ok] = f * d[1, ok] / d[2, ok]
        # Points behind or too steep: clamp to the steepest renderable row.
        vl = np.where(ok, np.minimum(vl, f * tmax), f * tmax)
        vmin_needed = max(-top_margin_px, float(np.nanmin(np.where(ok, vl, np.inf))) - 1.0)
        below = vl >= vmin_needed
        # also include where the border crosses the top margin row
        cross = []
        for i in range(len(us)):
            j = (i + 1) % len(us)
            if ok[i] and ok[j] and (vl[i] - vmin_needed) * (vl[j] - vmin_needed) < 0:
                a = (vmin_needed - vl[i]) / (vl[j] - vl[i])
                cross.append(ul[i] + a * (ul[j] - ul[i]))
        uu = np.concatenate([ul[below & ok], np.array(cross)])
        if len(uu) == 0:
            return None
        vmax = float(np.nanmax(vl[below])) if np.any(below) else vmin_needed
        u0 = int(math.floor(np.nanmin(uu))) - 2
        u1 = int(math.ceil(np.nanmax(uu))) + 2
        v0 = int(math.floor(vmin_needed)) - 2
        v1 = int(math.ceil(vmax)) + 2
        if (u1 - u0) * (v1 - v0) > 6 * W * H:
            raise ValueError('camera attitude needs a render canvas > 6x the image (looking too steeply down)')
        return u0, u1, v0, v1

    # ------------------------------------------------------------------ main entry
    def _pool(self):
        if getattr(self, '_executor', None) is None:
            from concurrent.futures import ThreadPoolExecutor

            self._executor = ThreadPoolExecutor(max_workers=self.o.threads, thread_name_prefix='sea-render')
        return self._executor

    def _pixel_rays(self):
        """Cached per-pixel homogeneous coordinates (u, v) and 1/|K^-1 [u v 1]| of the real image."""
        if getattr(self, '_rays', None) is None:
            rig = self.rig
            uu, vv = np.meshgrid(np.arange(rig.width, dtype=np.float32), np.arange(rig.height, dtype=np.float32))
            f = rig.focal_px
            xn = (uu - rig.K[0, 2]) / f
            yn = (vv - rig.K[1, 2]) / f
            self._rays = (xn, yn, (1.0 / np.sqrt(xn * xn + yn * yn + 1.0)).astype(np.float32))
        return self._rays

    def render(
        self, t: float, C_left: np.ndarray, C_right: np.ndarray, R_wc: np.ndarray, boat_yaw: float
    ) -> StereoRender:
        """Render both cameras at time t (s); centres (m) and the common R_world_optical (see camera.py)."""
        rig = self.rig
        f = rig.focal_px
        W, H = rig.width, rig.height
        R_wl, M = self._level_frame(R_wc)
        zl = R_wl[:, 2]
        centre = 0.5 * (C_left + C_right)
        yaw = math.atan2(zl[1], zl[0])
        h_low = min(float(C_left[2]), float(C_right[2]))
        grid = self._grid(t, centre, yaw, M)
        eta_hi = float(grid['eta'].max()) if grid['eta'].size else 0.0
        # Rows above the level horizon are needed only where crests can rise above the camera.
        top_margin = 2.0
        if eta_hi > h_low - 0.01:
            top_margin = max(top_margin, min(f * (eta_hi - h_low + 0.02) / 0.1, 3.0 * H))
        canvas = self._canvas(M, top_margin)
        # --- real image -> level canvas map (common rotation => one map for both cameras) and the sky
        xn, yn, inv_norm = self._pixel_rays()
        u0, u1, v0, v1 = canvas if canvas is not None else (0, 1, 0, 1)
        mx = np.empty((H, W), np.float32)
        my = np.empty((H, W), np.float32)
        inv_dz = np.empty((H, W), np.float32)
        sky = np.empty((H, W, 3), np.float32)
        _k.frame_maps(
            xn,
            yn,
            inv_norm,
            np.ascontiguousarray(M, dtype=np.float64),
            np.ascontiguousarray(R_wc[2], dtype=np.float64),
            float(f),
            float(u0),
            float(v0),
            np.asarray(self.o.sky_horizon_rgb, np.float32),
            np.asarray(self.o.sky_zenith_rgb, np.float32),
            mx,
            my,
            inv_dz,
            sky,
        )
        maps = (mx, my, inv_dz, sky)
        if self.o.threads > 1:
            # the compiled kernels release the GIL: the two cameras render in parallel
            futs = [
                self._pool().submit(self._render_camera, t, C, canvas, grid, R_wl, centre, maps)
                for C in (C_left, C_right)
            ]
            crests = self._crests(t, grid, C_left, C_right, R_wc, boat_yaw)  # meanwhile, on this thread
            outs = [fu.result() for fu in futs]
        else:
            outs = [self._render_camera(t, C, canvas, grid, R_wl, centre, maps) for C in (C_left, C_right)]
            crests = self._crests(t, grid, C_left, C_right, R_wc, boat_yaw)
        left, right = outs[0][0], outs[1][0]
        depth, depth_r = outs[0][2], outs[1][2]
        disp = (f * rig.baseline_m / depth).astype(np.float32)
        occl, oof = self._occlusion(disp, depth, depth_r)
        hz = horizon_line(rig.K, R_wc)
        res = StereoRender(left, right, disp, depth, depth_r, occl, oof, outs[0][1] > 0.5, hz)
        res.crests = self._finish_crests(crests, grid, boat_yaw, C_left, C_right, R_wc, depth, occl)
        return res

    def _render_camera(
        self, t: float, C: np.ndarray, canvas, grid: dict, R_wl: np.ndarray, centre: np.ndarray, maps: tuple
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One camera in the real image: (uint8 RGB, alpha, depth Z m along the optical axis, NaN off water)."""
        mx, my, inv_dz, sky = maps
        H, W = mx.shape
        cam = self._render_level(t, C, canvas, grid, R_wl, centre)
        if cam is None:
            return (
                np.clip(sky + np.float32(0.5), 0, 255).astype(np.uint8),
                np.zeros((H, W), np.float32),
                np.full((H, W), np.nan, np.float32),
            )
        rgb = np.empty((H, W, 3), np.uint8)
        alpha = np.empty((H, W), np.float32)
        z = np.empty((H, W), np.float32)
        # colour over the sky; inverse depth bilinear (exact for planes), the nearest sample next
        # to occlusion edges (a mixture there would be no surface at all), NaN unless the 2x2
        # neighbourhood is all water
        _k.composite(cam['rgb'], cam['alpha'], cam['invz'], cam['edge'], mx, my, inv_dz, sky, _WTAB, rgb, alpha, z)
        return rgb, alpha, z

    # ------------------------------------------------------------------ pieces
    def _grid(self, t: float, centre: np.ndarray, yaw: float, M: np.ndarray) -> dict:
        rig = self.rig
        # lateral field: widest |x/z| of the level rays of the image border (+ margin)
        Kinv = np.linalg.inv(rig.K)
        cu = np.array(
            [
                [-0.5, -0.5, 1],
                [rig.width - 0.5, -0.5, 1],
                [-0.5, rig.height - 0.5, 1],
                [rig.width - 0.5, rig.height - 0.5, 1],
                [-0.5, rig.height / 2, 1],
                [rig.width - 0.5, rig.height / 2, 1],
            ]
        ).T
        d = M @ (Kinv @ cu)
        smax = float(np.max(np.abs(d[0] / np.maximum(d[2], 0.2)))) + 0.05
        zmax = self.max_range
        half_b = rig.baseline_m
        spacing = self.spacing0
        x_lo = -half_b - 2 * spacing
        x_hi = zmax + 2 * spacing
        y_half = zmax * smax + half_b + 2 * spacing
        npts = (x_hi - x_lo) * 2 * y_half / spacing**2
        if npts > self.o.max_grid_points:
            spacing *= math.sqrt(npts / self.o.max_grid_points)
            x_lo = -half_b - 2 * spacing
            x_hi = zmax + 2 * spacing
            y_half = zmax * smax + half_b + 2 * spacing
        xs = np.arange(x_lo, x_hi + spacing, spacing)
        ys = np.arange(-y_half, y_half + spacing, spacing)
        if self.o.texture_follows_water:
            eta, dx, dy, xf, xl = self.surface.grid(
                (float(centre[0]), float(centre[1])), yaw, xs, ys, t, displacement=True
            )
        else:
            eta, dx, dy = self.surface.grid((float(centre[0]), float(centre[1])), yaw, xs, ys, t)
            xf = xl = None
        # slopes and displacements interleaved: the renderer reads all four at each hit point
        fields = np.stack([dx, dy, xf if xf is not None else dx, xl if xl is not None else dy], axis=-1)
        return {
            'eta': eta,
            'dx': dx,
            'dy': dy,
            'xif': xf,
            'xil': xl,
            'fields': fields,
            'xs0': xs[0],
            'ys0': ys[0],
            'dxs': spacing,
            'nx': len(xs),
            'ny': len(ys),
            'yaw': yaw,
            'origin': centre[:2].copy(),
            'smax': smax,
        }

    def _steps(self, h: float, z_start: float, eta_range: float, spacing: float) -> np.ndarray:
        """March distances (m): ~samples_per_px samples per flat-sea image row, at most one grid cell apart."""
        f = self.rig.focal_px
        q = self.o.samples_per_px
        heff = max(h - 0.5 * eta_range, 0.3 * h, 0.01)
        # dZ = Z^2 / (f heff q) means uniform steps in 1/Z: 1/Z_k = 1/Z_0 - k / (f heff q)
        a = 1.0 / (f * heff * q)
        z_switch = math.sqrt(spacing / a)  # beyond: constant steps of one grid cell
        zs = []
        if z_start < z_switch:
            n1 = int(math.ceil((1.0 / z_start - 1.0 / z_switch) / a))
            inv = 1.0 / z_start - a * np.arange(n1)
            zs.append(1.0 / inv)
            z_far0 = z_switch
        else:
            z_far0 = z_start
        if z_far0 < self.max_range:
            zs.append(np.arange(z_far0, self.max_range + spacing, spacing))
        return np.concatenate(zs)

    def _render_level(self, t: float, C: np.ndarray, canvas, grid: dict, R_wl: np.ndarray, centre: np.ndarray):
        """Level-camera canvas of the camera at C: transposed [column, row] arrays 'rgb' (float64,
        premultiplied by alpha), 'alpha', 'invz' (1/Z, 1/m, 0 off water), 'edge' (depth discontinuity)."""
        if canvas is None:
            return None
        f32 = np.float32
        o = self.o
        f = self.rig.focal_px
        u0, u1, v0, v1 = canvas
        Wc, Hc = u1 - u0, v1 - v0
        xl, zl = R_wl[:, 0], R_wl[:, 2]
        h = float(C[2])
        s = ((np.arange(Wc) + u0) / f).astype(f32)  # lateral slope x/z of each column
        eta = grid['eta']
        emax, emin = float(eta.max()), float(eta.min())
        # march start: nearer than any water the bottom canvas row can show
        vbot = v1 - 1.0
        z_start = 0.9 * f * (h - emax) / max(vbot, 1.0) if h - emax > 0.005 else 0.02
        z_start = max(z_start, 0.01)
        Z = self._steps(h, z_start, emax - emin, grid['dxs'])
        Z32 = Z.astype(f32)
        # ground points in grid coordinates (grid axes: e_f = zl, e_l = -xl)
        off = C[:2] - grid['origin']
        ef = zl[:2]
        el = -xl[:2]
        off_f = float(off @ ef)
        off_l = float(off @ el)
        inv_sp = 1.0 / grid['dxs']
        gx = ((off_f + Z - grid['xs0']) * inv_sp).astype(f32)
        zs = Z32 * f32(inv_sp)
        invZ = f32(1.0) / Z32
        gy0 = f32((off_l - grid['ys0']) * inv_sp)
        hx0 = f32((off_f - grid['xs0']) * inv_sp)
        has_xi = grid['xif'] is not None
        tp = self._texture_params(centre)
        rgb = np.empty((Wc, Hc, 3), np.float64)
        alpha = np.empty((Wc, Hc), f32)
        invz = np.empty((Wc, Hc), f32)
        edge = np.empty((Wc, Hc), f32)
        foam_on = bool(o.whitecaps and self.hs > 0)
        _k.level_columns(
            eta,
            grid['fields'],
            has_xi,
            Z32,
            gx,
            zs,
            invZ,
            s,
            gy0,
            hx0,
            gy0,
            float(inv_sp),
            int(v0),
            int(Hc),
            float(f),
            h,
            float(f * h),
            float(4 * f * h),
            f32(zl[0]),
            f32(zl[1]),
            f32(xl[0]),
            f32(xl[1]),
            f32(ef[0]),
            f32(ef[1]),
            f32(el[0]),
            f32(el[1]),
            f32(C[0] - centre[0]),
            f32(C[1] - centre[1]),
            f32(C[2]),
            self.tile,
            tp['r_ref'],
            tp['inv_r_ref'],
            tp['sl'],
            tp['sr'],
            tp['lsr'],
            tp['off_u'],
            tp['off_v'],
            tp['cyaw'],
            tp['syaw'],
            f32(math.sin(o.rms_roughness)),
            f32(o.texture_contrast),
            self._sun.astype(f32),
            bool(o.sun_glint),
            foam_on,
            f32(o.whitecap_slope),
            f32(0.25 * self.hs if foam_on else 1.0),
            np.asarray(o.sky_horizon_rgb, f32),
            np.asarray(o.sky_zenith_rgb, f32),
            np.asarray(o.water_rgb, f32),
            rgb,
            alpha,
            invz,
            edge,
        )
        return {'rgb': rgb, 'alpha': alpha, 'invz': invz, 'edge': edge}

    def _texture_params(self, centre: np.ndarray) -> dict:
        """Constants of the world-tied texture for the rig centre (m, world): octave scales and offsets.

        Texture LOD (the kernel _kernels.texture): by horizontal range R from the rig centre (the
        same for both cameras), octave o (range r_ref 2^o) has a lateral period texture_px R_o / f
        and a range period texture_px R_o max(R_o, h) / (f h) (the flat-sea pixel footprint); each
        pixel blends the two octaves around its range, so the on-screen period stays ~2-8 px at
        every range. Texture axes are world-fixed (texture_yaw); the absolute position enters
        through per-octave offsets computed in float64, so the pattern is tied to the water.
        Where the surface is seen so obliquely (back faces of waves) that an octave's range
        period covers fewer than 4 canvas rows, that octave fades out instead of aliasing into
        camera-dependent noise.
        """
        f32 = np.float32
        f = self.rig.focal_px
        h = max(self.rig.camera_height, 0.05)
        cyaw, syaw = math.cos(self.texture_yaw), math.sin(self.texture_yaw)
        a_c = -centre[0] * syaw + centre[1] * cyaw
        b_c = centre[0] * cyaw + centre[1] * syaw
        n = self.tile.shape[0]
        P = self.o.texture_px
        octs = np.arange(32, dtype=np.float64)
        ro = self.r_ref * np.exp2(octs)
        s_lat = self.LAMBDA_TEX * f / (P * ro)
        s_rng = self.LAMBDA_TEX * f * h / (P * ro * np.maximum(ro, h))
        # scales by float32 arithmetic from octave 0 (the offsets need the float64 tables)
        of = octs.astype(f32)
        sl = f32(s_lat[0]) * np.exp2(-of)
        sr = sl * (f32(h) / np.maximum(f32(self.r_ref) * np.exp2(of), f32(h)))
        return {
            'r_ref': f32(self.r_ref),
            'inv_r_ref': f32(1.0 / self.r_ref),
            'sl': sl,
            'sr': sr,
            'lsr': (f32(self.LAMBDA_TEX) / sr).astype(f32),
            'off_u': np.mod(a_c * s_lat + 37.3 * octs, n).astype(f32),
            'off_v': np.mod(b_c * s_rng + 91.7 * octs, n).astype(f32),
            'cyaw': f32(cyaw),
            'syaw': f32(syaw),
        }

    def _occlusion(self, disp: np.ndarray, depth: np.ndarray, depth_r: np.ndarray):
        """(occlusion, out_of_frame) bool masks of the left image (definitions in the module docstring)."""
        occl = np.empty(disp.shape, bool)
        oof = np.empty(disp.shape, bool)
        _k.occlusion(disp, depth, depth_r, self.rig.baseline == 'horizontal', occl, oof)
        return occl, oof

    # ------------------------------------------------------------------ crests
    def _crests(
        self, t: float, grid: dict, C_left: np.ndarray, C_right: np.ndarray, R_wc: np.ndarray, boat_yaw: float
    ) -> list[CrestLine]:
        """Crest ridges of the grid with their ridge points projected into the left image.

        A ridge point is a local maximum of eta along the horizontal viewing axis (grid x), above
        the mean level, whose trough-to-crest height along that axis (troughs: the lowest points on
        either side before a higher crest, _kernels.crest_height) is >= crest_min_height;
        ridge points 8-connected on the grid form one crest. Positions are refined to sub-cell
        accuracy by a parabola through three samples. The image segments are made after rendering
        (_finish_crests, on the same grid), where the depth map tells which ridge points the left
        camera sees; until then each CrestLine holds its ridge points only.
        """
        if self.hs <= 0:
            return []
        eta = grid['eta']
        sp = grid['dxs']
        min_h = self.crest_min_height if self.crest_min_height is not None else 0.1 * self.hs
        crest_range = min(self.max_range, 60.0)
        local_h = np.empty(eta.shape, np.float32)
        prom = np.empty(eta.shape, np.float32)
        _k.crest_height(np.ascontiguousarray(eta, dtype=np.float32), local_h, prom)
        mask = (local_h >= min_h) & (eta > 0.0)
        # visible wedge only (ahead, inside the lateral field, within max range)
        xs = grid['xs0'] + sp * np.arange(grid['nx'])
        ys = grid['ys0'] + sp * np.arange(grid['ny'])
        key = (grid['nx'], grid['ny'], float(grid['xs0']), float(grid['ys0']), float(sp), crest_range)
        if getattr(self, '_wedge_key', None) != key:  # the grid layout is the same every frame
            X, Y = np.meshgrid(xs, ys)
            self._wedge = (X, np.abs(Y), (X > 0.3) & (np.hypot(X, Y) < crest_range))
            self._wedge_key = key
        X, absY, near = self._wedge
        mask &= near
        mask &= absY < X * grid['smax']
        if not mask.any():
            return []
        lab, nlab = ndimage.label(mask, structure=np.ones((3, 3), bool))
        yaw = grid['yaw']
        ef = np.array([math.cos(yaw), math.sin(yaw)])
        el = np.array([-math.sin(yaw), math.cos(yaw)])
        ox, oy = grid['origin']
        out: list[CrestLine] = []
        # all ridge points, grouped by crest and, within a crest, one per grid row (the highest):
        # the crest as a function of the lateral coordinate, ordered along it
        iy, ix = np.nonzero(mask)
        lb = lab[iy, ix]
        order = np.lexsort((-eta[iy, ix], iy, lb))
        iy, ix, lb = iy[order], ix[order], lb[order]
        first = np.r_[True, (lb[1:] != lb[:-1]) | (iy[1:] != iy[:-1])]
        iy, ix, lb = iy[first], ix[first], lb[first]
        # sub-cell crest position along x: parabola through three samples
        y0, y1, y2 = eta[iy, ix - 1], eta[iy, ix], eta[iy, ix + 1]
        den = y0 - 2 * y1 + y2
        off = np.where(den < 0, 0.5 * (y0 - y2) / np.where(den < 0, den, -1.0), 0.0)
        lx = xs[ix] + off * sp
        ly = ys[iy]
        wz_all = y1 - 0.25 * (y0 - y2) * off
        wx_all = ox + lx * ef[0] + ly * el[0]
        wy_all = oy + lx * ef[1] + ly * el[1]
        ph_all = prom[iy, ix]
        starts = np.flatnonzero(np.r_[True, lb[1:] != lb[:-1]])
        ends = np.r_[starts[1:], len(lb)]
        for a, b in zip(starts, ends):
            if b - a < 4 or (iy[b - 1] - iy[a]) * sp < max(4 * sp, 1.0):
                continue
            wx, wy, wz, ph = wx_all[a:b], wy_all[a:b], wz_all[a:b], ph_all[a:b]
            c = CrestLine(
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                float(wz.max()),
                float(ph.max()),
                float(np.hypot(wx[-1] - wx[0], wy[-1] - wy[0])),
                math.nan,
                math.nan,
                0,
                False,
            )
            c.ridge_points = np.stack([wx, wy, wz, ph, wx, wy, wz], axis=1)
            out.append(c)
        if out:
            # the visible edge of every ridge point at once (columns 0-2; 4-6 keep the ridge)
            allp = np.concatenate([c.ridge_points for c in out])
            ex, ey, ez = self._visible_edge(grid, C_left, allp[:, 4], allp[:, 5], allp[:, 6])
            k = 0
            for c in out:
                n = len(c.ridge_points)
                c.ridge_points[:, 0] = ex[k : k + n]
                c.ridge_points[:, 1] = ey[k : k + n]
                c.ridge_points[:, 2] = ez[k : k + n]
                k += n
        return out

    def _visible_edge(self, grid: dict, C: np.ndarray, wx: np.ndarray, wy: np.ndarray, wz: np.ndarray):
        """World points (x, y, z) of the crest's upper edge in the image of the camera at C, for
        ridge points (wx, wy, wz) (m, world).

        Beyond the ridge, along the camera's horizontal line of sight, the back face stays in view
        while it falls away more slowly than the ray: the visible edge (the silhouette, where the
        crest hides the water behind it) is the point of the back face, up to the next trough,
        whose line of sight from C passes above the water that follows (that water is hidden). If
        no water up to the trough is hidden, the crest hides nothing and its edge in the image is
        the ridge itself. The trough is the lowest point before the surface first rises again
        (by more than BACK_FACE_RISE_TOL_M): water hidden beyond it is hidden by a later ripple.
        """
        d = np.stack([wx - C[0], wy - C[1]], axis=1)
        r0 = np.hypot(d[:, 0], d[:, 1])
        d /= np.maximum(r0, 1e-9)[:, None]
        ds = 0.5 * grid['dxs']
        reach = max(0.5 * self.peak_wavelength, 4.0 * grid['dxs'])
        steps = np.arange(0.0, reach + ds, ds)
        px = wx[:, None] + d[:, 0:1] * steps[None, :]
        py = wy[:, None] + d[:, 1:2] * steps[None, :]
        yaw = grid['yaw']
        rx, ry = px - grid['origin'][0], py - grid['origin'][1]
        gx = (rx * math.cos(yaw) + ry * math.sin(yaw) - grid['xs0']) / grid['dxs']
        gy = (-rx * math.sin(yaw) + ry * math.cos(yaw) - grid['ys0']) / grid['dxs']
        e = ndimage.map_coordinates(grid['eta'], [gy, gx], order=1, mode='nearest')
        e[:, 0] = wz
        # the back face ends where the surface first rises again: water hidden behind a ripple
        # farther back is the ripple's shadow, not this crest's (docs/sim.md#crest-truth)
        rises = e[:, 1:] > np.minimum.accumulate(e, axis=1)[:, :-1] + BACK_FACE_RISE_TOL_M
        stop = np.where(rises.any(axis=1), np.argmax(rises, axis=1) + 1, len(steps))
        k = np.arange(len(steps))[None, :]
        end = np.argmin(np.where(k < stop[:, None], e, np.inf), axis=1)
        tan_el = (e - C[2]) / (r0[:, None] + steps[None, :])
        tan_el = np.where(k <= end[:, None], tan_el, -np.inf)
        # a sample below the highest line of sight so far is hidden; the silhouette is the sample
        # that line of sight touches, before the first hidden one
        run_max = np.maximum.accumulate(tan_el, axis=1)
        hidden = (tan_el < run_max - 1e-6) & (k <= end[:, None])
        first_hidden = np.where(hidden.any(axis=1), np.argmax(hidden, axis=1), 0)
        best = np.argmax(np.where(k < first_hidden[:, None], tan_el, -np.inf), axis=1)
        best = np.where(first_hidden > 0, best, 0)  # nothing hidden: the edge is the ridge
        i = np.arange(len(wx))
        return px[i, best], py[i, best], e[i, best]

    def _finish_crests(
        self,
        crests: list[CrestLine],
        grid: dict,
        boat_yaw: float,
        C_left: np.ndarray,
        C_right: np.ndarray,
        R_wc: np.ndarray,
        depth: np.ndarray,
        occl: np.ndarray,
    ) -> list[CrestLine]:
        """Image segments of the visible parts of each ridge (one CrestLine per straight piece).

        An edge point is visible when it projects into both images and no nearer water covers
        it: the rendered depth at its pixel or the one above or below (a silhouette pixel shows
        the crest's own face or the water beyond) is not shorter than its own (2 % + 2 cm margin).
        Runs of visible points (broken where the ridge jumps by more than 2.5 grid cells between
        neighbours: two branches of one component) are split into pieces that stay within
        CREST_PIECE_TOL_PX of a straight line (Douglas-Peucker), each fitted by total least
        squares; pieces shorter than CREST_MIN_PIECE_PX are dropped.
        """
        K = self.rig.K
        H, W = depth.shape
        out: list[CrestLine] = []
        if not crests:
            return out
        # the visible edges of all crests in both cameras at once
        allp = np.concatenate([c.ridge_points[:, :3] for c in crests])
        u_all, v_all, z_all = project(K, R_wc, C_left, allp)
        ur, vr, zr = project(K, R_wc, C_right, allp)
        # seen by both cameras: a crest outside the other image has no disparity
        inside_all = (
            (z_all > 0.05)
            & (u_all >= 0)
            & (u_all <= W - 1)
            & (v_all >= 0)
            & (v_all <= H - 1)
            & (zr > 0.05)
            & (ur >= 0)
            & (ur <= W - 1)
            & (vr >= 0)
            & (vr <= H - 1)
        )
        k0 = 0
        for c in crests:
            pts = c.ridge_points
            sl = slice(k0, k0 + len(pts))
            k0 += len(pts)
            u, v, z, inside = u_all[sl], v_all[sl], z_all[sl], inside_all[sl]
            ui = np.clip(np.rint(u), 0, W - 1).astype(int)
            vi = np.clip(np.rint(v), 0, H - 1).astype(int)
            # the edge pixel itself may show the crest's own face or the water beyond it
            far = np.fmax(
                np.fmax(depth[np.maximum(vi - 1, 0), ui], depth[vi, ui]), depth[np.minimum(vi + 1, H - 1), ui]
            )
            with np.errstate(invalid='ignore'):
                seen = inside & ~(far < z * 0.98 - 0.02)
            # runs of consecutive visible points
            idx = np.flatnonzero(seen)
            if len(idx) < 2:
                continue
            # a run also ends where the ridge jumps (two branches of one component, e.g. at a
            # crest junction, whose highest points alternate from one grid row to the next)
            step = np.hypot(np.diff(pts[:, 4]), np.diff(pts[:, 5]))
            jump = np.r_[step > 2.5 * grid['dxs'], False]
            breaks = np.flatnonzero((np.diff(idx) > 1) | jump[idx[:-1]])
            for run in np.split(idx, breaks + 1):
                if len(run) < 2:
                    continue
                uv = np.stack([u[run], v[run]], axis=1)
                for a, b in _split_polyline(uv, CREST_PIECE_TOL_PX):
                    q = uv[a : b + 1]
                    cen = q.mean(axis=0)
                    r = q - cen
                    ang = 0.5 * math.atan2(
                        2.0 * float(r[:, 0] @ r[:, 1]), float(r[:, 0] @ r[:, 0]) - float(r[:, 1] @ r[:, 1])
                    )
                    d = np.array([math.cos(ang), math.sin(ang)])  # principal axis (total least squares)
                    tt = (q - cen) @ d
                    if tt.max() - tt.min() < CREST_MIN_PIECE_PX:
                        continue
                    e1, e2 = cen + tt.min() * d, cen + tt.max() * d
                    if e1[0] > e2[0]:
                        e1, e2 = e2, e1
                    sel = run[a : b + 1]
                    piece = pts[sel]
                    j = int(np.argmax(piece[:, 6]))
                    cm = piece[len(piece) // 2, 4:7]  # the ridge under the piece's middle
                    dxy = cm[:2] - C_left[:2]
                    cb, sb = math.cos(boat_yaw), math.sin(boat_yaw)
                    bearing = math.atan2(-sb * dxy[0] + cb * dxy[1], cb * dxy[0] + sb * dxy[1])
                    length = float(np.hypot(*(piece[-1, 4:6] - piece[0, 4:6])))
                    n_occ = self._occluded_band(occl, e1[0], e1[1], e2[0], e2[1])
                    out.append(
                        CrestLine(
                            float(e1[0]),
                            float(e1[1]),
                            float(e2[0]),
                            float(e2[1]),
                            float(np.hypot(*dxy)),
                            bearing,
                            float(piece[j, 6]),
                            float(piece[j, 3]),
                            length,
                            math.nan,
                            math.nan,
                            n_occ,
                            n_occ >= 3,
                            (float(cm[0]), float(cm[1]), float(cm[2])),
                        )
                    )
        if out:
            mids = np.array([c.midpoint_world for c in out])
            for side, C in (('shadow_length', C_left), ('shadow_length_other', C_right)):
                for c, sh in zip(out, self._shadows(grid, C, mids[:, :2], mids[:, 2])):
                    setattr(c, side, float(sh))
        return sorted(out, key=lambda c: c.range)

    def _shadows(self, grid: dict, C: np.ndarray, cens: np.ndarray, zcs: np.ndarray) -> np.ndarray:
        """Length (m) of water behind each crest point cens (P, 2), zcs (P,) hidden from the camera
        at C along its line of sight (NaN where the camera is not above the crest or the line of
        sight leaves the grid at once)."""
        cens = np.asarray(cens, float).reshape(-1, 2)
        zcs = np.asarray(zcs, float).reshape(-1)
        out = np.full(len(cens), math.nan)
        d = cens - C[:2]
        rc = np.hypot(d[:, 0], d[:, 1])
        ok = (rc >= 1e-3) & (zcs < C[2])
        if not ok.any():
            return out
        d, rc, zc = d[ok], rc[ok], zcs[ok]
        u = d / rc[:, None]
        rs = rc[:, None] + np.arange(1, 400)[None, :] * grid['dxs'] * 0.5  # (P, 399)
        px = C[0] + rs * u[:, 0:1]
        py = C[1] + rs * u[:, 1:2]
        yaw = grid['yaw']
        rx, ry = px - grid['origin'][0], py - grid['origin'][1]
        gx = (rx * math.cos(yaw) + ry * math.sin(yaw) - grid['xs0']) / grid['dxs']
        gy = (rx * -math.sin(yaw) + ry * math.cos(yaw) - grid['ys0']) / grid['dxs']
        inside = (gx >= 0) & (gx <= grid['nx'] - 1) & (gy >= 0) & (gy <= grid['ny'] - 1)
        e = ndimage.map_coordinates(grid['eta'], [gy, gx], order=1, mode='nearest')
        zray = C[2] - (C[2] - zc)[:, None] * rs / rc[:, None]
        seen = (e >= zray) & inside
        any_in, any_seen = inside.any(axis=1), seen.any(axis=1)
        last_in = inside.shape[1] - 1 - np.argmax(inside[:, ::-1], axis=1)
        first_seen = np.argmax(seen, axis=1)
        k = np.where(any_seen, first_seen, last_in)
        res = rs[np.arange(len(rs)), k] - rc
        out[np.flatnonzero(ok)] = np.where(any_in, res, math.nan)
        return out

    @staticmethod
    def _occluded_band(occl: np.ndarray, u1, v1, u2, v2, band: int = 8) -> int:
        H, W = occl.shape
        n = int(max(abs(u2 - u1), abs(v2 - v1))) + 1
        us = np.broadcast_to(np.rint(np.linspace(u1, u2, n)).astype(int), (band + 1, n))
        vs = np.linspace(v1, v2, n)
        vv = np.rint(vs[None, :] - np.arange(band + 1)[:, None]).astype(int)  # rows dv = 0..band above the line
        ok = (vv >= 0) & (vv < H) & (us >= 0) & (us < W)
        return int(occl[vv[ok], us[ok]].sum())
