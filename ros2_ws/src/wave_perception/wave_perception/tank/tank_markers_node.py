"""tank_markers: floating-marker stereo wave gauges (thin adapter).

Subscribes (sensor-data QoS) to ``tank/{left,right}/image_raw`` (sensor_msgs/Image rgb8/bgr8)
and/or ``tank/{left,right}/image_raw/compressed`` (sensor_msgs/CompressedImage, JPEG or PNG, as
image_transport's ``compressed`` transport publishes them; parameter ``image_transport``) and
``tank/right/camera_info`` (P: fx, cx, cy and the baseline), pairs them by stamp and runs
:class:`wave_perception.tank.markers.MarkerTracker`. The recording must start with
``still_frames`` frames of still water: the still-water plane (lab z = 0) is fitted from
them. It then publishes ``tank/markers`` (wave_stereo_msgs/MarkerArray, reliable) for every
frame, ``max_gap + 1`` frames late (a short gap is then interpolated, a long one LOST).
A frame that cannot be decoded (truncated or corrupt, a PNG of the wrong depth) is counted,
warned about in one line and is a missing frame for the tracker, as a frame that never came.
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
from geometry_msgs.msg import Point
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from std_msgs.msg import Header

from wave_perception.ros.images import ImageError, colour_to_rgb
from wave_perception.ros.messages import stamp_ns, time_from_ns
from wave_perception.ros.node import (
    AwaitingInfo,
    InputDrops,
    add_to_pair,
    declare_parameter,
    input_synchronizer,
    run_node,
)
from wave_perception.ros.qos import sensor_input_qos, stage_qos
from wave_perception.tank.markers import HSVThresholds, MarkerTracker, TrackerParams
from wave_stereo_msgs.msg import MarkerArray, MarkerObservation


def load_boxes(path: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(names, left centres (m, 2), right centres (m, 2)) from a search-box YAML file."""
    import yaml

    try:
        doc = yaml.safe_load(open(path, encoding='utf-8'))
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f'{path}: cannot read search boxes: {exc}') from None
    if not isinstance(doc, dict) or not doc:
        raise ValueError(f'{path}: expected a mapping of marker names to {{left: [u, v], right: [u, v]}}')
    names, left, right = [], [], []
    for name, box in doc.items():
        try:
            left.append([float(x) for x in box['left']][:2])
            right.append([float(x) for x in box['right']][:2])
        except (KeyError, TypeError, ValueError):
            raise ValueError(f'{path}: marker {name}: need left: [u, v] and right: [u, v] in px') from None
        names.append(str(name))
    return names, np.array(left), np.array(right)


class TankMarkersNode(Node):
    """Tank stereo pair in, MarkerArray out."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('tank_markers', **node_kwargs)
        d = lambda *a: declare_parameter(self, *a)  # noqa: E731
        self.small = d(
            'small_markers',
            'auto',
            "'auto' (small below 1280 px wide), 'true' or 'false': settings for markers only ~4 px wide",
        )
        if self.small not in ('auto', 'true', 'false'):
            raise ValueError(f"small_markers must be 'auto', 'true' or 'false', got {self.small!r}")
        base = TrackerParams()
        self.overrides = dict(
            hue_max_low=d('hue_max_low', base.hsv.hue_max_low, 'OpenCV hue (0..179): red if H <= this ...'),
            hue_min_high=d('hue_min_high', base.hsv.hue_min_high, '... or H >= this'),
            sat_min=d('sat_min', base.hsv.sat_min, 'minimum saturation (0..255): rejects white glints'),
            val_min=d('val_min', base.hsv.val_min, 'minimum value (0..255): rejects mirrored reflections'),
            val_max=d('val_max', base.hsv.val_max, 'maximum value (0..255)'),
            max_gap=d('max_gap', base.max_gap, 'frames, longest gap interpolated (longer: LOST)'),
            epipolar_tol_px=float(
                d('epipolar_tol_px', float(base.epipolar_tol_px), 'px, largest |v_left - v_right| of a stereo match')
            ),
            hough=d('hough_fallback', base.hough, 'Hough-circle fallback where colour finds not one marker'),
        )
        self.params = self._params(small=self.small == 'true')
        self.boxes_file = d(
            'boxes_file',
            '',
            'YAML with search boxes: {M1: {left: [u, v], right: [u, v]}, ...} '
            '(px, box centres); empty = find the markers in the first frame',
        )
        self.boxes = load_boxes(self.boxes_file) if self.boxes_file else None
        self.still_frames = d('still_frames', 30, 'frames of still water at the start, for the z = 0 plane')
        if self.still_frames < 1:
            raise ValueError(f'still_frames must be >= 1, got {self.still_frames}')
        self.tracker: MarkerTracker | None = None
        self._plane_tried = False  # the still-water plane is fitted once, after still_frames frames
        self.info: CameraInfo | None = None
        # the first pair often arrives before the camera_info: it waits for it instead of being lost
        self._waiting_for_info = AwaitingInfo()
        self.sync = input_synchronizer(self)
        self.drops = InputDrops(self)
        self.frames = 0
        transport = d(
            'image_transport',
            'auto',
            "'raw' (tank/*/image_raw), 'compressed' (tank/*/image_raw/compressed, JPEG/PNG) or 'auto': "
            'both, the first to arrive is used',
        )
        if transport not in ('auto', 'raw', 'compressed'):
            raise ValueError(f"image_transport must be 'auto', 'raw' or 'compressed', got {transport!r}")
        self.transport: str | None = None if transport == 'auto' else transport
        sensor = sensor_input_qos(self)
        for side in ('left', 'right'):
            if transport in ('auto', 'raw'):
                self.create_subscription(
                    Image, f'tank/{side}/image_raw', lambda m, s=side: self._on_image(s, m), sensor
                )
            if transport in ('auto', 'compressed'):
                self.create_subscription(
                    CompressedImage,
                    f'tank/{side}/image_raw/compressed',
                    lambda m, s=side: self._on_image(s, m),
                    sensor,
                )
        self.create_subscription(CameraInfo, 'tank/right/camera_info', self._on_info, sensor)
        self.pub = self.create_publisher(MarkerArray, 'tank/markers', stage_qos(self, 50))

    def _params(self, small: bool) -> TrackerParams:
        """The tracker's parameters: small-marker or full-size defaults, with the overrides."""
        base = TrackerParams.small_images() if small else TrackerParams()
        o = self.overrides
        hsv = HSVThresholds(
            hue_max_low=o['hue_max_low'],
            hue_min_high=o['hue_min_high'],
            sat_min=o['sat_min'],
            val_min=o['val_min'],
            val_max=o['val_max'],
        )
        params = dataclasses.replace(
            base, hsv=hsv, max_gap=o['max_gap'], epipolar_tol_px=o['epipolar_tol_px'], hough=o['hough']
        )
        params.validate()
        return params

    def _on_info(self, msg: CameraInfo) -> None:
        self.info = msg
        for left, right in self._waiting_for_info.release():
            self._process(left, right)

    @property
    def topic(self) -> str:
        """The left image topic in use (named in drop counts and warnings)."""
        return 'tank/left/image_raw' + ('/compressed' if self.transport == 'compressed' else '')

    def _on_image(self, side: str, msg: Image | CompressedImage) -> None:
        transport = 'compressed' if isinstance(msg, CompressedImage) else 'raw'
        if self.transport is None:
            self.transport = transport
            self.get_logger().info(f'taking {transport} images ({self.topic})')
        elif transport != self.transport:
            self.drops.drop(
                f'tank/{side}/image_raw' + ('/compressed' if transport == 'compressed' else ''),
                f'{self.transport} images arrive too; using those',
            )
            return
        stamp = stamp_ns(msg.header.stamp)
        pair = add_to_pair(self.sync, self.drops, self.topic, side, stamp, msg)
        if pair is None:
            return
        if self.info is None:
            if self._waiting_for_info.hold((pair.left, pair.right)):
                self.drops.drop(self.topic, 'no tank/right/camera_info yet')
            return
        self._process(pair.left, pair.right)

    def _frame_missing(self, stamp: int, reason: str) -> None:
        """A pair that came but cannot be used: counted, and a missing frame for the tracker (its
        markers are interpolated over a short gap, LOST over a long one), so not invisible."""
        if self.tracker is None or self.tracker.tracks is None:
            self.drops.drop(self.topic, f'{reason} (before the markers were found)')
            return
        self.drops.drop(self.topic, f'{reason}; counted as a missing frame')
        self._fill_missing(stamp)
        self.tracker.skip(stamp)
        self._frame_done()

    def _fill_missing(self, stamp: int) -> None:
        missing = self.tracker.fill_missing_frames(stamp)
        if missing:
            self.drops.drop(self.topic, f'{missing} frame(s) never arrived; counted as missing')
            self.frames += missing

    def _process(self, left: Image | CompressedImage, right: Image | CompressedImage) -> None:
        topic = self.topic
        stamp = stamp_ns(left.header.stamp)
        try:
            if self.info is None:
                raise ValueError('no tank/right/camera_info yet')
            if self.tracker is None:
                if self.small == 'auto':
                    # a CompressedImage has no width: the camera_info's is the same
                    self.params = self._params(small=(self.info.width or getattr(left, 'width', 0)) < 1280)
                P = np.array(self.info.p, float).reshape(3, 4)
                names, left_boxes, right_boxes = self.boxes or (None, None, None)
                self.tracker = MarkerTracker(
                    P[:, :3], P, self.params, boxes_left=left_boxes, boxes_right=right_boxes, names=names
                )
            try:
                a, b = colour_to_rgb(left), colour_to_rgb(right)
                size = (self.info.width, self.info.height)
                if size != (0, 0) and (a.shape[1], a.shape[0]) != size:
                    raise ImageError(f'image is {a.shape[1]}x{a.shape[0]}, camera_info says {size[0]}x{size[1]}')
            except ImageError as exc:
                self._frame_missing(stamp, str(exc))
                return
            self._fill_missing(stamp)
            self.tracker.update(a, b, stamp)
        except ValueError as exc:
            self.drops.drop(topic, str(exc))
            return
        self._frame_done()

    def _frame_done(self) -> None:
        """One more frame recorded: fit the plane after the still frames, then publish."""
        self.frames += 1
        if self.frames >= self.still_frames and not self._plane_tried:
            self._plane_tried = True
            try:
                plane = self.tracker.calibrate_still_water(0, self.still_frames)
            except ValueError as exc:
                self.get_logger().error(f'no still-water plane, elevations stay NaN: {exc}')
            else:
                self.get_logger().info(
                    f'still-water plane fitted from {self.still_frames} frames of '
                    f'{self.tracker.n_markers} markers (rms {plane.rms_m * 1000:.1f} mm)'
                )
        if self.frames >= self.still_frames:
            self._publish_final()

    def _publish_final(self) -> None:
        series = self.tracker.pop_final()
        if series is None:
            return
        for k, stamp in enumerate(series.stamps_ns):
            out = MarkerArray(header=Header(stamp=time_from_ns(stamp), frame_id='tank'))
            for j, name in enumerate(series.names):
                lab = series.xyz_lab[k, j]
                out.markers.append(
                    MarkerObservation(
                        name=name,
                        status=int(series.status[k, j]),
                        u_left=float(series.uv_left[k, j, 0]),
                        v_left=float(series.uv_left[k, j, 1]),
                        u_right=float(series.uv_right[k, j, 0]),
                        v_right=float(series.uv_right[k, j, 1]),
                        radius_px=float(series.radius_px[j]) if len(series.radius_px) > j else math.nan,
                        position=Point(x=float(lab[0]), y=float(lab[1]), z=float(lab[2])),
                        elevation=float(series.elevation[k, j]),
                        failures=int(series.failures_left[j] + series.failures_right[j]),
                    )
                )
            self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    return run_node(TankMarkersNode, args, prog='tank_markers')


if __name__ == '__main__':
    sys.exit(main())
