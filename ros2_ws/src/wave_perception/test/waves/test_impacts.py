"""Impacts judged by the water at the bow (wave_perception.waves.impacts), on series with known hits,
and the simulator's two truths about them agreeing: the bow's elevation peaks when its tracked crests
arrive."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wave_perception.sim.sea import SeaScenario, SeaSimulation
from wave_perception.waves.impacts import ImpactScores, Prediction, bow_hits, ceiling_predictions, significant_height

T, A, RATE = 4.0, 0.2, 50.0  # s, m, Hz: a regular wave at the bow


def _series(duration=40.0, amp=A, period=T, phase=0.3):
    t = np.arange(0.0, duration, 1.0 / RATE)
    return t, amp * np.sin(2 * math.pi * t / period + phase)


def _peaks(duration=40.0, period=T, phase=0.3):
    first = (math.pi / 2 - phase) * period / (2 * math.pi)
    return [first + k * period for k in range(int(duration / period) + 1) if first + k * period < duration]


def test_hits_are_the_crests_of_zero_upcrossing_waves():
    t, eta = _series()
    hits = bow_hits(t, eta, min_height_m=0.1)
    peaks = [p for p in _peaks() if p > hits[0].time_s - 1.0]
    assert len(hits) >= 8
    for h, p in zip(hits, peaks):
        assert h.time_s == pytest.approx(p, abs=2e-3)  # the parabola finds the peak between 20 ms samples
        assert h.crest_m == pytest.approx(A, abs=1e-3) and h.height_m == pytest.approx(2 * A, abs=2e-3)
    assert bow_hits(t, eta, min_height_m=0.5) == []  # every wave is 0.4 m
    assert significant_height(eta) == pytest.approx(4 * A / math.sqrt(2), rel=1e-2)


def test_a_perfect_forecaster_scores_one_and_a_phantom_scores_zero():
    t, eta = _series()
    peaks = [h.time_s for h in bow_hits(t, eta, 0.1)]
    stamps = np.arange(0.0, 40.0, 0.1)  # /waves/tracks at 10 Hz
    perfect = [Prediction(s, h, True) for s in stamps for h in peaks if 0.5 < h - s < 9.0]
    # a phantom crest half a period off every real one, never next
    phantom = [Prediction(s, h + T / 2, False) for s in stamps for h in peaks if 0.5 < h + T / 2 - s < 9.0]
    good = ImpactScores()
    good.add_run(perfect, t, eta, 0.0, stamps[-1])
    out = good.summary()
    for lead in ('1', '2', '3', '5', '8'):
        assert out['all'][lead]['precision'] == 1.0 and out['all'][lead]['median_abs_error_s'] < 0.01
        assert out['all'][lead]['recall'] == 1.0 and out['all'][lead]['n_recall_hits'] > 0
    bad = ImpactScores()
    bad.add_run(phantom, t, eta, 0.0, stamps[-1])
    out = bad.summary()
    assert out['all']['2']['precision'] == 0.0
    assert out['all']['2']['median_abs_error_s'] == pytest.approx(T / 2, abs=0.01)
    assert out['all']['2']['recall'] == 0.0
    assert out['next_impact']['2']['n_predictions'] == 0 and out['next_impact']['2']['recall'] == 0.0


def test_recall_counts_only_hits_a_prediction_could_have_foreseen():
    """A hit 2 s after the first message could not be foreseen 5 s ahead; a prediction 0.6 s off is wrong."""
    t, eta = _series(duration=20.0)
    peaks = [h.time_s for h in bow_hits(t, eta, 0.1)]
    first_msg = 3.0
    stamps = np.arange(first_msg, 20.0, 0.1)
    late = [Prediction(s, h + 0.6, False) for s in stamps for h in peaks if 0.5 < h - s < 9.0]
    scores = ImpactScores()
    scores.add_run(late, t, eta, first_msg, stamps[-1])
    out = scores.summary()
    seen5 = [h for h in peaks if h - 5.25 >= first_msg and h - 4.75 <= stamps[-1]]
    assert out['all']['5']['n_recall_hits'] == len(seen5)
    assert out['all']['2']['precision'] == 0.0 and out['all']['2']['median_abs_error_s'] == pytest.approx(0.6, abs=0.01)


def test_impact_inputs_are_checked():
    with pytest.raises(ValueError, match='increase'):
        bow_hits([0.0, 0.2, 0.1], [0.0, 0.1, 0.0], 0.05)
    with pytest.raises(ValueError, match='one length'):
        bow_hits([0.0, 0.1], [0.0], 0.05)


def test_the_bow_peaks_when_the_tracked_crests_arrive():
    """Two truths of the simulator, one from the sea's elevation at the bow and one from the crests it
    follows on the boat's track, agree: each tall crest that arrives hits within 0.15 s of a peak."""
    sc = SeaScenario(hs=0.3, tp=3.0, spreading_deg=0.0, speed=1.0, duration=30.0, seed=5, camera_height=0.5)
    sim = SeaSimulation(sc)
    bow = sim.bow_samples(0.0, 30.0, 50.0)
    hits = np.array([h.time_s for h in bow_hits(bow.t, bow.elevation, 0.1)])
    arrivals = set()
    for t in np.arange(0.0, 27.0, 0.5):
        for w in sim.centreline.waves_at(float(t)):
            if math.isfinite(w.arrival_time) and 2.0 < w.arrival_time < 29.0 and w.height >= 0.15:
                arrivals.add(round(float(w.arrival_time), 2))
    assert len(arrivals) >= 5, arrivals
    off = [float(np.min(np.abs(hits - a))) for a in sorted(arrivals)]
    assert np.median(off) < 0.15, off


def test_eval_reads_what_a_subscriber_reads_from_the_track_messages():
    """Every confirmed, approaching track of every message predicts a hit; tentative and receding ones
    do not; a run with no track message misses every hit."""
    from types import SimpleNamespace as NS

    from wave_perception.waves.eval import predictions_from_tracks, score_impacts

    t, eta = _series(duration=20.0)
    bow = {int(round(x * 1e9)): NS(elevation=float(e)) for x, e in zip(t, eta)}
    peaks = [h.time_s for h in bow_hits(t, eta, 0.1)]
    msgs = {}
    for k in range(1, 190):
        s = k * 0.1
        ahead = [h for h in peaks if 0.5 < h - s < 9.0]
        tracks = [NS(id=1, confirmed=True, time_to_impact=ahead[0] - s)] if ahead else []
        tracks += [NS(id=2, confirmed=False, time_to_impact=2.0), NS(id=3, confirmed=True, time_to_impact=math.inf)]
        msgs[int(round(s * 1e9))] = NS(tracks=tracks, has_next_impact=bool(ahead), next_impact_id=1)
    preds = predictions_from_tracks(msgs)
    assert (
        preds and all(p.next_impact for p in preds) and len(preds) == sum(1 for m in msgs.values() if m.has_next_impact)
    )
    scores = ImpactScores(min_height_m=0.1)
    score_impacts(scores, msgs, bow)
    out = scores.summary()
    assert out['all']['2']['precision'] == 1.0 and out['next_impact']['2']['precision'] == 1.0
    empty = ImpactScores(min_height_m=0.1)
    score_impacts(empty, {}, bow)
    assert empty.summary()['all']['2']['recall'] == 0.0 and empty.summary()['all']['2']['n_predictions'] == 0


def test_the_ceiling_extrapolates_each_crest_at_its_speed_of_the_last_second():
    """A crest closing at 5 m/s from 20 m predicts its arrival at 4 s once it was seen for 0.8 s; a
    receding one predicts nothing; the nearest one of a frame is its next impact."""
    frames = []
    for k in range(30):
        s = k * 0.1
        frames.append((s, [(1, 20.0 - 5.0 * s), (2, 8.0 + 1.0 * s), (3, 30.0 - 5.0 * s)]))
    preds = ceiling_predictions(frames, history_s=1.0)
    made = sorted({p.made_s for p in preds})
    assert made and made[0] == pytest.approx(0.8)  # not before 0.8 s of history
    assert len(preds) == 2 * len(made)  # crests 1 and 3, never the receding crest 2
    for p in preds:
        assert p.hit_s == pytest.approx(4.0, abs=1e-6) or p.hit_s == pytest.approx(6.0, abs=1e-6)
        assert p.next_impact == (p.hit_s < 5.0)
    with pytest.raises(ValueError, match='history_s'):
        ceiling_predictions(frames, history_s=0.0)


def test_the_ceiling_of_a_crest_tracker_is_high_in_head_seas_and_lower_in_oblique_ones():
    """Physics, not bookkeeping: the simulator's own crests on the boat's track, extrapolated at their
    speed, foresee most of the bow's hits 2 s ahead in long-crested head seas; in seas 60 deg off the
    bow, where a crest's crossing of the track runs at twice its speed and crest pieces end, fewer come
    (two 40 s scenes pooled each; per scene 0.77-1.0 and 0.0-0.69 over seeds 7-10)."""
    precision = {}
    for heading, spreading in ((0.0, 0.0), (60.0, 20.0)):
        scores = ImpactScores(min_height_m=0.06)
        for seed in (7, 8):
            sc = SeaScenario(
                hs=0.3,
                tp=3.0,
                spreading_deg=spreading,
                heading_deg=heading,
                speed=1.0,
                duration=40.0,
                seed=seed,
                camera_height=0.5,
            )
            sim = SeaSimulation(sc)
            bow = sim.bow_samples(0.0, 40.0, 50.0)
            stamps = np.arange(0.0, 37.0, 0.1)
            frames = [(float(t), [(w.id, w.range) for w in sim.centreline.waves_at(float(t))]) for t in stamps]
            scores.add_run(ceiling_predictions(frames), bow.t, bow.elevation, 0.0, float(stamps[-1]))
        out = scores.summary()['all']['2']
        assert out['n_predictions'] >= 30, out
        precision[heading] = out['precision']
    assert precision[0.0] >= 0.7, precision
    assert precision[60.0] <= precision[0.0] - 0.1, precision
