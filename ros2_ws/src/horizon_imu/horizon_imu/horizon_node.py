"""horizon: the sea horizon in the left camera image, and the camera attitude it implies.

Thin adapter around :class:`horizon_imu.horizon.HorizonDetector`: subscribes (sensor-data
QoS) to ``stereo/left/image_raw`` and ``stereo/left/camera_info`` (for fx, fy, cx, cy; the
detector's 50 deg default field of view is used, with one warning, until a CameraInfo
arrives); publishes ``horizon`` (wave_stereo_msgs/HorizonLine, reliable, depth 10) with the
image's header, ``valid = false`` when there is no horizon.
"""

from __future__ import annotations

import dataclasses
import sys
import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image

from horizon_imu.horizon import HorizonDetector, HorizonParams
from wave_perception.ros.images import image_to_array, to_gray
from wave_perception.ros.node import AwaitingInfo, InputDrops, declare_parameters_from, run_node
from wave_perception.ros.qos import sensor_input_qos, stage_qos
from wave_stereo_msgs.msg import HorizonLine

#: fields of HorizonParams that come from CameraInfo, not from parameters
_INTRINSICS = ('fx', 'fy', 'cx', 'cy')

#: descriptions of the HorizonParams fields that carry no comment of their own
PARAM_DESCRIPTIONS = {
    'canny_high': 'seed_canny only: upper Canny hysteresis threshold, grey levels',
}


class HorizonNode(Node):
    """Left image in, HorizonLine out."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('horizon', **node_kwargs)
        base = HorizonParams()
        values = declare_parameters_from(self, base, PARAM_DESCRIPTIONS, exclude=_INTRINSICS)
        self.params = dataclasses.replace(base, **values)
        self.params.validate()
        self.detector = HorizonDetector(self.params)
        self.drops = InputDrops(self)
        self._intrinsics: tuple[float, float, float, float] | None = None
        self._warned_no_info = False
        # the first images often come before their camera_info: they wait for it, so that roll and
        # pitch do not depend on which arrived first
        self.camera_info_wait = self.declare_parameter(
            'camera_info_wait',
            1.0,
            ParameterDescriptor(
                description='s (wall clock) the first images wait for a camera_info before the default '
                'field of view is used'
            ),
        ).value
        if not self.camera_info_wait >= 0:
            raise ValueError(f'camera_info_wait must be >= 0 s, got {self.camera_info_wait}')
        self._waiting = AwaitingInfo(maxlen=5)
        self._first_image_s: float | None = None
        self._uncalibrated = False
        sensor = sensor_input_qos(self)
        self.create_subscription(Image, 'stereo/left/image_raw', self._on_image, sensor)
        self.create_subscription(CameraInfo, 'stereo/left/camera_info', self._on_info, sensor)
        self.pub = self.create_publisher(HorizonLine, 'horizon', stage_qos(self, 10))

    def _on_info(self, msg: CameraInfo) -> None:
        # rectified images are described by P; fall back to K for unrectified streams
        fx, fy, cx, cy = (
            (msg.p[0], msg.p[5], msg.p[2], msg.p[6]) if msg.p[0] > 0 else (msg.k[0], msg.k[4], msg.k[2], msg.k[5])
        )
        if not (fx > 0 and fy > 0):
            self.drops.drop('stereo/left/camera_info', 'uncalibrated camera_info (fx or fy is 0)')
            self._uncalibrated = True  # a camera_info came, but no intrinsics will: stop waiting
            for held in self._waiting.release():
                self._detect(held)
            return
        if self._intrinsics != (fx, fy, cx, cy):
            self._intrinsics = (fx, fy, cx, cy)
            self.detector = HorizonDetector(dataclasses.replace(self.params, fx=fx, fy=fy, cx=cx, cy=cy))
        for held in self._waiting.release():
            self._detect(held)

    def _on_image(self, msg: Image) -> None:
        if self._intrinsics is None and not self._uncalibrated:
            now = time.monotonic()
            self._first_image_s = self._first_image_s if self._first_image_s is not None else now
            if now - self._first_image_s < self.camera_info_wait:
                if self._waiting.hold(msg):
                    self.drops.drop('stereo/left/image_raw', 'no camera_info yet (kept the newest frames)')
                return
            for held in self._waiting.release():
                self._detect(held)
        self._detect(msg)

    def _detect(self, msg: Image) -> None:
        try:
            gray = to_gray(image_to_array(msg), msg.encoding)
        except ValueError as exc:
            self.drops.drop('stereo/left/image_raw', str(exc))
            # "no horizon in this frame" is news too: wave_lines need not wait for one
            self.pub.publish(HorizonLine(header=msg.header, valid=False))
            return
        if self._intrinsics is None and not self._warned_no_info:
            self.get_logger().warning('no camera_info yet: roll and pitch use a 50 deg default field of view')
            self._warned_no_info = True
        stamp_s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        result = self.detector.detect(gray, stamp_s)
        out = HorizonLine(header=msg.header, valid=bool(result.valid))
        if result.valid:
            out.points_u = [float(x) for x in result.points_u]
            out.points_v = [float(x) for x in result.points_v]
            out.slope, out.intercept = float(result.slope), float(result.intercept)
            out.roll, out.pitch = float(result.roll), float(result.pitch)
            out.confidence = float(result.confidence)
        self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    return run_node(HorizonNode, args, prog='horizon')


if __name__ == '__main__':
    sys.exit(main())
