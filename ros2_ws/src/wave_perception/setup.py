"""ament_python package wave_perception."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'wave_perception'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Wave sensing team',
    maintainer_email='wave-sensing@example.com',
    description='Stereo wave perception, tank gauges, simulator and bag tools.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bag_player = wave_perception.bag.bag_player_node:main',
            'bag_recorder = wave_perception.bag.bag_recorder_node:main',
            'wave_cli = wave_perception.cli:main',
            'disparity = wave_perception.stereo.disparity_node:main',
            'stereo_source = wave_perception.stereo.stereo_source_node:main',
            'wave_lines = wave_perception.waves.wave_lines_node:main',
            'wave_tracker = wave_perception.waves.wave_tracker_node:main',
            'tank_markers = wave_perception.tank.tank_markers_node:main',
            'tank_sea_state = wave_perception.tank.tank_sea_state_node:main',
            'foxglove_bridge = wave_perception.operator.foxglove_bridge_node:main',
        ],
    },
)
