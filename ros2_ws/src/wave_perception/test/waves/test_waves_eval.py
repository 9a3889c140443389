"""Matching and metrics of wave_perception.waves.eval on synthetic inputs with known answers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wave_perception.geometry.sea_plane import CameraModel, horizon_from_attitude, project_sea_point
from wave_perception.waves.eval import (
    Crest,
    EvalParams,
    LineScores,
    Segment,
    Track,
    TrackScores,
    Wave,
    associate,
    count_id_switches,
    cv_floor,
    evaluate,
    frame_camera_height,
    is_match,
    line_match,
    main,
    median_ci_by_cluster,
    sea_ranges,
    tti_bins,
)

REPO = Path(__file__).resolve().parents[5]


def _crests() -> list[Crest]:
    # three near crests (in range) and one far one, roughly horizontal, as in a low sea camera
    return [
        Crest(Segment(40.0, 250.0, 400.0, 254.0), 6.0, 1, True),
        Crest(Segment(100.0, 200.0, 600.0, 203.0), 11.0, 2, True),
        Crest(Segment(300.0, 172.0, 500.0, 171.0), 18.0, -1, False),
        Crest(Segment(50.0, 150.0, 350.0, 150.5), 35.0, -1, False),
    ]


def _shift(seg: Segment, dn: float, ds: float = 0.0) -> Segment:
    """seg moved by dn px along its (downward) normal and ds px along itself."""
    t = np.array([seg.u2 - seg.u1, seg.v2 - seg.v1]) / seg.length
    n = np.array([-t[1], t[0]])
    n = n if n[1] > 0 else -n
    d = dn * n + ds * t
    return Segment(seg.u1 + d[0], seg.v1 + d[1], seg.u2 + d[0], seg.v2 + d[1])


def _rotate(seg: Segment, deg: float) -> Segment:
    cu, cv = 0.5 * (seg.u1 + seg.u2), 0.5 * (seg.v1 + seg.v2)
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    pts = [
        (c * (u - cu) - s * (v - cv) + cu, s * (u - cu) + c * (v - cv) + cv)
        for u, v in ((seg.u1, seg.v1), (seg.u2, seg.v2))
    ]
    return Segment(pts[0][0], pts[0][1], pts[1][0], pts[1][1])


# ------------------------------------------------------------------ line matching
def test_line_match_known_values():
    truth = Segment(0.0, 100.0, 200.0, 100.0)
    d, a, ov = line_match(Segment(50.0, 102.0, 150.0, 102.0), truth)
    assert (d, a, ov) == pytest.approx((2.0, 0.0, 1.0))
    # half outside the truth: overlap 50 of the 100 px detection, distance over the overlap only
    d, a, ov = line_match(Segment(150.0, 101.0, 250.0, 101.0), truth)
    assert ov == pytest.approx(0.5) and d == pytest.approx(1.0)
    # a tilted detection: endpoints 0 and 4 px off the line -> mean 2 px; angle atan(4/100)
    d, a, ov = line_match(Segment(50.0, 100.0, 150.0, 104.0), truth)
    assert d == pytest.approx(2.0, abs=0.01) and a == pytest.approx(math.degrees(math.atan(0.04)), abs=1e-6)
    # direction of either segment does not matter
    assert line_match(Segment(150.0, 104.0, 50.0, 100.0), Segment(200.0, 100.0, 0.0, 100.0))[0] == pytest.approx(
        2.0, abs=0.01
    )
    # no overlap along the line
    assert line_match(Segment(300.0, 100.0, 400.0, 100.0), truth)[2] == 0.0


def test_shift_and_rotation_thresholds():
    p = EvalParams()
    truth = _crests()[1].seg
    assert is_match(_shift(truth, 2.0), truth, p)[0]
    assert is_match(_shift(truth, -2.9), truth, p)[0]
    assert not is_match(_shift(truth, 5.0), truth, p)[0]
    assert not is_match(_shift(truth, -5.0), truth, p)[0]
    # a short detection rotated 4 deg stays within 3 px; 6 deg fails the angle test
    short = Segment(300.0, 201.8, 340.0, 202.0)
    assert is_match(_rotate(short, 4.0), truth, p)[0]
    assert not is_match(_rotate(short, 6.0), truth, p)[0]
    # sliding along the crest: 60 % overlap matches, 30 % does not
    assert is_match(_shift(truth, 0.0, 0.4 * truth.length), truth, p)[0]
    assert not is_match(_shift(truth, 0.0, 0.7 * truth.length), truth, p)[0]


def test_perfect_detector_scores_one():
    crests = _crests()
    sc = LineScores(EvalParams())
    for _ in range(3):
        dets = [c.seg for c in crests]
        sc.add(dets, crests, detection_ranges=[c.range for c in crests], detection_sea_ranges=[c.range for c in crests])
    assert sc.precision == 1.0 and sc.recall == 1.0
    s = sc.summary()
    assert s['n_truth_crests'] == 9  # the 35 m crest is beyond the 20 m effective range
    assert s['n_true_positive'] == 9 and s['n_ignored'] == 3 and s['n_false_positive'] == 0
    assert s['range_rel_error_median'] == 0.0
    assert s['recall_by_range'] == {'5-10': 1.0, '10-15': 1.0, '15-20': 1.0}


def test_lines_shifted_by_5px_are_not_matches():
    crests = _crests()
    sc = LineScores(EvalParams())
    dets = [_shift(c.seg, 5.0) for c in crests]
    sc.add(dets, crests, detection_sea_ranges=[c.range for c in crests])
    # every near detection is a false positive, the far one is outside the range and ignored
    assert sc.precision == 0.0 and sc.recall == 0.0
    assert sc.fp == 3 and sc.ignored == 1


def test_partial_detector_precision_recall_and_range_error():
    crests = _crests()
    sc = LineScores(EvalParams(max_range_m=20.0))
    dets = [_shift(crests[0].seg, 1.0), crests[1].seg, Segment(10.0, 300.0, 200.0, 330.0)]
    sc.add(dets, crests, detection_ranges=[6.6, 10.0, 3.0], detection_sea_ranges=[6.0, 11.0, 3.0])
    assert sc.precision == pytest.approx(2 / 3) and sc.recall == pytest.approx(2 / 3)
    errs = sorted(sc.range_rel_errors)
    assert errs == pytest.approx([-1 / 11, 0.1])
    # an unmatched line beyond the effective range is not counted against the detector
    sc2 = LineScores(EvalParams())
    sc2.add([Segment(10.0, 140.0, 200.0, 141.0)], crests, detection_sea_ranges=[45.0])
    assert sc2.fp == 0 and sc2.ignored == 1 and sc2.precision is None


# ------------------------------------------------------------------ tracks
def test_id_switch_counting():
    assert count_id_switches({}) == 0
    assert count_id_switches({7: [3, 3, 3]}) == 0
    assert count_id_switches({7: [3, 3, 4, 4, 3], 8: [5, 6]}) == 3
    # through the scorer: a truth wave followed by track 1, then (after a re-birth) by track 2
    sc = TrackScores(EvalParams())
    for k in range(10):
        t = 0.1 * k
        w = Wave(11, 10.0 - 4.0 * t, 4.0, (10.0 - 4.0 * t) / 4.0)
        tid = 1 if k < 5 else 2
        sc.add([Track(tid, True, w.range, 0.0, 4.0, w.range / 4.0)], [w])
    assert sc.summary()['id_switches'] == 1


def test_association_gate_bearing_and_confirmation():
    p = EvalParams()
    waves = [Wave(1, 10.0, 4.0, 2.5), Wave(2, 20.0, 4.0, 5.0)]
    # off-axis crest at 0.3 rad: 10.46 m away along the line of sight, 10.0 m along the heading
    off_axis = Track(5, True, 10.0 / math.cos(0.3), 0.3, 4.0, 2.5)
    far = Track(6, True, 25.0, 0.0, 4.0, 6.0)  # 5 m from wave 2: outside its 2 m gate
    tentative = Track(7, False, 20.0, 0.0, 4.0, 5.0)
    pairs = associate([off_axis, far, tentative], waves, p)
    assert [(t.id, w.id) for t, w in pairs] == [(5, 1)]
    # one-to-one: two tracks on one wave -> the nearer one wins
    pairs = associate([Track(1, True, 10.5, 0.0, 4, 2), Track(2, True, 10.1, 0.0, 4, 2)], waves[:1], p)
    assert [t.id for t, _ in pairs] == [2]


def test_tti_binning():
    truth = [0.7, 1.1, 2.0, 2.2, 2.3, 4.9, 7.0]
    err = [0.5, 0.1, 0.2, 0.4, 9.0, 1.0, 3.0]
    b = tti_bins(truth, err, half_width=0.25)
    assert b['1'] == (0.1, 0.1, 1)  # 0.7 is 0.3 s from 1 s: outside
    assert b['2'][2] == 2 and b['2'][0] == pytest.approx(0.3)  # 2.0, 2.2 in; 2.3 out
    assert b['5'] == (1.0, 1.0, 1)
    assert b['3'] == (None, None, 0) and b['10'] == (None, None, 0)
    with pytest.raises(ValueError, match='differ in length'):
        tti_bins([1.0], [])


def test_track_scores_tti_error_at_known_truth():
    sc = TrackScores(EvalParams())
    # truth: crest 8 m ahead closing at 4 m/s, arrives in 2 s; the track says 5 m/s -> 1.6 s
    sc.add([Track(3, True, 8.0, 0.0, 5.0, 1.6)], [Wave(1, 8.0, 4.0, 2.0)])
    # a wave that never arrives has no TTI truth (NaN) but a kinematic one (range / speed now)
    sc.add([Track(3, True, 20.0, 0.0, 4.0, 5.0)], [Wave(2, 20.0, 4.0, math.nan)])
    s = sc.summary()
    assert s['tti_abs_error_median_s']['2'] == pytest.approx(0.4)
    assert s['n_tti_samples'] == {'1': 0, '2': 1, '3': 0, '5': 0, '10': 0}
    assert s['tti_abs_error_median_s']['5'] is None
    assert s['tti_kinematic_abs_error_median_s']['5'] == pytest.approx(0.0)
    assert s['closing_speed_positive_fraction'] == 1.0


def test_track_heights_and_tracks_never_associated():
    sc = TrackScores(EvalParams())
    # track 3 follows wave 1 (0.2 m high) and says 0.15 m; track 4, confirmed, 30 m off every
    # wave, is a phantom; track 5 is tentative (not counted)
    for k in range(3):
        sc.add(
            [
                Track(3, True, 8.0 - k, 0.0, 5.0, 1.6, height=0.15),
                Track(4, True, 40.0, 0.0, 1.0, 40.0),
                Track(5, False, 60.0, 0.0, 1.0, 60.0),
            ],
            [Wave(1, 8.0 - k, 4.0, 2.0, 0.2)],
        )
    sc.next_scene()
    # another bag: its track 3 is another track, never associated (no waves at all: calm sea)
    sc.add([Track(3, True, 12.0, 0.0, 3.0, 4.0, height=0.02)], [])
    s = sc.summary()
    assert s['n_confirmed_tracks'] == 3
    assert s['n_confirmed_tracks_never_associated'] == 2
    assert s['track_height_rel_error_signed_median'] == pytest.approx(-0.25)
    assert s['track_height_rel_error_median'] == pytest.approx(0.25)
    assert s['n_track_height_samples'] == 3


def test_tti_coverage_counts_the_arriving_waves_no_track_reports():
    sc = TrackScores(EvalParams())
    # 2 s bin: two scored waves, one tracked; a small wave (5 cm) and a wave that never arrives
    # are not counted; 1 s bin: one wave, tracked by an unconfirmed track only (not covered)
    sc.add(
        [Track(3, True, 10.0, 0.0, 5.0, 2.0)],
        [
            Wave(1, 10.0, 5.0, 2.0, 0.3),
            Wave(2, 9.0, 4.5, 2.1, 0.4),
            Wave(3, 10.5, 5.0, 1.9, 0.05),
            Wave(4, 30.0, 5.0, math.nan, 0.5),
        ],
    )
    sc.add([Track(5, False, 5.0, 0.0, 5.0, 1.0)], [Wave(5, 5.0, 5.0, 1.0, 0.3)])
    s = sc.summary()
    assert s['tti_coverage']['2'] == pytest.approx(0.5)
    assert s['n_tti_truth_samples'] == {'1': 1, '2': 2, '3': 0, '5': 0, '10': 0}
    assert s['tti_coverage']['1'] == 0.0
    assert s['tti_coverage']['5'] is None


def test_median_interval_resamples_whole_waves():
    # 40 samples: 20 frames of a wave tracked 0.1 s off and 20 of one 1.0 s off. As 40
    # independent samples the median would look well pinned; as two waves it is not: a resample
    # can hold either wave twice, so the interval spans both errors.
    values = [0.1] * 20 + [1.0] * 20
    lo, hi = median_ci_by_cluster(values, ['a'] * 20 + ['b'] * 20)
    assert lo == pytest.approx(0.1) and hi == pytest.approx(1.0)
    # 40 waves of one sample each, errors 0.01 ... 0.40: the interval holds the median (0.205)
    # and is much narrower than the spread
    values = [0.01 * (i + 1) for i in range(40)]
    lo, hi = median_ci_by_cluster(values, range(40))
    assert lo < 0.205 < hi and hi - lo < 0.2
    assert median_ci_by_cluster(values, range(40)) == (lo, hi)  # fixed seed: reproducible
    assert median_ci_by_cluster([], []) is None
    assert median_ci_by_cluster([0.1, 0.2, 5.0], ['a'] * 3) is None  # one wave: no interval
    with pytest.raises(ValueError, match='cluster keys'):
        median_ci_by_cluster([1.0], [])


def test_track_scores_interval_counts_waves_per_bag():
    # the same wave id in two bags is two waves, tracked by a track of each bag (no id switch)
    sc = TrackScores(EvalParams())
    for scene in range(2):
        for k in range(5):
            sc.add(
                [Track(3 + 4 * scene, True, 10.0 - 0.5 * k, 0.0, 5.0, 2.0 - 0.1 * k + 0.2 * scene)],
                [Wave(1, 10.0 - 0.5 * k, 5.0, 2.0 - 0.1 * k, 0.3)],
            )
        sc.next_scene()
    s = sc.summary()
    assert s['id_switches'] == 0 and s['n_truth_waves_tracked'] == 2 and s['n_confirmed_tracks'] == 2
    assert s['n_tti_waves']['2'] == 2 and s['n_tti_samples']['2'] == 6  # TTI 2.0, 1.9, 1.8 s per bag
    lo, hi = s['tti_abs_error_median_ci95_s']['2']
    assert lo == pytest.approx(0.0, abs=1e-9) and hi == pytest.approx(0.2)
    assert s['tti_abs_error_median_ci95_s']['5'] is None and s['n_tti_waves']['5'] == 0


def test_constant_velocity_floor_from_truth_alone():
    from types import SimpleNamespace as W

    # a crest 25 m ahead closing at 5 m/s now, but it slows down and arrives in 5.2 s: range /
    # speed now says 5.0 s, 0.2 s off; a crest at 10 m and 5 m/s arriving in 2 s is exact; waves
    # that never arrive or recede have no arrival-time truth and are left out
    frames = [
        [
            W(arrives=True, range=25.0, closing_speed=5.0, time_to_impact=5.2),
            W(arrives=True, range=10.0, closing_speed=5.0, time_to_impact=2.0),
            W(arrives=False, range=12.0, closing_speed=5.0, time_to_impact=math.inf),
        ],
        [W(arrives=True, range=8.0, closing_speed=-1.0, time_to_impact=2.1)],
    ]
    fl = cv_floor(frames)
    assert fl['5']['median_s'] == pytest.approx(0.2) and fl['5']['n'] == 1
    assert fl['2'] == {'median_s': 0.0, 'p90_s': 0.0, 'n': 1}
    assert fl['1'] == {'median_s': None, 'p90_s': None, 'n': 0}


def test_track_not_approaching_counts_as_a_large_error():
    sc = TrackScores(EvalParams())
    sc.add([Track(3, True, 8.0, 0.0, -1.0, math.inf)], [Wave(1, 8.0, 4.0, 2.0)])
    s = sc.summary()
    assert s['tti_abs_error_median_s']['2'] >= 1e5
    assert s['closing_speed_positive_fraction'] == 0.0


# ------------------------------------------------------------------ geometry
def test_camera_height_from_crests_and_sea_ranges():
    cam = CameraModel(fx=440.0, fy=440.0, cx=319.5, cy=179.5, baseline=0.12, camera_height=0.7)
    roll, pitch = math.radians(2.0), math.radians(-6.0)
    hz = horizon_from_attitude(roll, pitch, cam)
    crests, segs = [], []
    for x, z in ((5.0, 0.1), (9.0, 0.15), (14.0, 0.05), (19.0, 0.2)):
        u, v = project_sea_point(np.array([x, x]), np.array([1.0, -1.0]), cam, roll, pitch, z=z)
        seg = Segment(float(u[0]), float(v[0]), float(u[1]), float(v[1]))
        crests.append(Crest(seg, math.hypot(x, 0.0), crest_elevation=z))
        u, v = project_sea_point(np.array([x, x]), np.array([1.0, -1.0]), cam, roll, pitch)
        segs.append(Segment(float(u[0]), float(v[0]), float(u[1]), float(v[1])))
    assert frame_camera_height(crests, cam, hz) == pytest.approx(0.7, abs=1e-6)
    assert sea_ranges(segs, cam, hz, 0.7) == pytest.approx([5.0, 9.0, 14.0, 19.0], rel=1e-6)
    assert math.isnan(frame_camera_height([], cam, hz))


# ------------------------------------------------------------------ bad input
def test_bad_parameters_and_bags_raise_value_error():
    with pytest.raises(ValueError, match='max_dist_px'):
        EvalParams(max_dist_px=0.0).validate()
    with pytest.raises(ValueError, match='min_overlap'):
        EvalParams(min_overlap=1.5).validate()
    with pytest.raises(ValueError, match='no such bag'):
        evaluate('/nonexistent/bag')
    # a simulator input bag is not a graph output: it has no /waves/lines
    with pytest.raises(ValueError, match='/waves/lines'):
        main(['--bag', str(REPO / 'bags' / 'sea')])
