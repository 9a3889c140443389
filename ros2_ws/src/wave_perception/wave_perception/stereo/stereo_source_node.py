"""stereo_source: live cameras or video files as the stereo topics a bag has (thin adapter).

Reads pairs from :mod:`wave_perception.stereo.source` (two V4L2 devices, one side-by-side V4L2 device such
as a ZED without its SDK, one side-by-side video, two videos, or a synthetic test pattern) and publishes,
with sensor-data QoS and one stamp per pair (the capture time):

- ``stereo/left/image_raw``, ``stereo/right/image_raw`` (sensor_msgs/Image, bgr8 or mono8),
- ``stereo/left/camera_info``, ``stereo/right/camera_info`` from the ROS camera_calibration YAMLs; without
  a YAML the camera_info has K = 0 (downstream nodes then drop the frames as uncalibrated) and the node
  warns once.

The node runs a read loop in the main thread (a V4L2 grab blocks until the device has a frame) and spins
the executor between frames. A lost device is reported and reopened after ``reopen_delay``; a video that
ends (without ``loop``) ends the node with exit code 0; bad parameters or a calibration for another image
size end it with exit code 2 and a one-line error.
"""

from __future__ import annotations

import sys
import time

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header

from wave_perception.ros.images import array_to_image, camera_info_msg
from wave_perception.ros.messages import time_from_ns
from wave_perception.ros.node import InputDrops, declare_parameters_from, run_node
from wave_perception.stereo.calibration import CameraCalibration
from wave_perception.stereo.source import (
    EndOfInput,
    SourceParams,
    StereoFrame,
    StereoSource,
    check_calibration,
    open_source,
    read_calibration,
)

STATUS_PERIOD_S = 10.0  # s between status lines (rate, skew, device losses)


def uncalibrated_info(width: int, height: int, header: Header) -> CameraInfo:
    """CameraInfo of an uncalibrated camera: its size, K = P = 0 (what camera_info_manager publishes)."""
    msg = CameraInfo(header=header, width=width, height=height, distortion_model='plumb_bob')
    msg.d = [0.0] * 5
    msg.k = [0.0] * 9
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [0.0] * 12
    return msg


def calibration_msg(cal: CameraCalibration, header: Header) -> CameraInfo:
    """CameraInfo of a calibration read from a ROS YAML."""
    return camera_info_msg(cal.camera_info(), header)


class StereoSourceNode(Node):
    """Frames from cameras or files out as stereo Image + CameraInfo topics."""

    def __init__(self, source: StereoSource | None = None, **node_kwargs) -> None:
        super().__init__('stereo_source', **node_kwargs)
        values = declare_parameters_from(self, SourceParams())
        self.params = SourceParams(**values)  # ValueError on bad values: the node does not start
        p = self.params
        # read the YAMLs now so a missing or malformed file stops the node before any camera is opened;
        # their sizes are checked against the first frame
        self.calibrations = {
            side: read_calibration(path, side) if path else None
            for side, path in (('left', p.left_calibration), ('right', p.right_calibration))
        }
        self.source = source or open_source(p, clock=lambda: self.get_clock().now().nanoseconds)
        self.frame_ids = {'left': p.left_frame_id, 'right': p.right_frame_id}
        d = self.declare_parameter
        self.wait_for_subscribers = float(
            d(
                'wait_for_subscribers',
                0.0,
                ParameterDescriptor(
                    description='s to wait, before the first frame, until the image topics and wait_topics have a '
                    'subscriber (0 = do not wait)'
                ),
            ).value
        )
        self.wait_topics = [
            t
            for t in d(
                'wait_topics',
                [''],
                ParameterDescriptor(
                    description='other topics that must have a subscriber first (outputs a recorder must catch)'
                ),
            ).value
            if t
        ]
        self.drops = InputDrops(self)
        self._info_templates: dict[str, CameraInfo] | None = None
        self.frames = 0
        self.ended = False
        self._status_t = time.monotonic()
        self._status_frames = 0

        sensor = qos_profile_sensor_data
        self.image_pubs = {s: self.create_publisher(Image, f'stereo/{s}/image_raw', sensor) for s in ('left', 'right')}
        self.info_pubs = {
            s: self.create_publisher(CameraInfo, f'stereo/{s}/camera_info', sensor) for s in ('left', 'right')
        }
        where = p.left if p.mode.endswith('sbs') else f'{p.left} + {p.right}'
        self.get_logger().info(
            f'{p.mode} from {where if p.mode != "test_pattern" else "a synthetic pattern"}, {p.encoding}'
        )

    # ------------------------------------------------------------------ calibration
    def _infos_for(self, frame: StereoFrame) -> dict[str, CameraInfo]:
        """CameraInfo templates (checked against the first frame's size), built once."""
        if self._info_templates is None:
            h, w = frame.left.shape[:2]
            infos = {}
            for side, cal in self.calibrations.items():
                if cal is not None:
                    check_calibration(cal, w, h, side, getattr(self.params, f'{side}_calibration'))
                    infos[side] = calibration_msg(cal, Header())
                else:
                    infos[side] = uncalibrated_info(w, h, Header())
            missing = [s for s, cal in self.calibrations.items() if cal is None]
            if missing:
                self.get_logger().warning(
                    f'no calibration YAML for the {" and ".join(missing)} camera: publishing camera_info with '
                    f'K = 0, so the disparity and wave nodes drop these frames as uncalibrated '
                    f'(set {", ".join(m + "_calibration" for m in missing)})'
                )
            self._info_templates = infos
        return self._info_templates

    # ------------------------------------------------------------------ one frame
    def step(self) -> bool:
        """Read one pair and publish it; False once the input has ended (a video without loop)."""
        if self.ended:
            return False
        try:
            frame = self.source.read()
        except EndOfInput as exc:
            self.get_logger().info(f'{exc}; {self.frames} pairs published')
            self.ended = True
            return False
        finally:
            for event in self.source.events():
                if 'retrying' in event:
                    self.get_logger().warning(event)
                else:
                    self.get_logger().info(event)
        if frame is not None:
            if self.frames == 0:
                self._status_t = time.monotonic()  # rates from the first frame, not from start-up
            self.publish(frame)
        self._status()
        return True

    def publish(self, frame: StereoFrame) -> None:
        """Publish a pair: both images and camera_infos with the pair's stamp."""
        max_skew_ns = int(self.params.max_skew * 1e9)
        if max_skew_ns and abs(frame.skew_ns) > max_skew_ns:
            self.drops.drop(
                'stereo/right/image_raw',
                f'left/right capture times differ by more than {self.params.max_skew * 1e3:g} ms (parameter max_skew)',
            )
            return
        infos = self._infos_for(frame)
        stamp = time_from_ns(frame.stamp_ns)
        headers = {side: Header(stamp=stamp, frame_id=self.frame_ids[side]) for side in ('left', 'right')}
        # camera_info first: a node that pairs an image with the latest camera_info then has it already
        for side in ('left', 'right'):
            template = infos[side]
            info = CameraInfo(
                header=headers[side],
                width=template.width,
                height=template.height,
                distortion_model=template.distortion_model,
            )
            info.d, info.k, info.r, info.p = template.d, template.k, template.r, template.p
            self.info_pubs[side].publish(info)
        for side, image in (('left', frame.left), ('right', frame.right)):
            self.image_pubs[side].publish(array_to_image(image, self.params.encoding, headers[side]))
        self.frames += 1

    def _status(self) -> None:
        now = time.monotonic()
        if now - self._status_t < STATUS_PERIOD_S:
            return
        rate = (self.frames - self._status_frames) / (now - self._status_t)
        med, worst = self.source.skew_stats_ms()
        skew = f', left/right skew median {med:.1f} ms, max {worst:.1f} ms' if self.params.mode == 'v4l2_pair' else ''
        self.get_logger().info(
            f'{self.frames} pairs published, {rate:.1f} Hz{skew}'
            + (f', {self.drops.total} dropped' if self.drops.total else '')
        )
        self._status_t, self._status_frames = now, self.frames

    def _unsubscribed(self) -> list[str]:
        mine = [pub.topic_name for pub in (*self.image_pubs.values(), *self.info_pubs.values())]
        return [t for t in mine + self.wait_topics if self.count_subscribers(t) == 0]

    def _wait(self) -> None:
        """Spin until every topic has a subscriber or ``wait_for_subscribers`` s passed (then warn)."""
        deadline = time.monotonic() + self.wait_for_subscribers
        while rclpy.ok() and time.monotonic() < deadline:
            if not self._unsubscribed():
                return
            rclpy.spin_once(self, timeout_sec=0.05)
        missing = self._unsubscribed()
        if missing:
            self.get_logger().warning(f'starting although nobody subscribes to {", ".join(missing)} yet')

    def spin_loop(self) -> None:
        """Read and publish until shutdown or the end of the input (then exit code 0)."""
        if self.wait_for_subscribers > 0:
            self._wait()
        while rclpy.ok():
            rclpy.spin_once(self, timeout_sec=0.0)
            if not self.step():
                raise SystemExit(0)

    def close(self) -> None:
        """Release the devices or files (called on shutdown)."""
        self.source.close()


def main(args: list[str] | None = None) -> int:
    return run_node(StereoSourceNode, args, run=StereoSourceNode.spin_loop, prog='stereo_source')


if __name__ == '__main__':
    sys.exit(main())
