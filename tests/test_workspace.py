"""The workspace, the message contract over DDS, bag replay and recording (issue 2)."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import pytest
from helpers.samples import as_dict, close, sample_messages
from mcap_ros2.reader import read_ros2_messages
from rclpy.serialization import deserialize_message
from std_msgs.msg import Header
from wavetest import ROOT, assert_one_line_error, start_helper, wave

from wave_perception.bag.bagio import BagWriter, bag_topics, open_bag, reliable_qos, sensor_data_qos
from wave_perception.ros.messages import import_message_type
from wave_stereo_msgs.msg import WaveLineArray


def test_second_setup_reuses_environment_and_build():
    result = wave('setup')
    assert result.returncode == 0, result.stderr
    assert 'installing' not in result.stderr and 'building' not in result.stderr, result.stderr
    assert (ROOT / 'ros2_ws' / 'install' / 'wave_stereo_msgs').is_dir()


def test_help_lists_subcommands():
    result = subprocess.run([str(ROOT / 'wave'), '--help'], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0
    for name in ('setup', 'test', 'demo', 'run', 'play', 'record'):
        assert f'  {name}' in result.stdout


def test_two_processes_exchange_a_custom_message(tmp_path):
    """A wave_stereo_msgs message crosses DDS between two separate processes, field for field."""
    out = tmp_path / 'got.jsonl'
    collector = start_helper(
        'collect_topics.py', str(out), '6', '/sample/WaveLineArray:wave_stereo_msgs/msg/WaveLineArray'
    )
    publisher = start_helper('publish_samples.py', '4')
    publisher.wait(timeout=20)
    collector.wait(timeout=20)
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert rows, 'no message crossed between the processes'
    got = deserialize_message(bytes.fromhex(rows[0]['data']), WaveLineArray)
    close(as_dict(got), as_dict(sample_messages()['WaveLineArray']))


def _write_test_bag(path: Path) -> dict[str, list[int]]:
    """A bag of two topics with distinct header stamps; returns topic -> stamps in bag order."""
    stamps = {'/test/header': [], '/test/lines': []}
    with BagWriter(path) as writer:
        writer.add_topic('/test/header', 'std_msgs/msg/Header', [reliable_qos(100)])
        writer.add_topic('/test/lines', 'wave_stereo_msgs/msg/WaveLineArray', [reliable_qos(100)])
        writer.add_topic('/test/other', 'std_msgs/msg/Header', [sensor_data_qos()])
        ts = writer.typestore
        HeaderT = ts.types['std_msgs/msg/Header']
        TimeT = ts.types['builtin_interfaces/msg/Time']
        LinesT = ts.types['wave_stereo_msgs/msg/WaveLineArray']
        t0 = 1_700_000_000_000_000_000
        for i in range(40):
            bag_ns = t0 + i * 25_000_000  # 40 Hz for 1 s
            stamp = bag_ns - 3_000_000 + i  # capture time differs from bag time, and is unique
            header = HeaderT(stamp=TimeT(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id=f'f{i}')
            if i % 2 == 0:
                writer.write_message('/test/header', bag_ns, header)
                stamps['/test/header'].append(stamp)
            else:
                lines = LinesT(
                    header=header,
                    source=1,
                    dominant_theta=0.5,
                    horizon_used=False,
                    reference=1,
                    camera_height=0.2,
                    lines=[],
                )
                writer.write_message('/test/lines', bag_ns, lines)
                stamps['/test/lines'].append(stamp)
            writer.write_message('/test/other', bag_ns, header)
    return stamps


def _rows(path: Path) -> list[dict]:
    """The complete JSON lines the collector has written so far."""
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines(keepends=True) if line.endswith('\n')]


def test_play_delivers_every_message_with_its_stamp_in_order(tmp_path):
    bag = tmp_path / 'in'
    stamps = _write_test_bag(bag)
    out = tmp_path / 'got.jsonl'
    collector = start_helper(
        'collect_topics.py',
        str(out),
        '12',
        '/test/header:std_msgs/msg/Header',
        '/test/lines:wave_stereo_msgs/msg/WaveLineArray',
        '/test/other:std_msgs/msg/Header',
    )
    result = wave(
        'play', str(bag), '--topics', '/test/header', '/test/lines', '--wait-for-subscribers', '5', timeout=60
    )
    assert result.returncode == 0, result.stderr
    expected = sum(len(v) for v in stamps.values())
    # the player has returned; the collector may still be handing the last messages to its callback
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and len(_rows(out)) < expected:
        time.sleep(0.1)
    collector.terminate()
    collector.wait(timeout=10)
    rows = _rows(out)
    got = {topic: [r['stamp_ns'] for r in rows if r['topic'] == topic] for topic in stamps}
    assert got == stamps  # every message, its original stamp, in order
    assert not [r for r in rows if r['topic'] == '/test/other']  # nothing else arrives
    assert len(rows) == sum(len(v) for v in stamps.values())


def test_play_keeps_recorded_timing(tmp_path):
    """The bag spans 0.975 s; at --rate 2 the messages take about half of it."""
    bag = tmp_path / 'in'
    _write_test_bag(bag)
    reader = open_bag(bag)
    from wave_perception.bag.bagio import BagPlayback

    offsets = [item.wall_offset_s for item in BagPlayback(reader, ['/test/header', '/test/lines'], rate=2.0)]
    assert offsets[0] == 0.0
    assert offsets[-1] == pytest.approx(0.975 / 2, abs=1e-9)
    window = [item.bag_time_ns for item in BagPlayback(reader, ['/test/header'], start_s=0.5, duration_s=0.2)]
    assert len(window) == 4  # bag times 0.50, 0.55, 0.60, 0.65 s (0.70 s is outside [0.5, 0.7))
    looped = BagPlayback(reader, ['/test/header'], loop=True)
    first_pass = 20
    items = []
    for item in looped:
        items.append(item)
        if len(items) == 2 * first_pass + 1:
            break
    assert items[first_pass].loop_index == 1 and items[first_pass].bag_time_ns == items[0].bag_time_ns
    assert items[first_pass].wall_offset_s > items[first_pass - 1].wall_offset_s
    # a soak's loops move the header stamps on, by the span played plus one 50 ms gap
    restamped = BagPlayback(reader, ['/test/header'], loop=True, restamp_loops=True)
    passes = []
    for item in restamped:
        passes.append(item)
        if len(passes) == first_pass + 1:
            break
    stamp = [deserialize_message(p.data, Header).stamp for p in (passes[0], passes[first_pass])]
    shift = (stamp[1].sec - stamp[0].sec) * 10**9 + stamp[1].nanosec - stamp[0].nanosec
    assert shift == 950_000_000 + 50_000_000
    assert passes[first_pass].bag_time_ns - passes[0].bag_time_ns == shift


def test_record_round_trip_of_every_custom_type(tmp_path):
    """Record each wave_stereo_msgs type live; rosbags and mcap-ros2-support read back equal fields."""
    publisher = start_helper('publish_samples.py', '6')
    bag = tmp_path / 'rec'
    result = wave('record', str(bag), *[f'/sample/{n}' for n in sample_messages()], '--duration', '3.5', timeout=60)
    publisher.wait(timeout=20)
    assert result.returncode == 0, result.stderr
    expected = {f'/sample/{name}': as_dict(msg) for name, msg in sample_messages().items()}

    reader = open_bag(bag)
    topics = bag_topics(reader)
    assert set(topics) == set(expected)
    for name, info in topics.items():
        assert info.count >= 3, (name, info.count)
        assert info.msgdef, f'{name}: no message definition embedded'
    seen = set()
    for conn, _, data in reader.messages():
        msg = deserialize_message(bytes(data), import_message_type(conn.msgtype))
        close(as_dict(msg), expected[conn.topic], conn.topic)
        seen.add(conn.topic)
    assert seen == set(expected)

    # independent reader: mcap + mcap-ros2-support decode from the embedded definitions only
    mcap_files = list(Path(bag).glob('*.mcap'))
    assert len(mcap_files) == 1
    decoded = {}
    for item in read_ros2_messages(str(mcap_files[0])):
        decoded.setdefault(item.channel.topic, item.ros_msg)
    assert set(decoded) == set(expected)
    line = decoded['/sample/WaveLineArray']
    want = expected['/sample/WaveLineArray']
    assert line.header.stamp.sec == want['header']['stamp']['sec']
    assert line.lines[0].occlusion_area == pytest.approx(want['lines'][0]['occlusion_area'])
    assert line.lines[0].size_class == want['lines'][0]['size_class']
    sea = decoded['/sample/SeaState']
    assert sea.series_name == 'probe' and sea.h1_3 == pytest.approx(0.1) and sea.n_waves == 290
    markers = decoded['/sample/MarkerArray']
    assert markers.markers[0].name == 'M5' and markers.markers[0].position.y == pytest.approx(13.0)
    horizon = decoded['/sample/HorizonLine']
    assert list(horizon.points_v) == pytest.approx([100.5, 101.0, 101.5]) and horizon.valid
    tracks = decoded['/sample/TrackedWaveArray']
    assert tracks.tracks[0].id == 42 and tracks.next_time_to_impact == pytest.approx(5.5)


def test_run_replays_and_records_then_stops(tmp_path):
    bag = tmp_path / 'in'
    stamps = _write_test_bag(bag)
    out = tmp_path / 'out'
    result = wave('run', '--bag', str(bag), '--out', str(out), '--record-inputs', timeout=90)
    assert result.returncode == 0, result.stderr
    reader = open_bag(out)
    counts = {name: t.count for name, t in bag_topics(reader).items()}
    assert counts['/test/header'] == len(stamps['/test/header'])
    assert counts['/test/lines'] == len(stamps['/test/lines'])
    got = [deserialize_message(bytes(d), Header).stamp for c, _, d in reader.messages() if c.topic == '/test/header']
    assert [s.sec * 10**9 + s.nanosec for s in got] == stamps['/test/header']
    assert 'recorded' in result.stdout


def test_bad_bags_give_one_clear_error(tmp_path):
    assert_one_line_error(wave('play', str(tmp_path / 'nope.mcap')), 'nope.mcap', 'no such bag')
    corrupt = tmp_path / 'corrupt.mcap'
    corrupt.write_bytes(os.urandom(4096))
    assert_one_line_error(wave('play', str(corrupt)), 'corrupt.mcap', 'cannot read')
    assert_one_line_error(wave('info', str(corrupt)), 'corrupt.mcap')
    bag = tmp_path / 'in'
    _write_test_bag(bag)
    assert_one_line_error(wave('play', str(bag), '--topics', '/nowhere'), str(bag), '/nowhere')


def test_bag_with_undefined_type_gives_one_clear_error(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg('float64 value', 'alien_msgs/msg/Thing'))
    bag = tmp_path / 'alien'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/alien', 'alien_msgs/msg/Thing', typestore=store)
        writer.write(
            conn, 1, store.serialize_cdr(store.types['alien_msgs/msg/Thing'](value=1.0), 'alien_msgs/msg/Thing')
        )
    assert_one_line_error(wave('play', str(bag)), 'alien_msgs/msg/Thing', '/alien')


def test_separate_domains_do_not_hear_each_other(tmp_path):
    """Two test runs take different domain ids and a node in one is not heard in the other."""
    from conftest import acquire_domain_id

    other = acquire_domain_id()
    assert str(other) != os.environ['ROS_DOMAIN_ID']
    out = tmp_path / 'got.jsonl'
    collector = start_helper('collect_topics.py', str(out), '4', '/sample/WaveLine:wave_stereo_msgs/msg/WaveLine')
    env = {**os.environ, 'ROS_DOMAIN_ID': str(other)}
    publisher = start_helper('publish_samples.py', '3', env=env)
    publisher.wait(timeout=20)
    collector.wait(timeout=20)
    assert out.read_text() == ''
