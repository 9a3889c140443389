"""A Pixhawk-like IMU on the simulated boat: attitude and inertial samples with the errors
a real flight controller has, written as MAVLink (ATTITUDE + HIGHRES_IMU) for a ``.tlog`` or a
fake vehicle, and as sensor_msgs/Imu fields (ENU/FLU, as MAVROS publishes) for a bag.

Error model (all set by :class:`ImuParams`):
- mounting offset: the autopilot's body frame is the boat's base_link rotated by
  Rx(mount_roll) Ry(mount_pitch) (R_base_imu), so the IMU reports the attitude of R_world_base
  R_base_imu; this is the camera-IMU misalignment that camera-IMU calibration estimates
  (the cameras are fixed to base_link);
- clock offset: the IMU stamps its samples with its own clock, ``clock_offset_s`` ahead of
  the camera clock (stamp = true time + offset); MAVLink time_boot_ms counts from a boot
  ``boot_time_s`` before the simulation start on that clock;
- white noise on the attitude angles, gyro and accelerometer, constant gyro and
  accelerometer biases, drawn from ``seed``.

Frames: world is the simulator's (x east = the boat's initial heading, y north, z up; ENU),
the body frame FLU; MAVLink uses NED / FRD: R_ned_frd = T R_enu_flu F with T swapping x/y and
negating z and F = diag(1, -1, -1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from wave_perception.sim.camera import attitude_matrix

#: ENU -> NED (world) and FLU -> FRD (body), both their own inverses
T_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
F_FLU_FRD = np.diag([1.0, -1.0, -1.0])
G = 9.80665


@dataclass(frozen=True)
class ImuParams:
    """IMU model settings. Angles in degrees where named *_deg, else SI."""

    rate_hz: float = 50.0  # ATTITUDE and HIGHRES_IMU rate (Hz)
    attitude_noise_deg: float = 0.03  # 1-sigma white noise on roll, pitch, yaw
    gyro_noise: float = 0.003  # rad/s, 1-sigma
    gyro_bias: tuple[float, float, float] = (0.002, -0.001, 0.0015)  # rad/s, FLU
    accel_noise: float = 0.05  # m/s^2, 1-sigma
    accel_bias: tuple[float, float, float] = (0.03, -0.02, 0.05)  # m/s^2, FLU
    mount_roll_deg: float = 0.0  # camera-IMU mounting offset, roll
    mount_pitch_deg: float = 0.0  # camera-IMU mounting offset, pitch
    clock_offset_s: float = 0.0  # IMU clock minus camera clock (s)
    boot_time_s: float = 120.0  # autopilot booted this long before the simulation start
    seed: int = 1

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError(f'invalid IMU: rate_hz must be > 0, got {self.rate_hz}')
        for name in ('attitude_noise_deg', 'gyro_noise', 'accel_noise'):
            if getattr(self, name) < 0:
                raise ValueError(f'invalid IMU: {name} must be >= 0, got {getattr(self, name)}')
        if abs(self.mount_roll_deg) > 45 or abs(self.mount_pitch_deg) > 45:
            raise ValueError('invalid IMU: mounting offsets beyond 45 deg are not a small misalignment')
        if self.boot_time_s + self.clock_offset_s < 0:
            raise ValueError('invalid IMU: the autopilot must have booted before the first sample')

    @property
    def R_base_imu(self) -> np.ndarray:
        return attitude_matrix(math.radians(self.mount_roll_deg), math.radians(self.mount_pitch_deg), 0.0)


@dataclass
class ImuMeasurements:
    """What the IMU reports, one row per sample (N samples).

    stamp_ns: IMU clock (ns, ROS epoch) = true time + clock offset; time_boot_ms: MAVLink;
    true_stamp_ns: camera clock of the same instant;
    quat_enu_flu: (N, 4) x, y, z, w of the IMU body in ENU (what /imu/data carries);
    rpy_ned_frd: (N, 3) ATTITUDE roll, pitch, yaw (rad); rates_frd: (N, 3) ATTITUDE body rates;
    gyro_flu, accel_flu: (N, 3) rad/s and m/s^2 (specific force) in the IMU's FLU body frame.
    """

    stamp_ns: np.ndarray
    true_stamp_ns: np.ndarray
    time_boot_ms: np.ndarray
    quat_enu_flu: np.ndarray
    rpy_ned_frd: np.ndarray
    rates_frd: np.ndarray
    gyro_flu: np.ndarray
    accel_flu: np.ndarray


def measure(truth, params: ImuParams, start_stamp_ns: int) -> ImuMeasurements:
    """Turn true boat motion (sim.ImuSamples at params.rate_hz) into IMU measurements.

    ``start_stamp_ns`` is the camera-clock ROS time of simulation time 0.
    """
    rng = np.random.default_rng(params.seed)
    n = len(truth.t)
    R_bi = params.R_base_imu
    R_wb = np.stack([attitude_matrix(r, p, y) for r, p, y in zip(truth.roll, truth.pitch, truth.yaw)])
    R_wi = R_wb @ R_bi
    noise = np.radians(params.attitude_noise_deg) * rng.standard_normal((n, 3))
    R_noise = Rotation.from_rotvec(noise).as_matrix()
    R_wi_meas = R_wi @ R_noise
    quat = Rotation.from_matrix(R_wi_meas).as_quat()  # x, y, z, w
    R_ned_frd = T_ENU_NED @ R_wi_meas @ F_FLU_FRD
    rpy_ned = Rotation.from_matrix(R_ned_frd).as_euler('ZYX')[:, ::-1]  # roll, pitch, yaw
    gyro_true = truth.angular_velocity @ R_bi  # R_bi^T w, row-wise
    accel_true = truth.linear_acceleration @ R_bi
    gyro = gyro_true + np.asarray(params.gyro_bias) + params.gyro_noise * rng.standard_normal((n, 3))
    accel = accel_true + np.asarray(params.accel_bias) + params.accel_noise * rng.standard_normal((n, 3))
    offset_ns = round(params.clock_offset_s * 1e9)
    stamp = truth.stamp_ns.astype(np.int64) + offset_ns
    boot_ms = np.round((truth.t + params.boot_time_s + params.clock_offset_s) * 1000).astype(np.int64)
    return ImuMeasurements(
        stamp, truth.stamp_ns.astype(np.int64), boot_ms, quat, rpy_ned, gyro @ F_FLU_FRD, gyro, accel
    )


def mavlink_messages(meas: ImuMeasurements, index: int, mav) -> list:
    """ATTITUDE and HIGHRES_IMU of sample ``index``, built with pymavlink's ``mav`` encoder."""
    roll, pitch, yaw = (float(x) for x in meas.rpy_ned_frd[index])
    p, q, r = (float(x) for x in meas.rates_frd[index])
    boot_ms = int(meas.time_boot_ms[index])
    gyro = meas.gyro_flu[index] @ F_FLU_FRD
    acc = meas.accel_flu[index] @ F_FLU_FRD
    attitude = mav.attitude_encode(boot_ms, roll, pitch, yaw, p, q, r)
    highres = mav.highres_imu_encode(
        boot_ms * 1000,
        float(acc[0]),
        float(acc[1]),
        float(acc[2]),
        float(gyro[0]),
        float(gyro[1]),
        float(gyro[2]),
        0.2,
        0.0,
        -0.4,
        1013.25,
        0.0,
        0.0,
        20.0,
        0b111111111111,
    )
    return [attitude, highres]


def write_tlog(path, meas: ImuMeasurements, system_id: int = 1) -> int:
    """Write a .tlog (8-byte big-endian receive time in us, then the MAVLink frame) of every
    sample's HEARTBEAT (1 Hz), ATTITUDE and HIGHRES_IMU; returns the number of frames written.

    The receive time is the camera clock (the ground station's clock) of each sample.
    """
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    class _Sink:
        def write(self, data):  # pymavlink wants a file; frames are packed explicitly below
            return len(data)

    mav = mavlink2.MAVLink(_Sink(), srcSystem=system_id, srcComponent=1)
    count = 0
    last_heartbeat = None
    with open(path, 'wb') as out:
        for i in range(len(meas.stamp_ns)):
            recv_us = int(meas.true_stamp_ns[i] // 1000)
            msgs = []
            if last_heartbeat is None or meas.true_stamp_ns[i] - last_heartbeat >= 1_000_000_000:
                msgs.append(
                    mav.heartbeat_encode(
                        mavlink2.MAV_TYPE_SURFACE_BOAT, mavlink2.MAV_AUTOPILOT_PX4, 0, 0, mavlink2.MAV_STATE_ACTIVE
                    )
                )
                last_heartbeat = meas.true_stamp_ns[i]
            msgs += mavlink_messages(meas, i, mav)
            for msg in msgs:
                out.write(recv_us.to_bytes(8, 'big') + msg.pack(mav))
                count += 1
    return count
