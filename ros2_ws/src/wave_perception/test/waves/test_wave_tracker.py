"""Tests of wave_perception.waves.tracker on scripted measurements with known truth.

A deep-water wave of period T = 4 s moves at the phase speed c = g T / (2 pi) = 6.245 m/s; its
time to impact must count down in real time.  Ranges of a fixed wave seen from a pitching,
rolling (and heaving) boat come from exact projections of the sea point into the image.
"""

import math
import random

import numpy as np
import pytest

from wave_perception.geometry.sea_plane import CameraModel, horizon_from_attitude, project_sea_point
from wave_perception.waves.bench import tracker_benchmark
from wave_perception.waves.lines import RANGE_FROM_HORIZON, SIZE_LARGE, DetectedLine
from wave_perception.waves.tracker import (  # noqa: E402
    REFERENCE_HORIZON,
    TrackerParams,
    WaveMeasurement,
    WaveTracker,
    image_point_to_range,
    measurements_from_lines,
)

G = 9.81
C_PHASE = G * 4.0 / (2 * math.pi)  # m/s, deep water, T = 4 s
CAM = CameraModel(fx=500.0, fy=500.0, cx=320.0, cy=180.0, baseline=0.12, camera_height=1.5)

# scripted measurements carry their true noise as range_std: the tracker uses it (meas_noise="line")
SCRIPTED = TrackerParams(meas_noise='line')


def approaching(r0=70.0, t_end=8.0, rate=10.0, rel_noise=0.03, seed=3):
    rng = np.random.default_rng(seed)
    ts = np.arange(0.0, t_end + 1e-9, 1.0 / rate)
    r_true = r0 - C_PHASE * ts
    sig = rel_noise * r_true
    return ts, r_true, r_true + rng.normal(0.0, 1.0, ts.size) * sig, sig


def test_tti_counts_down_in_real_time():
    ts, r_true, z, sig = approaching()
    trk = WaveTracker(SCRIPTED)
    rows = []
    for t, zz, s in zip(ts, z, sig):
        snap = trk.update(t, [WaveMeasurement(zz, s, 0.05, SIZE_LARGE, 900.0)])
        rows.append((t, snap))
    tid = rows[0][1].tracks[0].id
    # one track follows the wave from the first frame to the last (an outlier may start a
    # tentative track of its own, which never confirms)
    for _, s in rows:
        assert [tr.id for tr in s.tracks if tr.confirmed] in ([], [tid])
        s.tracks = [tr for tr in s.tracks if tr.id == tid]
        assert len(s.tracks) == 1
    assert rows[1][1].tracks[0].confirmed is False and rows[-1][1].tracks[0].confirmed
    t0 = 3.0
    late = [(t, s) for t, s in rows if t >= t0 - 1e-9]
    tti = np.array([s.tracks[0].time_to_impact for _, s in late])
    tti_std = np.array([s.tracks[0].time_to_impact_std for _, s in late])
    tl = np.array([t for t, _ in late])
    # real-time countdown: TTI(t) ~ TTI(t0) - (t - t0), within the filter's own uncertainty at t0
    assert np.max(np.abs(tti - (tti[0] - (tl - tl[0])))) < 2.0 * tti_std[0]
    assert np.polyfit(tl, tti, 1)[0] == pytest.approx(-1.0, abs=0.1)
    # against the truth r/c: consistent with the reported std, and close once the range is short
    truth = (70.0 - C_PHASE * tl) / C_PHASE
    assert np.all(np.abs(tti - truth) < 3.0 * tti_std) and np.max(np.abs(tti - truth)) < 1.5
    assert abs(tti[-1] - truth[-1]) < 0.5
    assert tti_std[-1] < 0.5 * tti_std[0] and np.all(np.isfinite(tti_std))
    speed_std = np.array([s.tracks[0].closing_speed_std for _, s in late])
    assert np.all(np.diff(speed_std) < 0)  # the filter keeps learning the speed
    last = late[-1][1]
    assert last.tracks[0].closing_speed == pytest.approx(C_PHASE, abs=0.4)
    # consistent, and confident: the speed std settles near 1 m/s (accel_psd 2 m^2/s^3, 3 % range noise)
    assert abs(last.tracks[0].closing_speed - C_PHASE) < 3 * last.tracks[0].closing_speed_std < 3.3
    assert last.has_next_impact and last.next_impact_id == tid
    assert last.next_time_to_impact == pytest.approx(tti[-1])
    assert last.reference == REFERENCE_HORIZON
    tr = last.tracks[0]
    assert tr.size_class == SIZE_LARGE and tr.occlusion_area == 900.0
    assert tr.first_seen == 0.0 and tr.age == pytest.approx(ts[-1]) and tr.misses == 0
    assert ts.size - 3 <= tr.hits <= ts.size


def boat_motion(t):
    roll = math.radians(3.0) * math.sin(2 * math.pi * t / 3.7)
    pitch = math.radians(5.0) * math.sin(2 * math.pi * t / 2.5) + math.radians(-2.0)
    heave = 0.2 * math.sin(2 * math.pi * t / 4.0)
    return roll, pitch, heave


def test_boat_pitch_alone_gives_no_closing_speed_with_horizon_reference():
    rng = np.random.default_rng(5)
    x, y = 35.0, 2.0  # fixed crest point on the sea plane, m
    params = {
        'horizon': TrackerParams(reference='horizon', meas_noise='line'),
        'none': TrackerParams(reference='none', meas_noise='line'),
    }
    trackers = {k: WaveTracker(p) for k, p in params.items()}
    ranges = {k: [] for k in params}
    max_speed = dict.fromkeys(params, 0.0)
    for k in range(80):
        t = 0.1 * k
        roll, pitch, _ = boat_motion(t)  # pitch and roll only
        line = horizon_from_attitude(roll, pitch, CAM)
        u, v = project_sea_point(x, y, CAM, roll, pitch)
        u, v = float(u) + rng.normal(0, 0.3), float(v) + rng.normal(0, 0.3)
        for ref, trk in trackers.items():
            r, b = image_point_to_range(u, v, CAM, ref, horizon=line)
            ranges[ref].append(r)
            snap = trk.update(t, [WaveMeasurement(r, 1.0, b)])
            if t > 3.0 and snap.tracks:
                max_speed[ref] = max(max_speed[ref], abs(snap.tracks[0].closing_speed))
    assert abs(np.mean(ranges['horizon']) - math.hypot(x, y)) < 0.5
    end = trackers['horizon']._make_snapshot(7.9).tracks
    # one track follows the crest; with 1 m range noise at 35 m its speed std settles at 1.1 m/s,
    # not to the 1 m/s a confirmed track needs (TrackerParams.confirm_speed_rel/_floor)
    assert len(end) == 1 and end[0].hits > 70
    assert max_speed['horizon'] < 0.5
    assert abs(end[0].closing_speed) < 3 * end[0].closing_speed_std + 0.1
    # the same images without the horizon reference see the wave run back and forth
    assert np.nanstd(ranges['none']) > 5.0
    assert max_speed['none'] > 2.0 or len(trackers['none']._make_snapshot(7.9).tracks) != 1


def test_imu_reference_removes_pitch_roll_and_heave():
    x, y = 25.0, -3.0
    for t in np.arange(0.0, 4.0, 0.25):
        roll, pitch, heave = boat_motion(t)
        u, v = project_sea_point(x, y, CAM, roll, pitch, heave=heave)
        r, b = image_point_to_range(float(u), float(v), CAM, 'imu', roll=roll, pitch=pitch, heave=heave)
        assert r == pytest.approx(math.hypot(x, y), rel=1e-9)
        assert b == pytest.approx(math.atan2(y, x), abs=1e-9)
        # the horizon sees pitch and roll but not heave: range scales by h / (h + heave)
        line = horizon_from_attitude(roll, pitch, CAM)
        rh, _ = image_point_to_range(float(u), float(v), CAM, 'horizon', horizon=line)
        assert rh == pytest.approx(math.hypot(x, y) * 1.5 / (1.5 + heave), rel=1e-9)
        rh2, _ = image_point_to_range(float(u), float(v), CAM, 'horizon', horizon=line, heave=heave)
        assert rh2 == pytest.approx(math.hypot(x, y), rel=1e-9)


def clutter_frames(n, k, seed):
    rnd = random.Random(seed)
    for i in range(n):
        yield (
            0.1 * i,
            [WaveMeasurement(r, 0.05 * r, rnd.uniform(-0.5, 0.5)) for r in (rnd.uniform(5.0, 80.0) for _ in range(k))],
        )


def test_clutter_creates_no_confirmed_tracks():
    trk = WaveTracker(SCRIPTED)
    births = 0
    for t, ms in clutter_frames(300, 4, seed=11):
        snap = trk.update(t, ms)
        assert not any(tr.confirmed for tr in snap.tracks)
        assert not snap.has_next_impact and snap.next_time_to_impact == math.inf
    births = trk._next_id - 1
    assert births > 300  # the clutter was seen and tracked tentatively


def test_real_wave_in_clutter_is_confirmed_alone():
    ts, r_true, z, sig = approaching(r0=60.0, t_end=6.0)
    trk = WaveTracker(SCRIPTED)
    clutter = [ms for _, ms in clutter_frames(ts.size, 3, seed=12)]
    for t, zz, s, cl in zip(ts, z, sig, clutter):
        snap = trk.update(t, cl + [WaveMeasurement(zz, s, 0.2)])
    conf = [tr for tr in snap.tracks if tr.confirmed]
    assert len(conf) == 1
    assert conf[0].bearing == pytest.approx(0.2) and conf[0].closing_speed == pytest.approx(C_PHASE, abs=0.7)


def test_lines_known_to_be_low_are_not_tracked():
    # the same approaching crest, its lines reporting a crest height of 1 cm (a calm sea's
    # ripples), 20 cm, or none: with min_line_height_m 4 cm the low one is never tracked
    ts, _, z, sig = approaching(r0=60.0, t_end=6.0)
    params = TrackerParams(meas_noise='line', min_line_height_m=0.04, height_history=5)
    rng = np.random.default_rng(1)
    for height, tracked in ((0.01, False), (0.2, True), (math.nan, True)):
        trk = WaveTracker(params)
        heights = height + rng.normal(0.0, 0.005, ts.size)  # the 1 cm crest's never reach 4 cm
        for t, zz, s, hh in zip(ts, z, sig, heights):
            snap = trk.update(t, [WaveMeasurement(zz, s, 0.0, crest_height=float(hh))])
            if not tracked:
                assert snap.tracks == [] and not snap.has_next_impact
        assert trk.low_measurements == (ts.size if not tracked else 0), height
        if not tracked:
            continue
        track = max(snap.tracks, key=lambda tr: tr.hits)
        assert track.confirmed and snap.has_next_impact
        if math.isfinite(height):
            assert track.height == pytest.approx(float(np.median(heights[-5:])))
        else:
            assert math.isnan(track.height)


def test_small_crest_behind_a_wave_does_not_pull_its_track():
    # a 25 cm crest closing at the phase speed, detected in 70 % of the frames, and a 3 cm crest
    # riding 1.5 m behind it that the detector reports in every frame (a wave's back, seen from
    # above): the wave's track must keep the wave's range and speed, not hop back onto the
    # small crest whenever the wave's own line is missed
    ts, r_true, z, sig = approaching(r0=40.0, t_end=5.0, rel_noise=0.02)
    rng = np.random.default_rng(7)
    seen = rng.random(ts.size) < 0.7
    z_small = r_true + 1.5 + sig * rng.normal(0.0, 1.0, ts.size)  # the same draws for both runs

    def run(params):
        trk = WaveTracker(params)
        speeds = []
        for t, r, zz, zs, s, ok in zip(ts, r_true, z, z_small, sig, seen):
            lines = [WaveMeasurement(zs, s, 0.0, crest_height=0.03)]
            if ok:
                lines.append(WaveMeasurement(zz, s, 0.0, crest_height=0.25))
            snap = trk.update(t, lines)
            conf = [tr for tr in snap.tracks if tr.confirmed]
            if conf and t >= 2.0:
                near = min(conf, key=lambda tr: abs(tr.range - r))
                speeds.append((near.closing_speed, near.range - r))
        return np.array(speeds)

    filtered = run(TrackerParams(meas_noise='line'))
    assert filtered.shape[0] == int((ts >= 2.0).sum())  # tracked throughout
    speed_err, range_err = np.abs(filtered[:, 0] - C_PHASE), np.abs(filtered[:, 1])
    assert np.median(speed_err) < 0.5 and np.median(range_err) < 0.3 and np.max(range_err) < 1.0
    unfiltered = run(TrackerParams(meas_noise='line', min_line_height_m=0.0))
    # without the height filter, the wave's track is on the small crest for a while (the defect)
    assert np.max(np.abs(unfiltered[:, 1])) > 1.0


def test_lines_beyond_the_rigs_range_precision_are_not_tracked():
    # a crest closing from 60 m at the phase speed, seen with 20 % range noise until 30 m, then
    # with 3 %: no track before 30 m (its speed would be noise), one confirmed track after
    ts, r_true, _, _ = approaching(r0=60.0, t_end=8.0, rel_noise=0.0)
    rng = np.random.default_rng(5)
    trk = WaveTracker(SCRIPTED)
    far_seen = False
    for t, r in zip(ts, r_true):
        rel = 0.2 if r > 30.0 else 0.03
        snap = trk.update(t, [WaveMeasurement(r * (1 + rel * rng.normal()), rel * r, 0.0)])
        if r > 30.0:
            far_seen = True
            assert snap.tracks == []
    assert far_seen and trk.uncertain_measurements == int((r_true > 30.0).sum())
    conf = [tr for tr in snap.tracks if tr.confirmed]
    assert len(conf) == 1 and conf[0].closing_speed == pytest.approx(C_PHASE, abs=1.0)
    # a line without a range std (NaN: unknown) is kept, with the fraction noise model
    trk = WaveTracker(TrackerParams())
    assert len(trk.update(0.0, [WaveMeasurement(40.0, math.nan, 0.0)]).tracks) == 1


def two_waves(t):
    return [WaveMeasurement(30.0 - C_PHASE * t, 0.5, 0.1), WaveMeasurement(55.0 - C_PHASE * t, 0.8, -0.2)]


def test_ids_stable_through_missed_frames_and_never_reused():
    trk = WaveTracker(SCRIPTED)
    ids_before = None
    for k in range(25):
        t = 0.1 * k
        ms = two_waves(t)
        if k == 10:
            ms = []  # a frame in which the detector found nothing
        if k == 14:
            ms = ms[1:]  # only the far wave
        snap = trk.update(t, ms)
        ids = {round(tr.bearing, 3): tr.id for tr in snap.tracks}
        if k == 9:
            ids_before = ids
            assert all(tr.confirmed for tr in snap.tracks)
        if k == 10:
            assert ids == ids_before and all(tr.misses == 1 for tr in snap.tracks)
            assert snap.has_next_impact
        if k == 14:
            near = [tr for tr in snap.tracks if tr.id == ids_before[0.1]][0]
            assert near.misses == 1 and near.confirmed
    assert {round(tr.bearing, 3): tr.id for tr in snap.tracks} == ids_before
    assert snap.next_impact_id == ids_before[0.1]  # the nearer wave hits first
    # the near wave vanishes for longer than max_misses: its track ends; when it comes back it
    # gets a new id, never an old one
    for k in range(25, 31):
        snap = trk.update(0.1 * k, two_waves(0.1 * k)[1:])
    assert ids_before[0.1] not in {tr.id for tr in snap.tracks}
    snap = trk.update(3.1, two_waves(3.1))
    new = [tr for tr in snap.tracks if abs(tr.bearing - 0.1) < 1e-9]
    assert len(new) == 1 and new[0].id > max(ids_before.values()) and not new[0].confirmed


def test_out_of_order_frame_is_dropped_and_counted():
    trk = WaveTracker(SCRIPTED)
    for k in range(5):
        snap = trk.update(0.1 * k, two_waves(0.1 * k))
    before = [(tr.id, tr.range, tr.closing_speed) for tr in snap.tracks]
    late = trk.update(0.25, two_waves(0.25))
    assert late.dropped and late.dropped_frames == 1 and trk.dropped_frames == 1
    assert [(tr.id, tr.range, tr.closing_speed) for tr in late.tracks] == before
    dup = trk.update(0.4, two_waves(0.4))  # same stamp again
    assert dup.dropped and trk.dropped_frames == 2
    nxt = trk.update(0.5, two_waves(0.5))
    assert not nxt.dropped and nxt.dropped_frames == 2
    assert [tr.id for tr in nxt.tracks] == [b[0] for b in before]


def test_prediction_between_frames_counts_down_and_leaves_the_tracker_unchanged():
    # a 4 Hz camera: the tracks are predicted to 10 Hz in between, and tracking goes on exactly
    # as without the predictions
    ts, r_true, z, sig = approaching(r0=40.0, t_end=5.0, rate=4.0)
    with_pred, without = WaveTracker(SCRIPTED), WaveTracker(SCRIPTED)
    for t, zz, s in zip(ts, z, sig):
        m = [WaveMeasurement(zz, s, 0.0)]
        snap, ref = with_pred.update(t, m), without.update(t, m)
        assert not snap.predicted
        assert [(a.id, a.range, a.closing_speed, a.confirmed, a.hits) for a in snap.tracks] == [
            (b.id, b.range, b.closing_speed, b.confirmed, b.hits) for b in ref.tracks
        ]
        for dt in (0.1, 0.2):
            pred = with_pred.predict(t + dt)
            assert pred.predicted and pred.stamp_s == t + dt
            assert len(pred.tracks) == len(snap.tracks)
            for a, b in zip(pred.tracks, snap.tracks):
                assert (a.id, a.confirmed, a.hits, a.misses) == (b.id, b.confirmed, b.hits, b.misses)
                assert a.range == pytest.approx(b.range - b.closing_speed * dt)
                assert a.closing_speed == b.closing_speed
                assert a.range_std > b.range_std and a.closing_speed_std > b.closing_speed_std
                assert a.age == pytest.approx(b.age + dt)
                if math.isfinite(b.time_to_impact):
                    assert a.time_to_impact == pytest.approx(b.time_to_impact - dt)  # real time
            if snap.has_next_impact:
                assert pred.next_impact_id == snap.next_impact_id
                assert pred.next_time_to_impact == pytest.approx(snap.next_time_to_impact - dt)
    assert snap.has_next_impact  # the wave was confirmed, so the countdown above was checked
    late = with_pred.predict(ts[-1] + 0.3)
    assert abs(late.tracks[0].time_to_impact - (r_true[-1] / C_PHASE - 0.3)) < 3 * late.tracks[0].time_to_impact_std
    # predicted past the bow, the crest has arrived: it is no longer the next impact
    tr = late.tracks[0]
    gone = with_pred.predict(ts[-1] + tr.range / tr.closing_speed + 0.3 + 0.05)
    assert gone.tracks[0].range < 0 and not gone.has_next_impact
    with pytest.raises(ValueError, match='before the latest frame'):
        with_pred.predict(ts[-1] - 0.1)
    with pytest.raises(ValueError, match='no frame tracked yet'):
        WaveTracker(SCRIPTED).predict(1.0)


def test_measurements_from_detected_lines_and_bad_input():
    lines = [
        DetectedLine(
            0,
            200,
            600,
            200,
            200.0,
            math.pi / 2,
            range=20.0,
            range_std=0.5,
            bearing=0.1,
            range_source=RANGE_FROM_HORIZON,
            occlusion_area=50.0,
            size_class=2,
            score=0.9,
        ),
        DetectedLine(0, 100, 600, 100, 100.0, math.pi / 2),
    ]  # no range: skipped
    ms = measurements_from_lines(lines)
    assert len(ms) == 1 and ms[0].range == 20.0 and ms[0].size_class == 2
    trk = WaveTracker(SCRIPTED)
    snap = trk.update(0.0, [WaveMeasurement(float('nan'), 1.0, 0.0), WaveMeasurement(-3.0, 1.0, 0.0)])
    assert snap.tracks == [] and trk.rejected_measurements == 2
    with pytest.raises(ValueError, match='stamp_s'):
        trk.update(float('nan'), [])
    with pytest.raises(ValueError, match='gate_sigmas'):
        WaveTracker(TrackerParams(gate_sigmas=-1))
    with pytest.raises(ValueError, match='reference'):
        WaveTracker(TrackerParams(reference='gps'))
    with pytest.raises(ValueError, match='horizon'):
        image_point_to_range(10.0, 300.0, CAM, 'horizon')
    with pytest.raises(ValueError, match='roll'):
        image_point_to_range(10.0, 300.0, CAM, 'imu')


def test_receding_wave_has_infinite_tti_and_is_not_next():
    trk = WaveTracker(SCRIPTED)
    for k in range(30):
        t = 0.1 * k
        snap = trk.update(t, [WaveMeasurement(20.0 + 3.0 * t, 0.3, 0.0)])
    tr = snap.tracks[0]
    assert tr.confirmed and tr.closing_speed == pytest.approx(-3.0, abs=0.4)
    assert tr.time_to_impact == math.inf and not snap.has_next_impact


def test_detector_and_tracker_end_to_end_on_an_approaching_crest():
    """A crest hole moving down a synthetic sea-plane disparity map as the wave approaches at the
    phase speed: lines -> tracker -> the time to impact of the true range."""
    from wave_perception.waves.lines import WaveLineDetector, WaveLineParams

    H, W = 360, 640
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    base = (CAM.fx * CAM.baseline / CAM.camera_height) * (v - CAM.cy) / CAM.fy  # level camera
    base[base <= 0] = np.nan
    # the hole is cut into a flat sea: a crest without relief, so the height filter is off here
    # (and with it on, the lines of this "wave" of height 0 are never tracked)
    # an exact map (no matcher): its disparity is read at the boundary itself (the default reads
    # 1 px below, where a matcher's disparity is right)
    det = WaveLineDetector(WaveLineParams(disparity_read_px=0.0))
    trk, gated = WaveTracker(TrackerParams(min_line_height_m=0.0)), WaveTracker()
    r0 = 30.0
    for k in range(36):
        t = 0.1 * k
        r = r0 - C_PHASE * t
        v_crest = CAM.cy + CAM.fy * CAM.camera_height / r  # the crest on the water plane
        d = base.copy().astype(np.float32)
        d[(v <= v_crest - 0.5) & (v >= v_crest - 10) & (u >= 80) & (u <= 560)] = np.nan  # boundary ~ v_crest
        res = det.detect(d, camera=CAM, horizon=(0.0, CAM.cy), stamp_s=t)
        assert len(res.lines) == 1 and res.lines[0].range == pytest.approx(r, rel=0.03)
        snap = trk.update(t, measurements_from_lines(res.lines))
        assert gated.update(t, measurements_from_lines(res.lines)).tracks == []  # height 0: never tracked
    assert len(snap.tracks) == 1 and snap.tracks[0].confirmed and snap.has_next_impact
    tr = snap.tracks[0]
    assert tr.height == pytest.approx(0.0, abs=0.005)
    assert tr.closing_speed == pytest.approx(C_PHASE, abs=0.3)
    assert tr.time_to_impact == pytest.approx((r0 - C_PHASE * 3.5) / C_PHASE, abs=0.2)


def test_benchmark_returns_numbers():
    out = tracker_benchmark(n_frames=20)
    assert out['tracker_only_ms'] > 0 and out['detector_ms'] > 0 and out['tracker_ms'] > 0
