"""``./wave imu --connection CONN --out BAG``: record what the MAVLink IMU node publishes.

Starts the ``mavlink_imu`` node on the connection (serial, UDP, TCP or a ``.tlog``) and the
bag recorder on ``/imu/data`` and ``/imu/rpy``; a ``.tlog`` is replayed (at ``--rate`` times
its own pace) and the command ends with the log; a live link records until Ctrl-C or
``--duration``. So a ``.tlog`` becomes a bag of ``/imu/data`` in one command.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from horizon_imu.mavlink_imu import parse_connection
from wave_perception.ros.launch import ManagedProcess, stop_all


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='wave imu',
        description='Record /imu/data (and /imu/rpy) from a MAVLink connection or a .tlog into an MCAP bag.',
    )
    parser.add_argument(
        '--connection',
        required=True,
        help='/dev/ttyACM0, serial:/dev/ttyUSB0:921600, udpin:0.0.0.0:14550, '
        'udpout:HOST:PORT, tcp:HOST:PORT or a .tlog file',
    )
    parser.add_argument('--out', type=Path, required=True, help='bag directory to create')
    parser.add_argument('--baud', type=int, default=57600, help='serial baud rate')
    parser.add_argument(
        '--rate',
        type=float,
        default=20.0,
        help='.tlog: replay speed factor (default 20; the stamps stay those of the log)',
    )
    parser.add_argument('--duration', type=float, default=0.0, help='live links: stop after this many seconds')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    parse_connection(args.connection, args.baud)  # ValueError names what is wrong
    replay = args.connection.endswith('.tlog') or args.connection.startswith('tlog:')
    if replay and not Path(args.connection.removeprefix('tlog:')).is_file():
        raise ValueError(f'{args.connection}: no such .tlog file')
    if args.out.exists():
        raise ValueError(f'{args.out}: exists already, not overwriting')
    python = sys.executable
    log_dir = args.out.parent / f'{args.out.name}_logs'
    log_dir.mkdir(parents=True, exist_ok=True)
    recorder = ManagedProcess(
        'bag_recorder',
        [
            python,
            '-m',
            'wave_perception.bag.bag_recorder_node',
            '--ros-args',
            '-p',
            f'output:={args.out}',
            '-p',
            "topics:=['/imu/data', '/imu/rpy']",
        ],
        log_dir=log_dir,
    )
    node = ManagedProcess(
        'mavlink_imu',
        [
            python,
            '-m',
            'horizon_imu.mavlink_imu_node',
            '--ros-args',
            '-p',
            f'connection:={args.connection}',
            '-p',
            f'baud:={args.baud}',
            '-p',
            f'replay_rate:={float(args.rate)}',
        ],
        log_dir=log_dir,
    )
    try:
        recorder.start()
        time.sleep(1.0)  # let the recorder's subscriptions exist before the first sample
        node.start()
        end = time.monotonic() + args.duration if args.duration > 0 else None
        while node.poll() is None and (end is None or time.monotonic() < end):
            time.sleep(0.05)
        code = node.poll()
        time.sleep(0.5)  # last samples in flight
    except KeyboardInterrupt:
        code = 0
    finally:
        stop_all([node, recorder])
    if code not in (0, None):
        raise ValueError(f'the MAVLink node failed (exit {code}); see {log_dir / "mavlink_imu.log"}')
    from wave_perception.bag.bagio import bag_topics, open_bag

    counts = {t: info.count for t, info in bag_topics(open_bag(args.out)).items()} if args.out.exists() else {}
    print(f'wrote {args.out}: ' + (', '.join(f'{t} {n}' for t, n in sorted(counts.items())) or 'nothing'))
    return 0 if counts else 2
