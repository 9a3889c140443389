"""sensor_msgs/Image and CompressedImage <-> numpy, CameraInfo from calibrations, without
cv_bridge (not a pip wheel).

Uses the message classes only (no rclpy), so nodes, the simulator's bag writer and tests
share one conversion. Images are HxW (mono, 32FC1) or HxWx3 (colour, channel order as the
encoding says); rows are copied out when ``step`` has padding. Compressed images follow
image_transport's ``compressed`` plugin: JPEG or PNG of 8-bit colour, ``format`` like
``rgb8; jpeg compressed bgr8``.
"""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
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


#: image formats a CompressedImage can hold here -> the file extension OpenCV encodes with
COMPRESSED_FORMATS = {'jpeg': '.jpg', 'png': '.png'}
#: JPEG chroma subsampling: '444' full colour resolution; '420' (OpenCV's and so image_transport's
#: default) halves it in both directions, which moves the centroids of few-pixel red markers
JPEG_CHROMA = ('444', '420')


def array_to_compressed(
    array: np.ndarray,
    encoding: str,
    fmt: str,
    jpeg_quality: int = 95,
    header: Header | None = None,
    jpeg_chroma: str = '444',
) -> CompressedImage:
    """A CompressedImage of an 8-bit colour ``array`` (``encoding`` rgb8 or bgr8) as JPEG or PNG.

    ``format`` is written as image_transport's compressed publisher writes it
    (``rgb8; jpeg compressed bgr8``); ``jpeg_quality`` 1..100 and ``jpeg_chroma`` (see
    JPEG_CHROMA) are ignored for PNG.
    """
    import cv2

    if fmt not in COMPRESSED_FORMATS:
        raise ImageError(f'unsupported compressed format {fmt!r} (one of {", ".join(COMPRESSED_FORMATS)})')
    if encoding not in ('rgb8', 'bgr8'):
        raise ImageError(f'compressing needs rgb8 or bgr8, got {encoding!r}')
    if not (1 <= int(jpeg_quality) <= 100):
        raise ImageError(f'JPEG quality must lie in 1..100, got {jpeg_quality}')
    if jpeg_chroma not in JPEG_CHROMA:
        raise ImageError(f'JPEG chroma subsampling must be one of {", ".join(JPEG_CHROMA)}, got {jpeg_chroma!r}')
    arr = np.asarray(array)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] != 3:
        raise ImageError(f'compressing needs an HxWx3 uint8 array, got {arr.dtype} {arr.shape}')
    bgr = arr[..., ::-1] if encoding == 'rgb8' else arr
    if fmt == 'jpeg':
        sampling = {'444': cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444, '420': cv2.IMWRITE_JPEG_SAMPLING_FACTOR_420}
        opts = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality), cv2.IMWRITE_JPEG_SAMPLING_FACTOR, sampling[jpeg_chroma]]
    else:
        opts = [cv2.IMWRITE_PNG_COMPRESSION, 3]
    ok, buf = cv2.imencode(COMPRESSED_FORMATS[fmt], np.ascontiguousarray(bgr), opts)
    if not ok:
        raise ImageError(f'OpenCV could not encode a {arr.shape} image as {fmt}')
    msg = CompressedImage(format=f'{encoding}; {fmt} compressed bgr8')
    if header is not None:
        msg.header = header
    msg.data = buf.tobytes()
    return msg


def _complete(data: np.ndarray, fmt: str) -> bool:
    """True if a JPEG ends with its EOI marker, a PNG with its IEND chunk (libjpeg decodes a
    truncated JPEG without an error, filling the missing rows with grey)."""
    if fmt == 'jpeg':
        return data.size > 4 and data[0] == 0xFF and data[1] == 0xD8 and data[-2] == 0xFF and data[-1] == 0xD9
    return data.size > 20 and bytes(data[-8:-4]) == b'IEND'


def compressed_to_rgb(msg: CompressedImage) -> np.ndarray:
    """The pixels of a JPEG or PNG CompressedImage as HxWx3 uint8 RGB.

    Raises ImageError (one line) for an unknown format, a truncated or corrupt file, or a PNG
    that is not 8-bit colour (grey, 16-bit, with alpha).
    """
    import cv2

    fmt = msg.format.split(';')[-1].strip().split(' ')[0].lower() if msg.format else ''
    if fmt not in COMPRESSED_FORMATS:
        raise ImageError(f'unsupported compressed format {msg.format!r} (want jpeg or png)')
    data = np.frombuffer(msg.data, dtype=np.uint8)
    if not _complete(data, fmt):
        raise ImageError(f'truncated or corrupt {fmt} frame (no end marker)')
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ImageError(f'corrupt {fmt} frame: OpenCV cannot decode it')
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        depth = f'{img.dtype.itemsize * 8}-bit, {1 if img.ndim == 2 else img.shape[2]} channel(s)'
        raise ImageError(f'{fmt} frame is {depth}: need 8-bit colour (3 channels)')
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)  # OpenCV decodes to BGR, whatever the source encoding


def colour_to_rgb(msg: Image | CompressedImage) -> np.ndarray:
    """HxWx3 uint8 RGB pixels of an rgb8/bgr8 Image or a JPEG/PNG CompressedImage; ImageError
    (one line) for anything else."""
    if isinstance(msg, CompressedImage):
        return compressed_to_rgb(msg)
    if msg.encoding not in ('rgb8', 'bgr8'):
        raise ImageError(f'need a colour image (rgb8/bgr8), got {msg.encoding}')
    arr = image_to_array(msg)
    return np.ascontiguousarray(arr[..., ::-1]) if msg.encoding == 'bgr8' else arr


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
