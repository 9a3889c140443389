"""Sea-state statistics of a surface-elevation series (seed 000, Tables 2 and 3).

Pure numpy/scipy, no rclpy.  Units: time in s, elevation in m (positive up, REP-103 z),
frequency in Hz, heights in m, periods in s.  From one series:
* elevation statistics (seed Table 2): min, max, std, skewness, kurtosis (non-excess, 3 for
  a Gaussian sea);
* zero-upcrossing waves (seed Table 3): N, Hmax, Hmean, Hrms, H1/10, T1/10, H1/3, T1/3, Tmean;
* spectral parameters from a Welch estimate: Hm0, Tp, fp, Tm01, Tm02.

Wave convention (WAFO's ``TimeSeries.wave_parameters`` Hu/Tu):
* the reference level is the series mean by default (``reference="mean"``; WAFO's
  ``wave_parameters`` uses level 0, its ``wave_periods``/``dat2wa`` the mean);
* a wave runs from one up-crossing of the level to the next; its height is the highest minus
  the lowest sample inside it, its period the difference of the two crossing times, each
  interpolated linearly between the two samples that straddle the level;
* a sample exactly on the level takes the side of the sample before it (a touch is no crossing);
* ``start="trough"`` (default, WAFO) drops the up-crossings before the first down-crossing, so
  the first wave starts where the first complete trough ends; ``start="upcrossing"`` keeps them;
* a series never yields a partial wave: it ends at its last up-crossing.
Both starts on WAFO's sea.dat: docs/tank.md#zero-upcrossing-convention.

Bad input is refused, never repaired: NaN/inf samples, non-increasing times and time gaps (a
step over ``gap_factor`` times the median step) raise ValueError.  ``split_at_gaps`` cuts such
a series into clean pieces for callers that analyse the pieces one by one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import signal, stats

# Shortest series accepted for a spectrum: below this a Welch segment has too
# few bins for a peak with two neighbours to exist.
MIN_SPECTRUM_SAMPLES = 16

Wave = tuple[float, float, float]  # (height m, period s, start up-crossing time s)


@dataclass
class WelchParams:
    """Parameters of scipy.signal.welch, as exposed to callers.

    nperseg: samples per segment; None picks the largest power of two not above
        n/8 (about 15 half-overlapping segments: a steadier peak than fewer,
        longer segments, docs/tank.md#welch-parameters), but at least
        MIN_SPECTRUM_SAMPLES.
    noverlap: overlapping samples; None means nperseg // 2.
    window: any scipy.signal.get_window spec.
    detrend: 'constant', 'linear' or False.
    """

    nperseg: int | None = None
    noverlap: int | None = None
    window: str | tuple = 'hann'
    detrend: str | bool = 'constant'


@dataclass
class Spectrum:
    """One-sided variance density spectrum and its moments.

    freq in Hz, psd in m^2/Hz, moments m_k = sum f^k S(f) df (m^2 Hz^k).
    """

    freq: np.ndarray
    psd: np.ndarray
    m0: float
    m1: float
    m2: float
    hm0: float
    fp: float
    tp: float
    tm01: float
    tm02: float
    nperseg: int
    noverlap: int


@dataclass
class SeaStateResult:
    """Sea-state statistics of one elevation series.

    Heights and elevations in m (relative to the reference level), periods and
    times in s, fp in Hz, sample_rate in Hz.  ``waves`` holds
    (height m, period s, start up-crossing time s) per zero-upcrossing wave.
    """

    name: str
    n_samples: int
    sample_rate: float
    duration: float
    reference_level: float
    min: float
    max: float
    std: float
    skewness: float
    kurtosis: float
    n_waves: int
    hmax: float
    hmean: float
    hrms: float
    h1_10: float
    t1_10: float
    h1_3: float
    t1_3: float
    tmean: float
    hm0: float
    tp: float
    fp: float
    tm01: float
    tm02: float
    waves: list[Wave] = field(repr=False)
    # kept for plotting; not part of the JSON
    t: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    eta: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    freq: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    psd: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    SCALARS = (
        'n_waves',
        'hmax',
        'hmean',
        'hrms',
        'h1_10',
        't1_10',
        'h1_3',
        't1_3',
        'tmean',
        'hm0',
        'tp',
        'fp',
        'tm01',
        'tm02',
        'std',
        'skewness',
        'kurtosis',
        'min',
        'max',
        'n_samples',
        'sample_rate',
        'duration',
        'reference_level',
    )

    def to_json_dict(self) -> dict[str, Any]:
        """Plain-Python dict: the scalar fields plus ``waves`` as
        [{"height": m, "period": s, "t_start": s}, ...]."""
        out: dict[str, Any] = {'name': self.name}
        for key in self.SCALARS:
            value = getattr(self, key)
            out[key] = int(value) if key in ('n_waves', 'n_samples') else float(value)
        out['waves'] = [{'height': float(h), 'period': float(p), 't_start': float(t0)} for h, p, t0 in self.waves]
        return out


# --------------------------------------------------------------------------
# input checks


def _as_series(eta: Any, name: str) -> np.ndarray:
    x = np.asarray(eta, dtype=float)
    if x.ndim != 1:
        raise ValueError(f'{name}: elevation must be a 1-D array, got shape {x.shape}')
    bad = ~np.isfinite(x)
    if bad.any():
        first = int(np.argmax(bad))
        raise ValueError(
            f'{name}: elevation has {int(bad.sum())} NaN/inf samples '
            f'(first at index {first}); split the series with '
            f'split_at_gaps() instead of analysing across them'
        )
    return x


def _check_times(t: np.ndarray, name: str, gap_factor: float) -> float:
    """Return the median time step (s) after refusing non-finite, non-increasing
    or gapped times."""
    if not np.all(np.isfinite(t)):
        raise ValueError(f'{name}: time array has NaN/inf values')
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise ValueError(
            f'{name}: time is not strictly increasing at index {i + 1} (t={t[i]:.6g} s then {t[i + 1]:.6g} s)'
        )
    step = float(np.median(dt))
    gaps = dt > gap_factor * step
    if gaps.any():
        i = int(np.argmax(gaps))
        raise ValueError(
            f'{name}: {int(gaps.sum())} time gap(s) over {gap_factor:g} x the '
            f'{step:.6g} s step (first {dt[i]:.6g} s after t={t[i]:.6g} s); '
            f'split the series with split_at_gaps()'
        )
    return step


def split_at_gaps(t: np.ndarray, eta: np.ndarray, gap_factor: float = 1.5) -> list[tuple[np.ndarray, np.ndarray]]:
    """Cut a series at NaN/inf elevations and at time gaps.

    A gap is a step over ``gap_factor`` times the median step of the finite
    samples.  Returns the clean pieces (t s, eta m) in order; nothing is
    interpolated.  Times must be strictly increasing.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(eta, dtype=float)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError(f'split_at_gaps: t and eta must be 1-D of equal length, got {t.shape} and {x.shape}')
    ok = np.isfinite(x) & np.isfinite(t)
    if ok.sum() < 2:
        return [(t[ok], x[ok])] if ok.any() else []
    idx = np.nonzero(ok)[0]
    tt = t[idx]
    dt = np.diff(tt)
    if np.any(dt <= 0):
        raise ValueError('split_at_gaps: time is not strictly increasing')
    step = float(np.median(np.diff(t[np.isfinite(t)])))
    # a cut where samples were dropped (NaN) or where time jumps
    cut = (np.diff(idx) > 1) | (dt > gap_factor * step)
    bounds = np.concatenate(([0], np.nonzero(cut)[0] + 1, [len(idx)]))
    return [(tt[a:b], x[idx[a:b]]) for a, b in zip(bounds[:-1], bounds[1:])]


# --------------------------------------------------------------------------
# zero-upcrossing analysis


def _crossing_signs(y: np.ndarray) -> np.ndarray:
    """Sign of y where zeros take the side of the sample before them (leading
    zeros take the side of the first non-zero sample), so touching the level
    is not a crossing."""
    s = np.sign(y)
    nz = np.nonzero(s)[0]
    if nz.size == 0:
        return s
    s[: nz[0]] = s[nz[0]]
    # forward-fill zeros with the previous non-zero sign
    last = np.maximum.accumulate(np.where(s != 0, np.arange(s.size), 0))
    return s[last]


def zero_upcrossing_waves(t: np.ndarray, eta: np.ndarray, level: float = 0.0, start: str = 'trough') -> list[Wave]:
    """Zero-upcrossing waves of eta (m) sampled at times t (s) about ``level`` (m).

    Returns [(height m, period s, start up-crossing time s), ...]; see the
    module docstring for the definition.  start='trough' (WAFO) drops
    up-crossings before the first down-crossing; start='upcrossing' keeps every
    complete up-crossing wave.
    """
    if start not in ('trough', 'upcrossing'):
        raise ValueError(f"start must be 'trough' or 'upcrossing', got {start!r}")
    y = np.asarray(eta, dtype=float) - level
    t = np.asarray(t, dtype=float)
    s = _crossing_signs(y)
    up = np.nonzero((s[:-1] < 0) & (s[1:] > 0))[0]
    if start == 'trough':
        down = np.nonzero((s[:-1] > 0) & (s[1:] < 0))[0]
        up = up[up > down[0]] if down.size else up[:0]
    if up.size < 2:
        return []
    # linear interpolation between samples i and i+1 that straddle the level
    tc = t[up] - y[up] * (t[up + 1] - t[up]) / (y[up + 1] - y[up])
    waves: list[Wave] = []
    for k in range(up.size - 1):
        seg = y[up[k] + 1 : up[k + 1] + 1]
        waves.append((float(seg.max() - seg.min()), float(tc[k + 1] - tc[k]), float(tc[k])))
    return waves


def wave_statistics(waves: list[Wave]) -> dict[str, float]:
    """N, Hmax, Hmean, Hrms, H1/10, T1/10, H1/3, T1/3, Tmean from waves.

    H1/n is the mean height of the floor(N/n) highest waves (at least one),
    T1/n the mean period of those same waves.  Needs at least 2 waves.
    """
    if len(waves) < 2:
        raise ValueError(f'need at least 2 zero-upcrossing waves, got {len(waves)}')
    h = np.array([w[0] for w in waves])
    p = np.array([w[1] for w in waves])
    order = np.argsort(-h, kind='stable')
    out: dict[str, float] = {
        'n_waves': len(waves),
        'hmax': float(h.max()),
        'hmean': float(h.mean()),
        'hrms': float(np.sqrt(np.mean(h**2))),
        'tmean': float(p.mean()),
    }
    for frac, key in ((10, '1_10'), (3, '1_3')):
        top = order[: max(1, len(waves) // frac)]
        out['h' + key] = float(h[top].mean())
        out['t' + key] = float(p[top].mean())
    return out


# --------------------------------------------------------------------------
# spectrum


def _refine_peak(freq: np.ndarray, psd: np.ndarray) -> float:
    """Peak frequency (Hz) from a parabola through the log power of the highest
    bin and its two neighbours (a Gaussian fit: for a sine under a Hann window
    it lands closer to the truth than a parabola on linear power, see
    docs/tank.md#spectral-peak); linear power if a neighbour is zero; the bin
    frequency itself when the peak is at an end bin."""
    k = int(np.argmax(psd))
    if k == 0 or k == psd.size - 1:
        return float(freq[k])
    a, b, c = (float(v) for v in psd[k - 1 : k + 2])
    if a > 0 and c > 0:
        a, b, c = math.log(a), math.log(b), math.log(c)
    den = a - 2.0 * b + c
    delta = 0.5 * (a - c) / den if den < 0 else 0.0
    return float(freq[k] + delta * (freq[1] - freq[0]))


def welch_spectrum(eta: np.ndarray, sample_rate: float, params: WelchParams | None = None) -> Spectrum:
    """Welch variance-density spectrum (m^2/Hz) of eta and its parameters.

    Hm0 = 4 sqrt(m0), Tm01 = m0/m1, Tm02 = sqrt(m0/m2), moments by the
    rectangle rule over all bins (which makes m0 the Welch variance); Tp = 1/fp
    with fp refined between bins by parabolic interpolation of log power.
    """
    p = params or WelchParams()
    x = np.asarray(eta, dtype=float)
    n = x.size
    if n < MIN_SPECTRUM_SAMPLES:
        raise ValueError(f'series too short for a spectrum: {n} samples < {MIN_SPECTRUM_SAMPLES}')
    if not (sample_rate > 0 and math.isfinite(sample_rate)):
        raise ValueError(f'sample_rate must be a positive number, got {sample_rate}')
    nperseg = p.nperseg
    if nperseg is None:
        nperseg = max(MIN_SPECTRUM_SAMPLES, 2 ** int(math.floor(math.log2(max(n / 8, 1)))))
    if nperseg < MIN_SPECTRUM_SAMPLES or nperseg > n:
        raise ValueError(
            f'Welch segment length {nperseg} must be between {MIN_SPECTRUM_SAMPLES} and the series length {n}'
        )
    noverlap = nperseg // 2 if p.noverlap is None else int(p.noverlap)
    if not 0 <= noverlap < nperseg:
        raise ValueError(f'Welch overlap {noverlap} must be in [0, {nperseg})')
    freq, psd = signal.welch(
        x,
        fs=sample_rate,
        window=p.window,
        nperseg=nperseg,
        noverlap=noverlap,
        detrend=p.detrend,
        scaling='density',
        return_onesided=True,
    )
    df = freq[1] - freq[0]
    m0 = float(np.sum(psd) * df)
    m1 = float(np.sum(freq * psd) * df)
    m2 = float(np.sum(freq**2 * psd) * df)
    if not m0 > 0:
        raise ValueError('spectrum has no energy (constant series?)')
    fp = _refine_peak(freq, psd)
    return Spectrum(
        freq=freq,
        psd=psd,
        m0=m0,
        m1=m1,
        m2=m2,
        hm0=4.0 * math.sqrt(m0),
        fp=fp,
        tp=1.0 / fp if fp > 0 else math.inf,
        tm01=m0 / m1,
        tm02=math.sqrt(m0 / m2),
        nperseg=nperseg,
        noverlap=noverlap,
    )


# --------------------------------------------------------------------------
# one series


def analyse_elevation(
    eta: Any,
    t: Any = None,
    sample_rate: float | None = None,
    name: str = 'elevation',
    reference: str | float = 'mean',
    start: str = 'trough',
    gap_factor: float = 1.5,
    welch: WelchParams | None = None,
) -> SeaStateResult:
    """Sea-state statistics of one elevation series.

    eta: elevation (m).  t: sample times (s), or None to build them from
    sample_rate (Hz) starting at 0.  With t given the rate is 1/median step;
    if sample_rate is also given it must agree within 1 %.  Zero-crossings use
    the real times t; the spectrum assumes uniform sampling at that rate, which
    is why gaps are refused.  reference: 'mean' (level = series mean) or a
    level in m.  min/max are relative to that level.  duration = n / rate.
    """
    x = _as_series(eta, name)
    n = x.size
    if n < 2:
        raise ValueError(f'{name}: series has {n} sample(s)')
    if t is None:
        if sample_rate is None:
            raise ValueError(f'{name}: give either sample times or a sample rate')
        if not (sample_rate > 0 and math.isfinite(sample_rate)):
            raise ValueError(f'{name}: sample rate must be positive, got {sample_rate}')
        tt = np.arange(n) / float(sample_rate)
        rate = float(sample_rate)
    else:
        tt = np.asarray(t, dtype=float)
        if tt.shape != x.shape:
            raise ValueError(f'{name}: time and elevation lengths differ ({tt.size} vs {n})')
        rate = 1.0 / _check_times(tt, name, gap_factor)
        if sample_rate is not None and abs(rate / sample_rate - 1.0) > 0.01:
            raise ValueError(f'{name}: sample rate {sample_rate:g} Hz disagrees with the times ({rate:.6g} Hz)')
    if isinstance(reference, str):
        if reference != 'mean':
            raise ValueError(f"reference must be 'mean' or a level in m, got {reference!r}")
        level = float(x.mean())
    else:
        level = float(reference)
    y = x - level
    spec = welch_spectrum(y, rate, welch)
    waves = zero_upcrossing_waves(tt, y, 0.0, start)
    if len(waves) < 2:
        raise ValueError(f'{name}: need at least 2 zero-upcrossing waves, got {len(waves)}')
    ws = wave_statistics(waves)
    return SeaStateResult(
        name=name,
        n_samples=n,
        sample_rate=rate,
        duration=n / rate,
        reference_level=level,
        min=float(y.min()),
        max=float(y.max()),
        std=float(y.std()),
        skewness=float(stats.skew(y)),
        kurtosis=float(stats.kurtosis(y, fisher=False)),
        hm0=spec.hm0,
        tp=spec.tp,
        fp=spec.fp,
        tm01=spec.tm01,
        tm02=spec.tm02,
        waves=waves,
        t=tt,
        eta=y,
        freq=spec.freq,
        psd=spec.psd,
        **ws,
    )


def analyse_series(name: str, t: Any, eta: Any, **welch_params: Any) -> SeaStateResult:
    """Convenience wrapper for bag readers: analyse_elevation(eta, t, name=name, ...).

    welch_params: nperseg, noverlap, window, detrend (see WelchParams); also
    accepted: sample_rate, reference, start, gap_factor.
    """
    welch_keys = {'nperseg', 'noverlap', 'window', 'detrend'}
    other_keys = {'sample_rate', 'reference', 'start', 'gap_factor'}
    unknown = set(welch_params) - welch_keys - other_keys
    if unknown:
        raise ValueError(f'unknown analyse_series parameter(s): {", ".join(sorted(unknown))}')
    wp = WelchParams(**{k: v for k, v in welch_params.items() if k in welch_keys})
    other = {k: v for k, v in welch_params.items() if k in other_keys}
    return analyse_elevation(eta, t=t, name=name, welch=wp, **other)
