"""sensor_msgs/Image <-> numpy and CameraInfo from calibrations, without cv_bridge (not a pip wheel).

Uses the message classes only (no rclpy), so nodes, the simulator's bag writer and tests
share one conversion. Images are HxW (mono, 32FC1) or HxWx3 (colour, channel order as the
encoding says); rows are copied out when ``step`` has padding.
"""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header
from stereo_msgs.msg import DisparityImage

#: encoding -> (numpy dtype, channels)
ENCODINGS: dict[str, tuple[np.dtype, int]] = {
    'mono8': (np.dtype(np.uint8), 1),
    '8UC1': (np.dtype(np.uint8), 1),
    'mono16': (np.dtype(np.uint16), 1),
    '16UC1': (np.dtype(np.uint16), 1),
    'rgb8': (np.dtype(np.uint8), 3),
    'bgr8': (np.dtype(np.uint8), 3),
    '8UC3': (np.dtype(np.uint8), 3),
    'rgba8': (np.dtype(np.uint8), 4),
    'bgra8': (np.dtype(np.uint8), 4),
    '32FC1': (np.dtype(np.float32), 1),
}


class ImageError(ValueError):
    """An image message that cannot be turned into an array (says why)."""


def image_to_array(msg: Image) -> np.ndarray:
    """The pixels of ``msg`` as an array (a view when rows are unpadded and byte order native)."""
    if msg.encoding not in ENCODINGS:
        raise ImageError(f'unsupported encoding {msg.encoding!r} (supported: {", ".join(ENCODINGS)})')
    dtype, channels = ENCODINGS[msg.encoding]
    if msg.height == 0 or msg.width == 0:
        raise ImageError(f'empty image ({msg.width}x{msg.height})')
    row_bytes = msg.width * channels * dtype.itemsize
    if msg.step < row_bytes:
        raise ImageError(f'step {msg.step} < width*channels*itemsize = {row_bytes}')
    buf = np.frombuffer(msg.data, dtype=np.uint8)
    if buf.size < msg.step * msg.height:
        raise ImageError(f'data has {buf.size} bytes, expected step*height = {msg.step * msg.height}')
    rows = buf[: msg.step * msg.height].reshape(msg.height, msg.step)[:, :row_bytes]
    if msg.is_bigendian and dtype.itemsize > 1:
        dtype = dtype.newbyteorder('>')
    arr = np.ascontiguousarray(rows).view(dtype)
    arr = arr.reshape(msg.height, msg.width, channels) if channels > 1 else arr.reshape(msg.height, msg.width)
    return arr.astype(arr.dtype.newbyteorder('='), copy=False)


def disparity_to_array(msg: DisparityImage) -> np.ndarray:
    """A stereo_msgs/DisparityImage's disparities (px, float32), NaN where below its min_disparity
    (the matcher's invalid value)."""
    disp = image_to_array(msg.image).astype(np.float32)
    return np.where(disp >= msg.min_disparity, disp, np.float32(np.nan))


def array_to_image(array: np.ndarray, encoding: str, header: Header | None = None) -> Image:
    """An Image message holding ``array`` (HxW or HxWxC, dtype matching ``encoding``)."""
    if encoding not in ENCODINGS:
        raise ImageError(f'unsupported encoding {encoding!r}')
    dtype, channels = ENCODINGS[encoding]
    arr = np.ascontiguousarray(array, dtype=dtype)
    if (arr.ndim == 2 and channels != 1) or (arr.ndim == 3 and arr.shape[2] != channels) or arr.ndim not in (2, 3):
        raise ImageError(f'array of shape {array.shape} does not fit encoding {encoding}')
    msg = Image()
    if header is not None:
        msg.header = header
    msg.height, msg.width = arr.shape[:2]
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = msg.width * channels * dtype.itemsize
    msg.data = arr.tobytes()
    return msg


def to_gray(image: np.ndarray, encoding: str) -> np.ndarray:
    """8-bit (or float) single-channel view of an image array in ``encoding``."""
    import cv2

    if image.ndim == 2:
        return image
    code = {
        'rgb8': cv2.COLOR_RGB2GRAY,
        'bgr8': cv2.COLOR_BGR2GRAY,
        '8UC3': cv2.COLOR_BGR2GRAY,
        'rgba8': cv2.COLOR_RGBA2GRAY,
        'bgra8': cv2.COLOR_BGRA2GRAY,
    }.get(encoding)
    if code is None:
        raise ImageError(f'cannot convert {encoding} to gray')
    return cv2.cvtColor(image, code)


def camera_info_msg(fields: dict, header: Header | None = None) -> CameraInfo:
    """A CameraInfo from the field dict that calibrations and the simulator's rig give
    (width, height, distortion_model, d, k, r, p as row-major lists)."""
    msg = CameraInfo(
        width=int(fields['width']),
        height=int(fields['height']),
        distortion_model=fields.get('distortion_model', 'plumb_bob'),
    )
    if header is not None:
        msg.header = header
    msg.d, msg.k, msg.r, msg.p = ([float(x) for x in fields[key]] for key in ('d', 'k', 'r', 'p'))
    return msg
