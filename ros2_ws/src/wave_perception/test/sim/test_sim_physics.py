"""Physics of the sea simulator against linear wave theory and exact geometry."""

import math

import numpy as np
import pytest
from scipy.signal import hilbert, welch

from wave_perception.sim.boat import BoatModel, BoatParams
from wave_perception.sim.camera import StereoRig, attitude_matrix, horizon_line, project
from wave_perception.sim.sea import SeaScenario, SeaSimulation
from wave_perception.sim.spectrum import (
    G,
    WaveComponents,
    group_speed,
    jonswap,
    jonswap_components,
    omega_from_k,
    phase_speed,
    sample_directions,
    wavenumber,
)
from wave_perception.sim.surface import CentrelineCrests, SeaSurface


def test_dispersion_solver_satisfies_equation_and_limits():
    omega = np.linspace(0.2, 6.0, 40)
    for depth in (0.5, 3.0, 20.0):
        k = wavenumber(omega, depth)
        np.testing.assert_allclose(omega**2, G * k * np.tanh(k * depth), rtol=1e-10)
    # deep water: k = w^2/g; shallow water: c -> sqrt(g d)
    np.testing.assert_allclose(wavenumber(omega, math.inf), omega**2 / G)
    k_long = wavenumber(np.array([0.05]), 1.0)
    assert phase_speed(k_long, 1.0)[0] == pytest.approx(math.sqrt(G * 1.0), rel=1e-3)
    assert group_speed(k_long, 1.0)[0] == pytest.approx(math.sqrt(G * 1.0), rel=2e-3)


def _crest_position(surface, xs, t, guess):
    eta = surface.elevation(xs, 0.0, t)
    win = np.abs(xs - guess) < 2.0
    j = np.nonzero(win)[0][np.argmax(eta[win])]
    y0, y1, y2 = eta[j - 1], eta[j], eta[j + 1]
    return xs[j] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) * (xs[1] - xs[0])


def test_deep_water_crest_speed_matches_dispersion():
    lam = 12.0
    surf = SeaSurface(WaveComponents.single(0.1, lam, direction=0.0))
    c_theory = math.sqrt(G * lam / (2 * math.pi))
    xs = np.arange(-5.0, 60.0, 0.02)
    x0 = _crest_position(surf, xs, 0.0, 0.0)
    t1 = 6.0
    x1 = _crest_position(surf, xs, t1, x0 + c_theory * t1)
    assert (x1 - x0) / t1 == pytest.approx(c_theory, rel=0.02)


def test_wave_group_travels_at_group_speed():
    # two deep-water components 5 % apart in wavenumber: the envelope moves at d omega / dk ~ c / 2
    k1, k2 = 0.50, 0.525
    comps = WaveComponents(
        np.array([0.1, 0.1]), np.array([k1, k2]), np.zeros(2), omega_from_k(np.array([k1, k2])), np.zeros(2)
    )
    surf = SeaSurface(comps)
    xs = np.arange(-150.0, 450.0, 0.1)

    def envelope_peak(t, guess):
        env = np.abs(hilbert(surf.elevation(xs, 0.0, t)))
        win = np.abs(xs - guess) < 60
        return xs[win][np.argmax(env[win])]

    t1 = 40.0
    cg = float(group_speed(0.5 * (k1 + k2)))
    p0 = envelope_peak(0.0, 0.0)
    p1 = envelope_peak(t1, p0 + cg * t1)
    measured = (p1 - p0) / t1
    assert measured == pytest.approx(cg, rel=0.05)
    assert measured / float(phase_speed(0.5 * (k1 + k2))) == pytest.approx(0.5, rel=0.05)


def test_jonswap_normalisation_and_peak():
    f = np.geomspace(0.01, 5.0, 20000)
    s = jonswap(f, 2.0, 8.0)
    assert 4 * math.sqrt(np.trapezoid(s, f)) == pytest.approx(2.0, rel=2e-3)
    assert f[np.argmax(s)] == pytest.approx(1 / 8.0, rel=0.01)
    with pytest.raises(ValueError):
        jonswap(f, -1.0, 8.0)


def test_generated_elevation_spectrum_returns_hs_and_tp():
    hs, tp, fs = 1.5, 8.0, 4.0
    comps = jonswap_components(hs, tp, spread_deg=30.0, n=200, rng=np.random.default_rng(7))
    surf = SeaSurface(comps)
    t = np.arange(0, 4096.0, 1 / fs)
    eta = surf.elevation(3.0, -2.0, t)
    # Welch bins must hold several components: component spacing is 3.5 fp / 200
    df_comp = 3.5 / tp / 200
    nperseg = int(2 ** round(math.log2(fs / (4 * df_comp))))
    f, p = welch(eta, fs=fs, nperseg=nperseg)
    hs_est = 4 * math.sqrt(np.trapezoid(p, f))
    assert hs_est == pytest.approx(hs, rel=0.03)
    fbin = f[1] - f[0]
    assert abs(f[np.argmax(p)] - 1 / tp) <= fbin + 1e-12


def test_directional_spread_is_realised():
    rng = np.random.default_rng(3)
    th = sample_directions(rng, 4000, 0.4, 25.0)
    m1 = abs(np.mean(np.exp(1j * (th - 0.4))))
    assert math.degrees(math.sqrt(2 * (1 - m1))) == pytest.approx(25.0, rel=0.05)
    th2 = sample_directions(rng, 4000, 0.0, 25.0, model='cos2s')
    m1 = abs(np.mean(np.exp(1j * th2)))
    assert math.degrees(math.sqrt(2 * (1 - m1))) == pytest.approx(25.0, rel=0.05)
    assert np.all(sample_directions(rng, 10, 1.0, 0.0) == 1.0)


def test_separable_grid_equals_pointwise_sum():
    comps = jonswap_components(0.5, 4.0, spread_deg=30, n=40, rng=np.random.default_rng(1))
    surf = SeaSurface(comps)
    xs = np.linspace(0, 30, 17)
    ys = np.linspace(-10, 10, 9)
    yaw = 0.7
    eta, dx, dy = surf.grid((5.0, -3.0), yaw, xs, ys, 12.3)
    X, Y = np.meshgrid(xs, ys)
    wx = 5.0 + X * math.cos(yaw) - Y * math.sin(yaw)
    wy = -3.0 + X * math.sin(yaw) + Y * math.cos(yaw)
    np.testing.assert_allclose(eta, surf.elevation(wx, wy, 12.3), atol=2e-5)
    sx, sy = surf.slopes(wx, wy, 12.3)
    np.testing.assert_allclose(dx, sx * math.cos(yaw) + sy * math.sin(yaw), atol=2e-5)
    np.testing.assert_allclose(dy, -sx * math.sin(yaw) + sy * math.cos(yaw), atol=2e-5)


def test_boat_follows_long_waves_and_filters_short_ones():
    lam, a, tau = 150.0, 0.2, 0.5
    long_wave = SeaSurface(WaveComponents.single(a, lam))
    boat = BoatModel(long_wave, BoatParams(length=1.0, beam=0.3, time_constant=tau))
    t = np.linspace(0, 20, 400)
    st = boat.state(t)
    # a hull much shorter than the wave sees the local elevation; the first-order low-pass
    # scales it by 1/sqrt(1 + (w tau)^2) and delays it by atan(w tau) / w
    w = float(omega_from_k(2 * math.pi / lam))
    gain, lag = 1 / math.sqrt(1 + (w * tau) ** 2), math.atan(w * tau) / w
    expected = gain * long_wave.elevation(0.0, 0.0, t - lag)
    np.testing.assert_allclose(st.heave, expected, atol=0.002 * a)
    slope, _ = long_wave.slopes(0.0, 0.0, t - lag)
    np.testing.assert_allclose(st.pitch, -np.arctan(gain * slope), atol=2e-4)  # bow up when water rises ahead
    # a wave as long as the hull averages out under it
    short = SeaSurface(WaveComponents.single(0.05, 1.0))
    st2 = BoatModel(short, BoatParams(length=1.0, beam=0.3, time_constant=0.05)).state(t)
    assert np.max(np.abs(st2.heave)) < 0.2 * 0.05


def test_boat_imu_rates_match_attitude_derivatives():
    comps = jonswap_components(0.4, 3.0, spread_deg=40, n=30, rng=np.random.default_rng(5))
    boat = BoatModel(SeaSurface(comps), BoatParams(speed=1.0, time_constant=0.3))
    t = np.linspace(0, 10, 20001)
    st = boat.state(t)
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(st.roll, dt)[5:-5], st.roll_rate[5:-5], atol=1e-4)
    np.testing.assert_allclose(np.gradient(st.pitch, dt)[5:-5], st.pitch_rate[5:-5], atol=1e-4)
    np.testing.assert_allclose(np.gradient(st.heave_rate, dt)[5:-5], st.heave_acc[5:-5], atol=1e-4)
    # specific force magnitude along body z: g + heave acceleration, projected
    assert np.allclose(np.linalg.norm(st.specific_force, axis=1), np.abs(G + st.heave_acc), rtol=1e-9)
    x, y = boat.position(np.array([0.0, 10.0]))
    assert x[1] - x[0] == pytest.approx(10.0)


def test_camera_info_matrices_and_baseline_convention():
    rig = StereoRig(width=640, height=360, focal_px=440.0, baseline_m=0.12, baseline='horizontal')
    assert rig.P_right[0, 3] == pytest.approx(-440.0 * 0.12)
    assert rig.P_right[1, 3] == 0.0
    info = rig.camera_info('right')
    assert info['p'][3] == pytest.approx(-52.8) and len(info['k']) == 9 and info['r'] == np.eye(3).ravel().tolist()
    vrig = StereoRig(baseline='vertical', baseline_m=0.12)
    assert vrig.P_right[1, 3] == pytest.approx(-vrig.focal_px * 0.12) and vrig.P_right[0, 3] == 0.0
    # the second camera of a vertical rig is below the first, a point appears higher in it
    up, low = vrig.centres_base()
    assert up[2] > low[2]
    R_wc = attitude_matrix(0, 0, 0) @ vrig.R_base_optical
    p = np.array([[10.0, 0.3, 0.0]])
    _, v_up, z = project(vrig.K, R_wc, up, p)
    _, v_low, _ = project(vrig.K, R_wc, low, p)
    assert v_up[0] - v_low[0] == pytest.approx(vrig.focal_px * 0.12 / z[0], rel=1e-9)
    with pytest.raises(ValueError):
        StereoRig(baseline_m=0.0)


@pytest.mark.parametrize('roll,pitch', [(0.0, 0.0), (0.12, -0.05), (-0.3, 0.2)])
def test_horizon_line_is_the_image_of_far_sea_points(roll, pitch):
    rig = StereoRig(mount_pitch_rad=math.radians(8))
    R_wc = attitude_matrix(roll, pitch, 0.4) @ rig.R_base_optical
    slope, icpt = horizon_line(rig.K, R_wc)
    # points very far away on the sea plane, in front of the camera
    az = 0.4 + np.linspace(-0.4, 0.4, 9)
    far = np.stack([1e7 * np.cos(az), 1e7 * np.sin(az), np.zeros_like(az)], axis=1)
    u, v, z = project(rig.K, R_wc, np.zeros(3), far)
    assert np.all(z > 0)
    np.testing.assert_allclose(v, slope * u + icpt, atol=1e-3)
    if roll == 0 and pitch == 0:
        assert icpt == pytest.approx(rig.K[1, 2] - rig.focal_px * math.tan(math.radians(8)), abs=1e-9)


def test_centreline_truth_wave_arrival_time():
    lam, speed = 20.0, 1.5
    # head seas: waves travel towards -x, the boat heads +x
    surf = SeaSurface(WaveComponents.single(0.15, lam, direction=math.pi))
    cl = CentrelineCrests(surf, (0.5, 0.0), 0.0, speed, threshold=0.1, look_ahead=40.0, dx=0.1, dt=0.05)
    waves = cl.waves_at(3.0)
    assert len(waves) >= 2
    closing = float(phase_speed(2 * math.pi / lam)) + speed
    for w in waves:
        assert w.closing_speed == pytest.approx(closing, rel=0.03)
        assert w.time_to_impact == pytest.approx(w.range / closing, rel=0.02, abs=0.06)
        assert w.height == pytest.approx(0.3, rel=0.02)
    # ids are stable: the same crest 0.5 s later is closer and keeps its id
    later = {w.id: w for w in cl.waves_at(3.5)}
    w0 = waves[0]
    assert w0.id in later and later[w0.id].range == pytest.approx(w0.range - 0.5 * closing, abs=0.1)


@pytest.mark.parametrize(
    'kwargs,word',
    [
        ({'hs': -0.1}, 'hs'),
        ({'camera_height': -0.1}, 'under water'),
        ({'baseline': 'vertical', 'baseline_length': 1.1, 'camera_height': 0.2}, 'under water'),
        ({'baseline_length': 0.0}, 'baseline_length'),
        ({'width': 32, 'height': 24}, 'too small'),
        ({'tp': 0.0}, 'tp'),
        ({'baseline': 'diagonal'}, 'baseline'),
        ({'hs': 3.0, 'tp': 2.0}, 'breaking'),
        ({'rate_hz': 0.0}, 'rate_hz'),
        ({'hs': 1.0, 'tp': 10.0, 'depth': 1.0}, 'depth'),
    ],
)
def test_invalid_scenarios_raise(kwargs, word):
    with pytest.raises(ValueError, match=word):
        SeaScenario(**kwargs)


def test_imu_samples_and_frame_truth_agree():
    sim = SeaSimulation(SeaScenario(hs=0.3, tp=3.0, speed=1.0, width=160, height=90, duration=0.3))
    imu = sim.imu_samples(0.0, 1.0, 100.0)
    assert len(imu.t) == 100 and imu.angular_velocity.shape == (100, 3)
    assert np.all(np.diff(imu.stamp_ns) == 10_000_000)
    frame = next(sim.frames())
    assert frame.roll == pytest.approx(imu.roll[0]) and frame.pitch == pytest.approx(imu.pitch[0])
    # heave follows the water under the moving hull, smoothed by footprint averaging and the low-pass
    st = sim.boat.state(np.linspace(0, 60, 1200))
    eta = sim.surface.elevation(*sim.boat.position(st.t), st.t)
    assert np.corrcoef(st.heave, eta)[0, 1] > 0.5
    assert 0.3 * np.std(eta) < np.std(st.heave) < np.std(eta)
    with pytest.raises(ValueError):
        sim.imu_samples(1.0, 0.5, 100.0)


def test_orbital_displacement_and_its_grid():
    # deep water: surface particles move on circles of radius a; finite depth: ellipses a coth(kd)
    lam, a = 8.0, 0.1
    for depth in (math.inf, 1.0):
        surf = SeaSurface(WaveComponents.single(a, lam, direction=0.3, depth=depth), depth=depth)
        t = np.linspace(0, 10, 500)
        xi_x, xi_y = surf.horizontal_displacement(2.0, 1.0, t)
        k = 2 * math.pi / lam
        expected = a / math.tanh(k * depth) if math.isfinite(depth) else a
        assert np.max(np.hypot(xi_x, xi_y)) == pytest.approx(expected, rel=1e-3)
        assert math.atan2(xi_y[np.argmax(xi_x)], xi_x.max()) == pytest.approx(0.3, abs=1e-6)
        # the particle is pushed forward (along the direction of travel) under the crest... a quarter
        # period after: xi is in quadrature with eta
        eta = surf.elevation(2.0, 1.0, t)
        assert abs(np.corrcoef(eta, xi_x)[0, 1]) < 0.05
    comps = jonswap_components(0.5, 4.0, spread_deg=30, n=30, rng=np.random.default_rng(2))
    surf = SeaSurface(comps, depth=5.0)
    xs, ys = np.linspace(0, 20, 11), np.linspace(-5, 5, 6)
    _, _, _, xf, xl = surf.grid((1.0, 2.0), 0.0, xs, ys, 3.0, displacement=True)
    X, Y = np.meshgrid(xs, ys)
    ex, ey = surf.horizontal_displacement(1.0 + X, 2.0 + Y, 3.0)
    np.testing.assert_allclose(xf, ex, atol=2e-5)
    np.testing.assert_allclose(xl, ey, atol=2e-5)
