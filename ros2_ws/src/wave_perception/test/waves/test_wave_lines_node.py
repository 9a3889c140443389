"""wave_lines node: a frame waits for its horizon instead of falling back to the IMU (the node's
handlers are called directly; no ROS graph)."""

from __future__ import annotations

import time

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Imu
from std_msgs.msg import Header
from stereo_msgs.msg import DisparityImage

from wave_perception.ros.images import array_to_image
from wave_perception.waves.wave_lines_node import WaveLinesNode
from wave_stereo_msgs.msg import HorizonLine, TrackedWaveArray

W, H, FX, B = 320, 180, 220.0, 0.12


def _info(node: WaveLinesNode, side: str) -> None:
    info = CameraInfo(width=W, height=H)
    info.p = [FX, 0.0, W / 2, -FX * B if side == 'right' else 0.0, 0.0, FX, H / 2, 0.0, 0.0, 0.0, 1.0, 0.0]
    node._on_info(side, info)


def _node(with_infos: bool = True, **params) -> tuple[WaveLinesNode, list]:
    node = WaveLinesNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    out: list = []
    node.pub.publish = out.append
    for side in ('left', 'right') if with_infos else ():
        _info(node, side)
    return node, out


def _frame(node: WaveLinesNode, sec: int) -> None:
    header = Header(stamp=Time(sec=sec), frame_id='stereo_left_optical')
    disp = np.full((H, W), -1.0, np.float32)  # all invalid: no lines, but a frame all the same
    msg = DisparityImage(header=header, f=FX, t=B, min_disparity=0.0, max_disparity=64.0, delta_d=1 / 16)
    msg.image = array_to_image(disp, '32FC1', header)
    node._pair('left', sec * 10**9, msg)
    node._pair('right', sec * 10**9, array_to_image(np.zeros((H, W), np.float32), '32FC1', header))


def _imu(node: WaveLinesNode, sec: int) -> None:
    imu = Imu(header=Header(stamp=Time(sec=sec)))
    imu.orientation.w = 1.0
    node._on_imu(imu)


def _horizon(node: WaveLinesNode, sec: int) -> None:
    node._on_horizon(HorizonLine(header=Header(stamp=Time(sec=sec)), valid=True, slope=0.0, intercept=60.0))


def test_a_frame_waits_for_its_horizon_when_one_is_expected(ros):
    node, out = _node(expect_horizon=True, horizon_wait=30.0)
    _imu(node, 5)
    _frame(node, 5)
    assert out == []  # the IMU is there, but the horizon of this frame may come
    _horizon(node, 5)
    assert len(out) == 1 and out[0].reference == TrackedWaveArray.REFERENCE_HORIZON
    assert out[0].header.stamp.sec == 5
    # the next frame's horizon is already in: no wait
    _horizon(node, 6)
    _imu(node, 6)
    _frame(node, 6)
    assert len(out) == 2 and out[1].reference == TrackedWaveArray.REFERENCE_HORIZON
    node.destroy_node()


def test_without_its_horizon_a_frame_goes_on_with_the_imu_after_the_wait(ros):
    node, out = _node(expect_horizon=True, horizon_wait=0.0)
    _imu(node, 5)
    _frame(node, 5)
    assert len(out) == 1 and out[0].reference == TrackedWaveArray.REFERENCE_IMU
    # that wait timed out: the node stops expecting a horizon node that never published
    assert not node.waiting.expect_first
    node.destroy_node()


def test_frames_waiting_for_one_late_horizon_go_on_in_order(ros):
    node, out = _node(horizon_wait=30.0)
    node.count_publishers = lambda topic: 1  # a horizon node is up
    for sec in (5, 6, 7):
        _imu(node, sec)
        _frame(node, sec)
    assert out == []
    _horizon(node, 6)  # frames 5 and 6 are settled; 7 waits on
    assert [m.header.stamp.sec for m in out] == [5, 6]
    assert node.drops.total == 0  # none hit the stamp-not-newer drop
    _horizon(node, 7)
    assert [m.header.stamp.sec for m in out] == [5, 6, 7]
    assert [m.reference for m in out] == [TrackedWaveArray.REFERENCE_IMU] + [TrackedWaveArray.REFERENCE_HORIZON] * 2
    node.destroy_node()


def test_the_timer_lets_a_frame_go_when_its_horizon_is_late(ros):
    node, out = _node(expect_horizon=True, horizon_wait=0.05)
    _imu(node, 5)
    _frame(node, 5)
    assert out == []
    time.sleep(0.06)
    node._flush_waiting()  # what the node's 50 Hz timer calls
    assert len(out) == 1 and out[0].reference == TrackedWaveArray.REFERENCE_IMU
    node.destroy_node()


def test_no_horizon_node_means_no_wait(ros):
    node, out = _node(horizon_wait=30.0)  # no horizon publisher, none expected
    node.count_publishers = lambda topic: 0  # a stale participant of an earlier test must not count
    _imu(node, 5)
    _frame(node, 5)
    assert len(out) == 1 and out[0].reference == TrackedWaveArray.REFERENCE_IMU
    node.destroy_node()


def test_frames_before_the_camera_infos_wait_for_them_in_order(ros):
    """At the start of a replay the first disparity can come before the best-effort camera_infos:
    it waits for both, in order, instead of being dropped; beyond the holder's 10, the oldest go."""
    node, out = _node(with_infos=False, expect_horizon=False)
    for sec in (1, 2):
        _frame(node, sec)
    _info(node, 'left')
    assert out == [] and node.drops.total == 0  # the right camera_info says which axis the disparity is on
    _info(node, 'right')
    assert [m.header.stamp.sec for m in out] == [1, 2] and node.drops.total == 0
    node.destroy_node()
    node, out = _node(with_infos=False, expect_horizon=False)
    for sec in range(1, 13):
        _frame(node, sec)
    _info(node, 'left')
    _info(node, 'right')
    assert [m.header.stamp.sec for m in out] == list(range(3, 13)) and node.drops.total == 2
    node.destroy_node()
