"""ROS glue shared by the nodes: message-type lookup, QoS conversion, the Jazzy main() shape.

This is adapter code and imports rclpy; algorithm modules must not import it.
"""
from __future__ import annotations

import importlib
import sys
from collections import deque
from collections.abc import Callable, Sequence

import rclpy
from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rcl_interfaces.msg import ParameterDescriptor
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from wave_perception.stamp_sync import StampSynchronizer


def stamp_ns(stamp) -> int:
    """A builtin_interfaces/Time (e.g. ``header.stamp``) as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def time_from_ns(ns: int) -> Time:
    """A builtin_interfaces/Time of ``ns`` integer nanoseconds."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


class UnknownMessageType(ValueError):
    """A message type that is not importable in this ROS environment."""


def import_message_type(msgtype: str) -> type:
    """The Python class of ``pkg/msg/Type`` (or ``pkg/Type``); UnknownMessageType if absent."""
    parts = msgtype.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        pkg, name = parts[0], parts[2]
    elif len(parts) == 2:
        pkg, name = parts
    else:
        raise UnknownMessageType(f'malformed message type name {msgtype!r}')
    try:
        module = importlib.import_module(f'{pkg}.msg')
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise UnknownMessageType(
            f'message type {msgtype} is not defined in this ROS environment '
            f'(build or source the package {pkg})') from None


_REL = {QosReliability.RELIABLE: ReliabilityPolicy.RELIABLE,
        QosReliability.BEST_EFFORT: ReliabilityPolicy.BEST_EFFORT}
_DUR = {QosDurability.TRANSIENT_LOCAL: DurabilityPolicy.TRANSIENT_LOCAL,
        QosDurability.VOLATILE: DurabilityPolicy.VOLATILE}
_HIST = {QosHistory.KEEP_ALL: HistoryPolicy.KEEP_ALL, QosHistory.KEEP_LAST: HistoryPolicy.KEEP_LAST}
_LIVE = {QosLiveliness.MANUAL_BY_TOPIC: LivelinessPolicy.MANUAL_BY_TOPIC,
         QosLiveliness.AUTOMATIC: LivelinessPolicy.AUTOMATIC}

#: rmw's "infinite" duration as stored in bags; rclpy wants a zero Duration for it.
_INFINITE_SEC = 0x7FFFFFFF


def _duration(t: QosTime) -> Duration:
    if t.sec >= _INFINITE_SEC or (t.sec == 0 and t.nsec == 0):
        return Duration()
    return Duration(seconds=t.sec, nanoseconds=t.nsec)


def qos_from_bag(profiles: Sequence[Qos], default_depth: int = 10) -> QoSProfile:
    """The publisher QoS for a recorded topic, as rosbag2's player chooses it.

    All offered profiles reliable -> reliable, else best effort; all transient-local ->
    transient-local, else volatile. Depth is the largest recorded (at least ``default_depth``).
    No recorded profile: reliable, volatile, keep last ``default_depth``.
    """
    if not profiles:
        return QoSProfile(depth=default_depth, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    reliable = all(p.reliability == QosReliability.RELIABLE for p in profiles)
    latched = all(p.durability == QosDurability.TRANSIENT_LOCAL for p in profiles)
    depth = max([default_depth] + [p.depth for p in profiles])
    first = profiles[0]
    profile = QoSProfile(
        depth=depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
    profile.deadline = _duration(first.deadline)
    profile.lifespan = _duration(first.lifespan)
    profile.liveliness = _LIVE.get(first.liveliness, LivelinessPolicy.AUTOMATIC)
    profile.liveliness_lease_duration = _duration(first.liveliness_lease_duration)
    return profile


def _bag_time(d: Duration) -> QosTime:
    ns = d.nanoseconds
    if ns == 0:
        return QosTime(_INFINITE_SEC, 0xFFFFFFFF)
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def qos_to_bag(profile: QoSProfile) -> Qos:
    """A live endpoint's QoS in the form rosbag2 stores as offered_qos_profiles."""
    rel = {v: k for k, v in _REL.items()}.get(profile.reliability, QosReliability.RELIABLE)
    dur = {v: k for k, v in _DUR.items()}.get(profile.durability, QosDurability.VOLATILE)
    hist = {v: k for k, v in _HIST.items()}.get(profile.history, QosHistory.KEEP_LAST)
    live = {v: k for k, v in _LIVE.items()}.get(profile.liveliness, QosLiveliness.AUTOMATIC)
    return Qos(hist, profile.depth, rel, dur, _bag_time(profile.deadline), _bag_time(profile.lifespan),
               live, _bag_time(profile.liveliness_lease_duration), False)


def subscription_qos_for(publisher_profiles: Sequence[QoSProfile], depth: int = 100) -> QoSProfile:
    """A subscription QoS compatible with every given publisher (for recording)."""
    reliable = bool(publisher_profiles) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in publisher_profiles)
    latched = bool(publisher_profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publisher_profiles)
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


#: the parameters that set a node's sensor-input QoS (see sensor_input_qos)
INPUT_QUEUE_DEPTH = 'input_queue_depth'
INPUT_RELIABLE = 'input_reliable'


def sensor_input_qos(node: Node) -> QoSProfile:
    """The QoS of a node's sensor subscriptions, from two parameters it declares here.

    Live (the defaults): rclpy's sensor-data profile, best effort, volatile, keep last 5: a node
    that falls behind goes on with the newest frames, and any camera driver's publisher matches.
    A bag replay (``./wave run``) sets ``input_reliable`` and a deep ``input_queue_depth``, and
    its player publishes reliable: a node that stalls for a moment (a loaded machine) works
    through the backlog instead of losing frames, so a replay gives the same outputs on a slow
    machine as on a fast one. (Best effort with a deep queue is not enough: under load, Fast DDS
    lost bursts of 3-8 frames of 1.5 MB before they reached the queue.)
    """
    depth = input_queue_depth(node)
    reliable = node.declare_parameter(INPUT_RELIABLE, False, ParameterDescriptor(
        description='subscribe to the sensor topics reliable (a lossless bag replay; a live best-effort '
                    'camera driver would not match)')).value
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def input_queue_depth(node: Node) -> int:
    """The node's ``input_queue_depth`` parameter (declared on first use, default 5)."""
    if not node.has_parameter(INPUT_QUEUE_DEPTH):
        node.declare_parameter(INPUT_QUEUE_DEPTH, qos_profile_sensor_data.depth, ParameterDescriptor(
            description='messages kept per input while the node is busy (5 live; a bag replay sets more, '
                        'so that no frame is lost)'))
    depth = node.get_parameter(INPUT_QUEUE_DEPTH).value
    if not isinstance(depth, int) or depth < 1:
        raise ValueError(f'{INPUT_QUEUE_DEPTH} must be an integer >= 1, got {depth!r}')
    return depth


def input_synchronizer(node: Node, tolerance_ns: int = 0, live_queue: int = 5) -> StampSynchronizer:
    """A left/right StampSynchronizer that holds as many unmatched items as the node's input
    queue (and their stamps for 0.1 s each, at least 1 s): in a replay one input can stall for
    seconds while a reliable reader waits for a repaired sample, and the other must wait with it."""
    depth = input_queue_depth(node)
    return StampSynchronizer(tolerance_ns=int(tolerance_ns), queue_size=max(int(live_queue), depth),
                             timeout_ns=max(1_000_000_000, depth * 100_000_000, int(tolerance_ns)))


def add_to_pair(sync: StampSynchronizer, drops: InputDrops, topic: str, side: str, stamp: int, item):
    """``sync.add_left``/``add_right``; an item the synchronizer dropped on the way (its queue
    overflowed, or it waited longer than the timeout for its partner) is counted on ``topic``."""
    before = sync.stats.dropped
    pair = sync.add_left(stamp, item) if side == 'left' else sync.add_right(stamp, item)
    lost = sync.stats.dropped - before
    for _ in range(lost):
        drops.drop(topic, 'left or right image without its partner (queue overflow or timeout)')
    return pair


def stage_qos(node: Node, live_depth: int) -> QoSProfile:
    """Reliable, volatile, keep last ``live_depth`` or the node's ``input_queue_depth`` if deeper:
    the QoS of the graph's node-to-node topics (disparity, horizon, lines, tracks), on both ends,
    so that a replay's backlog is not overwritten between two nodes either."""
    return QoSProfile(depth=max(int(live_depth), input_queue_depth(node)), history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def run_node(make_node: Callable[[], Node], args: Sequence[str] | None = None,
             run: Callable[[Node], None] | None = None, prog: str = '',
             reraise: bool = False) -> int:
    """Init rclpy, build the node, ``run(node)`` (default: spin) until done, Ctrl-C or shutdown.

    The Jazzy main() shape: KeyboardInterrupt and ExternalShutdownException end the run
    quietly; the node's ``close()`` (if any), ``destroy_node()`` and ``rclpy.try_shutdown()``
    always run. A ValueError while building or running (bad parameters, unusable input files)
    is printed as one line and gives exit code 2; ``SystemExit(code)`` from a callback ends the
    run with that code. With ``reraise`` the ValueError propagates (after the clean-up) to a
    caller that reports errors itself, such as the ``./wave`` command line.
    """
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = make_node()
        (run or rclpy.spin)(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as stop:
        code = int(stop.code or 0)
    except ValueError as exc:
        if reraise:
            raise
        print(f"{prog or 'wave'}: error: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


class InputDrops:
    """Counts dropped inputs per (topic, reason) and logs a throttled one-line warning.

    Nodes call ``drop(topic, reason)`` for every input they cannot use, then carry on.
    """

    def __init__(self, node: Node, throttle_s: float = 5.0) -> None:
        self._node = node
        self._throttle_s = throttle_s
        self.counts: dict[tuple[str, str], int] = {}

    def drop(self, topic: str, reason: str) -> None:
        key = (topic, reason)
        self.counts[key] = self.counts.get(key, 0) + 1
        # rclpy throttles per call site: a storm of drops gives one line per throttle period
        self._node.get_logger().warning(
            f'dropped input on {topic}: {reason} ({self.counts[key]} so far)',
            throttle_duration_sec=self._throttle_s)

    @property
    def total(self) -> int:
        return sum(self.counts.values())


class AwaitingInfo:
    """Frames that came before the camera_info they need: the newest ``maxlen`` wait, in order."""

    def __init__(self, maxlen: int = 1) -> None:
        self._items: deque = deque(maxlen=maxlen)

    def __bool__(self) -> bool:
        return bool(self._items)

    def hold(self, item) -> bool:
        """Keep ``item``; True if that pushed an older one out (the caller counts it dropped)."""
        full = len(self._items) == self._items.maxlen
        self._items.append(item)
        return full

    def release(self) -> list:
        """The held frames, oldest first; none are held afterwards."""
        out = list(self._items)
        self._items.clear()
        return out


def field_comments(cls: type) -> dict[str, str]:
    """The trailing ``# comment`` of each field of a dataclass, from its source.

    Algorithm modules document each parameter (with its unit) right on its field; nodes
    declare those fields as ROS parameters with these texts as descriptions, so the two
    never drift apart.
    """
    import inspect
    import re

    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    out = {}
    for line in source.splitlines():
        m = re.match(r'\s+(\w+)\s*:[^#]*#\s*(.+)$', line)
        if m:
            out.setdefault(m.group(1), m.group(2).strip())
    return out


def declare_parameters_from(node: Node, defaults: object, descriptions: dict[str, str] | None = None,
                            prefix: str = '', exclude: Sequence[str] = ()) -> dict[str, object]:
    """Declare one parameter per dataclass field of ``defaults`` (less ``exclude``); name -> value.

    Descriptions come from ``descriptions`` or else from the field's comment in the dataclass
    (:func:`field_comments`); a field with neither is an error, so no parameter goes
    undocumented.
    """
    import dataclasses

    from rcl_interfaces.msg import ParameterDescriptor

    texts = {**field_comments(type(defaults)), **(descriptions or {})}
    values = {}
    for f in dataclasses.fields(defaults):
        if f.name in exclude:
            continue
        if f.name not in texts:
            raise ValueError(f'parameter {prefix}{f.name} has no description')
        default = getattr(defaults, f.name)
        # a tuple is a number array: dynamic typing lets YAML write [3, 9] as well as [3.0, 9.0]
        param = node.declare_parameter(prefix + f.name, default,
                                       ParameterDescriptor(description=texts[f.name],
                                                           dynamic_typing=isinstance(default, tuple)))
        if isinstance(default, tuple):
            try:
                values[f.name] = tuple(float(v) for v in param.value)
            except (TypeError, ValueError):
                raise ValueError(f'parameter {prefix}{f.name}: expected numbers, got {param.value!r}') from None
        elif isinstance(default, (int, float)) and not isinstance(default, bool):
            values[f.name] = type(default)(param.value)
        else:
            values[f.name] = param.value
    return values


class TopicDiscovery:
    """Finds topics as their publishers appear, for nodes that take "every topic" (recorder, bridge).

    ``on_topic(topic, msgtype, publisher_qos_profiles)`` is called once per new topic that has
    a publisher other than ``node`` itself, passes the filters and has exactly one type. It
    may raise ValueError to refuse a topic (logged once, never retried).
    """

    def __init__(self, node: Node, on_topic: Callable[[str, str, list[QoSProfile]], None],
                 wanted: Sequence[str] = (), excluded: Sequence[str] = (), period_s: float = 0.1) -> None:
        self._node = node
        self._on_topic = on_topic
        self._wanted = set(wanted)
        self._excluded = set(excluded)
        self.seen: set[str] = set()
        self.discover()
        node.create_timer(period_s, self.discover)

    def discover(self) -> None:
        node = self._node
        for topic, types in node.get_topic_names_and_types():
            if topic in self.seen:
                continue
            if self._wanted and topic not in self._wanted:
                continue
            if not self._wanted and topic in self._excluded:
                continue
            publishers = [info for info in node.get_publishers_info_by_topic(topic)
                          if info.node_name != node.get_name()]
            if not publishers:
                continue
            self.seen.add(topic)
            if len(types) != 1:
                node.get_logger().error(f'not taking {topic}: it has several types {types}')
                continue
            try:
                self._on_topic(topic, types[0], [info.qos_profile for info in publishers])
            except ValueError as exc:
                node.get_logger().error(f'not taking {topic}: {exc}')
