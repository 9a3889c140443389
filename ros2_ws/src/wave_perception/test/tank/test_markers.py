"""Floating-marker tank gauge (seed 000, WLSS Test C) against the tank simulator's truth.

What is tested where:
* full-size (1920x1080) runs of all nine markers: a still recording (plane,
  zero level) and 10 s of waves (segmentation failures, elevation error,
  phantoms);
* a 180 s run in which only M5 (the marker next to the probe) is drawn and
  tracked, for stable sea-state statistics within the time budget; the other
  eight markers are exercised by the 10 s run;
* the Lagrangian physics of the simulator from its truth alone (no images).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wave_perception.seastate import analyse_series  # noqa: E402
from wave_perception.sim.tank import TankScenario, TankSimulation, wavenumber  # noqa: E402
from wave_perception.tank.markers import (
    STATUS_INTERPOLATED,
    STATUS_LOST,  # noqa: E402
    STATUS_MEASURED,
    MarkerTracker,
    TrackerParams,
    fit_still_water,
    segment_box,
    triangulate_rectified,
    wlss_resolution,
)

M5 = 4  # index of the marker nearest the probe


def _run(sim: TankSimulation, n: int | None = None, plane=None, params=None, markers=None):
    """Track a simulated run; returns (tracker, series, per-frame truth dict)."""
    tr = None
    truth = {'eta': [], 'uvl': [], 'uvr': [], 'xyz': [], 'probe': [], 'visible': []}
    for f in sim.frames(n, copy=False, markers=markers):
        if tr is None:
            tr = MarkerTracker(f.K_left, f.P_right, params=params, plane=plane)
        tr.update(f.left, f.right, f.stamp_ns)
        truth['eta'].append(f.marker_eta.copy())
        truth['uvl'].append(f.marker_uv_left.copy())
        truth['uvr'].append(f.marker_uv_right.copy())
        truth['xyz'].append(f.marker_xyz.copy())
        truth['probe'].append(f.probe_eta)
        truth['visible'].append(f.visible.copy())
    return tr, tr.series(), {k: np.array(v) for k, v in truth.items()}


@pytest.fixture(scope='module')
def still():
    sim = TankSimulation(TankScenario(duration_s=1.0).still())
    tr, series, truth = _run(sim, 10)
    plane = tr.calibrate_still_water()
    return sim, plane, tr.series(), truth


@pytest.fixture(scope='module')
def waves(still):
    _, plane, _, _ = still
    sim = TankSimulation(TankScenario(duration_s=10.0))
    tr, series, truth = _run(sim, plane=plane)
    return sim, series, truth


# ----------------------------------------------------------------- geometry
def test_test_c_resolution_matches_seed():
    """Seed Sec. 4.2: Test C gives E_xy ~ 5.6 mm and E_z_lab ~ 3.4 cm at the far row (15 m)."""
    sc = TankScenario()
    # Shooting distance = slant range from the cameras 4 m up to the far row.
    d = math.hypot(15.0, sc.camera_height_m)
    beta = math.atan2(sc.camera_height_m, 15.0)
    r = wlss_resolution(d, sc.fx, sc.baseline_m, beta)
    assert r['E_xy'] == pytest.approx(5.6e-3, abs=0.3e-3)
    assert r['E_z_lab'] == pytest.approx(3.4e-2, abs=0.1e-2)
    # Eq. 4 with alpha = 0 is Eq. 5.
    f, b = sc.fx, sc.baseline_m
    eq5 = math.sqrt(d**2 / f**2 * math.cos(beta) ** 2 + d**4 / (b**2 * f**2) * math.sin(beta) ** 2)
    assert r['E_z_lab'] == pytest.approx(eq5, rel=1e-12)
    # Markers take up ~7 px (seed): 40 mm at 15 m -> 7.1 px.
    sim = TankSimulation(sc)
    f0 = next(sim.frames(1, copy=False))
    assert 2 * f0.marker_radius_px[0] == pytest.approx(0.04 / 5.6e-3, rel=0.05)
    # Right camera: P[0,3] = -fx*B, and the truth projections obey Z = fB/d.
    assert f0.P_right[0, 3] == pytest.approx(-sc.fx * sc.baseline_m)
    X = triangulate_rectified(
        f0.marker_uv_left, f0.marker_uv_right, sc.fx, sc.fx, f0.K_left[0, 2], f0.K_left[1, 2], sc.baseline_m
    )
    Xc = sim.geom.to_cam(0, f0.marker_xyz)
    np.testing.assert_allclose(X, Xc, atol=1e-9)


def test_tank_wave_components():
    """Components obey finite-depth dispersion (h = 0.32 m) and give Hm0 = Hs, peak at 1/Tp."""
    sim = TankSimulation(TankScenario(duration_s=1.0))
    g = 9.80665
    np.testing.assert_allclose(sim.omega**2, g * sim.k * np.tanh(sim.k * 0.32), rtol=1e-9)
    assert 4 * math.sqrt(0.5 * np.sum(sim.amp**2)) == pytest.approx(0.10, rel=1e-9)
    assert sim.freq[np.argmax(sim.amp)] == pytest.approx(1.0, abs=0.03)
    # Intermediate depth at the peak: kh ~ 1.3 (seed: "intermediate water").
    assert 1.1 < wavenumber(1.0, 0.32) * 0.32 < 1.5


@pytest.mark.parametrize(
    'kw',
    [
        {'depth_m': -0.3},
        {'hs_m': 0.5},
        {'hs_m': -0.1},
        {'gamma': 0.5},
        {'fps': 0},
        {'column_offsets_m': (20.0, 0.0, -20.0)},
        {'row_distances_m': (-3.0,)},
        {'temporal_noise': 'none'},
        {'hidden': ((12, 0.0, 1.0),)},
        {'probe_marker': 9},
        {'width': 8},
        {'n_components': 0},
        {'marker_center_height_m': 0.05},
    ],
)
def test_scenario_rejects_impossible_values(kw):
    with pytest.raises(ValueError, match='TankScenario'):
        TankScenario(**kw)


# ----------------------------------------------------------------- physics
def test_lagrangian_marker_truth():
    """First-order orbital excursion: mean level rises by sum a^2 k coth(kh)/2, crests flatten."""
    sim = TankSimulation(TankScenario(duration_s=300.0))
    tr = sim.truth()
    lag, eul = tr.marker_eta[:, M5], tr.marker_eta_euler[:, M5]
    rise = lag.mean() - eul.mean()
    assert rise == pytest.approx(sim.mean_level_rise(), rel=0.15)
    assert rise > 3e-3
    # Probe beside M5 along the crest: same Eulerian elevation (long-crested waves).
    np.testing.assert_allclose(tr.probe_eta, eul, atol=1e-12)
    # Relative to its own mean, the floater sees lower crests and deeper troughs.
    assert (lag - lag.mean()).max() < (eul - eul.mean()).max()
    assert (lag - lag.mean()).min() < (eul - eul.mean()).min()
    # Horizontal excursion of the marker ~ coth(kh) * elevation amplitude.
    dx = tr.marker_xyz[:, M5, 0] - sim.anchors_xy[M5, 0]
    assert 0.02 < dx.std() < 0.06
    off = TankSimulation(TankScenario(duration_s=20.0, lagrangian=False)).truth()
    np.testing.assert_array_equal(off.marker_eta, off.marker_eta_euler)


# ----------------------------------------------------------------- tracker
def test_still_water_plane_is_zero_level(still):
    sim, plane, series, truth = still
    assert series.elevation.shape == (10, 9)
    assert plane.rms_m < 2e-3
    # z = 0 within a few mm for every marker, every frame.
    assert np.nanmax(np.abs(series.elevation)) < 4e-3
    assert np.abs(series.elevation.mean(axis=0)).max() < 2e-3
    # The fitted normal is the true lab up direction (camera frame).
    up_true = sim.geom.R @ np.array([0.0, 0.0, 1.0])
    angle = math.degrees(math.acos(min(1.0, float(plane.normal @ up_true))))
    assert angle < 0.3
    # Lab x, y of the markers within 2 cm of their mooring points (15 m away).
    err = series.xyz_lab[0, :, :2] - sim.anchors_xy
    assert np.abs(err).max() < 0.02


def test_wave_run_segmentation_accuracy_and_no_phantoms(waves):
    sim, series, truth = waves
    n = len(series.stamps_ns)
    assert n == 300 and series.names[0] == 'M1'
    np.testing.assert_allclose(series.radius_px, truth_radius(sim), atol=0.6)
    # Seed Test C: ~0.5 % segmentation failures per marker.
    assert series.failure_rate().max() <= 0.005
    assert (series.status != STATUS_LOST).all()
    err = series.elevation - truth['eta']
    rms = np.sqrt(np.mean(err**2, axis=0))
    # Far row (15 m) is worse than the near row (11 m); all far below the
    # 1-pixel resolution E_z_lab = 34 mm (measured 0.3-1.3 mm with the
    # top-edge occlusion correction, 0.3-2.0 mm without).
    assert rms.max() < 2e-3
    assert rms[6:].mean() < rms[:3].mean()
    # Every measured centroid lies on its own marker (no phantom from glints,
    # red speckle or the mirrored reflection): within 1.5 px of the truth
    # (the partially occluded sphere shifts the centroid up by up to ~1 px).
    meas = series.status == STATUS_MEASURED
    for cam, key in (('uv_left', 'uvl'), ('uv_right', 'uvr')):
        du = getattr(series, cam)[..., 0] - truth[key][..., 0]
        dv = getattr(series, cam)[..., 1] - truth[key][..., 1]
        assert np.abs(du[meas]).max() < 1.0
        # A crest in front hides the lower part of the sphere and lifts the
        # centroid (dv < 0) by up to a radius; a phantom would be elsewhere.
        r = np.broadcast_to(truth_radius(sim), dv.shape)
        assert (dv[meas] > -r[meas] - 0.5).all() and (dv[meas] < 0.5).all()
    du = np.abs(series.uv_left[..., 0] - truth['uvl'][..., 0])
    assert np.median(du[meas]) < 0.1  # sub-pixel centroid along the baseline


def truth_radius(sim: TankSimulation) -> np.ndarray:
    """(m,) apparent marker radii (px) of the still scene."""
    _, zc = sim.geom.project(0, sim.geom.anchors3d())
    return sim.sc.fx * sim.sc.marker_diameter_m / 2 / zc


def test_long_run_sea_state_against_probe(still):
    """180 s (5400 frames), only M5 drawn and tracked; probe 0.3 m beside it."""
    _, plane, _, _ = still
    sim = TankSimulation(TankScenario(duration_s=180.0))
    tr, series, truth = _run(sim, plane=plane, markers=[M5])
    assert tr.n_markers == 1
    assert series.failure_rate().max() <= 0.005
    assert (series.status[:, 0] != STATUS_LOST).all()
    z = series.elevation[:, 0]
    lag = truth['eta'][:, M5]
    assert np.sqrt(np.mean((z - lag) ** 2)) < 2e-3
    m = analyse_series('M5', series.t, z)
    p = analyse_series('probe', series.t, truth['probe'])
    lt = analyse_series('M5 truth', series.t, lag)
    # Seeds 0-3 measured: H1/3 -0.7..+0.2 %, T1/3 -0.6..-0.0 %, Tp +-0.12 %.
    assert m.h1_3 == pytest.approx(p.h1_3, rel=0.02)
    assert m.t1_3 == pytest.approx(p.t1_3, rel=0.01)
    assert m.tp == pytest.approx(p.tp, rel=0.01)
    # Tmean counts the smallest waves: ones of a few mm that barely cross the
    # mean come and go with sub-mm errors and with the floater's Lagrangian
    # distortion.  The gauge sees the floater's waves (+-1 wave of ~220); the
    # floater differs from the fixed probe by 0.5-2.2 % (seeds 0-3), so 3 %
    # against the probe, not the seed's 1 %.
    assert abs(m.n_waves - lt.n_waves) <= 2
    assert m.tmean == pytest.approx(lt.tmean, rel=0.01)
    assert m.tmean == pytest.approx(p.tmean, rel=0.03)
    assert m.std == pytest.approx(lt.std, rel=0.02)
    # Lagrangian crest flattening: the floater's highest crest is lower than
    # the probe's (both relative to their own means).
    assert lt.max < p.max


def test_long_gap_lost_short_gap_interpolated():
    sc = TankScenario(
        duration_s=4.0, glint_rate=3.0, red_glint_rate=2.0, hidden=((M5, 1.0, 2.0), (6, 1.0, 1.0 + 2.5 / 30.0))
    )
    sim = TankSimulation(sc)
    tr, series, truth = _run(sim)
    # Online use: pop_final() after every frame gives the offline series,
    # delayed by max_gap + 1 frames.
    tr2, chunks = None, []
    for f in sim.frames(copy=False):
        if tr2 is None:
            tr2 = MarkerTracker(f.K_left, f.P_right)
        tr2.update(f.left, f.right, f.stamp_ns)
        c = tr2.pop_final()
        if c is not None:
            chunks.append(c)
        assert sum(len(c.stamps_ns) for c in chunks) == max(0, f.index + 1 - 6)
    np.testing.assert_array_equal(np.concatenate([c.status for c in chunks]), series.status[: len(series.status) - 6])
    np.testing.assert_allclose(
        np.concatenate([c.xyz_cam for c in chunks]), series.xyz_cam[: len(series.status) - 6], equal_nan=True
    )
    assert chunks[-1].failures_left[M5] == 31
    vis = truth['visible']
    hidden5 = ~vis[:, M5]
    assert hidden5.sum() == 31 and (~vis[:, 6]).sum() == 3
    # Long gap: every hidden frame LOST with NaN, not interpolated, and no
    # glint or red speckle in the box was taken for the marker.
    assert (series.status[hidden5, M5] == STATUS_LOST).all()
    assert np.isnan(series.xyz_cam[hidden5, M5]).all()
    assert (series.status[~hidden5, M5] == STATUS_MEASURED).all()
    assert series.failures_left[M5] == 31 and series.failures_right[M5] == 31
    # Short gap (3 frames <= max_gap 5): interpolated between its neighbours.
    h7 = ~vis[:, 6]
    assert (series.status[h7, 6] == STATUS_INTERPOLATED).all()
    idx = np.flatnonzero(h7)
    a, b = idx[0] - 1, idx[-1] + 1
    frac = (idx - a) / (b - a)
    lin = series.elevation[a, 6] + frac * (series.elevation[b, 6] - series.elevation[a, 6])
    np.testing.assert_allclose(series.elevation[idx, 6], lin, atol=1e-9)
    # The marker was found again after the long gap.
    assert series.status[-1, M5] == STATUS_MEASURED


def test_initialisation_ignores_specular_glints():
    """Many white glints and red speckles: exactly the nine markers are found."""
    sc = TankScenario(duration_s=1.0, glint_rate=6.0, red_glint_rate=4.0).still()
    sim = TankSimulation(sc)
    f = next(sim.frames(1, copy=False))
    tr = MarkerTracker(f.K_left, f.P_right)
    assert tr.initialise(f.left, f.right) == 9
    uv = np.array([t.pos for t in tr.tracks[0]])
    assert np.linalg.norm(uv - f.marker_uv_left, axis=1).max() < 1.5


def _disc(size: int, u: float, v: float, r: float, col=(215, 28, 22)) -> np.ndarray:
    yy, xx = np.mgrid[0:size, 0:size].astype(float)
    cov = np.clip(r + 0.5 - np.hypot(xx - u, yy - v), 0, 1)[..., None]
    bg = np.array([30.0, 48.0, 60.0])
    return (bg * (1 - cov) + np.array(col, float) * cov).round().astype(np.uint8)


def test_subpixel_centroid_and_glint_rejection():
    p = TrackerParams()
    for u, v in [(20.3, 19.7), (20.55, 21.15), (19.9, 20.45)]:
        c = segment_box(_disc(41, u, v, 4.0), p, 4.0)
        assert len(c) == 1 and c[0].method == 'colour'
        assert abs(c[0].u - u) < 0.05 and abs(c[0].v - v) < 0.05
    # Water with a white glint and two 1-px red speckles: nothing.
    img = _disc(41, 20, 20, 0.0)
    img[10:13, 10:13] = 255
    img[30, 8] = (200, 20, 15)
    img[25, 33] = (180, 15, 10)
    assert segment_box(img, p, 4.0) == []


def test_hough_fallback_when_colour_finds_two_blobs():
    img = np.minimum(
        _disc(41, 12.3, 20.2, 4.0).astype(int)
        + _disc(41, 29.6, 19.4, 4.0).astype(int)
        - _disc(41, 0, 0, 0.0).astype(int),
        255,
    ).astype(np.uint8)
    c = segment_box(img, TrackerParams(), 4.0)
    assert len(c) == 2 and all(x.method == 'hough' for x in c)
    for u, v in [(12.3, 20.2), (29.6, 19.4)]:
        d = min(math.hypot(x.u - u, x.v - v) for x in c)
        assert d < 0.2


def test_bad_input_raises():
    K = np.array([[1000.0, 0, 320], [0, 1000.0, 240], [0, 0, 1]])
    P = np.hstack([K, [[-700.0], [0], [0]]])
    with pytest.raises(ValueError, match='P_right'):
        MarkerTracker(K, np.hstack([K, np.zeros((3, 1))]))
    tr = MarkerTracker(K, P)
    with pytest.raises(ValueError, match='RGB uint8'):
        tr.update(np.zeros((480, 640), np.uint8), np.zeros((480, 640), np.uint8), 1)
    with pytest.raises(ValueError, match='no red markers'):
        tr.update(np.zeros((480, 640, 3), np.uint8), np.zeros((480, 640, 3), np.uint8), 1)
    with pytest.raises(ValueError, match='>= 3'):
        fit_still_water(np.zeros((2, 3)))
    with pytest.raises(ValueError, match='box_half_px'):
        MarkerTracker(K, P, TrackerParams(box_half_px=1))
    with pytest.raises(ValueError, match='marker indices'):
        next(TankSimulation(TankScenario(duration_s=1.0)).frames(1, markers=[11]))


def test_given_boxes_and_small_images():
    """Boxes given by hand (3 px off) at 960x540 with the small-image settings."""
    sc = TankScenario(duration_s=2.0, small=True)
    assert sc.image_size == (960, 540) and sc.fx == pytest.approx(TankScenario().fx / 2)
    sim = TankSimulation(sc)
    f0 = next(sim.frames(1, copy=False))
    still = TankSimulation(sc.still())
    tr_s, _, _ = _run(still, 5, params=TrackerParams.small_images())
    plane = tr_s.calibrate_still_water()
    tr = MarkerTracker(
        f0.K_left,
        f0.P_right,
        TrackerParams.small_images(),
        boxes_left=f0.marker_uv_left + 3.0,
        boxes_right=f0.marker_uv_right - 3.0,
        plane=plane,
    )
    eta = []
    for f in sim.frames(copy=False):
        tr.update(f.left, f.right, f.stamp_ns)
        eta.append(f.marker_eta.copy())
    s = tr.series()
    assert tr.n_markers == 9 and s.failure_rate().max() <= 0.02
    rms = np.sqrt(np.nanmean((s.elevation - np.array(eta)) ** 2, axis=0))
    # Half the focal length: E_z_lab doubles to ~68 mm at 15 m; 3.5 px markers.
    assert rms.max() < 0.015


def test_top_edge_centre_ignores_a_hidden_bottom():
    """A crest hiding the bottom of the sphere lifts the centroid, not the top-edge estimate."""
    p = TrackerParams()
    u, v, r = 20.4, 19.6, 4.0
    full = segment_box(_disc(41, u, v, r), p, r)[0]
    assert abs(full.v_top - v) < 0.05 and abs(full.v - v) < 0.05
    img = _disc(41, u, v, r)
    img[int(v + 1.5) :] = _disc(41, u, v, 0.0)[int(v + 1.5) :]  # bottom ~35 % hidden
    cut = segment_box(img, p, r)[0]
    assert cut.v < v - 0.5  # the centroid rises with the hidden part
    assert abs(cut.v_top - v) < 0.05  # the top edge does not
    assert cut.weight < 0.8 * full.weight


def test_online_tracker_memory_is_bounded_on_a_long_looped_run():
    """Online use (pop_final() after every frame) holds 2 (max_gap + 1) frames however long the
    run, and still publishes exactly the offline series: 12 s from a 1.5 s clip played forward and
    back (the markers move continuously), M5 hidden for 9 frames of each pass (LOST) and one frame
    in 100 never arriving (a missing frame, interpolated)."""
    sc = TankScenario(small=True, duration_s=1.5, hidden=((M5, 0.5, 0.77),))
    sim = TankSimulation(sc)
    params = TrackerParams.small_images()
    still, _, _ = _run(TankSimulation(TankScenario(small=True, duration_s=1.0).still()), 10, params=params)
    plane = still.calibrate_still_water()
    clip = [
        (f.left.copy(), f.right.copy(), f.marker_eta.copy(), f.visible.copy(), f.K_left, f.P_right)
        for f in sim.frames()
    ]
    order = list(range(len(clip))) + list(range(len(clip) - 2, 0, -1))  # ping-pong: no jump at the loop
    n_total = 360
    online = MarkerTracker(clip[0][4], clip[0][5], params=params, plane=plane)
    offline = MarkerTracker(clip[0][4], clip[0][5], params=params, plane=plane)
    dt = round(1e9 / sc.fps)
    chunks, truth_eta, truth_vis, arrived, most = [], [], [], [], 0
    for k in range(n_total):
        left, right, eta, vis, _, _ = clip[order[k % len(order)]]
        truth_eta.append(eta)
        truth_vis.append(vis)
        arrived.append(k % 100 != 50)
        if not arrived[-1]:
            continue
        for tr in (online, offline):
            tr.fill_missing_frames(k * dt)
            tr.update(left, right, k * dt)
        c = online.pop_final()
        if c is not None:
            chunks.append(c)
        most = max(most, online.buffered_frames)
        assert online.buffered_frames <= 2 * (params.max_gap + 1)
    assert online.n_frames == offline.n_frames == n_total
    assert offline.buffered_frames == n_total and most == 2 * (params.max_gap + 1)
    assert all(len(t.areas) <= 150 for side in online.tracks for t in side)
    ref = offline.series()
    got_status = np.concatenate([c.status for c in chunks])
    n_out = len(got_status)
    assert n_out == n_total - (params.max_gap + 1)
    np.testing.assert_array_equal(got_status, ref.status[:n_out])
    got_eta = np.concatenate([c.elevation for c in chunks])
    np.testing.assert_allclose(got_eta, ref.elevation[:n_out], equal_nan=True)
    assert chunks[-1].n_counted == n_out
    truth_eta, truth_vis = np.array(truth_eta)[:n_out], np.array(truth_vis)[:n_out]
    never = ~np.array(arrived)[:n_out]
    assert (got_status[never] != STATUS_MEASURED).all()  # missing, not invisible
    assert (got_status[never] == STATUS_INTERPOLATED).mean() > 0.8
    assert (got_status[~truth_vis[:, M5], M5] == STATUS_LOST).all()
    ok = got_status == STATUS_MEASURED
    err = got_eta[ok] - truth_eta[ok]
    assert np.sqrt(np.mean(err**2)) < 4e-3  # m; small images: 3.2 mm RMS at the far row (docs/tank.md)
