"""The simulator's fake Pixhawk against the MAVLink link wrapper and the IMU node, over UDP loopback."""

from __future__ import annotations

import math
import socket
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Imu

from horizon_imu.mavlink_imu import MavlinkLink
from wave_perception.bag.bagio import open_bag
from wave_perception.sim.imu import ImuParams
from wave_perception.sim.pixhawk import FakePixhawk
from wave_perception.sim.sea import SeaScenario, SeaSimulation

ROOT = Path(__file__).resolve().parents[5]


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_heartbeat_interval_command_and_attitudes():
    port = _free_udp_port()
    link = MavlinkLink(f'udpin:127.0.0.1:{port}')
    link.open()
    sim = SeaSimulation(SeaScenario(hs=0.3, tp=3.0, width=64, height=48, duration=10))
    vehicle = FakePixhawk(f'udpout:127.0.0.1:{port}', sim, ImuParams(attitude_noise_deg=0.0), duration_s=6.0)
    thread = threading.Thread(target=vehicle.run, daemon=True)
    t_start = time.monotonic()
    thread.start()
    try:
        hb = link.wait_heartbeat(3.0)
        assert hb.system == 1
        assert link.set_message_interval(30, 20.0, timeout_s=1.0) == 0  # ATTITUDE at 20 Hz
        assert link.set_message_interval(999, 5.0, timeout_s=1.0) == 3  # unknown message: unsupported
        attitudes = []
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            r = link.recv(0.1)
            if r is not None and r.msg.get_type() == 'ATTITUDE':
                attitudes.append((time.monotonic() - t_start, r.msg))
    finally:
        vehicle.stop()
        thread.join(timeout=5)
        link.close()
        vehicle.close()
    assert (30, 50_000.0) in vehicle.stats.commands
    rate = len(attitudes) / 2.0
    assert 15 <= rate <= 25, rate
    # the attitude is the boat's: compare with the simulation at the vehicle's boot clock
    worst = 0.0
    for _, msg in attitudes:
        t = msg.time_boot_ms / 1000.0 - vehicle.imu.boot_time_s
        truth = sim.imu_samples(t, t + 0.01, 100.0)
        r_true = Rotation.from_euler('ZYX', [truth.yaw[0], truth.pitch[0], truth.roll[0]])
        # NED/FRD -> ENU/FLU of the received attitude, independently of the simulator's code
        T = np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]])
        F = np.diag([1.0, -1, -1])
        r_ned = Rotation.from_euler('ZYX', [msg.yaw, msg.pitch, msg.roll]).as_matrix()
        r_got = Rotation.from_matrix(T @ r_ned @ F)
        worst = max(worst, math.degrees((r_true.inv() * r_got).magnitude()))
    assert worst < 0.5, worst


def test_imu_node_records_the_fake_pixhawk_with_time_sync(tmp_path):
    port = _free_udp_port()
    out = tmp_path / 'imu'
    pixhawk = subprocess.Popen(
        [
            str(ROOT / 'wave'),
            'sim',
            'pixhawk',
            '--out',
            f'udpout:127.0.0.1:{port}',
            '--duration',
            '12',
            '--clock-offset',
            '0.75',
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    # the simulator may compile its kernels first (a fresh machine): start recording once it streams
    for line in pixhawk.stderr:
        if 'streaming to' in line:
            break
    else:
        raise AssertionError('the fake Pixhawk did not start streaming')
    try:
        result = subprocess.run(
            [
                str(ROOT / 'wave'),
                'imu',
                '--connection',
                f'udpin:127.0.0.1:{port}',
                '--out',
                str(out),
                '--duration',
                '6',
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
    finally:
        pixhawk.terminate()
        pixhawk.wait(timeout=10)
    assert result.returncode == 0, result.stderr
    rows = [(t, deserialize_message(bytes(d), Imu)) for c, t, d in open_bag(out).messages() if c.topic == '/imu/data']
    assert len(rows) > 100  # 50 Hz asked for, several seconds after connecting
    # stamps are the autopilot's clock mapped onto ours: the 0.75 s offset is gone after sync
    lag = [(t - (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)) / 1e9 for t, m in rows[len(rows) // 2 :]]
    assert abs(float(np.median(lag))) < 0.05, np.median(lag)
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in rows]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
