"""``./wave calibrate camera-imu --bag BAG --json OUT.json [--params OUT.yaml]``.

Reads the horizon (the bag's ``/horizon`` if a graph run recorded it, else detected here from
``/stereo/left/image_raw`` with the intrinsics of ``/stereo/left/camera_info``) and the IMU
(``/imu/data``) of a recording, aligns them (:mod:`horizon_imu.camera_imu`) and writes the
result as JSON and as a ROS parameter file that the nodes load.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CameraInfo, Image, Imu

from horizon_imu.camera_imu import align
from horizon_imu.horizon import HorizonDetector, HorizonParams
from wave_perception.bag.bagio import bag_topics, open_bag
from wave_perception.ros.images import image_to_array, to_gray
from wave_perception.ros.messages import stamp_ns
from wave_stereo_msgs.msg import HorizonLine


def read_recording(
    bag: str,
    horizon_topic: str = '/horizon',
    image_topic: str = '/stereo/left/image_raw',
    info_topic: str = '/stereo/left/camera_info',
    imu_topic: str = '/imu/data',
):
    """(t_cam s, roll, pitch, t_imu s, quats, horizon source) from a bag."""
    reader = open_bag(bag)
    topics = bag_topics(reader)
    if imu_topic not in topics:
        raise ValueError(f'{bag}: no {imu_topic} topic')
    use_recorded = horizon_topic in topics
    if not use_recorded and image_topic not in topics:
        raise ValueError(f'{bag}: neither {horizon_topic} nor {image_topic} to get the horizon from')
    t_cam, roll, pitch, t_imu, quat = [], [], [], [], []
    detector = None
    wanted = {imu_topic, horizon_topic if use_recorded else image_topic, info_topic}
    conns = [c for c in reader.connections if c.topic in wanted]
    for conn, _, data in reader.messages(connections=conns):
        if conn.topic == imu_topic:
            m = deserialize_message(bytes(data), Imu)
            t_imu.append(stamp_ns(m.header.stamp) / 1e9)
            quat.append((m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w))
        elif conn.topic == info_topic and detector is None and not use_recorded:
            info = deserialize_message(bytes(data), CameraInfo)
            detector = HorizonDetector(HorizonParams(fx=info.p[0], fy=info.p[5], cx=info.p[2], cy=info.p[6]))
        elif use_recorded and conn.topic == horizon_topic:
            h = deserialize_message(bytes(data), HorizonLine)
            if h.valid:
                t_cam.append(stamp_ns(h.header.stamp) / 1e9)
                roll.append(h.roll)
                pitch.append(h.pitch)
        elif not use_recorded and conn.topic == image_topic:
            if detector is None:
                continue  # camera_info comes with every frame; wait for it
            img = deserialize_message(bytes(data), Image)
            t = stamp_ns(img.header.stamp) / 1e9
            result = detector.detect(to_gray(image_to_array(img), img.encoding), t)
            if result.valid:
                t_cam.append(t)
                roll.append(result.roll)
                pitch.append(result.pitch)
    order = np.argsort(t_imu)
    return (
        np.array(t_cam),
        np.array(roll),
        np.array(pitch),
        np.array(t_imu)[order],
        np.array(quat)[order],
        horizon_topic if use_recorded else f'detected in {image_topic}',
    )


def write_params(path: Path, result) -> None:
    """A ROS 2 parameter file (any node) with the alignment, in rad and s."""
    path.write_text(
        '# Camera-IMU alignment written by ./wave calibrate camera-imu (rad, s).\n'
        '# R_imu_cam = Rz(yaw) Ry(pitch) Rx(roll); IMU clock = camera clock + time_offset.\n'
        '/**:\n  ros__parameters:\n'
        f'    camera_imu_roll_offset: {result.roll_offset:.9f}\n'
        f'    camera_imu_pitch_offset: {result.pitch_offset:.9f}\n'
        f'    camera_imu_time_offset: {result.time_offset:.6f}\n'
    )


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog='wave calibrate camera-imu',
        description='Estimate the camera '
        'mounting roll/pitch relative to the IMU and the camera-IMU clock offset '
        'by comparing horizon-derived attitude with IMU attitude.',
    )
    parser.add_argument('--bag', required=True, help='recording with /imu/data and /horizon or the left images')
    parser.add_argument('--json', type=Path, help='write the result as JSON')
    parser.add_argument('--params', type=Path, help='write a ROS parameter file (default: next to --json)')
    parser.add_argument('--max-offset', type=float, default=0.5, help='largest clock offset searched, s')
    args = parser.parse_args(argv)
    t_cam, roll, pitch, t_imu, quat, source = read_recording(args.bag)
    result = align(t_cam, roll, pitch, t_imu, quat, args.max_offset)
    out = {**result.to_json(), 'horizon_source': source}
    print(
        f'camera-IMU alignment from {result.n_frames} horizon frames ({source}):\n'
        f'  roll offset  {out["roll_offset_deg"]:+.3f} deg\n'
        f'  pitch offset {out["pitch_offset_deg"]:+.3f} deg (positive = camera looks down)\n'
        f'  clock offset {result.time_offset * 1000:+.1f} ms (IMU minus camera)\n'
        f'  correlation {result.correlation:.3f}, residual {out["residual_rms_deg"]:.3f} deg rms'
    )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    params = args.params or (args.json.with_suffix('.params.yaml') if args.json else None)
    if params:
        write_params(params, result)
        print(f'wrote {params}' + (f' and {args.json}' if args.json else ''))
    return 0 if math.isfinite(result.roll_offset) else 2
