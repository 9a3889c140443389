"""Tests of the sea-horizon detector: real IR frames with ground truth, synthetic scenes with a
known line, exact attitude geometry against an independent pinhole projection."""

from __future__ import annotations

import json
import math
import os
import sys

import numpy as np
import pytest
from scipy.special import erf

# the package is importable whether pytest runs from the package folder or the repo root
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from horizon_imu.horizon import HorizonDetector, HorizonParams, attitude_from_line, line_from_attitude
from horizon_imu.horizon_eval import evaluate, main

DATA = os.path.join(os.environ['WAVE_SHARED'], 'data', 'horizon_ir')
W, H = 384, 288


# ------------------------------------------------------------------ synthetic scenes
def render(
    slope: float,
    intercept: float,
    *,
    sky=(90.0, 120.0),
    sea=130.0,
    contrast=None,
    noise=1.5,
    sea_texture=4.0,
    wave_offset=None,
    wave_gain=25.0,
    cloud=False,
    blur_px=1.0,
    seed=0,
    w=W,
    h=H,
) -> np.ndarray:
    """Sky (vertical ramp) above v = slope*u + intercept, textured sea below, uint8.

    The sky/sea transition is an erf step of ``blur_px`` sigma centred on the line, so the true
    horizon is at the 50 % point; ``wave_offset`` adds a brighter wave band whose top edge lies
    that many px below the horizon and is stronger than it; ``cloud`` adds a bright cloud whose
    lower edge is a strong edge above the horizon.
    """
    rng = np.random.default_rng(seed)
    u = np.arange(w)[None, :].astype(float)
    v = np.arange(h)[:, None].astype(float)
    line = slope * u + intercept
    sky_img = sky[0] + (sky[1] - sky[0]) * (v / h) + 0.0 * u
    if contrast is not None:
        sea = sky[0] + (sky[1] - sky[0]) * (line / h) + contrast
    # wave-like sea texture: noise smoothed along u much more than along v
    tex = rng.normal(0.0, 1.0, (h, w))
    k = np.ones(15) / 15.0
    tex = np.apply_along_axis(lambda r: np.convolve(r, k, mode='same'), 1, tex) * math.sqrt(15)
    sea_img = sea + sea_texture * tex
    if wave_offset is not None:
        d = v - (line + wave_offset)
        band = (d >= 0) & (d < 6)
        sea_img = sea_img + wave_gain * band
    if cloud:
        cu, cv_, ru, rv = w * 0.35, intercept - 40.0, w * 0.22, 14.0
        inside = ((u - cu) / ru) ** 2 + ((v - cv_) / rv) ** 2 <= 1.0
        sky_img = sky_img + 45.0 * inside
    wgt = 0.5 * (1.0 + erf((v - line) / (math.sqrt(2.0) * blur_px)))
    img = (1.0 - wgt) * sky_img + wgt * sea_img + rng.normal(0.0, noise, (h, w))
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def line_error_px(res, slope: float, intercept: float, w: int = W) -> float:
    """Largest |v_det - v_true| over the image width (px)."""
    u = np.array([0.0, (w - 1) / 2.0, w - 1.0])
    return float(np.max(np.abs(res.slope * u + res.intercept - (slope * u + intercept))))


# ------------------------------------------------------------------ real data
def test_real_ir_frames_reach_accuracy_targets(tmp_path):
    summary = evaluate(DATA, os.path.join(DATA, 'ground_truth.jsonl'), timing_repeats=1)
    assert summary['n_frames'] == 120
    assert summary['median_position_px'] <= 2.0
    assert summary['median_angle_deg'] <= 0.3
    # most frames, not just the median, must be right
    assert summary['within_2px_05deg'] >= 0.6
    assert summary['n_invalid'] <= 6


def test_real_frames_tracked_in_time_order_use_the_roi_and_stay_accurate():
    # frames 1-3 s apart in the data set: with a 3 s reset gap the tracker and ROI are used
    summary = evaluate(
        DATA,
        os.path.join(DATA, 'ground_truth.jsonl'),
        params=HorizonParams(max_gap_s=3.0),
        timing_repeats=1,
        sequence=True,
    )
    assert summary['n_roi'] >= 30
    assert summary['median_position_px'] <= 2.0
    assert summary['median_angle_deg'] <= 0.3


def test_cli_writes_json_with_required_keys(tmp_path, capsys):
    # a 10-frame subset keeps the test fast; the truth file is re-written with absolute paths
    gt = tmp_path / 'gt.jsonl'
    with open(os.path.join(DATA, 'ground_truth.jsonl'), encoding='utf-8') as fh:
        lines = [json.loads(x) for x in fh.readlines()[:10]]
    with open(gt, 'w', encoding='utf-8') as fh:
        for d in lines:
            fh.write(json.dumps(d) + '\n')
    out = tmp_path / 'out.json'
    rc = main(['--images', DATA, '--gt', str(gt), '--json', str(out), '--repeats', '1'])
    assert rc == 0
    res = json.loads(out.read_text())
    for key in (
        'median_position_px',
        'p90_position_px',
        'median_angle_deg',
        'p90_angle_deg',
        'within_2px_05deg',
        'fps',
        'n_frames',
        'n_invalid',
    ):
        assert key in res
    assert res['n_frames'] == 10
    assert res['fps'] > 0


def test_cli_bad_input_returns_2(tmp_path, capsys):
    rc = main(
        [
            '--images',
            str(tmp_path / 'missing'),
            '--gt',
            os.path.join(DATA, 'ground_truth.jsonl'),
            '--json',
            str(tmp_path / 'o.json'),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith('wave horizon-eval: error:') and err.count('\n') == 1
    bad = tmp_path / 'bad.jsonl'
    bad.write_text('{"x_coordinate": [1], "y_coordinate": [2], "raw_file": "a.png"}\n')
    assert main(['--images', DATA, '--gt', str(bad), '--json', str(tmp_path / 'o.json')]) == 2


# ------------------------------------------------------------------ synthetic accuracy
@pytest.mark.parametrize('slope,intercept', [(0.0, 140.3), (0.06, 100.7), (-0.12, 170.2), (0.3, 60.5)])
def test_synthetic_line_within_1px(slope, intercept):
    img = render(slope, intercept, seed=1)
    res = HorizonDetector().detect(img, None)
    assert res.valid
    assert line_error_px(res, slope, intercept) <= 1.0
    assert 0.0 < res.confidence <= 1.0


def test_low_contrast_horizon_within_1px():
    # a 5-grey-level step over ~2 px with 2 grey levels of noise (IR / haze like)
    slope, intercept = 0.02, 150.4
    img = render(slope, intercept, contrast=5.0, noise=2.0, sea_texture=2.5, blur_px=1.5, seed=2)
    res = HorizonDetector().detect(img, None)
    assert res.valid
    assert line_error_px(res, slope, intercept) <= 1.0


def test_stronger_wave_edge_below_is_not_taken():
    slope, intercept = -0.03, 120.6
    img = render(slope, intercept, contrast=8.0, wave_offset=18.0, wave_gain=40.0, seed=3)
    res = HorizonDetector().detect(img, None)
    assert res.valid
    assert line_error_px(res, slope, intercept) <= 1.0


@pytest.mark.parametrize('offset', [8.0, 10.0])
def test_stronger_wave_edge_close_below_is_not_taken(offset):
    # the band's lower edge (the opposite polarity) lies within the ringing distance of the
    # horizon and has the larger raw step: the faint horizon above must still win
    slope, intercept = 0.02, 150.0
    for seed in range(5):
        img = render(slope, intercept, contrast=8.0, wave_offset=offset, wave_gain=40.0, seed=seed)
        res = HorizonDetector().detect(img, None)
        assert res.valid
        assert line_error_px(res, slope, intercept) <= 1.0, seed


def test_bright_cloud_edge_above_is_not_taken():
    slope, intercept = 0.01, 170.2
    img = render(slope, intercept, contrast=8.0, cloud=True, seed=4)
    res = HorizonDetector().detect(img, None)
    assert res.valid
    assert line_error_px(res, slope, intercept) <= 1.0


def test_float_input_and_bright_sky_polarity():
    # visible-light-like: bright sky above a darker sea, float image
    slope, intercept = 0.04, 130.2
    img = render(slope, intercept, sky=(200.0, 180.0), sea=110.0, seed=5).astype(np.float64)
    for pol in ('auto', 'bright_sky'):
        res = HorizonDetector(HorizonParams(polarity=pol)).detect(img, None)
        assert res.valid
        assert line_error_px(res, slope, intercept) <= 1.0
    # told the wrong polarity, the detector must not invent a horizon at the right place
    res = HorizonDetector(HorizonParams(polarity='dark_sky')).detect(img, None)
    assert (not res.valid) or line_error_px(res, slope, intercept) > 3.0


@pytest.mark.parametrize('sea', [140.0, 170.0])
def test_bright_sky_brightening_towards_the_horizon_is_found_on_its_step(sea):
    # the simulator's sky (and a hazy daylight one) brightens downwards to the horizon, then the
    # darker sea: in auto mode the ringing of that step in the background-removed gradient looks
    # like a dark-sky edge a few px higher, and the topmost line used to win (9 px off here on
    # 2 of 10 frames; on the simulated sea 6 px on most frames)
    slope, intercept = 0.02, 150.0
    for seed in range(10):
        img = render(slope, intercept, sky=(150.0, 250.0), sea=sea, seed=seed)
        res = HorizonDetector(HorizonParams()).detect(img, None)
        assert res.valid
        assert line_error_px(res, slope, intercept) <= 1.0, seed


def test_seed_canny_baseline_works_on_high_contrast_but_not_on_ir():
    # the seed's method (Canny + first edge from the top in 4 columns) on an easy scene
    slope, intercept = 0.05, 120.3
    img = render(slope, intercept, sky=(60.0, 70.0), sea=190.0, noise=0.5, sea_texture=0.5, seed=11)
    res = HorizonDetector(HorizonParams(method='seed_canny')).detect(img, None)
    assert res.valid
    assert line_error_px(res, slope, intercept) <= 2.0
    # ... and on a real low-contrast IR frame its default thresholds see no edge at all
    from horizon_imu.horizon_eval import load_frames

    frames, _ = load_frames(DATA, os.path.join(DATA, 'ground_truth.jsonl'))
    assert not HorizonDetector(HorizonParams(method='seed_canny')).detect(frames[0], None).valid
    assert HorizonDetector().detect(frames[0], None).valid


# ------------------------------------------------------------------ no horizon
def test_uniform_image_is_invalid():
    det = HorizonDetector()
    assert not det.detect(np.full((H, W), 128, np.uint8), None).valid
    noisy = np.random.default_rng(6).normal(128, 2.0, (H, W))
    assert not det.detect(noisy, None).valid


@pytest.mark.parametrize('intercept', [-60.0, -5.0, H + 5.0, H + 80.0])
def test_horizon_outside_frame_is_invalid(intercept):
    # negative intercept: the horizon is above the frame (all sea, with waves); large: all sky
    img = render(0.0, intercept, contrast=10.0, wave_offset=None, seed=7)
    res = HorizonDetector().detect(img, None)
    assert not res.valid


def test_all_sea_with_wave_bands_is_invalid():
    rng = np.random.default_rng(8)
    img = render(0.0, -100.0, seed=8).astype(float)
    for top in (40, 95, 150, 210):  # straight bright wave bands across the frame
        img[top : top + 5] += 30.0 + rng.normal(0, 1.0, (5, W))
    assert not HorizonDetector().detect(np.clip(img, 0, 255).astype(np.uint8), None).valid


def test_bad_input_raises_value_error():
    det = HorizonDetector()
    with pytest.raises(ValueError, match='single-channel'):
        det.detect(np.zeros((H, W, 3), np.uint8), None)
    with pytest.raises(ValueError, match='NaN'):
        det.detect(np.full((H, W), np.nan), None)
    with pytest.raises(ValueError, match='polarity'):
        HorizonDetector(HorizonParams(polarity='up'))


# ------------------------------------------------------------------ attitude geometry
def _project_far_sea_points(roll: float, pitch: float, fx: float, fy: float, cx: float, cy: float):
    """Independent pinhole projection of sea-surface points 1000 km away (h = 2 m).

    World: x forward (level), y left, z up.  Camera optical frame: z = optical axis pitched up by
    ``pitch``; x = right, rotated about z by ``roll`` so that positive roll puts the right side down.
    """
    zc = np.array([math.cos(pitch), 0.0, math.sin(pitch)])
    x0 = np.array([0.0, -1.0, 0.0])
    y0 = np.cross(zc, x0)
    xc = math.cos(roll) * x0 + math.sin(roll) * y0  # right axis tipped towards "down"
    yc = -math.sin(roll) * x0 + math.cos(roll) * y0
    az = np.radians(np.linspace(-20, 20, 41))
    pts = np.stack([1e6 * np.cos(az), 1e6 * np.sin(az), np.full_like(az, -2.0)], axis=1)
    pc = np.stack([pts @ xc, pts @ yc, pts @ zc], axis=1)
    u = fx * pc[:, 0] / pc[:, 2] + cx
    v = fy * pc[:, 1] / pc[:, 2] + cy
    return u, v, xc


@pytest.mark.parametrize(
    'roll_deg,pitch_deg', [(0.0, 0.0), (5.0, -3.0), (-12.0, 8.0), (25.0, 15.0), (-40.0, -20.0), (0.3, 0.2)]
)
@pytest.mark.parametrize('fx,fy,cx,cy', [(400.0, 400.0, 191.5, 143.5), (520.0, 480.0, 200.0, 130.0)])
def test_roll_pitch_from_projected_horizon(roll_deg, pitch_deg, fx, fy, cx, cy):
    roll, pitch = math.radians(roll_deg), math.radians(pitch_deg)
    u, v, xc = _project_far_sea_points(roll, pitch, fx, fy, cx, cy)
    slope, intercept = np.polyfit(u, v, 1)
    assert np.max(np.abs(v - (slope * u + intercept))) < 1e-3  # the horizon is a line
    r_est, p_est = attitude_from_line(slope, intercept, fx, fy, cx, cy)
    assert abs(math.degrees(r_est) - roll_deg) < 0.01
    assert abs(math.degrees(p_est) - pitch_deg) < 0.01
    # forward formula agrees with the projection
    s2, i2 = line_from_attitude(roll, pitch, fx, fy, cx, cy)
    assert abs(s2 - slope) < 1e-6 and abs(i2 - intercept) < 1e-2
    # sign conventions: positive roll = right side down (the camera x axis points below level)
    if roll_deg > 0:
        assert xc[2] < 0 and slope < 0


def test_detector_reports_attitude_of_rendered_camera():
    fx = fy = 420.0
    cx, cy = 191.5, 143.5
    roll, pitch = math.radians(4.0), math.radians(2.5)
    slope, intercept = line_from_attitude(roll, pitch, fx, fy, cx, cy)
    img = render(slope, intercept, seed=9)
    res = HorizonDetector(HorizonParams(fx=fx, fy=fy, cx=cx, cy=cy)).detect(img, None)
    assert res.valid
    # 1 px over 384 px ~ 0.15 deg of roll; 0.5 px of v ~ 0.07 deg of pitch
    assert abs(math.degrees(res.roll - roll)) < 0.2
    assert abs(math.degrees(res.pitch - pitch)) < 0.1


# ------------------------------------------------------------------ temporal behaviour
def test_tracking_follows_moving_horizon_and_reacquires_after_jump():
    det = HorizonDetector(HorizonParams(process_noise_px2_per_s=400.0))
    t = 0.0
    errs, rois = [], []
    for k in range(12):
        slope, intercept = 0.02 * math.sin(k / 3.0), 140.0 + 2.0 * k
        res = det.detect(render(slope, intercept, contrast=8.0, wave_offset=22.0, seed=20 + k), t)
        assert res.valid
        errs.append(line_error_px(res, slope, intercept))
        rois.append(res.used_roi)
        t += 0.1
    assert not rois[0] and all(rois[1:])  # full frame first, then the ROI
    assert max(errs) <= 1.5
    # the horizon jumps 90 px (outside the ROI): full-frame re-acquisition, filter restarted
    res = det.detect(render(0.0, 70.0, contrast=8.0, seed=40), t)
    assert res.valid and not res.used_roi
    assert line_error_px(res, 0.0, 70.0) <= 1.0


def test_temporal_filter_smooths_noise_and_resets_on_gap():
    slope, intercept = 0.0, 150.0
    single, filt = [], []
    det = HorizonDetector()
    for k in range(15):
        img = render(slope, intercept, contrast=6.0, noise=2.0, sea_texture=3.0, blur_px=1.5, seed=60 + k)
        r1 = HorizonDetector().detect(img, None)
        r2 = det.detect(img, 0.05 * k)
        assert r1.valid and r2.valid
        single.append(r1.v_at(191.5) - intercept)
        filt.append(r2.v_at(191.5) - intercept)
    # after the filter has converged its scatter is below the single-frame scatter
    assert np.std(filt[5:]) < np.std(single[5:])
    # a 10 s gap resets: the result equals the stand-alone single-frame measurement
    img = render(slope, 100.0, seed=99)
    r_gap = det.detect(img, 0.05 * 14 + 10.0)
    r_one = HorizonDetector().detect(img, None)
    assert r_gap.valid and not r_gap.used_roi
    assert abs(r_gap.v_at(191.5) - r_one.v_at(191.5)) < 1e-6
