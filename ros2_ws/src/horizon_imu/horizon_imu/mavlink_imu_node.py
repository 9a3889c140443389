"""ROS 2 node: Pixhawk MAVLink stream (or a .tlog replay) -> /imu/data and /imu/rpy.

Thin adapter around :mod:`horizon_imu.mavlink_imu` (all conversion logic lives there):

* ``/imu/data``  sensor_msgs/Imu, base_link FLU attitude in ENU exactly as MAVROS's imu
  plugin publishes it; one message per ATTITUDE (or ATTITUDE_QUATERNION) received,
  never re-published, stamped with the vehicle time mapped onto ROS time.
* ``/imu/rpy``   geometry_msgs/Vector3Stamped (x=roll, y=pitch, z=yaw) [rad], same stamp;
  by default the autopilot's own NED/FRD angles (yaw = heading, clockwise from north).

A MAVLink reader thread does the blocking I/O; rclpy spins in the main thread.
"""

from __future__ import annotations

import sys
import threading
import time

import rclpy
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu

from horizon_imu.mavlink_imu import (
    MAV_RESULT_NAMES,
    ClockOffsetEstimator,
    ImuConfig,
    ImuSample,
    MavlinkImuConverter,
    MavlinkLink,
    parse_connection,
)
from wave_perception.ros.messages import time_from_ns

# MAVLink message ids we ask the autopilot to stream.
MSG_SYSTEM_TIME = 2
MSG_ATTITUDE = 30


def _float_param(node: Node, name: str, default: float, lo: float, hi: float, text: str) -> float:
    d = ParameterDescriptor(
        description=text, floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    )
    return float(node.declare_parameter(name, float(default), d).value)


def _int_param(node: Node, name: str, default: int, lo: int, hi: int, text: str) -> int:
    d = ParameterDescriptor(description=text, integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)])
    return int(node.declare_parameter(name, int(default), d).value)


def _str_param(node: Node, name: str, default: str, text: str) -> str:
    return str(node.declare_parameter(name, default, ParameterDescriptor(description=text)).value)


def _bool_param(node: Node, name: str, default: bool, text: str) -> bool:
    return bool(node.declare_parameter(name, default, ParameterDescriptor(description=text)).value)


class MavlinkImuNode(Node):
    """Publishes /imu/data and /imu/rpy from a MAVLink connection or a .tlog."""

    def __init__(self) -> None:
        super().__init__('mavlink_imu')
        p = self
        self.connection = _str_param(
            p,
            'connection',
            'udpin:0.0.0.0:14550',
            'MAVLink source: serial:/dev/ttyACM0[:baud], /dev/ttyUSB0, '
            'udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a .tlog path',
        )
        self.baud = _int_param(p, 'baud', 57600, 1200, 12_000_000, 'serial baud rate [bit/s]')
        self.rate_hz = _float_param(
            p,
            'rate_hz',
            50.0,
            0.0,
            400.0,
            'ATTITUDE rate requested with SET_MESSAGE_INTERVAL [Hz]; 0 = leave the autopilot stream rates alone',
        )
        frame_id = _str_param(p, 'frame_id', 'base_link', 'header.frame_id of /imu/data (FLU body)')
        o_sd = _float_param(
            p,
            'orientation_stdev',
            1.0,
            0.0,
            10.0,
            'orientation standard deviation [rad] (MAVROS default 1.0); 0 = unknown',
        )
        w_sd = _float_param(
            p,
            'angular_velocity_stdev',
            0.000349065850398866,
            0.0,
            10.0,
            'angular velocity standard deviation [rad/s] (MAVROS default 0.02 deg/s)',
        )
        a_sd = _float_param(
            p,
            'linear_acceleration_stdev',
            0.0003,
            0.0,
            100.0,
            'linear acceleration standard deviation [m/s^2] (MAVROS default)',
        )
        acc_age = _float_param(
            p,
            'accel_max_age_s',
            0.5,
            0.0,
            60.0,
            'acceleration older than this is published as unknown (covariance[0] = -1) [s]; 0 = never (MAVROS)',
        )
        target = _int_param(
            p, 'target_system', 0, 0, 255, 'MAVLink system id of the autopilot; 0 = first autopilot heartbeat'
        )
        self.heartbeat_timeout_s = _float_param(
            p, 'heartbeat_timeout_s', 5.0, 0.1, 600.0, 'wait this long for an autopilot HEARTBEAT [s]'
        )
        self.link_timeout_s = _float_param(
            p, 'link_timeout_s', 3.0, 0.1, 600.0, 'no MAVLink message for this long = link lost [s]'
        )
        self.reconnect_period_s = _float_param(
            p, 'reconnect_period_s', 2.0, 0.1, 600.0, 'pause between reconnection attempts [s]'
        )
        self.command_timeout_s = _float_param(
            p, 'command_timeout_s', 1.0, 0.05, 30.0, 'wait this long for each COMMAND_ACK [s]'
        )
        self.timesync_rate_hz = _float_param(
            p, 'timesync_rate_hz', 1.0, 0.0, 50.0, 'TIMESYNC request rate [Hz]; 0 = off'
        )
        skew = _float_param(
            p,
            'max_system_time_skew_s',
            1.0,
            0.0,
            1e9,
            'use SYSTEM_TIME only if it agrees with receive time within this [s]; 0 = always trust it',
        )
        self.drop_out_of_order = _bool_param(
            p, 'drop_out_of_order', True, 'drop attitudes whose vehicle time is not newer than the last published one'
        )
        self.replay_rate = _float_param(
            p,
            'replay_rate',
            1.0,
            0.0,
            1000.0,
            '.tlog only: 1 = paced by log timestamps, 2 = twice as fast, 0 = as fast as possible',
        )
        self.replay_stamps = _str_param(
            p,
            'replay_stamps',
            'log',
            ".tlog only: 'log' = stamps from the log (via time sync), "
            "'now' = shifted so the first sample is stamped at start",
        )
        self.replay_wait_s = _float_param(
            p,
            'replay_wait_for_subscribers',
            5.0,
            0.0,
            600.0,
            '.tlog only: wait up to this long for a /imu/data subscriber before replaying [s]',
        )
        self.exit_on_replay_end = _bool_param(
            p, 'exit_on_replay_end', True, '.tlog only: shut the node down when the log ends'
        )
        self.publish_clock = _bool_param(
            p, 'publish_clock', False, '.tlog only: publish /clock from the log timestamps'
        )
        self.rpy_convention = _str_param(
            p,
            'rpy_convention',
            'ned_frd',
            "/imu/rpy angles: 'ned_frd' (autopilot roll/pitch/heading) or 'enu_flu' (of the /imu/data quaternion)",
        )
        if self.replay_stamps not in ('log', 'now'):
            raise ValueError(f"replay_stamps must be 'log' or 'now', got {self.replay_stamps!r}")
        if self.rpy_convention not in ('ned_frd', 'enu_flu'):
            raise ValueError(f"rpy_convention must be 'ned_frd' or 'enu_flu', got {self.rpy_convention!r}")
        parse_connection(self.connection, self.baud)  # ValueError on a bad string

        clock = ClockOffsetEstimator(max_system_time_skew_ns=None if skew == 0.0 else int(skew * 1e9))
        self.converter = MavlinkImuConverter(
            ImuConfig(
                frame_id=frame_id,
                orientation_stdev=o_sd,
                angular_velocity_stdev=w_sd,
                linear_acceleration_stdev=a_sd,
                accel_max_age_s=acc_age,
                target_system=target,
            ),
            clock,
        )
        self.link = MavlinkLink(self.connection, self.baud, clock_ns=lambda: self.get_clock().now().nanoseconds)

        self.imu_pub = self.create_publisher(Imu, '/imu/data', qos_profile_sensor_data)
        self.rpy_pub = self.create_publisher(Vector3Stamped, '/imu/rpy', qos_profile_sensor_data)
        self.clock_pub = (
            self.create_publisher(Clock, '/clock', 10) if self.publish_clock and self.link.is_replay else None
        )

        self.published = 0
        self.dropped_out_of_order = 0
        self.dropped_stamp_backwards = 0
        self._last_stamp_ns = -1
        self._stamp_shift_ns: int | None = None
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._run, name='mavlink_reader', daemon=True)
        self._worker.start()

    # ----------------------------------------------------------------- lifecycle
    def close(self) -> None:
        """Stop the reader thread and close the link."""
        self._stop.set()
        if self._worker.is_alive():
            self._worker.join(timeout=3.0)
        self.link.close()
        s = self.converter.stats
        text = (
            f'/imu/data: published {self.published}, attitudes {s.attitude}+{s.attitude_quaternion}q, '
            f'dropped non-finite {s.dropped_nonfinite}, out-of-range {s.dropped_out_of_range}, '
            f'out-of-order {self.dropped_out_of_order}, bad frames {self.link.bad_data}'
        )
        if rclpy.ok(context=self.context):
            self.get_logger().info(text)
        else:  # after Ctrl-C the context is gone and rosout cannot take the line
            print(f'[mavlink_imu] {text}', file=sys.stderr)

    def _run(self) -> None:
        log = self.get_logger()
        while not self._stop.is_set():
            try:
                self._session()
            except (OSError, TimeoutError, ValueError) as exc:
                log.warn(
                    f'/imu/data: MAVLink {self.connection}: {exc}; retrying in {self.reconnect_period_s:.1f} s',
                    throttle_duration_sec=30.0,
                )
            except Exception as exc:  # never let the reader thread die silently
                if self._stop.is_set() or not rclpy.ok(context=self.context):
                    return
                log.error(f'/imu/data: unexpected {type(exc).__name__}: {exc}; reconnecting')
            finally:
                self.link.close()
            if self.link.is_replay and self.link.eof:
                log.info(f'/imu/data: replay of {self.connection} finished ({self.published} messages published)')
                if self.exit_on_replay_end:
                    rclpy.try_shutdown(context=self.context)  # ends spin() in the main thread
                return
            self._stop.wait(self.reconnect_period_s)

    # ----------------------------------------------------------------- one connection
    def _session(self) -> None:
        log = self.get_logger()
        self.link.open()
        self.converter.reset()
        if self.link.is_replay:
            deadline = time.monotonic() + self.replay_wait_s
            while (
                self.imu_pub.get_subscription_count() == 0 and time.monotonic() < deadline and not self._stop.is_set()
            ):
                time.sleep(0.02)
        else:
            hb = self._wait_heartbeat()
            if hb is None:
                return
            log.info(f'/imu/data: connected to system {hb.system} (autopilot {hb.autopilot}) on {self.connection}')
            self._request_streams()
        last_rx = time.monotonic()
        next_sync = next_hb = 0.0
        t_wall0: float | None = None
        t_log0 = 0
        while not self._stop.is_set():
            now = time.monotonic()
            if not self.link.is_replay:
                if now >= next_hb:
                    self.link.send_heartbeat()
                    next_hb = now + 1.0
                if self.timesync_rate_hz > 0 and now >= next_sync:
                    t = self.get_clock().now().nanoseconds
                    self.converter.clock.note_timesync_sent(t)
                    self.link.send_timesync_request(t)
                    next_sync = now + 1.0 / self.timesync_rate_hz
            r = self.link.recv(0.1)
            if r is None:
                if self.link.is_replay:
                    return  # end of log
                if time.monotonic() - last_rx > self.link_timeout_s:
                    log.warn(
                        f'/imu/data: MAVLink link lost: no message for '
                        f'{self.link_timeout_s:.1f} s on {self.connection}; reconnecting'
                    )
                    return
                continue
            last_rx = time.monotonic()
            if self.link.is_replay and self.replay_rate > 0:
                # Pace by the log's own timestamps.
                if t_wall0 is None:
                    t_wall0, t_log0 = last_rx, r.recv_ns
                delay = t_wall0 + (r.recv_ns - t_log0) / 1e9 / self.replay_rate - time.monotonic()
                if delay > 0 and self._stop.wait(delay):
                    return
            msg = r.msg
            if msg.get_type() == 'TIMESYNC' and msg.tc1 == 0 and not self.link.is_replay:
                self.link.send_timesync_reply(self.get_clock().now().nanoseconds, msg.ts1)
            before = (self.converter.stats.dropped_nonfinite, self.converter.stats.dropped_out_of_range)
            sample = self.converter.feed(msg, r.recv_ns)
            after = (self.converter.stats.dropped_nonfinite, self.converter.stats.dropped_out_of_range)
            if after != before:
                log.warn(
                    f'/imu/data: dropped {msg.get_type()} with non-finite or out-of-range fields (total {sum(after)})',
                    throttle_duration_sec=5.0,
                )
            if self.clock_pub is not None:
                c = Clock()
                c.clock = time_from_ns(r.recv_ns + self._shift(r.recv_ns))
                self.clock_pub.publish(c)
            if sample is not None:
                self._publish(sample)

    def _wait_heartbeat(self):
        """wait_heartbeat in short slices so that shutdown is not held up; None if stopped."""
        deadline = time.monotonic() + self.heartbeat_timeout_s
        while not self._stop.is_set():
            remaining = deadline - time.monotonic()
            try:
                return self.link.wait_heartbeat(max(0.01, min(0.25, remaining)))
            except TimeoutError:
                if remaining <= 0.25:
                    raise TimeoutError(
                        f'no autopilot HEARTBEAT on {self.connection} within {self.heartbeat_timeout_s:.1f} s'
                    ) from None
        return None

    def _request_streams(self) -> None:
        if self.rate_hz <= 0:
            return
        log = self.get_logger()
        for mid, rate in ((MSG_ATTITUDE, self.rate_hz), (MSG_SYSTEM_TIME, 1.0)):
            try:
                res = self.link.set_message_interval(mid, rate, self.command_timeout_s)
                if res == 0:
                    log.info(f'/imu/data: message {mid} at {rate:g} Hz accepted')
                else:
                    log.warn(
                        f'/imu/data: SET_MESSAGE_INTERVAL({mid}, {rate:g} Hz) answered '
                        f'{MAV_RESULT_NAMES.get(res, res)}; using the autopilot stream rates'
                    )
            except TimeoutError as exc:
                log.warn(f'/imu/data: {exc}; using the autopilot stream rates')

    # ----------------------------------------------------------------- publishing
    def _shift(self, stamp_ns: int) -> int:
        if not (self.link.is_replay and self.replay_stamps == 'now'):
            return 0
        if self._stamp_shift_ns is None:
            self._stamp_shift_ns = self.get_clock().now().nanoseconds - stamp_ns
        return self._stamp_shift_ns

    def _publish(self, s: ImuSample) -> None:
        if s.out_of_order and self.drop_out_of_order:
            self.dropped_out_of_order += 1
            self.get_logger().warn(
                f'/imu/data: dropped late ATTITUDE (vehicle time {s.time_boot_ms} ms not after '
                f'the last published one; {self.dropped_out_of_order} so far)',
                throttle_duration_sec=5.0,
            )
            return
        stamp_ns = s.stamp_ns + self._shift(s.stamp_ns)
        if stamp_ns <= self._last_stamp_ns:
            # the clock mapping moved (a TIMESYNC estimate replaced receive time): never publish
            # a sample stamped before one already out, consumers rely on increasing stamps
            self.dropped_stamp_backwards += 1
            self.get_logger().warn(
                '/imu/data: dropped a sample whose mapped stamp went back '
                f'{(self._last_stamp_ns - stamp_ns) / 1e6:.1f} ms '
                f'after a clock-sync update ({self.dropped_stamp_backwards} so far)',
                throttle_duration_sec=5.0,
            )
            return
        self._last_stamp_ns = stamp_ns
        m = Imu()
        m.header.frame_id = s.frame_id
        m.header.stamp = time_from_ns(stamp_ns)
        (m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w) = s.orientation_xyzw
        (m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z) = s.angular_velocity_flu
        (m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z) = s.linear_acceleration_flu
        m.orientation_covariance = list(s.orientation_covariance)
        m.angular_velocity_covariance = list(s.angular_velocity_covariance)
        m.linear_acceleration_covariance = list(s.linear_acceleration_covariance)
        v = Vector3Stamped()
        v.header.frame_id = s.frame_id
        v.header.stamp = time_from_ns(stamp_ns)
        rpy = s.rpy_ned_frd if self.rpy_convention == 'ned_frd' else s.rpy_enu_flu
        (v.vector.x, v.vector.y, v.vector.z) = rpy
        try:
            self.imu_pub.publish(m)
            self.rpy_pub.publish(v)
        except Exception:
            if not rclpy.ok(context=self.context):  # Ctrl-C shut the context down
                self._stop.set()
                return
            raise
        self.published += 1


def main(argv: list[str] | None = None) -> int:
    """Entry point (Jazzy demo shape). Returns 0, or 2 on a bad parameter."""
    rclpy.init(args=argv)
    node: MavlinkImuNode | None = None
    try:
        node = MavlinkImuNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        print(f'wave imu_node: error: {exc}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
