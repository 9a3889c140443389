"""wave_tracker: Kalman-tracked waves with time to impact (thin adapter of waves.tracker).

Subscribes to ``waves/lines``; for every line array publishes ``waves/tracks``
(wave_stereo_msgs/TrackedWaveArray, reliable, depth 10) with the lines' capture stamp and frame
``base_link``: every track (id, range, closing speed, time to impact and their standard
deviations, size class, age, hits) and the next impact. A frame out of order is dropped and
counted, never tracked.

Between the frames of a camera slower than ``min_publish_rate_hz`` (10 Hz), or across a frame
the detector dropped, the latest frame's tracks are predicted (constant velocity) to its capture
stamp plus whole periods of 1 / min_publish_rate_hz and published with ``predicted`` true, each
as long after the frame's arrival as its stamp is after the frame's (one timer tick, a fifth of
the period, late at most). A predicted stamp always lies before the next frame's expected
stamp (wave_tracker.PredictionSchedule). The prediction never changes the tracker. Predictions
stop ``max_prediction_s`` after the last frame's stamp; a consumer's staleness watchdog should
look at the newest message with ``predicted`` false. Time is the node's clock (``use_sim_time``
follows ``/clock``). ``./wave run``'s lossless replays turn predictions off (their outputs stay
one message per frame).
"""

from __future__ import annotations

import math
import sys

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from std_msgs.msg import Header

from wave_perception.ros.messages import stamp_ns, time_from_ns
from wave_perception.ros.node import InputDrops, declare_parameters_from, run_node
from wave_perception.ros.qos import stage_qos
from wave_perception.waves.tracker import (
    PredictionSchedule,
    TrackerParams,
    TrackSnapshot,
    WaveTracker,
    measurements_from_lines,
)
from wave_stereo_msgs.msg import TrackedWave, TrackedWaveArray, WaveLineArray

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
        rate = self.declare_parameter(
            'min_publish_rate_hz',
            10.0,
            ParameterDescriptor(
                description='Hz, between the frames of a slower camera the tracks are predicted at this '
                'rate (predicted: true); 0 = only on frames'
            ),
        ).value
        max_prediction = self.declare_parameter(
            'max_prediction_s',
            0.5,
            ParameterDescriptor(description='s, no prediction stamped later than this after the last frame'),
        ).value
        self.schedule = PredictionSchedule(float(rate), float(max_prediction))
        self.reference = 0  # of the latest line array: predictions carry it on
        self.drops = InputDrops(self)
        qos = stage_qos(self, 10)
        self.create_subscription(WaveLineArray, 'waves/lines', self._on_lines, qos)
        self.pub = self.create_publisher(TrackedWaveArray, 'waves/tracks', qos)
        if rate > 0:
            self.create_timer(0.2 / rate, lambda: self._predict(self._now_ns()))

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_lines(self, msg: WaveLineArray, now_ns: int | None = None) -> None:
        stamp = stamp_ns(msg.header.stamp)
        snap = self.tracker.update(stamp * 1e-9, measurements_from_lines(msg.lines))
        if snap.dropped:
            self.drops.drop('waves/lines', 'frame out of order (stamp not newer than the last)')
            return
        self.reference = int(msg.reference)
        self.schedule.frame(self._now_ns() if now_ns is None else now_ns, stamp)
        self._publish(snap, msg.header.stamp)

    def _predict(self, now_ns: int) -> None:
        """Publish the tracks predicted to the schedule's next stamp if one is due at now_ns."""
        stamp = self.schedule.due(now_ns)
        if stamp is not None:
            self._publish(self.tracker.predict(stamp * 1e-9), time_from_ns(stamp))

    def _publish(self, snap: TrackSnapshot, stamp) -> None:
        out = TrackedWaveArray(
            header=Header(stamp=stamp, frame_id='base_link'),
            predicted=bool(snap.predicted),
            reference=self.reference,
            has_next_impact=bool(snap.has_next_impact),
            next_impact_id=int(snap.next_impact_id),
            next_time_to_impact=float(snap.next_time_to_impact),
            next_time_to_impact_std=float(snap.next_time_to_impact_std),
        )
        out.tracks = [
            TrackedWave(
                id=int(t.id),
                confirmed=bool(t.confirmed),
                range=float(t.range),
                range_std=float(t.range_std),
                closing_speed=float(t.closing_speed),
                closing_speed_std=float(t.closing_speed_std),
                time_to_impact=float(t.time_to_impact),
                time_to_impact_std=float(t.time_to_impact_std),
                bearing=float(t.bearing),
                size_class=int(t.size_class),
                occlusion_area=float(t.occlusion_area),
                height=float(t.height),
                first_seen=time_from_ns(round(t.first_seen * 1e9)),
                age=float(t.age),
                hits=int(t.hits),
                misses=int(t.misses),
            )
            for t in snap.tracks
            if math.isfinite(t.range)
        ]
        self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    return run_node(WaveTrackerNode, args, prog='wave_tracker')


if __name__ == '__main__':
    sys.exit(main())
