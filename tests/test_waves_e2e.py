"""End to end: the committed sea bag through the graph (disparity -> horizon -> wave_lines ->
wave_tracker), then the wave evaluation against the simulator truth it recorded.

bags/sea: 3 s, horizontal 12 cm rig at 0.5 m, Hs 0.3 m, Tp 3 s, boat at 1 m/s. The replay is
lossless (reliable inputs with deep queues, frames wait for their camera_info and their horizon),
so the graph's outputs are the same on a loaded machine as on a quiet one: measured identical at
rate 0.5 on a quiet machine and at rate 2 with both cores loaded. The bounds are what the system
achieves on this bag (see the comments), with a margin for another machine's floating point.
"""

from __future__ import annotations

import json

from wavetest import ROOT, wave


def test_sea_bag_tracks_waves_with_tti_consistent_with_truth(tmp_path):
    out = tmp_path / 'run'
    # the test session's own ROS domain (conftest): no other graph leaks into the recording
    result = wave('run', '--bag', str(ROOT / 'bags' / 'sea'), '--out', str(out), timeout=90)
    assert result.returncode == 0, result.stderr[-2000:]

    report = tmp_path / 'waves.json'
    result = wave(
        'eval', 'waves', '--bag', str(out), '--input', str(ROOT / 'bags' / 'sea'), '--json', str(report), timeout=120
    )
    assert result.returncode == 0, result.stderr[-2000:]
    m = json.loads(report.read_text())
    assert set(m) >= {
        'precision',
        'recall',
        'range_rel_error_median',
        'tti_abs_error_median_s',
        'tti_abs_error_p90_s',
        'id_switches',
        'by_input',
        'n_frames',
        'n_truth_crests',
        'n_detections',
        'n_tti_samples',
        'tti_coverage',
        'tti_abs_error_median_ci95_s',
        'n_tti_waves',
    }
    assert set(m['tti_abs_error_median_s']) == {'1', '2', '3', '5', '10'}
    assert m['duplicate_stamps'].get('/waves/lines', 0) == 0
    # every frame through the whole graph, however loaded the machine
    assert m['n_frames'] == 30
    assert m['n_truth_crests'] >= 4 * m['n_frames']  # scored crest pieces within 20 m: 6.8 per frame

    # lines (truth: visible crest pieces, prominence >= 0.1 m, >= 15 px, within 20 m): measured
    # precision 0.949, recall 0.716, median range error 0.076 (30 frames). Before the simulator
    # drew near crests on their ridges instead of on ripples metres behind them: 0.961, 0.774,
    # 0.098. The offline disparity detector reproduces the graph's lines
    assert m['precision'] >= 0.75
    assert m['recall'] >= 0.6
    assert m['range_rel_error_median'] <= 0.15
    # the lines beat the same lines moved 6 px off their crests (chance level: measured precision
    # 0.64, recall 0.32; far away, where crests lie a few px apart, chance alone scores 0.9)
    ctl = m['lines_shifted_control']
    assert ctl['shift_px'] == 6.0
    assert m['precision'] >= ctl['precision'] + 0.15 and m['recall'] >= ctl['recall'] + 0.2
    by = m['by_input']
    assert abs(by['disparity']['precision'] - m['precision']) <= 0.1
    assert abs(by['disparity']['recall'] - m['recall']) <= 0.1
    # the seed's claim on this bag: disparity lines are more precise than grey-image lines
    # (measured 0.94 vs 0.29)
    assert by['rgb'] is not None and by['disparity']['precision'] > by['rgb']['precision']

    # tracks: confirmed tracks exist and those on truth waves approach, at the truth's range
    tr = m['tracks']
    assert tr['n_confirmed_tracks'] >= 2  # measured 5
    assert tr['n_associated_samples'] >= 5  # measured 21
    assert tr['closing_speed_positive_fraction'] >= 0.8  # measured 1.0
    assert tr['track_range_abs_error_median_m'] <= 1.5  # m, measured 0.27
    # TTI against the simulator's arrival times, over every associated sample of an arriving wave.
    # On this 3 s bag every track is young (a track confirms once its speed is certain, after about
    # 1 s), so few samples fall into the +-0.25 s bins: measured 21 samples, median 0.32 s (9 in the
    # 1, 2 and 3 s bins: 0.37, 0.42, 0.17 s); the 30 s scenes of the issue notes measure 0.3 s at
    # 2 s. (Before the replay was lossless, which frames the graph dropped decided between 6 and 10
    # samples.)
    assert tr['n_tti_samples_all'] >= 4, 'no confirmed track was associated with a truth wave that arrives'
    assert tr['tti_abs_error_median_all_s'] <= 0.6
    tti = {k: v for k, v in m['tti_abs_error_median_s'].items() if v is not None}
    assert all(v <= 2.5 for v in tti.values()), m['tti_abs_error_median_s']

    # the offline replay (./wave eval matrix --offline, a tuning loop) reproduces the graph: the
    # detector and the tracker run in-process on the recorded disparity predict the same hits at
    # the same stamps as the graph's /waves/tracks, and other parameters change them
    from wave_perception.waves.eval import _read, predictions_from_tracks, replay_offline
    from wave_stereo_msgs.msg import TrackedWaveArray

    graph = predictions_from_tracks(_read(str(out), {'/waves/tracks': TrackedWaveArray})['/waves/tracks'])
    offline = replay_offline(str(out), str(ROOT / 'bags' / 'sea'), {}, {})
    assert len(offline['made_ns']) == 30 and len(graph) >= 20  # measured 52
    key = lambda p: (round(p.made_s, 3), round(p.hit_s, 3), p.next_impact)  # noqa: E731
    assert sorted(map(key, offline['predictions'])) == sorted(map(key, graph))
    stricter = replay_offline(str(out), str(ROOT / 'bags' / 'sea'), {}, {'confirm_llr': 30.0})
    assert len(stricter['predictions']) < len(graph)

    # pooling: the same run twice counts every frame, track and TTI sample twice, as two scenes
    # (a run's track and wave ids are its own), and leaves the rates as they are
    pooled_json = tmp_path / 'pooled.json'
    result = wave(
        'eval',
        'waves',
        '--bag',
        str(out),
        '--input',
        str(ROOT / 'bags' / 'sea'),
        '--bag',
        str(out),
        '--input',
        str(ROOT / 'bags' / 'sea'),
        '--json',
        str(pooled_json),
        timeout=180,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    pooled = json.loads(pooled_json.read_text())
    assert pooled['n_runs'] == 2 and len(pooled['runs']) == 2
    for key in ('n_frames', 'n_truth_crests', 'n_detections'):
        assert pooled[key] == 2 * m[key], key
    assert pooled['tracks']['n_confirmed_tracks'] == 2 * tr['n_confirmed_tracks']
    assert pooled['tracks']['n_tti_samples_all'] == 2 * tr['n_tti_samples_all']
    assert pooled['id_switches'] == 2 * m['id_switches']
    assert pooled['precision'] == m['precision'] and pooled['recall'] == m['recall']
    assert pooled['tracks']['tti_abs_error_median_all_s'] == tr['tti_abs_error_median_all_s']
    for k in m['n_tti_waves']:  # the same wave id in two runs is two waves
        assert pooled['n_tti_waves'][k] == 2 * m['n_tti_waves'][k], k
        assert pooled['tracks']['tti_cv_floor'][k]['n'] == 2 * tr['tti_cv_floor'][k]['n'], k
    for source in ('disparity', 'rgb'):
        assert pooled['by_input'][source]['n_frames'] == 2 * by[source]['n_frames'], source
        assert pooled['by_input'][source]['precision'] == by[source]['precision'], source
    result = wave(
        'eval', 'waves', '--bag', str(out), '--bag', str(out), '--input', str(ROOT / 'bags' / 'sea'), timeout=60
    )
    assert result.returncode == 2 and 'one --input per --bag' in result.stderr
    assert 'Traceback' not in result.stderr


def test_bench_waves_times_the_sea_bag_frames(tmp_path):
    # the benchmark's numbers are reported, not asserted; what is checked is that it ran the
    # detector on the bag's real frames (which hold crests) and wrote its JSON keys
    report = tmp_path / 'bench.json'
    result = wave('bench', 'waves', '--frames', '4', '--json', str(report), timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    b = json.loads(report.read_text())
    assert {'detector_ms', 'tracker_ms', 'synthetic'} <= set(b)
    assert b['frames'] == 4 and b['lines_per_frame'] >= 1.0
    assert b['detector_ms'] > 0 and b['synthetic']['detector_ms'] > 0
