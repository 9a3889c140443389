"""disparity: rectified disparity and confidence maps from a stereo pair (thin adapter).

Subscribes (sensor-data QoS) to ``stereo/{left,right}/image_raw`` and ``camera_info``;
pairs images by stamp (:mod:`wave_perception.ros.stamp_sync`); runs
:class:`wave_perception.stereo.matcher.StereoMatcher`, rebuilt only when a CameraInfo changes;
publishes ``stereo/disparity`` (stereo_msgs/DisparityImage, 32FC1, invalid pixels at
min_disparity - 1, as stereo_image_proc does), ``stereo/confidence`` (32FC1 in [0, 1]) and,
if asked, ``stereo/points`` (PointCloud2, organised, xyz in the left optical frame), all with
the left image's header. "left" is the first camera: the top one of a vertical rig.
"""

from __future__ import annotations

import sys
from collections import deque
from dataclasses import replace

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from stereo_msgs.msg import DisparityImage

from wave_perception.ros.images import array_to_image, image_to_array
from wave_perception.ros.messages import stamp_ns
from wave_perception.ros.node import (
    AwaitingInfo,
    InputDrops,
    add_to_pair,
    declare_parameter,
    declare_parameters_from,
    input_synchronizer,
    run_node,
)
from wave_perception.ros.qos import sensor_input_qos, stage_qos
from wave_perception.stereo.disparity_range import DisparityRangeAdvisor
from wave_perception.stereo.matcher import CameraModel, StereoMatcher, StereoParams, disparity_to_points

#: descriptions of the StereoParams fields that carry no comment of their own
PARAM_DESCRIPTIONS = {
    'matcher': "'sgbm' (OpenCV StereoSGBM) or 'bm' (StereoBM)",
}


def pointcloud_from_points(points: np.ndarray, header) -> PointCloud2:
    """Organised PointCloud2 (x, y, z float32, NaN where invalid) from an HxWx3 array."""
    h, w, _ = points.shape
    msg = PointCloud2(
        header=header, height=h, width=w, is_bigendian=False, is_dense=False, point_step=12, row_step=12 * w
    )
    msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate('xyz')]
    msg.data = np.ascontiguousarray(points, dtype=np.float32).tobytes()
    return msg


def _calibration_key(info: CameraInfo) -> tuple:
    return (info.width, info.height, tuple(info.k), tuple(info.d), tuple(info.r), tuple(info.p))


class DisparityNode(Node):
    """Stereo pair in, disparity + confidence out."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('disparity', **node_kwargs)
        values = declare_parameters_from(self, StereoParams(), PARAM_DESCRIPTIONS)
        self.params = StereoParams(**values)  # ValueError on bad values: the node does not start

        def d(name, default, text):
            return declare_parameter(self, name, default, text)

        tolerance = d('sync_tolerance', 0.0, 's, largest left/right stamp difference paired (0 = exact)')
        queue = d('sync_queue_size', 5, 'unpaired images kept per camera (a replay keeps input_queue_depth)')
        self.publish_points = d('publish_points', False, 'also publish stereo/points (PointCloud2)')
        self.range_advisor = None
        if d(
            'disparity_range_auto',
            True,
            'adapt the disparity range to the nearest water the rig sees (the sea plane in the disparity, '
            'starting from 256 px); false keeps disparity_range',
        ):
            s = self.params.downscale
            self.range_advisor = DisparityRangeAdvisor(min_range=32 * s, max_range=256 * s, multiple=16 * s)
            self.params = replace(self.params, disparity_range=self.range_advisor.current)
        self.sync = input_synchronizer(self, int(tolerance * 1e9), queue)
        self.drops = InputDrops(self)
        self.infos: dict[str, CameraInfo | None] = {'left': None, 'right': None}
        self._matcher: StereoMatcher | None = None
        self._matcher_key: tuple | None = None
        # the first pair often arrives before its camera_info: it waits for it instead of being lost
        self._waiting_for_info = AwaitingInfo()
        self.frames = 0
        self.latency_ms: deque[float] = deque(maxlen=1000)  # capture stamp -> publish, ms

        sensor = sensor_input_qos(self)
        self.create_subscription(Image, 'stereo/left/image_raw', lambda m: self._on_image('left', m), sensor)
        self.create_subscription(Image, 'stereo/right/image_raw', lambda m: self._on_image('right', m), sensor)
        self.create_subscription(CameraInfo, 'stereo/left/camera_info', lambda m: self._on_info('left', m), sensor)
        self.create_subscription(CameraInfo, 'stereo/right/camera_info', lambda m: self._on_info('right', m), sensor)
        out = stage_qos(self, 5)
        self.disparity_pub = self.create_publisher(DisparityImage, 'stereo/disparity', out)
        self.confidence_pub = self.create_publisher(Image, 'stereo/confidence', out)
        self.points_pub = self.create_publisher(PointCloud2, 'stereo/points', out) if self.publish_points else None

    def _on_info(self, side: str, msg: CameraInfo) -> None:
        self.infos[side] = msg
        if None not in self.infos.values():
            for left, right in self._waiting_for_info.release():
                self._process(left, right)

    def _on_image(self, side: str, msg: Image) -> None:
        stamp = stamp_ns(msg.header.stamp)
        pair = add_to_pair(self.sync, self.drops, 'stereo/left/image_raw', side, stamp, msg)
        if pair is None:
            return
        if None in self.infos.values():
            if self._waiting_for_info.hold((pair.left, pair.right)):
                self.drops.drop('stereo/left/image_raw', 'no camera_info received yet')
            return
        self._process(pair.left, pair.right)

    def _matcher_for(self) -> StereoMatcher:
        left, right = self.infos['left'], self.infos['right']
        if left is None or right is None:
            raise ValueError('no camera_info received yet')
        key = (_calibration_key(left), _calibration_key(right), self.params.disparity_range)
        if key != self._matcher_key:
            cams = [CameraModel.from_arrays(i.k, i.d, i.r, i.p, i.width, i.height) for i in (left, right)]
            self._matcher = StereoMatcher(self.params, cams[0], cams[1])
            self._matcher_key = key
            self.get_logger().info(
                f'calibration: {"vertical" if self._matcher.geometry.vertical else "horizontal"} baseline '
                f'{self._matcher.geometry.baseline:.3f} m, f {self._matcher.geometry.f:.1f} px, '
                f'{"already rectified" if self._matcher.rectifier.passthrough else "rectifying"}'
            )
        return self._matcher

    def _process(self, left: Image, right: Image) -> None:
        topic = 'stereo/left/image_raw'
        try:
            matcher = self._matcher_for()
            a, b = image_to_array(left), image_to_array(right)
            if a.shape[:2] != b.shape[:2]:
                raise ValueError(f'left is {a.shape[1]}x{a.shape[0]}, right {b.shape[1]}x{b.shape[0]}')
            result = matcher.compute(a, b)
        except ValueError as exc:
            self.drops.drop(topic, str(exc))
            return
        header = left.header
        msg = DisparityImage(
            header=header,
            f=result.f,
            t=result.t,
            min_disparity=result.min_disparity,
            max_disparity=result.max_disparity,
            delta_d=result.delta_d,
        )
        msg.image = array_to_image(result.message_disparity(), '32FC1', header)
        msg.valid_window.width, msg.valid_window.height = msg.image.width, msg.image.height
        self.disparity_pub.publish(msg)
        if self.range_advisor is not None:
            new_range = self.range_advisor.update(result.disparity)
            if new_range is not None:
                self.get_logger().info(
                    f'disparity_range {self.params.disparity_range} -> {new_range} px: the nearest water '
                    f'of the sea plane seen'
                )
                self.params = replace(self.params, disparity_range=new_range)
        self.confidence_pub.publish(array_to_image(result.confidence, '32FC1', header))
        if self.points_pub is not None:
            points = disparity_to_points(result.disparity, matcher.first.P, result.t, result.vertical)
            self.points_pub.publish(pointcloud_from_points(points, header))
        self.frames += 1
        now = self.get_clock().now().nanoseconds
        stamp = stamp_ns(header.stamp)
        self.latency_ms.append((now - stamp) / 1e6)


def main(args: list[str] | None = None) -> int:
    return run_node(DisparityNode, args, prog='disparity')


if __name__ == '__main__':
    sys.exit(main())
