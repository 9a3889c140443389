"""``./wave run``: start the graph's nodes, replay a bag into it, record what it publishes.

In a pip environment there is no ``ros2 launch``, so this runner starts every node of
``config/graph.yaml`` as its own process (the same executables and parameter files the
launch file uses on a full ROS install), then the recorder, then the player. The replay is
lossless: the player publishes every topic reliable, and the nodes' inputs and node-to-node
topics are reliable with deep queues (``input_queue_depth``), so that a node which falls behind
on a loaded machine works through its backlog instead of dropping frames (``--realtime`` keeps
the live QoS). When the bag has been played it waits at least ``--drain`` seconds and then
until the nodes are idle, stops everything with SIGINT (SIGKILL after a grace period) and
prints what was recorded. A node that dies is restarted up to ``restart_limit`` times, with a
log line each time. Children die with the runner (PR_SET_PDEATHSIG), so no process is left
behind. Why the replay is lossless, and how the drain decides: docs/operator.md.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from wave_perception.bag.bagio import BagError, bag_topics, open_bag
from wave_perception.ros.launch import ManagedProcess, package_executable, package_share, stop_all
from wave_perception.ros.qos import INPUT_QUEUE_DEPTH, INPUT_RELIABLE

#: the queues of a replay: at least this deep, and as deep as the bag's longest image topic (the
#: whole bag can wait in a queue) up to REPLAY_INPUT_QUEUE_MAX (60 s at 10 Hz; the player holds
#: that many frames per image topic)
REPLAY_INPUT_QUEUE_DEPTH = 100
REPLAY_INPUT_QUEUE_MAX = 600
#: s a frame waits for its horizon in a replay (wave_lines' horizon_wait)
REPLAY_HORIZON_WAIT_S = 5.0
#: the graph's nodes and the recorder together below this many cores: idle (timers and discovery only)
IDLE_CORES = 0.1
#: simulator truth recorded with the outputs of a run (the truth images are left in the input bag)
SMALL_TRUTH_TOPICS = (
    '/truth/waves',
    '/truth/bow',
    '/truth/horizon',
    '/truth/attitude',
    '/truth/camera_imu',
    '/truth/markers',
    '/truth/probe',
)


@dataclass
class NodeSpec:
    """One node of the graph, as config/graph.yaml lists it."""

    name: str
    package: str
    executable: str
    params_files: list[str] = field(default_factory=list)  # relative to the package's share dir
    parameters: dict[str, object] = field(default_factory=dict)
    remappings: dict[str, str] = field(default_factory=dict)
    outputs: list[str] = field(default_factory=list)  # topics it publishes (for recording)
    drain: bool = True  # a replay waits for this node to be idle before it stops (False: a viewer)


def load_graph(path: Path | None = None) -> list[NodeSpec]:
    """The nodes of the graph from a graph YAML (default: wave_perception's config/graph.yaml)."""
    path = path or package_share('wave_perception') / 'config' / 'graph.yaml'
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f'{path}: cannot read graph: {exc}') from None
    nodes = []
    for entry in data.get('nodes') or []:
        try:
            nodes.append(NodeSpec(**entry))
        except TypeError as exc:
            raise ValueError(f'{path}: bad node entry {entry}: {exc}') from None
    return nodes


def ros_args(spec: NodeSpec, extra_parameters: dict[str, object] | None = None) -> list[str]:
    """The ``--ros-args`` part of a node's command line."""
    args = ['--ros-args', '-r', f'__node:={spec.name}']
    share = package_share(spec.package)
    for rel in spec.params_files:
        args += ['--params-file', str(share / rel)]
    for key, value in {**spec.parameters, **(extra_parameters or {})}.items():
        args += ['-p', f'{key}:={yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()}']
    for src, dst in spec.remappings.items():
        args += ['-r', f'{src}:={dst}']
    return args


@dataclass
class RunResult:
    """What a run produced."""

    output: Path
    counts: dict[str, int]
    player_code: int
    restarts: dict[str, int]
    drained: bool = True  # False: stopped at drain_max_s with the graph still busy (outputs cut short)


def foxglove_spec(port: int, host: str = '0.0.0.0') -> NodeSpec:
    """The Foxglove bridge as one more node of the graph."""
    return NodeSpec(
        name='foxglove_bridge',
        package='wave_perception',
        executable='foxglove_bridge',
        parameters={'port': int(port), 'host': host},
        drain=False,
    )


def run_graph(
    bag: str,
    output: Path,
    *,
    graph: list[NodeSpec],
    rate: float = 1.0,
    record_inputs: bool = False,
    drain_s: float = 1.0,
    restart_limit: int = 3,
    settle_s: float = 1.0,
    log_dir: Path | None = None,
    progress: bool = True,
    node_parameters: dict[str, object] | None = None,
    loop_for_s: float | None = None,
    keep_inputs: Sequence[str] = (),
    monitor=None,
    input_queue_depth: int | None = REPLAY_INPUT_QUEUE_DEPTH,
    drain_max_s: float | None = None,
) -> RunResult:
    """Start ``graph``, replay ``bag`` into it, record the outputs into ``output``; blocking.

    loop_for_s: replay the bag in a loop for this long (a soak run) instead of once.
    keep_inputs: input topics recorded as well (small ones, e.g. a camera_info for latency).
    monitor: called as monitor(elapsed_s, {node name: pid}) about every 50 ms while playing.
    input_queue_depth: a lossless replay (see ros.qos.sensor_input_qos and stage_qos): the player
        publishes every topic reliable, and the nodes' inputs and node-to-node topics are reliable
        with a queue this deep or as deep as the bag's longest image topic (at most
        REPLAY_INPUT_QUEUE_MAX), so that a node that falls behind catches up instead of losing
        frames. None keeps the live QoS (best effort, keep last 5: a busy node drops the older
        frames, as on the boat).
    drain_s, drain_max_s: after the bag, wait at least ``drain_s``, then until the nodes are idle
        (their backlog worked through), at most ``drain_max_s`` in all (default: 60 s or twice the
        bag's play time, whichever is longer: a loaded machine works a long bag's backlog through
        for minutes). A run stopped at that limit says so on stderr and in ``RunResult.drained``.
    """
    reader = open_bag(bag)
    topics_info = bag_topics(reader)
    input_topics = set(topics_info)
    duration_s = (reader.end_time - reader.start_time) / 1e9 if reader.message_count else 0.0
    reader.close()
    python = sys.executable
    log_dir = log_dir or output.parent / f'{output.name}_logs'
    log_dir.mkdir(parents=True, exist_ok=True)

    lossless = input_queue_depth is not None
    if lossless:
        frames = max((t.count for t in topics_info.values() if t.msgtype == 'sensor_msgs/msg/Image'), default=0)
        input_queue_depth = max(int(input_queue_depth), min(frames, REPLAY_INPUT_QUEUE_MAX))
        node_parameters = {**replay_parameters(graph, int(input_queue_depth)), **(node_parameters or {})}
    nodes = [
        ManagedProcess(
            spec.name,
            [str(package_executable(spec.package, spec.executable)), *ros_args(spec, node_parameters)],
            restart_limit=restart_limit,
            log_dir=log_dir,
        )
        for spec in graph
    ]
    # the graph's outputs, plus the small truth topics an evaluation compares them with
    exclude = (
        [] if record_inputs else sorted(t for t in input_topics if t not in SMALL_TRUTH_TOPICS and t not in keep_inputs)
    )
    recorder = ManagedProcess(
        'bag_recorder',
        [
            python,
            '-m',
            'wave_perception.bag.bag_recorder_node',
            '--ros-args',
            '-p',
            f'output:={output}',
            '-p',
            f'exclude:={yaml_list(exclude + ["/clock"])}',
            '-p',
            f'depth:={max(100, int(input_queue_depth or 0))}',
        ],
        log_dir=log_dir,
    )
    outputs = sorted({t for spec in graph for t in spec.outputs})
    player = ManagedProcess(
        'bag_player',
        [
            python,
            '-m',
            'wave_perception.bag.bag_player_node',
            '--ros-args',
            '-p',
            f'bag:={bag}',
            '-p',
            f'rate:={float(rate)}',
            '-p',
            'wait_for_subscribers:=10.0',
            '-p',
            f'loop:={"true" if loop_for_s else "false"}',
            '-p',
            f'restamp_loops:={"true" if loop_for_s else "false"}',
            '-p',
            f'wait_topics:={yaml_list(outputs)}',
            '-p',
            f'reliable_depth:={int(input_queue_depth) if lossless else 0}',
        ],
        log_dir=log_dir,
    )
    everything = [*nodes, recorder, player]

    stopping = {'flag': False}

    def on_signal(signum, frame):  # noqa: ARG001
        stopping['flag'] = True

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        for n in nodes:
            n.start()
        recorder.start()
        settle_end = time.monotonic() + settle_s
        while time.monotonic() < settle_end and not stopping['flag']:
            time.sleep(0.05)
        if not stopping['flag']:
            player.start()
        t0 = time.monotonic()
        last_report = 0.0
        while not stopping['flag']:
            code = player.poll()
            if code is not None:
                break
            for n in nodes:
                if n.poll() is not None:
                    restart_node(n)
            if recorder.poll() is not None:
                raise RuntimeError(f'the recorder died (log: {log_dir / "bag_recorder.log"})')
            elapsed = time.monotonic() - t0
            if monitor is not None:
                monitor(elapsed, {n.name: n.proc.pid for n in nodes if n.proc is not None and n.poll() is None})
            if loop_for_s is not None and elapsed >= loop_for_s:
                break
            if progress and elapsed - last_report >= 2.0 and duration_s > 0 and loop_for_s is None:
                last_report = elapsed
                done = min(1.0, elapsed * rate / duration_s)
                print(f'wave run: {done:4.0%} of {duration_s:.1f} s of bag played', file=sys.stderr)
            time.sleep(0.05)
        player_code = player.poll() if loop_for_s is None else 0
        drained = True
        if not stopping['flag']:
            working = [n for n, spec in zip(nodes, graph) if spec.drain]
            limit = max(drain_max_s if drain_max_s is not None else max(60.0, 2.0 * duration_s / rate), drain_s)
            waited = drain_until_idle([*working, recorder], drain_s, limit, stopping)
            if waited >= limit and not stopping['flag']:
                drained = False
                print(
                    f'wave run: the graph was still busy {limit:.1f} s after the bag ended and was stopped: '
                    'its outputs lack the frames it had not worked through',
                    file=sys.stderr,
                )
    finally:
        stop_all(everything)
        for s, handler in previous.items():
            signal.signal(s, handler)
    if stopping['flag']:
        raise KeyboardInterrupt  # Ctrl-C: everything is down; the caller stops too
    if player_code not in (0, None):
        raise ValueError(f'the player failed: {last_log_line(log_dir / "bag_player.log")}')
    counts: dict[str, int] = {}
    if output.exists():
        try:
            out_reader = open_bag(output)
            counts = {name: t.count for name, t in bag_topics(out_reader).items()}
            out_reader.close()
        except BagError:
            counts = {}
    return RunResult(output, counts, player_code or 0, {n.name: n.restarts for n in nodes}, drained)


def replay_parameters(graph: Sequence[NodeSpec], depth: int) -> dict[str, object]:
    """The parameters a lossless replay gives every node of ``graph`` (nodes that do not declare
    one ignore it): reliable inputs ``depth`` deep, frames that wait for their horizon as long as
    a backlog may hold it back, and no tracks predicted between frames (the wall clock of a
    replay that works through a backlog says nothing of the time between two frames)."""
    params = {
        INPUT_QUEUE_DEPTH: int(depth),
        INPUT_RELIABLE: True,
        'horizon_wait': REPLAY_HORIZON_WAIT_S,
        'expect_horizon': any('/horizon' in spec.outputs for spec in graph),
    }
    if any(spec.executable == 'wave_tracker' for spec in graph):
        params['min_publish_rate_hz'] = 0.0
    return params


def busy_seconds(pid: int) -> float:
    """Time a process has spent running or waiting to run, s, summed over its threads (0 if it
    is gone): a node starved of CPU on a loaded machine still counts as busy."""
    total_ns, read = 0, 0
    try:
        tasks = list(Path(f'/proc/{pid}/task').iterdir())
    except OSError:
        return 0.0
    for task in tasks:
        try:
            run_ns, wait_ns = (int(x) for x in (task / 'schedstat').read_text().split()[:2])
        except (OSError, ValueError):
            continue  # a thread that just ended
        total_ns += run_ns + wait_ns
        read += 1
    if not read and Path(f'/proc/{pid}').exists():
        return cpu_seconds(pid)  # a kernel without schedstats: CPU time alone
    return total_ns / 1e9


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far, s (0 if it is gone)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return 0.0


def drain_until_idle(
    nodes: Sequence[ManagedProcess],
    min_s: float,
    max_s: float,
    stopping: dict,
    window_s: float = 0.5,
    idle_cores: float = IDLE_CORES,
) -> float:
    """Wait at least ``min_s``, then until the nodes together run (or wait to run) less than
    ``idle_cores`` of a core over ``window_s`` (no backlog left), at most ``max_s``; returns the
    time waited, s."""
    t0 = time.monotonic()

    def graph_cpu() -> float:
        return sum(busy_seconds(n.proc.pid) for n in nodes if n.proc is not None and n.poll() is None)

    before, t_before = graph_cpu(), time.monotonic()
    while not stopping['flag']:
        time.sleep(0.05)
        now = time.monotonic()
        if now - t0 >= max_s:
            break
        if now - t_before >= window_s:
            used = graph_cpu()
            busy = (used - before) / (now - t_before)
            if now - t0 >= min_s and busy < idle_cores:
                break
            before, t_before = used, now
    return time.monotonic() - t0


def restart_node(proc: ManagedProcess) -> None:
    code = proc.poll()
    if proc.restarts >= proc.restart_limit:
        if not getattr(proc, '_given_up', False):
            print(
                f'wave run: node {proc.name} exited with {code}; restart limit '
                f'{proc.restart_limit} reached, leaving it down',
                file=sys.stderr,
            )
            proc._given_up = True  # type: ignore[attr-defined]
        return
    proc.restarts += 1
    print(
        f'wave run: node {proc.name} exited with {code}; restarting ({proc.restarts}/{proc.restart_limit})',
        file=sys.stderr,
    )
    proc.start()


def yaml_list(items: list[str]) -> str:
    return '[' + ', '.join(f"'{i}'" for i in items) + ']' if items else "['']"


def last_log_line(path: Path) -> str:
    try:
        lines = [ln for ln in path.read_text(errors='replace').splitlines() if ln.strip()]
    except OSError:
        return 'no log'
    return lines[-1] if lines else 'no output'


def default_output(bag: str, root: Path | None = None) -> Path:
    root = root or Path(os.environ.get('WAVE_ROOT', '.')) / 'out' / 'run'
    stem = Path(bag).name.removesuffix('.mcap')
    return root / f'{stem}_{dt.datetime.now().strftime("%Y%m%d-%H%M%S")}'


def print_counts(result: RunResult) -> None:
    print(f'recorded {sum(result.counts.values())} messages into {result.output}')
    for topic, count in sorted(result.counts.items()):
        print(f'  {topic:<40} {count:>7}')
    for name, n in result.restarts.items():
        if n:
            print(f'  node {name} was restarted {n} time(s)')


def run_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog='wave run',
        description='Start the graph, replay a bag into it and '
        'record what the graph publishes; stops when the bag ends.',
    )
    parser.add_argument('--bag', required=True, help='input bag (MCAP/sqlite3 file or rosbag2 directory)')
    parser.add_argument('--out', help='output bag directory (default out/run/<bag>_<time>)')
    parser.add_argument('--rate', type=float, default=1.0, help='playback speed factor')
    parser.add_argument('--graph', type=Path, help='graph YAML (default: wave_perception config/graph.yaml)')
    parser.add_argument('--record-inputs', action='store_true', help='record the replayed input topics too')
    parser.add_argument(
        '--drain',
        type=float,
        default=1.0,
        help='seconds to wait at least after the bag, before waiting until the nodes are idle '
        '(at most 60 s or twice the play time)',
    )
    parser.add_argument(
        '--realtime',
        action='store_true',
        help="keep the nodes' live input queues: a node that falls behind drops frames, as on "
        'the boat (default: deep queues, no frame lost on a slow machine)',
    )
    parser.add_argument(
        '--foxglove',
        nargs='?',
        const=8765,
        type=int,
        metavar='PORT',
        help='also serve the graph live over a Foxglove WebSocket (default port 8765)',
    )
    args = parser.parse_args(argv)
    if not args.rate > 0:
        raise ValueError(f'--rate must be > 0, got {args.rate}')
    output = Path(args.out) if args.out else default_output(args.bag)
    if output.exists():
        raise ValueError(f'{output}: exists already, not overwriting')
    graph = load_graph(args.graph)
    if args.foxglove is not None:
        graph.append(foxglove_spec(args.foxglove))
        print(
            f'wave run: Foxglove WebSocket on port {args.foxglove} (open ws://<this host>:{args.foxglove})',
            file=sys.stderr,
        )
    result = run_graph(
        args.bag,
        output,
        graph=graph,
        rate=args.rate,
        record_inputs=args.record_inputs,
        drain_s=args.drain,
        input_queue_depth=None if args.realtime else REPLAY_INPUT_QUEUE_DEPTH,
    )
    print_counts(result)
    return 0
