"""wave_perception.waves.motion_reference: which motion reference a frame's wave lines use (no ROS graph)."""

from __future__ import annotations

import math

import pytest
from scipy.spatial.transform import Rotation

from wave_perception.geometry.sea_plane import CameraModel, attitude_from_horizon
from wave_perception.waves.motion_reference import HorizonWait, MotionReference

CAM = CameraModel(fx=440.0, fy=440.0, cx=319.5, cy=179.5, baseline=0.12, camera_height=0.5)
MS = 1_000_000
LEVEL = (0.0, 0.0, 0.0, 1.0)  # IMU body level (ENU/FLU, x y z w)


def test_auto_prefers_a_fresh_horizon_then_the_imu_then_nothing():
    ref = MotionReference('auto', horizon_max_age_s=0.15)
    assert ref.select(1000 * MS, CAM) == ('none', None)
    ref.add_imu(1000 * MS, LEVEL)
    used, line = ref.select(1000 * MS, CAM)
    assert used == 'imu' and line is not None
    ref.add_horizon(990 * MS, 0.01, 120.0)
    assert ref.select(1000 * MS, CAM) == ('horizon', (0.01, 120.0))
    # 0.2 s later the horizon is stale (max age 0.15 s) and the IMU too old (50 ms): nothing
    assert ref.select(1200 * MS, CAM) == ('none', None)


def test_invalid_horizon_is_not_used_and_the_nearest_fresh_one_is():
    ref = MotionReference('horizon', horizon_max_age_s=0.15)
    ref.add_horizon(1000 * MS, 0.0, 100.0, valid=False)
    assert ref.select(1000 * MS, CAM) == ('none', None)
    ref.add_horizon(900 * MS, 0.0, 110.0)
    ref.add_horizon(1040 * MS, 0.0, 111.0)
    assert ref.select(1000 * MS, CAM) == ('horizon', (0.0, 111.0))


def test_a_frame_waits_for_its_horizon_only_while_it_may_still_come():
    ref = MotionReference('auto')
    up = dict(publisher_seen=True)
    # only while a horizon node is up
    assert not ref.horizon_pending(1000 * MS)
    assert ref.horizon_pending(1000 * MS, **up)
    ref.add_horizon(1000 * MS, 0.0, 100.0)
    assert not ref.horizon_pending(1000 * MS, **up) and not ref.horizon_pending(900 * MS, **up)
    assert ref.horizon_pending(1100 * MS, **up)
    assert not ref.horizon_pending(1100 * MS)  # its node is gone: nothing will come
    # an invalid horizon of the frame still settles it (the frame then uses the IMU or nothing)
    ref.add_horizon(1100 * MS, 0.0, 0.0, valid=False)
    assert not ref.horizon_pending(1100 * MS, **up)
    # a late horizon of an older frame does not move the newest back
    ref.add_horizon(1050 * MS, 0.0, 100.0)
    assert not ref.horizon_pending(1100 * MS, **up)
    # a frame that waited behind 100 newer horizons still finds its own
    for k in range(100):
        ref.add_horizon((1200 + 100 * k) * MS, 0.0, 100.0 + k)
    assert ref.select(1200 * MS, CAM) == ('horizon', (0.0, 100.0))
    for mode in ('imu', 'none'):
        other = MotionReference(mode)
        assert not other.horizon_pending(1000 * MS, publisher_seen=True)


def test_held_frames_go_on_in_order_once_their_horizon_came_or_they_waited_too_long():
    ref = MotionReference('auto')
    wait = HorizonWait(ref, wait_s=1.0, max_frames=3)
    for k, stamp in enumerate((100, 200, 300)):
        wait.add(stamp * MS, f'f{stamp}', now_s=10.0 + 0.01 * k)
    assert wait.release(10.1, publisher_seen=True) == []
    ref.add_horizon(200 * MS, 0.0, 100.0)
    assert wait.release(10.1, publisher_seen=True) == ['f100', 'f200']
    assert len(wait) == 1
    assert wait.release(11.1, publisher_seen=True) == ['f300']  # waited 1 s
    # no horizon node up: nothing waits
    wait.add(400 * MS, 'f400', now_s=12.0)
    assert wait.release(12.0, publisher_seen=False) == ['f400']
    # more than max_frames waiting: the oldest goes on
    for stamp in (500, 600, 700, 800):
        wait.add(stamp * MS, f'f{stamp}', now_s=13.0)
    assert wait.release(13.0, publisher_seen=True) == ['f500']


def test_waiting_for_the_first_horizon_ends_with_it_or_with_one_timeout():
    ref = MotionReference('auto')
    wait = HorizonWait(ref, wait_s=1.0, max_frames=30, expect_first=True)
    wait.add(100 * MS, 'a', now_s=0.0)
    assert wait.release(0.5, publisher_seen=False) == []  # no publisher discovered yet: waits
    assert wait.release(1.0, publisher_seen=False) == ['a']
    assert wait.gave_up_first and not wait.expect_first
    wait.add(200 * MS, 'b', now_s=2.0)
    assert wait.release(2.0, publisher_seen=False) == ['b']  # no second wait
    other = HorizonWait(ref, wait_s=1.0, max_frames=30, expect_first=True)
    other.horizon_arrived()
    assert not other.expect_first and not other.gave_up_first
    with pytest.raises(ValueError, match='horizon_wait'):
        HorizonWait(ref, wait_s=-1.0, max_frames=30)


def test_modes_ignore_the_other_reference():
    h = MotionReference('horizon')
    h.add_imu(0, LEVEL)
    assert h.select(0, CAM) == ('none', None)
    i = MotionReference('imu')
    i.add_horizon(0, 0.0, 100.0)
    assert i.select(0, CAM) == ('none', None)
    i.add_imu(0, LEVEL)
    assert i.select(0, CAM)[0] == 'imu'
    n = MotionReference('none')
    n.add_horizon(0, 0.0, 100.0)
    n.add_imu(0, LEVEL)
    assert n.select(0, CAM) == ('none', None)


def test_imu_attitude_becomes_the_camera_horizon_with_mounting_and_clock_offset():
    # the camera looks 8 deg down from a level IMU; the IMU clock runs 30 ms ahead of the camera's
    ref = MotionReference('imu', mount_pitch=math.radians(8.0), imu_time_offset_ns=30 * MS)
    ref.add_imu(1000 * MS, LEVEL)  # 30 ms before the frame on the IMU clock: too early
    ref.add_imu(1030 * MS, Rotation.from_euler('x', 2.0, degrees=True).as_quat())  # the frame's sample
    used, line = ref.select(1000 * MS, CAM)
    assert used == 'imu'
    # independent check: rays through the returned horizon are horizontal in the world. Optical
    # ray -> camera body FLU -> IMU body (camera pitched 8 deg down) -> world (IMU rolled 2 deg)
    r_imu_cam = Rotation.from_euler('y', 8.0, degrees=True)
    r_world_imu = Rotation.from_euler('x', 2.0, degrees=True)
    for u in (0.0, 319.5, 639.0):
        v = line[0] * u + line[1]
        x, y = (u - CAM.cx) / CAM.fx, (v - CAM.cy) / CAM.fy
        ray = r_world_imu.apply(r_imu_cam.apply([1.0, -x, -y]))
        assert abs(ray[2]) / math.hypot(ray[0], ray[1]) < 1e-9
    # and it is the horizon of a camera rolled ~2 deg (right side down) and looking 8 deg down
    roll, pitch_up = attitude_from_horizon(line[0], line[1], CAM)
    assert 1.9 < math.degrees(roll) < 2.1 and -8.1 < math.degrees(pitch_up) < -7.9


def test_bad_mode_is_refused():
    with pytest.raises(ValueError, match='reference'):
        MotionReference('gps')
