"""Every graph YAML the package ships loads, names built executables and existing parameter files,
and overrides only parameters its nodes declare (rclpy ignores an unknown override silently, so a
misspelt one would leave the rig on the default without a word)."""

from __future__ import annotations

import pytest
import rclpy
import yaml

from wave_perception.operator.runner import load_graph
from wave_perception.ros.launch import package_executable, package_share

SHARE = package_share('wave_perception')
GRAPHS = sorted((SHARE / 'config').glob('graph*.yaml'))


def _node_classes():
    from horizon_imu.horizon_node import HorizonNode
    from wave_perception.stereo.disparity_node import DisparityNode
    from wave_perception.tank.tank_markers_node import TankMarkersNode
    from wave_perception.tank.tank_sea_state_node import TankSeaStateNode
    from wave_perception.waves.wave_lines_node import WaveLinesNode
    from wave_perception.waves.wave_tracker_node import WaveTrackerNode

    return {
        'disparity': DisparityNode,
        'horizon': HorizonNode,
        'wave_lines': WaveLinesNode,
        'wave_tracker': WaveTrackerNode,
        'tank_markers': TankMarkersNode,
        'tank_sea_state': TankSeaStateNode,
    }


@pytest.fixture(scope='module')
def declared():
    """executable -> names of the parameters its node declares."""
    rclpy.init()
    out = {}
    try:
        for exe, cls in _node_classes().items():
            node = cls()
            out[exe] = set(node.get_parameters_by_prefix(''))
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return out


def test_the_default_and_the_wide_rig_graph_are_shipped():
    assert {'graph.yaml', 'graph_wide_rig.yaml'} <= {g.name for g in GRAPHS}


@pytest.mark.parametrize('path', GRAPHS, ids=lambda p: p.name)
def test_graph_nodes_exist_and_override_declared_parameters(path, declared):
    specs = load_graph(path)
    assert specs, f'{path.name}: no nodes'
    for spec in specs:
        assert package_executable(spec.package, spec.executable).exists()
        share = package_share(spec.package)
        keys = set(spec.parameters)
        for rel in spec.params_files:
            assert (share / rel).is_file(), f'{path.name}: {spec.name}: no {rel}'
            doc = yaml.safe_load((share / rel).read_text()) or {}
            keys |= set((doc.get(spec.name) or {}).get('ros__parameters', {}))
        unknown = keys - declared[spec.executable]
        assert not unknown, f'{path.name}: {spec.name} does not declare {sorted(unknown)}'


@pytest.mark.parametrize('path', GRAPHS, ids=lambda p: p.name)
def test_the_replay_parameters_reach_the_nodes_that_need_them(path, declared):
    # rclpy ignores an override nobody declares: a misspelt replay parameter would silently leave
    # the replay lossy
    from wave_perception.operator.runner import replay_parameters

    specs = load_graph(path)
    params = replay_parameters(specs, 100)
    for key in params:
        assert any(key in declared[spec.executable] for spec in specs), key
    for exe in ('disparity', 'horizon', 'wave_lines', 'wave_tracker', 'tank_markers', 'tank_sea_state'):
        assert 'input_queue_depth' in declared[exe], exe
    for exe in ('disparity', 'horizon', 'wave_lines', 'tank_markers'):  # the nodes with sensor inputs
        assert 'input_reliable' in declared[exe], exe
    assert {'horizon_wait', 'expect_horizon'} <= declared['wave_lines']
    assert params['expect_horizon'] is True


def test_wave_lines_takes_its_two_number_parameters_as_double_arrays():
    # a graph YAML sets the disparity band as a list: the node hands the detector a tuple of floats
    from rclpy.parameter import Parameter

    from wave_perception.waves.wave_lines_node import WaveLinesNode

    rclpy.init()
    try:
        node = WaveLinesNode(parameter_overrides=[Parameter('disparity_band_px', value=[3.0, 9.0])])
        assert node.params.disparity_band_px == (3.0, 9.0)
        assert node.params.size_quantiles == pytest.approx((1 / 3, 2 / 3))
        node.destroy_node()
        # YAML's [3, 9] is an integer array
        node = WaveLinesNode(parameter_overrides=[Parameter('disparity_band_px', value=[3, 9])])
        assert node.params.disparity_band_px == (3.0, 9.0)
        node.destroy_node()
        with pytest.raises(ValueError, match='disparity_band_px must be two numbers'):
            WaveLinesNode(parameter_overrides=[Parameter('disparity_band_px', value=[3.0, 9.0, 12.0])])
    finally:
        rclpy.try_shutdown()
