"""bag_recorder: record live topics into a rosbag2 v9 MCAP bag with definitions embedded.

Topics are found by polling the graph, so publishers that appear later are recorded too.
Each subscription takes a QoS compatible with all the topic's publishers (best effort if any
publisher is best effort) and the publishers' profiles are stored as offered_qos_profiles, as
rosbag2 does. Bag time is the receive time on this node's clock (rosbag2's log time).
"""

from __future__ import annotations

import sys

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from wave_perception.bag.bagio import BagError, BagWriter
from wave_perception.ros.messages import import_message_type
from wave_perception.ros.node import TopicDiscovery, run_node
from wave_perception.ros.qos import qos_to_bag, subscription_qos_for

#: topics never worth recording
ALWAYS_EXCLUDED = ('/rosout', '/parameter_events')


class BagRecorderNode(Node):
    """Subscribes to the requested topics as they appear and writes every message received."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('bag_recorder', **node_kwargs)
        d = self.declare_parameter
        d('output', '', ParameterDescriptor(description='Bag to create (an .mcap file path or a directory)'))
        d('topics', [''], ParameterDescriptor(description='Topics to record (empty = every topic)'))
        d('exclude', [''], ParameterDescriptor(description='Topics not to record when recording every topic'))
        d('discovery_period', 0.1, ParameterDescriptor(description='Seconds between graph polls for new topics'))
        d('max_duration', 0.0, ParameterDescriptor(description='Stop recording after this many seconds (0 = never)'))
        d(
            'depth',
            100,
            ParameterDescriptor(
                description='Messages queued per topic while the writer is busy (a '
                'lossless replay sets its queue depth)'
            ),
        )
        p = self.get_parameter
        output = p('output').value
        if not output:
            raise BagError('parameter output is empty: give the bag to create')
        self.depth = p('depth').value
        if not isinstance(self.depth, int) or self.depth < 1:
            raise BagError(f'depth must be an integer >= 1, got {self.depth!r}')
        self.writer = BagWriter(output)
        wanted = [t for t in p('topics').value if t]
        excluded = set(ALWAYS_EXCLUDED) | {t for t in p('exclude').value if t}
        self.subscriptions_by_topic = {}
        self.discovery = TopicDiscovery(self, self._add_topic, wanted, excluded, p('discovery_period').value)
        if p('max_duration').value > 0:
            self.create_timer(p('max_duration').value, self._stop)
        self.get_logger().info(f'recording to {self.writer.path}')

    def _add_topic(self, topic: str, msgtype: str, offered: list) -> None:
        msg_class = import_message_type(msgtype)
        self.writer.add_topic(topic, msgtype, [qos_to_bag(q) for q in offered])
        self.subscriptions_by_topic[topic] = self.create_subscription(
            msg_class,
            topic,
            lambda data, t=topic: self._on_message(t, data),
            subscription_qos_for(offered, depth=self.depth),
            raw=True,
        )

    def _stop(self) -> None:
        self.get_logger().info('max_duration reached, stopping')
        raise SystemExit(0)

    def _on_message(self, topic: str, data: bytes) -> None:
        self.writer.write(topic, self.get_clock().now().nanoseconds, data)

    def close(self) -> None:
        """Close the bag (called on shutdown) and log what was written."""
        self.writer.close()
        summary = ', '.join(f'{t}: {n}' for t, n in sorted(self.writer.counts.items())) or 'nothing'
        print(f'bag_recorder: wrote {self.writer.path} ({summary})', file=sys.stderr)


def main(args: list[str] | None = None) -> int:
    """Console-script entry point: ``bag_recorder --ros-args -p output:=OUT.mcap``."""
    return run_node(BagRecorderNode, args, prog='bag_recorder')


if __name__ == '__main__':
    sys.exit(main())
