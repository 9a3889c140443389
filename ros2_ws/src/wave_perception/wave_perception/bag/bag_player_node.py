"""bag_player: publish every topic of a rosbag2 bag with its recorded timing, and /clock.

Messages are published as the recorded serialized bytes, so every header stamp and field is
exactly what was recorded. Each topic keeps its type and its recorded QoS (see
:func:`wave_perception.ros.qos.qos_from_bag`). ``/clock`` carries the bag time of the message
being played and ticks at ``clock_rate`` while waiting, so nodes with ``use_sim_time`` follow.
"""

from __future__ import annotations

import sys
import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from wave_perception.bag.bagio import BagError, BagPlayback, bag_topics, open_bag
from wave_perception.ros.messages import UnknownMessageType, import_message_type
from wave_perception.ros.node import run_node
from wave_perception.ros.qos import qos_from_bag


class BagPlayerNode(Node):
    """Publishes a bag; construction validates the bag and fails with a ValueError."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('bag_player', **node_kwargs)
        d = self.declare_parameter
        d('bag', '', ParameterDescriptor(description='Bag to play: MCAP/sqlite3 file or rosbag2 directory'))
        d('rate', 1.0, ParameterDescriptor(description='Playback speed factor (2.0 = twice as fast)'))
        d('loop', False, ParameterDescriptor(description='Start again from the beginning when the bag ends'))
        d(
            'restamp_loops',
            False,
            ParameterDescriptor(
                description='When looping, move header stamps forward each pass (soak tests of nodes that drop '
                'out-of-order frames)'
            ),
        )
        d('start', 0.0, ParameterDescriptor(description='Seconds of bag time to skip at the start'))
        d('duration', 0.0, ParameterDescriptor(description='Seconds of bag time to play (0 = to the end)'))
        d('topics', [''], ParameterDescriptor(description='Topics to play (empty = all)'))
        d(
            'drain_timeout',
            5.0,
            ParameterDescriptor(
                description='Seconds to wait, after the last message, until subscribers have acknowledged every '
                'message of the reliable topics (a player that exits at once can lose the last ones)'
            ),
        )
        d('clock_rate', 100.0, ParameterDescriptor(description='Hz at which /clock ticks between messages'))
        d('publish_clock', True, ParameterDescriptor(description='Publish /clock with the bag time'))
        d(
            'wait_for_subscribers',
            0.0,
            ParameterDescriptor(
                description='Seconds to wait, before playing, until every topic has a subscriber (0 = do not wait)'
            ),
        )
        d(
            'wait_topics',
            [''],
            ParameterDescriptor(
                description='Other topics that must have a subscriber before playing (e.g. outputs a recorder '
                'must catch)'
            ),
        )
        d(
            'reliable_depth',
            0,
            ParameterDescriptor(
                description='0: publish every topic with its recorded QoS; N: publish every topic reliable, keep last '
                '>= N (a lossless replay into nodes whose inputs are reliable, see input_reliable)'
            ),
        )
        p = self.get_parameter
        bag = p('bag').value
        reliable_depth = p('reliable_depth').value
        if not isinstance(reliable_depth, int) or reliable_depth < 0:
            raise BagError(f'reliable_depth must be an integer >= 0, got {reliable_depth!r}')
        if not bag:
            raise BagError('parameter bag is empty: give the bag to play')
        self.reader = open_bag(bag)
        topics = bag_topics(self.reader)
        wanted = [t for t in p('topics').value if t]
        unknown = [t for t in wanted if t not in topics]
        if unknown:
            raise BagError(
                f'{bag}: no topic {", ".join(unknown)} in the bag (it has {", ".join(topics) or "no topics"})'
            )
        self.topics = {name: topics[name] for name in (wanted or topics)}
        self.publishers_by_topic = {}
        for name, info in self.topics.items():
            try:
                msg_class = import_message_type(info.msgtype)
            except UnknownMessageType as exc:
                raise BagError(f'{bag}: topic {name}: {exc}') from None
            qos = qos_from_bag(info.qos)
            if reliable_depth:
                qos.reliability = ReliabilityPolicy.RELIABLE
                qos.depth = max(qos.depth, reliable_depth)
            self.publishers_by_topic[name] = self.create_publisher(msg_class, name, qos)
        duration = p('duration').value
        self.playback = BagPlayback(
            self.reader,
            list(self.topics),
            rate=p('rate').value,
            start_s=p('start').value,
            duration_s=duration if duration > 0 else None,
            loop=p('loop').value,
            restamp_loops=p('restamp_loops').value,
        )
        self.clock_period = 1.0 / max(p('clock_rate').value, 1e-3)
        self.clock_pub = None
        if p('publish_clock').value and '/clock' not in self.topics:
            self.clock_pub = self.create_publisher(
                Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
            )
        self.wait_for_subscribers = p('wait_for_subscribers').value
        self.wait_topics = [t for t in p('wait_topics').value if t]
        self.drain_timeout = max(p('drain_timeout').value, 0.0)
        self.published: dict[str, int] = dict.fromkeys(self.topics, 0)

    def _publish_clock(self, bag_time_ns: int) -> None:
        if self.clock_pub is not None:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(bag_time_ns, 1_000_000_000)
            self.clock_pub.publish(msg)

    def _lonely_topics(self) -> list[str]:
        mine = [t for t, pub in self.publishers_by_topic.items() if pub.get_subscription_count() == 0]
        return mine + [t for t in self.wait_topics if self.count_subscribers(t) == 0]

    def _wait_for_subscribers(self, settled_s: float = 3.0) -> None:
        """Wait until every topic has a subscriber, or until who subscribes has not changed for
        ``settled_s`` (a topic nobody in the graph uses, like a camera_info nobody reads, must not
        hold the replay back for the whole timeout), or the timeout."""
        deadline = time.monotonic() + self.wait_for_subscribers
        lonely = self._lonely_topics()
        changed = time.monotonic()
        while time.monotonic() < deadline and lonely:
            time.sleep(0.05)
            now_lonely = self._lonely_topics()
            if now_lonely != lonely:
                lonely, changed = now_lonely, time.monotonic()
            elif time.monotonic() - changed > settled_s and len(lonely) < len(self.publishers_by_topic):
                break
        time.sleep(0.2)  # subscriptions exist; give the last matches a moment
        if lonely:
            self.get_logger().info(f'playing although nobody subscribes to {", ".join(lonely)}')

    def play(self) -> None:
        """Publish the whole bag (blocking) with the recorded timing."""
        if self.wait_for_subscribers > 0:
            self._wait_for_subscribers()
        begin_ns, _ = self.playback.window_ns
        self.get_logger().info(f'playing {self.reader.path} ({len(self.topics)} topics, rate {self.playback.rate:g})')
        t0 = time.monotonic()
        last_bag_ns = begin_ns
        for item in self.playback:
            target = t0 + item.wall_offset_s
            # tick /clock while waiting so sim-time nodes keep moving between sparse messages
            while (now := time.monotonic()) < target:
                self._publish_clock(last_bag_ns)
                time.sleep(min(self.clock_period, target - now))
            last_bag_ns = item.bag_time_ns
            self._publish_clock(item.bag_time_ns)
            self.publishers_by_topic[item.topic].publish(item.data)
            self.published[item.topic] += 1
        total = sum(self.published.values())
        self.get_logger().info(f'played {total} messages in {time.monotonic() - t0:.2f} s')
        self._drain()

    def _drain(self) -> None:
        """Wait until subscribers acknowledged the reliable topics' messages: the DDS writer
        still holds the last ones when the loop ends, and they die with the process."""
        deadline = time.monotonic() + self.drain_timeout
        unacked = []
        for topic, pub in self.publishers_by_topic.items():
            if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE or pub.get_subscription_count() == 0:
                continue
            left = max(deadline - time.monotonic(), 0.0)
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                unacked.append(topic)
        if unacked:
            self.get_logger().warning(
                f'subscribers had not acknowledged every message of {", ".join(unacked)} '
                f'{self.drain_timeout:g} s after the end (drain_timeout)'
            )


def main(args: list[str] | None = None) -> int:
    """Console-script entry point: ``bag_player --ros-args -p bag:=BAG``."""
    return run_node(BagPlayerNode, args, run=lambda node: node.play(), prog='bag_player')


if __name__ == '__main__':
    sys.exit(main())
