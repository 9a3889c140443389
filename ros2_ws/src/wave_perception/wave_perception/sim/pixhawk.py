"""A fake Pixhawk on a MAVLink link, flying the simulated boat's motion in real time.

``./wave sim pixhawk --out udpout:127.0.0.1:14550`` sends what a PX4 autopilot sends a
companion computer: HEARTBEAT (1 Hz), SYSTEM_TIME (1 Hz), ATTITUDE and HIGHRES_IMU (50 Hz by
default) built by :mod:`wave_perception.sim.imu` from the boat's true motion; it answers
COMMAND_LONG MAV_CMD_SET_MESSAGE_INTERVAL with COMMAND_ACK (and changes that message's
rate) and answers TIMESYNC requests with its own clock (``clock_offset`` ahead of the host's
real time). Messages are sent at real time, the motion is the simulation's from t = 0.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from dataclasses import dataclass, field

from wave_perception.sim.imu import ImuParams, mavlink_messages, measure

MAV_CMD_SET_MESSAGE_INTERVAL = 511
MSG_IDS = {'ATTITUDE': 30, 'HIGHRES_IMU': 105, 'SYSTEM_TIME': 2}


@dataclass
class PixhawkStats:
    """What the fake vehicle did (for tests and the closing log line)."""

    sent: dict[str, int] = field(default_factory=dict)
    commands: list[tuple[int, float]] = field(default_factory=list)  # (message id, interval us)
    timesync_replies: int = 0


class FakePixhawk:
    """Streams a SeaSimulation's IMU over a pymavlink connection string (udpout, tcp, serial)."""

    def __init__(
        self, connection: str, simulation, imu: ImuParams | None = None, duration_s: float | None = None
    ) -> None:
        from pymavlink import mavutil

        self.imu = imu or ImuParams()
        self.sim = simulation
        self.duration_s = duration_s
        self.conn = mavutil.mavlink_connection(connection, source_system=1, source_component=1)
        self.rates_hz = {'ATTITUDE': self.imu.rate_hz, 'HIGHRES_IMU': self.imu.rate_hz, 'SYSTEM_TIME': 1.0}
        self.stats = PixhawkStats()
        self.stop_event = threading.Event()
        self._chunk = None
        self._chunk_t0 = math.inf
        self._start = time.monotonic()

    def _own_clock_ns(self) -> int:
        """The autopilot's Unix clock (SYSTEM_TIME), ``clock_offset_s`` off the host's."""
        return time.time_ns() + round(self.imu.clock_offset_s * 1e9)

    def _boot_clock_ns(self) -> int:
        """Time since boot (ns), the clock of time_boot_ms and of TIMESYNC replies, as PX4 does."""
        elapsed = time.monotonic() - self._start
        return round((elapsed + self.imu.boot_time_s + self.imu.clock_offset_s) * 1e9)

    def _sample(self, t: float):
        """IMU measurements around simulation time t (s), computed a second at a time."""
        if not (self._chunk_t0 <= t < self._chunk_t0 + 1.0):
            self._chunk_t0 = math.floor(t)
            truth = self.sim.imu_samples(self._chunk_t0, self._chunk_t0 + 1.0, self.imu.rate_hz)
            self._chunk = measure(truth, self.imu, self.sim.scenario.start_stamp_ns)
        i = min(int((t - self._chunk_t0) * self.imu.rate_hz), len(self._chunk.stamp_ns) - 1)
        return self._chunk, i

    def _send(self, msg) -> None:
        self.conn.mav.send(msg)
        name = msg.get_type()
        self.stats.sent[name] = self.stats.sent.get(name, 0) + 1

    def _handle(self, msg) -> None:
        mav = self.conn.mav
        kind = msg.get_type()
        if kind == 'COMMAND_LONG' and int(msg.command) == MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = int(msg.param1), float(msg.param2)
            self.stats.commands.append((msg_id, interval_us))
            name = next((n for n, i in MSG_IDS.items() if i == msg_id), None)
            result = 0 if name is not None else 3  # MAV_RESULT_ACCEPTED / UNSUPPORTED
            if name is not None:
                self.rates_hz[name] = (
                    self.imu.rate_hz if interval_us == 0 else 0.0 if interval_us < 0 else 1e6 / interval_us
                )
            mav.command_ack_send(MAV_CMD_SET_MESSAGE_INTERVAL, result)
        elif kind == 'TIMESYNC' and int(msg.tc1) == 0:
            mav.timesync_send(self._boot_clock_ns(), int(msg.ts1))
            self.stats.timesync_replies += 1

    def run(self) -> PixhawkStats:
        """Stream until stop() or duration_s; returns what was sent."""
        mav = self.conn.mav
        start = self._start = time.monotonic()
        due = dict.fromkeys(self.rates_hz, start)
        next_heartbeat = start
        boot_s = self.imu.boot_time_s
        while not self.stop_event.is_set():
            now = time.monotonic()
            t = now - start
            if self.duration_s is not None and t >= self.duration_s:
                break
            if now >= next_heartbeat:
                self._send(mav.heartbeat_encode(2, 12, 0, 0, 4))  # SURFACE_BOAT, PX4, ACTIVE
                next_heartbeat += 1.0
            chunk, i = self._sample(self.sim.scenario.t0 + t)
            encoded = None
            for name, rate in self.rates_hz.items():
                if rate <= 0 or now < due[name]:
                    continue
                due[name] += 1.0 / rate
                if due[name] < now:  # we fell behind: do not burst to catch up
                    due[name] = now + 1.0 / rate
                if name == 'SYSTEM_TIME':
                    self._send(
                        mav.system_time_encode(
                            self._own_clock_ns() // 1000, int((t + boot_s + self.imu.clock_offset_s) * 1000)
                        )
                    )
                    continue
                encoded = encoded or mavlink_messages(chunk, i, mav)
                self._send(encoded[0] if name == 'ATTITUDE' else encoded[1])
            while (msg := self.conn.recv_match(blocking=False)) is not None:
                self._handle(msg)
            wake = min([next_heartbeat] + [d for n, d in due.items() if self.rates_hz[n] > 0])
            time.sleep(max(0.0, min(0.005, wake - time.monotonic())))
        return self.stats

    def stop(self) -> None:
        self.stop_event.set()

    def close(self) -> None:
        self.conn.close()


def main(argv: list[str]) -> int:
    """``./wave sim pixhawk --out CONN [--duration S] [scenario flags]``."""
    parser = argparse.ArgumentParser(
        prog='wave sim pixhawk',
        description="A fake Pixhawk that streams the simulated boat's attitude and IMU over MAVLink in real time.",
    )
    parser.add_argument('--out', required=True, help='pymavlink connection, e.g. udpout:127.0.0.1:14550')
    parser.add_argument('--duration', type=float, default=0.0, help='stop after S seconds (0 = until Ctrl-C)')
    parser.add_argument('--hs', type=float, default=0.25, help='significant wave height, m')
    parser.add_argument('--tp', type=float, default=4.0, help='peak period, s')
    parser.add_argument('--speed', type=float, default=0.0, help='boat speed, m/s')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--rate', type=float, default=50.0, help='ATTITUDE / HIGHRES_IMU rate, Hz')
    parser.add_argument('--mount-roll', type=float, default=0.0, help='camera-IMU mounting roll offset, deg')
    parser.add_argument('--mount-pitch', type=float, default=0.0, help='camera-IMU mounting pitch offset, deg')
    parser.add_argument('--clock-offset', type=float, default=0.0, help='autopilot clock minus host clock, s')
    args = parser.parse_args(argv)
    if not args.out.startswith(('udpout:', 'udpin:', 'udp:', 'tcp:', 'tcpin:', '/dev/', 'serial:')):
        raise ValueError(f'--out {args.out!r}: expected udpout:HOST:PORT, udpin:, tcp:, tcpin: or a serial device')
    from wave_perception.sim.sea import SeaScenario, SeaSimulation

    duration = args.duration if args.duration > 0 else None
    sim = SeaSimulation(
        SeaScenario(
            hs=args.hs,
            tp=args.tp,
            speed=args.speed,
            seed=args.seed,
            duration=max(duration or 3600.0, 1.0),
            width=64,
            height=48,
        )
    )
    imu = ImuParams(
        rate_hz=args.rate,
        mount_roll_deg=args.mount_roll,
        mount_pitch_deg=args.mount_pitch,
        clock_offset_s=args.clock_offset,
        seed=args.seed + 1,
    )
    vehicle = FakePixhawk(args.out, sim, imu, duration)
    print(f'wave sim pixhawk: streaming to {args.out} (Ctrl-C to stop)', file=sys.stderr)
    try:
        stats = vehicle.run()
    except KeyboardInterrupt:
        stats = vehicle.stats
    finally:
        vehicle.close()
    print(
        'wave sim pixhawk: sent '
        + ', '.join(f'{k} {v}' for k, v in sorted(stats.sent.items()))
        + f'; {len(stats.commands)} interval commands, {stats.timesync_replies} timesync replies',
        file=sys.stderr,
    )
    return 0
