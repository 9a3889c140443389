"""wave_tracker node: tracks go out at min_publish_rate_hz between the frames of a slower camera,
predicted, and stop when the frames stop (the node's handlers are called directly with scripted
clock times; no ROS graph)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from std_msgs.msg import Header
from wave_stereo_msgs.msg import WaveLine, WaveLineArray

from wave_perception.rosutil import time_from_ns
from wave_perception.wave_tracker import PredictionSchedule
from wave_perception.wave_tracker_node import WaveTrackerNode

SPEED = 5.0   # m/s, closing speed of the scripted wave
LATENCY = 0.03   # s, capture -> line array at the tracker


@pytest.fixture
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def _node(**params) -> tuple[WaveTrackerNode, list]:
    node = WaveTrackerNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    out: list = []
    node.pub.publish = out.append
    return node, out


def _lines(stamp_s: float) -> WaveLineArray:
    msg = WaveLineArray(header=Header(stamp=time_from_ns(round(stamp_s * 1e9)), frame_id='base_link'))
    msg.reference = 1
    msg.lines = [WaveLine(range=30.0 - SPEED * stamp_s, range_std=math.nan, bearing=0.0, crest_height=math.nan)]
    return msg


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _run(node, camera_hz: float, t_end: float, tick_s: float = 0.02) -> list[tuple[float, object]]:
    """Frames at camera_hz until t_end, the node's timer every tick_s until 1 s later; (clock time,
    message) of everything published."""
    sent: list[tuple[float, object]] = []
    frames = list(np.arange(0.0, t_end + 1e-9, 1.0 / camera_hz))
    for now in np.arange(0.0, t_end + 1.0, tick_s):
        while frames and frames[0] + LATENCY <= now + 1e-9:
            capture = frames.pop(0)
            node._on_lines(_lines(capture), now_s=capture + LATENCY)
            sent.append((capture + LATENCY, node.pub_out[-1]))
        before = len(node.pub_out)
        node._predict(float(now))
        if len(node.pub_out) > before:
            sent.append((float(now), node.pub_out[-1]))
    return sent


def test_a_4_hz_camera_gets_its_tracks_out_at_10_hz_predicted_in_between(ros):
    node, out = _node(min_publish_rate_hz=10.0, max_prediction_s=0.5)
    node.pub_out = out
    sent = _run(node, camera_hz=4.0, t_end=3.0)
    times = np.array([t for t, _ in sent])
    stamps = np.array([_stamp(m) for _, m in sent])
    predicted = np.array([m.predicted for _, m in sent])
    measured = ~predicted
    assert measured.sum() == 13 and predicted.sum() >= 13   # every frame, and predictions between
    while_frames = times <= 3.0 + LATENCY
    assert np.diff(times[while_frames]).max() <= 0.1 + 0.02 + 1e-9   # one timer tick late at most
    assert np.all(np.diff(stamps) > 0)                                # stamps never go back
    # a prediction is stamped at the last frame's capture time plus the time since its arrival
    last_frame = None
    for t, m in sent:
        if not m.predicted:
            last_frame = (t, _stamp(m), m)
            continue
        t_f, s_f, frame = last_frame
        assert _stamp(m) == pytest.approx(s_f + (t - t_f), abs=1e-6)
        assert m.reference == frame.reference == 1
        conf = [tr for tr in frame.tracks if tr.confirmed]
        if conf:
            dt = _stamp(m) - s_f
            p = {tr.id: tr for tr in m.tracks}[conf[0].id]
            assert p.time_to_impact == pytest.approx(conf[0].time_to_impact - dt, rel=1e-5)   # counts down
            assert p.range == pytest.approx(conf[0].range - conf[0].closing_speed * dt, rel=1e-5)
            assert m.has_next_impact and m.next_impact_id == conf[0].id
    assert sent[-1][1].tracks[0].confirmed   # the wave was tracked and confirmed on the way
    # the frames stop at 3 s: predictions go on for max_prediction_s, then nothing
    after = times[times > 3.0 + LATENCY]
    assert after.size and after.max() <= 3.0 + LATENCY + 0.5 + 1e-9
    assert np.all(predicted[times > 3.0 + LATENCY])
    node.destroy_node()


def test_a_10_hz_camera_needs_no_prediction_and_rate_0_turns_them_off(ros):
    node, out = _node()
    node.pub_out = out
    sent = _run(node, camera_hz=10.0, t_end=2.0)
    during = [m for t, m in sent if t <= 2.0 + LATENCY]
    assert not any(m.predicted for m in during) and len(during) == 21
    node.destroy_node()
    node, out = _node(min_publish_rate_hz=0.0)
    node.pub_out = out
    sent = _run(node, camera_hz=2.0, t_end=2.0)
    assert len(sent) == 5 and not any(m.predicted for _, m in sent)
    node.destroy_node()


def test_prediction_schedule_rejects_bad_settings():
    with pytest.raises(ValueError, match='min_rate_hz >= 0 and max_prediction_s > 0'):
        PredictionSchedule(-1.0, 0.5)
    with pytest.raises(ValueError, match='min_rate_hz >= 0 and max_prediction_s > 0'):
        PredictionSchedule(10.0, 0.0)
    assert PredictionSchedule(0.0, 0.5).due(1.0) is None   # no frame yet, and off
