"""Eulerian correction of a floating marker's elevation series (algorithm, no rclpy).

A moored floater rides the orbital motion: at time t it is at x0 + xi(t) and records the
Lagrangian elevation eta_L(t) = eta(x0 + xi(t), t), not the elevation eta(x0, t) that a fixed
probe at its mooring point records. Against the probe the floater sees flattened crests,
sharpened troughs and a raised mean level (seed 000 Sec. 4.2, sim/tank.py); on Test C that moves
Tmean by up to ~2 % (docs/tank.md#eulerian-correction).

The correction is a time warp, from the marker's own series:
- xi(t): its horizontal lab position (x, y, m) minus the mean, low-passed at 4 x the spectral
  peak (the range axis of the stereo pair is its noisiest);
- the waves' direction d: the principal axis of xi, signed so that the excursion along it,
  xi_s = xi . d, correlates positively with the Hilbert transform of eta_L (a particle moves
  forward under a crest: for linear waves xi_s = coth(kh) H[eta]);
- a wave form travelling at phase speed c, eta(x, t) = g(t - x / c), makes the floater at t see
  the fixed point's series at s = t - xi_s(t) / c. So the samples (s_i, eta_L(t_i)) are the
  Eulerian series at uneven times; interpolated back onto the frame times they give eta_E.
- c is the linear phase speed (depth h) at the series' mean zero-crossing frequency
  sqrt(m2 / m0): one speed for all frequencies, the approximation of the method.
Tried first, not kept: the first-order Taylor term eta_L - xi_s d(eta)/ds with the slope from
k(f) H[eta] per frequency. Short waves ride a long wave's excursion with k xi ~ 1, where the
Taylor series fails; it cut the error by 40 % at best and moved H1/3 by +1 to +4 % (docs/tank.md).
Assumes long-crested waves from one direction (the tank's wavemaker), |d xi_s / dt| < c.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq
from scipy.signal import welch

G = 9.80665  # m/s^2, standard gravity

__all__ = ['EulerianCorrection', 'eulerian_elevation']


def phase_speed(f_hz: float, depth_m: float) -> float:
    """Linear phase speed (m/s) of waves of frequency f_hz in depth_m: w^2 = g k tanh(k h)."""
    w = 2.0 * math.pi * f_hz
    k = brentq(lambda k: G * k * math.tanh(k * depth_m) - w * w, 1e-9, 10.0 * w * w / G + 10.0 / depth_m)
    return w / k


def _lowpass(x: np.ndarray, rate_hz: float, f_max: float) -> np.ndarray:
    """x (n, ...) with the frequencies above f_max (Hz) removed (FFT along axis 0)."""
    spec = np.fft.rfft(x, axis=0)
    spec[np.fft.rfftfreq(len(x), 1.0 / rate_hz) > f_max] = 0.0
    return np.fft.irfft(spec, n=len(x), axis=0)


class EulerianCorrection:
    """What eulerian_elevation() found: direction (unit lab xy), phase speed c (m/s), the
    frequency it belongs to (Hz) and the excursion's RMS along the direction (m)."""

    def __init__(self, direction: np.ndarray, c_m_s: float, f_hz: float, excursion_rms_m: float) -> None:
        self.direction = direction
        self.c_m_s = c_m_s
        self.f_hz = f_hz
        self.excursion_rms_m = excursion_rms_m


def eulerian_elevation(
    eta: np.ndarray, xy: np.ndarray, rate_hz: float, depth_m: float
) -> tuple[np.ndarray, EulerianCorrection]:
    """The elevation (m) at a floater's mean position from its Lagrangian series (module doc).

    eta (n,): the floater's elevation, m, sampled at rate_hz without gaps; xy (n, 2): its lab
    horizontal position, m; depth_m: the water depth. Returns the corrected series (n,) at the
    same times and what the correction used. ValueError for NaNs, mismatched or short input.
    """
    eta = np.asarray(eta, dtype=float)
    xy = np.asarray(xy, dtype=float)
    if eta.ndim != 1 or xy.shape != (len(eta), 2):
        raise ValueError(f'eulerian correction: need eta (n,) and xy (n, 2), got {eta.shape} and {xy.shape}')
    if len(eta) < 64:
        raise ValueError(f'eulerian correction: {len(eta)} samples, need at least 64')
    if not (np.all(np.isfinite(eta)) and np.all(np.isfinite(xy))):
        raise ValueError('eulerian correction: the series has NaNs (correct each gap-free run)')
    if not (rate_hz > 0 and depth_m > 0):
        raise ValueError(f'eulerian correction: need rate_hz > 0 and depth_m > 0, got {rate_hz}, {depth_m}')
    f, p = welch(eta - eta.mean(), fs=rate_hz, nperseg=max(16, 2 ** int(math.log2(max(len(eta) // 8, 16)))))
    fp = float(f[1:][np.argmax(p[1:])])
    band = (f > 0) & (f <= 4.0 * fp)
    m0, m2 = np.trapezoid(p[band], f[band]), np.trapezoid(p[band] * f[band] ** 2, f[band])
    fz = math.sqrt(m2 / m0) if m0 > 0 else fp
    c = phase_speed(fz, depth_m)
    xi = _lowpass(xy - xy.mean(axis=0), rate_hz, 4.0 * fp)
    _, vecs = np.linalg.eigh(xi.T @ xi)
    d = vecs[:, -1]  # principal axis of the excursion: the waves' direction, up to its sign
    xi_s = xi @ d
    spec = np.fft.rfft(eta - eta.mean())
    spec[np.fft.rfftfreq(len(eta), 1.0 / rate_hz) > 4.0 * fp] = 0.0
    if float(xi_s @ np.fft.irfft(-1j * spec, n=len(eta))) < 0:  # against H[eta]: cos -> sin
        xi_s, d = -xi_s, -d
    t = np.arange(len(eta)) / rate_hz
    s = np.maximum.accumulate(t - xi_s / c)  # monotonic unless a particle outran its wave
    return np.interp(t, s, eta), EulerianCorrection(d, c, fz, float(np.sqrt(np.mean(xi_s**2))))
