"""QoS profiles: rosbag2's stored profiles to and from rclpy's, and the graph's input and stage QoS.

Live, sensor inputs use the sensor-data profile (best effort, keep last 5); a lossless bag replay
(``./wave run``) makes them reliable and deep through two node parameters (``input_reliable``,
``input_queue_depth``), so a node that stalls works through its backlog instead of losing frames.
"""

from __future__ import annotations

from collections.abc import Sequence

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

_REL = {QosReliability.RELIABLE: ReliabilityPolicy.RELIABLE, QosReliability.BEST_EFFORT: ReliabilityPolicy.BEST_EFFORT}


_DUR = {
    QosDurability.TRANSIENT_LOCAL: DurabilityPolicy.TRANSIENT_LOCAL,
    QosDurability.VOLATILE: DurabilityPolicy.VOLATILE,
}


_HIST = {QosHistory.KEEP_ALL: HistoryPolicy.KEEP_ALL, QosHistory.KEEP_LAST: HistoryPolicy.KEEP_LAST}


_LIVE = {
    QosLiveliness.MANUAL_BY_TOPIC: LivelinessPolicy.MANUAL_BY_TOPIC,
    QosLiveliness.AUTOMATIC: LivelinessPolicy.AUTOMATIC,
}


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
        return QoSProfile(
            depth=default_depth, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
        )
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
    return Qos(
        hist,
        profile.depth,
        rel,
        dur,
        _bag_time(profile.deadline),
        _bag_time(profile.lifespan),
        live,
        _bag_time(profile.liveliness_lease_duration),
        False,
    )


def subscription_qos_for(publisher_profiles: Sequence[QoSProfile], depth: int = 100) -> QoSProfile:
    """A subscription QoS compatible with every given publisher (for recording)."""
    reliable = bool(publisher_profiles) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in publisher_profiles)
    latched = bool(publisher_profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publisher_profiles
    )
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
    lost bursts of frames before they reached the queue; see docs/stereo.md#ros-glue.)
    """
    depth = input_queue_depth(node)
    reliable = node.declare_parameter(
        INPUT_RELIABLE,
        False,
        ParameterDescriptor(
            description='subscribe to the sensor topics reliable (a lossless bag replay; a live best-effort '
            'camera driver would not match)'
        ),
    ).value
    return QoSProfile(
        depth=depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE,
    )


def input_queue_depth(node: Node) -> int:
    """The node's ``input_queue_depth`` parameter (declared on first use, default 5)."""
    if not node.has_parameter(INPUT_QUEUE_DEPTH):
        node.declare_parameter(
            INPUT_QUEUE_DEPTH,
            qos_profile_sensor_data.depth,
            ParameterDescriptor(
                description='messages kept per input while the node is busy (5 live; a bag replay sets more, '
                'so that no frame is lost)'
            ),
        )
    depth = node.get_parameter(INPUT_QUEUE_DEPTH).value
    if not isinstance(depth, int) or depth < 1:
        raise ValueError(f'{INPUT_QUEUE_DEPTH} must be an integer >= 1, got {depth!r}')
    return depth


def stage_qos(node: Node, live_depth: int) -> QoSProfile:
    """Reliable, volatile, keep last ``live_depth`` or the node's ``input_queue_depth`` if deeper:
    the QoS of the graph's node-to-node topics (disparity, horizon, lines, tracks), on both ends,
    so that a replay's backlog is not overwritten between two nodes either."""
    return QoSProfile(
        depth=max(int(live_depth), input_queue_depth(node)),
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
