"""wave_lines: Hough wave-crest lines in the disparity map (thin adapter of waves.lines).

Subscribes to ``stereo/disparity`` and ``stereo/confidence`` (paired by stamp), ``horizon``,
``imu/data`` and both ``camera_info`` topics (intrinsics, and which way the baseline runs);
with ``source: rgb`` also ``stereo/left/image_raw``. Publishes ``waves/lines``
(wave_stereo_msgs/WaveLineArray, reliable, depth 10) with the disparity's header.

Motion reference (``reference`` parameter; chosen by motion_reference.MotionReference):
``horizon`` uses the detected horizon of the same frame; ``imu`` the IMU attitude at the frame's
capture time (clock offset and camera mounting from the camera-IMU calibration parameters);
``auto`` (default) the horizon when there is a fresh valid one, else the IMU, else the nominal
camera attitude, saying so once per change.
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from dataclasses import replace

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, Imu
from stereo_msgs.msg import DisparityImage

from wave_perception import jit
from wave_perception.geometry.sea_plane import (
    DEFAULT_CAMERA_HEIGHT_M,
    CameraHeightFilter,
    CameraModel,
    attitude_from_horizon,
    camera_height_from_disparity,
)
from wave_perception.ros.images import disparity_to_array, image_to_array, to_gray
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
from wave_perception.ros.qos import input_queue_depth, sensor_input_qos, stage_qos
from wave_perception.waves.lines import WaveLineDetector, WaveLineParams, camera_from_projections, warm_up
from wave_perception.waves.motion_reference import HorizonWait, MotionReference
from wave_stereo_msgs.msg import HorizonLine, TrackedWaveArray, WaveLine, WaveLineArray

PARAM_DESCRIPTIONS = {
    'canny_high': 'upper Canny hysteresis threshold on 8-bit images',
    'merge_theta_deg': 'deg, largest angle between collinear segments that are merged',
    'drop_holes_touching_horizon': 'with a horizon, also drop invalid regions that reach it',
    'edge_orientation_tol_deg': 'deg, confidence/rgb: keep edges whose gradient is this close to the horizon normal',
    'max_lines': 'most lines published per frame (longest first)',
    'direction_filter': 'reject lines far from the tracked dominant crest direction (seed 001)',
    'disparity_min_samples': 'valid disparity samples below a line needed for a disparity range',
    'ridge_prominence_m': 'm, disparity source: also mark crest ridges that hide no water, elevation maxima '
    'standing this far above the troughs on both sides along a column (0 = off)',
}
#: frames kept waiting for their horizon at most (then the oldest goes on without)
MAX_WAITING_FRAMES = 30
REFERENCES = {
    'none': TrackedWaveArray.REFERENCE_NONE,
    'horizon': TrackedWaveArray.REFERENCE_HORIZON,
    'imu': TrackedWaveArray.REFERENCE_IMU,
}


class WaveLinesNode(Node):
    """Disparity (+ confidence, horizon, IMU) in, WaveLineArray out."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('wave_lines', **node_kwargs)
        values = declare_parameters_from(self, WaveLineParams(), PARAM_DESCRIPTIONS)
        self.params = WaveLineParams(**values)
        self.params.validate()

        def d(name, default, text):
            return declare_parameter(self, name, default, text)

        self.camera_height = d(
            'camera_height',
            0.0,
            'm, optical centre of the left camera above mean water; 0 = estimated from the sea plane in the '
            'disparity and the motion reference (median of the last camera_height_frames frames)',
        )
        self.height_filter = None
        if self.camera_height <= 0:
            self.height_filter = CameraHeightFilter(
                d('camera_height_frames', 50, 'frames whose camera height estimates are pooled (median)')
            )
        self.nominal_roll = math.radians(d('nominal_roll_deg', 0.0, 'deg, camera roll on a calm sea'))
        self.nominal_pitch = math.radians(
            d('nominal_pitch_deg', -8.0, 'deg, camera pitch on a calm sea (positive = looking up)')
        )
        backlog = input_queue_depth(self) + MAX_WAITING_FRAMES  # frames that can wait behind a replay's backlog
        self.motion = MotionReference(
            d('reference', 'auto', "'auto', 'horizon', 'imu' or 'none': how boat motion is removed"),
            d('horizon_max_age', 0.15, 's, a horizon older than this (vs the frame) is stale'),
            d('camera_imu_roll_offset', 0.0, 'rad, camera body roll in the IMU body'),
            d(
                'camera_imu_pitch_offset',
                math.radians(8.0),
                'rad, camera body pitch in the IMU body (positive = camera looks down)',
            ),
            int(d('camera_imu_time_offset', 0.0, 's, IMU clock minus camera clock') * 1e9),
            # as many horizons as frames can wait behind a backlog, IMU samples for ten times that
            horizons=backlog,
            imu_samples=10 * backlog,
        )
        # frames whose horizon has not come yet: (disparity, confidence)
        self.waiting = HorizonWait(
            self.motion,
            d(
                'horizon_wait',
                0.2,
                's (wall clock), longest a frame waits for its horizon before it falls back '
                'to the IMU; a bag replay sets more',
            ),
            MAX_WAITING_FRAMES,
            d(
                'expect_horizon',
                False,
                'wait for the first horizon even before a horizon publisher is discovered '
                '(a replay of a graph with a horizon node); dropped after one wait times out',
            ),
        )
        self.detector = WaveLineDetector(self.params)
        self.drops = InputDrops(self)
        self.sync = input_synchronizer(self)
        self.infos: dict[str, CameraInfo | None] = {'left': None, 'right': None}
        # frames that come before both camera_infos (best effort, and on other topics than the
        # disparity) wait for them, in order, instead of being lost at the start of a replay
        self._waiting_for_info = AwaitingInfo(maxlen=10)
        sensor = sensor_input_qos(self)
        # left images for source 'rgb', kept as long as a disparity frame can lag behind them
        self.images: deque[Image] = deque(maxlen=backlog)
        self.last_stamp = -1
        self._said_reference: str | None = None
        self._said_height = False
        reliable = stage_qos(self, 10)
        self.create_subscription(
            DisparityImage, 'stereo/disparity', lambda m: self._pair('left', stamp_ns(m.header.stamp), m), reliable
        )
        if self.params.source != 'rgb':
            self.create_subscription(
                Image, 'stereo/confidence', lambda m: self._pair('right', stamp_ns(m.header.stamp), m), reliable
            )
        else:
            self.create_subscription(Image, 'stereo/left/image_raw', lambda m: self.images.append(m), sensor)
        self.create_subscription(HorizonLine, 'horizon', self._on_horizon, reliable)
        # checks the waiting frames' timeouts; runs only while a frame waits (a 50 Hz rclpy timer
        # alone kept an idle node at a tenth of a core)
        self.flush_timer = self.create_timer(0.02, self._flush_waiting)
        self.flush_timer.cancel()
        self.create_subscription(Imu, 'imu/data', self._on_imu, sensor)
        self.create_subscription(CameraInfo, 'stereo/left/camera_info', lambda m: self._on_info('left', m), sensor)
        self.create_subscription(CameraInfo, 'stereo/right/camera_info', lambda m: self._on_info('right', m), sensor)
        # compile (or load) the numba kernels now, not on the first frame (~15 s uncached): after the
        # subscriptions, whose queues hold the frames that come meanwhile, and before the publisher,
        # which a replay waits for
        warm_s = warm_up(self.params)
        note = ''
        if not jit.cache_available:
            note = ' (no writable numba cache: compiled at every start; set NUMBA_CACHE_DIR)'
        elif warm_s > 3.0:
            note = ' (compiled; cached for the next start)'
        self.get_logger().info(f'wave-line kernels ready in {warm_s:.1f} s{note}')
        self.pub = self.create_publisher(WaveLineArray, 'waves/lines', reliable)

    def _on_info(self, side: str, msg: CameraInfo) -> None:
        self.infos[side] = msg
        if None not in self.infos.values():
            for disparity, confidence in self._waiting_for_info.release():
                self._submit(disparity, confidence)

    def _on_horizon(self, msg: HorizonLine) -> None:
        self.motion.add_horizon(stamp_ns(msg.header.stamp), msg.slope, msg.intercept, msg.valid)
        self.waiting.horizon_arrived()
        self._flush_waiting()

    def _submit(self, disparity: DisparityImage, confidence: Image | None) -> None:
        """Process a frame now, or keep it (in order) until both camera_infos and its horizon have come."""
        if None in self.infos.values():
            if self._waiting_for_info.hold((disparity, confidence)):
                self.drops.drop('stereo/disparity', 'no stereo camera_info received yet')
            return
        self.waiting.add(stamp_ns(disparity.header.stamp), (disparity, confidence), time.monotonic())
        self._flush_waiting()

    def _flush_waiting(self) -> None:
        """Process the waiting frames, oldest first, whose horizon has come or waited too long.

        The horizon node usually publishes before the slower disparity node; when it lags, a
        frame would otherwise fall back to the IMU depending on the machine's load.
        """
        if not self.waiting:
            self.flush_timer.cancel()
            return
        had_first = self.waiting.expect_first
        ready = self.waiting.release(time.monotonic(), self.count_publishers('horizon') > 0)
        if had_first and self.waiting.gave_up_first:
            self.get_logger().warning(
                f'no horizon within {self.waiting.wait_s:g} s of a frame: no longer waiting for the first one'
            )
        for disparity, confidence in ready:
            self._process(disparity, confidence)
        if not self.waiting:
            self.flush_timer.cancel()
        elif self.flush_timer.is_canceled():
            self.flush_timer.reset()

    def _on_imu(self, msg: Imu) -> None:
        q = msg.orientation
        if not all(math.isfinite(x) for x in (q.x, q.y, q.z, q.w)):
            self.drops.drop('imu/data', 'non-finite orientation')
            return
        self.motion.add_imu(stamp_ns(msg.header.stamp), (q.x, q.y, q.z, q.w))

    def _pair(self, side: str, stamp: int, msg) -> None:
        if self.params.source == 'rgb':
            self._submit(msg, None)
            return
        pair = add_to_pair(self.sync, self.drops, 'stereo/disparity', side, stamp, msg)
        if pair is not None:
            self._submit(pair.left, pair.right)

    def _camera(self, disparity: DisparityImage) -> CameraModel:
        left, right = self.infos['left'], self.infos['right']
        if left is None:
            raise ValueError('no stereo/left/camera_info yet')
        height = self.camera_height
        if self.height_filter is not None:
            height = self.height_filter.value if math.isfinite(self.height_filter.value) else DEFAULT_CAMERA_HEIGHT_M
        return camera_from_projections(
            left.p, None if right is None else right.p, disparity.t, height, self.nominal_roll, self.nominal_pitch
        )

    def _estimate_height(self, camera: CameraModel, disp: np.ndarray, horizon) -> CameraModel:
        """The camera with its height updated from this frame's sea plane (camera_height 0)."""
        if self.height_filter is None:
            return camera
        roll, pitch = (
            attitude_from_horizon(*horizon, camera)
            if horizon is not None
            else (camera.nominal_roll, camera.nominal_pitch)
        )
        self.height_filter.add(camera_height_from_disparity(disp, camera, roll, pitch))
        if not math.isfinite(self.height_filter.value):
            return camera
        if not self._said_height:
            self.get_logger().info(f'camera height estimated from the sea plane: {self.height_filter.value:.2f} m')
            self._said_height = True
        return replace(camera, camera_height=self.height_filter.value)

    def _process(self, disparity: DisparityImage, confidence: Image | None) -> None:
        topic = 'stereo/disparity'
        stamp = stamp_ns(disparity.header.stamp)
        if stamp <= self.last_stamp:
            self.drops.drop(topic, 'frame out of order (stamp not newer than the last)')
            return
        try:
            camera = self._camera(disparity)
            disp = disparity_to_array(disparity)
            conf = image_to_array(confidence) if confidence is not None else None
            used, horizon = self.motion.select(stamp, camera)
            camera = self._estimate_height(camera, disp, horizon)
            if used != self._said_reference:
                text = {
                    'horizon': 'using the detected horizon as the motion reference',
                    'imu': 'no fresh horizon: using the IMU attitude as the motion reference',
                    'none': 'no horizon and no IMU: lines above the horizon are not removed and '
                    'ranges use the nominal camera attitude',
                }[used]
                self.get_logger().info(text) if used == 'horizon' else self.get_logger().warning(text)
                self._said_reference = used
            if self.params.source == 'disparity':
                image, mask = disp, conf
            elif self.params.source == 'confidence':
                if conf is None:
                    raise ValueError('source confidence needs stereo/confidence')
                image, mask = conf, None
            else:
                match = [m for m in self.images if stamp_ns(m.header.stamp) == stamp]
                if not match:
                    raise ValueError('no left image with the disparity stamp')
                image, mask = to_gray(image_to_array(match[0]), match[0].encoding), None
            result = self.detector.detect(
                image, mask, camera=camera, horizon=horizon, stamp_s=stamp / 1e9, disparity=disp
            )
        except ValueError as exc:
            self.drops.drop(topic, str(exc))
            return
        self.last_stamp = stamp
        out = WaveLineArray(
            header=disparity.header,
            source=int(result.source),
            dominant_theta=float(result.dominant_theta),
            horizon_used=bool(result.horizon_used),
            reference=REFERENCES[used],
            camera_height=float(result.camera_height),
        )
        out.lines = [
            WaveLine(
                u1=float(ln.u1),
                v1=float(ln.v1),
                u2=float(ln.u2),
                v2=float(ln.v2),
                rho=float(ln.rho),
                theta=float(ln.theta),
                range=float(ln.range),
                range_std=float(ln.range_std),
                bearing=float(ln.bearing),
                range_source=int(ln.range_source),
                occlusion_area=float(ln.occlusion_area),
                size_class=int(ln.size_class),
                score=float(ln.score),
                crest_height=float(ln.crest_height),
                track_range=float(ln.track_range),
            )
            for ln in result.lines
        ]
        self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    return run_node(WaveLinesNode, args, prog='wave_lines')


if __name__ == '__main__':
    sys.exit(main())
