"""The ``./wave`` subcommands (after the shell script has set up and sourced the workspace).

The one home of the command line: every command and sub-command is a row of a table here,
``module:function`` taking argv and returning an exit code, in the capability folder that does
the work. Each is imported only when used, so that a command starts fast and a missing optional
piece cannot break the others. Errors in what the user gave (a missing bag, a bad flag value)
print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path

#: subcommand -> (module:function taking argv and returning an exit code, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    'play': ('wave_perception.bag.cli:play_main', 'publish a bag with its recorded timing and /clock'),
    'record': ('wave_perception.bag.cli:record_main', 'record live topics into an MCAP bag'),
    'info': ('wave_perception.bag.cli:info_main', 'list the topics, types, counts and QoS of a bag'),
    'run': ('wave_perception.operator.runner:run_main', 'start the graph, replay a bag into it, record its outputs'),
    'live': (
        'wave_perception.operator.live:main',
        'run the graph on live stereo cameras or video files instead of a bag',
    ),
    'demo': ('wave_perception.operator.demo:demo_main', 'replay the default bags through the graph and summarise'),
    'sim': ('wave_perception.sim.cli:main', 'simulate a sea (boat rig) or a wave tank into a bag; fake Pixhawk'),
    'horizon-eval': ('horizon_imu.horizon_eval:main', 'horizon detector against ground truth (images + JSONL)'),
    'imu': ('horizon_imu.imu_cli:main', 'record /imu/data from a MAVLink link or a .tlog into a bag'),
    'bench': ('wave_perception.cli:bench_main', 'speed benchmarks: sim, stereo, waves, tank, soak'),
    'eval': ('wave_perception.cli:eval_main', 'evaluations against simulator truth: stereo, waves, matrix'),
    'calibrate': ('wave_perception.cli:calibrate_main', 'calibrations: camera-imu, stereo, features, resolution'),
    'seastate': ('wave_perception.tank.cli:main', 'sea-state statistics of an elevation series (text file)'),
}

#: ./wave eval <what>: evaluations against simulator truth
EVALUATIONS: dict[str, tuple[str, str]] = {
    'stereo': ('wave_perception.stereo.eval:main', 'disparity and confidence against /truth/disparity'),
    'waves': ('wave_perception.waves.eval:main', 'wave lines, tracks and time to impact against /truth/waves'),
    'matrix': ('wave_perception.operator.matrix:main', 'the default graph on a fixed list of seas, one row each'),
}

#: ./wave calibrate <what>
CALIBRATIONS: dict[str, tuple[str, str]] = {
    'camera-imu': ('horizon_imu.camera_imu_cli:main', 'camera mounting roll/pitch and clock offset vs the IMU'),
    'stereo': ('wave_perception.stereo.cli:stereo_main', 'Zhang calibration from chessboard/ChArUco pairs'),
    'features': (
        'wave_perception.stereo.cli:features_main',
        'self-calibration of rotation and baseline direction from sea images',
    ),
    'resolution': ('wave_perception.stereo.cli:resolution_main', "seed 000's resolution budget (Eq. 2-5)"),
}

#: ./wave bench <what>: module:function taking the parsed arguments and returning the numbers (a dict)
BENCHES: dict[str, tuple[str, str]] = {
    'sim': ('wave_perception.sim.bench:bench_sim', 'simulator stereo pairs per second at 640x360'),
    'stereo': ('wave_perception.stereo.bench:bench_stereo', 'the disparity node against the bare matcher'),
    'waves': ('wave_perception.waves.bench:bench_waves', 'wave-line detector and tracker time per frame'),
    'tank': ('wave_perception.tank.bench:bench_tank', 'marker gauge frames per second at 1920x1080'),
    'tank-jpeg': (
        'wave_perception.tank.bench:bench_tank_jpeg',
        'marker accuracy against the truth per image format (raw, PNG, JPEG) on a raw tank bag (--bag)',
    ),
    'soak': (
        'wave_perception.operator.soak:bench_soak',
        'the sea bag looped through the graph: memory, drops, latency',
    ),
}


def _resolve(target: str) -> Callable[[list[str]], int]:
    module_name, func_name = target.split(':')
    return getattr(importlib.import_module(module_name), func_name)


def dispatch(prog: str, table: dict[str, tuple[str, str]], argv: list[str]) -> int:
    """Run the sub-subcommand ``argv[0]`` of ``table`` (name -> (module:function, help))."""
    if not argv or argv[0] in ('-h', '--help'):
        print(f'usage: ./wave {prog} <what> [--help] ...\n')
        for name, (_, text) in table.items():
            print(f'  {name:<12}{text}')
        return 0
    if argv[0] not in table:
        raise ValueError(f'unknown {prog} {argv[0]!r} (one of {", ".join(table)})')
    return _resolve(table[argv[0]][0])(argv[1:])


def eval_main(argv: list[str]) -> int:
    return dispatch('eval', EVALUATIONS, argv)


def calibrate_main(argv: list[str]) -> int:
    return dispatch('calibrate', CALIBRATIONS, argv)


def bench_main(argv: list[str]) -> int:
    """``./wave bench <what> [--json OUT.json]``: numbers to report in notes, never test assertions."""
    parser = argparse.ArgumentParser(prog='wave bench', description='Speed benchmarks.')
    parser.add_argument('what', choices=sorted(BENCHES))
    parser.add_argument('--json', type=Path, help='write the numbers as JSON')
    parser.add_argument('--frames', type=int, default=0, help='frames to time (default per benchmark)')
    parser.add_argument('--minutes', type=float, default=10.0, help='soak: how long to loop the sea bag')
    parser.add_argument('--bag', help='tank-jpeg: a raw ./wave sim tank bag (default bags/tank)')
    args = parser.parse_args(argv)
    out = _resolve(BENCHES[args.what][0])(args)
    out['cpu_count'] = os.cpu_count()
    out['load_average'] = os.getloadavg()[0]
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    print(f'(load average {out["load_average"]:.1f} on {out["cpu_count"]} cores)', file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Dispatch ``argv[0]`` to its subcommand; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ('-h', '--help', 'help'):
        print('usage: ./wave <command> [args...]\n\ncommands:')
        for name, (_, text) in COMMANDS.items():
            print(f'  {name:<14}{text}')
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f'wave: error: unknown command {name!r} (see ./wave --help)', file=sys.stderr)
        return 2
    func = _resolve(COMMANDS[name][0])
    try:
        return int(func(rest) or 0)
    except KeyboardInterrupt:
        return 130
    except (ValueError, OSError) as exc:
        print(f'wave {name}: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
