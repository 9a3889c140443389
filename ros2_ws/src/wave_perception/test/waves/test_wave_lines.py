"""Tests of wave_perception.waves.lines against synthetic disparity maps with known crest lines.

Scene: a camera at height H over a flat sea.  The sea-plane disparity follows from the geometry
(for a level camera it is d = (B/H) * (v - cy), the seed's "d = a*(v - v_h)" with a = B/H);
behind (above) each synthetic crest line an occlusion hole of known height is cut (NaN).  Truth
is the crest line's (rho, theta) and extent; ranges are checked against h / tan(angle below the
horizon) computed here independently (horizon normal from a cross product of two horizon rays).
"""

import math

import numpy as np
import pytest

from wave_perception.geometry.sea_plane import (
    CameraModel,
    attitude_from_horizon,
    horizon_from_attitude,
    project_sea_point,
    range_from_disparity,
    sea_point,
)
from wave_perception.waves import lines as wl  # noqa: E402
from wave_perception.waves.bench import lines_benchmark
from wave_perception.waves.lines import WaveLineDetector, WaveLineParams

W, H = 640, 360
HEIGHT = 1.5  # m
B = 0.12  # m
CAM = CameraModel(fx=500.0, fy=500.0, cx=320.0, cy=180.0, baseline=B, camera_height=HEIGHT)


# ----------------------------------------------------------------------------- scene helpers
def up_vector(roll, pitch):
    """World 'up' in the optical frame (x right, y down, z fwd), written out from the rotation."""
    return np.array([-math.sin(roll) * math.cos(pitch), -math.cos(roll) * math.cos(pitch), math.sin(pitch)])


def sea_disparity(roll=0.0, pitch=0.0, cam=CAM, sky=np.nan):
    """Exact sea-plane disparity: Z of the plane hit = H / (-(up . ray)) for ray (x, y, 1)."""
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    rays = np.stack([(u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, np.ones_like(u)], -1)
    down = -(rays @ up_vector(roll, pitch))  # > 0 below the horizon
    d = cam.fx * cam.baseline * down / cam.camera_height
    d[down <= 0] = sky
    return d.astype(np.float32)


def cut_hole(d, rho, theta, hole_px, u_range):
    """NaN in the band of hole_px px directly above (behind) the line u cos + v sin = rho."""
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    dist = u * math.cos(theta) + v * math.sin(theta) - rho  # < 0 above the line (sin > 0)
    m = (dist < 0) & (dist >= -hole_px) & (u >= u_range[0]) & (u <= u_range[1])
    d[m] = np.nan
    return int(m.sum())


def line_through(u0, v0, theta):
    return u0 * math.cos(theta) + v0 * math.sin(theta), theta


def match(lines, rho, theta, u_range):
    """The detected line closest to the truth, with its angle error (deg) and max endpoint offset."""
    best = None
    for ln in lines:
        dth = abs((ln.theta - theta + math.pi / 2) % math.pi - math.pi / 2)
        off = max(
            abs(ln.u1 * math.cos(theta) + ln.v1 * math.sin(theta) - rho),
            abs(ln.u2 * math.cos(theta) + ln.v2 * math.sin(theta) - rho),
        )
        if best is None or off + 10 * dth < best[1] + 10 * best[2]:
            best = (ln, off, dth)
    assert best is not None, 'no line detected'
    ln, off, dth = best
    return ln, off, math.degrees(dth)


CRESTS = [  # (u0, v0, theta, hole_px, u_range)
    (320.0, 215.0, math.radians(91.5), 6.0, (60.0, 520.0)),
    (300.0, 250.0, math.radians(88.0), 14.0, (40.0, 520.0)),
    (340.0, 310.0, math.radians(90.5), 30.0, (120.0, 540.0)),
]
CLUTTER = (600.0, 240.0, math.radians(45.0), 8.0, (565.0, 635.0))  # 45 deg, off the crest direction


def scene(with_clutter=True):
    d = sea_disparity()
    truth = []
    for u0, v0, th, hp, ur in CRESTS:
        rho, th = line_through(u0, v0, th)
        area = cut_hole(d, rho, th, hp, ur)
        truth.append((rho, th, ur, area))
    if with_clutter:
        u0, v0, th, hp, ur = CLUTTER
        rho, th = line_through(u0, v0, th)
        cut_hole(d, rho, th, hp, ur)
    return d, truth


HORIZON = horizon_from_attitude(0.0, 0.0, CAM)  # (0, cy)


# ----------------------------------------------------------------------------- geometry
@pytest.mark.parametrize(
    'roll,pitch', [(0.0, 0.0), (math.radians(4), math.radians(-6)), (math.radians(-10), math.radians(3))]
)
def test_range_from_horizon_matches_independent_depression(roll, pitch):
    slope, intercept = horizon_from_attitude(roll, pitch, CAM)
    # horizon normal from two rays on the imaged horizon line (independent of the rotation code)
    r1 = np.array([(0 - CAM.cx) / CAM.fx, (intercept - CAM.cy) / CAM.fy, 1.0])
    r2 = np.array([(W - CAM.cx) / CAM.fx, (slope * W + intercept - CAM.cy) / CAM.fy, 1.0])
    n = np.cross(r1, r2)
    n /= np.linalg.norm(n)
    if n[1] > 0:  # 'up' points to smaller v (image y down)
        n = -n
    rng = np.random.default_rng(1)
    u = rng.uniform(0, W, 50)
    v = slope * u + intercept + rng.uniform(3, 170, 50)  # below the horizon
    ray = np.stack([(u - CAM.cx) / CAM.fx, (v - CAM.cy) / CAM.fy, np.ones_like(u)], -1)
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    angle_below = np.arcsin(-(ray @ n))
    expected = HEIGHT / np.tan(angle_below)
    r_est, p_est = attitude_from_horizon(slope, intercept, CAM)
    got, bearing, dep = sea_point(u, v, CAM, r_est, p_est)
    np.testing.assert_allclose(dep, angle_below, atol=1e-9)
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    assert r_est == pytest.approx(roll, abs=1e-12) and p_est == pytest.approx(pitch, abs=1e-12)
    # above the horizon there is no sea range
    r_up, _, _ = sea_point(100.0, slope * 100.0 + intercept - 5.0, CAM, r_est, p_est)
    assert math.isnan(float(r_up))


def test_project_and_back_gives_the_sea_point_and_bearing_to_port():
    roll, pitch = math.radians(5), math.radians(-4)
    x = np.array([5.0, 12.0, 40.0, 20.0])
    y = np.array([0.0, 3.0, -8.0, 6.0])  # + = port (left)
    u, v = project_sea_point(x, y, CAM, roll, pitch)
    assert u[1] < CAM.cx and u[2] > CAM.cx  # port points appear left in the image
    rng, bearing, _ = sea_point(u, v, CAM, roll, pitch)
    np.testing.assert_allclose(rng, np.hypot(x, y), rtol=1e-9)
    np.testing.assert_allclose(bearing, np.arctan2(y, x), atol=1e-9)


def test_range_from_disparity_on_sea_plane():
    d = sea_disparity(pitch=math.radians(-3))
    roll, pitch = 0.0, math.radians(-3)
    u, v = np.array([100.0, 320.0, 600.0]), np.array([200.0, 260.0, 330.0])
    r_d, b_d = range_from_disparity(u, v, d[v.astype(int), u.astype(int)], CAM, roll, pitch)
    r_h, b_h, _ = sea_point(u, v, CAM, roll, pitch)
    np.testing.assert_allclose(r_d, r_h, rtol=1e-5)
    np.testing.assert_allclose(b_d, b_h, atol=1e-6)


# ----------------------------------------------------------------------------- detector
@pytest.mark.parametrize('mode', ['probabilistic', 'standard'])
def test_crest_lines_found_and_clutter_rejected(mode):
    d, truth = scene()
    det = WaveLineDetector(WaveLineParams(hough_mode=mode))
    res = det.detect(d, camera=CAM, horizon=HORIZON, stamp_s=1.0)
    assert res.horizon_used and res.source == wl.SOURCE_DISPARITY
    assert res.stamp_s == 1.0 and res.camera_height == HEIGHT
    assert len(res.lines) == len(CRESTS), [(round(ln.theta, 3), round(ln.rho, 1)) for ln in res.lines]
    for rho, th, ur, _ in truth:
        ln, off, dth = match(res.lines, rho, th, ur)
        assert off <= 3.0 and dth <= 5.0
        assert min(ln.u1, ln.u2) == pytest.approx(ur[0], abs=6) and max(ln.u1, ln.u2) == pytest.approx(ur[1], abs=6)
        assert 0.0 <= ln.theta < math.pi
        assert ln.rho == pytest.approx(ln.u1 * math.cos(ln.theta) + ln.v1 * math.sin(ln.theta), abs=1e-6)
        assert 0.0 < ln.score <= 1.0
    # the 45-degree clutter hole is not a crest
    for ln in res.lines:
        assert abs((ln.theta - CLUTTER[2] + math.pi / 2) % math.pi - math.pi / 2) > math.radians(20)
    assert res.n_rejected_direction >= 1
    assert abs(res.dominant_theta - math.pi / 2) < math.radians(3)


def test_water_beyond_max_range_is_not_searched():
    d, _ = scene(with_clutter=False)
    every = WaveLineDetector().detect(d, camera=CAM, horizon=HORIZON).lines
    ranges = sorted(ln.range for ln in every)
    assert len(ranges) == len(CRESTS)
    limit = 0.5 * (ranges[-1] + ranges[-2])  # between the two farthest crests
    near = WaveLineDetector(WaveLineParams(max_range_m=limit)).detect(d, camera=CAM, horizon=HORIZON).lines
    assert sorted(ln.range for ln in near) == pytest.approx(ranges[:-1], rel=1e-3)
    with pytest.raises(ValueError, match='max_range_m'):
        WaveLineParams(max_range_m=-1.0).validate()


def test_without_direction_filter_the_clutter_line_is_reported():
    d, _ = scene()
    # the clutter hole's edge is 2.9 m long on the sea plane: the length filter is off here so
    # that only the direction filter is under test
    res = WaveLineDetector(WaveLineParams(direction_filter=False, min_crest_length_m=0.0)).detect(
        d, camera=CAM, horizon=HORIZON
    )
    thetas = [ln.theta for ln in res.lines]
    assert any(abs((t - CLUTTER[2] + math.pi / 2) % math.pi - math.pi / 2) < math.radians(5) for t in thetas)


def test_size_classes_follow_hole_area():
    d, truth = scene(with_clutter=False)
    det = WaveLineDetector()
    for k in range(4):  # history of several frames, same scene
        res = det.detect(d, camera=CAM, horizon=HORIZON, stamp_s=0.1 * k)
    got = []
    for rho, th, ur, area in truth:
        ln, _, _ = match(res.lines, rho, th, ur)
        assert ln.occlusion_area == pytest.approx(area, rel=0.02)
        got.append((area, ln.size_class))
    got.sort()
    assert [c for _, c in got] == [wl.SIZE_SMALL, wl.SIZE_MEDIUM, wl.SIZE_LARGE]


def test_crest_range_from_disparity_below_the_line():
    d, truth = scene(with_clutter=False)
    res = WaveLineDetector().detect(d, camera=CAM, horizon=HORIZON)
    for rho, th, ur, _ in truth:
        ln, _, _ = match(res.lines, rho, th, ur)
        assert ln.range_source == wl.RANGE_FROM_DISPARITY
        # truth: the sea plane disparity_read_px (1 px) below the crest line's midpoint (the
        # disparity sampled 2..6 px below the line is extrapolated back up to there)
        um = 0.5 * (ln.u1 + ln.u2)
        vm = (rho - um * math.cos(th)) / math.sin(th) + WaveLineParams().disparity_read_px
        ray = np.array([(um - CAM.cx) / CAM.fx, (vm - CAM.cy) / CAM.fy, 1.0])
        expected = HEIGHT * math.hypot(ray[0], ray[2]) / ray[1]  # level camera
        assert ln.range == pytest.approx(expected, rel=0.02)
        # noise-free map: the std is the matcher's disparity noise propagated, Z^2 sigma_d / (f B)
        sigma_d = WaveLineParams().disparity_std_px
        assert ln.range_std == pytest.approx(ln.range**2 * sigma_d / (CAM.fx * B), rel=0.05)
        assert ln.bearing == pytest.approx(math.atan2(-(um - CAM.cx) / CAM.fx, 1.0), abs=0.02)


def test_no_line_above_horizon_and_tilted_horizon():
    roll, pitch = math.radians(6), math.radians(2)
    # clouds above the horizon are matched (small disparity) and have a hole with a sharp edge
    d = sea_disparity(roll, pitch, sky=0.5)
    slope, intercept = horizon_from_attitude(roll, pitch, CAM)
    v_h = slope * 320 + intercept
    rho_sky, th_sky = line_through(320.0, v_h - 30.0, math.atan2(1.0, -slope))
    cut_hole(d, rho_sky, th_sky, 10.0, (150.0, 500.0))
    th_c = math.atan2(1.0, -slope)  # crest parallel to the tilted horizon
    rho_c, _ = line_through(320.0, v_h + 80.0, th_c)
    cut_hole(d, rho_c, th_c, 12.0, (80.0, 560.0))

    res = WaveLineDetector().detect(d, camera=CAM, horizon=(slope, intercept))
    assert res.horizon_used
    for ln in res.lines:
        for u, v in ((ln.u1, ln.v1), (ln.u2, ln.v2)):
            assert v >= slope * u + intercept
    ln, off, dth = match(res.lines, rho_c, th_c, (80, 560))
    assert off <= 3 and dth <= 5
    assert abs(res.dominant_theta - th_c) < math.radians(2)
    # horizon-based range agrees with the disparity range for a line on the sea plane
    assert ln.range_source == wl.RANGE_FROM_DISPARITY

    # without a horizon, the cloud hole's edge is kept and horizon_used is False
    res2 = WaveLineDetector(WaveLineParams(direction_filter=False)).detect(d, camera=CAM, horizon=None)
    assert not res2.horizon_used
    assert any(0.5 * (ln.v1 + ln.v2) < v_h for ln in res2.lines)


def test_disparity_jump_without_hole_is_a_crest():
    d = sea_disparity()
    rho, th = line_through(320.0, 260.0, math.pi / 2)
    v, u = np.mgrid[0:H, 0:W]
    band = (v < 260) & (v >= 240) & (u >= 100) & (u <= 540)
    d[band] *= 0.5  # water far behind the crest still matched: near-to-far jump going up
    res = WaveLineDetector().detect(d, camera=CAM, horizon=HORIZON)
    ln, off, dth = match(res.lines, rho, th, (100, 540))
    assert off <= 3 and dth <= 5
    assert ln.occlusion_area == 0 and ln.size_class == wl.SIZE_UNKNOWN


def swell_disparity(amp=0.05, wavelength=10.0, phase_m=1.0, cam=CAM):
    """Disparity of a long-crested sea eta = amp cos(2 pi (Z - phase_m) / wavelength), crests
    across the view, under the level camera: row v's ray meets the surface where
    Z (v - cy) / fy = h - eta(Z) (the same for every column); and the crests' ranges and rows."""
    z = np.arange(0.3, 120.0, 0.002)
    eta = amp * np.cos(2 * math.pi * (z - phase_m) / wavelength)
    d = np.full((H, W), np.nan, np.float32)
    for v in range(H):
        t = (v - cam.cy) / cam.fy
        hit = np.flatnonzero(cam.camera_height - t * z <= eta) if t > 0 else []
        if len(hit):
            d[v] = cam.fx * cam.baseline / z[hit[0]]
    crests = phase_m + wavelength * np.arange(0, 12)
    crests = crests[crests > 0]
    return d, crests, cam.cy + cam.fy * (cam.camera_height - amp) / crests


def test_crest_that_hides_nothing_is_found_by_its_elevation_ridge():
    # 10 cm high crests at 11 and 21 m seen from 1.5 m hide nothing: no hole; with the ridge cue
    # on, a line lies on the 11 m crest, with its range from the disparity in front of it
    d, crest_range, crest_row = swell_disparity()
    k = int(np.flatnonzero(np.isclose(crest_range, 11.0))[0])
    th = math.pi / 2

    def on_crest(lines):
        return [
            ln for ln in lines if max(abs(ln.v1 - crest_row[k]), abs(ln.v2 - crest_row[k])) <= 1.5 and ln.length >= 200
        ]

    off = WaveLineDetector().detect(d, camera=CAM, horizon=HORIZON)
    assert not on_crest(off.lines)
    res = WaveLineDetector(WaveLineParams(ridge_prominence_m=0.08)).detect(d, camera=CAM, horizon=HORIZON)
    found = on_crest(res.lines)
    assert found, [(ln.v1, ln.v2, ln.length) for ln in res.lines]
    ln = found[0]
    assert abs((ln.theta - th + math.pi / 2) % math.pi - math.pi / 2) <= math.radians(1.0)
    assert ln.range_source == wl.RANGE_FROM_DISPARITY
    assert ln.range == pytest.approx(11.0, abs=0.6)
    assert ln.occlusion_area == 0
    # and only crests: every line within 40 m lies on one (farther, crests are < 4 px apart)
    near = [ln for ln in res.lines if ln.range < 40.0]
    assert len(near) >= 3  # measured: the crests at 11, 21 and 31 m
    for ln in near:
        vm = 0.5 * (ln.v1 + ln.v2)
        assert np.abs(crest_row - vm).min() <= 1.0, (vm, crest_row)


def test_lines_carry_their_crest_height_and_low_crests_can_be_dropped():
    # 30 cm high, 14 m long waves seen from 1.5 m: the crests at 16 and 30 m give lines whose
    # height, read against the trough in front, is near the truth
    d, crest_range, _ = swell_disparity(amp=0.15, wavelength=14.0, phase_m=2.0)
    res = WaveLineDetector().detect(d, camera=CAM, horizon=HORIZON)
    near = [ln for ln in res.lines if ln.range < 35.0]
    assert len(near) == 2, [(ln.range, ln.crest_height) for ln in res.lines]
    for ln in near:
        assert 0.2 <= ln.crest_height <= 0.32, (ln.range, ln.crest_height)
    # far beyond, the trough in front is hidden or too few rows away: unknown, not zero
    far = [ln.crest_height for ln in res.lines if ln.range > 60.0]
    assert far and not any(math.isfinite(h) for h in far), far
    # the 44 m crest: where its trough is only partly in view, the height is a lower bound
    mid = [ln.crest_height for ln in res.lines if 40.0 < ln.range <= 60.0]
    assert mid and all(not h > 0.32 for h in mid), mid
    kept = WaveLineDetector(WaveLineParams(min_crest_height_m=0.15)).detect(d, camera=CAM, horizon=HORIZON)
    assert len([ln for ln in kept.lines if ln.range < 35.0]) == 2
    cut = WaveLineDetector(WaveLineParams(min_crest_height_m=0.35)).detect(d, camera=CAM, horizon=HORIZON)
    assert not [ln for ln in cut.lines if ln.range < 35.0]
    # lines of unknown height are kept
    unknown = [ln.range for ln in res.lines if not math.isfinite(ln.crest_height)]
    assert unknown and [ln.range for ln in cut.lines if not math.isfinite(ln.crest_height)] == unknown


def test_confidence_and_grey_sources():
    d, truth = scene(with_clutter=False)
    conf = np.where(np.isfinite(d), 0.9, 0.05).astype(np.float32)
    conf += np.random.default_rng(0).normal(0, 0.02, conf.shape).astype(np.float32)
    res = WaveLineDetector(WaveLineParams(source='confidence')).detect(conf, camera=CAM, horizon=HORIZON, disparity=d)
    assert res.source == wl.SOURCE_CONFIDENCE
    for rho, th, ur, _area in truth:
        ln, off, dth = match(res.lines, rho, th, ur)
        assert off <= 3 and dth <= 5 and ln.occlusion_area > 0
    # grey image: bright crest faces over darker water (crest band 5 px high below each line)
    grey = np.full((H, W), 90, np.uint8)
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    for rho, th, ur, _ in truth:
        dist = u * math.cos(th) + v * math.sin(th) - rho
        grey[(dist >= 0) & (dist < 5) & (u >= ur[0]) & (u <= ur[1])] = 200
    grey[:180] = 230  # sky
    res = WaveLineDetector(WaveLineParams(source='rgb')).detect(np.dstack([grey] * 3), camera=CAM, horizon=HORIZON)
    assert res.source == wl.SOURCE_RGB
    for rho, th, ur, _ in truth:
        ln, off, dth = match(res.lines, rho, th, ur)
        assert off <= 3 and dth <= 5
        assert ln.range_source == wl.RANGE_FROM_HORIZON
        um, vm = 0.5 * (ln.u1 + ln.u2), 0.5 * (ln.v1 + ln.v2)
        ray = np.array([(um - CAM.cx) / CAM.fx, (vm - CAM.cy) / CAM.fy, 1.0])
        angle = math.atan2(ray[1], math.hypot(ray[0], ray[2]))  # level camera: below horizon
        assert ln.range == pytest.approx(HEIGHT / math.tan(angle), rel=1e-6)


def test_unmatched_far_field_under_the_horizon():
    d = sea_disparity()
    d[180:196] = np.nan  # far water the matcher could not match, from the horizon down to v = 196
    rho, th = line_through(320.0, 260.0, math.pi / 2)
    cut_hole(d, rho, th, 12.0, (80.0, 560.0))
    keep = WaveLineDetector().detect(d, camera=CAM, horizon=HORIZON).lines
    drop = (
        WaveLineDetector(WaveLineParams(drop_holes_touching_horizon=True)).detect(d, camera=CAM, horizon=HORIZON).lines
    )
    assert len(drop) == 1 and match(drop, rho, th, (80, 560))[1] <= 3
    # by default the far-field boundary is kept as a (far) line as well: lines there are cheap
    # to reject downstream by range, crests whose shadows join the far field are not lost
    assert len(keep) == 2 and any(abs(0.5 * (ln.v1 + ln.v2) - 195.5) < 2 for ln in keep)


def test_horizon_range_uses_heave():
    grey = np.full((H, W), 90, np.uint8)
    grey[250:256, 100:540] = 200  # one bright crest face, top edge at v = 250
    grey[:180] = 230
    det = WaveLineDetector(WaveLineParams(source='rgb'))
    r0 = det.detect(grey, camera=CAM, horizon=HORIZON).lines
    r1 = det.detect(grey, camera=CAM, horizon=HORIZON, heave=0.3)
    assert r1.camera_height == pytest.approx(HEIGHT + 0.3)
    top0 = min(r0, key=lambda ln: ln.v1)
    top1 = min(r1.lines, key=lambda ln: ln.v1)
    assert top1.range == pytest.approx(top0.range * (HEIGHT + 0.3) / HEIGHT, rel=1e-9)


def test_dominant_direction_follows_slow_rotation():
    det = WaveLineDetector(WaveLineParams(direction_gain=0.5))
    for k in range(12):
        th = math.radians(90 + 1.0 * k)  # crests slowly turn by 1 deg per frame
        d = sea_disparity()
        rho, th = line_through(320.0, 260.0, th)
        cut_hole(d, rho, th, 15.0, (160.0, 480.0))
        res = det.detect(d, camera=CAM, horizon=HORIZON)
        assert len(res.lines) == 1
    assert abs(res.dominant_theta - th) < math.radians(3)


def test_bad_input_raises_value_error():
    det = WaveLineDetector()
    with pytest.raises(ValueError, match='image'):
        det.detect(np.zeros((10, 10, 3), np.float32), camera=CAM)
    with pytest.raises(ValueError, match='mask'):
        det.detect(np.zeros((10, 10), np.float32), np.ones((5, 5), bool), camera=CAM)
    with pytest.raises(ValueError, match='camera'):
        det.detect(np.zeros((10, 10), np.float32), camera=None)
    with pytest.raises(ValueError, match='camera_height'):
        CameraModel(500, 500, 320, 180, 0.12, -1.0)
    with pytest.raises(ValueError, match='hough_mode'):
        WaveLineDetector(WaveLineParams(hough_mode='fast'))
    with pytest.raises(ValueError, match='horizon'):
        det.detect(np.zeros((10, 10), np.float32), camera=CAM, horizon=(float('nan'), 3.0))


def test_benchmark_returns_numbers():
    out = lines_benchmark(n_frames=3)
    assert out['detector_ms'] > 0 and out['tracker_ms'] > 0 and out['lines_per_frame'] >= 2


def test_the_detector_camera_from_the_pair_projections():
    """CameraInfo.p of both cameras: the pinhole of the first, the disparity axis from where the second sits."""
    from wave_perception.stereo.matcher import rectified_camera_pair

    for vertical, axis in ((False, 'u'), (True, 'v')):
        first, second = rectified_camera_pair(500.0, 510.0, 320.0, 180.0, 0.12, 640, 360, vertical=vertical)
        cam = wl.camera_from_projections(first.P.ravel(), second.P.ravel(), 0.12, 0.8, 0.01, -0.1)
        assert (cam.fx, cam.fy, cam.cx, cam.cy) == (500.0, 510.0, 320.0, 180.0)
        assert cam.disparity_axis == axis and cam.baseline == 0.12 and cam.camera_height == 0.8
        assert (cam.nominal_roll, cam.nominal_pitch) == (0.01, -0.1)
    assert wl.camera_from_projections(first.P.ravel(), None, -0.12, 0.8).disparity_axis == 'u'
    with pytest.raises(ValueError, match='swap the cameras'):
        wl.camera_from_projections(second.P.ravel(), first.P.ravel(), 0.12, 0.8)
