"""Write simulated scenes as rosbag2 MCAP bags: the topics a real rig publishes, plus truth.

Sea bag topics (bag time = capture stamp):
  /stereo/left/image_raw, /stereo/right/image_raw   sensor_msgs/Image rgb8 or mono8 (rectified), sensor QoS
  /stereo/left/camera_info, /stereo/right/camera_info  sensor_msgs/CameraInfo (right P: Tx = -fx B)
  /imu/data                       sensor_msgs/Imu, ENU/FLU as MAVROS publishes, IMU clock
  /truth/disparity                sensor_msgs/Image 32FC1, left image, px, NaN = no truth (sky);
                                  quantised to 1/64 px (error <= 0.008 px) so that it compresses
  /truth/occlusion                sensor_msgs/Image mono8, 255 = left pixel hidden from the other camera
  /truth/waves                    wave_stereo_msgs/TruthWaveArray (waves on the track, crests in the image)
  /truth/attitude                 geometry_msgs/Vector3Stamped, boat roll, pitch, yaw (rad, base_link in world)
  /truth/horizon                  wave_stereo_msgs/HorizonLine, exact horizon of the left camera
  /truth/camera_imu               geometry_msgs/Vector3Stamped, x = roll, y = pitch (rad) of the camera
                                  body in the IMU body (R_imu_cam, REP-103 ZYX), z = IMU clock minus
                                  camera clock (s): what camera-IMU calibration must find
  /truth/bow                      wave_stereo_msgs/TruthBow at BOW_RATE_HZ: the sea surface under the bow
                                  from the sea's physics, the water an impact is judged by
and, next to the bag, ``imu.tlog`` with the same IMU samples as MAVLink.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Quaternion, Vector3, Vector3Stamped
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu
from std_msgs.msg import Header

from wave_perception.bag.bagio import BagWriter, reliable_qos, sensor_data_qos
from wave_perception.ros.images import array_to_image, camera_info_msg
from wave_perception.ros.messages import time_from_ns as stamp
from wave_perception.sim.imu import ImuParams, measure, write_tlog
from wave_perception.sim.sea import SeaSimulation, SimFrame
from wave_stereo_msgs.msg import HorizonLine, TruthBow, TruthCrest, TruthWave, TruthWaveArray


def camera_in_imu(rig, imu: ImuParams) -> tuple[float, float]:
    """Roll and pitch (rad, REP-103 ZYX) of the camera body (FLU, x along the optical axis)
    in the IMU body: R_imu_cam = R_base_imu^T R_base_optical R_optical_body."""
    from wave_perception.sim.camera import R_BASE_OPTICAL_LEVEL, euler_from_matrix

    R_imu_cam = imu.R_base_imu.T @ rig.R_base_optical @ R_BASE_OPTICAL_LEVEL.T
    roll, pitch, _ = euler_from_matrix(R_imu_cam)
    return roll, pitch


def camera_attitude(R_world_optical: np.ndarray) -> tuple[float, float]:
    """(roll, pitch) rad of an optical frame, in the horizon message's convention.

    World up in the optical frame is n = (-sin r cos p, -cos r cos p, sin p); roll > 0 =
    right side down, pitch > 0 = optical axis above the horizontal.
    """
    n = R_world_optical.T @ np.array([0.0, 0.0, 1.0])
    return math.atan2(-n[0], -n[1]), math.asin(max(-1.0, min(1.0, n[2])))


def _encode(rgb: np.ndarray, encoding: str) -> np.ndarray:
    if encoding == 'rgb8':
        return rgb
    import cv2

    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def truth_waves_msg(frame: SimFrame, header: Header, start_stamp_ns: int) -> TruthWaveArray:
    msg = TruthWaveArray(header=header, heave=float(frame.heave), surface_elevation=float(frame.surface_elevation))
    for w in frame.truth_waves:
        arrives = bool(np.isfinite(w.arrival_time))
        msg.waves.append(
            TruthWave(
                id=int(w.id),
                range=float(w.range),
                crest_elevation=float(w.crest_elevation),
                height=float(w.height),
                closing_speed=float(w.closing_speed),
                time_to_impact=float(w.time_to_impact) if arrives else math.nan,
                arrival_time=stamp(start_stamp_ns + round(w.arrival_time * 1e9)) if arrives else Time(),
                arrives=arrives,
            )
        )
    for c in frame.crests:
        msg.crests.append(
            TruthCrest(
                wave_id=int(c.wave_id),
                u1=float(c.u1),
                v1=float(c.v1),
                u2=float(c.u2),
                v2=float(c.v2),
                range=float(c.range),
                bearing=float(c.bearing),
                crest_elevation=float(c.crest_elevation),
                height=float(c.height),
                length=float(c.length),
                shadow_length=float(c.shadow_length),
                shadow_length_other=float(c.shadow_length_other),
                occluded_px=int(c.occluded_px),
                hides_water=bool(c.hides_from_other),
            )
        )
    return msg


def imu_msg(meas, i: int, frame_id: str = 'base_link') -> Imu:
    msg = Imu(header=Header(stamp=stamp(int(meas.stamp_ns[i])), frame_id=frame_id))
    x, y, z, w = (float(v) for v in meas.quat_enu_flu[i])
    msg.orientation = Quaternion(x=x, y=y, z=z, w=w)
    msg.angular_velocity = Vector3(
        x=float(meas.gyro_flu[i, 0]), y=float(meas.gyro_flu[i, 1]), z=float(meas.gyro_flu[i, 2])
    )
    msg.linear_acceleration = Vector3(
        x=float(meas.accel_flu[i, 0]), y=float(meas.accel_flu[i, 1]), z=float(meas.accel_flu[i, 2])
    )
    # MAVROS defaults (orientation 1 rad, gyro 0.02 deg/s, accel 0.0003 m/s^2), as diagonals
    for cov, sd in (
        (msg.orientation_covariance, 1.0),
        (msg.angular_velocity_covariance, 0.000349065850398866),
        (msg.linear_acceleration_covariance, 0.0003),
    ):
        cov[0] = cov[4] = cov[8] = sd * sd
    return msg


#: truth disparity resolution (px); rendering noise below it only costs bag size
DISPARITY_QUANTUM = 1.0 / 64.0
#: Hz, samples of the sea under the bow (a 2.5 s wave's crest to within 1 % of its period)
BOW_RATE_HZ = 50.0


def bow_msg(bow, i: int) -> TruthBow:
    return TruthBow(
        header=Header(stamp=stamp(int(bow.stamp_ns[i])), frame_id='world'),
        position=Point(x=float(bow.x[i]), y=float(bow.y[i]), z=float(bow.heave[i])),
        elevation=float(bow.elevation[i]),
        heave=float(bow.heave[i]),
        speed=float(bow.speed),
    )


def write_sea_bag(
    sim: SeaSimulation, out: Path, imu: ImuParams, encoding: str = 'rgb8', progress: bool = True
) -> dict[str, int]:
    """Render every frame of ``sim`` into the bag ``out`` (a new directory); returns topic counts.

    ``encoding``: 'rgb8' as rendered, or 'mono8' (luma) for small bags.
    """
    if encoding not in ('rgb8', 'mono8'):
        raise ValueError(f"encoding must be 'rgb8' or 'mono8', got {encoding!r}")
    sc = sim.scenario
    frame_left, frame_right = sim.rig.camera_info('left')['frame_id'], sim.rig.camera_info('right')['frame_id']
    truth_imu = sim.imu_samples(sc.t0, sc.t0 + sc.n_frames / sc.rate_hz, imu.rate_hz)
    meas = measure(truth_imu, imu, sc.start_stamp_ns)
    bow = sim.bow_samples(sc.t0, sc.t0 + sc.n_frames / sc.rate_hz, BOW_RATE_HZ)
    sensor, reliable = [sensor_data_qos()], [reliable_qos()]
    with BagWriter(out) as bag:
        for topic, msgtype, qos in (
            ('/stereo/left/image_raw', 'sensor_msgs/msg/Image', sensor),
            ('/stereo/right/image_raw', 'sensor_msgs/msg/Image', sensor),
            ('/stereo/left/camera_info', 'sensor_msgs/msg/CameraInfo', sensor),
            ('/stereo/right/camera_info', 'sensor_msgs/msg/CameraInfo', sensor),
            ('/imu/data', 'sensor_msgs/msg/Imu', sensor),
            ('/truth/disparity', 'sensor_msgs/msg/Image', reliable),
            ('/truth/occlusion', 'sensor_msgs/msg/Image', reliable),
            ('/truth/waves', 'wave_stereo_msgs/msg/TruthWaveArray', reliable),
            ('/truth/attitude', 'geometry_msgs/msg/Vector3Stamped', reliable),
            ('/truth/horizon', 'wave_stereo_msgs/msg/HorizonLine', reliable),
            ('/truth/camera_imu', 'geometry_msgs/msg/Vector3Stamped', reliable),
            ('/truth/bow', 'wave_stereo_msgs/msg/TruthBow', [reliable_qos(100)]),
        ):
            bag.add_topic(topic, msgtype, qos)

        def put(topic: str, t_ns: int, msg) -> None:
            bag.write(topic, t_ns, serialize_message(msg))

        cam_roll, cam_pitch = camera_in_imu(sim.rig, imu)
        put(
            '/truth/camera_imu',
            sc.start_stamp_ns,
            Vector3Stamped(
                header=Header(stamp=stamp(sc.start_stamp_ns), frame_id='imu_link'),
                vector=Vector3(x=cam_roll, y=cam_pitch, z=float(imu.clock_offset_s)),
            ),
        )
        imu_index = bow_index = 0
        for frame in sim.frames():
            t_ns = frame.stamp_ns
            # IMU samples are written at their own (offset) stamps, interleaved in camera time
            while imu_index < len(meas.stamp_ns) and meas.true_stamp_ns[imu_index] <= t_ns:
                put('/imu/data', int(meas.true_stamp_ns[imu_index]), imu_msg(meas, imu_index))
                imu_index += 1
            while bow_index < len(bow.stamp_ns) and bow.stamp_ns[bow_index] <= t_ns:
                put('/truth/bow', int(bow.stamp_ns[bow_index]), bow_msg(bow, bow_index))
                bow_index += 1
            left_h = Header(stamp=stamp(t_ns), frame_id=frame_left)
            right_h = Header(stamp=stamp(t_ns), frame_id=frame_right)
            put('/stereo/left/image_raw', t_ns, array_to_image(_encode(frame.left, encoding), encoding, left_h))
            put('/stereo/right/image_raw', t_ns, array_to_image(_encode(frame.right, encoding), encoding, right_h))
            put('/stereo/left/camera_info', t_ns, camera_info_msg(sim.rig.camera_info('left'), left_h))
            put('/stereo/right/camera_info', t_ns, camera_info_msg(sim.rig.camera_info('right'), right_h))
            disparity = np.round(frame.truth_disparity / DISPARITY_QUANTUM) * DISPARITY_QUANTUM
            put('/truth/disparity', t_ns, array_to_image(disparity.astype(np.float32), '32FC1', left_h))
            put('/truth/occlusion', t_ns, array_to_image(frame.truth_occlusion.astype(np.uint8) * 255, 'mono8', left_h))
            base_h = Header(stamp=stamp(t_ns), frame_id='base_link')
            put('/truth/waves', t_ns, truth_waves_msg(frame, base_h, sc.start_stamp_ns))
            put(
                '/truth/attitude',
                t_ns,
                Vector3Stamped(
                    header=base_h, vector=Vector3(x=float(frame.roll), y=float(frame.pitch), z=float(frame.yaw))
                ),
            )
            roll, pitch = camera_attitude(frame.R_world_optical)
            slope, intercept = frame.horizon
            put(
                '/truth/horizon',
                t_ns,
                HorizonLine(
                    header=left_h,
                    valid=True,
                    slope=float(slope),
                    intercept=float(intercept),
                    roll=roll,
                    pitch=pitch,
                    confidence=1.0,
                ),
            )
            if progress and (frame.index % 10 == 0 or frame.index == sc.n_frames - 1):
                print(f'wave sim: frame {frame.index + 1}/{sc.n_frames}', file=sys.stderr)
        while imu_index < len(meas.stamp_ns):
            put('/imu/data', int(meas.true_stamp_ns[imu_index]), imu_msg(meas, imu_index))
            imu_index += 1
        for i in range(bow_index, len(bow.stamp_ns)):
            put('/truth/bow', int(bow.stamp_ns[i]), bow_msg(bow, i))
        counts = dict(bag.counts)
    write_tlog(bag.path / 'imu.tlog', meas)
    return counts
