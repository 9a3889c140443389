"""Tests of wave_perception.seastate and its command line (tank.cli) against known truth:
WAFO's published numbers for sea.dat, sines and JONSWAP series synthesised
from a known spectrum."""

import json
import math
import os

import numpy as np
import pytest

from wave_perception import seastate as ss  # noqa: E402
from wave_perception.tank import cli as cli  # noqa: E402
from wave_perception.tank.bench import seastate_benchmark

SEA_DAT = os.path.join(os.environ['WAVE_SHARED'], 'data', 'sea_elevation', 'sea.dat')


@pytest.fixture(scope='module')
def sea():
    d = np.loadtxt(SEA_DAT)
    return d[:, 0], d[:, 1]


@pytest.fixture(scope='module')
def sea_result(sea):
    return ss.analyse_series('sea', *sea)


# ---------------------------------------------------------------- WAFO sea.dat


def test_sea_dat_first_two_waves_match_wafo(sea_result):
    # WAFO TimeSeries.wave_parameters on sea.dat: Hu [0.69, 0.86], Tu [6.10295202, 3.36978685]
    (h0, p0, _), (h1, p1, _) = sea_result.waves[:2]
    assert h0 == pytest.approx(0.69, abs=0.01)
    assert h1 == pytest.approx(0.86, abs=0.01)
    assert p0 == pytest.approx(6.10295202, abs=1e-6)
    assert p1 == pytest.approx(3.36978685, abs=1e-6)
    # third wave from WAFO's test suite (Tu[2] = 3.58501107, Hu[2] = 1.05)
    assert sea_result.waves[2][1] == pytest.approx(3.58501107, abs=1e-6)
    assert sea_result.waves[2][0] == pytest.approx(1.05, abs=0.01)


def test_sea_dat_upcrossing_start_keeps_wave_before_first_trough(sea):
    # WAFO's u2u wave_periods (which start at the first up-crossing) give
    # [6.25273295, 6.10295202, 3.36978685]; the trough rule drops the first.
    t, x = sea
    trough = ss.zero_upcrossing_waves(t, x, 0.0, start='trough')
    up = ss.zero_upcrossing_waves(t, x, 0.0, start='upcrossing')
    assert [w[1] for w in up[:3]] == pytest.approx([6.25273295, 6.10295202, 3.36978685], abs=1e-6)
    assert up[1:] == trough
    assert x[0] < 0  # why: the series starts inside a trough


def test_sea_dat_mean_level_equals_wafo_zero_level(sea, sea_result):
    # WAFO's wave_parameters uses level 0, dat2wa the mean; sea.dat has mean ~1e-9 m
    t, x = sea
    zero = ss.analyse_series('sea0', t, x, reference=0.0)
    assert zero.n_waves == sea_result.n_waves
    assert np.allclose([w[:2] for w in zero.waves], [w[:2] for w in sea_result.waves], atol=1e-6)


def test_sea_dat_spectral_summary_matches_wafo(sea_result):
    # WAFO documents Hm0 1.9 m and Tm02 4.0 s for sea.dat
    assert sea_result.hm0 == pytest.approx(1.9, rel=0.05)
    assert sea_result.tm02 == pytest.approx(4.0, rel=0.05)
    assert sea_result.sample_rate == pytest.approx(4.0)
    assert sea_result.n_samples == 9524
    # Hm0 is 4 sigma up to the Welch estimate of the variance
    assert sea_result.hm0 == pytest.approx(4 * sea_result.std, rel=0.02)
    assert 1.0 / sea_result.tp == pytest.approx(sea_result.fp)


def test_sea_dat_wave_count_equals_crossing_count(sea, sea_result):
    # waves = up-crossings after the first down-crossing, minus one
    t, x = sea
    y = x - x.mean()
    up = np.nonzero((y[:-1] < 0) & (y[1:] > 0))[0]
    down = np.nonzero((y[:-1] > 0) & (y[1:] < 0))[0]
    assert sea_result.n_waves == np.count_nonzero(up > down[0]) - 1
    h = np.array([w[0] for w in sea_result.waves])
    assert sea_result.hmax == h.max()
    assert sea_result.h1_3 == pytest.approx(np.sort(h)[::-1][: len(h) // 3].mean())


# ---------------------------------------------------------------- synthetic truth


def _sine(a=0.5, period=5.0, fs=4.0, n=1600, phase=0.3):
    t = np.arange(n) / fs
    return t, a * np.sin(2 * np.pi * t / period + phase)


def test_sine_heights_periods_and_moments():
    a, period, fs = 0.5, 5.0, 4.0
    t, x = _sine(a, period, fs)
    r = ss.analyse_elevation(x, t=t, welch=ss.WelchParams(nperseg=400))
    # sampled crest can miss the true crest by at most half a sample step in phase
    bound = 2 * a * (1 - math.cos(math.pi / (period * fs)))
    heights = np.array([w[0] for w in r.waves])
    periods = np.array([w[1] for w in r.waves])
    assert np.all(np.abs(heights - 2 * a) <= bound + 1e-12)
    assert np.allclose(periods, period, atol=1e-9)  # same sampling pattern every period
    assert r.n_waves == int(t[-1] // period) - 1
    assert r.hm0 == pytest.approx(4 * a / math.sqrt(2), rel=1e-3)
    assert r.tp == pytest.approx(period, rel=1e-9)  # 0.2 Hz is on a bin (df = 0.01 Hz)
    assert r.tm01 == pytest.approx(period, rel=0.01)
    assert r.tm02 == pytest.approx(period, rel=0.01)
    assert r.std == pytest.approx(a / math.sqrt(2), rel=1e-9)
    assert r.skewness == pytest.approx(0.0, abs=1e-9)
    assert r.kurtosis == pytest.approx(1.5, rel=1e-9)  # sine: E[x^4]/E[x^2]^2 = 3/2


@pytest.mark.parametrize('bins', [13.3, 13.5, 13.7])
def test_peak_refined_between_bins(bins):
    fs, nperseg = 4.0, 256
    df = fs / nperseg
    f0 = bins * df  # a sine between two bins
    t = np.arange(4000) / fs
    spec = ss.welch_spectrum(np.sin(2 * np.pi * f0 * t), fs, ss.WelchParams(nperseg=nperseg))
    k = int(np.argmax(spec.psd))
    assert abs(spec.freq[k] - f0) >= 0.3 * df - 1e-12  # the raw bin is off
    assert abs(spec.fp - f0) < 0.02 * df  # the refined peak is not


def test_two_sines_spectral_moments():
    fs, n = 8.0, 8000
    t = np.arange(n) / fs
    amps, freqs = np.array([0.3, 0.1]), np.array([0.25, 0.6])
    x = sum(a * np.cos(2 * np.pi * f * t + 1.0) for a, f in zip(amps, freqs))
    r = ss.analyse_elevation(x, sample_rate=fs, welch=ss.WelchParams(nperseg=800))
    m0 = np.sum(amps**2) / 2
    m1 = np.sum(amps**2 * freqs) / 2
    m2 = np.sum(amps**2 * freqs**2) / 2
    assert r.hm0 == pytest.approx(4 * math.sqrt(m0), rel=2e-3)
    assert r.tm01 == pytest.approx(m0 / m1, rel=5e-3)
    assert r.tm02 == pytest.approx(math.sqrt(m0 / m2), rel=5e-3)
    assert r.fp == pytest.approx(0.25, abs=1e-9)


def _jonswap_series(hs, tp, fs, n, seed, gamma=3.3):
    """Periodic random-phase series whose variance is exactly (hs/4)^2."""
    f = np.fft.rfftfreq(n, 1 / fs)
    fp = 1.0 / tp
    sigma = np.where(f <= fp, 0.07, 0.09)
    shape = np.zeros_like(f)
    pos = f > 0
    shape[pos] = (
        f[pos] ** -5.0
        * np.exp(-1.25 * (fp / f[pos]) ** 4)
        * gamma ** np.exp(-((f[pos] - fp) ** 2) / (2 * sigma[pos] ** 2 * fp**2))
    )
    shape[-1] = 0.0  # no Nyquist component
    df = f[1]
    spec = shape * (hs / 4) ** 2 / (shape.sum() * df)
    amp = np.sqrt(2 * spec * df)
    phase = np.random.default_rng(seed).uniform(0, 2 * np.pi, f.size)
    x = np.fft.irfft(n * amp / 2 * np.exp(1j * phase), n=n)
    return x, f, spec


def test_jonswap_series_recovers_known_spectrum():
    hs, tp, fs = 2.0, 10.0, 4.0
    x, f, spec = _jonswap_series(hs, tp, fs, 43200, seed=3)
    df = f[1]
    m0, m1, m2 = (np.sum(f**k * spec) * df for k in range(3))
    assert 4 * x.std() == pytest.approx(hs, rel=1e-9)  # construction check
    r = ss.analyse_elevation(x, sample_rate=fs)
    assert r.hm0 == pytest.approx(hs, rel=0.03)
    assert r.tp == pytest.approx(tp, rel=0.05)
    assert r.tm01 == pytest.approx(m0 / m1, rel=0.02)
    assert r.tm02 == pytest.approx(math.sqrt(m0 / m2), rel=0.02)
    # Rice: mean zero-upcrossing period of a Gaussian sea is sqrt(m0/m2)
    assert r.tmean == pytest.approx(math.sqrt(m0 / m2), rel=0.04)
    # Rayleigh heights: H1/3 is just under 4 sqrt(m0) for a finite bandwidth
    assert 0.9 * r.hm0 < r.h1_3 < 1.02 * r.hm0
    assert r.kurtosis == pytest.approx(3.0, abs=0.25)
    assert r.skewness == pytest.approx(0.0, abs=0.1)
    assert r.hmax >= r.h1_10 >= r.h1_3 >= r.hmean
    assert r.hrms >= r.hmean


def test_offset_does_not_change_waves_with_mean_reference():
    t, x = _sine()
    base = ss.analyse_elevation(x, t=t)
    shifted = ss.analyse_elevation(x + 5.0, t=t)
    assert shifted.reference_level == pytest.approx(5.0 + x.mean())
    assert np.allclose([w[:2] for w in shifted.waves], [w[:2] for w in base.waves])
    assert shifted.hm0 == pytest.approx(base.hm0)
    assert shifted.max == pytest.approx(base.max)


def test_touching_the_level_is_not_a_crossing():
    # up, down to exactly 0 (touch), up again, then a real crossing cycle
    x = np.array([-1, 1, 0, 1, -1, 0, 1, -1, 1, -1, 1], dtype=float)
    t = np.arange(x.size, dtype=float)
    waves = ss.zero_upcrossing_waves(t, x, 0.0, start='upcrossing')
    # up-crossings: 0->1 (t 0.5), 5(=0, below side)->6 (t 5), 7->8 (t 7.5), 9->10 (t 9.5)
    assert [w[2] for w in waves] == pytest.approx([0.5, 5.0, 7.5])
    assert [w[1] for w in waves] == pytest.approx([4.5, 2.5, 2.0])
    assert [w[0] for w in waves] == pytest.approx([2.0, 2.0, 2.0])


def test_wave_statistics_on_known_list():
    heights = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0]
    waves = [(h, h / 2, float(i)) for i, h in enumerate(heights)]
    st = ss.wave_statistics(waves)
    assert st['n_waves'] == 12
    assert st['hmax'] == 12.0
    assert st['h1_3'] == pytest.approx((12 + 11 + 10 + 9) / 4)
    assert st['t1_3'] == pytest.approx((12 + 11 + 10 + 9) / 8)
    assert st['h1_10'] == 12.0 and st['t1_10'] == 6.0
    assert st['hmean'] == pytest.approx(6.5)
    assert st['hrms'] == pytest.approx(math.sqrt(np.mean(np.square(heights))))
    assert st['tmean'] == pytest.approx(3.25)


# ---------------------------------------------------------------- bad input


def test_nan_is_refused():
    t, x = _sine()
    x = x.copy()
    x[100] = np.nan
    with pytest.raises(ValueError, match='NaN'):
        ss.analyse_series('m1', t, x)


def test_time_gap_is_refused():
    t, x = _sine()
    t = t.copy()
    t[800:] += 3.0
    with pytest.raises(ValueError, match='gap'):
        ss.analyse_series('m1', t, x)


def test_non_increasing_time_is_refused():
    t, x = _sine()
    t = t.copy()
    t[10] = t[9]
    with pytest.raises(ValueError, match='strictly increasing'):
        ss.analyse_series('m1', t, x)


def test_too_short_for_spectrum():
    with pytest.raises(ValueError, match='too short'):
        ss.analyse_elevation(np.sin(np.arange(10.0)), sample_rate=4.0)
    with pytest.raises(ValueError, match='segment length'):
        ss.analyse_elevation(np.sin(np.arange(100.0)), sample_rate=4.0, welch=ss.WelchParams(nperseg=200))
    with pytest.raises(ValueError, match='overlap'):
        ss.analyse_elevation(np.sin(np.arange(100.0)), sample_rate=4.0, welch=ss.WelchParams(nperseg=32, noverlap=32))


def test_fewer_than_two_waves_is_refused():
    t = np.arange(200) / 4.0
    x = np.sin(2 * np.pi * t / 40.0)  # 50 s of a 40 s wave: one complete wave at most
    with pytest.raises(ValueError, match='at least 2 zero-upcrossing waves'):
        ss.analyse_series('slow', t, x)


def test_rate_disagreeing_with_times_is_refused():
    t, x = _sine()
    with pytest.raises(ValueError, match='disagrees'):
        ss.analyse_series('m1', t, x, sample_rate=30.0)


def test_unknown_parameter_is_refused():
    t, x = _sine()
    with pytest.raises(ValueError, match='npserg'):
        ss.analyse_series('m1', t, x, npserg=64)


def test_split_at_gaps_cuts_without_inventing():
    t = np.arange(100) / 10.0
    x = np.sin(t)
    x[30] = np.nan
    t[60:] += 5.0
    pieces = ss.split_at_gaps(t, x)
    assert [p[0].size for p in pieces] == [30, 29, 40]
    assert np.array_equal(np.concatenate([p[1] for p in pieces]), np.delete(x, 30))
    assert pieces[2][0][0] == pytest.approx(11.0)


# ---------------------------------------------------------------- JSON, tables, CLI

REQUIRED_KEYS = {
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
    'waves',
}


def test_to_json_dict(sea_result):
    d = sea_result.to_json_dict()
    assert REQUIRED_KEYS <= set(d)
    text = json.dumps(d)  # plain Python types only
    back = json.loads(text)
    assert back['n_waves'] == sea_result.n_waves == len(back['waves'])
    assert back['waves'][0]['height'] == pytest.approx(0.69, abs=0.01)
    assert back['waves'][0]['period'] == pytest.approx(6.10295202, abs=1e-6)
    assert back['hm0'] == sea_result.hm0


def test_print_tables_side_by_side(sea_result, capsys):
    t, x = _sine()
    other = ss.analyse_series('M5', t, x)
    text = cli.print_tables({'WG': sea_result, 'M5': other}, unit='mm')
    out = capsys.readouterr().out
    assert text in out
    for label in (
        'Hmax',
        'H1/10',
        'H1/3',
        'Hmean',
        'T1/10',
        'T1/3',
        'Tmean',
        'Nwaves',
        'Hm0',
        'Tp',
        'Tm01',
        'Tm02',
        'Skewness',
        'Kurtosis',
    ):
        assert label in text
    wg_rows = [line for line in text.splitlines() if line.strip().startswith('WG')]
    assert len(wg_rows) == 3  # one row per table
    assert f'{sea_result.hmax * 1000:.2f}' in wg_rows[1]
    assert f' {sea_result.n_waves} ' in wg_rows[1]
    assert f'{sea_result.hm0 * 1000:.2f}' in wg_rows[2]


def test_cli_on_sea_dat_writes_json_and_plots(tmp_path, capsys, sea_result):
    out_json = tmp_path / 'out.json'
    plots = tmp_path / 'plots'
    rc = cli.main(['--csv', SEA_DAT, '--json', str(out_json), '--plots', str(plots)])
    assert rc == 0
    data = json.loads(out_json.read_text())
    assert list(data) == ['elevation']
    assert REQUIRED_KEYS <= set(data['elevation'])
    assert data['elevation']['n_waves'] == sea_result.n_waves
    assert data['elevation']['hm0'] == pytest.approx(sea_result.hm0)
    pngs = sorted(p.name for p in plots.iterdir())
    assert pngs == ['elevation_elevation.png', 'elevation_height_hist.png', 'elevation_spectrum.png']
    for name in pngs:
        assert (plots / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'ZERO-UPCROSSING' in capsys.readouterr().out


def test_cli_single_column_comma_file_with_rate(tmp_path, capsys):
    t, x = _sine(n=800)
    one = tmp_path / 'one.txt'
    one.write_text('\n'.join(f'{v:.9f}' for v in x))
    out_json = tmp_path / 'o.json'
    assert cli.main(['--csv', str(one), '--rate', '4', '--json', str(out_json)]) == 0
    r1 = json.loads(out_json.read_text())['elevation']
    assert r1['waves'][0]['period'] == pytest.approx(5.0, abs=1e-6)

    three = tmp_path / 'three.csv'
    three.write_text('time,junk,eta\n' + '\n'.join(f'{a:.3f},{7.0},{b:.9f}' for a, b in zip(t, x)))
    assert cli.main(['--csv', str(three), '--column', '2', '--json', str(out_json)]) == 0
    r3 = json.loads(out_json.read_text())['elevation']
    assert r3['n_waves'] == r1['n_waves']
    assert r3['hm0'] == pytest.approx(r1['hm0'], rel=1e-9)
    capsys.readouterr()


@pytest.mark.parametrize(
    'content,args,needle',
    [
        ('1.0\n2.0\n3.0\n', [], '--rate'),
        ('0 1\n0.25 nan\n', [], 'NaN'),
        ('0 1\n0.25 2 3\n', [], 'columns'),
        ('0 1\n0.25 2\n', ['--column', '4'], 'out of range'),
        ('\n'.join(f'{i / 4} {math.sin(i / 3)}' for i in range(200)), ['--window', 'nosuchwindow'], 'nosuchwindow'),
        ('0 1\n0.25 2\n', [], 'too short'),
    ],
)
def test_cli_errors_are_one_line(tmp_path, capsys, content, args, needle):
    f = tmp_path / 'bad.txt'
    f.write_text(content)
    assert cli.main(['--csv', str(f)] + args) == 2
    err = capsys.readouterr().err
    assert err.startswith('wave seastate: error: ')
    assert err.count('\n') == 1
    assert needle in err


def test_cli_missing_file(capsys):
    assert cli.main(['--csv', '/nonexistent/file.txt']) == 2
    assert capsys.readouterr().err.startswith('wave seastate: error: ')


def test_benchmark_returns_numbers():
    b = seastate_benchmark(n_samples=4000, repeats=1)
    assert b['n_samples'] == 4000 and b['seconds_per_series'] > 0
