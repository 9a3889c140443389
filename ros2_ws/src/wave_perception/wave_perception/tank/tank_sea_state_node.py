"""tank_sea_state: sea-state statistics of every marker series (thin adapter).

Subscribes to ``tank/markers`` and every ``period`` seconds publishes one ``tank/sea_state``
(wave_stereo_msgs/SeaState) per marker whose latest gap-free series is at least
``min_duration`` long (zero-upcrossing and spectral parameters, seed 000's Tables 2-3). With the
water depth (parameter ``depth`` > 0) it publishes a second one per marker, ``<name>_eulerian``:
the series corrected to the marker's mooring point from its own x, y track (tank/eulerian.py).
"""

from __future__ import annotations

import math
import sys
from collections import deque

import numpy as np
from rclpy.node import Node

from wave_perception.ros.messages import stamp_ns, time_from_ns
from wave_perception.ros.node import declare_parameter, run_node
from wave_perception.ros.qos import stage_qos
from wave_perception.seastate import analyse_series
from wave_perception.tank.eulerian import eulerian_elevation
from wave_stereo_msgs.msg import MarkerArray, MarkerObservation, SeaState


class TankSeaStateNode(Node):
    """MarkerArray in, SeaState per marker out."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('tank_sea_state', **node_kwargs)
        d = lambda *a: declare_parameter(self, *a)  # noqa: E731
        self.period = d('period', 10.0, 's between sea-state publications')
        self.min_duration = d('min_duration', 20.0, 's of gap-free series needed for a sea state')
        self.window = d('window', 600.0, 's, longest series kept per marker')
        self.depth = d('depth', 0.0, 'm, water depth for the Eulerian series (<name>_eulerian); 0: none')
        self.series: dict[str, deque] = {}
        self.last_stamp = 0
        self.create_subscription(MarkerArray, 'tank/markers', self._on_markers, stage_qos(self, 50))
        self.pub = self.create_publisher(SeaState, 'tank/sea_state', stage_qos(self, 20))
        self.create_timer(self.period, self._publish)
        self._said_short: set[str] = set()

    def _on_markers(self, msg: MarkerArray) -> None:
        stamp = stamp_ns(msg.header.stamp)
        self.last_stamp = max(self.last_stamp, stamp)
        for m in msg.markers:
            buf = self.series.setdefault(m.name, deque())
            lost = m.status == MarkerObservation.STATUS_LOST
            buf.append((stamp, math.nan if lost else m.elevation, m.position.x, m.position.y))
            while buf and stamp - buf[0][0] > self.window * 1e9:
                buf.popleft()

    def _latest_clean(self, buf: deque) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The newest run of the series without NaN: t (s), elevation (m), lab x, y (m)."""
        stamps = np.array([r[0] for r in buf], dtype=np.int64)
        rows = np.array(buf, dtype=float)  # stamp (as float, unused), elevation, x, y
        bad = np.flatnonzero(~np.isfinite(rows[:, 1]))
        start = bad[-1] + 1 if len(bad) else 0
        return (stamps[start:] - stamps[0]) * 1e-9, rows[start:, 1], rows[start:, 2:4]

    def _publish(self) -> None:
        for name, buf in self.series.items():
            if not buf:
                continue
            t, eta, xy = self._latest_clean(buf)
            if len(t) < 2 or t[-1] - t[0] < self.min_duration:
                if name not in self._said_short:
                    self.get_logger().info(
                        f'{name}: {0 if len(t) < 2 else t[-1] - t[0]:.1f} s of clean series, '
                        f'waiting for {self.min_duration:.0f} s before a sea state'
                    )
                    self._said_short.add(name)
                continue
            series = [(name, eta)]
            if self.depth > 0:
                try:
                    rate = 1.0 / float(np.median(np.diff(t)))
                    series.append((f'{name}_eulerian', eulerian_elevation(eta, xy, rate, self.depth)[0]))
                except ValueError as exc:
                    self.get_logger().warning(f'{name}: no Eulerian series: {exc}', throttle_duration_sec=30.0)
            for series_name, values in series:
                self._publish_one(series_name, t, values, buf[-1][0])

    def _publish_one(self, name: str, t: np.ndarray, eta: np.ndarray, stamp: int) -> None:
        """One SeaState of the series (t s, eta m), stamped with its newest frame."""
        try:
            r = analyse_series(name, t, eta)
        except ValueError as exc:
            self.get_logger().warning(f'{name}: no sea state: {exc}', throttle_duration_sec=30.0)
            return
        out = SeaState(
            series_name=name,
            n_samples=int(r.n_samples),
            sample_rate=float(r.sample_rate),
            duration=float(r.duration),
            min=float(r.min),
            max=float(r.max),
            std=float(r.std),
            skewness=float(r.skewness),
            kurtosis=float(r.kurtosis),
            n_waves=int(r.n_waves),
            hmax=float(r.hmax),
            hmean=float(r.hmean),
            hrms=float(r.hrms),
            h1_10=float(r.h1_10),
            t1_10=float(r.t1_10),
            h1_3=float(r.h1_3),
            t1_3=float(r.t1_3),
            tmean=float(r.tmean),
            hm0=float(r.hm0),
            tp=float(r.tp),
            fp=float(r.fp),
            tm01=float(r.tm01),
            tm02=float(r.tm02),
        )
        out.header.frame_id = 'tank'
        out.header.stamp = time_from_ns(stamp)
        self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    return run_node(TankSeaStateNode, args, prog='tank_sea_state')


if __name__ == '__main__':
    sys.exit(main())
