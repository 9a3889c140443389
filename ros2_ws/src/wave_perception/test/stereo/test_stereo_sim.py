"""The disparity path on simulated sea scenes: flat sea, horizontal vs vertical rig, rectification."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from wave_perception.sim.sea import SeaScenario, SeaSimulation
from wave_perception.stereo.matcher import CameraModel, StereoMatcher, StereoParams, disparity_to_points

SCENE = dict(width=320, height=180, camera_height=0.5, duration=0.2, seed=4, tp=3.0)


MATCHER_PARAMS = StereoParams(disparity_range=64)


def _match(frame, params=MATCHER_PARAMS):
    rig = frame.rig
    cams = [
        CameraModel.from_arrays(rig.K, np.zeros(5), np.eye(3), P, rig.width, rig.height)
        for P in (rig.P_left, rig.P_right)
    ]
    return StereoMatcher(params, *cams), cams


def test_flat_sea_disparity_is_fB_over_Z():
    frame = SeaSimulation(SeaScenario(hs=0.0, **SCENE)).frame(0.1)
    matcher, _ = _match(frame)
    result = matcher.compute(frame.left, frame.right)
    expected = frame.rig.focal_px * frame.rig.baseline_m / frame.truth_depth
    ok = result.valid & np.isfinite(expected) & (expected > 2)
    assert ok.mean() > 0.3
    rel = np.abs(result.disparity[ok] - expected[ok]) / expected[ok]
    assert np.median(rel) < 0.02, np.median(rel)


def _ground_ranges(frame, result) -> dict[tuple[int, int], float]:
    """Median horizontal range (m) from the rig centre per (depression 0.5 deg, azimuth 2 deg) bin."""
    pts = disparity_to_points(result.disparity, frame.rig.P_left, result.t, result.vertical)
    ok = np.isfinite(pts[..., 2])
    world = pts[ok] @ frame.R_world_optical.T + frame.camera_left_world
    centre = 0.5 * (frame.camera_left_world + frame.camera_right_world)
    d = world - centre
    r = np.hypot(d[:, 0], d[:, 1])
    dep = np.degrees(np.arctan2(-d[:, 2], r))
    az = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    keys = np.stack([np.floor(dep / 0.5), np.floor(az / 2.0)], 1).astype(int)
    out = {}
    for key in np.unique(keys, axis=0):
        sel = np.all(keys == key, axis=1)
        if sel.sum() >= 20:
            out[tuple(key)] = float(np.median(r[sel]))
    return out


def test_horizontal_and_vertical_rigs_give_the_same_ranges():
    ranges = {}
    for baseline in ('horizontal', 'vertical'):
        frame = SeaSimulation(SeaScenario(hs=0.3, baseline=baseline, **SCENE)).frame(0.1)
        matcher, _ = _match(frame)
        ranges[baseline] = _ground_ranges(frame, matcher.compute(frame.left, frame.right))
    common = sorted(set(ranges['horizontal']) & set(ranges['vertical']))
    assert len(common) > 30
    h = np.array([ranges['horizontal'][k] for k in common])
    v = np.array([ranges['vertical'][k] for k in common])
    rel = np.abs(h - v) / h
    assert np.median(rel) < 0.05, np.median(rel)


def test_unrectified_input_gives_the_disparity_of_the_rectified_one():
    frame = SeaSimulation(SeaScenario(hs=0.3, **SCENE)).frame(0.1)
    matcher, cams = _match(frame)
    reference = matcher.compute(frame.left, frame.right)
    # distort both images with a known lens: each distorted pixel takes the rectified image at
    # the undistorted position of that pixel
    D = np.array([-0.08, 0.02, 0.001, -0.0005, 0.0])
    K = frame.rig.K
    h, w = frame.left.shape[:2]
    u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    undist = cv2.undistortPoints(np.stack([u.ravel(), v.ravel()], 1)[:, None, :], K, D, P=K).reshape(h, w, 2)
    raw = [cv2.remap(img, undist[..., 0], undist[..., 1], cv2.INTER_LINEAR) for img in (frame.left, frame.right)]
    distorted = [CameraModel(c.K, D, c.R, c.P, c.width, c.height) for c in cams]
    result = StereoMatcher(StereoParams(disparity_range=64), *distorted).compute(*raw)
    ok = reference.valid & result.valid
    ok[:, :40] = False  # the left border the second camera does not see
    assert ok.mean() > 0.3
    assert np.median(np.abs(result.disparity[ok] - reference.disparity[ok])) < 0.5
    assert not StereoMatcher(StereoParams(disparity_range=64), *distorted).rectifier.passthrough
    assert matcher.rectifier.passthrough


def test_occluded_water_behind_crests_gets_low_confidence():
    """Stacked cameras (seed 001's rig): the lower one loses water behind crests; those truth-occluded
    pixels come out below 0.5 confidence far more often than visible water does."""
    frame = SeaSimulation(SeaScenario(hs=0.3, baseline='vertical', **SCENE)).frame(0.1)
    matcher, _ = _match(frame)
    result = matcher.compute(frame.left, frame.right)
    water = np.isfinite(frame.truth_disparity)
    occ = water & frame.truth_occlusion
    vis = water & ~frame.truth_occlusion & result.valid
    if occ.sum() < 20:
        pytest.fail(f'scene has only {occ.sum()} occluded pixels: make it steeper')
    assert (result.confidence[occ] < 0.5).mean() > (result.confidence[vis] < 0.5).mean()
