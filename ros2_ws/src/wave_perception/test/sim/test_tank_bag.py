"""``./wave sim tank`` bags: streamed into large chunks, raw or compressed images, readable back."""

from __future__ import annotations

import numpy as np
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CompressedImage, Image

from wave_perception.bag.bagio import bag_topics, open_bag
from wave_perception.ros.images import compressed_to_rgb, image_to_array
from wave_perception.sim.tank import TankScenario, TankSimulation
from wave_perception.sim.tank_bag import write_tank_bag

SCENE = TankScenario(small=True, duration_s=0.3, start_ns=1_767_225_600_000_000_000)


def _first_left(bag, topic, msgtype):
    reader = open_bag(bag)
    conn = [c for c in reader.connections if c.topic == topic]
    _, _, data = next(reader.messages(connections=conn))
    return deserialize_message(bytes(data), msgtype)


def test_raw_bag_is_written_in_large_chunks_that_keep_only_what_changed(tmp_path):
    counts = write_tank_bag(SCENE, tmp_path / 'raw', still_s=0.1, progress=False)
    assert counts['/tank/left/image_raw'] == counts['/truth/probe'] == 12
    (mcap,) = (tmp_path / 'raw').glob('*.mcap')
    chunks = make_reader(open(mcap, 'rb')).get_summary().chunk_indexes
    pixels = 12 * 2 * 960 * 540 * 3
    # rosbags alone closes a chunk every ~1 MB (one or more per image); here all 24 images share
    # one, and the static background is stored about once rather than 24 times
    assert len(chunks) == 1
    assert mcap.stat().st_size < 0.2 * pixels
    first = TankSimulation(SCENE.still()).frames(1)
    img = _first_left(tmp_path / 'raw', '/tank/left/image_raw', Image)
    np.testing.assert_array_equal(image_to_array(img), next(first).left)


def test_jpeg_bag_holds_compressed_images_close_to_the_rendered_ones(tmp_path):
    write_tank_bag(SCENE, tmp_path / 'jpg', still_s=0.1, progress=False, image_format='jpeg', jpeg_quality=90)
    topics = bag_topics(open_bag(tmp_path / 'jpg'))
    assert topics['/tank/left/image_raw/compressed'].msgtype == 'sensor_msgs/msg/CompressedImage'
    assert topics['/tank/right/image_raw/compressed'].count == 12
    assert '/tank/left/image_raw' not in topics
    msg = _first_left(tmp_path / 'jpg', '/tank/left/image_raw/compressed', CompressedImage)
    assert msg.format == 'rgb8; jpeg compressed bgr8' and msg.header.frame_id == 'tank_left_optical'
    rendered = next(TankSimulation(SCENE.still()).frames(1)).left
    assert np.abs(compressed_to_rgb(msg).astype(int) - rendered).mean() < 3
