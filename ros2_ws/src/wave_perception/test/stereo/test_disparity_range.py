"""The disparity range from the sea plane a rig sees (stereo.disparity_range), on exact plane maps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wave_perception.geometry.sea_plane import CameraModel, camera_rotation
from wave_perception.stereo.disparity_range import DisparityRangeAdvisor

W, H = 640, 360


def _plane(height: float, baseline: float, pitch_deg: float = -8.0, limit: float = math.inf) -> np.ndarray:
    cam = CameraModel(440.0, 440.0, W / 2, H / 2, baseline, height)
    vv, uu = np.mgrid[0:H, 0:W].astype(float)
    r = np.stack([(uu - cam.cx) / cam.fx, (vv - cam.cy) / cam.fy, np.ones_like(uu)], -1)
    dz = (r @ camera_rotation(0.0, math.radians(pitch_deg)).T)[..., 2]
    with np.errstate(invalid='ignore', divide='ignore'):
        d = np.where(dz < 0, -440.0 * baseline * dz / height, np.nan)
    return np.where(d < limit, d, np.nan)  # what a matcher with this range can match


def _settle(advisor: DisparityRangeAdvisor, height: float, baseline: float, frames: int = 60) -> list[int]:
    changes = []
    for _ in range(frames):
        new = advisor.update(_plane(height, baseline, limit=advisor.current))
        if new is not None:
            changes.append(new)
    return changes


def test_a_12cm_rig_half_a_metre_up_keeps_64():
    adv = DisparityRangeAdvisor(64)
    assert _settle(adv, 0.5, 0.12) == [] and adv.current == 64
    assert 48 < adv.need(_plane(0.5, 0.12)) <= 64


def test_a_wide_rig_opens_the_range_then_settles_on_its_nearest_water():
    adv = DisparityRangeAdvisor(64)
    need = adv.need(_plane(2.0, 1.1))  # with the whole plane matched
    changes = _settle(adv, 2.0, 1.1)
    assert changes[0] == 256 and changes[-1] == adv.current
    assert adv.current == int(math.ceil(need / 16) * 16) and 128 <= adv.current <= 160


def test_a_low_rig_gets_more_and_a_too_large_range_shrinks():
    adv = DisparityRangeAdvisor(64)
    _settle(adv, 0.3, 0.12)
    assert adv.current > 64
    adv = DisparityRangeAdvisor(256)
    assert _settle(adv, 0.5, 0.12) == [64]


def test_no_water_no_change_and_bad_settings_refused():
    adv = DisparityRangeAdvisor(64, frames=2, every=1)
    for _ in range(5):
        assert adv.update(np.full((H, W), np.nan)) is None
    with pytest.raises(ValueError):
        DisparityRangeAdvisor(64, margin=0.5)
