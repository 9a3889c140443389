"""foxglove_bridge: serve the live graph over a Foxglove WebSocket (the ``foxglove-sdk`` package).

Every topic of the graph (found as its publishers appear) becomes a Foxglove channel carrying
the ROS 2 messages as they are (CDR, with the ``ros2msg`` schema text), so Foxglove shows
images, confidence, IMU, horizon, lines and tracks with its own panels. Two channels are
drawn for people on the boat's Wi-Fi:

* ``/foxglove/disparity_color``: the disparity map colourised (sensor_msgs/Image rgb8);
* ``/foxglove/overlay``: the left image with the latest wave lines (coloured by size class)
  and the horizon drawn on.
"""

from __future__ import annotations

import sys
import time

import foxglove
import numpy as np
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image
from stereo_msgs.msg import DisparityImage

from wave_perception.bag.bag_recorder_node import ALWAYS_EXCLUDED
from wave_perception.bag.bagio import workspace_typestore
from wave_perception.operator.viz import colourise, draw_horizon, draw_lines, to_rgb
from wave_perception.ros.images import array_to_image, image_to_array
from wave_perception.ros.messages import import_message_type
from wave_perception.ros.node import InputDrops, TopicDiscovery, declare_parameter, run_node
from wave_perception.ros.qos import subscription_qos_for
from wave_stereo_msgs.msg import HorizonLine, WaveLineArray

IMAGE_SCHEMA = 'sensor_msgs/msg/Image'


class FoxgloveBridgeNode(Node):
    """ROS 2 topics in, Foxglove WebSocket channels out."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('foxglove_bridge', **node_kwargs)

        def d(name, default, text):
            return declare_parameter(self, name, default, text)

        host = d('host', '0.0.0.0', 'address to serve on (0.0.0.0 = every interface, e.g. the boat Wi-Fi)')
        port = d('port', 8765, 'TCP port of the Foxglove WebSocket (0 = any free port)')
        wanted = [t for t in d('topics', [''], 'topics to serve (empty = every topic)') if t]
        excluded = set(ALWAYS_EXCLUDED) | {t for t in d('exclude', [''], 'topics not to serve') if t}
        self.left_topic = d('overlay_image', '/stereo/left/image_raw', 'image the overlay is drawn on')
        self.max_overlay_hz = d('overlay_rate', 10.0, 'Hz, most overlay and colour images drawn per second')
        self.typestore = workspace_typestore()
        self.server = foxglove.start_server(name='wave sensing', host=host, port=port)
        self.port = self.server.port
        self.channels: dict[str, foxglove.Channel] = {}
        self.drops = InputDrops(self)
        self._lines: WaveLineArray | None = None
        self._horizon: HorizonLine | None = None
        self._last_draw = {'overlay': 0.0, 'disparity': 0.0}
        self.derived = {
            name: self._channel(name, IMAGE_SCHEMA) for name in ('/foxglove/overlay', '/foxglove/disparity_color')
        }
        self.discovery = TopicDiscovery(self, self._add_topic, wanted, excluded)
        self.get_logger().info(f'Foxglove WebSocket on ws://{host}:{self.port}')

    def _channel(self, topic: str, msgtype: str) -> foxglove.Channel:
        if msgtype not in self.typestore.fielddefs:
            self.typestore = workspace_typestore([msgtype])
        text, _ = self.typestore.generate_msgdef(msgtype, ros_version=2)
        schema = foxglove.Schema(name=msgtype, encoding='ros2msg', data=text.encode())
        return foxglove.Channel(topic, message_encoding='cdr', schema=schema)

    def _add_topic(self, topic: str, msgtype: str, offered: list) -> None:
        msg_class = import_message_type(msgtype)
        self.channels[topic] = self._channel(topic, msgtype)
        self.create_subscription(
            msg_class,
            topic,
            lambda data, t=topic: self._on_message(t, msgtype, data),
            subscription_qos_for(offered, depth=5),
            raw=True,
        )

    def _on_message(self, topic: str, msgtype: str, data: bytes) -> None:
        self.channels[topic].log(data, log_time=time.time_ns())
        try:
            if msgtype == 'wave_stereo_msgs/msg/WaveLineArray':
                self._lines = deserialize_message(data, WaveLineArray)
            elif msgtype == 'wave_stereo_msgs/msg/HorizonLine':
                self._horizon = deserialize_message(data, HorizonLine)
            elif msgtype == 'stereo_msgs/msg/DisparityImage' and self._due('disparity'):
                msg = deserialize_message(data, DisparityImage)
                disp = image_to_array(msg.image)
                rgb = colourise(disp, msg.min_disparity, msg.max_disparity, disp >= msg.min_disparity)
                self._log_image('/foxglove/disparity_color', rgb, msg.header)
            elif topic == self.left_topic and self._due('overlay'):
                img = deserialize_message(data, Image)
                self._log_image('/foxglove/overlay', self._overlay(to_rgb(image_to_array(img))), img.header)
        except ValueError as exc:
            self.drops.drop(topic, str(exc))

    def _due(self, what: str) -> bool:
        now = time.monotonic()
        if now - self._last_draw[what] < 1.0 / max(self.max_overlay_hz, 1e-3):
            return False
        self._last_draw[what] = now
        return True

    def _overlay(self, rgb: np.ndarray) -> np.ndarray:
        if self._lines is not None:
            draw_lines(
                rgb,
                [(ln.u1, ln.v1, ln.u2, ln.v2) for ln in self._lines.lines],
                [ln.size_class for ln in self._lines.lines],
            )
        if self._horizon is not None and self._horizon.valid:
            draw_horizon(rgb, self._horizon.slope, self._horizon.intercept)
        return rgb

    def _log_image(self, topic: str, rgb: np.ndarray, header) -> None:
        self.derived[topic].log(serialize_message(array_to_image(rgb, 'rgb8', header)), log_time=time.time_ns())

    def close(self) -> None:
        self.server.stop()


def main(args: list[str] | None = None) -> int:
    return run_node(FoxgloveBridgeNode, args, prog='foxglove_bridge')


if __name__ == '__main__':
    sys.exit(main())
