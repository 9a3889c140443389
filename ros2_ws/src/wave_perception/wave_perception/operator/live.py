"""``./wave live``: the graph of ``./wave run`` on live cameras (or video files) instead of a bag.

Starts every node of ``config/graph.yaml`` (as :mod:`wave_perception.operator.runner` does), optionally the
Foxglove bridge and the MAVLink IMU node, the recorder when ``--out`` is given, and then the
``stereo_source`` node in place of the bag player::

    ./wave live --sbs /dev/video0 --calibration DIR [--out OUT] [--foxglove [PORT]]
    ./wave live --left /dev/video0 --right /dev/video1 --calibration DIR ...
    ./wave live --video FILE.mp4 [--video-right F2.mp4] [--loop] ...
    ./wave live --test-pattern ...            (synthetic side-by-side camera, no hardware)

``--calibration DIR`` is a folder with ``left.yaml`` and ``right.yaml`` (ROS camera_calibration YAMLs, as
``./wave calibrate stereo`` writes them). ``--width/--height`` are per camera (a side-by-side device is asked
for twice the width). It runs until Ctrl-C, ``--duration`` seconds or the end of the video, then stops every
process (SIGINT, SIGKILL after a grace period) and prints what was recorded. Nodes that die are restarted
with the runner's restart logic; a source that exits with an error (bad calibration size, unreadable
file) stops the run with that error.
"""

from __future__ import annotations

import argparse
import datetime as dt
import glob
import os
import signal
import sys
import time
from pathlib import Path

from wave_perception.operator.runner import (
    NodeSpec,
    RunResult,
    foxglove_spec,
    last_log_line,
    load_graph,
    print_counts,
    restart_node,
    ros_args,
    yaml_list,
)
from wave_perception.ros.launch import ManagedProcess, package_executable, stop_all
from wave_perception.stereo.source import read_calibration

IMAGE_TOPICS = ('/stereo/left/image_raw', '/stereo/right/image_raw')
SOURCE_RESTARTS = 5  # a crashed source process (not a lost device: the node reopens those itself)
STATUS_PERIOD_S = 10.0  # s between progress lines


def _check_device(device: str, what: str) -> str:
    """``device`` (an index or a /dev path) if it exists; ValueError listing the cameras present otherwise."""
    path = f'/dev/video{device}' if device.isdigit() else device
    if not os.path.exists(path):
        present = sorted(glob.glob('/dev/video*'))
        raise ValueError(
            f'{what} {device}: {path} does not exist (cameras present: {", ".join(present) if present else "none"})'
        )
    return device


def _check_file(path: str, what: str) -> str:
    if not os.path.isfile(path):
        raise ValueError(f'{what} {path} does not exist')
    return path


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog='wave live',
        description='Run the wave graph on live stereo cameras or video files (instead of a '
        'bag), optionally with the MAVLink IMU, recording and Foxglove; stops on Ctrl-C.',
    )
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument('--sbs', metavar='DEVICE', help='one side-by-side V4L2 camera (e.g. a ZED: /dev/video0)')
    src.add_argument('--left', metavar='DEVICE', help='left (first, top) V4L2 camera of a pair; needs --right')
    src.add_argument('--video', metavar='FILE', help='a side-by-side video, or the left video with --video-right')
    src.add_argument('--test-pattern', action='store_true', help='a synthetic side-by-side camera (no hardware)')
    ap.add_argument('--right', metavar='DEVICE', help='right (second) V4L2 camera, with --left')
    ap.add_argument('--video-right', metavar='FILE', help='right video, with --video')
    ap.add_argument('--calibration', metavar='DIR', help='folder with left.yaml and right.yaml')
    ap.add_argument('--left-calibration', metavar='YAML', help='left camera YAML (instead of --calibration)')
    ap.add_argument('--right-calibration', metavar='YAML', help='right camera YAML (instead of --calibration)')
    ap.add_argument('--width', type=int, default=0, help='per-camera image width to ask for, px (0 = default)')
    ap.add_argument('--height', type=int, default=0, help='image height to ask for, px (0 = default)')
    ap.add_argument('--fps', type=float, default=0.0, help='frame rate to ask for, Hz (0 = default)')
    ap.add_argument('--fourcc', default='', help="V4L2 pixel format, e.g. MJPG or YUYV (default: the driver's)")
    ap.add_argument('--encoding', choices=('bgr8', 'mono8'), default='bgr8', help='published image encoding')
    ap.add_argument('--loop', action='store_true', help='video: restart at the end instead of stopping')
    ap.add_argument('--as-fast-as-possible', action='store_true', help='video: do not pace frames at their file times')
    ap.add_argument(
        '--mavlink',
        metavar='CONN',
        help='also run the MAVLink IMU node on CONN (e.g. /dev/ttyACM0 or udpin:0.0.0.0:14550)',
    )
    ap.add_argument('--mavlink-baud', type=int, help='serial baud rate of --mavlink')
    ap.add_argument('--out', help='record the graph outputs (and camera_info, IMU) into this bag directory')
    ap.add_argument('--record-inputs', action='store_true', help='with --out: record the camera images too')
    ap.add_argument(
        '--foxglove',
        nargs='?',
        const=8765,
        type=int,
        metavar='PORT',
        help='serve the graph over a Foxglove WebSocket (default port 8765)',
    )
    ap.add_argument('--duration', type=float, help='stop after this many seconds of input')
    ap.add_argument('--drain', type=float, default=1.0, help='seconds to wait for outputs after a video ends')
    ap.add_argument('--graph', type=Path, help='graph YAML (default: wave_perception config/graph.yaml)')
    ap.add_argument('--settle', type=float, default=1.5, help='seconds between starting the nodes and the source')
    return ap


def source_parameters(args: argparse.Namespace) -> dict[str, object]:
    """The stereo_source node's parameters for the parsed command line (ValueError for bad combinations)."""
    if args.right and not args.left:
        raise ValueError('--right needs --left (the left camera of the pair)')
    if args.video_right and not args.video:
        raise ValueError('--video-right needs --video (the left video)')
    if args.left and not args.right:
        raise ValueError('--left needs --right (or use --sbs for one side-by-side camera)')
    for name in ('width', 'height', 'fps'):
        if getattr(args, name) < 0:
            raise ValueError(f'--{name} must be >= 0, got {getattr(args, name)}')
    if args.duration is not None and not args.duration > 0:
        raise ValueError(f'--duration must be > 0, got {args.duration}')
    if args.sbs:
        params: dict[str, object] = {'mode': 'v4l2_sbs', 'left': _check_device(args.sbs, '--sbs')}
    elif args.left:
        params = {
            'mode': 'v4l2_pair',
            'left': _check_device(args.left, '--left'),
            'right': _check_device(args.right, '--right'),
        }
    elif args.video:
        params = {
            'mode': 'video_pair' if args.video_right else 'video_sbs',
            'left': os.path.abspath(_check_file(args.video, '--video')),
        }
        if args.video_right:
            params['right'] = os.path.abspath(_check_file(args.video_right, '--video-right'))
    else:
        params = {'mode': 'test_pattern'}
    params.update(
        width=int(args.width),
        height=int(args.height),
        fps=float(args.fps),
        encoding=args.encoding,
        loop=bool(args.loop),
        realtime=not args.as_fast_as_possible,
    )
    if args.fourcc:
        params['fourcc'] = args.fourcc
    cal = {'left': args.left_calibration, 'right': args.right_calibration}
    if args.calibration:
        if not os.path.isdir(args.calibration):
            raise ValueError(
                f'--calibration {args.calibration}: not a folder (it should hold left.yaml and right.yaml)'
            )
        for side in cal:
            cal[side] = cal[side] or os.path.join(args.calibration, f'{side}.yaml')
    for side, path in cal.items():
        if path:
            read_calibration(path, side)  # missing or malformed: stop before anything starts
            params[f'{side}_calibration'] = os.path.abspath(path)
    return params


def source_argv(params: dict[str, object]) -> list[str]:
    """Command line of the stereo_source node (its console script if installed, else ``python -m``)."""
    spec = NodeSpec(name='stereo_source', package='wave_perception', executable='stereo_source', parameters=params)
    try:
        head = [str(package_executable(spec.package, spec.executable))]
    except ValueError:
        head = [sys.executable, '-m', 'wave_perception.stereo.stereo_source_node']
    return [*head, *ros_args(spec)]


def mavlink_spec(connection: str, baud: int | None = None) -> NodeSpec:
    """The MAVLink IMU node (publishes /imu/data) as one more node of the graph."""
    parameters: dict[str, object] = {'connection': connection}
    if baud:
        parameters['baud'] = int(baud)
    return NodeSpec(
        name='mavlink_imu',
        package='horizon_imu',
        executable='mavlink_imu',
        parameters=parameters,
        outputs=['/imu/data'],
    )


def _bag_counts(output: Path) -> dict[str, int]:
    from wave_perception.bag.bagio import BagError, bag_topics, open_bag

    if not output.exists():
        return {}
    try:
        reader = open_bag(output)
        counts = {name: t.count for name, t in bag_topics(reader).items()}
        reader.close()
    except BagError:
        return {}
    return counts


def run_live(
    source_params: dict[str, object],
    *,
    graph: list[NodeSpec],
    output: Path | None,
    log_dir: Path,
    record_inputs: bool = False,
    duration_s: float | None = None,
    drain_s: float = 1.0,
    settle_s: float = 1.5,
    wait_s: float = 15.0,
    restart_limit: int = 3,
    progress: bool = True,
) -> RunResult:
    """Start ``graph`` and the stereo source (and the recorder into ``output``); blocking until the end."""
    log_dir.mkdir(parents=True, exist_ok=True)
    nodes = [
        ManagedProcess(
            spec.name,
            [str(package_executable(spec.package, spec.executable)), *ros_args(spec)],
            restart_limit=restart_limit,
            log_dir=log_dir,
        )
        for spec in graph
    ]
    recorder = None
    if output is not None:
        exclude = ['/clock'] + ([] if record_inputs else list(IMAGE_TOPICS))
        recorder = ManagedProcess(
            'bag_recorder',
            [
                sys.executable,
                '-m',
                'wave_perception.bag.bag_recorder_node',
                '--ros-args',
                '-p',
                f'output:={output}',
                '-p',
                f'exclude:={yaml_list(exclude)}',
            ],
            log_dir=log_dir,
        )
    if recorder is not None:
        # like the bag player: the first frames wait until the recorder listens to every node's outputs
        # (it subscribes to a topic only once its node publishes it, so the nodes are up too)
        outputs = sorted({t for spec in graph for t in spec.outputs})
        source_params = {**source_params, 'wait_for_subscribers': float(wait_s), 'wait_topics': outputs or ['']}
    source = ManagedProcess('stereo_source', source_argv(source_params), restart_limit=SOURCE_RESTARTS, log_dir=log_dir)
    everything = [*nodes, *([recorder] if recorder else []), source]
    source_log = log_dir / 'stereo_source.log'

    stopping = {'flag': False}

    def on_signal(signum, frame):  # noqa: ARG001
        stopping['flag'] = True

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    source_code = None
    error = None
    try:
        for n in nodes:
            n.start()
        if recorder:
            recorder.start()
        deadline = time.monotonic() + settle_s
        while time.monotonic() < deadline and not stopping['flag']:
            time.sleep(0.05)
        if not stopping['flag']:
            source.start()
        t0 = time.monotonic()
        last_report, last_line = t0, ''
        while not stopping['flag']:
            now = time.monotonic()
            if duration_s is not None and now - t0 >= duration_s:
                break
            code = source.poll()
            if code == 0:
                source_code = 0  # the video ended: let the graph finish its last frames
                drain_end = time.monotonic() + drain_s
                while time.monotonic() < drain_end and not stopping['flag']:
                    time.sleep(0.05)
                break
            if code == 2:
                source_code = 2
                error = f'the stereo source stopped: {last_log_line(source_log)}'
                break
            if code is not None:
                restart_node(source)
                if getattr(source, '_given_up', False):
                    error = f'the stereo source keeps failing: {last_log_line(source_log)}'
                    break
            for n in nodes:
                if n.poll() is not None:
                    restart_node(n)
            if recorder and recorder.poll() is not None:
                error = f'the recorder died: {last_log_line(log_dir / "bag_recorder.log")}'
                break
            if progress and now - last_report >= STATUS_PERIOD_S:
                last_report = now
                line = last_log_line(source_log)
                print(f'wave live: {now - t0:.0f} s' + (f' | {line}' if line != last_line else ''), file=sys.stderr)
                last_line = line
            time.sleep(0.05)
    finally:
        stop_all(everything)
        for s, handler in previous.items():
            signal.signal(s, handler)
    if error:
        raise ValueError(f'{error} (logs: {log_dir})')
    counts = _bag_counts(output) if output is not None else {}
    restarts = {p.name: p.restarts for p in [*nodes, source]}
    return RunResult(output or log_dir, counts, source_code or 0, restarts)


def default_log_dir(output: Path | None) -> Path:
    if output is not None:
        return output.parent / f'{output.name}_logs'
    root = Path(os.environ.get('WAVE_ROOT', '.')) / 'out' / 'live'
    return root / f'{dt.datetime.now().strftime("%Y%m%d-%H%M%S")}_logs'


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    params = source_parameters(args)
    output = Path(args.out) if args.out else None
    if output is not None and output.exists():
        raise ValueError(f'{output}: exists already, not overwriting')
    graph = load_graph(args.graph)
    if args.mavlink:
        graph.append(mavlink_spec(args.mavlink, args.mavlink_baud))
    if args.foxglove is not None:
        graph.append(foxglove_spec(args.foxglove))
        print(
            f'wave live: Foxglove WebSocket on port {args.foxglove} (open ws://<this host>:{args.foxglove})',
            file=sys.stderr,
        )
    if 'left_calibration' not in params or 'right_calibration' not in params:
        print(
            'wave live: warning: no calibration for both cameras (--calibration DIR): the stereo and wave '
            'nodes will drop every frame as uncalibrated',
            file=sys.stderr,
        )
    log_dir = default_log_dir(output)
    print(f'wave live: {params["mode"]}; node logs in {log_dir}; Ctrl-C to stop', file=sys.stderr)
    result = run_live(
        params,
        graph=graph,
        output=output,
        log_dir=log_dir,
        record_inputs=args.record_inputs,
        duration_s=args.duration,
        drain_s=args.drain,
        settle_s=args.settle,
    )
    if output is not None:
        print_counts(result)
    else:
        for name, n in result.restarts.items():
            if n:
                print(f'  node {name} was restarted {n} time(s)')
    return 0
