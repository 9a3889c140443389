"""The disparity node as an adapter: message conversion, output fields, bad input dropped."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from wave_perception.ros.images import array_to_image, image_to_array
from wave_perception.stereo.disparity_node import DisparityNode
from wave_perception.stereo.matcher import rectified_camera_pair

FX, B, W, H = 400.0, 0.12, 320, 180


def _texture(seed: int, w: int, h: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    import cv2

    t = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 1.2)
    return cv2.normalize(t, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


def _pair(disparity: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A fronto-parallel textured plane at constant disparity (integer px, exact shift)."""
    tex = _texture(seed, W + 64, H)
    d = int(disparity)
    left = tex[:, 32 : 32 + W]
    right = tex[:, 32 + d : 32 + d + W]
    return np.dstack([left] * 3), np.dstack([right] * 3)


def _infos(width=W, height=H):
    first, second = rectified_camera_pair(FX, FX, width / 2, height / 2, B, width, height)
    from sensor_msgs.msg import CameraInfo

    msgs = []
    for cam in (first, second):
        m = CameraInfo(width=width, height=height, distortion_model='plumb_bob')
        m.k, m.d, m.r, m.p = (
            list(map(float, cam.K.ravel())),
            list(map(float, cam.D)),
            list(map(float, cam.R.ravel())),
            list(map(float, cam.P.ravel())),
        )
        msgs.append(m)
    return msgs


def _header(i: int) -> Header:
    return Header(stamp=Time(sec=100 + i, nanosec=5), frame_id='stereo_left_optical')


class Capture:
    def __init__(self, node: DisparityNode) -> None:
        self.disparity, self.confidence = [], []
        node.disparity_pub.publish = self.disparity.append
        node.confidence_pub.publish = self.confidence.append


def _feed(node, left, right, header, encoding='rgb8'):
    lm = array_to_image(left, encoding, header) if isinstance(left, np.ndarray) else left
    rm = array_to_image(right, encoding, header) if isinstance(right, np.ndarray) else right
    lm.header = header
    rm.header = header
    node._on_image('left', lm)
    node._on_image('right', rm)


def test_good_pair_gives_disparity_with_left_header_and_fields(ros):
    node = DisparityNode()
    cap = Capture(node)
    for side, info in zip(('left', 'right'), _infos()):
        node._on_info(side, info)
    left, right = _pair(12)
    _feed(node, left, right, _header(0))
    assert len(cap.disparity) == 1 and len(cap.confidence) == 1
    msg = cap.disparity[0]
    assert msg.header == _header(0)
    assert msg.f == pytest.approx(FX) and msg.t == pytest.approx(B)
    assert msg.image.encoding == '32FC1' and msg.delta_d == pytest.approx(1 / 16)
    disp = image_to_array(msg.image)
    inner = disp[20:-20, 80:-20]
    valid = inner >= msg.min_disparity
    assert valid.mean() > 0.9
    assert np.median(inner[valid]) == pytest.approx(12.0, abs=0.25)
    conf = image_to_array(cap.confidence[0])
    assert conf.dtype == np.float32 and conf.min() >= 0 and conf.max() <= 1
    assert np.median(conf[20:-20, 80:-20]) > 0.5
    node.destroy_node()


def test_a_pair_before_its_camera_info_waits_for_it(ros):
    # a replay's first pair usually arrives before the first camera_info; it is not lost
    node = DisparityNode()
    cap = Capture(node)
    left, right = _pair(12)
    _feed(node, left, right, _header(0))
    infos = _infos()
    node._on_info('left', infos[0])
    assert cap.disparity == []
    node._on_info('right', infos[1])
    assert len(cap.disparity) == 1 and cap.disparity[0].header == _header(0)
    assert node.drops.total == 0
    node.destroy_node()


@pytest.mark.parametrize('depth, expected', [(None, 5), (100, 20)])
def test_one_camera_stalling_is_waited_for_as_deep_as_the_input_queue(ros, depth, expected):
    # a replay's reliable reader can hold one camera back for seconds (a repaired sample) while
    # the other flows on: the unpaired images wait as deep as the input queue; live (5) the
    # older ones are dropped, and counted
    params = [] if depth is None else [Parameter('input_queue_depth', value=depth)]
    node = DisparityNode(parameter_overrides=params)
    cap = Capture(node)
    for side, info in zip(('left', 'right'), _infos()):
        node._on_info(side, info)
    left, right = _pair(8)

    def at_10hz(i: int) -> Header:
        return Header(stamp=Time(sec=100 + i // 10, nanosec=(i % 10) * 100_000_000), frame_id='stereo_left_optical')

    for i in range(20):
        node._on_image('left', array_to_image(left, 'rgb8', at_10hz(i)))
    for i in range(20):
        node._on_image('right', array_to_image(right, 'rgb8', at_10hz(i)))
    assert len(cap.disparity) == expected
    stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in cap.disparity]
    assert stamps == sorted(stamps)
    if expected < 20:
        assert node.drops.total >= 20 - expected
        assert any('without its partner' in reason for _, reason in node.drops.counts)
    else:
        assert node.drops.total == 0
    node.destroy_node()


def test_bad_inputs_are_dropped_counted_and_the_node_keeps_running(ros):
    node = DisparityNode()
    cap = Capture(node)
    left, right = _pair(10)
    # 1. no camera_info yet: the pair waits for it, and is dropped when a newer one replaces it
    _feed(node, left, right, _header(1))
    assert node.drops.total == 0
    _feed(node, left, right, _header(2))
    # 2. uncalibrated camera_info (K[0] == 0): the waiting pair is processed with it
    bad_infos = _infos()
    bad_infos[0].k = [0.0] * 9
    for side, info in zip(('left', 'right'), bad_infos):
        node._on_info(side, info)
    for side, info in zip(('left', 'right'), _infos()):
        node._on_info(side, info)
    # 3. mismatched sizes
    _feed(node, left, right[:, :-8], _header(3))
    # 4. unknown encoding
    weird = array_to_image(left, 'rgb8', _header(4))
    weird.encoding = 'yuv422'
    _feed(node, weird, array_to_image(right, 'rgb8', _header(4)), _header(4))
    # 5. NaN image
    nan_left = left[:, :, 0].astype(np.float32) / 255
    nan_left[10, 10] = np.nan
    _feed(node, nan_left, right[:, :, 0].astype(np.float32) / 255, _header(5), encoding='32FC1')
    # 6. empty image
    empty = array_to_image(left, 'rgb8', _header(6))
    empty.height = empty.width = 0
    empty.data = b''
    _feed(node, empty, array_to_image(right, 'rgb8', _header(6)), _header(6))
    assert cap.disparity == []
    reasons = ' | '.join(r for _, r in node.drops.counts)
    assert node.drops.total == 6, reasons
    for needle in ('camera_info', 'K', 'left is', 'yuv422', 'NaN', 'empty'):
        assert needle in reasons, (needle, reasons)
    # still alive: the next good pair is processed
    _feed(node, left, right, _header(7))
    assert len(cap.disparity) == 1 and cap.disparity[0].header == _header(7)
    node.destroy_node()


def test_calibration_change_rebuilds_the_matcher(ros):
    node = DisparityNode()
    cap = Capture(node)
    for side, info in zip(('left', 'right'), _infos()):
        node._on_info(side, info)
    left, right = _pair(8)
    _feed(node, left, right, _header(10))
    first = node._matcher
    _feed(node, left, right, _header(11))
    assert node._matcher is first  # cached
    infos = _infos()
    infos[1].p = list(infos[1].p)
    infos[1].p[3] = -FX * 2 * B  # baseline doubled
    for side, info in zip(('left', 'right'), infos):
        node._on_info(side, info)
    _feed(node, left, right, _header(12))
    assert node._matcher is not first
    assert cap.disparity[-1].t == pytest.approx(2 * B)
    node.destroy_node()
