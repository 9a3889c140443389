"""wave_lines node: a frame waits for its horizon instead of falling back to the IMU (the node's
handlers are called directly; no ROS graph)."""
from __future__ import annotations

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Imu
from std_msgs.msg import Header
from stereo_msgs.msg import DisparityImage
from wave_stereo_msgs.msg import HorizonLine, TrackedWaveArray

from wave_perception.image_msgs import array_to_image
from wave_perception.wave_lines_node import WaveLinesNode

W, H, FX, B = 320, 180, 220.0, 0.12


@pytest.fixture
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def _node(**params) -> tuple[WaveLinesNode, list]:
    node = WaveLinesNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    out: list = []
    node.pub.publish = out.append
    for side in ('left', 'right'):
        info = CameraInfo(width=W, height=H)
        info.p = [FX, 0.0, W / 2, -FX * B if side == 'right' else 0.0, 0.0, FX, H / 2, 0.0, 0.0, 0.0, 1.0, 0.0]
        node._on_info(side, info)
    return node, out


def _frame(node: WaveLinesNode, sec: int) -> None:
    header = Header(stamp=Time(sec=sec), frame_id='stereo_left_optical')
    disp = np.full((H, W), -1.0, np.float32)   # all invalid: no lines, but a frame all the same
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
    assert out == []                       # the IMU is there, but the horizon of this frame may come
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
    assert not node.expect_horizon
    node.destroy_node()


def test_no_horizon_node_means_no_wait(ros):
    node, out = _node(horizon_wait=30.0)   # no horizon publisher, none expected
    _imu(node, 5)
    _frame(node, 5)
    assert len(out) == 1 and out[0].reference == TrackedWaveArray.REFERENCE_IMU
    node.destroy_node()
