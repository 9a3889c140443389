"""Test helper process: publish one sample message of each wave_stereo_msgs type, repeatedly.

usage: python publish_samples.py SECONDS
Topics /sample/<TypeName>, reliable. The sample values come from helpers.samples, so the test
that reads the recorded bag compares against the very same numbers.
"""

import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

sys.path.insert(0, __file__.rsplit('/', 2)[0])
from helpers.samples import sample_messages  # noqa: E402


def main() -> None:
    seconds = float(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node('publish_samples')
    msgs = sample_messages()
    pubs = {
        name: node.create_publisher(
            type(msg), f'/sample/{name}', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        )
        for name, msg in msgs.items()
    }
    print('READY', flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for name, pub in pubs.items():
            pub.publish(msgs[name])
        time.sleep(0.1)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
