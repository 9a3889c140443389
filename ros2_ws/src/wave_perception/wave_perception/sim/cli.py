"""``./wave sim sea|tank|pixhawk``: ground-truth scenes as bags, and a fake Pixhawk."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path


def _resolution(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split('x'))
    except ValueError:
        raise argparse.ArgumentTypeError(f'resolution must look like 640x360, got {text!r}') from None
    return w, h


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise ValueError(message)


def _imu_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group('IMU (Pixhawk-like)')
    g.add_argument('--imu-rate', type=float, default=50.0, help='ATTITUDE / HIGHRES_IMU rate, Hz (default 50)')
    g.add_argument('--imu-mount-roll', type=float, default=0.0, help='camera-IMU mounting roll offset, deg')
    g.add_argument('--imu-mount-pitch', type=float, default=0.0, help='camera-IMU mounting pitch offset, deg')
    g.add_argument('--imu-clock-offset', type=float, default=0.0, help='IMU clock minus camera clock, s')


def _imu_params(args):
    from wave_perception.sim.imu import ImuParams

    return ImuParams(
        rate_hz=args.imu_rate,
        mount_roll_deg=args.imu_mount_roll,
        mount_pitch_deg=args.imu_mount_pitch,
        clock_offset_s=args.imu_clock_offset,
        seed=args.seed + 1,
    )


def sea_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog='wave sim sea',
        description='Simulate a stereo rig on a small boat at sea and write '
        'a rosbag2 MCAP bag with the camera, IMU and truth topics.',
    )
    p.add_argument('--hs', type=float, default=0.25, help='significant wave height, m (default 0.25)')
    p.add_argument('--tp', type=float, default=4.0, help='peak period, s (default 4)')
    p.add_argument('--gamma', type=float, default=3.3, help='JONSWAP peak enhancement (default 3.3)')
    p.add_argument('--heading', type=float, default=0.0, help='waves come from this bearing, deg (0 = head seas)')
    p.add_argument('--spreading', type=float, default=25.0, help='directional spread, deg (0 = long-crested)')
    p.add_argument('--depth', type=float, default=math.inf, help='water depth, m (default deep)')
    p.add_argument('--swell-hs', type=float, default=0.0, help='optional long-crested swell Hs, m')
    p.add_argument('--swell-tp', type=float, default=10.0, help='swell period, s')
    p.add_argument('--swell-heading', type=float, default=0.0, help='swell comes from this bearing, deg')
    p.add_argument('--camera-height', type=float, default=0.2, help='rig centre above mean water, m (default 0.2)')
    p.add_argument('--baseline', choices=['horizontal', 'vertical'], default='horizontal')
    p.add_argument('--baseline-length', type=float, default=0.12, help='m (default 0.12, ZED2i; 1.1 wide)')
    p.add_argument('--resolution', type=_resolution, default=(640, 360), help='WxH (default 640x360)')
    p.add_argument('--focal', type=float, default=None, help='focal length, px (default from a 72 deg FOV)')
    p.add_argument('--mount-pitch', type=float, default=8.0, help='optical axis below the deck, deg (default 8)')
    p.add_argument('--rate', type=float, default=10.0, help='frame rate, Hz (default 10)')
    p.add_argument('--speed', type=float, default=0.0, help='boat speed, m/s')
    p.add_argument('--duration', type=float, default=10.0, help='s (default 10)')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument(
        '--encoding', choices=['rgb8', 'mono8'], default='rgb8', help='image encoding (mono8 makes bags ~3x smaller)'
    )
    p.add_argument('--out', type=Path, required=True, help='bag directory to create')
    _imu_arguments(p)
    return p


def sea_main(argv: list[str]) -> int:
    args = sea_parser().parse_args(argv)
    from wave_perception.sim.sea import SeaScenario, SeaSimulation
    from wave_perception.sim.sea_bag import write_sea_bag

    w, h = args.resolution
    scenario = SeaScenario(
        hs=args.hs,
        tp=args.tp,
        gamma=args.gamma,
        heading_deg=args.heading,
        spreading_deg=args.spreading,
        depth=args.depth,
        swell_hs=args.swell_hs,
        swell_tp=args.swell_tp,
        swell_heading_deg=args.swell_heading,
        camera_height=args.camera_height,
        baseline=args.baseline,
        baseline_length=args.baseline_length,
        width=w,
        height=h,
        focal_px=args.focal,
        mount_pitch_deg=args.mount_pitch,
        rate_hz=args.rate,
        speed=args.speed,
        duration=args.duration,
        seed=args.seed,
    )
    imu = _imu_params(args)
    if args.out.exists():
        raise ValueError(f'{args.out}: exists already, not overwriting')
    counts = write_sea_bag(SeaSimulation(scenario), args.out, imu, encoding=args.encoding)
    size = sum(f.stat().st_size for f in args.out.iterdir()) / 1e6
    print(f'wrote {args.out} ({size:.1f} MB): ' + ', '.join(f'{t} {n}' for t, n in sorted(counts.items())))
    return 0


def pixhawk_main(argv: list[str]) -> int:
    from wave_perception.sim.pixhawk import main as pixhawk

    return pixhawk(argv)


def tank_main(argv: list[str]) -> int:
    from wave_perception.sim.tank_bag import tank_main as tank

    return tank(argv)


def main(argv: list[str]) -> int:
    commands = {'sea': sea_main, 'tank': tank_main, 'pixhawk': pixhawk_main}
    if not argv or argv[0] in ('-h', '--help'):
        print(f'usage: ./wave sim {{{",".join(commands)}}} [--help] ...')
        return 0
    if argv[0] not in commands:
        raise ValueError(f'unknown simulation {argv[0]!r} (one of {", ".join(commands)})')
    return commands[argv[0]](argv[1:])


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
