"""The tank marker node as an adapter: search boxes from YAML, frames that never arrive, bad boxes,
compressed images and corrupt frames."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from wave_perception.bag.bagio import open_bag
from wave_perception.ros.images import array_to_compressed, image_to_array
from wave_perception.tank.tank_markers_node import TankMarkersNode
from wave_stereo_msgs.msg import MarkerArray, MarkerObservation

BAG = Path(__file__).resolve().parents[5] / 'bags' / 'tank'


@pytest.fixture(scope='module')
def messages():
    return [(c.topic, bytes(d)) for c, _, d in open_bag(BAG).messages()]


def _feed(node, messages, skip=(), convert=None):
    """The bag's camera messages into the node (frames in ``skip`` left out, each image through
    ``convert(frame, side, image)`` if given); the MarkerArrays it publishes."""
    got = []
    node.pub.publish = got.append
    frame = -1
    for topic, data in messages:
        if topic == '/tank/right/camera_info':
            node._on_info(deserialize_message(data, CameraInfo))
        elif topic in ('/tank/left/image_raw', '/tank/right/image_raw'):
            side = topic.split('/')[2]
            frame += side == 'left'
            if frame not in skip:
                image = deserialize_message(data, Image)
                node._on_image(side, convert(frame, side, image) if convert else image)
    return got


def test_boxes_from_yaml_name_the_markers_and_dropped_frames_are_interpolated(ros, messages, tmp_path):
    truth = next(deserialize_message(d, MarkerArray) for t, d in messages if t == '/truth/markers')
    boxes = {
        f'buoy{i}': {'left': [m.u_left, m.v_left], 'right': [m.u_right, m.v_right]} for i, m in enumerate(truth.markers)
    }
    path = tmp_path / 'boxes.yaml'
    path.write_text(yaml.safe_dump(boxes))
    node = TankMarkersNode(parameter_overrides=[Parameter('boxes_file', value=str(path))])
    got = _feed(node, messages, skip={60, 61})  # two frames never arrive
    assert [m.name for m in got[0].markers] == list(boxes)
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got])
    assert np.all(np.diff(stamps) > 0) and np.max(np.diff(stamps)) < 40_000_000  # no hole in time
    status = np.array([[m.status for m in msg.markers] for msg in got])
    assert (status == MarkerObservation.STATUS_INTERPOLATED).any()
    assert (status == MarkerObservation.STATUS_LOST).sum() == 0
    # the one drop is the two missing frames: the first pair, which comes before the bag's first
    # camera_info, waited for it
    assert list(node.drops.counts.values()) == [1], node.drops.counts
    assert 'never arrived' in next(iter(node.drops.counts))[1]
    node.destroy_node()


def test_bad_box_file_is_one_clear_error(ros, tmp_path):
    path = tmp_path / 'boxes.yaml'
    path.write_text('M1: {left: [10, 20]}\n')
    with pytest.raises(ValueError, match='right'):
        TankMarkersNode(parameter_overrides=[Parameter('boxes_file', value=str(path))])


def test_jpeg_frames_are_tracked_and_a_corrupt_frame_is_a_missing_one(ros, messages):
    """bags/tank as image_transport's compressed topics (JPEG, quality 95); frame 80's left
    image truncated and frame 81's a 16-bit PNG: both counted, the node keeps going, and they are
    missing frames for the tracker (interpolated), not holes in the published series."""

    def compress(frame, side, raw):
        msg = array_to_compressed(image_to_array(raw), 'rgb8', 'jpeg', 95, raw.header)
        if frame == 80 and side == 'left':
            msg.data = bytes(msg.data)[: len(msg.data) // 2]
        if frame == 81 and side == 'right':
            _, png = cv2.imencode('.png', image_to_array(raw).astype(np.uint16) * 256)
            msg = CompressedImage(header=raw.header, format='rgb8; png compressed bgr8', data=png.tobytes())
        return msg

    node = TankMarkersNode()
    got = _feed(node, messages, convert=compress)
    n_frames = sum(t == '/tank/left/image_raw' for t, _ in messages)
    truth = {
        m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: m
        for m in (deserialize_message(d, MarkerArray) for t, d in messages if t == '/truth/markers')
    }
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
    assert stamps == sorted(truth)[: len(stamps)] and len(stamps) == n_frames - 6  # every frame, max_gap + 1 late
    status = np.array([[m.status for m in msg.markers] for msg in got])
    assert (status[80:82] == MarkerObservation.STATUS_INTERPOLATED).all()
    reasons = {reason: n for (_, reason), n in node.drops.counts.items()}
    assert sorted(reasons.values()) == [1, 1], reasons
    assert any('truncated' in r for r in reasons) and any('16-bit' in r for r in reasons)
    # JPEG at quality 95 costs little: every marker's elevation within 6 mm RMS of the truth, the
    # bound the raw bag meets end to end (tests/test_tank_e2e.py)
    err = np.array(
        [[m.elevation - t.elevation for m, t in zip(msg.markers, truth[s].markers)] for msg, s in zip(got, stamps)]
    )
    ok = status == MarkerObservation.STATUS_MEASURED
    for j in range(err.shape[1]):
        assert np.sqrt(np.mean(err[ok[:, j], j] ** 2)) < 6e-3, j
    node.destroy_node()
