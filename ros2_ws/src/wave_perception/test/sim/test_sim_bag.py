"""Simulator bags: topics present, truth consistent with itself, IMU written consistently three ways."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CameraInfo, Image, Imu

from horizon_imu.horizon import attitude_from_line
from horizon_imu.mavlink_imu import MavlinkImuConverter, read_tlog
from wave_perception.bag.bagio import bag_topics, open_bag
from wave_perception.ros.images import image_to_array
from wave_perception.sim.imu import ImuParams
from wave_perception.sim.sea import SeaScenario, SeaSimulation
from wave_perception.sim.sea_bag import write_sea_bag
from wave_stereo_msgs.msg import HorizonLine, TruthBow, TruthWaveArray

SCENE = dict(hs=0.3, tp=3.0, width=320, height=180, duration=0.6, rate_hz=10.0, seed=3, camera_height=0.5)
IMU = ImuParams(mount_roll_deg=1.5, mount_pitch_deg=-2.0, clock_offset_s=0.035, seed=9)


@pytest.fixture(scope='module')
def bag(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp('sim') / 'sea'
    write_sea_bag(SeaSimulation(SeaScenario(**SCENE)), out, IMU, progress=False)
    return out


def _messages(bag: Path) -> dict[str, list]:
    types = {
        '/stereo/left/image_raw': Image,
        '/stereo/right/image_raw': Image,
        '/stereo/left/camera_info': CameraInfo,
        '/stereo/right/camera_info': CameraInfo,
        '/imu/data': Imu,
        '/truth/disparity': Image,
        '/truth/occlusion': Image,
        '/truth/waves': TruthWaveArray,
        '/truth/attitude': Vector3Stamped,
        '/truth/horizon': HorizonLine,
        '/truth/camera_imu': Vector3Stamped,
        '/truth/bow': TruthBow,
    }
    out: dict[str, list] = {t: [] for t in types}
    reader = open_bag(bag)
    for conn, t, data in reader.messages():
        out[conn.topic].append((t, deserialize_message(bytes(data), types[conn.topic])))
    return out


def test_every_topic_is_there_with_one_message_per_frame(bag):
    topics = bag_topics(open_bag(bag))
    n = 6
    for name in (
        '/stereo/left/image_raw',
        '/stereo/right/image_raw',
        '/stereo/left/camera_info',
        '/truth/disparity',
        '/truth/occlusion',
        '/truth/waves',
        '/truth/attitude',
        '/truth/horizon',
    ):
        assert topics[name].count == n, name
    assert topics['/imu/data'].count == pytest.approx(0.6 * 50, abs=1)
    assert topics['/stereo/left/image_raw'].qos[0].reliability.name == 'BEST_EFFORT'


def test_bow_truth_is_the_sea_surface_at_the_bow_at_50_hz(bag):
    """/truth/bow comes from the sea's physics: the surface elevation at the bow's position, the bow
    half a boat length ahead of base_link, sampled every 20 ms over the scene."""
    msgs = _messages(bag)['/truth/bow']
    assert len(msgs) == pytest.approx(0.6 * 50, abs=1)
    stamps = np.array([t for t, _ in msgs], np.int64)
    assert np.all(np.diff(stamps) == 20_000_000)
    assert stamps[0] == SeaScenario(**SCENE).start_stamp_ns
    sim = SeaSimulation(SeaScenario(**SCENE))
    for t_ns, m in msgs[::7]:
        t = (t_ns - sim.scenario.start_stamp_ns) / 1e9
        s = sim.boat.state(np.array(t))
        half = sim.scenario.boat_length / 2.0
        x, y = float(s.x) + half * math.cos(float(s.yaw)), float(s.y) + half * math.sin(float(s.yaw))
        assert (m.position.x, m.position.y) == pytest.approx((x, y), abs=1e-9)
        assert m.elevation == pytest.approx(float(sim.surface.elevation(x, y, t)), abs=1e-5)
        assert m.heave == pytest.approx(float(s.heave), abs=1e-5) and m.header.frame_id == 'world'


def test_camera_info_and_truth_agree(bag):
    msgs = _messages(bag)
    left = msgs['/stereo/left/camera_info'][0][1]
    right = msgs['/stereo/right/camera_info'][0][1]
    fx = left.p[0]
    assert right.p[3] == pytest.approx(-fx * 0.12)  # Tx = -fx B
    assert left.p[3] == 0 and list(left.r) == [1, 0, 0, 0, 1, 0, 0, 0, 1]
    for (t_img, img), (t_d, disp), (_, hz) in zip(
        msgs['/stereo/left/image_raw'], msgs['/truth/disparity'], msgs['/truth/horizon']
    ):
        assert t_img == t_d and img.header.stamp == disp.header.stamp == hz.header.stamp
        d = image_to_array(disp)
        assert d.shape == (180, 320)
        # the truth horizon's roll/pitch are those of its own line (two independent computations)
        roll, pitch = attitude_from_line(hz.slope, hz.intercept, fx, left.p[5], left.p[2], left.p[6])
        assert roll == pytest.approx(hz.roll, abs=1e-5) and pitch == pytest.approx(hz.pitch, abs=1e-5)
        # water is below the horizon: rows well under it have truth disparity, rows well above none
        u = np.arange(320)
        v_h = hz.slope * u + hz.intercept
        rows = np.arange(180)[:, None]
        assert np.isnan(d[rows < v_h - 3]).all()
        below = d[rows > v_h + 20]
        assert np.isfinite(below).mean() > 0.95
        # the range implied by disparity is the range of the sea plane at that row, roughly
        z = fx * 0.12 / below[np.isfinite(below)]
        assert np.nanmedian(z) < 50


def test_imu_in_bag_matches_its_tlog_and_the_truth(bag):
    msgs = _messages(bag)
    imu = [m for _, m in msgs['/imu/data']]
    offset_ns = round(IMU.clock_offset_s * 1e9)
    truth = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: m.vector for _, m in msgs['/truth/attitude']}
    # 1. the .tlog, converted exactly as the MAVLink node converts it, gives the same orientations
    converter = MavlinkImuConverter()
    samples = [s for s in (converter.feed(r.msg, r.recv_ns) for r in read_tlog(str(bag / 'imu.tlog'))) if s is not None]
    assert len(samples) == len(imu)
    for s, m in zip(samples, imu):
        q = (m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w)
        assert np.allclose(np.abs(np.dot(q, s.orientation_xyzw)), 1.0, atol=1e-6)
    # 2. stamps carry the IMU clock offset; attitude = truth rotated by the mounting offset, plus noise
    for m in imu:
        stamp = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        true_ns = stamp - offset_ns
        if true_ns in truth:
            from scipy.spatial.transform import Rotation

            r_imu = Rotation.from_quat([m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w])
            v = truth[true_ns]
            r_true = Rotation.from_euler('ZYX', [v.z, v.y, v.x]) * Rotation.from_euler(
                'ZYX', [0, math.radians(IMU.mount_pitch_deg), math.radians(IMU.mount_roll_deg)]
            )
            assert math.degrees((r_true.inv() * r_imu).magnitude()) < 0.2
    # camera in IMU body: the IMU's misalignment undone, plus the camera's 8 deg mounting pitch
    cam_imu = msgs['/truth/camera_imu'][0][1].vector
    assert math.degrees(cam_imu.x) == pytest.approx(-1.5, abs=0.3)
    assert math.degrees(cam_imu.y) == pytest.approx(8.0 + 2.0, abs=0.3)
    assert cam_imu.z == pytest.approx(0.035)


def test_same_seed_same_bag(bag, tmp_path):
    again = tmp_path / 'again'
    write_sea_bag(SeaSimulation(SeaScenario(**SCENE)), again, IMU, progress=False)
    # compared as messages: CDR padding bytes are not zeroed by the serializer, and repr
    # makes NaN fields (waves that never arrive) compare equal
    a, b = _messages(bag), _messages(again)
    assert {t: len(v) for t, v in a.items()} == {t: len(v) for t, v in b.items()}
    for topic in a:
        for (ta, ma), (tb, mb) in zip(a[topic], b[topic]):
            assert ta == tb and repr(ma) == repr(mb), topic


def test_mono8_bags_are_smaller_and_the_same_scene(tmp_path):
    sc = SeaScenario(**{**SCENE, 'duration': 0.1})
    write_sea_bag(SeaSimulation(sc), tmp_path / 'rgb', IMU, progress=False)
    write_sea_bag(SeaSimulation(sc), tmp_path / 'mono', IMU, encoding='mono8', progress=False)
    size = {k: sum(f.stat().st_size for f in (tmp_path / k).glob('*.mcap')) for k in ('rgb', 'mono')}
    assert size['mono'] < 0.6 * size['rgb']
    rgb = _messages(tmp_path / 'rgb')['/stereo/left/image_raw'][0][1]
    mono = _messages(tmp_path / 'mono')['/stereo/left/image_raw'][0][1]
    assert mono.encoding == 'mono8'
    luma = image_to_array(rgb).astype(float) @ [0.299, 0.587, 0.114]
    assert np.abs(image_to_array(mono) - luma).max() <= 1.0


@pytest.mark.parametrize(
    'flags,needle',
    [
        (['--hs', '-1'], 'hs'),
        (['--camera-height', '-0.5'], 'under water'),
        (['--baseline-length', '0'], 'baseline_length'),
        (['--resolution', '32x20'], 'too small'),
        (['--resolution', 'big'], 'resolution'),
    ],
)
def test_impossible_scenarios_fail_cleanly(tmp_path, flags, needle):
    root = Path(__file__).resolve().parents[5]
    result = subprocess.run(
        [str(root / 'wave'), 'sim', 'sea', *flags, '--out', str(tmp_path / 'x')],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], result.stderr
    assert not (tmp_path / 'x').exists()
