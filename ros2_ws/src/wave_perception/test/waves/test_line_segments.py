"""Compiled segment stages of the wave-line detector on point sets with known lines."""

import math

import numpy as np
import pytest

from wave_perception.waves import line_segments as ls


def _points(*runs):
    """Edge pixels (u, v) of lines v = v0 + slope * (u - u0) for u in [u0, u1), sorted by v."""
    pts = []
    for u0, u1, v0, slope in runs:
        u = np.arange(u0, u1, dtype=float)
        pts.append(np.stack([u, np.round(v0 + slope * (u - u0))], 1))
    pts = np.concatenate(pts)
    return np.ascontiguousarray(pts[np.lexsort((pts[:, 0], pts[:, 1]))])


MERGE = dict(band=2.0, max_gap=16.0, min_length=30.0, merge_theta=math.radians(4.0), merge_rho=4.0, merge_gap=40.0)


def _run(pts, raw):
    return ls.segments_from_probabilistic(pts, np.asarray(raw, float), *MERGE.values())


def test_fit_keeps_the_longest_gap_limited_run():
    pts = _points((0, 100, 50, 0.0), (130, 160, 50, 0.0))  # 30 px gap > max_gap 16
    ok, row, idx = ls._fit(pts, np.arange(len(pts)), 16.0, 30.0, False, 0.0, 0.0)
    assert ok
    assert row[ls.P0U] == 0.0 and row[ls.P1U] == 99.0
    assert row[ls.P0V] == row[ls.P1V] == 50.0
    assert idx.size == 100 and np.all(np.diff(idx) > 0)
    assert row[ls.COVERAGE] == 1.0
    # with an anchor the run nearest to it wins
    ok, row, _ = ls._fit(pts, np.arange(len(pts)), 16.0, 20.0, True, 150.0, 50.0)
    assert ok and row[ls.P0U] == 130.0 and row[ls.P1U] == 159.0
    # too short a run is refused
    ok, _, _ = ls._fit(pts, np.arange(len(pts)), 16.0, 120.0, False, 0.0, 0.0)
    assert not ok


def test_broken_crest_is_merged_across_a_hidden_stretch():
    # a crest at v = 80 hidden over 30 px (bridged: < merge_gap 40) and an unrelated line 20 px below
    pts = _points((10, 200, 80, 0.0), (230, 400, 80, 0.0), (50, 300, 100, 0.0))
    raw = [(10, 80, 120, 80), (100, 80, 199, 80), (240, 80, 390, 80), (60, 100, 290, 100)]
    rows = _run(pts, raw)
    assert rows.shape[0] == 2
    crest = rows[np.argmin(np.abs(rows[:, ls.P0V] - 80))]
    assert crest[ls.P0U] == 10.0 and crest[ls.P1U] == 399.0
    assert abs(crest[ls.ANGLE]) < 1e-12
    # 360 px supported on a 389 px line (coverage counts 1 px bins over length + 1)
    assert math.isclose(crest[ls.COVERAGE], 360 / 390, rel_tol=1e-12)
    other = rows[np.argmin(np.abs(rows[:, ls.P0V] - 100))]
    assert other[ls.P0U] == 50.0 and other[ls.P1U] == 299.0


def test_lines_too_far_apart_in_angle_or_offset_stay_apart():
    # same place, 10 deg apart: not merged (merge_theta 4 deg)
    pts = _points((0, 150, 60, 0.0), (200, 350, 60, math.tan(math.radians(10))))
    rows = _run(pts, [(0, 60, 149, 60), (200, 60, 349, 60 + 149 * math.tan(math.radians(10)))])
    assert rows.shape[0] == 2
    # parallel, 6 px apart (merge_rho 4 px): not merged
    pts = _points((0, 150, 60, 0.0), (160, 300, 66, 0.0))
    rows = _run(pts, [(0, 60, 149, 60), (160, 66, 299, 66)])
    assert rows.shape[0] == 2


def test_short_hough_segment_grows_over_its_edge_run():
    pts = _points((20, 500, 150, 0.05))
    rows = _run(pts, [(200, 159, 260, 162)])  # a 60 px piece of a 480 px edge
    assert rows.shape[0] == 1
    # the ends of the rounded (stair-step) pixels, projected onto the fitted line
    assert abs(rows[0, ls.P0U] - 20.0) < 0.5 and abs(rows[0, ls.P1U] - 499.0) < 0.5
    assert math.isclose(math.tan(rows[0, ls.ANGLE]), 0.05, rel_tol=0.02)


def test_standard_hough_lines_take_unused_pixels_once():
    pts = _points((0, 300, 40, 0.0))
    # the same line twice (as two accumulator peaks): the second finds its pixels used; merging
    # is off (no perpendicular offset is <= -1 px), so only the used-pixel rule leaves one row
    raw = np.array([(40.0, math.pi / 2), (40.5, math.pi / 2)])
    no_merge = {**MERGE, 'merge_rho': -1.0}
    rows = ls.segments_from_standard(pts, raw, 0.0, *no_merge.values())
    assert rows.shape[0] == 1
    assert rows[0, ls.P0U] == 0.0 and rows[0, ls.P1U] == 299.0
    # two different lines both get their pixels
    pts2 = _points((0, 300, 40, 0.0), (0, 300, 80, 0.0))
    raw2 = np.array([(40.0, math.pi / 2), (80.0, math.pi / 2)])
    assert ls.segments_from_standard(pts2, raw2, 0.0, *no_merge.values()).shape[0] == 2


def test_union_of_sorted_indices():
    a = np.array([1, 3, 5, 9], np.int64)
    b = np.array([0, 3, 4, 9, 12], np.int64)
    assert ls._union(a, b).tolist() == [0, 1, 3, 4, 5, 9, 12]
    assert ls._union(a, np.empty(0, np.int64)).tolist() == a.tolist()


def test_no_segment_from_too_few_points():
    pts = _points((0, 20, 10, 0.0))  # 20 px < min_length 30
    assert _run(pts, [(0, 10, 19, 10)]).shape == (0, ls.SEG_FIELDS)


def test_sorted_positions_equal_a_sort():
    rng = np.random.default_rng(1)
    for n in (1, 2, 7, 300, 1300):
        for scale in (1e-3, 1.0, 50.0, 1e4):  # within one bucket ... sparser than the buckets
            t = rng.normal(0.0, scale, n) * rng.random(n)
            assert np.array_equal(ls._sorted_positions(t), np.sort(t))
    t = np.repeat(np.arange(10.0), 3)[::-1].copy()  # ties, reversed
    assert np.array_equal(ls._sorted_positions(t), np.sort(t))


def test_disparity_at_line_reads_the_plane_under_the_line():
    # sea-plane disparity d = 0.2 (v - 100) + 0.01 u, a few wild pixels and a hole
    v, u = np.mgrid[0:200, 0:300].astype(np.float32)
    d = (0.2 * (v - 100) + 0.01 * u).astype(np.float32)
    d[d <= 0] = np.nan
    d[152:154, 100:110] = 30.0  # outliers in the sampled band
    d[150:158, 200:230] = np.nan  # a hole in it
    ok, d_mid, res_std = ls.disparity_at_line(d, 50.0, 148.0, 250.0, 148.0, 2.0, 6.0, 5, 0.0)
    assert ok
    assert abs(d_mid - (0.2 * 48 + 0.01 * 150)) < 1e-4  # extrapolated onto the line, outliers out
    assert res_std < 1e-4
    # read 1 px below the line: the plane's disparity there
    ok, d_below, _ = ls.disparity_at_line(d, 50.0, 148.0, 250.0, 148.0, 2.0, 6.0, 5, 1.0)
    assert ok and abs(d_below - (0.2 * 49 + 0.01 * 150)) < 1e-4
    # nothing valid below the line: no disparity
    d[140:170] = np.nan
    assert not ls.disparity_at_line(d, 50.0, 148.0, 250.0, 148.0, 2.0, 6.0, 5, 0.0)[0]


def test_disparity_edges_under_holes_and_at_jumps():
    VH0 = np.full(60, -100.0)
    d = np.full((40, 60), 5.0, np.float32)
    valid = np.ones(d.shape, bool)
    valid[10:15, 5:20] = False  # a hole: its lower boundary is row 15
    d[25:, 30:50] = 6.0  # a 1 px step up at row 25 (near crest below, far water above)
    labels = np.zeros(d.shape, np.int32)
    labels[10:15, 5:20] = 1
    below = np.ones(d.shape, bool)
    edges = ls.disparity_edges(d, valid, labels, np.array([False, True]), below, 0.2, 0.08, VH0, False)
    assert set(zip(*np.nonzero(edges))) == {(15, u) for u in range(5, 20)} | {(25, u) for u in range(30, 50)}
    # a hole that does not qualify, a step below the thresholds, or above the horizon: no edge
    assert not ls.disparity_edges(d, valid, labels, np.array([False, False]), below, 2.0, 0.08, VH0, False).any()
    below[:30] = False
    assert not ls.disparity_edges(d, valid, labels, np.array([False, True]), below, 0.2, 0.08, VH0, False).any()


def test_disparity_jumps_over_the_sea_gradient():
    # a flat sea seen from 0.5 m (horizon at row 0): d = 0.24 px per row below the horizon; beyond
    # 3 px (17.6 m for f 440 px, B 0.12 m) that growth alone passes jump_rel 0.08 x d, and every
    # row there is a "jump". Measured over the sea's own growth, only the crest's 2 px step is.
    rows = np.arange(80, dtype=np.float32)
    d = np.repeat((0.24 * rows)[:, None], 60, axis=1).astype(np.float32)
    d[50:, 20:40] += 2.0  # a crest at row 50 in front of farther water
    valid = d > 0
    labels = np.zeros(d.shape, np.int32)
    below = np.ones(d.shape, bool)
    vh = np.zeros(60)
    plain = ls.disparity_edges(d, valid, labels, np.array([False]), below, 0.2, 0.08, vh, False)
    assert plain[2:12].all()  # d < 3 px: all of the far field
    over = ls.disparity_edges(d, valid, labels, np.array([False]), below, 0.2, 0.08, vh, True)
    assert set(zip(*np.nonzero(over))) == {(50, u) for u in range(20, 40)}


def test_hole_area_behind_is_the_hole_most_of_the_line_hides():
    labels = np.zeros((60, 100), np.int32)
    labels[30:40, 10:70] = 1  # behind most of the line (rows 37-39 are sampled: 1-3 px above 40)
    labels[30:40, 70:90] = 2  # behind the rest
    areas = np.array([0.0, 600.0, 200.0])
    ok = np.array([False, True, True])
    assert ls.hole_area_behind(labels, areas, ok, 10.0, 40.0, 89.0, 40.0) == 600.0
    ok[1] = False  # hole 1 does not qualify: the other one is reported
    assert ls.hole_area_behind(labels, areas, ok, 10.0, 40.0, 89.0, 40.0) == 200.0
    # nothing behind a line lower down
    assert ls.hole_area_behind(labels, areas, ok, 10.0, 50.0, 89.0, 50.0) == 0.0


def test_disparity_at_line_on_a_slightly_sloped_line_over_one_valid_row():
    # one valid row; the line slopes by 1.5 px over its length, so the sampled rows differ only
    # by rounding: no slope along v may be fitted from them
    # (fitting one from the rounding moved the answer by up to 0.19 px on these 8 noise draws;
    # without a v slope it stays within 0.022 px)
    for seed in range(8):
        d = np.full((200, 300), np.nan, np.float32)
        d[150:152] = 4.3
        d[150:152] += np.random.default_rng(seed).normal(0.0, 0.05, (2, 300)).astype(np.float32)
        ok, d_mid, _ = ls.disparity_at_line(d, 50.0, 148.0, 250.0, 149.4, 2.0, 6.0, 5, 0.0)
        assert ok
        assert abs(d_mid - 4.3) < 0.04


def test_disparity_at_line_from_a_single_valid_row_is_not_extrapolated():
    # only the row 2 px below the line is valid (the others masked): its disparity, with no
    # slope along v (a least-squares minimum-norm solution put 0.69 px here for 4.3 px samples)
    d = np.full((200, 300), np.nan, np.float32)
    d[150] = 4.3 + 0.001 * np.arange(300)
    ok, d_mid, res_std = ls.disparity_at_line(d, 50.0, 148.0, 250.0, 148.0, 2.0, 6.0, 5, 0.0)
    assert ok
    assert abs(d_mid - (4.3 + 0.001 * 150)) < 1e-4
    assert res_std < 1e-4


def test_affine_fit_matches_least_squares():
    rng = np.random.default_rng(0)
    for _ in range(100):
        k = int(rng.integers(6, 48))
        a = np.ones((k, 3))
        a[:, 1] = rng.integers(-100, 100, k) + 0.3
        a[:, 2] = rng.integers(-3, 4, k) + 0.5
        y = rng.normal(5.0, 1.0, k)
        use = rng.random(k) > 0.2
        if use.sum() < 4 or np.ptp(a[use, 2]) == 0:
            continue
        ref = np.linalg.lstsq(a[use], y[use], rcond=None)[0]
        assert np.allclose(ls._affine_fit(a, y, use), ref, rtol=1e-9, atol=1e-9)


def _swell_disparity(
    h=0.5, amp=0.1, wavelength=8.0, phase_m=0.0, f=440.0, baseline=0.12, rows=200, cols=64, horizon=10.0
):
    """Disparity (px) of a long-crested sinusoidal sea eta = amp cos(2 pi (x - phase_m) / wavelength)
    seen by a level camera h m up (horizon at row ``horizon``, every column alike), by marching
    each row's ray; and the rows of the crests the rays touch (px, sub-pixel)."""
    k = 2 * math.pi / wavelength
    d = np.zeros((rows, cols), np.float32)
    x = np.arange(0.05, 80.0, 0.002)
    eta = amp * np.cos(k * (x - phase_m))
    for v in range(rows):
        t = (v - horizon) / f  # tan of the depression
        if t <= 0:
            continue
        hit = np.flatnonzero(h - t * x <= eta)
        if hit.size:
            d[v] = f * baseline / x[hit[0]]  # level camera: depth = horizontal distance
    crests = phase_m + wavelength * np.arange(0, 20)
    crests = crests[crests > 0]
    rows_of = horizon + f * (h - amp) / crests
    return d, rows_of, crests


def test_elevation_ridges_mark_crests_that_hide_nothing():
    # 10 cm high, 10 m long waves under a camera 0.5 m up hide no water within 20 m (their
    # steepest slope, 0.031, is below every ray's): no hole for the occlusion cue; the ridge cue
    # marks the rows of the crests at 6 and 16 m, not the one at 1 m (no trough in front of it in
    # view), and nothing else
    d, crest_rows, crest_x = _swell_disparity(amp=0.05, wavelength=10.0, phase_m=6.0, rows=260)
    valid = d > 0
    below = np.ones(d.shape, bool)
    below[:12] = False
    vh = np.full(d.shape[1], 10.0)
    r = ls.elevation_ridges(d, valid, below, vh, 0.12, 0.08, 2, 3)
    found = np.flatnonzero(r[:, 32])
    near = crest_rows[crest_x <= 16.0]
    assert np.all(np.min(np.abs(found[:, None] - crest_rows[None, :]), axis=1) <= 1.0), (found, crest_rows)
    assert np.all(np.min(np.abs(near[:, None] - found[None, :]), axis=1) <= 1.0), (found, near)
    assert np.all(r.sum(axis=1)[found] == d.shape[1])  # the whole row: the crest runs across
    assert r.sum() == found.size * d.shape[1]
    # with the crest at 1 m in view too, its trough in front is not: it stays unmarked
    d1, rows1, x1 = _swell_disparity(amp=0.05, wavelength=10.0, phase_m=1.0, rows=260)
    r1 = ls.elevation_ridges(d1, d1 > 0, below, vh, 0.12, 0.08, 2, 3)
    assert x1[0] == 1.0 and rows1[0] < 250 and not r1[int(rows1[0]) - 20 :, 32].any()
    assert np.abs(np.flatnonzero(r1[:, 32]) - rows1[1]).min() <= 1.0  # the 11 m crest


def test_elevation_ridges_need_the_prominence_on_both_sides():
    d, crest_rows, crest_x = _swell_disparity(amp=0.02)  # 4 cm waves
    valid = d > 0
    below = np.ones(d.shape, bool)
    vh = np.full(d.shape[1], 10.0)
    assert not ls.elevation_ridges(d, valid, below, vh, 0.12, 0.08, 2, 3).any()
    assert ls.elevation_ridges(d, valid, below, vh, 0.12, 0.02, 2, 3).any()
    # matcher noise of 0.05 px on a flat sea makes no ridge at 8 cm
    rng = np.random.default_rng(1)
    flat = np.zeros((200, 64), np.float32)
    rows = np.arange(12, 200)
    flat[12:] = (440.0 * 0.12 / (0.5 * 440.0 / (rows - 10.0)))[:, None]
    flat += rng.normal(0, 0.05, flat.shape).astype(np.float32) * (flat > 0)
    assert not ls.elevation_ridges(flat, flat > 0, below, vh, 0.12, 0.08, 4, 3).any()
    # a hole longer than max_gap_px rows between the trough and the crest breaks the profile
    d2 = d.copy()
    r_full = ls.elevation_ridges(d, valid, below, vh, 0.12, 0.02, 2, 3)
    v_c = np.flatnonzero(r_full[:, 32])[-1]  # the nearest crest
    d2[v_c + 1 : v_c + 9] = 0.0
    r2 = ls.elevation_ridges(d2, d2 > 0, below, vh, 0.12, 0.02, 2, 3)
    assert r2[: v_c + 1, 32].sum() < r_full[: v_c + 1, 32].sum()


def test_crest_height_from_the_disparity_in_front_of_the_crest():
    # ray-marched long-crested swell under a level camera 0.5 m up: a crest line read against the
    # trough half a wavelength in front gives the trough-to-crest height (2 amp)
    from wave_perception.geometry.sea_plane import camera_rotation

    rot = camera_rotation(0.0, 0.0)
    f, fb = 440.0, 440.0 * 0.12

    def height(d, row, line_range, window):
        v = math.ceil(row - 0.5) - 0.5  # the boundary above the crest top's first row
        return ls.crest_height(d, 0.0, v, 63.0, v, rot, f, f, 32.0, 10.0, fb, 0.5, line_range, window, 96, 3)

    for amp in (0.1, 0.05):
        d, rows, xs = _swell_disparity(amp=amp, wavelength=14.0, phase_m=4.0, rows=260)
        k = int(np.flatnonzero(np.isclose(xs, 18.0))[0])
        ok, hgt = height(d, rows[k], 18.0, 7.0)
        assert ok and hgt == pytest.approx(2 * amp, abs=0.01), (amp, hgt)
        # the crest at 4 m has its trough behind the camera: only part of the face is in view
        ok, hgt = height(d, rows[0], 4.0, 7.0)
        assert ok and hgt < 0.7 * 2 * amp
    # a flat sea with 0.05 px matcher noise: a few mm at most
    rng = np.random.default_rng(0)
    v = np.arange(260)[:, None] - 10.0
    flat = np.where(v > 0, 0.12 * f / 0.5 / f * v, 0.0) + rng.normal(0.0, 0.05, (260, 64))
    flat = np.where(v > 0, flat, np.nan).astype(np.float32)
    for r in (5.0, 10.0, 20.0):
        ok, hgt = height(flat, 10.0 + f * 0.5 / r, r, 7.0)
        assert ok and hgt < 0.01, (r, hgt)
    # nothing valid in front (all invalid below the line): unknown
    hole = flat.copy()
    hole[60:] = np.nan
    assert not height(hole, 60.0, 4.5, 7.0)[0]
