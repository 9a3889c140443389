"""The tank marker node as an adapter: search boxes from YAML, frames that never arrive, bad boxes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CameraInfo, Image

from wave_perception.bag.bagio import open_bag
from wave_perception.tank.tank_markers_node import TankMarkersNode
from wave_stereo_msgs.msg import MarkerArray, MarkerObservation

BAG = Path(__file__).resolve().parents[5] / 'bags' / 'tank'


@pytest.fixture(scope='module')
def messages():
    return [(c.topic, bytes(d)) for c, _, d in open_bag(BAG).messages()]


def _feed(node, messages, skip=()):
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
                node._on_image(side, deserialize_message(data, Image))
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
