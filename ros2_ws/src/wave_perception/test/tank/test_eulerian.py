"""Eulerian correction of floating-marker series, against the tank simulator's truth (no images)."""

from __future__ import annotations

import numpy as np
import pytest

from wave_perception.seastate import analyse_series
from wave_perception.sim.tank import TankScenario, TankSimulation
from wave_perception.tank.eulerian import eulerian_elevation


@pytest.fixture(scope='module')
def truth():
    sc = TankScenario(duration_s=180.0, seed=1)
    return sc, TankSimulation(sc).truth()


@pytest.mark.parametrize('marker', [0, 4, 8])
def test_corrected_series_is_the_elevation_at_the_mooring_point(truth, marker):
    """Seed 1, where M5's Lagrangian Tmean is 1.9 % off its mooring point's: the marker's own
    position track (truth here; the gauge's through the graph) brings the series to the fixed
    point: a third of the error left, the mean level back, Tmean within 1 %."""
    sc, tr = truth
    lag, euler = tr.marker_eta[:, marker], tr.marker_eta_euler[:, marker]
    got, info = eulerian_elevation(lag, tr.marker_xyz[:, marker, :2], sc.fps, sc.depth_m)
    np.testing.assert_allclose(info.direction, [1.0, 0.0], atol=0.02)  # the waves travel along +x
    assert 1.0 < info.c_m_s < 1.4  # m/s: linear phase speed near 1.26 Hz in 0.32 m

    def rms(a):
        return float(np.sqrt(np.mean((a - a.mean()) ** 2)))

    assert rms(got - euler) < 0.4 * rms(lag - euler)
    assert abs(lag.mean() - euler.mean()) > 3e-3  # the Lagrangian mean-level rise, ~4 mm
    assert abs(got.mean() - euler.mean()) < 0.5e-3
    e, c = analyse_series('euler', tr.t, euler), analyse_series('corrected', tr.t, got)
    assert c.tmean == pytest.approx(e.tmean, rel=0.01)
    assert c.h1_3 == pytest.approx(e.h1_3, rel=0.015)
    assert c.t1_3 == pytest.approx(e.t1_3, rel=0.01)


def test_bad_series_is_one_clear_error():
    with pytest.raises(ValueError, match='NaN'):
        eulerian_elevation(np.r_[np.zeros(99), np.nan], np.zeros((100, 2)), 30.0, 0.32)
    with pytest.raises(ValueError, match='need eta'):
        eulerian_elevation(np.zeros(100), np.zeros((99, 2)), 30.0, 0.32)


def test_seastate_of_a_bag_adds_the_corrected_series(truth, tmp_path):
    """`./wave seastate --bag B --depth M`: every marker's ``_eulerian`` series from its own x, y
    in /tank/markers (here the simulator's floater, 60 s), closer to its mooring point's series."""
    from geometry_msgs.msg import Point
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Header

    from wave_perception.bag.bagio import BagWriter
    from wave_perception.ros.messages import time_from_ns
    from wave_perception.tank.cli import series_from_bag
    from wave_stereo_msgs.msg import MarkerArray, MarkerObservation

    sc, tr = truth
    n = int(60 * sc.fps)
    with BagWriter(tmp_path / 'run') as bag:
        bag.add_topic('/tank/markers', 'wave_stereo_msgs/msg/MarkerArray')
        for k in range(n):
            stamp = round(k * 1e9 / sc.fps)
            msg = MarkerArray(header=Header(stamp=time_from_ns(stamp), frame_id='tank'))
            for j in (0, 4):
                x, y, z = tr.marker_xyz[k, j]
                msg.markers.append(
                    MarkerObservation(name=f'M{j + 1}', position=Point(x=x, y=y, z=z), elevation=tr.marker_eta[k, j])
                )
            bag.write('/tank/markers', stamp, serialize_message(msg))
    series = series_from_bag(str(tmp_path / 'run'), sc.depth_m)
    assert set(series) == {'M1', 'M5', 'M1_eulerian', 'M5_eulerian'}
    for j, name in ((0, 'M1'), (4, 'M5')):
        euler = tr.marker_eta_euler[:n, j]
        raw, corrected = series[name][1], series[f'{name}_eulerian'][1]
        assert np.sqrt(np.mean((corrected - euler) ** 2)) < 0.5 * np.sqrt(np.mean((raw - euler) ** 2))
    assert set(series_from_bag(str(tmp_path / 'run'))) == {'M1', 'M5'}  # without the depth: as before
