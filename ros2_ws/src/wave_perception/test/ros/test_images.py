"""Compressed images (image_transport's compressed format): round trip and bad frames."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from sensor_msgs.msg import CompressedImage

from wave_perception.ros.images import ImageError, array_to_compressed, colour_to_rgb, compressed_to_rgb


@pytest.fixture(scope='module')
def rgb():
    rng = np.random.default_rng(0)
    img = np.zeros((48, 64, 3), np.uint8)
    img[..., 2] = 90  # blue water
    cv2.circle(img, (20, 24), 6, (215, 28, 22), -1)  # a red marker (RGB)
    return np.clip(img + rng.normal(0, 2, img.shape), 0, 255).astype(np.uint8)


def test_png_is_lossless_and_jpeg_close_with_the_channel_order_kept(rgb):
    png = array_to_compressed(rgb, 'rgb8', 'png')
    assert png.format == 'rgb8; png compressed bgr8'
    np.testing.assert_array_equal(compressed_to_rgb(png), rgb)
    jpg = array_to_compressed(rgb, 'rgb8', 'jpeg', 95)
    back = compressed_to_rgb(jpg)
    assert back.shape == rgb.shape
    assert np.abs(back.astype(int) - rgb).mean() < 3
    assert back[24, 20, 0] > 150 and back[24, 20, 2] < 80  # red stays red (not swapped with blue)
    np.testing.assert_array_equal(colour_to_rgb(png), rgb)
    bgr = array_to_compressed(rgb[..., ::-1], 'bgr8', 'png')
    np.testing.assert_array_equal(compressed_to_rgb(bgr), rgb)


def test_bad_compressed_frames_are_one_line_errors(rgb):
    jpg = array_to_compressed(rgb, 'rgb8', 'jpeg', 95)
    truncated = CompressedImage(format=jpg.format, data=bytes(jpg.data)[: len(jpg.data) // 2])
    with pytest.raises(ImageError, match='truncated'):
        compressed_to_rgb(truncated)
    garbage = CompressedImage(format=jpg.format, data=b'\xff\xd8' + bytes(200) + b'\xff\xd9')
    with pytest.raises(ImageError, match='corrupt'):
        compressed_to_rgb(garbage)
    ok, deep = cv2.imencode('.png', rgb.astype(np.uint16) * 256)
    with pytest.raises(ImageError, match='16-bit'):
        compressed_to_rgb(CompressedImage(format='rgb8; png compressed bgr8', data=deep.tobytes()))
    ok, grey = cv2.imencode('.png', rgb[..., 0])
    with pytest.raises(ImageError, match='1 channel'):
        compressed_to_rgb(CompressedImage(format='rgb8; png compressed bgr8', data=grey.tobytes()))
    with pytest.raises(ImageError, match='unsupported'):
        compressed_to_rgb(CompressedImage(format='rgb8; tiff compressed bgr8', data=jpg.data))
