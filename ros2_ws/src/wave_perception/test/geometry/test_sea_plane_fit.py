"""The sea plane in a disparity map: the camera height it implies and its affine fit, against exact
plane disparities and the simulator's rendered truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wave_perception.geometry.sea_plane import (
    CameraHeightFilter,
    CameraModel,
    attitude_from_horizon,
    camera_height_from_disparity,
    camera_rotation,
    fit_sea_plane_disparity,
)
from wave_perception.sim.sea import SeaScenario, SeaSimulation

W, H = 640, 360


def _plane(camera: CameraModel, roll: float, pitch: float) -> np.ndarray:
    """Exact disparity of the mean water plane (NaN above the horizon)."""
    vv, uu = np.mgrid[0:H, 0:W].astype(float)
    r = np.stack([(uu - camera.cx) / camera.fx, (vv - camera.cy) / camera.fy, np.ones_like(uu)], -1)
    dz = (r @ camera_rotation(roll, pitch).T)[..., 2]
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.where(dz < 0, -camera.disparity_focal * camera.baseline * dz / camera.camera_height, np.nan)


@pytest.mark.parametrize('height, baseline, roll_deg, pitch_deg', [(0.5, 0.12, 0.0, -8.0), (2.0, 1.1, 3.0, -12.0)])
def test_height_and_plane_from_an_exact_sea(height, baseline, roll_deg, pitch_deg):
    cam = CameraModel(440.0, 440.0, W / 2 - 0.5, H / 2 - 0.5, baseline, height)
    roll, pitch = math.radians(roll_deg), math.radians(pitch_deg)
    d = _plane(cam, roll, pitch)
    assert camera_height_from_disparity(d, cam, roll, pitch) == pytest.approx(height, rel=1e-9)
    a, b, c = fit_sea_plane_disparity(d)
    vv, uu = np.mgrid[0:H:7, 0:W:7]
    ok = np.isfinite(d[vv, uu])
    assert np.abs(a * uu + b * vv + c - d[vv, uu])[ok].max() < 1e-6


def test_plane_fit_ignores_mismatches_and_crests():
    cam = CameraModel(440.0, 440.0, W / 2, H / 2, 0.12, 0.5)
    d = _plane(cam, 0.0, math.radians(-8.0))
    rng = np.random.default_rng(1)
    noisy = d + rng.normal(0, 0.2, d.shape)
    bad = rng.random(d.shape) < 0.15
    noisy[bad] = rng.uniform(0, 64, bad.sum())  # 15 % of the water mismatched anywhere in the range
    a, b, c = fit_sea_plane_disparity(noisy)
    a0, b0, c0 = fit_sea_plane_disparity(d)
    bottom = lambda a, b, c: a * (W - 1) + b * (H - 1) + c  # noqa: E731
    assert bottom(a, b, c) == pytest.approx(bottom(a0, b0, c0), rel=0.02)
    assert fit_sea_plane_disparity(np.full((H, W), np.nan)) is None


@pytest.mark.parametrize('hs', [0.02, 0.3])
def test_height_from_the_rendered_sea(hs):
    """On the simulator's truth disparity, with the exact horizon, each frame's estimate against the
    left camera's height above mean water that frame (heave included): within 3 % on a calm sea; on
    Hs 0.3 m seen from 0.5 m it reads high, by 1-2 sigma of the elevation (0.07-0.14 m: the visible
    water lies below the mean, see docs/waves.md#camera-height), never low."""
    sc = SeaScenario(hs=hs, tp=3.0, width=W, height=H, duration=1.0, rate_hz=5.0, seed=4, camera_height=0.5)
    for fr in SeaSimulation(sc).frames():
        p = fr.rig.P_left
        cam = CameraModel(p[0, 0], p[1, 1], p[0, 2], p[1, 2], sc.baseline_length, 0.5)
        roll, pitch = attitude_from_horizon(*fr.horizon, cam)
        est = camera_height_from_disparity(fr.truth_disparity, cam, roll, pitch)
        true = float(fr.camera_left_world[2])
        assert est == pytest.approx(true, rel=0.03, abs=2.0 * hs / 4.0)
        assert est >= true - 0.01


def test_height_filter_is_a_windowed_median():
    f = CameraHeightFilter(window=3)
    assert math.isnan(f.value)
    for h in (1.0, 5.0, float('nan'), 2.0, -1.0):
        f.add(h)
    assert f.value == 2.0
    for h in (3.0, 3.0):
        f.add(h)
    assert f.value == 3.0
    with pytest.raises(ValueError):
        CameraHeightFilter(window=0)
