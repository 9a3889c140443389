"""The evaluation matrix's fixed conditions and targets (operator.matrix): valid scenes that cover the
issue's envelope, tuning seeds apart from validation seeds, and targets judged as written."""

from __future__ import annotations

import pytest

from wave_perception.operator.matrix import (
    SETS,
    TUNING,
    VALIDATION,
    left_camera_height,
    main,
    parse_overrides,
    targets,
)


def test_the_validation_rows_cover_the_envelope_with_long_scenes():
    v = VALIDATION
    assert len(v) >= 12 and all(c.duration >= 60 for c in v)
    assert {c.rig for c in v} == {'h12', 'v12', 'wide'}
    heights = [c.camera_height for c in v]
    assert min(heights) <= 0.3 and max(heights) >= 2.5
    waves = [c for c in v if not c.calm]
    assert min(c.hs for c in waves) <= 0.1 and max(c.hs for c in waves) >= 1.0
    assert min(c.tp for c in v) <= 2.5 and max(c.tp for c in v) >= 7.0
    assert min(c.heading_deg for c in v) == 0 and max(c.heading_deg for c in v) >= 60
    assert min(c.spreading_deg for c in v) <= 10 and max(c.spreading_deg for c in v) >= 40
    assert min(c.speed for c in v) == 0 and max(c.speed for c in v) >= 3
    assert any(c.swell_hs > 0 for c in v) and sum(c.calm for c in v) == 1


def test_every_row_is_a_valid_scene_and_no_seed_is_shared():
    for conds in SETS.values():
        for c in conds:
            sc = c.scenario()  # SeaScenario validates: no breaking sea, no camera under water
            assert sc.duration == c.duration and left_camera_height(c) > 0
    assert not {c.seed for c in VALIDATION} & {c.seed for c in TUNING}


def test_targets_as_the_issue_states_them():
    h12, wide, calm = VALIDATION[0], VALIDATION[9], VALIDATION[-1]
    assert (h12.lead_s, wide.lead_s) == ('2', '5') and calm.calm
    row = {'line_precision': 0.92, 'impact_precision': 0.8, 'impact_recall': 0.69, 'impact_median_abs_error_s': 0.3}
    assert targets(h12, row) == {
        'line_precision': True,
        'impact_precision': True,
        'impact_recall': False,
        'impact_median': True,
    }
    assert targets(wide, {**row, 'impact_precision': 0.7, 'impact_median_abs_error_s': 0.61}) == {
        'line_precision': True,
        'impact_precision': True,
        'impact_median': False,
    }
    assert targets(h12, {**row, 'impact_precision': None})['impact_precision'] is None
    assert targets(calm, {'confirmed_tracks': 0}) == {'no_confirmed_track': True}
    assert targets(calm, {'confirmed_tracks': 2}) == {'no_confirmed_track': False}


def test_command_line(capsys):
    assert main(['--list']) == 0
    assert len(capsys.readouterr().out.strip().splitlines()) == len(VALIDATION)
    with pytest.raises(ValueError, match='rows 1-7'):
        main(['--set', 'tuning', '--rows', '9'])
    with pytest.raises(ValueError, match='--duration'):
        main(['--rows', '1', '--duration', '0'])


def test_offline_parameters_and_a_missing_run(tmp_path, capsys):
    assert parse_overrides(['wave_tracker.confirm_hits=5', 'wave_lines.disparity_band_px=[2, 8]']) == {
        'wave_tracker': {'confirm_hits': 5},
        'wave_lines': {'disparity_band_px': [2, 8]},
    }
    with pytest.raises(ValueError, match='wave_lines.NAME=VALUE'):
        parse_overrides(['horizon.x=1'])
    with pytest.raises(ValueError, match='needs --offline'):
        main(['--param', 'wave_tracker.confirm_hits=5'])
    # rows without a kept run are skipped, each with one line; the command fails
    assert main(['--set', 'tuning', '--rows', '1,2', '--offline', '--work', str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.count('run the matrix with --keep first') == 2 and 'no kept run of 2 row(s)' in err
