"""Pixhawk MAVLink stream -> IMU samples, the way MAVROS's ``imu`` plugin does it (no rclpy here).

Frames (REP-103 / REP-105, as MAVROS):
  * The autopilot reports the attitude of the *aircraft* body frame (FRD: x forward,
    y right, z down) relative to a local *NED* world frame (x north, y east, z down).
  * We publish the attitude of ``base_link`` (FLU: x forward, y left, z up) relative to
    an *ENU* world frame (x east, y north, z up)::

        q_enu_flu = Q_NED_ENU * q_ned_frd * Q_FRD_FLU

    with Q_NED_ENU = rpy(pi, 0, pi/2) and Q_FRD_FLU = rpy(pi, 0, 0), i.e. exactly
    ``ftf::transform_orientation_aircraft_baselink(ftf::transform_orientation_ned_enu(q))``.
  * Body vectors (rates, accelerations, magnetic field) go FRD -> FLU by the static
    180 deg rotation about x: (x, y, z) -> (x, -y, -z).

What drives publication (as MAVROS): one sample per ATTITUDE, or per
ATTITUDE_QUATERNION once one has been seen (after that ATTITUDE is ignored until the
link is reset). Angular velocity comes from the attitude message's body rates; linear
acceleration is the latest one from HIGHRES_IMU, else SCALED_IMU, else RAW_IMU
(ArduPilot only, where RAW_IMU carries mG/mrad/s values).

Quaternions in this module are ``(w, x, y, z)`` tuples unless a name ends in ``_xyzw``.
Times: ``*_ns`` are integer nanoseconds, ``time_boot_ms`` is the vehicle's boot clock.
"""

from __future__ import annotations

import math
import os
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from pymavlink import mavutil

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]
Cov9 = tuple[float, float, float, float, float, float, float, float, float]

# --- unit constants (MAVROS imu.cpp names in comments) ---------------------------------
STANDARD_GRAVITY = 9.80665  # m/s^2
MILLIG_TO_MS2 = STANDARD_GRAVITY / 1000.0  # mG -> m/s^2 (MILLIG_TO_MS2)
MILLIMS2_TO_MS2 = 1.0e-3  # mm/s^2 -> m/s^2 (PX4 RAW_IMU; not used, see below)
MILLIRAD_TO_RAD = 1.0e-3  # mrad/s -> rad/s (MILLIRS_TO_RADSEC)
GAUSS_TO_TESLA = 1.0e-4  # gauss -> T (HIGHRES_IMU)
# SCALED_IMU*/RAW_IMU magnetic field is in mgauss: 1 mgauss = 1e-7 T. MAVROS multiplies by
# 1000 here (its MILLIT_TO_TESLA), which is off by 1e10; we use the physical factor.
MILLIGAUSS_TO_TESLA = 1.0e-7

# MAVROS parameter defaults (imu plugin): standard deviations.
DEFAULT_ORIENTATION_STDEV = 1.0  # rad
DEFAULT_ANGULAR_VELOCITY_STDEV = 0.02 * math.pi / 180.0  # rad/s
DEFAULT_LINEAR_ACCELERATION_STDEV = 0.0003  # m/s^2

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_TYPE_GCS = 6
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_COMP_ID_ONBOARD_COMPUTER = 191
MAV_RESULT_NAMES = {
    0: 'ACCEPTED',
    1: 'TEMPORARILY_REJECTED',
    2: 'DENIED',
    3: 'UNSUPPORTED',
    4: 'FAILED',
    5: 'IN_PROGRESS',
    6: 'CANCELLED',
}

# ATTITUDE time_boot_ms going back by more than this is a reboot, not a late packet.
REBOOT_BACKSTEP_MS = 10_000

# =======================================================================================
# Quaternion / frame algebra
# =======================================================================================


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> Quat:
    """Quaternion (w, x, y, z) of the intrinsic Z-Y-X rotation yaw, pitch, roll [rad].

    Same convention as MAVROS ``ftf::quaternion_from_rpy`` and tf2: R = Rz(yaw) Ry(pitch) Rx(roll).
    """
    cr, sr = math.cos(roll / 2.0), math.sin(roll / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_multiply(a: Quat, b: Quat) -> Quat:
    """Hamilton product a * b (apply b first, then a), both (w, x, y, z)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_conjugate(q: Quat) -> Quat:
    """Inverse of a unit quaternion (w, x, y, z)."""
    return (q[0], -q[1], -q[2], -q[3])


def quat_normalize(q: Sequence[float]) -> Quat:
    """Unit quaternion; ValueError on a zero or non-finite one."""
    n = math.sqrt(sum(c * c for c in q))
    if not math.isfinite(n) or n == 0.0:
        raise ValueError(f'quaternion {tuple(q)} cannot be normalised')
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def rpy_from_quat(q: Quat) -> Vec3:
    """(roll, pitch, yaw) [rad] of a unit quaternion (w, x, y, z), Z-Y-X convention.

    Pitch is clamped to [-pi/2, pi/2]; roll and yaw are in (-pi, pi].
    """
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sp = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    pitch = math.asin(sp)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


_H = math.sqrt(0.5)
# rpy(pi, 0, pi/2): NED <-> ENU (its own inverse up to sign). Written exactly; MAVROS
# computes the same numbers through sin/cos and gets 1e-17 residues instead of zeros.
Q_NED_ENU: Quat = (0.0, _H, _H, 0.0)
# rpy(pi, 0, 0): aircraft FRD <-> base_link FLU.
Q_FRD_FLU: Quat = (0.0, 1.0, 0.0, 0.0)


def ned_frd_to_enu_flu(q_ned_frd: Quat) -> Quat:
    """Attitude of aircraft(FRD) in NED -> attitude of base_link(FLU) in ENU, (w, x, y, z)."""
    return quat_multiply(quat_multiply(Q_NED_ENU, q_ned_frd), Q_FRD_FLU)


def enu_flu_to_ned_frd(q_enu_flu: Quat) -> Quat:
    """Inverse of :func:`ned_frd_to_enu_flu`."""
    return quat_multiply(quat_multiply(quat_conjugate(Q_NED_ENU), q_enu_flu), quat_conjugate(Q_FRD_FLU))


def frd_to_flu(v: Sequence[float]) -> Vec3:
    """Body vector aircraft FRD -> base_link FLU (180 deg about x). Units unchanged."""
    return (float(v[0]), -float(v[1]), -float(v[2]))


def covariance_from_stdev(stdev: float) -> Cov9:
    """Row-major 3x3 diagonal covariance stdev^2 (MAVROS ``setup_covariance``).

    stdev == 0 means "unknown": all zeros with element 0 = -1 (sensor_msgs/Imu convention).
    """
    if not math.isfinite(stdev) or stdev < 0.0:
        raise ValueError(f'standard deviation must be finite and >= 0, got {stdev}')
    if stdev == 0.0:
        return (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    v = stdev * stdev
    return (v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v)


# =======================================================================================
# Raw IMU messages -> SI units in base_link FLU
# =======================================================================================


@dataclass(frozen=True)
class RawImuSample:
    """One inertial/magnetic measurement, SI units, base_link FLU axes."""

    source: str  # MAVLink message name it came from
    recv_ns: int  # local receive time (or log time) [ns]
    gyro_flu: Vec3 | None  # rad/s, None if the message had no valid gyro
    accel_flu: Vec3 | None  # m/s^2 (specific force, +z up at rest), None if unknown
    mag_flu: Vec3 | None  # T, None if absent


def _finite(values: Iterable[float]) -> bool:
    return all(math.isfinite(float(v)) for v in values)


def scaled_imu_to_si(msg: Any, recv_ns: int = 0) -> RawImuSample:
    """SCALED_IMU / SCALED_IMU2 / SCALED_IMU3 (mG, mrad/s, mgauss, FRD) -> SI, FLU."""
    acc = (msg.xacc * MILLIG_TO_MS2, msg.yacc * MILLIG_TO_MS2, msg.zacc * MILLIG_TO_MS2)
    gyr = (msg.xgyro * MILLIRAD_TO_RAD, msg.ygyro * MILLIRAD_TO_RAD, msg.zgyro * MILLIRAD_TO_RAD)
    mag = (msg.xmag * MILLIGAUSS_TO_TESLA, msg.ymag * MILLIGAUSS_TO_TESLA, msg.zmag * MILLIGAUSS_TO_TESLA)
    return RawImuSample(msg.get_type(), int(recv_ns), frd_to_flu(gyr), frd_to_flu(acc), frd_to_flu(mag))


def raw_imu_to_si(msg: Any, autopilot: int | None, recv_ns: int = 0) -> RawImuSample:
    """RAW_IMU -> SI, FLU. Only ArduPilot fills it with mG / mrad/s / mgauss values.

    For other autopilots the accelerometer counts are unscaled; MAVROS then publishes
    zeros with a *valid* covariance, we report the acceleration as unknown (None).
    """
    if autopilot != MAV_AUTOPILOT_ARDUPILOTMEGA:
        return RawImuSample('RAW_IMU', int(recv_ns), None, None, None)
    s = scaled_imu_to_si(msg, recv_ns)
    return RawImuSample('RAW_IMU', s.recv_ns, s.gyro_flu, s.accel_flu, s.mag_flu)


def highres_imu_to_si(msg: Any, recv_ns: int = 0) -> RawImuSample:
    """HIGHRES_IMU (m/s^2, rad/s, gauss, FRD; fields_updated bitmask) -> SI, FLU."""
    upd = int(msg.fields_updated)
    gyro = accel = mag = None
    # MAVROS takes accel+gyro when any of bits 0..5 is set.
    if upd & 0b111111:
        gyro = frd_to_flu((msg.xgyro, msg.ygyro, msg.zgyro))
        accel = frd_to_flu((msg.xacc, msg.yacc, msg.zacc))
    if upd & (0b111 << 6):
        mag = frd_to_flu((msg.xmag * GAUSS_TO_TESLA, msg.ymag * GAUSS_TO_TESLA, msg.zmag * GAUSS_TO_TESLA))
    return RawImuSample('HIGHRES_IMU', int(recv_ns), gyro, accel, mag)


# =======================================================================================
# Clock offset estimation (vehicle boot clock -> local/ROS clock)
# =======================================================================================


@dataclass
class ClockSyncStats:
    """Counters of the time-sync estimator."""

    timesync_accepted: int = 0
    timesync_rejected_rtt: int = 0
    timesync_rejected_outlier: int = 0
    timesync_unmatched: int = 0
    timesync_resets: int = 0
    timesync_requests_from_vehicle: int = 0
    system_time_samples: int = 0
    system_time_invalid: int = 0
    receive_samples: int = 0


class ClockOffsetEstimator:
    """Maps vehicle boot time onto the local (ROS) clock.

    Sources, best first (``source`` says which one is in use):
      1. ``'timesync'``: our two-way TIMESYNC exchanges, offset m = (t_sent + t_recv)/2 - tc1
         (local - vehicle). Rejected: RTT above ``max_rtt_ns``; once ``min_samples`` are in, a
         sample off the estimate by more than ``outlier_gate_ns`` (``reset_after`` agreeing ones
         are a clock jump and restart the filter). Estimate: a line (offset, drift) through the
         lowest-RTT half of the last ``window`` samples, so delay spikes do not bias it; used while
         the last accepted exchange is younger than ``timesync_timeout_ns``.
      2. ``'system_time'``: SYSTEM_TIME's boot -> Unix offset, when it is a real date and agrees
         with the receive-time estimate within ``max_system_time_skew_ns``.
      3. ``'receive_time'``: minimum of (t_recv - time_boot) over the last ``receive_window_ns``.
      4. ``'none'``: nothing seen yet; :meth:`to_local_ns` returns the given fallback.
    Why each rule: docs/horizon_imu.md#mavlink-clock-offset.
    """

    SOURCES = ('timesync', 'system_time', 'receive_time', 'none')

    def __init__(
        self,
        *,
        max_rtt_ns: int = 50_000_000,
        outlier_gate_ns: int = 10_000_000,
        min_samples: int = 5,
        window: int = 32,
        reset_after: int = 5,
        timesync_timeout_ns: int = 10_000_000_000,
        receive_window_ns: int = 30_000_000_000,
        max_system_time_skew_ns: int | None = 1_000_000_000,
    ) -> None:
        if max_rtt_ns <= 0 or outlier_gate_ns <= 0 or min_samples < 1 or window < min_samples:
            raise ValueError('clock sync: max_rtt_ns, outlier_gate_ns > 0 and 1 <= min_samples <= window required')
        self.max_rtt_ns = int(max_rtt_ns)
        self.outlier_gate_ns = int(outlier_gate_ns)
        self.min_samples = int(min_samples)
        self.window = int(window)
        self.reset_after = int(reset_after)
        self.timesync_timeout_ns = int(timesync_timeout_ns)
        self.receive_window_ns = int(receive_window_ns)
        self.max_system_time_skew_ns = max_system_time_skew_ns
        self.stats = ClockSyncStats()
        self.reset()

    # -- state ---------------------------------------------------------------------
    def reset(self) -> None:
        """Forget everything (new link / vehicle reboot)."""
        self._ts: deque[tuple[int, int, int]] = deque(maxlen=self.window)  # (t_local, m, rtt)
        self._ts_fit: tuple[int, float, int] | None = None  # (a [ns], b, t_ref [ns])
        self._ts_last_ns: int | None = None
        self._ts_pending: deque[int] = deque(maxlen=64)
        self._ts_outliers: list[int] = []
        self._sys_offsets: deque[int] = deque(maxlen=9)
        self._rx: deque[tuple[int, int]] = deque()  # monotonic deque of (t_recv, m)
        self._last_now_ns: int | None = None

    # -- TIMESYNC --------------------------------------------------------------------
    def note_timesync_sent(self, ts1_ns: int) -> None:
        """Remember a TIMESYNC request we sent (tc1=0, ts1=our clock [ns])."""
        self._ts_pending.append(int(ts1_ns))

    def observe_timesync(self, tc1: int, ts1: int, now_ns: int) -> str:
        """Feed a received TIMESYNC. Returns 'request' (vehicle asks; reply to it),
        'accepted', 'rejected_rtt', 'rejected_outlier', 'reset' or 'unmatched'."""
        self._last_now_ns = int(now_ns)
        if tc1 == 0:
            self.stats.timesync_requests_from_vehicle += 1
            return 'request'
        ts1 = int(ts1)
        if ts1 not in self._ts_pending:
            # Reply to someone else's request on a shared link, or a duplicate.
            self.stats.timesync_unmatched += 1
            return 'unmatched'
        self._ts_pending.remove(ts1)
        rtt = int(now_ns) - ts1
        if rtt < 0 or rtt > self.max_rtt_ns:
            self.stats.timesync_rejected_rtt += 1
            return 'rejected_rtt'
        m = (ts1 + int(now_ns)) // 2 - int(tc1)
        if len(self._ts) >= self.min_samples:
            pred = self._timesync_offset_at(int(now_ns))
            if abs(m - pred) > self.outlier_gate_ns:
                self._ts_outliers.append(m)
                if (
                    len(self._ts_outliers) >= self.reset_after
                    and max(self._ts_outliers) - min(self._ts_outliers) <= self.outlier_gate_ns
                ):
                    # Consistent new offset: the vehicle clock jumped. Restart from these.
                    self.stats.timesync_resets += 1
                    self._ts.clear()
                    self._ts.append((int(now_ns), m, rtt))
                    self._ts_outliers = []
                    self._refit()
                    self._ts_last_ns = int(now_ns)
                    return 'reset'
                self.stats.timesync_rejected_outlier += 1
                return 'rejected_outlier'
        self._ts_outliers = []
        self._ts.append((int(now_ns), m, rtt))
        self._refit()
        self._ts_last_ns = int(now_ns)
        self.stats.timesync_accepted += 1
        return 'accepted'

    def _refit(self) -> None:
        pts = sorted(self._ts, key=lambda s: s[2])
        keep = pts[: max(1, (len(pts) + 1) // 2)]  # lowest-RTT half
        # Work relative to a reference sample: offsets are ~1e18 ns, beyond float64's
        # integer precision, so only the small differences go through floats.
        t_ref, m_ref = keep[0][0], keep[0][1]
        ts = [float(t - t_ref) for t, _, _ in keep]
        ms = [float(mm - m_ref) for _, mm, _ in keep]
        n = len(keep)
        mean_t, mean_m = sum(ts) / n, sum(ms) / n
        # Fit drift only when the samples span enough time for it to be meaningful.
        if n >= 4 and (max(ts) - min(ts)) >= 5e9:
            var_t = sum((t - mean_t) ** 2 for t in ts)
            b = sum((t - mean_t) * (mm - mean_m) for t, mm in zip(ts, ms)) / var_t
            b = max(-1e-3, min(1e-3, b))  # a crystal drifts < 1000 ppm
        else:
            b = 0.0
        self._ts_fit = (m_ref + int(round(mean_m - b * mean_t)), b, t_ref)

    def _timesync_offset_at(self, t_local_ns: int) -> int:
        assert self._ts_fit is not None
        a, b, t_ref = self._ts_fit
        return a + int(round(b * float(t_local_ns - t_ref)))

    # -- SYSTEM_TIME ------------------------------------------------------------------
    def observe_system_time(self, time_unix_usec: int, time_boot_ms: int, now_ns: int) -> bool:
        """Feed SYSTEM_TIME; False (and counted) when the vehicle has no real Unix time."""
        self._last_now_ns = int(now_ns)
        # Same validity test as MAVROS: after 2009-02-13 (Unix 1234567890 s).
        if int(time_unix_usec) <= 1_234_567_890 * 1_000_000:
            self.stats.system_time_invalid += 1
            return False
        self._sys_offsets.append(int(time_unix_usec) * 1000 - int(time_boot_ms) * 1_000_000)
        self.stats.system_time_samples += 1
        self.observe_receive(int(time_boot_ms), int(now_ns))
        return True

    # -- receive time -----------------------------------------------------------------
    def observe_receive(self, time_boot_ms: int, recv_ns: int) -> None:
        """Feed (vehicle boot time of a message, local time it arrived)."""
        recv_ns = int(recv_ns)
        self._last_now_ns = recv_ns
        m = recv_ns - int(time_boot_ms) * 1_000_000
        # Monotonic deque: front holds the minimum of the window.
        while self._rx and self._rx[-1][1] >= m:
            self._rx.pop()
        self._rx.append((recv_ns, m))
        while self._rx and self._rx[0][0] < recv_ns - self.receive_window_ns:
            self._rx.popleft()
        self.stats.receive_samples += 1

    # -- queries ----------------------------------------------------------------------
    def _system_time_offset(self) -> int | None:
        if not self._sys_offsets:
            return None
        s = sorted(self._sys_offsets)
        off = s[len(s) // 2]
        if self.max_system_time_skew_ns is not None and self._rx:
            if abs(off - self._rx[0][1]) > self.max_system_time_skew_ns:
                return None
        return off

    @property
    def source(self) -> str:
        """Which source :meth:`to_local_ns` uses now (see class docstring)."""
        now = self._last_now_ns
        if (
            self._ts_fit is not None
            and self._ts_last_ns is not None
            and now is not None
            and now - self._ts_last_ns <= self.timesync_timeout_ns
        ):
            return 'timesync'
        if self._system_time_offset() is not None:
            return 'system_time'
        if self._rx:
            return 'receive_time'
        return 'none'

    def offset_ns(self) -> int | None:
        """Current local - vehicle-boot offset [ns] of the active source, None if 'none'."""
        src = self.source
        if src == 'timesync':
            return self._timesync_offset_at(self._last_now_ns or 0)
        if src == 'system_time':
            return self._system_time_offset()
        if src == 'receive_time':
            return self._rx[0][1]
        return None

    def to_local_ns(self, time_boot_ms: float, fallback_ns: int) -> tuple[int, str]:
        """(local time [ns] of a vehicle boot time [ms], source used). Uses
        ``fallback_ns`` (e.g. receive time) when there is nothing to map with."""
        src = self.source
        boot_ns = int(round(float(time_boot_ms) * 1e6))
        if src == 'timesync':
            # The offset is a function of local time; evaluate it near the target instant.
            guess = boot_ns + self._timesync_offset_at(self._last_now_ns or 0)
            return boot_ns + self._timesync_offset_at(guess), src
        off = self.offset_ns()
        if off is None:
            return int(fallback_ns), 'none'
        return boot_ns + off, src


# =======================================================================================
# MAVLink -> ImuSample (the MAVROS imu plugin logic)
# =======================================================================================


@dataclass(frozen=True)
class ImuConfig:
    """Settings of :class:`MavlinkImuConverter` (MAVROS imu plugin parameter defaults)."""

    frame_id: str = 'base_link'
    orientation_stdev: float = DEFAULT_ORIENTATION_STDEV  # rad
    angular_velocity_stdev: float = DEFAULT_ANGULAR_VELOCITY_STDEV  # rad/s
    linear_acceleration_stdev: float = DEFAULT_LINEAR_ACCELERATION_STDEV  # m/s^2
    # Acceleration older than this (local receive time) is reported as unknown.
    # 0 = never expire (MAVROS behaviour).
    accel_max_age_s: float = 0.5
    target_system: int = 0  # 0 = lock onto the first autopilot heartbeat's system id

    def __post_init__(self) -> None:
        if not self.frame_id:
            raise ValueError('frame_id must not be empty')
        for name in ('orientation_stdev', 'angular_velocity_stdev', 'linear_acceleration_stdev', 'accel_max_age_s'):
            v = getattr(self, name)
            if not math.isfinite(v) or v < 0.0:
                raise ValueError(f'{name} must be finite and >= 0, got {v}')
        if not 0 <= self.target_system <= 255:
            raise ValueError(f'target_system must be 0..255, got {self.target_system}')


@dataclass(frozen=True)
class ImuSample:
    """One /imu/data sample: base_link (FLU) attitude in ENU, per REP-103 as MAVROS."""

    stamp_ns: int  # local/ROS time of the attitude estimate [ns]
    time_source: str  # ClockOffsetEstimator source used for stamp_ns
    time_boot_ms: int  # vehicle boot time of the attitude message [ms]
    recv_ns: int  # local receive (or log) time [ns]
    frame_id: str
    source: str  # 'ATTITUDE' or 'ATTITUDE_QUATERNION'
    orientation_xyzw: Quat  # ENU <- base_link FLU, (x, y, z, w) like geometry_msgs
    angular_velocity_flu: Vec3  # rad/s in base_link FLU
    linear_acceleration_flu: Vec3  # m/s^2 in FLU; zeros when unknown (see covariance)
    orientation_covariance: Cov9  # rad^2, row-major
    angular_velocity_covariance: Cov9  # (rad/s)^2
    linear_acceleration_covariance: Cov9  # (m/s^2)^2; [0] = -1 when unknown
    rpy_ned_frd: Vec3  # roll, pitch, yaw [rad] as the autopilot reports them
    rpy_enu_flu: Vec3  # roll, pitch, yaw [rad] of the published quaternion
    out_of_order: bool  # vehicle time not after the previous sample's


@dataclass
class ConverterStats:
    """What the converter saw and dropped."""

    attitude: int = 0
    attitude_quaternion: int = 0
    ignored_attitude_has_quat: int = 0
    samples: int = 0
    out_of_order: int = 0
    dropped_nonfinite: int = 0
    dropped_out_of_range: int = 0
    bad_data: int = 0
    other_system: int = 0
    raw_imu_used: dict[str, int] = field(default_factory=dict)
    reboots: int = 0


class MavlinkImuConverter:
    """Stateful MAVLink -> :class:`ImuSample` converter (MAVROS imu plugin semantics).

    :meth:`feed` takes any pymavlink message plus the local time it arrived and returns
    an :class:`ImuSample` for each valid attitude message, else None. Raw IMU messages
    update the stored linear acceleration; SYSTEM_TIME / TIMESYNC feed the clock.
    """

    def __init__(self, config: ImuConfig | None = None, clock: ClockOffsetEstimator | None = None) -> None:
        self.config = config or ImuConfig()
        self.clock = clock or ClockOffsetEstimator()
        self.stats = ConverterStats()
        self.orientation_cov = covariance_from_stdev(self.config.orientation_stdev)
        self.angular_velocity_cov = covariance_from_stdev(self.config.angular_velocity_stdev)
        self.linear_acceleration_cov = covariance_from_stdev(self.config.linear_acceleration_stdev)
        self.target_system = self.config.target_system
        self.autopilot: int | None = None
        self.reset()

    def reset(self) -> None:
        """New connection: forget message-type detection, acceleration and ordering
        (MAVROS resets its has_* flags on connection change). Keeps counters."""
        self.has_att_quat = False
        self.has_highres = False
        self.has_scaled = False
        self.has_raw = False
        self.last_accel: RawImuSample | None = None
        self.last_boot_ms: int | None = None
        self.clock.reset()

    # -- helpers ----------------------------------------------------------------------
    def _accel(self, recv_ns: int) -> tuple[Vec3, Cov9]:
        a = self.last_accel
        max_age = self.config.accel_max_age_s
        if a is None or a.accel_flu is None or (max_age > 0.0 and recv_ns - a.recv_ns > max_age * 1e9):
            unknown = (-1.0,) + self.linear_acceleration_cov[1:]
            return (0.0, 0.0, 0.0), unknown  # type: ignore[return-value]
        return a.accel_flu, self.linear_acceleration_cov

    def _make_sample(
        self, source: str, time_boot_ms: int, recv_ns: int, q_ned_frd: Quat, rates_frd: Vec3, rpy_ned: Vec3
    ) -> ImuSample:
        out_of_order = False
        if self.last_boot_ms is not None:
            if time_boot_ms + REBOOT_BACKSTEP_MS < self.last_boot_ms:
                # Vehicle rebooted: its clock restarted, old offsets are meaningless.
                self.stats.reboots += 1
                self.clock.reset()
                self.last_boot_ms = None
            elif time_boot_ms <= self.last_boot_ms:
                out_of_order = True
        self.clock.observe_receive(time_boot_ms, recv_ns)
        stamp_ns, tsrc = self.clock.to_local_ns(time_boot_ms, recv_ns)
        if out_of_order:
            self.stats.out_of_order += 1
        else:
            self.last_boot_ms = time_boot_ms
        q = ned_frd_to_enu_flu(q_ned_frd)
        accel, accel_cov = self._accel(recv_ns)
        self.stats.samples += 1
        return ImuSample(
            stamp_ns=int(stamp_ns),
            time_source=tsrc,
            time_boot_ms=int(time_boot_ms),
            recv_ns=int(recv_ns),
            frame_id=self.config.frame_id,
            source=source,
            orientation_xyzw=(q[1], q[2], q[3], q[0]),
            angular_velocity_flu=frd_to_flu(rates_frd),
            linear_acceleration_flu=accel,
            orientation_covariance=self.orientation_cov,
            angular_velocity_covariance=self.angular_velocity_cov,
            linear_acceleration_covariance=accel_cov,
            rpy_ned_frd=rpy_ned,
            rpy_enu_flu=rpy_from_quat(q),
            out_of_order=out_of_order,
        )

    # -- main entry -------------------------------------------------------------------
    def feed(self, msg: Any, recv_ns: int) -> ImuSample | None:
        """Process one message received at local time ``recv_ns`` [ns]."""
        mtype = msg.get_type()
        if mtype == 'BAD_DATA':
            self.stats.bad_data += 1
            return None
        src_sys = msg.get_srcSystem()
        if mtype == 'HEARTBEAT':
            if (
                msg.autopilot != MAV_AUTOPILOT_INVALID
                and msg.type != MAV_TYPE_GCS
                and (self.target_system == 0 or src_sys == self.target_system)
            ):
                self.target_system = src_sys
                self.autopilot = int(msg.autopilot)
            return None
        if self.target_system != 0 and src_sys != self.target_system:
            self.stats.other_system += 1
            return None
        handler = self._HANDLERS.get(mtype)
        if handler is None:
            return None
        return handler(self, msg, int(recv_ns))

    def _on_attitude(self, msg: Any, recv_ns: int) -> ImuSample | None:
        self.stats.attitude += 1
        if self.has_att_quat:
            self.stats.ignored_attitude_has_quat += 1
            return None
        vals = (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
        if not _finite(vals):
            self.stats.dropped_nonfinite += 1
            return None
        tol = 1e-3
        if (
            abs(msg.roll) > math.pi + tol
            or abs(msg.pitch) > math.pi / 2 + tol
            or abs(msg.yaw) > 2 * math.pi + tol
            or max(abs(v) for v in vals[3:]) > 100.0
        ):
            self.stats.dropped_out_of_range += 1
            return None
        rpy = (float(msg.roll), float(msg.pitch), float(msg.yaw))
        return self._make_sample(
            'ATTITUDE',
            int(msg.time_boot_ms),
            recv_ns,
            quat_from_rpy(*rpy),
            (msg.rollspeed, msg.pitchspeed, msg.yawspeed),
            rpy,
        )

    def _on_attitude_quaternion(self, msg: Any, recv_ns: int) -> ImuSample | None:
        self.stats.attitude_quaternion += 1
        q = (msg.q1, msg.q2, msg.q3, msg.q4)  # MAVLink order: w, x, y, z
        rates = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
        if not _finite(q + rates):
            self.stats.dropped_nonfinite += 1
            return None
        n = math.sqrt(sum(c * c for c in q))
        if abs(n - 1.0) > 0.1 or max(abs(v) for v in rates) > 100.0:
            self.stats.dropped_out_of_range += 1
            return None
        self.has_att_quat = True
        qn = quat_normalize(q)
        return self._make_sample('ATTITUDE_QUATERNION', int(msg.time_boot_ms), recv_ns, qn, rates, rpy_from_quat(qn))

    def _store_raw(self, sample: RawImuSample) -> None:
        vals = [c for v in (sample.gyro_flu, sample.accel_flu, sample.mag_flu) if v for c in v]
        if not _finite(vals):
            self.stats.dropped_nonfinite += 1
            return
        if sample.accel_flu is None:
            return
        self.last_accel = sample
        self.stats.raw_imu_used[sample.source] = self.stats.raw_imu_used.get(sample.source, 0) + 1

    def _on_highres(self, msg: Any, recv_ns: int) -> None:
        self.has_highres = True
        self._store_raw(highres_imu_to_si(msg, recv_ns))

    def _on_scaled(self, msg: Any, recv_ns: int) -> None:
        if self.has_highres:
            return
        if msg.get_type() == 'SCALED_IMU':
            self.has_scaled = True
        elif self.has_scaled or self._has_raw_apm():
            # SCALED_IMU2/3 are our extension (MAVROS ignores them): use them only when
            # none of the messages MAVROS uses is arriving.
            return
        self._store_raw(scaled_imu_to_si(msg, recv_ns))

    def _has_raw_apm(self) -> bool:
        return self.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA and self.has_raw

    def _on_raw(self, msg: Any, recv_ns: int) -> None:
        self.has_raw = True
        if self.has_highres or self.has_scaled:
            return
        self._store_raw(raw_imu_to_si(msg, self.autopilot, recv_ns))

    def _on_system_time(self, msg: Any, recv_ns: int) -> None:
        self.clock.observe_system_time(int(msg.time_unix_usec), int(msg.time_boot_ms), recv_ns)

    def _on_timesync(self, msg: Any, recv_ns: int) -> None:
        self.clock.observe_timesync(int(msg.tc1), int(msg.ts1), recv_ns)

    _HANDLERS: dict[str, Callable[..., ImuSample | None]] = {
        'ATTITUDE': _on_attitude,
        'ATTITUDE_QUATERNION': _on_attitude_quaternion,
        'HIGHRES_IMU': _on_highres,
        'SCALED_IMU': _on_scaled,
        'SCALED_IMU2': _on_scaled,
        'SCALED_IMU3': _on_scaled,
        'RAW_IMU': _on_raw,
        'SYSTEM_TIME': _on_system_time,
        'TIMESYNC': _on_timesync,
    }


# =======================================================================================
# Connection wrapper (pymavlink)
# =======================================================================================


@dataclass(frozen=True)
class ConnectionSpec:
    """A parsed connection string."""

    kind: str  # 'serial' | 'udpin' | 'udpout' | 'tcp' | 'tlog'
    device: str  # pymavlink device string
    baud: int  # serial only


def parse_connection(connection: str, baud: int = 57600) -> ConnectionSpec:
    """Parse ``serial:/dev/ttyACM0[:baud]``, ``/dev/ttyUSB0``, ``udpin:HOST:PORT``,
    ``udpout:HOST:PORT``, ``udp:HOST:PORT`` (= udpin), ``tcp:HOST:PORT``,
    ``tlog:PATH`` or ``PATH.tlog``. ValueError names what is wrong."""
    s = (connection or '').strip()
    if not s:
        raise ValueError('connection string is empty')
    if baud <= 0:
        raise ValueError(f'baud must be > 0, got {baud}')
    if s.startswith('tlog:') or s.lower().endswith('.tlog'):
        path = s[5:] if s.startswith('tlog:') else s
        if not os.path.isfile(path):
            raise ValueError(f'tlog file not found: {path}')
        return ConnectionSpec('tlog', path, 0)
    for kind in ('udpin', 'udpout', 'udp', 'tcp'):
        if s.startswith(kind + ':'):
            rest = s[len(kind) + 1 :]
            host, sep, port = rest.rpartition(':')
            if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise ValueError(f'connection {s!r}: expected {kind}:HOST:PORT with port 1..65535')
            k = 'udpin' if kind == 'udp' else kind
            return ConnectionSpec(k, f'{k}:{host}:{int(port)}', 0)
    if s.startswith('serial:'):
        s = s[7:]
        dev, sep, b = s.rpartition(':')
        if sep and b.isdigit():
            s, baud = dev, int(b)
        if not s:
            raise ValueError('connection serial: needs a device path')
        return ConnectionSpec('serial', s, int(baud))
    if s.startswith('/') or s.upper().startswith('COM'):
        return ConnectionSpec('serial', s, int(baud))
    raise ValueError(
        f'connection {s!r} not understood (use serial:/dev/..., udpin:H:P, udpout:H:P, tcp:H:P or a .tlog path)'
    )


@dataclass(frozen=True)
class HeartbeatInfo:
    """Who we are talking to."""

    system: int
    component: int
    autopilot: int
    vehicle_type: int


@dataclass(frozen=True)
class Received:
    """A message and the local time [ns] it arrived (for a tlog: the log's timestamp)."""

    msg: Any
    recv_ns: int


class MavlinkLink:
    """A pymavlink connection (serial, UDP, TCP or .tlog replay) with the handful of
    operations the IMU node needs. Not thread-safe: use it from one thread."""

    def __init__(
        self,
        connection: str,
        baud: int = 57600,
        *,
        source_system: int = 255,
        source_component: int = MAV_COMP_ID_ONBOARD_COMPUTER,
        clock_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self.spec = parse_connection(connection, baud)
        self.source_system = int(source_system)
        self.source_component = int(source_component)
        self.clock_ns = clock_ns
        self.conn: Any = None
        self.target: HeartbeatInfo | None = None
        self.bad_data = 0
        self.eof = False
        self._pending: deque[Received] = deque()

    @property
    def is_replay(self) -> bool:
        """True for a .tlog file (receive-only, timestamps from the log)."""
        return self.spec.kind == 'tlog'

    def open(self) -> None:
        """Open the connection; OSError when the device or port is unavailable."""
        self.close()
        self.eof = False
        self._pending.clear()
        kw: dict[str, Any] = dict(source_system=self.source_system, source_component=self.source_component)
        if self.spec.kind == 'serial':
            kw['baud'] = self.spec.baud
        try:
            self.conn = mavutil.mavlink_connection(self.spec.device, **kw)
        except OSError as exc:
            raise OSError(f'cannot open {self.spec.device}: {exc}') from exc
        except Exception as exc:  # pyserial raises SerialException (an OSError in new versions)
            raise OSError(f'cannot open {self.spec.device}: {exc}') from exc

    def close(self) -> None:
        """Close the connection if open."""
        if self.conn is not None:
            try:
                self.conn.close()
            except Exception:  # closing a dead serial port may raise; nothing to do
                pass
            self.conn = None

    def _read_one(self, deadline: float) -> Received | None:
        if self._pending:
            return self._pending.popleft()
        if self.conn is None:
            raise OSError('link is not open')
        while True:
            msg = self.conn.recv_msg()
            if msg is None:
                if self.is_replay:
                    self.eof = True
                    return None
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self.conn.select(min(remaining, 0.05))
                continue
            if msg.get_type() == 'BAD_DATA':
                self.bad_data += 1
                continue
            if self.is_replay:
                recv_ns = int(round(float(msg._timestamp) * 1e9))
            else:
                recv_ns = self.clock_ns()
            return Received(msg, recv_ns)

    def recv(self, timeout_s: float = 0.1) -> Received | None:
        """Next valid message, or None after ``timeout_s`` (or at end of a tlog).
        Corrupt frames (BAD_DATA) are skipped and counted in ``bad_data``."""
        return self._read_one(time.monotonic() + max(0.0, timeout_s))

    def wait_heartbeat(self, timeout_s: float = 5.0) -> HeartbeatInfo:
        """Wait for an autopilot HEARTBEAT (not a GCS one); TimeoutError if none.
        Messages that arrive meanwhile are kept for :meth:`recv`."""
        deadline = time.monotonic() + timeout_s
        skipped: list[Received] = []
        try:
            while True:
                r = self._read_one(deadline)
                if r is None:
                    raise TimeoutError(f'no autopilot HEARTBEAT on {self.spec.device} within {timeout_s:.1f} s')
                skipped.append(r)
                m = r.msg
                if m.get_type() == 'HEARTBEAT' and m.type != MAV_TYPE_GCS and m.autopilot != MAV_AUTOPILOT_INVALID:
                    self.target = HeartbeatInfo(m.get_srcSystem(), m.get_srcComponent(), int(m.autopilot), int(m.type))
                    if self.conn is not None and hasattr(self.conn, 'target_system'):
                        self.conn.target_system = self.target.system
                        self.conn.target_component = self.target.component
                    return self.target
        finally:
            self._pending.extendleft(reversed(skipped))

    def set_message_interval(self, message_id: int, rate_hz: float, timeout_s: float = 1.0, retries: int = 3) -> int:
        """Ask for ``message_id`` at ``rate_hz`` (0 = autopilot default, < 0 = stop) with
        COMMAND_LONG MAV_CMD_SET_MESSAGE_INTERVAL; return the COMMAND_ACK MAV_RESULT.
        TimeoutError when no ACK comes after ``retries`` tries; ValueError for a replay."""
        if self.is_replay:
            raise ValueError('cannot send commands to a tlog replay')
        if self.target is None:
            raise ValueError('no vehicle yet: call wait_heartbeat() first')
        if rate_hz > 0:
            interval_us = 1e6 / rate_hz
        elif rate_hz == 0:
            interval_us = 0.0
        else:
            interval_us = -1.0
        for attempt in range(max(1, retries)):
            self.conn.mav.command_long_send(
                self.target.system,
                self.target.component,
                MAV_CMD_SET_MESSAGE_INTERVAL,
                attempt,
                float(message_id),
                float(interval_us),
                0,
                0,
                0,
                0,
                0,
            )
            deadline = time.monotonic() + timeout_s
            while True:
                r = self._read_wire(deadline)
                if r is None:
                    break
                m = r.msg
                if m.get_type() == 'COMMAND_ACK' and m.command == MAV_CMD_SET_MESSAGE_INTERVAL:
                    return int(m.result)
                # Keep everything else (attitudes!) for recv().
                self._pending.append(r)
        raise TimeoutError(f'no COMMAND_ACK for SET_MESSAGE_INTERVAL({message_id}) after {max(1, retries)} tries')

    def _read_wire(self, deadline: float) -> Received | None:
        """Like _read_one but bypassing the buffer of held-back messages."""
        saved, self._pending = self._pending, deque()
        try:
            return self._read_one(deadline)
        finally:
            self._pending = saved

    def send_heartbeat(self) -> None:
        """Announce ourselves as an onboard computer (autopilots expect a peer heartbeat)."""
        if not self.is_replay and self.conn is not None:
            self.conn.mav.heartbeat_send(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def send_timesync_request(self, now_ns: int) -> None:
        """Send TIMESYNC(tc1=0, ts1=now_ns)."""
        if not self.is_replay and self.conn is not None:
            self.conn.mav.timesync_send(0, int(now_ns))

    def send_timesync_reply(self, now_ns: int, ts1: int) -> None:
        """Answer a vehicle's TIMESYNC request: tc1 = our clock, ts1 echoed."""
        if not self.is_replay and self.conn is not None:
            self.conn.mav.timesync_send(int(now_ns), int(ts1))


def read_tlog(path: str) -> list[Received]:
    """All valid messages of a .tlog with their log timestamps (for tests and tools)."""
    link = MavlinkLink(path)
    link.open()
    out: list[Received] = []
    try:
        while True:
            r = link.recv(0.0)
            if r is None:
                break
            out.append(r)
    finally:
        link.close()
    return out


def convert_tlog(path: str, config: ImuConfig | None = None) -> tuple[list[ImuSample], MavlinkImuConverter]:
    """Run a whole .tlog through :class:`MavlinkImuConverter`; (samples, converter)."""
    conv = MavlinkImuConverter(config)
    samples = [s for r in read_tlog(path) if (s := conv.feed(r.msg, r.recv_ns)) is not None]
    return samples, conv


def benchmark_convert_tlog(path: str) -> dict[str, float]:
    """Wall time of reading and converting a .tlog (for reports, not for tests)."""
    t0 = time.perf_counter()
    msgs = read_tlog(path)
    t1 = time.perf_counter()
    conv = MavlinkImuConverter()
    n = sum(conv.feed(r.msg, r.recv_ns) is not None for r in msgs)
    t2 = time.perf_counter()
    return {
        'messages': float(len(msgs)),
        'samples': float(n),
        'read_s': t1 - t0,
        'convert_s': t2 - t1,
        'convert_us_per_message': 1e6 * (t2 - t1) / max(1, len(msgs)),
    }


__all__ = [
    'benchmark_convert_tlog',
    'ClockOffsetEstimator',
    'ClockSyncStats',
    'ConnectionSpec',
    'ConverterStats',
    'HeartbeatInfo',
    'ImuConfig',
    'ImuSample',
    'MavlinkImuConverter',
    'MavlinkLink',
    'RawImuSample',
    'Received',
    'convert_tlog',
    'covariance_from_stdev',
    'enu_flu_to_ned_frd',
    'frd_to_flu',
    'highres_imu_to_si',
    'ned_frd_to_enu_flu',
    'parse_connection',
    'quat_from_rpy',
    'quat_multiply',
    'raw_imu_to_si',
    'read_tlog',
    'rpy_from_quat',
    'scaled_imu_to_si',
]
