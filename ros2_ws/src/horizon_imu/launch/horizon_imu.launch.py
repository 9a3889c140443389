"""Horizon detector and Pixhawk IMU on a machine with a full ROS 2 install (the Jetson).

  ros2 launch horizon_imu horizon_imu.launch.py connection:=/dev/ttyACM0 baud:=921600
Arguments: connection (MAVLink: serial device, udpin:/udpout:/tcp: or a .tlog), baud,
camera_imu (a parameter file from ./wave calibrate camera-imu, optional), use_sim_time.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context):
    share = Path(get_package_share_directory('horizon_imu'))
    sim_time = LaunchConfiguration('use_sim_time').perform(context).lower() == 'true'
    imu_params = [
        str(share / 'config' / 'mavlink_imu.yaml'),
        {
            'connection': LaunchConfiguration('connection').perform(context),
            'baud': int(LaunchConfiguration('baud').perform(context)),
            'use_sim_time': sim_time,
        },
    ]
    horizon_params = [str(share / 'config' / 'horizon.yaml'), {'use_sim_time': sim_time}]
    extra = LaunchConfiguration('camera_imu').perform(context)
    if extra:
        horizon_params.append(extra)
    return [
        Node(
            package='horizon_imu',
            executable='horizon',
            name='horizon',
            parameters=horizon_params,
            output='screen',
            respawn=True,
            respawn_delay=1.0,
        ),
        Node(
            package='horizon_imu',
            executable='mavlink_imu',
            name='mavlink_imu',
            parameters=imu_params,
            output='screen',
            respawn=True,
            respawn_delay=1.0,
        ),
    ]


def generate_launch_description():
    return LaunchDescription(
        [
            DeclareLaunchArgument('connection', default_value='udpin:0.0.0.0:14550', description='MAVLink connection'),
            DeclareLaunchArgument('baud', default_value='57600', description='serial baud rate'),
            DeclareLaunchArgument('camera_imu', default_value='', description='camera-IMU parameter file'),
            DeclareLaunchArgument('use_sim_time', default_value='false', description='follow /clock'),
            OpaqueFunction(function=_nodes),
        ]
    )
