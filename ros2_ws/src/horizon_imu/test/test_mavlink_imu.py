"""Tests of horizon_imu.mavlink_imu against the real ArduPilot tlog, hand-computed unit
conversions, scripted TIMESYNC exchanges and a pymavlink UDP loopback vehicle."""

from __future__ import annotations

import math
import os
import random
import socket
import sys
import threading
import time

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav2
from scipy.spatial.transform import Rotation

# Run from any directory without installing the package.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from horizon_imu.mavlink_imu import (  # noqa: E402
    ClockOffsetEstimator,
    ImuConfig,
    MavlinkImuConverter,
    MavlinkLink,
    convert_tlog,
    covariance_from_stdev,
    parse_connection,
    read_tlog,
    scaled_imu_to_si,
)

TLOG = os.path.join(os.environ['WAVE_SHARED'], 'data', 'mavlink', 'vtol.tlog')
G = 9.80665


# ---------------------------------------------------------------- independent reference
def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# World axes: ENU <- NED swaps x/y and flips z; body axes: FRD <- FLU flips y and z.
ENU_FROM_NED = np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]])
FRD_FROM_FLU = np.diag([1.0, -1, -1])


def expected_enu_flu_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R_enu<-flu from aerospace Euler angles (NED<-FRD = Rz(yaw) Ry(pitch) Rx(roll))."""
    r_ned_frd = _rot_z(yaw) @ _rot_y(pitch) @ _rot_x(roll)
    return ENU_FROM_NED @ r_ned_frd @ FRD_FROM_FLU


def matrix_from_xyzw(q: tuple[float, float, float, float]) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def euler_ned_from_enu_flu(r_enu_flu: np.ndarray) -> tuple[float, float, float]:
    r = ENU_FROM_NED.T @ r_enu_flu @ FRD_FROM_FLU.T
    return (math.atan2(r[2, 1], r[2, 2]), -math.asin(max(-1.0, min(1.0, r[2, 0]))), math.atan2(r[1, 0], r[0, 0]))


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def frames(*msgs, src_system: int = 1, src_component: int = 1) -> list:
    """Pack messages into MAVLink 2 frames and parse them back (real headers, CRC)."""
    tx = mav2.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    rx = mav2.MAVLink(None)
    rx.robust_parsing = True
    buf = b''.join(bytes(m.pack(tx)) for m in msgs)
    return rx.parse_buffer(buf) or []


def heartbeat():
    return mav2.MAVLink_heartbeat_message(mav2.MAV_TYPE_QUADROTOR, mav2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0, 3)


# ---------------------------------------------------------------- the real tlog
@pytest.fixture(scope='module')
def tlog():
    msgs = read_tlog(TLOG)
    samples, conv = convert_tlog(TLOG)
    return msgs, samples, conv


def test_every_attitude_becomes_one_sample_matching_log_euler(tlog):
    msgs, samples, conv = tlog
    atts = [r.msg for r in msgs if r.msg.get_type() == 'ATTITUDE']
    assert len(atts) > 800  # the log has ~4 Hz over 208 s
    assert len(samples) == len(atts)
    assert conv.stats.attitude == len(atts)
    max_rot_err = max_rpy_err = 0.0
    for att, s in zip(atts, samples):
        assert s.time_boot_ms == att.time_boot_ms
        assert s.source == 'ATTITUDE' and s.frame_id == 'base_link'
        q = np.array(s.orientation_xyzw)
        assert abs(np.linalg.norm(q) - 1.0) < 1e-12
        r_got = matrix_from_xyzw(s.orientation_xyzw)
        r_exp = expected_enu_flu_matrix(att.roll, att.pitch, att.yaw)
        max_rot_err = max(max_rot_err, Rotation.from_matrix(r_exp.T @ r_got).magnitude())
        roll, pitch, yaw = euler_ned_from_enu_flu(r_got)
        max_rpy_err = max(max_rpy_err, abs(wrap(roll - att.roll)), abs(pitch - att.pitch), abs(wrap(yaw - att.yaw)))
        # Body rates FRD -> FLU.
        assert s.angular_velocity_flu == pytest.approx((att.rollspeed, -att.pitchspeed, -att.yawspeed), abs=1e-12)
    assert max_rot_err < 1e-6
    assert max_rpy_err < 1e-6


def test_tlog_yaw_convention_and_gravity(tlog):
    _, samples, _ = tlog
    first = samples[0]
    # ENU yaw is measured from east, counter-clockwise: pi/2 - NED heading.
    assert wrap(first.rpy_enu_flu[2] - (math.pi / 2 - first.rpy_ned_frd[2])) == pytest.approx(0, abs=1e-9)
    # On the ground at the start the accelerometer reads +1 g along FLU z (specific force).
    acc = np.array(first.linear_acceleration_flu)
    assert first.linear_acceleration_covariance[0] > 0
    assert acc[2] == pytest.approx(G, abs=0.2)
    assert np.linalg.norm(acc) == pytest.approx(G, abs=0.3)


def test_tlog_out_of_order_attitudes_flagged(tlog):
    _, samples, conv = tlog
    flagged = [s for s in samples if s.out_of_order]
    assert len(flagged) == conv.stats.out_of_order
    last = None
    for s in samples:
        if last is not None:
            assert s.out_of_order == (s.time_boot_ms <= last)
        if not s.out_of_order:
            last = s.time_boot_ms


def test_tlog_stamps_from_system_time_match_vehicle_unix_clock(tlog):
    msgs, _, _ = tlog
    # The SITL vehicle's Unix clock is ~16 s off the GCS clock that wrote the log, so by
    # default SYSTEM_TIME is rejected (skew > 1 s) and receive time is used ...
    samples, conv = convert_tlog(TLOG)
    assert {s.time_source for s in samples} == {'receive_time'}
    # ... every stamp is then no later than its own receive time (min-delay filter).
    assert all(s.stamp_ns <= s.recv_ns for s in samples)
    # With the skew check off, stamps are the vehicle's Unix time of the attitude.
    conv = MavlinkImuConverter(clock=ClockOffsetEstimator(max_system_time_skew_ns=None))
    pairs = sorted((r.msg.time_boot_ms, r.msg.time_unix_usec) for r in msgs if r.msg.get_type() == 'SYSTEM_TIME')
    boot = np.array([p[0] for p in pairs], dtype=float)
    unix_minus_boot_us = np.array([p[1] - p[0] * 1000 for p in pairs], dtype=float)
    errs = []
    for r in msgs:
        s = conv.feed(r.msg, r.recv_ns)
        if s is not None and s.time_source == 'system_time':
            # Vehicle Unix time of this instant, interpolated between SYSTEM_TIME reports.
            truth_ns = (s.time_boot_ms * 1000 + np.interp(s.time_boot_ms, boot, unix_minus_boot_us)) * 1000
            errs.append(abs(s.stamp_ns - truth_ns))
    assert len(errs) > 800
    assert max(errs) < 1_000_000  # 1 ms (time_boot_ms has 1 ms resolution)


# ---------------------------------------------------------------- unit conversions
def test_scaled_imu2_units_hand_computed():
    (m,) = frames(mav2.MAVLink_scaled_imu2_message(608582, 33, -10, -999, -8, 4, -231, -146, -160, -541, 0))
    s = scaled_imu_to_si(m)
    # mG -> m/s^2: 33 mG = 0.033 * 9.80665; FRD -> FLU negates y and z.
    assert s.accel_flu == pytest.approx((0.32361945, 0.0980665, 9.79684335), abs=1e-12)
    # mrad/s -> rad/s.
    assert s.gyro_flu == pytest.approx((-0.008, -0.004, 0.231), abs=1e-15)
    # mgauss -> T (1 mgauss = 1e-7 T).
    assert s.mag_flu == pytest.approx((-1.46e-5, 1.6e-5, 5.41e-5), abs=1e-18)


def test_raw_imu_accel_only_trusted_on_ardupilot_and_priority():
    conv = MavlinkImuConverter()
    raw = mav2.MAVLink_raw_imu_message(1000, 0, 0, -1000, 0, 0, 0, 0, 0, 0, 0, 0)
    att = mav2.MAVLink_attitude_message(10, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0)
    # No heartbeat yet -> autopilot unknown -> RAW_IMU acceleration unknown.
    for m in frames(raw):
        conv.feed(m, 0)
    (s,) = [conv.feed(m, 1000) for m in frames(att)]
    assert s.linear_acceleration_covariance[0] == -1.0
    assert s.linear_acceleration_flu == (0.0, 0.0, 0.0)
    for m in frames(heartbeat(), raw):
        conv.feed(m, 2000)
    (s,) = [conv.feed(m, 3000) for m in frames(mav2.MAVLink_attitude_message(20, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0))]
    assert s.linear_acceleration_flu == pytest.approx((0.0, 0.0, G))
    assert s.linear_acceleration_covariance[0] == pytest.approx(0.0003**2)
    # HIGHRES_IMU (m/s^2) takes over and RAW_IMU is then ignored, as in MAVROS.
    hr = mav2.MAVLink_highres_imu_message(30000, 0.5, 0.0, -9.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0b111111)
    for m in frames(hr, raw):
        conv.feed(m, 4000)
    (s,) = [conv.feed(m, 5000) for m in frames(mav2.MAVLink_attitude_message(40, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0))]
    assert s.linear_acceleration_flu == pytest.approx((0.5, 0.0, 9.0))
    # Stale acceleration (older than accel_max_age_s = 0.5 s) is reported unknown.
    (s,) = [
        conv.feed(m, 4000 + 600_000_000)
        for m in frames(mav2.MAVLink_attitude_message(50, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0))
    ]
    assert s.linear_acceleration_covariance[0] == -1.0


def test_covariances_follow_mavros_defaults():
    conv = MavlinkImuConverter()
    (s,) = [conv.feed(m, 0) for m in frames(mav2.MAVLink_attitude_message(10, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))]
    assert s.orientation_covariance == (1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0)
    av = (0.02 * math.pi / 180) ** 2
    assert s.angular_velocity_covariance == pytest.approx((av, 0, 0, 0, av, 0, 0, 0, av))
    assert covariance_from_stdev(0.0)[0] == -1.0
    with pytest.raises(ValueError, match='standard deviation'):
        covariance_from_stdev(float('nan'))


def test_attitude_quaternion_takes_priority():
    conv = MavlinkImuConverter()
    q = Rotation.from_euler('ZYX', [0.3, -0.2, 0.1])  # yaw, pitch, roll (NED/FRD)
    x, y, z, w = q.as_quat()
    got = [
        conv.feed(m, i)
        for i, m in enumerate(
            frames(
                mav2.MAVLink_attitude_message(5, 0.0, 0.0, 0.0, 0, 0, 0),
                mav2.MAVLink_attitude_quaternion_message(10, w, x, y, z, 0.01, 0.02, 0.03),
                mav2.MAVLink_attitude_message(15, 0.0, 0.0, 0.0, 0, 0, 0),
            )
        )
    ]
    assert got[0] is not None and got[0].source == 'ATTITUDE'
    assert got[1] is not None and got[1].source == 'ATTITUDE_QUATERNION'
    assert got[2] is None and conv.stats.ignored_attitude_has_quat == 1
    assert got[1].rpy_ned_frd == pytest.approx((0.1, -0.2, 0.3), abs=1e-6)
    r_exp = expected_enu_flu_matrix(0.1, -0.2, 0.3)
    assert np.abs(matrix_from_xyzw(got[1].orientation_xyzw) - r_exp).max() < 1e-6
    assert got[1].angular_velocity_flu == pytest.approx((0.01, -0.02, -0.03), abs=1e-7)


def test_garbage_and_nan_dropped_and_counted():
    conv = MavlinkImuConverter()
    nan = float('nan')
    tx = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    good = bytes(mav2.MAVLink_attitude_message(100, 0.2, 0.0, 0.0, 0, 0, 0).pack(tx))
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    rng = random.Random(3)
    junk = bytes(rng.randrange(256) for _ in range(200)).replace(b'\xfd', b'\x00').replace(b'\xfe', b'\x00')
    msgs = frames(
        mav2.MAVLink_attitude_message(1, nan, 0.0, 0.0, 0, 0, 0),
        mav2.MAVLink_attitude_message(2, 0.0, 0.0, 0.0, float('inf'), 0, 0),
        mav2.MAVLink_attitude_message(3, 5.0, 0.0, 0.0, 0, 0, 0),  # roll out of range
        mav2.MAVLink_attitude_quaternion_message(4, 0.0, 0.0, 0.0, 0.0, 0, 0, 0),
        mav2.MAVLink_scaled_imu_message(5, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    )
    rx = mav2.MAVLink(None)
    rx.robust_parsing = True
    msgs += rx.parse_buffer(junk + bytes(bad_crc) + good) or []
    out = [conv.feed(m, 10) for m in msgs]
    valid = [s for s in out if s is not None]
    assert len(valid) == 1 and valid[0].rpy_ned_frd[0] == pytest.approx(0.2)
    assert conv.stats.dropped_nonfinite == 2
    assert conv.stats.dropped_out_of_range == 2
    assert conv.stats.bad_data >= 2  # junk bytes and the corrupted frame


# ---------------------------------------------------------------- time sync
def _scripted_exchanges(
    est: ClockOffsetEstimator, rng: random.Random, n: int, offset0_ns: int, drift: float, t0_ns: int, outliers: bool
) -> list[str]:
    """Simulate n TIMESYNC round trips, one per second. remote = local - offset(local)."""
    results = []
    for i in range(n):
        t_send = t0_ns + i * 1_000_000_000
        up = 2_000_000 + int(rng.expovariate(1 / 1_000_000))  # 2 ms + exp(1 ms)
        down = 2_000_000 + int(rng.expovariate(1 / 1_000_000))
        if outliers and i % 7 == 3:
            up += 300_000_000  # stuck in a buffer: RTT too long
        if outliers and i % 11 == 5:
            up += 40_000_000  # asymmetric 40 ms: RTT ok, offset off by 20 ms
        t_vehicle_local = t_send + up
        tc1 = t_vehicle_local - int(offset0_ns + drift * (t_vehicle_local - t0_ns))
        est.note_timesync_sent(t_send)
        results.append(est.observe_timesync(tc1, t_send, t_send + up + down))
    return results


def test_timesync_converges_within_1ms_with_jitter_drift_and_outliers():
    rng = random.Random(42)
    est = ClockOffsetEstimator()
    offset0, drift, t0 = 1_700_000_000_123_456_789 - 612_000_000_000, 20e-6, 1_700_000_000_000_000_000
    res = _scripted_exchanges(est, rng, 120, offset0, drift, t0, outliers=True)
    assert res.count('rejected_rtt') == len([i for i in range(120) if i % 7 == 3])
    assert est.stats.timesync_rejected_outlier >= 5
    assert est.source == 'timesync'
    t_now = t0 + 119 * 1_000_000_000
    true_offset = offset0 + drift * (t_now - t0)
    assert abs(est.offset_ns() - true_offset) < 1_000_000
    # Mapping a vehicle boot time to local time.
    remote_ms = 700_000.0
    true_local = remote_ms * 1e6 + true_offset  # drift over ~0 s here is negligible
    local, src = est.to_local_ns(remote_ms, fallback_ns=0)
    assert src == 'timesync'
    assert abs(local - true_local) < 1_000_000


def test_timesync_recovers_from_clock_jump():
    rng = random.Random(7)
    est = ClockOffsetEstimator()
    t0 = 10_000_000_000_000
    _scripted_exchanges(est, rng, 20, 5_000_000_000, 0.0, t0, outliers=False)
    res = _scripted_exchanges(est, rng, 20, 5_000_000_000 + 3_000_000_000, 0.0, t0 + 20_000_000_000, outliers=False)
    assert 'reset' in res and est.stats.timesync_resets == 1
    assert abs(est.offset_ns() - 8_000_000_000) < 1_000_000


def test_clock_source_fallback_order():
    est = ClockOffsetEstimator()
    assert est.source == 'none'
    assert est.to_local_ns(1000, fallback_ns=123) == (123, 'none')
    assert est.observe_timesync(0, 555, 1) == 'request'  # vehicle asks, no offset
    assert est.observe_timesync(77, 999, 2) == 'unmatched'  # not our request
    assert est.source == 'none'
    base = 1_700_000_000_000_000_000
    # receive time: 5 ms latency on the best packet.
    est.observe_receive(1000, base + 1_000_000_000 + 8_000_000)
    est.observe_receive(2000, base + 2_000_000_000 + 5_000_000)
    assert est.source == 'receive_time'
    assert est.to_local_ns(3000, 0) == (base + 3_000_000_000 + 5_000_000, 'receive_time')
    # SYSTEM_TIME with no real Unix time is ignored ...
    assert not est.observe_system_time(0, 2500, base + 2_505_000_000)
    assert est.stats.system_time_invalid == 1 and est.source == 'receive_time'
    # ... one 16 s off our clock too (skew check) ...
    est.observe_system_time((base - 16_000_000_000) // 1000 + 2_600_000, 2600, base + 2_606_000_000)
    assert est.source == 'receive_time'
    # ... a consistent one wins over receive time.
    est2 = ClockOffsetEstimator()
    est2.observe_receive(2000, base + 2_005_000_000)
    est2.observe_system_time(base // 1000 + 2_600_000, 2600, base + 2_606_000_000)
    assert est2.to_local_ns(3000, 0) == (base + 3_000_000_000, 'system_time')
    # TIMESYNC beats both, and is given up when it goes silent.
    for i in range(5):
        t = base + 3_000_000_000 + i * 1_000_000_000
        est2.note_timesync_sent(t)
        assert est2.observe_timesync(t + 1_000_000 - (base + 2_000_000), t, t + 2_000_000) == 'accepted'
    assert est2.source == 'timesync'
    assert est2.offset_ns() == base + 2_000_000
    est2.observe_receive(20_000, base + 20_000_000_000)
    assert est2.source == 'system_time'


# ---------------------------------------------------------------- connection strings
def test_parse_connection():
    assert parse_connection('udpin:0.0.0.0:14550').device == 'udpin:0.0.0.0:14550'
    assert parse_connection('udp:127.0.0.1:14550').kind == 'udpin'
    assert parse_connection('tcp:localhost:5760').kind == 'tcp'
    s = parse_connection('serial:/dev/ttyACM0:921600')
    assert (s.kind, s.device, s.baud) == ('serial', '/dev/ttyACM0', 921600)
    assert parse_connection('/dev/ttyUSB0', 57600).baud == 57600
    assert parse_connection(TLOG).kind == 'tlog'
    for bad in ('', 'udpin:14550', 'udpout:host:99999', 'bogus', '/nope/missing.tlog'):
        with pytest.raises(ValueError):
            parse_connection(bad)


# ---------------------------------------------------------------- UDP loopback vehicle
def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(('127.0.0.1', 0))
    port = s.getsockname()[1]
    s.close()
    return port


class FakeVehicle(threading.Thread):
    """Sends HEARTBEAT (10 Hz) and ATTITUDE (40 Hz, roll = 0.25 rad, one NaN), answers
    SET_MESSAGE_INTERVAL with COMMAND_ACK and TIMESYNC requests; stops after 8 s.
    Its boot clock starts when the thread starts: boot time = local time - boot_epoch_ns."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.stop_event = threading.Event()
        self.commands: list[tuple[int, float, float]] = []
        self.error: Exception | None = None
        self.boot_epoch_ns = time.time_ns()

    def run(self) -> None:
        try:
            conn = mavutil.mavlink_connection(f'udpout:127.0.0.1:{self.port}', source_system=1, source_component=1)
            junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            t_end = time.monotonic() + 8.0
            next_hb = next_att = 0.0
            n_att = 0
            while not self.stop_event.is_set() and time.monotonic() < t_end:
                now = time.monotonic()
                boot_ms = (time.time_ns() - self.boot_epoch_ns) // 1_000_000
                if now >= next_hb:
                    conn.mav.heartbeat_send(mav2.MAV_TYPE_QUADROTOR, mav2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0)
                    junk.sendto(bytes(range(7, 200, 3)), ('127.0.0.1', self.port))
                    next_hb = now + 0.1
                if now >= next_att:
                    roll = float('nan') if n_att == 3 else 0.25
                    conn.mav.attitude_send(boot_ms, roll, -0.1, 1.0, 0.0, 0.0, 0.0)
                    n_att += 1
                    next_att = now + 0.025
                m = conn.recv_msg()
                if m is None:
                    conn.select(0.005)
                    continue
                if m.get_type() == 'COMMAND_LONG' and m.command == mav2.MAV_CMD_SET_MESSAGE_INTERVAL:
                    self.commands.append((m.command, m.param1, m.param2))
                    conn.mav.command_ack_send(m.command, mav2.MAV_RESULT_ACCEPTED)
                elif m.get_type() == 'TIMESYNC' and m.tc1 == 0:
                    conn.mav.timesync_send(time.time_ns() - self.boot_epoch_ns, m.ts1)
            conn.close()
            junk.close()
        except Exception as exc:  # reported by the test
            self.error = exc


def test_udp_loopback_heartbeat_ack_attitudes_timesync():
    port = _free_udp_port()
    link = MavlinkLink(f'udpin:127.0.0.1:{port}')
    link.open()
    vehicle = FakeVehicle(port)
    vehicle.start()
    try:
        hb = link.wait_heartbeat(timeout_s=3.0)
        assert (hb.system, hb.autopilot) == (1, mav2.MAV_AUTOPILOT_ARDUPILOTMEGA)
        result = link.set_message_interval(mav2.MAVLINK_MSG_ID_ATTITUDE, 50.0, timeout_s=1.0)
        assert result == mav2.MAV_RESULT_ACCEPTED
        assert vehicle.commands[0] == (511, 30.0, 20000.0)
        conv = MavlinkImuConverter(ImuConfig(target_system=hb.system))
        samples = []
        deadline = time.monotonic() + 4.0
        sent_sync = 0

        def synced_count() -> int:
            return sum(s.time_source == 'timesync' for s in samples)

        while (
            len(samples) < 10 or conv.clock.stats.timesync_accepted < 3 or synced_count() < 3
        ) and time.monotonic() < deadline:
            if sent_sync < 10 and len(samples) >= sent_sync:
                t = time.time_ns()
                conv.clock.note_timesync_sent(t)
                link.send_timesync_request(t)
                sent_sync += 1
            r = link.recv(0.2)
            if r is None:
                continue
            s = conv.feed(r.msg, r.recv_ns)
            if s is not None:
                samples.append(s)
        assert len(samples) >= 10
        assert all(s.rpy_ned_frd == pytest.approx((0.25, -0.1, 1.0), abs=1e-6) for s in samples)
        assert conv.stats.dropped_nonfinite >= 1  # the NaN attitude
        assert link.bad_data >= 1  # the junk datagrams
        assert conv.clock.stats.timesync_accepted >= 3
        assert conv.clock.source == 'timesync'
        # Same machine clock: the offset is the vehicle's boot epoch plus scheduling noise.
        assert abs(conv.clock.offset_ns() - vehicle.boot_epoch_ns) < 20_000_000
        synced = [s for s in samples if s.time_source == 'timesync']
        assert len(synced) >= 3
        # An attitude is stamped when the vehicle computed it (its boot clock mapped to ours),
        # not when it arrived: under load the datagrams queue, so arrival says little.
        computed_ns = [vehicle.boot_epoch_ns + s.time_boot_ms * 1_000_000 for s in synced]
        assert all(abs(s.stamp_ns - t) < 20_000_000 for s, t in zip(synced, computed_ns))
        assert all(s.recv_ns >= t for s, t in zip(synced, computed_ns))
    finally:
        vehicle.stop_event.set()
        vehicle.join(timeout=3.0)
        link.close()
    assert vehicle.error is None


def test_heartbeat_timeout_raises():
    link = MavlinkLink(f'udpin:127.0.0.1:{_free_udp_port()}')
    link.open()
    try:
        with pytest.raises(TimeoutError, match='HEARTBEAT'):
            link.wait_heartbeat(timeout_s=0.3)
    finally:
        link.close()
