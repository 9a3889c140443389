"""Sea spectra, directional spreading and linear dispersion for the simulator.

Units: SI throughout (m, s, rad, Hz). Directions are angles in the horizontal plane of the
simulator's world frame (x, y horizontal, z up), measured counter-clockwise from +x, and
give the direction the waves travel TO.

The sea is represented as a finite set of linear (Airy) components
    eta(x, y, t) = sum_i a_i cos(kx_i x + ky_i y - omega_i t + phase_i)
built by the "single summation" method: every component has its own frequency (random
within its frequency bin) and its own direction (drawn from the spreading function), so
the elevation at a point is Gaussian and does not repeat over long records.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G = 9.80665  # m/s^2, standard gravity

SPREADING_MODELS = ('cos2s_half', 'cos2s')


def _check_positive(name: str, value: float) -> None:
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f'{name} must be a positive finite number, got {value!r}')


def jonswap(
    f: np.ndarray, hs: float, tp: float, gamma: float = 3.3, sigma_a: float = 0.07, sigma_b: float = 0.09
) -> np.ndarray:
    """JONSWAP variance density S(f) in m^2/Hz at frequencies f (Hz).

    Shape: f^-5 exp(-5/4 (fp/f)^4) gamma^r, r = exp(-(f - fp)^2 / (2 sigma^2 fp^2)),
    sigma = sigma_a for f <= fp and sigma_b above. The level (the Phillips constant) is
    fixed numerically so that 4 sqrt(m0) = hs over 0 < f < inf.
    """
    if hs < 0 or not np.isfinite(hs):
        raise ValueError(f'hs must be >= 0 and finite, got {hs!r}')
    _check_positive('tp', tp)
    if not (np.isfinite(gamma) and gamma >= 1.0):
        raise ValueError(f'gamma must be >= 1, got {gamma!r}')
    f = np.asarray(f, dtype=float)
    fp = 1.0 / tp
    out = _jonswap_shape(f, fp, gamma, sigma_a, sigma_b)
    # Normalise on a fine logarithmic grid that holds essentially all the variance.
    ff = np.geomspace(0.2 * fp, 40.0 * fp, 20000)
    m0_shape = np.trapezoid(_jonswap_shape(ff, fp, gamma, sigma_a, sigma_b), ff)
    return out * (hs**2 / 16.0) / m0_shape


def _jonswap_shape(f: np.ndarray, fp: float, gamma: float, sa: float, sb: float) -> np.ndarray:
    f = np.asarray(f, dtype=float)
    out = np.zeros_like(f)
    pos = f > 0
    fq = f[pos]
    sigma = np.where(fq <= fp, sa, sb)
    r = np.exp(-((fq - fp) ** 2) / (2.0 * sigma**2 * fp**2))
    out[pos] = fq**-5 * np.exp(-1.25 * (fp / fq) ** 4) * gamma**r
    return out


def wavenumber(omega: np.ndarray | float, depth: float = math.inf) -> np.ndarray:
    """Wavenumber k (rad/m) solving omega^2 = g k tanh(k depth) (finite-depth linear dispersion).

    depth in m (math.inf for deep water). Newton iterations from Eckart's approximation,
    converged to ~1e-12 relative.
    """
    omega = np.asarray(omega, dtype=float)
    if np.any(omega < 0):
        raise ValueError('omega must be >= 0')
    if not (depth > 0):
        raise ValueError(f'depth must be > 0, got {depth!r}')
    k_deep = omega**2 / G
    if math.isinf(depth):
        return k_deep
    # Eckart (1952) start, then Newton on F(k) = g k tanh(k d) - omega^2.
    with np.errstate(divide='ignore', invalid='ignore'):
        k = np.where(omega > 0, k_deep / np.sqrt(np.tanh(np.maximum(k_deep * depth, 1e-300))), 0.0)
    for _ in range(50):
        kd = k * depth
        th = np.tanh(kd)
        fval = G * k * th - omega**2
        dfdk = G * th + G * kd * (1.0 - th**2)
        with np.errstate(divide='ignore', invalid='ignore'):
            step = np.where(dfdk > 0, fval / dfdk, 0.0)
        k = k - step
        if np.all(np.abs(step) <= 1e-13 * np.maximum(k, 1e-30)):
            break
    return k


def omega_from_k(k: np.ndarray | float, depth: float = math.inf) -> np.ndarray:
    """Angular frequency (rad/s) of wavenumber k (rad/m) at water depth (m)."""
    k = np.asarray(k, dtype=float)
    if math.isinf(depth):
        return np.sqrt(G * k)
    return np.sqrt(G * k * np.tanh(k * depth))


def phase_speed(k: np.ndarray | float, depth: float = math.inf) -> np.ndarray:
    """Phase speed omega/k (m/s)."""
    k = np.asarray(k, dtype=float)
    return omega_from_k(k, depth) / k


def group_speed(k: np.ndarray | float, depth: float = math.inf) -> np.ndarray:
    """Group speed d omega / dk = c/2 (1 + 2kd / sinh(2kd)) (m/s)."""
    k = np.asarray(k, dtype=float)
    c = phase_speed(k, depth)
    if math.isinf(depth):
        return 0.5 * c
    kd2 = 2.0 * k * depth
    with np.errstate(over='ignore'):
        factor = np.where(kd2 < 700, kd2 / np.sinh(np.minimum(kd2, 700)), 0.0)
    return 0.5 * c * (1.0 + factor)


def _spread_of_exponent(s: float, model: str) -> float:
    """Circular directional spread sqrt(2 (1 - m1)) in rad of a spreading model with exponent s."""
    if model == 'cos2s_half':
        # D ~ cos^{2s}(dtheta / 2) on the full circle: m1 = s / (s + 1) exactly.
        return math.sqrt(2.0 / (s + 1.0))
    th = np.linspace(-math.pi / 2, math.pi / 2, 4001)
    d = np.cos(th) ** (2.0 * s)
    m1 = np.trapezoid(d * np.cos(th), th) / np.trapezoid(d, th)
    return math.sqrt(max(2.0 * (1.0 - m1), 0.0))


def spreading_exponent(spread_deg: float, model: str = 'cos2s_half') -> float:
    """Exponent s of the spreading model whose circular spread sqrt(2(1-m1)) is spread_deg.

    model 'cos2s_half': D ~ cos^{2s}((theta - theta0)/2) (Longuet-Higgins et al. 1963), full circle.
    model 'cos2s':      D ~ cos^{2s}(theta - theta0) for |theta - theta0| < pi/2.
    """
    if model not in SPREADING_MODELS:
        raise ValueError(f'spreading model must be one of {SPREADING_MODELS}, got {model!r}')
    if not (0 < spread_deg < 80):
        raise ValueError(f'directional spread must be in (0, 80) deg for a finite exponent, got {spread_deg!r}')
    target = math.radians(spread_deg)
    if model == 'cos2s_half':
        return max(2.0 / target**2 - 1.0, 0.0)
    lo, hi = 1e-3, 5000.0
    if _spread_of_exponent(lo, model) < target:
        raise ValueError(f'directional spread {spread_deg} deg is wider than the {model} model allows')
    for _ in range(100):  # bisection in log s: spread decreases with s
        mid = math.sqrt(lo * hi)
        if _spread_of_exponent(mid, model) > target:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def sample_directions(
    rng: np.random.Generator, n: int, mean_dir: float, spread_deg: float, model: str = 'cos2s_half'
) -> np.ndarray:
    """n wave directions (rad) drawn from the spreading function around mean_dir (rad).

    spread_deg == 0 gives long-crested waves (every direction = mean_dir). Stratified
    sampling of the inverse CDF (one draw per equal-probability stratum, shuffled) keeps the
    realised spread close to the requested one even for small n.
    """
    if spread_deg < 0:
        raise ValueError(f'spreading_deg must be >= 0, got {spread_deg!r}')
    if spread_deg == 0:
        return np.full(n, float(mean_dir))
    s = spreading_exponent(spread_deg, model)
    half = math.pi if model == 'cos2s_half' else math.pi / 2
    th = np.linspace(-half, half, 8001)
    d = np.cos(th / 2.0) ** (2 * s) if model == 'cos2s_half' else np.cos(th) ** (2 * s)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (d[1:] + d[:-1]) * np.diff(th))])
    cdf /= cdf[-1]
    u = (np.arange(n) + rng.random(n)) / n
    rng.shuffle(u)
    return mean_dir + np.interp(u, cdf, th)


@dataclass(frozen=True)
class WaveComponents:
    """Discrete linear wave components (arrays of equal length N).

    amplitude: m; kx, ky: rad/m (wavenumber vector, direction of travel); omega: rad/s;
    phase: rad. eta = sum a cos(kx x + ky y - omega t + phase).
    """

    amplitude: np.ndarray
    kx: np.ndarray
    ky: np.ndarray
    omega: np.ndarray
    phase: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.amplitude)
        for name in ('kx', 'ky', 'omega', 'phase'):
            if len(getattr(self, name)) != n:
                raise ValueError(f'WaveComponents.{name} has length {len(getattr(self, name))}, expected {n}')

    @property
    def k(self) -> np.ndarray:
        """Wavenumber magnitude, rad/m."""
        return np.hypot(self.kx, self.ky)

    @property
    def frequency(self) -> np.ndarray:
        """Frequency, Hz."""
        return self.omega / (2 * math.pi)

    @property
    def direction(self) -> np.ndarray:
        """Direction of travel, rad counter-clockwise from +x."""
        return np.arctan2(self.ky, self.kx)

    @property
    def m0(self) -> float:
        """Variance of the elevation, m^2 (sum a^2 / 2)."""
        return float(np.sum(self.amplitude**2) / 2.0)

    @property
    def hm0(self) -> float:
        """Spectral significant wave height 4 sqrt(m0), m."""
        return 4.0 * math.sqrt(self.m0)

    def __len__(self) -> int:
        return len(self.amplitude)

    @staticmethod
    def single(
        amplitude: float, wavelength: float, direction: float = 0.0, phase: float = 0.0, depth: float = math.inf
    ) -> WaveComponents:
        """One regular wave of given amplitude (m), wavelength (m), direction (rad), phase (rad)."""
        _check_positive('wavelength', wavelength)
        k = 2 * math.pi / wavelength
        return WaveComponents(
            np.array([float(amplitude)]),
            np.array([k * math.cos(direction)]),
            np.array([k * math.sin(direction)]),
            np.atleast_1d(omega_from_k(k, depth)),
            np.array([float(phase)]),
        )

    def concat(self, other: WaveComponents) -> WaveComponents:
        """Both component sets together."""
        return WaveComponents(
            *(
                np.concatenate([getattr(self, n), getattr(other, n)])
                for n in ('amplitude', 'kx', 'ky', 'omega', 'phase')
            )
        )


def jonswap_components(
    hs: float,
    tp: float,
    *,
    gamma: float = 3.3,
    mean_dir: float = 0.0,
    spread_deg: float = 30.0,
    depth: float = math.inf,
    n: int = 96,
    rng: np.random.Generator | None = None,
    f_lo_factor: float = 0.5,
    f_hi_factor: float = 4.0,
    model: str = 'cos2s_half',
    sigma_a: float = 0.07,
    sigma_b: float = 0.09,
) -> WaveComponents:
    """Discretise a directional JONSWAP sea into n components.

    Frequencies: n equal bins between f_lo_factor/tp and f_hi_factor/tp, one component per bin
    at a uniformly random frequency inside it; amplitude a = sqrt(2 S(f) df). The amplitudes
    are then scaled so that the component set carries exactly m0 = hs^2/16 (the truncated
    tails hold < 1 % of the variance), i.e. its spectral Hm0 is the requested hs.
    Directions: drawn from the spreading function (see sample_directions). Phases: uniform.
    """
    if rng is None:
        rng = np.random.default_rng(0)
    if n < 1:
        raise ValueError(f'number of components must be >= 1, got {n}')
    if not (0 < f_lo_factor < 1.0 < f_hi_factor):
        raise ValueError('need 0 < f_lo_factor < 1 < f_hi_factor')
    s_unused = jonswap(np.array([1.0 / tp]), hs, tp, gamma, sigma_a, sigma_b)  # validates inputs
    del s_unused
    fp = 1.0 / tp
    edges = np.linspace(f_lo_factor * fp, f_hi_factor * fp, n + 1)
    df = np.diff(edges)
    f = edges[:-1] + rng.random(n) * df
    s = jonswap(f, hs, tp, gamma, sigma_a, sigma_b)
    amp = np.sqrt(2.0 * s * df)
    if hs > 0:
        amp *= (hs / 4.0) / math.sqrt(np.sum(amp**2) / 2.0)
    omega = 2 * math.pi * f
    k = wavenumber(omega, depth)
    theta = sample_directions(rng, n, mean_dir, spread_deg, model)
    phase = rng.uniform(0.0, 2 * math.pi, n)
    return WaveComponents(amp, k * np.cos(theta), k * np.sin(theta), omega, phase)


def swell_components(
    hs: float,
    tp: float,
    *,
    direction: float = 0.0,
    depth: float = math.inf,
    n: int = 16,
    gamma: float = 10.0,
    rng: np.random.Generator | None = None,
) -> WaveComponents:
    """A long-crested swell: a narrow (gamma = 10) JONSWAP band, all components travelling along direction (rad)."""
    return jonswap_components(
        hs,
        tp,
        gamma=gamma,
        mean_dir=direction,
        spread_deg=0.0,
        depth=depth,
        n=n,
        rng=rng,
        f_lo_factor=0.8,
        f_hi_factor=1.3,
    )
