"""Test helper process: subscribe to topics and write every message received as JSON lines.

usage: python collect_topics.py OUT.jsonl SECONDS TOPIC:TYPE [TOPIC:TYPE ...]
Each line: {"topic", "index" (arrival order), "stamp_ns" (header stamp or null), "data" (CDR hex)}.
Prints READY on stdout once subscribed; exits after SECONDS.
"""

import json
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from wave_perception.ros.messages import import_message_type


def main() -> None:
    out_path, seconds, specs = sys.argv[1], float(sys.argv[2]), sys.argv[3:]
    rclpy.init()
    node = rclpy.create_node('collect_topics')
    out = open(out_path, 'w')
    counter = [0]
    classes = {}

    def on_message(topic, data):
        msg = deserialize_message(data, classes[topic])
        header = getattr(msg, 'header', msg if hasattr(msg, 'frame_id') else None)
        stamp = None if header is None else header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
        out.write(json.dumps({'topic': topic, 'index': counter[0], 'stamp_ns': stamp, 'data': data.hex()}) + '\n')
        out.flush()  # a test may read the file while this process still runs
        counter[0] += 1

    qos = QoSProfile(
        history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )
    for spec in specs:
        topic, msgtype = spec.split(':', 1)
        classes[topic] = import_message_type(msgtype)
        node.create_subscription(classes[topic], topic, lambda d, t=topic: on_message(t, d), qos, raw=True)
    print('READY', flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    out.close()
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
