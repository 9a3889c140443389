"""ament_python package horizon_imu."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'horizon_imu'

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
    description='Sea-horizon detection, MAVLink IMU and camera-IMU alignment.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'mavlink_imu = horizon_imu.mavlink_imu_node:main',
            'horizon = horizon_imu.horizon_node:main',
        ],
    },
)
