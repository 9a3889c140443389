"""The simulated sea surface (sum of linear components) and the simulator's definition of "a wave".

Frame: the simulator's world frame, x and y horizontal, z up, z = 0 the mean water level;
units m, s, rad.

Truth definition of a wave (used to score trackers): a *truth wave* is an individual crest
on the boat's centreline -- the line ahead of the bow along the boat's heading, moving with
the boat -- i.e. a local maximum of the wave-scale elevation along that line (eta smoothed
along the line by a Gaussian of ``smooth_length``, about a tenth of the peak wavelength, so that
short waves riding on a crest do not split it: their maxima move at their own, slower phase
speed and die within a fraction of a period) whose elevation (the unsmoothed maximum within
``smooth_length`` of it) is at least ``threshold`` above the mean water level. It is followed
through the simulated surface (space-time ridge of eta along the moving line) from frame to frame, as long as it stays a
local maximum above the mean level (it may weaken below the threshold on the way: linear
crests run through their wave group and fade at its front); its *arrival time* is the first
time the crest's position along the line reaches the bow (distance 0). A crest that
disappears (merges, or sinks below the mean level) first is "lost" (arrival_time = NaN).
Ridges keep one id for their whole life, so the same wave has the same id in every frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from wave_perception.sim import _kernels
from wave_perception.sim.spectrum import WaveComponents

_CHUNK = 2_000_000  # elements per evaluation block (points x components), bounds memory


class SeaSurface:
    """eta(x, y, t) = sum_i a_i cos(kx_i x + ky_i y - omega_i t + phase_i) (m), world frame.

    depth (m, inf = deep) only enters the horizontal orbital displacement of surface water
    particles, xi = -sum a_i coth(k_i d) (k_i / |k_i|) sin(theta_i) (linear theory), which the
    renderer uses to carry the surface texture with the water.
    """

    def __init__(self, components: WaveComponents, depth: float = math.inf) -> None:
        self.components = components
        self.depth = depth
        c = components
        self._a = np.asarray(c.amplitude, float)
        self._kx = np.asarray(c.kx, float)
        self._ky = np.asarray(c.ky, float)
        self._w = np.asarray(c.omega, float)
        self._ph = np.asarray(c.phase, float)
        k = np.hypot(self._kx, self._ky)
        with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
            coth = 1.0 if math.isinf(depth) else 1.0 / np.tanh(np.maximum(k * depth, 1e-12))
            self._xi_gain = np.where(k > 0, coth / np.where(k > 0, k, 1.0), 0.0)  # (coth kd) / k

    def __len__(self) -> int:
        return len(self._a)

    # ---------------------------------------------------------------- point evaluation
    def _eval(self, x, y, t, what: str) -> np.ndarray:
        x, y, t = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float), np.asarray(t, float))
        shape = x.shape
        xf, yf, tf = x.ravel(), y.ravel(), t.ravel()
        n = len(self._a)
        out = np.zeros((3, xf.size))
        if n == 0 or xf.size == 0:
            return out.reshape((3,) + shape)
        step = max(1, _CHUNK // n)
        for s in range(0, xf.size, step):
            sl = slice(s, s + step)
            ph = np.outer(xf[sl], self._kx) + np.outer(yf[sl], self._ky) - np.outer(tf[sl], self._w) + self._ph
            if what in ('eta', 'all'):
                out[0, sl] = np.cos(ph) @ self._a
            if what in ('slope', 'all'):
                sn = np.sin(ph)
                out[1, sl] = -(sn @ (self._a * self._kx))
                out[2, sl] = -(sn @ (self._a * self._ky))
        return out.reshape((3,) + shape)

    def elevation(self, x, y, t) -> np.ndarray:
        """Surface elevation (m) at world points x, y (m) and times t (s); arguments broadcast."""
        return self._eval(x, y, t, 'eta')[0]

    def slopes(self, x, y, t) -> tuple[np.ndarray, np.ndarray]:
        """(d eta/dx, d eta/dy), dimensionless, at x, y (m), t (s)."""
        out = self._eval(x, y, t, 'slope')
        return out[1], out[2]

    def horizontal_displacement(self, x, y, t) -> tuple[np.ndarray, np.ndarray]:
        """(xi_x, xi_y) m: linear horizontal displacement of the surface particle at x, y, t from its mean position."""
        x, y, t = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float), np.asarray(t, float))
        ph = np.multiply.outer(x, self._kx) + np.multiply.outer(y, self._ky) - np.multiply.outer(t, self._w) + self._ph
        s = np.sin(ph)
        g = self._a * self._xi_gain
        return -(s @ (g * self._kx)), -(s @ (g * self._ky))

    def normals(self, x, y, t) -> np.ndarray:
        """Upward unit normals (..., 3) in the world frame."""
        sx, sy = self.slopes(x, y, t)
        n = np.stack([-sx, -sy, np.ones_like(sx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    # ---------------------------------------------------------------- separable grids
    def grid(
        self,
        origin: tuple[float, float],
        yaw: float,
        xs: np.ndarray,
        ys: np.ndarray,
        t: float,
        slopes: bool = True,
        displacement: bool = False,
    ) -> tuple:
        """eta (and its slopes along the local axes) on a rotated tensor grid, shape (len(ys), len(xs)).

        Grid point (i, j) is origin + xs[j] * e_fwd + ys[i] * e_left with e_fwd = (cos yaw, sin yaw),
        e_left = (-sin yaw, cos yaw). Because k.p separates into xs and ys terms, the sum over
        components is one matrix product (cost ~ N (nx + ny) exponentials plus one real
        (fields x ny) x 2N x nx float32 product) instead of N cosines per point. Returns
        float32 arrays (eta m, d eta / d x_local, d eta / d y_local; with displacement also
        xi_fwd, xi_left m, the horizontal particle displacement along the local axes).
        """
        xs = np.asarray(xs, float)
        ys = np.asarray(ys, float)
        cy, sy = math.cos(yaw), math.sin(yaw)
        kf = self._kx * cy + self._ky * sy  # wavenumber along e_fwd
        kl = -self._kx * sy + self._ky * cy  # along e_left
        c0 = self._kx * origin[0] + self._ky * origin[1] - self._w * t + self._ph
        amp = (self._a * np.exp(1j * c0)).astype(np.complex64)
        ex = np.exp(1j * np.outer(kf, xs)).astype(np.complex64)  # (N, nx)
        ey = np.exp(1j * np.outer(ys, kl)).astype(np.complex64)  # (ny, N)
        if not slopes:
            return np.real(ey @ (amp[:, None] * ex)).astype(np.float32), None, None
        ny, nx = len(ys), len(xs)
        # Every field is Re(sum_n ey[i, n] amp[n] g[n] ex[n, j]) with its own factor g (1; i k_l and
        # i k_f for the slopes; i (coth kd / k) k_vec for xi = -sum a (coth kd / k) k_vec sin(theta)).
        # Re(B ex) = Re(B) Re(ex) - Im(B) Im(ex): one real float32 product for all fields (half
        # the flops of the complex products), a compiled loop rather than BLAS (see matmul_f32).
        gains = [np.ones_like(kl), 1j * kl, 1j * kf]
        if displacement:
            gains += [1j * self._xi_gain * kf, 1j * self._xi_gain * kl]
        left = np.empty((len(gains) * ny, 2 * len(kf)), np.float32)
        for b, g in enumerate(gains):
            blk = ey * (amp * g.astype(np.complex64))
            left[b * ny : (b + 1) * ny, : len(kf)] = blk.real
            left[b * ny : (b + 1) * ny, len(kf) :] = -blk.imag
        right = np.concatenate([ex.real, ex.imag], axis=0)  # (2N, nx) float32
        prod = np.empty((left.shape[0], nx), np.float32)
        _kernels.matmul_f32(left, right, prod)
        fields = [prod[b * ny : (b + 1) * ny] for b in range(len(gains))]  # eta, d/dx_local, d/dy_local, [xi_f, xi_l]
        eta, dy, dx = fields[0], fields[1], fields[2]
        if displacement:
            return eta, dx, dy, fields[3], fields[4]
        return eta, dx, dy

    def line_field(
        self, origin: tuple[float, float], direction: float, speed: float, s: np.ndarray, t: np.ndarray
    ) -> np.ndarray:
        """eta (m) along a line moving with constant velocity, shape (len(t), len(s)).

        Point (i, j) is origin + (s[j] + speed * t[i]) * (cos direction, sin direction) at time t[i]:
        the boat's centreline when origin is the bow at t = 0 and speed is the boat's speed.
        """
        s = np.asarray(s, float)
        t = np.asarray(t, float)
        kd = self._kx * math.cos(direction) + self._ky * math.sin(direction)
        c0 = self._kx * origin[0] + self._ky * origin[1] + self._ph
        amp = self._a * np.exp(1j * c0)
        es = np.exp(1j * np.outer(kd, s)).astype(np.complex64)  # (N, ns)
        et = np.exp(1j * np.outer(t, kd * speed - self._w)).astype(np.complex64)  # (nt, N)
        return np.real((et * amp.astype(np.complex64)) @ es).astype(np.float32)


# -------------------------------------------------------------------- truth waves
@dataclass(frozen=True)
class TruthWave:
    """One truth wave (see the module docstring) at one instant.

    id: stable ridge id; range: m, distance of the crest ahead of the bow along the heading
    (horizontal); crest_elevation: m above mean water (unsmoothed); height: m, crest minus the mean
    of the troughs on either side along the centreline, both on the wave-scale (smoothed) profile;
    arrival_time: s (simulation time) when the crest reaches the bow, NaN if it is lost first;
    time_to_impact: arrival_time - t (s); closing_speed: m/s, rate at which range shrinks now (positive = approaching).
    """

    id: int
    range: float
    crest_elevation: float
    height: float
    arrival_time: float
    time_to_impact: float
    closing_speed: float


class CentrelineCrests:
    """Finds and follows the truth waves on the boat's moving centreline (see module docstring).

    The space-time elevation along the centreline is computed in windows (one matrix
    product each) and its crest ridges are linked row to row; queries for any time inside
    a window reuse it, so ids and arrival times are consistent across frames.
    """

    def __init__(
        self,
        surface: SeaSurface,
        bow_xy0: tuple[float, float],
        heading: float,
        speed: float,
        threshold: float,
        look_ahead: float,
        dx: float,
        dt: float = 0.05,
        window: float = 40.0,
        max_wave_speed: float = 30.0,
        smooth_length: float = 0.0,
    ) -> None:
        if threshold <= 0:
            raise ValueError(f'crest threshold must be > 0 m, got {threshold!r}')
        if not smooth_length >= 0:
            raise ValueError(f'crest smooth_length must be >= 0 m, got {smooth_length!r}')
        self.smooth_length = smooth_length
        self.surface = surface
        self.bow0 = bow_xy0
        self.heading = heading
        self.speed = speed
        self.threshold = threshold
        self.look_ahead = look_ahead
        self.dx = dx
        self.dt = dt
        self.window = window
        self.max_wave_speed = max_wave_speed
        self._cache: dict[int, tuple[np.ndarray, list[np.ndarray], list[np.ndarray], list[np.ndarray]]] = {}
        self._next_id = 0

    def _window(self, t: float):
        w = int(math.floor(t / self.window))
        if w not in self._cache:
            if len(self._cache) > 3:
                self._cache.pop(next(iter(self._cache)))
            self._cache[w] = self._build(w)
        return self._cache[w]

    def _build(self, w: int):
        # Window rows span [t0, t0 + window + tail]; the tail lets crests seen near the end
        # reach the bow: tail = look_ahead / slowest closing speed we care about (~1 m/s).
        t0 = w * self.window
        tail = min(self.look_ahead / 1.0, 120.0)
        ts = np.arange(t0, t0 + self.window + tail + self.dt, self.dt)
        # s extends behind the bow by more than one row's travel so that no crest skips x = 0 unseen
        back = 1.5 * (self.max_wave_speed + abs(self.speed)) * self.dt + 2.0 * self.dx
        s = np.arange(-back, self.look_ahead + 2.0 * self.dx, self.dx)
        sig = self.smooth_length / self.dx
        pad = int(math.ceil(3.0 * sig))
        s_pad = np.concatenate([s[0] - self.dx * np.arange(pad, 0, -1), s, s[-1] + self.dx * np.arange(1, pad + 1)])
        raw = self.surface.line_field(self.bow0, self.heading, self.speed, s_pad, ts)
        if pad:
            eta = gaussian_filter1d(raw, sig, axis=1, mode='nearest')[:, pad:-pad]
            peak = maximum_filter1d(raw, 2 * int(round(sig)) + 1, axis=1)[:, pad:-pad]  # raw crest near each point
        else:
            eta = peak = raw
        # Local maxima along s above the threshold, refined by a parabola through 3 samples.
        mid = eta[:, 1:-1]
        # every crest above the mean level is followed (a wave keeps its id while it
        # weakens); only reporting (waves_at) applies the threshold
        is_max = (mid > eta[:, :-2]) & (mid >= eta[:, 2:]) & (mid > 0.0)
        pos_rows: list[np.ndarray] = []
        val_rows: list[np.ndarray] = []
        for i in range(len(ts)):
            j = np.nonzero(is_max[i])[0] + 1
            y0, y1, y2 = eta[i, j - 1], eta[i, j], eta[i, j + 1]
            den = y0 - 2 * y1 + y2
            off = np.where(den < 0, 0.5 * (y0 - y2) / np.where(den < 0, den, -1), 0.0)
            pos_rows.append(s[j] + off * self.dx)
            val_rows.append(np.maximum(y1 - 0.25 * (y0 - y2) * off, peak[i, j]))
        # Link ridges row to row: predict each crest from its last velocity, then pair
        # predicted and found crests greedily by distance (nearest pairs first), at most
        # (max_wave_speed + boat speed) * dt + 2 dx apart.
        reach = (self.max_wave_speed + abs(self.speed)) * self.dt + 2 * self.dx
        ids_rows: list[np.ndarray] = []
        prev_pos = np.empty(0)
        prev_ids = np.empty(0, dtype=int)
        vel: dict[int, float] = {}
        for i in range(len(ts)):
            p = pos_rows[i]
            ids = np.full(len(p), -1, dtype=int)
            if len(prev_pos) and len(p):
                pred = prev_pos + np.array([vel.get(int(r), 0.0) for r in prev_ids]) * self.dt
                d = np.abs(pred[:, None] - p[None, :])
                order = np.argsort(d, axis=None)
                used_prev, used_cur = set(), set()
                for flat in order:
                    m, jj = divmod(int(flat), len(p))
                    if d[m, jj] > reach:
                        break
                    if m in used_prev or jj in used_cur:
                        continue
                    used_prev.add(m)
                    used_cur.add(jj)
                    ids[jj] = prev_ids[m]
                    vel[int(prev_ids[m])] = (p[jj] - prev_pos[m]) / self.dt
            for jj in np.nonzero(ids < 0)[0]:
                ids[jj] = self._next_id
                self._next_id += 1
            ids_rows.append(ids)
            prev_pos, prev_ids = p, ids
        # Arrival: first row where a ridge's position is <= 0 (linear interpolation in time).
        arrival: dict[int, float] = {}
        last_pos: dict[int, tuple[float, float]] = {}
        for i in range(len(ts)):
            for p, rid in zip(pos_rows[i], ids_rows[i]):
                if rid in arrival:
                    continue
                if p <= 0.0:
                    if rid in last_pos:
                        tp_, pp = last_pos[rid]
                        frac = pp / (pp - p) if pp != p else 1.0
                        arrival[rid] = tp_ + frac * (ts[i] - tp_)
                    else:
                        arrival[rid] = float(ts[i])
                last_pos[rid] = (float(ts[i]), float(p))
        return ts, s, eta, pos_rows, val_rows, ids_rows, arrival

    def waves_at(self, t: float) -> list[TruthWave]:
        """The truth waves on the centreline at time t (s), nearest first."""
        ts, s, eta, pos_rows, val_rows, ids_rows, arrival = self._window(t)
        i = int(round((t - ts[0]) / self.dt))
        i = min(max(i, 0), len(ts) - 2)
        out = []
        for p, v, rid in zip(pos_rows[i], val_rows[i], ids_rows[i]):
            if v < self.threshold or p < 0 or p > self.look_ahead:
                continue
            # closing speed from the same ridge one row later
            nxt = np.nonzero(ids_rows[i + 1] == rid)[0]
            cs = float((p - pos_rows[i + 1][nxt[0]]) / self.dt) if len(nxt) else math.nan
            row = eta[i]
            j0 = int(np.clip(np.searchsorted(s, p), 2, len(s) - 3))
            j = j0 - 2 + int(np.argmax(row[j0 - 2 : j0 + 3]))  # the grid maximum of this crest
            lo = j
            while lo > 0 and row[lo - 1] <= row[lo]:
                lo -= 1
            hi = j
            while hi < len(row) - 1 and row[hi + 1] <= row[hi]:
                hi += 1
            # a trough cut off by the end of the line does not count
            troughs = [row[x] for x in (lo, hi) if 0 < x < len(row) - 1]
            height = float(row[j] - np.mean(troughs)) if troughs else math.nan  # wave-scale profile
            arr = arrival.get(int(rid), math.nan)
            out.append(
                TruthWave(
                    int(rid),
                    float(p),
                    float(v),
                    height,
                    float(arr),
                    float(arr - t) if np.isfinite(arr) else math.nan,
                    cs,
                )
            )
        return sorted(out, key=lambda w: w.range)
