"""The tank through the graph: ./wave run on the default tank bag, then ./wave seastate --bag (issue 7)."""

from __future__ import annotations

import json

import numpy as np
from rclpy.serialization import deserialize_message
from wavetest import ROOT, wave

from wave_perception.bag.bagio import open_bag
from wave_stereo_msgs.msg import MarkerArray, MarkerObservation

KEYS = (
    'n_waves',
    'hmax',
    'hmean',
    'hrms',
    'h1_10',
    't1_10',
    'h1_3',
    't1_3',
    'tmean',
    'hm0',
    'tp',
    'fp',
    'tm01',
    'tm02',
    'std',
    'skewness',
    'kurtosis',
    'waves',
)


def test_tank_run_gauges_every_marker_against_truth(tmp_path):
    out = tmp_path / 'run'
    result = wave('run', '--bag', str(ROOT / 'bags' / 'tank'), '--out', str(out), timeout=180)
    assert result.returncode == 0, result.stderr
    # the replay is lossless: every frame reached the marker node (at rate 0.5 and live QoS, CI
    # once lost 17 frames in a row under load)
    log = (tmp_path / 'run_logs' / 'tank_markers.log').read_text()
    assert 'never arrived' not in log and 'dropped input' not in log, log[-2000:]
    measured: dict[int, MarkerArray] = {}
    truth: dict[int, MarkerArray] = {}
    for conn, _, data in open_bag(out).messages():
        if conn.topic in ('/tank/markers', '/truth/markers'):
            msg = deserialize_message(bytes(data), MarkerArray)
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            (measured if conn.topic == '/tank/markers' else truth)[stamp] = msg
    # every frame after the still-water calibration is published, one MarkerArray of nine markers
    assert len(measured) >= 0.9 * (len(truth) - 30), (len(measured), len(truth))
    errors = {f'M{i}': [] for i in range(1, 10)}
    lost = dict.fromkeys(errors, 0)
    truth_stamps = np.array(sorted(truth))
    for stamp, msg in measured.items():
        assert [m.name for m in msg.markers] == list(errors)
        nearest = int(truth_stamps[np.argmin(np.abs(truth_stamps - stamp))])
        assert abs(nearest - stamp) < 5_000_000  # frames filled in for drops carry the frame period's stamps
        for m, t in zip(msg.markers, truth[nearest].markers):
            if m.status == MarkerObservation.STATUS_LOST:
                lost[m.name] += 1
                continue
            errors[m.name].append(m.elevation - t.elevation)
    for name, e in errors.items():
        e = np.asarray(e)
        # the 960x540 default bag: ~4 px markers, so a few mm (full-size images reach ~1 mm)
        assert np.sqrt(np.mean(e**2)) < 0.006, (name, np.sqrt(np.mean(e**2)))
        assert lost[name] <= 0.05 * len(measured), (name, lost[name])

    js = tmp_path / 'seastate.json'
    result = wave('seastate', '--bag', str(out), '--json', str(js), '--plots', str(tmp_path / 'plots'), timeout=120)
    assert result.returncode == 0, result.stderr
    stats = json.loads(js.read_text())
    assert set(stats) == set(errors) | {'probe'}
    for name, s in stats.items():
        for key in KEYS:
            assert key in s, (name, key)
    # the probe (a fixed gauge beside M5) and M5 see the same waves: heights agree
    assert abs(stats['M5']['hm0'] - stats['probe']['hm0']) < 0.25 * stats['probe']['hm0']
    assert 'ZERO-UPCROSSING WAVE PARAMETERS' in result.stdout and 'M9' in result.stdout
    assert len(list((tmp_path / 'plots').glob('*.png'))) == 3 * len(stats)
