"""Stereo sources and the stereo_source node on synthetic MJPG videos and a synthetic V4L2 stand-in.

There is no camera on the test machine: the V4L2 code paths (grab-then-retrieve pairing, skew, driver
timestamps, a lost device reopened after a pause, side-by-side splitting) run on SyntheticCapture, a
cv2.VideoCapture stand-in, with fake clocks.
"""

from __future__ import annotations

import argparse
import os

import cv2
import numpy as np
import pytest
from rclpy.parameter import Parameter

from wave_perception.stereo.calibration import CameraCalibration, write_camera_yaml
from wave_perception.stereo.matcher import rectified_camera_pair
from wave_perception.stereo.source import (
    CameraStream,
    EndOfInput,
    MediaClock,
    PairSource,
    SideBySideSource,
    SourceParams,
    SyntheticCapture,
    VideoPairSource,
    VideoSideBySideSource,
    VideoStream,
    load_calibration,
    split_side_by_side,
)

W, H, FPS, N = 160, 120, 10.0, 12  # per-camera size (px), video rate (Hz), frames per test video
PERIOD_NS = 100_000_000


class FakeTime:
    """A clock (ns) that moves only when slept on or ticked."""

    def __init__(self, start_ns: int = 5_000_000_000) -> None:
        self.ns = start_ns
        self.slept: list[float] = []

    def __call__(self) -> int:
        return self.ns

    def sleep(self, s: float) -> None:
        self.slept.append(s)
        self.ns += int(s * 1e9)


# ------------------------------------------------------------------ synthetic videos
def _left_content(k: int) -> np.ndarray:
    """Horizontal ramp with frame k's marker (top-left 16x16 block = 10 k)."""
    img = np.tile(np.linspace(0, 250, W, dtype=np.float32), (H, 1)).astype(np.uint8)
    img[:16, :16] = 10 * k
    return np.dstack([img] * 3)


def _right_content(k: int) -> np.ndarray:
    """Vertical ramp (a different picture) with the same marker."""
    img = np.tile(np.linspace(0, 250, H, dtype=np.float32)[:, None], (1, W)).astype(np.uint8)
    img[:16, :16] = 10 * k
    return np.dstack([img] * 3)


def _write(path: str, frames: list[np.ndarray], fps: float = FPS) -> str:
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(path, cv2.VideoWriter.fourcc(*'MJPG'), fps, (w, h))
    assert writer.isOpened()
    for f in frames:
        writer.write(f)
    writer.release()
    return path


@pytest.fixture(scope='module')
def videos(tmp_path_factory):
    d = tmp_path_factory.mktemp('videos')
    sbs = _write(str(d / 'sbs.avi'), [np.hstack([_left_content(k), _right_content(k)]) for k in range(N)])
    left = _write(str(d / 'left.avi'), [_left_content(k) for k in range(N)])
    right = _write(str(d / 'right.avi'), [_right_content(k) for k in range(N)])
    short = _write(str(d / 'short.avi'), [_right_content(k) for k in range(N // 2)])
    return {'sbs': sbs, 'left': left, 'right': right, 'short': short, 'dir': d}


def _marker(img: np.ndarray) -> int:
    block = img[2:14, 2:14]
    return int(round(float(block.mean()) / 10))


def _close(img: np.ndarray, want: np.ndarray, tol: float = 4.0) -> bool:
    """MJPG is lossy: mean absolute difference (grey levels) outside the marker block."""
    a, b = img.astype(float), want.astype(float)
    if a.ndim == 2:
        b = b[..., 0]
    mask = np.ones(a.shape[:2], bool)
    mask[:16, :16] = False
    return float(np.abs(a - b)[mask].mean()) < tol


# ------------------------------------------------------------------ videos
def test_side_by_side_video_splits_into_left_and_right_halves_in_order(videos):
    clock = FakeTime()
    src = VideoSideBySideSource(VideoStream(videos['sbs']), MediaClock(clock, realtime=False))
    frames = [src.read() for _ in range(N)]
    with pytest.raises(EndOfInput, match='end of video after 12 frames'):
        src.read()
    for k, f in enumerate(frames):
        assert f.left.shape == (H, W, 3) and f.right.shape == (H, W, 3)
        assert _close(f.left, _left_content(k)) and _close(f.right, _right_content(k))
        assert not _close(f.left, _right_content(k))  # the halves are not swapped or mixed
        assert _marker(f.left) == k and _marker(f.right) == k
        assert f.stamp_ns == 5_000_000_000 + k * PERIOD_NS and f.skew_ns == 0 and f.index == k
    assert clock.slept == []  # as fast as possible


def test_mono_encoding_and_realtime_pacing_on_the_clock(videos):
    clock = FakeTime()
    src = VideoSideBySideSource(
        VideoStream(videos['sbs']), MediaClock(clock, realtime=True, sleep=clock.sleep), encoding='mono8'
    )
    f0 = src.read()
    clock.ns += 30_000_000  # publishing took 30 ms: the next frame is due 70 ms later
    f1 = src.read()
    assert f0.left.shape == (H, W) and f0.left.dtype == np.uint8
    assert _close(f1.left, _left_content(1)) and _close(f1.right, _right_content(1))
    assert f1.stamp_ns - f0.stamp_ns == PERIOD_NS
    assert clock.slept == [pytest.approx(0.07)] and clock.ns == f1.stamp_ns


def test_video_pair_in_step_and_shorter_right_video_ends_clearly(videos):
    src = VideoPairSource(
        VideoStream(videos['left']), VideoStream(videos['right']), MediaClock(FakeTime(), realtime=False)
    )
    frames = [src.read() for _ in range(N)]
    for k, f in enumerate(frames):
        assert _close(f.left, _left_content(k)) and _close(f.right, _right_content(k))
        assert _marker(f.left) == k == _marker(f.right) and f.skew_ns == 0
    with pytest.raises(EndOfInput):
        src.read()
    short = VideoPairSource(
        VideoStream(videos['left']), VideoStream(videos['short']), MediaClock(FakeTime(), realtime=False)
    )
    for _ in range(N // 2):
        short.read()
    with pytest.raises(EndOfInput, match='the left video still had frames'):
        short.read()


def test_looping_video_restarts_with_increasing_stamps(videos):
    src = VideoSideBySideSource(VideoStream(videos['sbs'], loop=True), MediaClock(FakeTime(0), realtime=False))
    frames = [src.read() for _ in range(2 * N + 3)]
    assert [_marker(f.left) for f in frames] == [k % N for k in range(2 * N + 3)]
    assert np.all(np.diff([f.stamp_ns for f in frames]) == PERIOD_NS)
    assert src.video.loops == 2


def test_missing_or_undecodable_video_file_gives_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match=r'video file .*nothere\.avi does not exist'):
        VideoStream(str(tmp_path / 'nothere.avi'))
    junk = tmp_path / 'junk.avi'
    junk.write_text('not a video\n')
    with pytest.raises(ValueError, match='OpenCV cannot decode it'):
        VideoStream(str(junk))


# ------------------------------------------------------------------ calibration
def _write_pair_yamls(folder, width=W, height=H, fx=200.0, baseline=0.12) -> tuple[str, str]:
    first, second = rectified_camera_pair(fx, fx, width / 2, height / 2, baseline, width, height)
    paths = []
    for name, cam in (('left', first), ('right', second)):
        path = os.path.join(str(folder), f'{name}.yaml')
        write_camera_yaml(path, CameraCalibration(width, height, cam.K, cam.D, cam.R, cam.P, camera_name=name))
        paths.append(path)
    return paths[0], paths[1]


def test_calibration_yaml_round_trip_and_size_mismatch(tmp_path):
    K = np.array([[410.5, 0, 161.2], [0, 409.8, 118.9], [0, 0, 1]])
    D = np.array([-0.21, 0.05, 0.001, -0.002, 0.0])
    R = cv2.Rodrigues(np.array([0.01, -0.02, 0.003]))[0]
    P = np.array([[400.0, 0, 158.0, -48.0], [0, 400.0, 120.0, 0], [0, 0, 1, 0]])
    path = str(tmp_path / 'cam.yaml')
    write_camera_yaml(path, CameraCalibration(W, H, K, D, R, P, camera_name='left'))
    cal = load_calibration(path, W, H, 'left')
    np.testing.assert_allclose(cal.K, K, atol=1e-9)
    np.testing.assert_allclose(cal.D, D, atol=1e-12)
    np.testing.assert_allclose(cal.R, R, atol=1e-9)
    np.testing.assert_allclose(cal.P, P, atol=1e-9)
    assert cal.camera_name == 'left' and (cal.width, cal.height) == (W, H)
    with pytest.raises(ValueError, match=r'is for 160x120 images but the right frames are 320x240'):
        load_calibration(path, 320, 240, 'right')
    with pytest.raises(ValueError, match='file does not exist'):
        load_calibration(str(tmp_path / 'none.yaml'), W, H)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('image_width: 160\nimage_height: 120\ncamera_matrix: {rows: 3, cols: 3, data: [1, 2]}\n')
    with pytest.raises(ValueError, match='camera_matrix'):
        load_calibration(str(bad), W, H)


def test_source_parameters_are_validated():
    with pytest.raises(ValueError, match='mode must be one of'):
        SourceParams(mode='zed_sdk')
    with pytest.raises(ValueError, match='needs the right camera'):
        SourceParams(mode='v4l2_pair', left='0', right='')
    with pytest.raises(ValueError, match='encoding must be'):
        SourceParams(encoding='rgb16')
    with pytest.raises(ValueError, match='fourcc'):
        SourceParams(fourcc='MJPEG')


# ------------------------------------------------------------------ V4L2 logic on the synthetic capture
class Recording:
    """Wraps a capture and logs the calls, to check the grab/retrieve order."""

    def __init__(self, cap, name: str, log: list[str], clock: FakeTime | None = None, grab_ns: int = 0) -> None:
        self.cap, self.name, self.log, self.clock, self.grab_ns = cap, name, log, clock, grab_ns

    def __getattr__(self, attr):
        return getattr(self.cap, attr)

    def grab(self):
        self.log.append(f'{self.name}.grab')
        if self.clock is not None:
            self.clock.ns += self.grab_ns  # the grab blocks until this device's next frame
        return self.cap.grab()

    def retrieve(self):
        self.log.append(f'{self.name}.retrieve')
        return self.cap.retrieve()


def test_v4l2_pair_grabs_both_before_decoding_and_reports_the_skew():
    clock, log, d = FakeTime(), [], 6
    left = CameraStream(
        'left',
        lambda: Recording(SyntheticCapture(W, H, d, 'left'), 'L', log, clock, 20_000_000),
        clock,
        monotonic_ns=clock,
    )
    right = CameraStream(
        'right',
        lambda: Recording(SyntheticCapture(W, H, d, 'right'), 'R', log, clock, 4_000_000),
        clock,
        monotonic_ns=clock,
    )
    src = PairSource(left, right)
    frames = [src.read() for _ in range(3)]
    assert log[:4] == ['L.grab', 'R.grab', 'L.retrieve', 'R.retrieve']
    for k, f in enumerate(frames):
        assert f.skew_ns == 4_000_000  # right grab returned 4 ms after the left one
        # stamp = mean of the grab times; the last right grab returned at clock.ns, each read took 24 ms
        assert f.stamp_ns == clock.ns - 2_000_000 - (2 - k) * 24_000_000
        # the synthetic plane: right(u) = left(u + d), exactly (no compression on this path)
        np.testing.assert_array_equal(f.right[4:, : W - d], f.left[4:, d:])
        assert f.left[0, 0, 0] == k == f.right[0, 0, 0]  # the synthetic frame counter: both in step
    assert src.skew_stats_ms() == (pytest.approx(4.0), pytest.approx(4.0))
    assert any('left: opened (160x120' in e for e in src.events())


def test_lost_device_is_reported_and_reopened_after_the_pause():
    clock = FakeTime()
    opened: list[SyntheticCapture] = []

    def opener():
        if len(opened) == 1 and clock.ns < first_loss[0] + 500_000_000:
            raise OSError('/dev/video0 does not exist')  # still unplugged half a second later
        cap = SyntheticCapture(W, H, 8, 'sbs', fail_after=3 if not opened else None)
        opened.append(cap)
        return cap

    first_loss = [10**18]
    cam = CameraStream('camera /dev/video0', opener, clock, reopen_delay_s=0.4, sleep=clock.sleep, monotonic_ns=clock)
    src = SideBySideSource(cam)
    got = []
    for _ in range(200):
        f = src.read()
        if f is None and first_loss[0] == 10**18:
            first_loss[0] = clock.ns
        got.append(f)
        if sum(x is not None for x in got) == 6:
            break
    delivered = [x for x in got if x is not None]
    assert len(delivered) == 6 and len(opened) == 2
    assert cam.losses == 2 and cam.opens == 2  # the failed read, then the failed reopen at +0.4 s
    events = src.events()
    assert any('read failed (device lost?); retrying in 0.4 s' in e for e in events)
    assert any('does not exist (2 failures in a row); retrying' in e for e in events)
    assert any('reopen 1' in e for e in events)
    assert clock.ns - first_loss[0] >= 800_000_000  # two pauses before the second open
    for f in delivered:
        assert f.left.shape == (H, W, 3)
        np.testing.assert_array_equal(f.right[4:, : W - 8], f.left[4:, 8:])


def test_a_camera_that_never_appears_is_retried_with_fewer_and_fewer_reports():
    clock = FakeTime()

    def opener():
        raise OSError('/dev/video5 does not exist')

    cam = CameraStream('camera 5', opener, clock, reopen_delay_s=1.0, sleep=clock.sleep, monotonic_ns=clock)
    while cam.losses < 20:
        assert cam.grab() is None
    assert cam.opens == 0 and clock.ns - 5_000_000_000 >= 19_000_000_000  # one attempt per second
    assert [e.split('(')[-1] for e in cam.events][1:] == [
        f'{n} failures in a row); retrying in 1 s' for n in (2, 4, 8, 16)
    ]


class DriverStamped(SyntheticCapture):
    """A capture whose POS_MSEC is a driver buffer timestamp on the monotonic clock."""

    monotonic: FakeTime | None = None
    age_ms: float = 0.0

    def get(self, prop):
        if prop == cv2.CAP_PROP_POS_MSEC:
            return self.monotonic.ns / 1e6 - self.age_ms
        return super().get(prop)


def test_driver_timestamps_are_used_only_when_plausible():
    ros_clock, mono = FakeTime(1_700_000_000_000_000_000), FakeTime(12_000_000_000)
    cap = DriverStamped(W, H, 8, 'sbs')
    cap.monotonic, cap.age_ms = mono, 35.0
    cam = CameraStream('zed', lambda: cap, ros_clock, monotonic_ns=mono)
    assert cam.grab() == ros_clock.ns - 35_000_000 and cam.stamp_source == 'driver'
    cap.age_ms = 5000.0  # not this clock (or a stale buffer): fall back to the grab time
    assert cam.grab() == ros_clock.ns and cam.stamp_source == 'grab time'
    cam.driver_timestamps = False
    cap.age_ms = 35.0
    assert cam.grab() == ros_clock.ns


def test_side_by_side_split_and_odd_width():
    frame = np.arange(4 * 6 * 3, dtype=np.uint8).reshape(4, 6, 3)
    left, right = split_side_by_side(frame)
    np.testing.assert_array_equal(left, frame[:, :3])
    np.testing.assert_array_equal(right, frame[:, 3:])
    with pytest.raises(ValueError, match='odd width 7'):
        split_side_by_side(np.zeros((4, 7, 3), np.uint8))


# ------------------------------------------------------------------ the node, in-process
class Capture:
    def __init__(self, node) -> None:
        self.images = {'left': [], 'right': []}
        self.infos = {'left': [], 'right': []}
        for side in ('left', 'right'):
            node.image_pubs[side].publish = self.images[side].append
            node.info_pubs[side].publish = self.infos[side].append


class Logger:
    def __init__(self) -> None:
        self.warnings: list[str] = []

    def warning(self, text, **_kw):
        self.warnings.append(text)

    def info(self, text, **_kw):
        pass


def _node(**params):
    from wave_perception.stereo.stereo_source_node import StereoSourceNode

    overrides = [Parameter(k, value=v) for k, v in {'realtime': False, **params}.items()]
    return StereoSourceNode(parameter_overrides=overrides)


def test_node_publishes_matching_stamps_and_camera_info_from_the_yamls(ros, videos):
    from wave_perception.ros.images import image_to_array

    left_yaml, right_yaml = _write_pair_yamls(videos['dir'])
    node = _node(mode='video_sbs', left=videos['sbs'], left_calibration=left_yaml, right_calibration=right_yaml)
    cap = Capture(node)
    steps = [node.step() for _ in range(N + 1)]
    assert steps == [True] * N + [False] and node.ended and node.frames == N
    li, ri = cap.images['left'], cap.images['right']
    assert len(li) == len(ri) == len(cap.infos['left']) == len(cap.infos['right']) == N
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in li]
    assert stamps == [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in ri]
    assert np.all(np.diff(stamps) == PERIOD_NS)
    assert {m.header.frame_id for m in li} == {'stereo_left_optical'}
    assert {m.header.frame_id for m in ri} == {'stereo_right_optical'}
    assert all(a.header == b.header for a, b in zip(li, cap.infos['left']))
    info = cap.infos['right'][0]
    assert (info.width, info.height) == (W, H) and info.k[0] == pytest.approx(200.0)
    assert info.p[3] == pytest.approx(-200.0 * 0.12) and cap.infos['left'][0].p[3] == 0.0
    assert li[3].encoding == 'bgr8'
    assert _close(image_to_array(li[3]), _left_content(3)) and _close(image_to_array(ri[3]), _right_content(3))
    node.destroy_node()


def test_node_without_calibration_publishes_zero_K_and_warns_once(ros, videos):
    node = _node(
        mode='video_pair',
        left=videos['left'],
        right=videos['right'],
        encoding='mono8',
        left_frame_id='cam_top',
        right_frame_id='cam_bottom',
    )
    log = Logger()
    node.get_logger = lambda: log
    cap = Capture(node)
    for _ in range(4):
        node.step()
    assert len(cap.infos['left']) == 4
    assert all(list(m.k) == [0.0] * 9 and (m.width, m.height) == (W, H) for m in cap.infos['left'] + cap.infos['right'])
    assert len(log.warnings) == 1 and 'K = 0' in log.warnings[0]
    assert cap.images['left'][0].encoding == 'mono8' and cap.images['left'][0].header.frame_id == 'cam_top'
    assert cap.infos['right'][0].header.frame_id == 'cam_bottom'
    node.destroy_node()


def test_node_refuses_a_calibration_for_another_size_and_a_missing_file(ros, videos, tmp_path):
    left_yaml, right_yaml = _write_pair_yamls(tmp_path, width=2 * W, height=2 * H)
    node = _node(mode='video_sbs', left=videos['sbs'], left_calibration=left_yaml, right_calibration=right_yaml)
    with pytest.raises(ValueError, match=r'is for 320x240 images but the left frames are 160x120'):
        node.step()
    node.destroy_node()
    with pytest.raises(ValueError, match=r'missing\.avi does not exist'):
        _node(mode='video_sbs', left=str(tmp_path / 'missing.avi'))
    with pytest.raises(ValueError, match=r'left calibration .*nope\.yaml: file does not exist'):
        _node(mode='video_sbs', left=videos['sbs'], left_calibration=str(tmp_path / 'nope.yaml'))


def test_node_drops_pairs_with_too_much_skew(ros):
    from wave_perception.stereo.stereo_source_node import StereoSourceNode

    clock = FakeTime()
    grab_ns = iter([0, 2_000_000, 0, 30_000_000] * 3)

    class Skewed(SyntheticCapture):
        def grab(self):
            clock.ns += next(grab_ns)
            return super().grab()

    left = CameraStream('l', lambda: Skewed(W, H, 8, 'left'), clock, monotonic_ns=clock)
    right = CameraStream('r', lambda: Skewed(W, H, 8, 'right'), clock, monotonic_ns=clock)
    node = StereoSourceNode(
        source=PairSource(left, right),
        parameter_overrides=[
            Parameter('mode', value='v4l2_pair'),
            Parameter('right', value='/dev/video1'),
            Parameter('max_skew', value=0.010),
        ],
    )
    cap = Capture(node)
    for _ in range(4):
        node.step()
    assert len(cap.images['left']) == 2 and node.drops.total == 2  # 2 ms kept, 30 ms dropped
    node.destroy_node()


# ------------------------------------------------------------------ ./wave live argument handling
def test_live_cli_source_parameters(tmp_path, videos):
    from wave_perception.operator.live import build_parser, source_parameters

    def params(*argv):
        return source_parameters(build_parser().parse_args(list(argv)))

    left_yaml, right_yaml = _write_pair_yamls(tmp_path)
    p = params('--video', videos['sbs'], '--calibration', str(tmp_path), '--fps', '15', '--loop')
    assert p['mode'] == 'video_sbs' and p['left'] == os.path.abspath(videos['sbs'])
    assert p['left_calibration'] == os.path.abspath(left_yaml) and p['right_calibration'] == os.path.abspath(right_yaml)
    assert p['fps'] == 15.0 and p['loop'] is True and p['realtime'] is True
    p = params('--video', videos['left'], '--video-right', videos['right'])
    assert p['mode'] == 'video_pair' and 'left_calibration' not in p
    assert params('--test-pattern')['mode'] == 'test_pattern'
    with pytest.raises(ValueError, match=r'/dev/video97 does not exist \(cameras present'):
        params('--sbs', '/dev/video97')
    with pytest.raises(ValueError, match=r'--left needs --right'):
        params('--left', '/dev/video0')
    with pytest.raises(ValueError, match=r'--video .*gone\.mp4 does not exist'):
        params('--video', str(tmp_path / 'gone.mp4'))
    empty = tmp_path / 'empty'
    empty.mkdir()
    with pytest.raises(ValueError, match=r'left calibration .*left\.yaml: file does not exist'):
        params('--video', videos['sbs'], '--calibration', str(empty))
    assert isinstance(build_parser().parse_args(['--sbs', '0', '--foxglove']), argparse.Namespace)
