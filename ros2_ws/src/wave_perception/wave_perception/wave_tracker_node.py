"""wave_tracker: Kalman-tracked waves with time to impact (thin adapter of wave_tracker.py).

Subscribes to ``waves/lines``; for every line array (camera rate, >= 10 Hz on the rigs this
is built for) publishes ``waves/tracks`` (wave_stereo_msgs/TrackedWaveArray, reliable, depth
10) with the lines' capture stamp and frame ``base_link``: every track (id, range, closing
speed, time to impact and their standard deviations, size class, age, hits) and the next
impact. A frame out of order is dropped and counted, never tracked.
"""
from __future__ import annotations

import math
import sys

from rclpy.node import Node
from std_msgs.msg import Header
from wave_stereo_msgs.msg import TrackedWave, TrackedWaveArray, WaveLineArray

from wave_perception.rosutil import InputDrops, declare_parameters_from, run_node, stage_qos, time_from_ns
from wave_perception.wave_tracker import TrackerParams, WaveTracker, measurements_from_lines

PARAM_DESCRIPTIONS = {
    'reference': "label only: the lines' own reference field is what is published",
}


class WaveTrackerNode(Node):
    """WaveLineArray in, TrackedWaveArray out."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('wave_tracker', **node_kwargs)
        values = declare_parameters_from(self, TrackerParams(), PARAM_DESCRIPTIONS)
        self.params = TrackerParams(**values)
        self.params.validate()
        self.tracker = WaveTracker(self.params)
        self.drops = InputDrops(self)
        qos = stage_qos(self, 10)
        self.create_subscription(WaveLineArray, 'waves/lines', self._on_lines, qos)
        self.pub = self.create_publisher(TrackedWaveArray, 'waves/tracks', qos)

    def _on_lines(self, msg: WaveLineArray) -> None:
        stamp_s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        snap = self.tracker.update(stamp_s, measurements_from_lines(msg.lines))
        if snap.dropped:
            self.drops.drop('waves/lines', 'frame out of order (stamp not newer than the last)')
            return
        out = TrackedWaveArray(header=Header(stamp=msg.header.stamp, frame_id='base_link'),
                               reference=int(msg.reference), has_next_impact=bool(snap.has_next_impact),
                               next_impact_id=int(snap.next_impact_id),
                               next_time_to_impact=float(snap.next_time_to_impact),
                               next_time_to_impact_std=float(snap.next_time_to_impact_std))
        out.tracks = [TrackedWave(
            id=int(t.id), confirmed=bool(t.confirmed), range=float(t.range), range_std=float(t.range_std),
            closing_speed=float(t.closing_speed), closing_speed_std=float(t.closing_speed_std),
            time_to_impact=float(t.time_to_impact), time_to_impact_std=float(t.time_to_impact_std),
            bearing=float(t.bearing), size_class=int(t.size_class), occlusion_area=float(t.occlusion_area),
            height=float(t.height), first_seen=time_from_ns(round(t.first_seen * 1e9)), age=float(t.age),
            hits=int(t.hits), misses=int(t.misses))
            for t in snap.tracks if math.isfinite(t.range)]
        self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    return run_node(WaveTrackerNode, args, prog='wave_tracker')


if __name__ == '__main__':
    sys.exit(main())

