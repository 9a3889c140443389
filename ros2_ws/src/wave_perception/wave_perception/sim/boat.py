"""A simple, documented boat response model for the simulator.

The boat moves at constant speed along a constant heading (yaw). Its heave, roll and pitch
follow the water under the hull:
- forcing heave h_f(t) = mean elevation over a rectangular grid of points covering the hull
  footprint (length x beam, centred on base_link);
- forcing slopes s_x(t), s_y(t) = least-squares plane slope of the elevation over the same
  points along the boat's x (forward) and y (left) axes;
- each forcing is passed through a first-order low-pass, tau dy/dt + y = u (the hull cannot
  follow short waves instantly), then heave = gain_heave * y_h, pitch = -atan(gain * y_sx)
  (bow up when the water rises ahead; REP-103 pitch > 0 is bow down), roll = atan(gain * y_sy).

Because the forcing is linear in the surface, each wave component i contributes a sinusoid
at its encounter frequency omega_e = omega - k . V; the low-pass response of a sinusoid is
exact, Y = U / (1 - i omega_e tau), so states, rates and accelerations are analytic at any
time (no integration, random access, same answer for any sampling rate).
Frames: world (z up, mean water z = 0) and base_link (REP-103), see camera.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wave_perception.sim.camera import attitude_matrix
from wave_perception.sim.spectrum import G
from wave_perception.sim.surface import SeaSurface


@dataclass(frozen=True)
class BoatParams:
    """length, beam: m (hull footprint); time_constant: s (low-pass tau, >= 0); speed: m/s through
    the water (>= 0); heading: rad (yaw, world frame); start_xy: m, base_link origin at t = 0;
    footprint_points: (n along, n across) sample grid; gains: dimensionless response gains."""

    length: float = 1.0
    beam: float = 0.3
    time_constant: float = 0.3
    speed: float = 0.0
    heading: float = 0.0
    start_xy: tuple[float, float] = (0.0, 0.0)
    footprint_points: tuple[int, int] = (9, 5)
    heave_gain: float = 1.0
    pitch_gain: float = 1.0
    roll_gain: float = 1.0


@dataclass
class BoatState:
    """Boat state at times t (arrays of the shape of t).

    x, y: m, base_link origin in the world; heave: m (z of the origin); roll, pitch, yaw: rad
    (REP-103); *_rate: time derivatives (m/s, rad/s); heave_acc: m/s^2;
    angular_velocity: (..., 3) rad/s in base_link (FLU); specific_force: (..., 3) m/s^2 in
    base_link, what an ideal accelerometer at the origin measures (R^T (a + g e_z)).
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heave: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    heave_rate: np.ndarray
    roll_rate: np.ndarray
    pitch_rate: np.ndarray
    heave_acc: np.ndarray
    angular_velocity: np.ndarray
    specific_force: np.ndarray


class BoatModel:
    """Heave/roll/pitch response of a boat moving over a SeaSurface (see module docstring)."""

    def __init__(self, surface: SeaSurface, params: BoatParams = BoatParams()) -> None:
        if params.length <= 0 or params.beam <= 0:
            raise ValueError(f'boat length and beam must be > 0 m, got {params.length}, {params.beam}')
        if params.time_constant < 0:
            raise ValueError(f'boat time constant must be >= 0 s, got {params.time_constant}')
        if params.speed < 0:
            raise ValueError(f'boat speed must be >= 0 m/s, got {params.speed}')
        self.surface = surface
        self.params = params
        c = surface.components
        nl, nb = params.footprint_points
        xb = np.linspace(-params.length / 2, params.length / 2, nl)
        yb = np.linspace(-params.beam / 2, params.beam / 2, nb)
        XB, YB = np.meshgrid(xb, yb)
        xb, yb = XB.ravel(), YB.ravel()
        ch, sh = math.cos(params.heading), math.sin(params.heading)
        kf = c.kx * ch + c.ky * sh  # wavenumber along the boat's x axis
        kl = -c.kx * sh + c.ky * ch  # along its y axis
        e = np.exp(1j * (np.outer(kf, xb) + np.outer(kl, yb)))  # (N, P)
        favg = e.mean(axis=1)
        fsx = (e @ xb) / np.sum(xb**2)
        fsy = (e @ yb) / np.sum(yb**2)
        vx, vy = params.speed * ch, params.speed * sh
        self._we = c.omega - (c.kx * vx + c.ky * vy)  # encounter frequency, rad/s
        x0, y0 = params.start_xy
        base = c.amplitude * np.exp(1j * (c.kx * x0 + c.ky * y0 + c.phase))
        lp = 1.0 / (1.0 - 1j * self._we * params.time_constant)
        self._ch = base * favg * lp  # complex amplitudes of the filtered forcings
        self._csx = base * fsx * lp
        self._csy = base * fsy * lp
        self._v = (vx, vy)

    def _series(self, coef: np.ndarray, t: np.ndarray, order: int) -> np.ndarray:
        ph = np.exp(-1j * np.outer(t.ravel(), self._we))  # (T, N)
        c = coef * (-1j * self._we) ** order
        return np.real(ph @ c).reshape(t.shape)

    def position(self, t) -> tuple[np.ndarray, np.ndarray]:
        """World x, y (m) of base_link origin at t (s)."""
        t = np.asarray(t, float)
        x0, y0 = self.params.start_xy
        return x0 + self._v[0] * t, y0 + self._v[1] * t

    def state(self, t) -> BoatState:
        """Boat state at times t (s), scalar or array."""
        t = np.asarray(t, float)
        p = self.params
        h = p.heave_gain * self._series(self._ch, t, 0)
        hd = p.heave_gain * self._series(self._ch, t, 1)
        hdd = p.heave_gain * self._series(self._ch, t, 2)
        sx = p.pitch_gain * self._series(self._csx, t, 0)
        sxd = p.pitch_gain * self._series(self._csx, t, 1)
        sy = p.roll_gain * self._series(self._csy, t, 0)
        syd = p.roll_gain * self._series(self._csy, t, 1)
        pitch = -np.arctan(sx)
        roll = np.arctan(sy)
        pitch_rate = -sxd / (1 + sx**2)
        roll_rate = syd / (1 + sy**2)
        yaw = np.full_like(t, p.heading)
        # Body rates from Euler rates (yaw rate 0): p = roll', q = pitch' cos(roll), r = -pitch' sin(roll).
        omega = np.stack([roll_rate, pitch_rate * np.cos(roll), -pitch_rate * np.sin(roll)], axis=-1)
        # Specific force: R^T (a_world + g e_z), a_world = (0, 0, heave'') (constant horizontal velocity).
        az = hdd + G
        # third row of R_world_base gives R^T e_z components: (-sin p, cos p sin r, cos p cos r)
        sf = np.stack(
            [-np.sin(pitch) * az, np.cos(pitch) * np.sin(roll) * az, np.cos(pitch) * np.cos(roll) * az], axis=-1
        )
        x, y = self.position(t)
        return BoatState(t, x, y, h, roll, pitch, yaw, hd, roll_rate, pitch_rate, hdd, omega, sf)

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray, BoatState]:
        """(position xyz of base_link in the world (m), R_world_base, state) at scalar time t (s)."""
        s = self.state(np.array(float(t)))
        R = attitude_matrix(float(s.roll), float(s.pitch), float(s.yaw))
        return np.array([float(s.x), float(s.y), float(s.heave)]), R, s
