"""Test-wide isolation of ROS 2 traffic, and where the shared real data is.

Every test session takes a ROS_DOMAIN_ID of its own, held with an exclusive lock file for
as long as the session runs, and keeps DDS discovery on localhost. Two test runs on one
machine (two clones, CI beside a developer) therefore never hear each other's nodes, and
nodes started by the tests never reach the network.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from wave_perception.operator.domains import acquire_domain_id

#: the team's shared folder (design, seeds, real data): beside the repo, as CI lays it out
SHARED = Path(os.environ.get('WAVE_SHARED', Path(__file__).resolve().parent.parent / 'shared'))


def pytest_configure(config):
    os.environ['WAVE_SHARED'] = str(SHARED)
    os.environ['ROS_DOMAIN_ID'] = str(acquire_domain_id())
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)
    os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')


@pytest.fixture(scope='module')
def ros():
    """rclpy initialised for the tests of one module (nodes built and called directly)."""
    import rclpy

    rclpy.init()
    yield
    rclpy.try_shutdown()
