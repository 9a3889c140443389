"""``./wave sim tank``: seed 000's Test C wave tank as a rosbag2 MCAP bag, with truth.

Topics (bag time = capture stamp):
  /tank/left/image_raw, /tank/right/image_raw       sensor_msgs/Image rgb8 (rectified), sensor QoS;
      with --image-format jpeg|png instead /tank/{left,right}/image_raw/compressed,
      sensor_msgs/CompressedImage (image_transport's compressed topic and format string)
  /tank/left/camera_info, /tank/right/camera_info   sensor_msgs/CameraInfo (right P: Tx = -fx B)
  /truth/markers      wave_stereo_msgs/MarkerArray: true sphere centres (lab frame "tank", m) and the
                      water elevation at each floating marker (what a perfect floating gauge reads)
  /truth/probe        geometry_msgs/PointStamped: the resistive gauge, x y its lab position, z the
                      elevation there (m)
The run starts with ``still_s`` seconds of still water (the recording a lab makes before the
wavemaker starts, from which the gauge node fits the still-water plane), then the waves.

Frames are rendered and written one at a time into 64 MB zstd chunks (BagWriter large_chunks):
memory does not grow with the length of the scene (docs/tank.md#streaming-tank-simulator).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from geometry_msgs.msg import Point, PointStamped
from rclpy.serialization import serialize_message
from std_msgs.msg import Header

from wave_perception.bag.bagio import BagWriter, reliable_qos, sensor_data_qos
from wave_perception.ros.images import (
    COMPRESSED_FORMATS,
    JPEG_CHROMA,
    array_to_compressed,
    array_to_image,
    camera_info_msg,
)
from wave_perception.ros.messages import time_from_ns as stamp
from wave_perception.sim.tank import TankScenario, TankSimulation
from wave_perception.stereo.calibration import CameraCalibration
from wave_stereo_msgs.msg import MarkerArray, MarkerObservation

IMAGE_FORMATS = ('raw', *COMPRESSED_FORMATS)  # --image-format choices


def image_topic(side: str, image_format: str) -> str:
    """The bag topic of one camera's images: image_raw, or image_transport's .../compressed."""
    base = f'/tank/{side}/image_raw'
    return base if image_format == 'raw' else f'{base}/compressed'


def _calibration(frame, which: str, frame_id: str) -> CameraCalibration:
    K = frame.K_left if which == 'left' else frame.K_right
    P = frame.P_left if which == 'left' else frame.P_right
    h, w = frame.left.shape[:2]
    return CameraCalibration(
        w, h, np.asarray(K, float), np.zeros(5), np.eye(3), np.asarray(P, float), camera_name=frame_id
    )


def write_tank_bag(
    scenario: TankScenario,
    out: Path,
    still_s: float = 1.0,
    progress: bool = True,
    image_format: str = 'raw',
    jpeg_quality: int = 95,
    jpeg_chroma: str = '444',
) -> dict[str, int]:
    """Render ``still_s`` s of still water then the scenario into the bag ``out``; topic counts.

    ``image_format`` 'raw' (sensor_msgs/Image rgb8) or 'jpeg'/'png' (CompressedImage,
    ``jpeg_quality`` 1..100, ``jpeg_chroma`` '444' or '420'). Frames are written as they are rendered.
    """
    if still_s < 0:
        raise ValueError(f'still must be >= 0 s, got {still_s}')
    if image_format not in IMAGE_FORMATS:
        raise ValueError(f'image format must be one of {", ".join(IMAGE_FORMATS)}, got {image_format!r}')
    if not (1 <= jpeg_quality <= 100):
        raise ValueError(f'JPEG quality must lie in 1..100, got {jpeg_quality}')
    n_still = int(round(still_s * scenario.fps))
    dt_ns = round(1e9 / scenario.fps)
    runs = []
    if n_still:
        runs.append((TankSimulation(scenario.still()), n_still, 0))
    runs.append((TankSimulation(scenario), scenario.n_frames, n_still * dt_ns))
    total = n_still + scenario.n_frames
    sensor, reliable = [sensor_data_qos()], [reliable_qos()]
    image_type = 'sensor_msgs/msg/Image' if image_format == 'raw' else 'sensor_msgs/msg/CompressedImage'
    left_topic, right_topic = image_topic('left', image_format), image_topic('right', image_format)

    def image_msg(array, header):
        if image_format == 'raw':
            return array_to_image(array, 'rgb8', header)
        return array_to_compressed(array, 'rgb8', image_format, jpeg_quality, header, jpeg_chroma)

    started = time.perf_counter()
    with BagWriter(out, compress=True, large_chunks=True) as bag:
        for topic in (left_topic, right_topic):
            bag.add_topic(topic, image_type, sensor)
        for side in ('left', 'right'):
            bag.add_topic(f'/tank/{side}/camera_info', 'sensor_msgs/msg/CameraInfo', sensor)
        bag.add_topic('/truth/markers', 'wave_stereo_msgs/msg/MarkerArray', reliable)
        bag.add_topic('/truth/probe', 'geometry_msgs/msg/PointStamped', reliable)
        done = 0
        for sim, n, shift_ns in runs:
            for frame in sim.frames(n, copy=False):
                t_ns = frame.stamp_ns + shift_ns
                lh = Header(stamp=stamp(t_ns), frame_id='tank_left_optical')
                rh = Header(stamp=stamp(t_ns), frame_id='tank_right_optical')
                th = Header(stamp=stamp(t_ns), frame_id='tank')
                bag.write(left_topic, t_ns, serialize_message(image_msg(frame.left, lh)))
                bag.write(right_topic, t_ns, serialize_message(image_msg(frame.right, rh)))
                bag.write(
                    '/tank/left/camera_info',
                    t_ns,
                    serialize_message(camera_info_msg(_calibration(frame, 'left', lh.frame_id).camera_info(), lh)),
                )
                bag.write(
                    '/tank/right/camera_info',
                    t_ns,
                    serialize_message(camera_info_msg(_calibration(frame, 'right', rh.frame_id).camera_info(), rh)),
                )
                truth = MarkerArray(header=th)
                for i, (xyz, eta) in enumerate(zip(frame.marker_xyz, frame.marker_eta)):
                    truth.markers.append(
                        MarkerObservation(
                            name=f'M{i + 1}',
                            status=MarkerObservation.STATUS_MEASURED
                            if frame.visible[i]
                            else MarkerObservation.STATUS_LOST,
                            position=Point(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
                            elevation=float(eta),
                            u_left=float(frame.marker_uv_left[i, 0]),
                            v_left=float(frame.marker_uv_left[i, 1]),
                            u_right=float(frame.marker_uv_right[i, 0]),
                            v_right=float(frame.marker_uv_right[i, 1]),
                            radius_px=float(frame.marker_radius_px[i]),
                        )
                    )
                bag.write('/truth/markers', t_ns, serialize_message(truth))
                bag.write(
                    '/truth/probe',
                    t_ns,
                    serialize_message(
                        PointStamped(
                            header=th,
                            point=Point(
                                x=float(frame.probe_xy[0]), y=float(frame.probe_xy[1]), z=float(frame.probe_eta)
                            ),
                        )
                    ),
                )
                done += 1
                if progress and (done % 300 == 0 or done == total):
                    rate = done / max(time.perf_counter() - started, 1e-9)
                    print(f'wave sim tank: frame {done}/{total} ({rate:.1f} frames/s)', file=sys.stderr)
        counts = dict(bag.counts)
    return counts


def tank_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(
        prog='wave sim tank',
        description="Simulate seed 000's Test C wave tank (nine "
        'red floating markers, two cameras 4 m up) into a rosbag2 MCAP bag with truth.',
    )
    p.add_argument('--hs', type=float, default=0.10, help='significant wave height, m (default 0.10)')
    p.add_argument('--tp', type=float, default=1.0, help='peak period, s (default 1.0)')
    p.add_argument('--gamma', type=float, default=3.3, help='JONSWAP peak enhancement')
    p.add_argument('--depth', type=float, default=0.32, help='water depth, m (default 0.32)')
    p.add_argument('--duration', type=float, default=10.0, help='s of waves (default 10)')
    p.add_argument('--still', type=float, default=1.0, help='s of still water before the waves (default 1)')
    p.add_argument('--rate', type=float, default=30.0, help='frame rate, Hz (default 30)')
    p.add_argument('--small', action='store_true', help='960x540 images instead of 1920x1080')
    p.add_argument('--noise', type=float, default=2.0, help='sensor noise, grey levels 1-sigma (default 2)')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument(
        '--image-format',
        choices=IMAGE_FORMATS,
        default='raw',
        help='raw: sensor_msgs/Image rgb8; jpeg or png: sensor_msgs/CompressedImage on .../image_raw/compressed',
    )
    p.add_argument('--jpeg-quality', type=int, default=95, help='JPEG quality 1..100 (default 95)')
    p.add_argument(
        '--jpeg-chroma',
        choices=JPEG_CHROMA,
        default='444',
        help="JPEG chroma subsampling (default 444; 420, image_transport's, costs accuracy: docs/tank.md)",
    )
    p.add_argument(
        '--temporal-noise',
        choices=('patches', 'full'),
        default='patches',
        help='fresh sensor noise per frame only around the markers (default, fast) or over the whole frame '
        '(as a real camera: bags compress far less)',
    )
    p.add_argument('--out', type=Path, required=True, help='bag directory to create')
    args = p.parse_args(argv)
    if args.out.exists():
        raise ValueError(f'{args.out}: exists already, not overwriting')
    if not (1 <= args.jpeg_quality <= 100):
        raise ValueError(f'--jpeg-quality must lie in 1..100, got {args.jpeg_quality}')
    scenario = TankScenario(
        hs_m=args.hs,
        tp_s=args.tp,
        gamma=args.gamma,
        depth_m=args.depth,
        duration_s=args.duration,
        fps=args.rate,
        small=args.small,
        noise_sigma=args.noise,
        temporal_noise=args.temporal_noise,
        seed=args.seed,
        start_ns=1_767_225_600_000_000_000,
    )
    started = time.perf_counter()
    counts = write_tank_bag(
        scenario,
        args.out,
        args.still,
        image_format=args.image_format,
        jpeg_quality=args.jpeg_quality,
        jpeg_chroma=args.jpeg_chroma,
    )
    elapsed = time.perf_counter() - started
    size = sum(f.stat().st_size for f in args.out.iterdir()) / 1e6
    frames = max(counts.values(), default=0)
    print(
        f'wrote {args.out} ({size:.1f} MB, {frames} frames in {elapsed:.0f} s, {frames / max(elapsed, 1e-9):.1f} '
        'frames/s): ' + ', '.join(f'{t} {n}' for t, n in sorted(counts.items()))
    )
    return 0
