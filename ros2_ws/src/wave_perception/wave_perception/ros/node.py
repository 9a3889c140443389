"""ROS glue shared by the nodes: the Jazzy main() shape, dropped-input accounting, parameters
declared from the algorithms' dataclasses, stereo pairing at the input queue's depth, topic discovery.

This is adapter code and imports rclpy; algorithm modules must not import it.
"""

from __future__ import annotations

import sys
from collections import deque
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile

from wave_perception.ros.qos import input_queue_depth
from wave_perception.ros.stamp_sync import StampSynchronizer


def input_synchronizer(node: Node, tolerance_ns: int = 0, live_queue: int = 5) -> StampSynchronizer:
    """A left/right StampSynchronizer that holds as many unmatched items as the node's input
    queue (and their stamps for 0.1 s each, at least 1 s): in a replay one input can stall for
    seconds while a reliable reader waits for a repaired sample, and the other must wait with it."""
    depth = input_queue_depth(node)
    return StampSynchronizer(
        tolerance_ns=int(tolerance_ns),
        queue_size=max(int(live_queue), depth),
        timeout_ns=max(1_000_000_000, depth * 100_000_000, int(tolerance_ns)),
    )


def add_to_pair(sync: StampSynchronizer, drops: InputDrops, topic: str, side: str, stamp: int, item):
    """``sync.add_left``/``add_right``; an item the synchronizer dropped on the way (its queue
    overflowed, or it waited longer than the timeout for its partner) is counted on ``topic``."""
    before = sync.stats.dropped
    pair = sync.add_left(stamp, item) if side == 'left' else sync.add_right(stamp, item)
    lost = sync.stats.dropped - before
    for _ in range(lost):
        drops.drop(topic, 'left or right image without its partner (queue overflow or timeout)')
    return pair


def run_node(
    make_node: Callable[[], Node],
    args: Sequence[str] | None = None,
    run: Callable[[Node], None] | None = None,
    prog: str = '',
    reraise: bool = False,
) -> int:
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
        print(f'{prog or "wave"}: error: {exc}', file=sys.stderr)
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
            f'dropped input on {topic}: {reason} ({self.counts[key]} so far)', throttle_duration_sec=self._throttle_s
        )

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


def declare_parameter(node: Node, name: str, default, description: str):
    """Declare one parameter with its description; its value."""
    from rcl_interfaces.msg import ParameterDescriptor

    return node.declare_parameter(name, default, ParameterDescriptor(description=description)).value


def field_comments(cls: type) -> dict[str, str]:
    """The trailing ``# comment`` of each field of a dataclass, from its source.

    Algorithm modules document each parameter (with its unit) right on its field; nodes
    declare those fields as ROS parameters with these texts as descriptions, so the two
    never drift apart. A field written over several lines (a formatter's wrap) takes the
    first comment among its lines.
    """
    import ast
    import inspect
    import io
    import textwrap
    import tokenize

    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    comments = {}
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            comments.setdefault(tok.start[0], tok.string.lstrip('#').strip())
    body = ast.parse(source).body[0].body
    out = {}
    for stmt in body:
        if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
            text = next((comments[n] for n in range(stmt.lineno, stmt.end_lineno + 1) if n in comments), None)
            if text:
                out.setdefault(stmt.target.id, text)
    return out


def declare_parameters_from(
    node: Node,
    defaults: object,
    descriptions: dict[str, str] | None = None,
    prefix: str = '',
    exclude: Sequence[str] = (),
) -> dict[str, object]:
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
        param = node.declare_parameter(
            prefix + f.name,
            default,
            ParameterDescriptor(description=texts[f.name], dynamic_typing=isinstance(default, tuple)),
        )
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

    def __init__(
        self,
        node: Node,
        on_topic: Callable[[str, str, list[QoSProfile]], None],
        wanted: Sequence[str] = (),
        excluded: Sequence[str] = (),
        period_s: float = 0.1,
    ) -> None:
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
            publishers = [
                info for info in node.get_publishers_info_by_topic(topic) if info.node_name != node.get_name()
            ]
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
