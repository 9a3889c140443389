"""The horizon node as an adapter, on real infrared frames with ground truth."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo
from std_msgs.msg import Header

from horizon_imu.horizon import HorizonDetector, line_from_attitude
from horizon_imu.horizon_node import HorizonNode
from wave_perception.ros.images import array_to_image

DATA = Path(os.environ['WAVE_SHARED']) / 'data' / 'horizon_ir'


def _truth(n: int):
    rows = [json.loads(line) for line in (DATA / 'ground_truth.jsonl').read_text().splitlines()[:n]]
    out = []
    for row in rows:
        u, v = np.asarray(row['x_coordinate'], float), np.asarray(row['y_coordinate'], float)
        slope, intercept = np.polyfit(u, v, 1)
        out.append((DATA / 'images' / Path(row['raw_file']).name, slope, intercept))
    return out


def _capture(node):
    got = []
    node.pub.publish = got.append
    return got


def _without_camera_info() -> HorizonNode:
    """A node that does not wait for a camera_info (an uncalibrated IR camera has none)."""
    return HorizonNode(parameter_overrides=[Parameter('camera_info_wait', value=0.0)])


def test_real_frames_give_the_true_horizon_with_the_image_header(ros):
    node = _without_camera_info()
    got = _capture(node)
    truth = _truth(10)
    for i, (path, _, _) in enumerate(truth):
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        header = Header(stamp=Time(sec=i * 10, nanosec=0), frame_id='ir_optical')  # 10 s apart: independent
        node._on_image(array_to_image(img, 'mono8', header))
    assert len(got) == len(truth)
    errors = []
    for msg, (path, slope, intercept) in zip(got, truth):
        img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        direct = HorizonDetector().detect(img)  # the node adds nothing and loses nothing
        assert msg.valid and direct.valid
        assert msg.slope == pytest.approx(direct.slope, abs=1e-6)
        assert msg.intercept == pytest.approx(direct.intercept, abs=1e-4)
        w = img.shape[1]
        errors.append(abs((msg.slope - slope) * w / 2 + msg.intercept - intercept))
    # the data set's accuracy is horizon_eval's business; here: near the truth on these frames
    assert np.median(errors) <= 3.0, errors
    assert got[3].header.stamp.sec == 30 and got[3].header.frame_id == 'ir_optical'
    node.destroy_node()


FX, W, H = 500.0, 640, 360


def _sky_sea(roll_deg: float, pitch_deg: float, seed: int) -> np.ndarray:
    """A synthetic sky/sea image (W x H, focal FX) whose horizon is the exact image of the attitude."""
    slope, intercept = line_from_attitude(math.radians(roll_deg), math.radians(pitch_deg), FX, FX, W / 2, H / 2)
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    rng = np.random.default_rng(seed)
    sea = v > slope * u + intercept
    img = np.where(sea, 90.0, 170.0) + rng.normal(0, 2.0, (H, W)) + sea * rng.normal(0, 6.0, (H, W))
    return np.clip(img, 0, 255).astype(np.uint8)


def _camera_info() -> CameraInfo:
    info = CameraInfo(width=W, height=H)
    info.k = [FX, 0.0, W / 2, 0.0, FX, H / 2, 0.0, 0.0, 1.0]
    info.p = [FX, 0.0, W / 2, 0.0, 0.0, FX, H / 2, 0.0, 0.0, 0.0, 1.0, 0.0]
    return info


def test_attitude_uses_camera_info_intrinsics(ros):
    img = _sky_sea(3.0, -4.0, seed=1)
    node = HorizonNode()
    got = _capture(node)
    node._on_info(_camera_info())
    node._on_image(array_to_image(img, 'mono8', Header()))
    assert got[0].valid
    assert math.degrees(got[0].roll) == pytest.approx(3.0, abs=0.2)
    assert math.degrees(got[0].pitch) == pytest.approx(-4.0, abs=0.2)
    node.destroy_node()


def test_images_before_the_camera_info_wait_for_it(ros):
    img = _sky_sea(0.0, -4.0, seed=2)
    node = HorizonNode()
    got = _capture(node)
    for i in range(2):
        node._on_image(array_to_image(img, 'mono8', Header(stamp=Time(sec=i))))
    assert got == []
    node._on_info(_camera_info())
    # both frames, in order, with the camera_info's intrinsics (without it, the 50 deg default field
    # of view reads -2.8 deg)
    assert [m.header.stamp.sec for m in got] == [0, 1]
    assert all(m.valid and math.degrees(m.pitch) == pytest.approx(-4.0, abs=0.2) for m in got)
    node.destroy_node()


def test_an_uncalibrated_camera_info_ends_the_wait(ros):
    node = HorizonNode()
    got = _capture(node)
    img = np.full((288, 384), 128, np.uint8)
    node._on_image(array_to_image(img, 'mono8', Header(stamp=Time(sec=1))))
    assert got == []
    node._on_info(CameraInfo(width=384, height=288))  # all zeros: uncalibrated
    assert len(got) == 1
    node._on_image(array_to_image(img, 'mono8', Header(stamp=Time(sec=2))))
    assert len(got) == 2 and node.drops.total == 1  # the uncalibrated camera_info
    node.destroy_node()


def test_no_horizon_and_bad_images(ros):
    node = _without_camera_info()
    got = _capture(node)
    node._on_image(array_to_image(np.full((288, 384), 128, np.uint8), 'mono8', Header()))
    assert len(got) == 1 and not got[0].valid
    bad = array_to_image(np.zeros((10, 10), np.uint8), 'mono8', Header())
    bad.encoding = 'bayer_rggb8'
    node._on_image(bad)
    # dropped and counted, and published as a frame without a horizon (nobody waits for it)
    assert node.drops.total == 1
    assert len(got) == 2 and not got[1].valid
    node.destroy_node()
