"""Start the wave-sensing graph on a machine with a full ROS 2 install (the Jetson).

The node list is the same config/graph.yaml that `./wave run` uses. Optional arguments:
  graph:=NAME  another graph YAML in the package's config/ (e.g. graph_wide_rig.yaml) or a path
  bag:=PATH    also replay a bag into the graph (bag_player)
  record:=PATH also record every topic into an MCAP bag (bag_recorder)
  use_sim_time:=true when replaying
"""

from pathlib import Path

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context):
    share = Path(get_package_share_directory('wave_perception'))
    name = LaunchConfiguration('graph').perform(context)
    path = Path(name) if Path(name).is_absolute() else share / 'config' / name
    graph = yaml.safe_load(path.read_text()) or {}
    use_sim_time = LaunchConfiguration('use_sim_time').perform(context).lower() == 'true'
    actions = []
    for entry in graph.get('nodes') or []:
        pkg_share = Path(get_package_share_directory(entry['package']))
        params = [str(pkg_share / f) for f in entry.get('params_files', [])]
        params.append({**entry.get('parameters', {}), 'use_sim_time': use_sim_time})
        actions.append(
            Node(
                package=entry['package'],
                executable=entry['executable'],
                name=entry['name'],
                parameters=params,
                remappings=list(entry.get('remappings', {}).items()),
                output='screen',
                respawn=True,
                respawn_delay=1.0,
            )
        )
    bag = LaunchConfiguration('bag').perform(context)
    if bag:
        actions.append(
            Node(
                package='wave_perception',
                executable='bag_player',
                name='bag_player',
                parameters=[{'bag': bag, 'wait_for_subscribers': 5.0}],
                output='screen',
            )
        )
    record = LaunchConfiguration('record').perform(context)
    if record:
        actions.append(
            Node(
                package='wave_perception',
                executable='bag_recorder',
                name='bag_recorder',
                parameters=[{'output': record, 'exclude': ['/clock']}],
                output='screen',
            )
        )
    return actions


def generate_launch_description():
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'graph',
                default_value='graph.yaml',
                description="graph YAML: a name in wave_perception's config/ or a path",
            ),
            DeclareLaunchArgument('bag', default_value='', description='bag to replay into the graph'),
            DeclareLaunchArgument('record', default_value='', description='bag to record the graph into'),
            DeclareLaunchArgument('use_sim_time', default_value='false', description='follow /clock'),
            OpaqueFunction(function=_nodes),
        ]
    )
