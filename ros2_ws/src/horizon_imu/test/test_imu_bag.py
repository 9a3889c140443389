"""./wave imu: a real .tlog becomes a bag of /imu/data, one Imu per ATTITUDE, frames converted."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
from pymavlink import mavutil
from rclpy.serialization import deserialize_message
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Imu

from wave_perception.bag.bagio import open_bag

ROOT = Path(__file__).resolve().parents[4]
TLOG = Path(os.environ['WAVE_SHARED']) / 'data' / 'mavlink' / 'vtol.tlog'
T_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
F_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def _attitudes() -> list:
    log = mavutil.mavlink_connection(str(TLOG))
    out = []
    while (msg := log.recv_match(type='ATTITUDE')) is not None:
        out.append(msg)
    return out


def test_tlog_to_bag_every_attitude_once_with_mavros_frames(tmp_path):
    out = tmp_path / 'imu'
    result = subprocess.run(
        [str(ROOT / 'wave'), 'imu', '--connection', str(TLOG), '--out', str(out), '--rate', '100'],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    imu = [deserialize_message(bytes(d), Imu) for c, _, d in open_bag(out).messages() if c.topic == '/imu/data']
    attitudes = _attitudes()
    assert len(attitudes) == 888
    # the log holds two late ATTITUDEs (vehicle time going backwards); the node drops those
    kept, last = [], -1
    for a in attitudes:
        if a.time_boot_ms > last:
            kept.append(a)
            last = a.time_boot_ms
    assert len(imu) == len(kept) == 886
    worst = 0.0
    for msg, att in zip(imu, kept):
        r_ned_frd = Rotation.from_euler('ZYX', [att.yaw, att.pitch, att.roll]).as_matrix()
        expected = Rotation.from_matrix(T_ENU_NED @ r_ned_frd @ F_FLU_FRD)
        got = Rotation.from_quat([msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w])
        worst = max(worst, (expected.inv() * got).magnitude())
    assert worst < 1e-6, worst
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in imu]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert imu[0].header.frame_id == 'base_link'


def test_bad_connection_is_one_clear_error(tmp_path):
    result = subprocess.run(
        [str(ROOT / 'wave'), 'imu', '--connection', 'carrier-pigeon:42', '--out', str(tmp_path / 'x')],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and 'Traceback' not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and 'carrier-pigeon' in result.stderr
