"""wave_tracker node: between the frames of a camera slower than min_publish_rate_hz the tracks go
out predicted, at stamps that never pass the next frame's, and stop when the frames stop (the
node's handlers are called directly with scripted clock times; no ROS graph)."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from wave_perception.ros.messages import stamp_ns, time_from_ns
from wave_perception.waves.tracker import PredictionSchedule
from wave_perception.waves.wave_tracker_node import WaveTrackerNode
from wave_stereo_msgs.msg import WaveLine, WaveLineArray

SPEED = 5.0  # m/s, closing speed of the scripted wave
LATENCY_NS = 30_000_000  # capture -> line array at the tracker
MS = 1_000_000


def _node(**params) -> tuple[WaveTrackerNode, list]:
    node = WaveTrackerNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    out: list = []
    node.pub.publish = out.append
    return node, out


def _lines(capture_ns: int) -> WaveLineArray:
    msg = WaveLineArray(header=Header(stamp=time_from_ns(capture_ns), frame_id='base_link'))
    msg.reference = 1
    msg.lines = [
        WaveLine(range=30.0 - SPEED * capture_ns * 1e-9, range_std=float('nan'), bearing=0.0, crest_height=float('nan'))
    ]
    return msg


def _run(
    node, out, camera_hz: float, t_end_s: float, jitter_ms: float = 0.0, drop=(), seed: int = 0, tick_ns: int = 20 * MS
):
    """Frames at camera_hz until t_end_s (those whose index is in drop never arrive), each arriving
    LATENCY + U(0, jitter) after its capture; the node's timer every tick_ns until 1 s later.
    Returns (clock ns, message) of everything published, and the frames' (capture, arrival) ns."""
    rng = np.random.default_rng(seed)
    caps = [round(k * 1e9 / camera_hz) for k in range(int(t_end_s * camera_hz) + 1)]
    frames = [
        (c, c + LATENCY_NS + round(rng.uniform(0.0, jitter_ms) * MS)) for k, c in enumerate(caps) if k not in drop
    ]
    pending = list(frames)
    sent = []
    for now in range(0, round((t_end_s + 1.0) * 1e9), tick_ns):
        while pending and pending[0][1] <= now:
            capture, arrival = pending.pop(0)
            before = len(out)
            node._on_lines(_lines(capture), now_ns=arrival)
            assert len(out) == before + 1
            sent.append((arrival, out[-1]))
        before = len(out)
        node._predict(now)
        if len(out) > before:
            sent.append((now, out[-1]))
    return sent, frames


def _check_stream(sent, frames, interval_ns, tick_ns=20 * MS, period_ns=100 * MS, max_pred_ns=500 * MS):
    """What every stream must satisfy: stamps strictly increase; a prediction is the last frame's
    stamp plus whole periods, sent within one tick of as long after that frame's arrival (or, for
    a stamp past the next frame's, of that frame being half an interval overdue)."""
    stamps = [stamp_ns(m.header.stamp) for _, m in sent]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    last = None
    for t, m in sent:
        if not m.predicted:
            last = (t, stamp_ns(m.header.stamp), m)
            continue
        arrived, frame_stamp, frame = last
        offset = stamp_ns(m.header.stamp) - frame_stamp
        assert offset % period_ns == 0 and 0 < offset <= max_pred_ns
        assert arrived + offset <= t < arrived + max(offset, 3 * interval_ns // 2) + tick_ns + 1
        assert m.reference == frame.reference == 1
        conf = [tr for tr in frame.tracks if tr.confirmed]
        if conf:  # the confirmed wave's TTI counts down in real time
            p = {tr.id: tr for tr in m.tracks}[conf[0].id]
            assert p.time_to_impact == pytest.approx(conf[0].time_to_impact - offset * 1e-9, rel=1e-5)
            assert p.range == pytest.approx(conf[0].range - conf[0].closing_speed * offset * 1e-9, rel=1e-5)
            assert m.has_next_impact and m.next_impact_id == conf[0].id
    return np.array(stamps), np.array([m.predicted for _, m in sent])


@pytest.mark.parametrize('jitter_ms', [0.0, 40.0])
def test_a_4_hz_camera_gets_tracks_every_100_ms_of_stamp_time(ros, jitter_ms):
    node, out = _node(min_publish_rate_hz=10.0, max_prediction_s=0.5)
    sent, frames = _run(node, out, camera_hz=4.0, t_end_s=3.0, jitter_ms=jitter_ms)
    stamps, predicted = _check_stream(sent, frames, 250 * MS)
    last_capture = frames[-1][0]
    during = stamps <= last_capture
    assert (~predicted).sum() == len(frames) == 13
    # +100 and +200 ms after each frame from the second on (the first gives no frame interval)
    assert predicted[during].sum() == 2 * 11
    assert np.diff(stamps[during & (stamps >= frames[1][0])]).max() <= 100 * MS
    assert sent[-1][1].tracks[0].confirmed  # the wave was confirmed on the way
    # the frames stop: predictions go on for max_prediction_s of stamps, then nothing
    after = stamps[stamps > last_capture]
    assert list(after) == [last_capture + k * 100 * MS for k in range(1, 6)]
    node.destroy_node()


@pytest.mark.parametrize('camera_hz, per_frame', [(7.0, 1), (10.0, 0), (30.0, 0)])
def test_cameras_slower_than_10_hz_get_predictions_the_others_none(ros, camera_hz, per_frame):
    node, out = _node()
    sent, frames = _run(node, out, camera_hz=camera_hz, t_end_s=2.0, jitter_ms=40.0, seed=1)
    stamps, predicted = _check_stream(sent, frames, round(1e9 / camera_hz))
    during = stamps <= frames[-1][0]
    assert predicted[during].sum() == per_frame * (len(frames) - 2)
    assert (~predicted).sum() == len(frames)
    node.destroy_node()


def test_a_dropped_frame_is_bridged_once_it_is_overdue(ros):
    node, out = _node()
    sent, frames = _run(node, out, camera_hz=10.0, t_end_s=2.0, jitter_ms=10.0, drop={10, 11}, seed=2)
    stamps, predicted = _check_stream(sent, frames, 100 * MS)
    during = stamps <= frames[-1][0]
    # frames 9 -> 12: 300 ms of stamps, bridged at +100 and +200 ms
    assert list(stamps[during & predicted]) == [900 * MS + 100 * MS, 900 * MS + 200 * MS]
    arrival_9 = dict(frames)[900 * MS]
    first = next(t for t, m in sent if m.predicted)
    assert first >= arrival_9 + 150 * MS  # half an interval overdue, not earlier
    node.destroy_node()


def test_rate_0_turns_predictions_off(ros):
    node, out = _node(min_publish_rate_hz=0.0)
    sent, frames = _run(node, out, camera_hz=2.0, t_end_s=2.0)
    assert len(sent) == len(frames) == 5 and not any(m.predicted for _, m in sent)
    node.destroy_node()


def test_prediction_schedule_settings():
    with pytest.raises(ValueError, match='min_rate_hz >= 0 and max_prediction_s > 0'):
        PredictionSchedule(-1.0, 0.5)
    with pytest.raises(ValueError, match='min_rate_hz >= 0 and max_prediction_s > 0'):
        PredictionSchedule(10.0, 0.0)
    off = PredictionSchedule(0.0, 0.5)
    on = PredictionSchedule(10.0, 0.5)
    for sched in (off, on):
        sched.frame(0, 0)
        sched.frame(250 * MS, 250 * MS)  # a 4 Hz camera
    assert off.due(400 * MS) is None
    assert on.due(349 * MS) is None and on.due(350 * MS) == 350 * MS and on.due(351 * MS) is None
    assert on.frame_interval_ns() == 250 * MS
