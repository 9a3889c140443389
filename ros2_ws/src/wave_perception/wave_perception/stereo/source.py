"""Live and recorded stereo frame sources: V4L2 cameras, side-by-side cameras, video files (no rclpy).

A source yields :class:`StereoFrame` s: left and right images (HxWx3 BGR or HxW mono, pixels, u right,
v down) with one capture stamp for both, so a stamp-exact synchroniser pairs them.

- :class:`CameraStream` wraps one ``cv2.VideoCapture`` (a V4L2 device by index or path, opened with
  ``cv2.CAP_V4L2`` and asked for width/height/fps/FOURCC); a failed grab releases the device, reports it
  and reopens it after a pause, so an unplugged USB camera comes back by itself.
- :class:`PairSource` grabs two independent devices back to back and only then decodes (``retrieve``) both,
  keeping the two exposures as close in time as the drivers allow, and reports the skew between them.
- :class:`SideBySideSource` splits one wide frame (a ZED without its SDK is one V4L2 device whose left half
  is the left camera) into halves: one readout, no skew.
- :class:`VideoStream` reads a video file; frame times (``CAP_PROP_POS_MSEC``, else index / fps) are mapped
  onto the given clock at the first frame and, in real-time mode, the reader waits until each frame is due.
  ``loop`` restarts the file with stamps that keep increasing.
- :class:`SyntheticCapture` is a stand-in for ``cv2.VideoCapture``: a textured plane at a known disparity
  (side by side or one camera of a pair), with an optional failure to exercise the lost-device path.

Clocks: every stream takes ``clock() -> int`` (ns; the node passes its ROS clock), ``sleep(s)`` and
``monotonic_ns()`` so tests can run them on fake time. Camera calibrations are ROS ``camera_calibration``
YAMLs read by :func:`wave_perception.stereo.calibration.read_camera_yaml`; :func:`load_calibration` also checks that
their size matches the frames.
"""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import cv2
import numpy as np

from wave_perception.stereo.calibration import CameraCalibration, read_camera_yaml

MODES = ('v4l2_pair', 'v4l2_sbs', 'video_sbs', 'video_pair', 'test_pattern')
ENCODINGS = ('bgr8', 'mono8')

Clock = Callable[[], int]


@dataclass
class SourceParams:
    """What the stereo source node reads from (its ROS parameters)."""

    mode: str = 'v4l2_sbs'  # 'v4l2_pair' | 'v4l2_sbs' | 'video_sbs' | 'video_pair' | 'test_pattern'
    left: str = '/dev/video0'  # left (first) camera: V4L2 index or device path, or video file; the sbs input
    right: str = ''  # right (second) camera or video file (pair modes only)
    width: int = 0  # px, per-camera image width asked of the device (sbs: device gives 2x); 0 = default
    height: int = 0  # px, image height asked of the device; 0 = device default
    fps: float = 0.0  # Hz asked of the device (test_pattern: frame rate); 0 = device or file default
    fourcc: str = ''  # V4L2 pixel format to ask for, e.g. 'MJPG' or 'YUYV'; '' = driver default
    left_calibration: str = ''  # ROS camera_calibration YAML of the left camera; '' = uncalibrated (K zeros)
    right_calibration: str = ''  # ROS camera_calibration YAML of the right camera; '' = uncalibrated (K zeros)
    encoding: str = 'bgr8'  # published image encoding: 'bgr8' or 'mono8'
    loop: bool = False  # video modes: restart the file(s) at the end instead of ending
    realtime: bool = True  # video modes: publish each frame at its file time (False: as fast as possible)
    left_frame_id: str = 'stereo_left_optical'  # header.frame_id of the left image and camera_info
    right_frame_id: str = 'stereo_right_optical'  # header.frame_id of the right image and camera_info
    reopen_delay: float = 1.0  # s to wait before reopening a device whose read failed
    max_skew: float = 0.0  # s, drop pairs whose left/right capture times differ by more; 0 = keep all
    driver_timestamps: bool = True  # V4L2: stamp with the driver's buffer time when it is on the monotonic clock
    buffers: int = 0  # V4L2 buffers to ask for (fewer = fresher frames when reading slowly); 0 = default

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f'mode must be one of {", ".join(MODES)}, got {self.mode!r}')
        if self.encoding not in ENCODINGS:
            raise ValueError(f'encoding must be bgr8 or mono8, got {self.encoding!r}')
        if self.mode in ('v4l2_pair', 'video_pair') and not self.right:
            raise ValueError(f'mode {self.mode} needs the right camera or file (parameter right)')
        if self.mode != 'test_pattern' and not self.left:
            raise ValueError(f'mode {self.mode} needs the left camera or file (parameter left)')
        for name in ('width', 'height', 'fps', 'reopen_delay', 'max_skew', 'buffers'):
            if not getattr(self, name) >= 0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
        if len(self.fourcc) not in (0, 4):
            raise ValueError(f'fourcc must be 4 characters (e.g. MJPG) or empty, got {self.fourcc!r}')


@dataclass
class StereoFrame:
    """One stereo pair with its capture time."""

    left: np.ndarray  # left image, HxWx3 BGR or HxW mono (px)
    right: np.ndarray  # right image, same size and type as left
    stamp_ns: int  # capture time of the pair on the source's clock, ns
    skew_ns: int = 0  # right capture time - left capture time, ns (0 for one side-by-side readout)
    index: int = 0  # frames delivered by this source before this one


class EndOfInput(Exception):
    """A video source has no more frames (and does not loop)."""


class VideoCaptureLike(Protocol):
    """The part of ``cv2.VideoCapture`` the streams use."""

    def isOpened(self) -> bool: ...
    def grab(self) -> bool: ...
    def retrieve(self) -> tuple[bool, np.ndarray | None]: ...
    def get(self, prop: int) -> float: ...
    def set(self, prop: int, value: float) -> bool: ...
    def release(self) -> None: ...


Opener = Callable[[], VideoCaptureLike]


# ============================================================================ calibration
def read_calibration(path: str, side: str = 'left') -> CameraCalibration:
    """The ROS camera_calibration YAML at ``path``; ValueError naming the file if missing or malformed."""
    if not os.path.isfile(path):
        raise ValueError(f'{side} calibration {path}: file does not exist')
    return read_camera_yaml(path)


def check_calibration(
    cal: CameraCalibration, width: int, height: int, side: str = 'left', path: str = ''
) -> CameraCalibration:
    """``cal`` if it was made for ``width`` x ``height`` images (px), else ValueError naming both sizes.

    A calibration of another resolution would silently give wrong ranges, so it is refused.
    """
    if (cal.width, cal.height) != (width, height):
        raise ValueError(
            f'{side} calibration {path or cal.camera_name} is for {cal.width}x{cal.height} images but '
            f'the {side} frames are {width}x{height} (recalibrate, or ask the camera for '
            f'{cal.width}x{cal.height})'
        )
    return cal


def load_calibration(path: str, width: int, height: int, side: str = 'left') -> CameraCalibration:
    """:func:`read_calibration` then :func:`check_calibration` against ``width`` x ``height`` frames."""
    return check_calibration(read_calibration(path, side), width, height, side, path)


# ============================================================================ image helpers
def split_side_by_side(frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left and right halves (views) of a side-by-side frame; ValueError for an odd width."""
    if frame.ndim not in (2, 3) or frame.shape[1] < 2:
        raise ValueError(f'not an image: shape {frame.shape}')
    w = frame.shape[1]
    if w % 2:
        raise ValueError(f'side-by-side frame has an odd width {w}: not two cameras side by side')
    return frame[:, : w // 2], frame[:, w // 2 :]


def convert_encoding(image: np.ndarray, encoding: str) -> np.ndarray:
    """``image`` (BGR, BGRA or mono uint8 as OpenCV delivers) in ``encoding`` (bgr8 or mono8), contiguous."""
    if image.dtype != np.uint8:
        raise ValueError(f'frames must be 8-bit, got {image.dtype}')
    if encoding == 'mono8':
        if image.ndim == 2:
            return np.ascontiguousarray(image)
        code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        return cv2.cvtColor(image, code)
    if encoding == 'bgr8':
        if image.ndim == 2:
            return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        if image.shape[2] == 4:
            return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
        return np.ascontiguousarray(image)
    raise ValueError(f'encoding must be bgr8 or mono8, got {encoding!r}')


def _device(spec: str) -> int | str:
    """A V4L2 device as cv2 wants it: ``'0'`` -> 0, ``'/dev/video2'`` -> the path."""
    s = str(spec).strip()
    return int(s) if s.isdigit() else s


# ============================================================================ live devices
def v4l2_opener(
    device: str, width: int = 0, height: int = 0, fps: float = 0.0, fourcc: str = '', buffers: int = 0
) -> Opener:
    """An opener of V4L2 ``device`` (index or path) asking for the given format (0/'' = driver default)."""
    dev = _device(device)

    def open_() -> VideoCaptureLike:
        if isinstance(dev, str) and not os.path.exists(dev):
            raise OSError(f'{dev} does not exist')
        cap = cv2.VideoCapture(dev, cv2.CAP_V4L2)
        # the pixel format first: the sizes and rates a UVC camera offers depend on it
        if fourcc:
            cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter.fourcc(*fourcc))
        if width:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        if height:
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        if fps:
            cap.set(cv2.CAP_PROP_FPS, fps)
        if buffers:
            cap.set(cv2.CAP_PROP_BUFFERSIZE, buffers)
        return cap

    return open_


class CameraStream:
    """One live device that reopens itself: ``grab()`` then ``retrieve()``, or ``read()``.

    The capture time of a frame is the driver's buffer timestamp when it is on CLOCK_MONOTONIC (V4L2
    drivers such as uvcvideo stamp the buffer at the start of the frame), mapped onto ``clock``; else the
    time ``grab()`` returned (the frame's exposure was earlier by an unknown latency). A failed open, grab
    or retrieve releases the device, is reported in ``events`` and is retried after ``reopen_delay_s``.
    """

    def __init__(
        self,
        name: str,
        opener: Opener,
        clock: Clock = time.time_ns,
        reopen_delay_s: float = 1.0,
        driver_timestamps: bool = True,
        sleep: Callable[[float], None] = time.sleep,
        monotonic_ns: Clock = time.monotonic_ns,
    ) -> None:
        self.name = name
        self._opener = opener
        self._clock = clock
        self._sleep = sleep
        self._monotonic_ns = monotonic_ns
        self.reopen_delay_s = reopen_delay_s
        self.driver_timestamps = driver_timestamps
        self.cap: VideoCaptureLike | None = None
        self.events: deque[str] = deque(maxlen=100)  # human-readable reports for the node's log
        self.opens = 0  # successful opens
        self.losses = 0  # failed reads/opens that made the stream release the device
        self.frames = 0  # frames retrieved
        self._retry_at_ns: int | None = None
        self._failures = 0  # consecutive failures since the last successful open
        self.stamp_source = 'grab time'  # what the last stamp was: 'driver' or 'grab time'

    def _open(self) -> bool:
        now = self._monotonic_ns()
        if self._retry_at_ns is not None and now < self._retry_at_ns:
            self._sleep(min(0.05, (self._retry_at_ns - now) / 1e9))
            return False
        try:
            cap = self._opener()
            ok = cap.isOpened()
        except (OSError, cv2.error) as exc:
            cap, ok = None, False
            reason = str(exc)
        else:
            reason = 'cannot be opened'
        if not ok:
            if cap is not None:
                cap.release()
            self._lost(f'{self.name}: {reason}')
            return False
        self.cap = cap
        self.opens += 1
        self._failures = 0
        w, h, fps = (cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT), cap.get(cv2.CAP_PROP_FPS))
        self.events.append(
            f'{self.name}: opened ({w:.0f}x{h:.0f} at {fps:.1f} Hz)'
            + (f', reopen {self.opens - 1}' if self.opens > 1 else '')
        )
        return True

    def _lost(self, why: str) -> None:
        if self.cap is not None:
            self.cap.release()
            self.cap = None
        self.losses += 1
        self._failures += 1
        self._retry_at_ns = self._monotonic_ns() + int(self.reopen_delay_s * 1e9)
        # a camera that stays away is retried forever: report failures 1, 2, 4, 8, ... only
        if self._failures & (self._failures - 1) == 0:
            again = f' ({self._failures} failures in a row)' if self._failures > 1 else ''
            self.events.append(f'{why}{again}; retrying in {self.reopen_delay_s:g} s')

    def grab(self) -> int | None:
        """Grab the next frame (blocks until the device has one); its capture time (ns), None if lost."""
        if self.cap is None and not self._open():
            return None
        assert self.cap is not None
        if not self.cap.grab():
            self._lost(f'{self.name}: read failed (device lost?)')
            return None
        now_ns = self._clock()
        if self.driver_timestamps:
            # cv2's V4L2 backend reports the buffer's kernel timestamp (ms) as POS_MSEC; use it only when it
            # is plausibly CLOCK_MONOTONIC (within 1 s before now), not a frame counter or another clock
            driver_ns = int(self.cap.get(cv2.CAP_PROP_POS_MSEC) * 1e6)
            age_ns = self._monotonic_ns() - driver_ns
            if driver_ns > 0 and 0 <= age_ns < 1_000_000_000:
                self.stamp_source = 'driver'
                return now_ns - age_ns
        self.stamp_source = 'grab time'
        return now_ns

    def retrieve(self) -> np.ndarray | None:
        """Decode the grabbed frame; None (and the device released) on failure."""
        if self.cap is None:
            return None
        ok, frame = self.cap.retrieve()
        if not ok or frame is None or frame.size == 0:
            self._lost(f'{self.name}: decoding the frame failed')
            return None
        self.frames += 1
        return frame

    def close(self) -> None:
        if self.cap is not None:
            self.cap.release()
            self.cap = None


# ============================================================================ video files
def video_opener(path: str) -> Opener:
    """An opener of the video file ``path``; ValueError if it does not exist or cannot be decoded."""
    if not os.path.isfile(path):
        raise ValueError(f'video file {path} does not exist')

    def open_() -> VideoCaptureLike:
        cap = cv2.VideoCapture(path)
        if not cap.isOpened():
            cap.release()
            raise ValueError(f'video file {path}: OpenCV cannot decode it')
        return cap

    open_()  # fail now, with the file's name, rather than at the first frame
    return open_


class VideoStream:
    """Frames of a video file with their file times (ns from the file's first frame).

    ``read()`` gives ``(frame, media_ns)``; the first frame is at 0 even if the container starts later.
    Frame times come from ``CAP_PROP_POS_MSEC`` (variable frame rates are kept) unless it does not
    increase, then from index / fps. With ``loop`` the file restarts after its last frame and the times
    go on, one frame period after the last one.
    """

    def __init__(self, path: str, loop: bool = False, fps: float = 0.0, opener: Opener | None = None) -> None:
        self.path = path
        self.loop = loop
        self._opener = opener or video_opener(path)
        self.cap = self._opener()
        file_fps = self.cap.get(cv2.CAP_PROP_FPS)
        self.fps = fps or (file_fps if file_fps and np.isfinite(file_fps) and file_fps > 0 else 30.0)
        self.frames = 0  # frames read (over all loops)
        self.loops = 0  # completed passes through the file
        self._index = 0  # frame index in the current pass
        self._first_ms: float | None = None
        self._offset_ns = 0  # media time at the start of the current pass
        self._last_ns = -1

    def read(self) -> tuple[np.ndarray, int]:
        """Next frame and its file time (ns); EndOfInput at the end (without ``loop``)."""
        ok, frame = self.cap.read()
        if not ok or frame is None:
            if not self.loop or self._index == 0:
                raise EndOfInput(f'{self.path}: end of video after {self.frames} frames')
            self.cap.release()
            self.cap = self._opener()
            self.loops += 1
            self._offset_ns = self._last_ns + int(round(1e9 / self.fps))
            self._index = 0
            self._first_ms = None
            ok, frame = self.cap.read()
            if not ok or frame is None:
                raise EndOfInput(f'{self.path}: no frame after reopening for the loop')
        pos_ms = self.cap.get(cv2.CAP_PROP_POS_MSEC)
        if self._first_ms is None:
            self._first_ms = pos_ms
        media_ns = self._offset_ns + int(round((pos_ms - self._first_ms) * 1e6))
        if self._index > 0 and media_ns <= self._last_ns:
            # no usable container times: fall back to the nominal rate
            media_ns = self._offset_ns + int(round(self._index * 1e9 / self.fps))
        self._index += 1
        self.frames += 1
        self._last_ns = media_ns
        return frame, media_ns

    def close(self) -> None:
        self.cap.release()


class MediaClock:
    """Maps file times onto ``clock`` at the first frame and, in real time, waits until a frame is due."""

    def __init__(self, clock: Clock, realtime: bool = True, sleep: Callable[[float], None] = time.sleep) -> None:
        self._clock = clock
        self._sleep = sleep
        self.realtime = realtime
        self.start_ns: int | None = None  # clock time of file time 0

    def stamp(self, media_ns: int) -> int:
        """Clock time (ns) of file time ``media_ns``, after waiting for it in real-time mode."""
        if self.start_ns is None:
            self.start_ns = self._clock()
        due = self.start_ns + media_ns
        if self.realtime:
            wait = (due - self._clock()) / 1e9
            if wait > 0:
                self._sleep(wait)
        return due


# ============================================================================ stereo sources
class StereoSource:
    """Base of the stereo sources: ``read()`` -> StereoFrame, None (nothing yet: device lost) or EndOfInput."""

    encoding = 'bgr8'

    def __init__(self, encoding: str = 'bgr8') -> None:
        if encoding not in ENCODINGS:
            raise ValueError(f'encoding must be bgr8 or mono8, got {encoding!r}')
        self.encoding = encoding
        self.frames = 0
        self.skews_ns: deque[int] = deque(maxlen=1000)  # recent right - left capture times

    def read(self) -> StereoFrame | None:
        raise NotImplementedError

    def events(self) -> list[str]:
        """Reports since the last call (opens, losses, reopens), for the log."""
        return []

    def close(self) -> None:
        pass

    def _frame(self, left: np.ndarray, right: np.ndarray, stamp_ns: int, skew_ns: int = 0) -> StereoFrame:
        left, right = convert_encoding(left, self.encoding), convert_encoding(right, self.encoding)
        if left.shape != right.shape:
            raise ValueError(
                f'left frames are {left.shape[1]}x{left.shape[0]} but right frames '
                f'{right.shape[1]}x{right.shape[0]}: ask both for the same size'
            )
        f = StereoFrame(left, right, int(stamp_ns), int(skew_ns), self.frames)
        self.frames += 1
        self.skews_ns.append(int(skew_ns))
        return f

    def skew_stats_ms(self) -> tuple[float, float]:
        """Median and largest |right - left| capture-time difference of recent frames, ms."""
        if not self.skews_ns:
            return 0.0, 0.0
        a = np.abs(np.fromiter(self.skews_ns, dtype=float)) / 1e6
        return float(np.median(a)), float(a.max())


def _drain(*streams) -> list[str]:
    out = []
    for s in streams:
        while s.events:
            out.append(s.events.popleft())
    return out


class PairSource(StereoSource):
    """Two independent live devices: grab both, then retrieve both; stamp = mean of the capture times."""

    def __init__(self, left: CameraStream, right: CameraStream, encoding: str = 'bgr8') -> None:
        super().__init__(encoding)
        self.left, self.right = left, right
        self.incomplete = 0  # grabs where only one device delivered

    def read(self) -> StereoFrame | None:
        t_left = self.left.grab()
        t_right = self.right.grab() if t_left is not None else None
        if t_left is None or t_right is None:
            if t_left is not None:
                self.incomplete += 1
            return None
        a, b = self.left.retrieve(), self.right.retrieve()
        if a is None or b is None:
            self.incomplete += 1
            return None
        return self._frame(a, b, (t_left + t_right) // 2, t_right - t_left)

    def events(self) -> list[str]:
        return _drain(self.left, self.right)

    def close(self) -> None:
        self.left.close()
        self.right.close()


class SideBySideSource(StereoSource):
    """One live device delivering both cameras side by side (left half = left camera)."""

    def __init__(self, camera: CameraStream, encoding: str = 'bgr8') -> None:
        super().__init__(encoding)
        self.camera = camera

    def read(self) -> StereoFrame | None:
        t = self.camera.grab()
        if t is None:
            return None
        frame = self.camera.retrieve()
        if frame is None:
            return None
        left, right = split_side_by_side(frame)
        return self._frame(left, right, t)

    def events(self) -> list[str]:
        return _drain(self.camera)

    def close(self) -> None:
        self.camera.close()


class VideoSideBySideSource(StereoSource):
    """One side-by-side video file, stamped with its file times mapped onto the clock."""

    def __init__(self, video: VideoStream, media_clock: MediaClock, encoding: str = 'bgr8') -> None:
        super().__init__(encoding)
        self.video, self.media_clock = video, media_clock

    def read(self) -> StereoFrame:
        frame, media_ns = self.video.read()
        left, right = split_side_by_side(frame)
        return self._frame(left, right, self.media_clock.stamp(media_ns))

    def close(self) -> None:
        self.video.close()


class VideoPairSource(StereoSource):
    """Two video files read in step (frame i with frame i); stamped with the left file's times.

    ``skew_ns`` is the difference of the two files' own frame times (non-zero when their rates differ).
    """

    def __init__(self, left: VideoStream, right: VideoStream, media_clock: MediaClock, encoding: str = 'bgr8') -> None:
        super().__init__(encoding)
        self.left, self.right, self.media_clock = left, right, media_clock

    def read(self) -> StereoFrame:
        a, ta = self.left.read()
        try:
            b, tb = self.right.read()
        except EndOfInput as exc:
            raise EndOfInput(f'{exc} (the left video still had frames)') from None
        return self._frame(a, b, self.media_clock.stamp(ta), tb - ta)

    def close(self) -> None:
        self.left.close()
        self.right.close()


# ============================================================================ synthetic test pattern
@dataclass
class SyntheticCapture:
    """A ``cv2.VideoCapture`` stand-in: a textured fronto-parallel plane at ``disparity`` px.

    ``view`` 'sbs' gives left|right side by side (2*width wide), 'left'/'right' one camera. Frame k's
    texture is shifted down by k rows (so frames differ) and its top-left 4x4 block holds k % 256 in every
    channel (so tests can tell frames apart). After ``fail_after`` grabs every grab fails (a lost device)
    until a new capture is opened. ``clock`` (ns) is advanced by the frame period per grab when given.
    """

    width: int = 320  # px, per-camera image width
    height: int = 240  # px, image height
    disparity: int = 8  # px, u_left - u_right of every point of the plane
    view: str = 'sbs'  # 'sbs', 'left' or 'right'
    fps: float = 30.0  # Hz reported as CAP_PROP_FPS
    fail_after: int | None = None  # grabs after which the device is "unplugged" (None = never)
    seed: int = 0  # texture seed
    frame: int = 0  # frames grabbed so far (shared by both views when opened with the same index)
    _opened: bool = field(default=True, repr=False)
    _grabbed: int = field(default=0, repr=False)

    def __post_init__(self) -> None:
        if self.view not in ('sbs', 'left', 'right'):
            raise ValueError(f"view must be 'sbs', 'left' or 'right', got {self.view!r}")
        rng = np.random.default_rng(self.seed)
        tex = cv2.GaussianBlur(
            rng.random((self.height * 2, self.width + self.disparity)).astype(np.float32), (0, 0), 1.5
        )
        self._texture = cv2.normalize(tex, None, 20, 235, cv2.NORM_MINMAX).astype(np.uint8)

    def isOpened(self) -> bool:
        return self._opened

    def grab(self) -> bool:
        if not self._opened or (self.fail_after is not None and self._grabbed >= self.fail_after):
            return False
        self._grabbed += 1
        self.frame += 1
        return True

    def image(self, k: int, view: str) -> np.ndarray:
        """Frame ``k`` of camera ``view`` ('left' or 'right'), BGR."""
        rows = np.arange(self.height) - k
        tex = self._texture[rows % self._texture.shape[0]]
        d = self.disparity
        # a texture point at column x is at u = x in the left image and at u = x - d in the right one
        img = tex[:, : self.width] if view == 'left' else tex[:, d : d + self.width]
        img = np.dstack([img] * 3)
        img[:4, :4] = k % 256
        return img

    def retrieve(self) -> tuple[bool, np.ndarray | None]:
        if not self._opened or self.frame == 0:
            return False, None
        k = self.frame - 1
        if self.view == 'sbs':
            return True, np.hstack([self.image(k, 'left'), self.image(k, 'right')])
        return True, self.image(k, self.view)

    def read(self) -> tuple[bool, np.ndarray | None]:
        return self.retrieve() if self.grab() else (False, None)

    def get(self, prop: int) -> float:
        if prop == cv2.CAP_PROP_FRAME_WIDTH:
            return float(self.width * (2 if self.view == 'sbs' else 1))
        if prop == cv2.CAP_PROP_FRAME_HEIGHT:
            return float(self.height)
        if prop == cv2.CAP_PROP_FPS:
            return float(self.fps)
        return 0.0  # POS_MSEC: no driver timestamp

    def set(self, prop: int, value: float) -> bool:  # noqa: ARG002
        return False

    def release(self) -> None:
        self._opened = False


class TestPatternSource(StereoSource):
    """A synthetic side-by-side camera at ``fps`` paced on ``clock`` (for graph smoke tests without hardware)."""

    __test__ = False  # not a pytest class

    def __init__(
        self,
        width: int = 640,
        height: int = 360,
        fps: float = 10.0,
        disparity: int = 16,
        encoding: str = 'bgr8',
        clock: Clock = time.time_ns,
        realtime: bool = True,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        super().__init__(encoding)
        self.capture = SyntheticCapture(width, height, disparity, 'sbs', fps)
        self.media_clock = MediaClock(clock, realtime, sleep)
        self.period_ns = int(round(1e9 / fps))

    def read(self) -> StereoFrame:
        self.capture.grab()
        _, frame = self.capture.retrieve()
        left, right = split_side_by_side(frame)
        return self._frame(left, right, self.media_clock.stamp(self.frames * self.period_ns))


# ============================================================================ factory
def open_source(
    p: SourceParams,
    clock: Clock = time.time_ns,
    sleep: Callable[[float], None] = time.sleep,
    monotonic_ns: Clock = time.monotonic_ns,
) -> StereoSource:
    """The source ``p`` describes; ValueError for a missing video file (live devices are retried instead)."""
    if p.mode == 'test_pattern':
        return TestPatternSource(
            p.width or 640,
            p.height or 360,
            p.fps or 10.0,
            encoding=p.encoding,
            clock=clock,
            realtime=p.realtime,
            sleep=sleep,
        )
    if p.mode in ('video_sbs', 'video_pair'):
        media = MediaClock(clock, p.realtime, sleep)
        left = VideoStream(p.left, p.loop, p.fps)
        if p.mode == 'video_sbs':
            return VideoSideBySideSource(left, media, p.encoding)
        return VideoPairSource(left, VideoStream(p.right, p.loop, p.fps), media, p.encoding)

    def stream(name: str, device: str, width: int) -> CameraStream:
        return CameraStream(
            name,
            v4l2_opener(device, width, p.height, p.fps, p.fourcc, p.buffers),
            clock,
            p.reopen_delay,
            p.driver_timestamps,
            sleep,
            monotonic_ns,
        )

    if p.mode == 'v4l2_sbs':
        return SideBySideSource(stream(f'camera {p.left}', p.left, 2 * p.width), p.encoding)
    return PairSource(
        stream(f'left camera {p.left}', p.left, p.width),
        stream(f'right camera {p.right}', p.right, p.width),
        p.encoding,
    )
