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


RNG = np.random.default_rng(0)


def _matched(height: float, baseline: float, current: int) -> np.ndarray:
    """What a matcher with this range gives: the plane with 0.3 px noise, and water nearer than the
    range mismatched somewhere inside it (the clipped plane then fits as if it needed the range)."""
    d = _plane(height, baseline)
    out = d + RNG.normal(0.0, 0.3, d.shape)
    over = d >= current
    out[over] = RNG.uniform(0.6 * current, current, int(over.sum()))
    return out


def _settle(advisor: DisparityRangeAdvisor, height: float, baseline: float, frames: int = 60) -> list[int]:
    changes = []
    for _ in range(frames):
        new = advisor.update(_matched(height, baseline, advisor.current))
        if new is not None:
            changes.append(new)
    return changes


def test_a_12cm_rig_half_a_metre_up_settles_on_64():
    adv = DisparityRangeAdvisor()
    assert adv.current == 256  # the first frames match the whole plane
    assert _settle(adv, 0.5, 0.12) == [64] and 48 < adv.need(_plane(0.5, 0.12)) <= 64


def test_a_wide_rig_settles_on_its_nearest_water():
    adv = DisparityRangeAdvisor()
    need = adv.need(_plane(2.0, 1.1))
    assert _settle(adv, 2.0, 1.1) == [adv.current]
    assert adv.current == int(math.ceil(need / 16) * 16) and 112 <= adv.current <= 160


def test_a_clipped_plane_cannot_tell_how_short_its_range_is():
    """Why the advisor starts at its largest range: at 64 px a wide rig's plane reads about 64."""
    adv = DisparityRangeAdvisor()
    adv.current = 64
    assert adv.need(_matched(2.0, 1.1, 64)) < 1.1 * 64 < 0.7 * adv.need(_plane(2.0, 1.1))


@pytest.mark.parametrize('height, baseline', [(0.45, 0.12), (0.41, 0.12), (2.2, 1.1), (1.9, 1.1)])
def test_a_need_near_the_range_does_not_flip_it(height, baseline):
    """Seen through the graph before the hysteresis: 64 <-> 256 seventeen times in a 60 s replay."""
    adv = DisparityRangeAdvisor()
    assert len(_settle(adv, height, baseline, frames=400)) <= 2


def test_a_low_rig_gets_more():
    adv = DisparityRangeAdvisor()
    _settle(adv, 0.3, 0.12)
    assert 64 < adv.current < 256


def test_no_water_no_change_and_bad_settings_refused():
    adv = DisparityRangeAdvisor(frames=2, every=1)
    for _ in range(5):
        assert adv.update(np.full((H, W), np.nan)) is None
    with pytest.raises(ValueError):
        DisparityRangeAdvisor(margin=0.5)
