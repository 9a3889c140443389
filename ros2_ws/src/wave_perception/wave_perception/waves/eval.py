"""``./wave eval waves --bag OUT [--input SIM_BAG] [--json OUT.json]``: wave lines and tracks
against simulator truth; ``--bag`` and ``--input`` repeated pool several runs (one scene each).

OUT is a graph output (``./wave run --bag SIM_BAG --out OUT``) holding ``/waves/lines``,
``/waves/tracks``, ``/horizon``, ``/stereo/disparity``, ``/stereo/confidence`` and the truth topics
``/truth/waves`` and ``/truth/horizon``; SIM_BAG (or OUT, if it recorded the inputs) supplies the
left images and camera_info for the detector's inputs side by side.  Output: a JSON-ready dict.

* Lines (rectified left image, px): a detection matches a truth crest piece within 5 deg, with at
  least half the shorter segment overlapping and a mean distance of at most 3 px (the issue's
  criterion), many-to-many (a curved crest is several straight pieces).  Truth crests are scored
  within ``max_range_m`` and from ``min_height_m`` (0.1 m) up; a detection that matches only
  unscored crests, or lies beyond the range, counts neither way.  Precision, recall and range
  error are pooled over frames; the same lines moved off their crests give the chance level.
* Tracks: confirmed tracks against the truth waves on the boat's track at the same stamp,
  one-to-one by along-heading range within a gate.  TTI errors against the truth arrival time,
  binned at 1, 2, 3, 5, 10 s, each median with a 95 % bootstrap interval that resamples whole
  waves (a wave's samples in consecutive frames are not independent), coverage, and the
  constant-velocity floor (what exact range and speed would miss by); height error, phantom
  tracks, id switches.
* Impacts: every prediction a subscriber reads, judged by the water at the bow (``/truth/bow``,
  :mod:`waves.impacts`), and ``impacts_ceiling``: a perfect crest tracker on the same frames.
* By input: the detector run here on the recorded disparity, confidence and grey image.
Pooling (:func:`evaluate_runs`) and every definition in full: docs/waves.md#evaluation.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from wave_perception.geometry.sea_plane import DEFAULT_CAMERA_HEIGHT_M
from wave_perception.waves.impacts import ImpactScores, Prediction, ceiling_predictions

TTI_CENTRES = (1.0, 2.0, 3.0, 5.0, 10.0)  # s
TTI_KEYS = ('1', '2', '3', '5', '10')
SOURCES = ('disparity', 'confidence', 'rgb')


# --------------------------------------------------------------------------- parameters and data
@dataclass
class EvalParams:
    """Matching and association parameters."""

    max_dist_px: float = 3.0  # px, mean perpendicular distance of a detection to a truth crest line
    max_angle_deg: float = 5.0  # deg, largest axial angle between detection and truth crest
    min_overlap: float = 0.5  # fraction of the shorter segment that must overlap along the truth line
    max_range_m: float = 20.0  # m, effective range of the rig: crests beyond are not scored
    min_height_m: float = 0.1  # m, trough-to-crest height of the smallest wave that is scored
    min_truth_length_px: float = 15.0  # px, shorter visible crest pieces are not scored
    assoc_gate_m: float = 1.0  # m, track <-> truth wave range gate (absolute floor)
    assoc_gate_rel: float = 0.1  # fraction of the truth range, track <-> truth wave range gate
    tti_half_width_s: float = 0.25  # s, half width of the TTI bins
    range_bin_m: float = 5.0  # m, width of the range bins of the per-range recall/precision
    min_hit_height_m: float = 0.06  # m, trough to crest: the smallest wave at the bow whose crest is a real hit
    impact_tolerance_s: float = 0.5  # s, a predicted hit this close to a real one (at the bow) is right

    def validate(self) -> None:
        """Raise ValueError naming the first bad parameter."""
        for f in fields(self):
            val = getattr(self, f.name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f'eval params: {f.name} must be a finite number > 0, got {val!r}')
        if self.min_overlap > 1.0:
            raise ValueError(f'eval params: min_overlap must be <= 1, got {self.min_overlap}')


@dataclass(frozen=True)
class Segment:
    """An image line segment (px, left image)."""

    u1: float  # px
    v1: float  # px
    u2: float  # px
    v2: float  # px

    @property
    def length(self) -> float:
        """px."""
        return math.hypot(self.u2 - self.u1, self.v2 - self.v1)


@dataclass(frozen=True)
class Crest:
    """A truth crest: its image segment and sea-plane truth (units as TruthCrest.msg)."""

    seg: Segment
    range: float  # m
    wave_id: int = -1
    hides_water: bool = False
    crest_elevation: float = 0.0  # m
    height: float = math.inf  # m, trough to crest


@dataclass(frozen=True)
class Track:
    """A track as the metrics need it (units as TrackedWave.msg)."""

    id: int
    confirmed: bool
    range: float  # m
    bearing: float  # rad
    closing_speed: float  # m/s
    time_to_impact: float  # s
    time_to_impact_std: float = math.nan  # s, the tracker's own 1-sigma
    height: float = math.nan  # m, the tracker's trough-to-crest estimate (NaN = unknown)


@dataclass(frozen=True)
class Wave:
    """A truth wave on the boat's track (units as TruthWave.msg)."""

    id: int
    range: float  # m
    closing_speed: float  # m/s
    time_to_impact: float  # s, NaN if it never arrives
    height: float = math.inf  # m, trough to crest (inf: unknown, always scored)


# --------------------------------------------------------------------------- line matching
def line_match(det: Segment, truth: Segment) -> tuple[float, float, float]:
    """(distance px, angle deg, overlap fraction) of a detection against a truth crest.

    angle: axial angle between the segments in [0, 90]; overlap: length of the detection's
    projection onto the truth segment that falls inside it, over the shorter segment's length;
    distance: mean perpendicular distance to the truth line of the detection's points at the two
    ends of the overlap (inf if there is no overlap).
    """
    tl = truth.length
    dl = det.length
    if tl <= 1e-9 or dl <= 1e-9:
        return math.inf, 90.0, 0.0
    tu = np.array([truth.u2 - truth.u1, truth.v2 - truth.v1]) / tl
    tn = np.array([-tu[1], tu[0]])
    du = np.array([det.u2 - det.u1, det.v2 - det.v1]) / dl
    angle = math.degrees(math.acos(min(1.0, abs(float(tu @ du)))))
    p1 = np.array([det.u1 - truth.u1, det.v1 - truth.v1])
    p2 = np.array([det.u2 - truth.u1, det.v2 - truth.v1])
    s1, s2 = float(p1 @ tu), float(p2 @ tu)  # along the truth line, truth spans [0, tl]
    lo, hi = max(min(s1, s2), 0.0), min(max(s1, s2), tl)
    if hi <= lo or abs(s2 - s1) < 1e-9:
        return math.inf, angle, 0.0
    overlap = (hi - lo) / min(tl, dl)
    n1, n2 = float(p1 @ tn), float(p2 @ tn)  # signed distances, linear in s along the detection
    dist_at = [abs(n1 + (s - s1) * (n2 - n1) / (s2 - s1)) for s in (lo, hi)]
    return 0.5 * (dist_at[0] + dist_at[1]), angle, min(overlap, 1.0)


def is_match(det: Segment, truth: Segment, params: EvalParams) -> tuple[bool, float]:
    """(matches, distance px) under the thresholds of ``params``."""
    dist, angle, overlap = line_match(det, truth)
    ok = dist <= params.max_dist_px and angle <= params.max_angle_deg and overlap >= params.min_overlap
    return ok, dist


@dataclass
class LineScores:
    """Pooled detection counts over frames (definitions: docs/waves.md#evaluation)."""

    params: EvalParams = field(default_factory=EvalParams)
    tp: int = 0
    fp: int = 0
    ignored: int = 0
    matched_small: int = 0
    n_detections: int = 0
    n_truth: int = 0
    found: int = 0
    n_truth_hiding: int = 0
    found_hiding: int = 0
    n_frames: int = 0
    range_rel_errors: list = field(default_factory=list)
    truth_bins: dict = field(default_factory=dict)  # bin -> [n, found]
    det_bins: dict = field(default_factory=dict)  # bin -> [tp, fp]

    def _bin(self, r: float) -> str:
        w = self.params.range_bin_m
        k = int(min(max(r, 0.0), self.params.max_range_m - 1e-9) // w)
        return f'{k * w:g}-{min((k + 1) * w, self.params.max_range_m):g}'

    def add(
        self,
        detections: Sequence[Segment],
        crests: Sequence[Crest],
        detection_ranges: Sequence[float] | None = None,
        detection_sea_ranges: Sequence[float] | None = None,
    ) -> None:
        """Score one frame.

        detections: image segments; crests: all truth crests of the frame (any range);
        detection_ranges: m, the detector's own range per detection (for the range error, may be
        None); detection_sea_ranges: m, range of each detection's midpoint on the sea plane from
        the truth geometry (decides whether an unmatched detection is inside the effective range;
        None = every detection is inside it).
        """
        p = self.params
        self.n_frames += 1
        in_range = [
            c.range <= p.max_range_m and c.height >= p.min_height_m and c.seg.length >= p.min_truth_length_px
            for c in crests
        ]
        found = [False] * len(crests)
        for i, det in enumerate(detections):
            self.n_detections += 1
            best, best_d, any_match, small = None, math.inf, False, False
            for j, c in enumerate(crests):
                ok, d = is_match(det, c.seg, p)
                if not ok:
                    continue
                any_match = True
                small |= c.range <= p.max_range_m
                if in_range[j]:
                    found[j] = True
                    if d < best_d:
                        best, best_d = j, d
            if best is not None:
                self.tp += 1
                self.det_bins.setdefault(self._bin(crests[best].range), [0, 0])[0] += 1
                if detection_ranges is not None:
                    r = float(detection_ranges[i])
                    if math.isfinite(r):
                        self.range_rel_errors.append((r - crests[best].range) / crests[best].range)
            elif any_match:
                self.ignored += 1  # a real crest, but beyond the effective range or below the scored size
                self.matched_small += int(small)
            else:
                sea = math.nan if detection_sea_ranges is None else float(detection_sea_ranges[i])
                if detection_sea_ranges is None or (math.isfinite(sea) and sea <= p.max_range_m):
                    self.fp += 1
                    self.det_bins.setdefault(self._bin(sea if math.isfinite(sea) else 0.0), [0, 0])[1] += 1
                else:
                    self.ignored += 1
        for j, c in enumerate(crests):
            if not in_range[j]:
                continue
            self.n_truth += 1
            self.found += int(found[j])
            if c.hides_water:
                self.n_truth_hiding += 1
                self.found_hiding += int(found[j])
            b = self.truth_bins.setdefault(self._bin(c.range), [0, 0])
            b[0] += 1
            b[1] += int(found[j])

    @property
    def precision(self) -> float | None:
        """TP / (TP + FP); None without scored detections."""
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else None

    @property
    def recall(self) -> float | None:
        """Found in-range truth crests / in-range truth crests; None without any."""
        return self.found / self.n_truth if self.n_truth else None

    def summary(self) -> dict:
        """Metrics and counts as a JSON-ready dict."""
        err = np.asarray(self.range_rel_errors, float)

        def keyf(k):
            return float(k.split('-')[0])

        return {
            'precision': self.precision,
            'recall': self.recall,
            'recall_hiding': self.found_hiding / self.n_truth_hiding if self.n_truth_hiding else None,
            'range_rel_error_median': float(np.median(np.abs(err))) if err.size else None,
            'range_rel_error_signed_median': float(np.median(err)) if err.size else None,
            'n_frames': self.n_frames,
            'n_truth_crests': self.n_truth,
            'n_truth_crests_hiding': self.n_truth_hiding,
            'n_detections': self.n_detections,
            'n_true_positive': self.tp,
            'n_false_positive': self.fp,
            'n_ignored': self.ignored,
            'n_matched_small_crest': self.matched_small,
            'precision_counting_small_crests_false': (
                self.tp / (self.tp + self.fp + self.matched_small) if self.tp + self.fp + self.matched_small else None
            ),
            'n_range_samples': int(err.size),
            'recall_by_range': {
                k: (v[1] / v[0] if v[0] else None)
                for k, v in sorted(self.truth_bins.items(), key=lambda kv: keyf(kv[0]))
            },
            'n_truth_by_range': {k: v[0] for k, v in sorted(self.truth_bins.items(), key=lambda kv: keyf(kv[0]))},
            'precision_by_range': {
                k: (v[0] / (v[0] + v[1]) if v[0] + v[1] else None)
                for k, v in sorted(self.det_bins.items(), key=lambda kv: keyf(kv[0]))
            },
        }


# --------------------------------------------------------------------------- tracks
def associate(tracks: Sequence[Track], waves: Sequence[Wave], params: EvalParams) -> list[tuple[Track, Wave]]:
    """One-to-one pairs (confirmed track, truth wave) by along-heading range (docs/waves.md#evaluation)."""
    from scipy.optimize import linear_sum_assignment

    trk = [t for t in tracks if t.confirmed and math.isfinite(t.range)]
    wav = [w for w in waves if math.isfinite(w.range)]
    if not trk or not wav:
        return []
    x = np.array([t.range * math.cos(t.bearing) if math.isfinite(t.bearing) else t.range for t in trk])
    r = np.array([w.range for w in wav])
    cost = np.abs(x[:, None] - r[None, :])
    gate = np.maximum(params.assoc_gate_m, params.assoc_gate_rel * r)[None, :]
    big = 1e9
    rows, cols = linear_sum_assignment(np.where(cost <= gate, cost, big))
    return [(trk[i], wav[j]) for i, j in zip(rows, cols) if cost[i, j] <= gate[0, j]]


def count_id_switches(sequences: dict) -> int:
    """Sum over truth waves of the number of id changes in its time-ordered track-id list."""
    n = 0
    for ids in sequences.values():
        n += sum(1 for a, b in zip(ids[:-1], ids[1:]) if a != b)
    return n


def in_tti_bin(truth_tti: np.ndarray, centre: float, half_width: float) -> np.ndarray:
    """bool mask of the samples whose truth TTI (s) lies in the bin centre +- half_width."""
    t = np.asarray(truth_tti, float)
    return np.isfinite(t) & (np.abs(t - centre) <= half_width)


def tti_bins(
    truth_tti: Iterable[float], abs_err: Iterable[float], centres=TTI_CENTRES, half_width: float = 0.25
) -> dict:
    """{key: (median, p90, n)} of |TTI error| (s) for samples with |truth - centre| <= half_width;
    (None, None, 0) for an empty bin. Keys "1", "2", ... from the centres (s)."""
    t = np.asarray(list(truth_tti), float)
    e = np.asarray(list(abs_err), float)
    if t.shape != e.shape:
        raise ValueError(f'tti_bins: truth_tti and abs_err differ in length ({t.size} vs {e.size})')
    out = {}
    for c in centres:
        sel = in_tti_bin(t, c, half_width) & np.isfinite(e)
        key = f'{c:g}'
        if sel.any():
            out[key] = (float(np.median(e[sel])), float(np.percentile(e[sel], 90)), int(sel.sum()))
        else:
            out[key] = (None, None, 0)
    return out


def median_ci_by_cluster(
    values: Iterable[float], clusters: Iterable, n_boot: int = 2000, level: float = 0.95, seed: int = 0
) -> tuple[float, float] | None:
    """Bootstrap interval (lo, hi) of the median of values that resamples whole clusters (e.g. the
    samples of one truth wave) with replacement; None with fewer than two clusters.  Deterministic
    (seed)."""
    v = np.asarray(list(values), float)
    keys = list(clusters)
    if v.size != len(keys):
        raise ValueError(f'median_ci_by_cluster: {v.size} values but {len(keys)} cluster keys')
    index: dict = {}
    idx = np.array([index.setdefault(k, len(index)) for k in keys], dtype=int)
    if len(index) < 2:
        return None  # one wave: every resample is that wave, which says nothing about the spread
    groups = [v[idx == g] for g in range(len(index))]
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(groups), size=(n_boot, len(groups)))
    meds = np.array([np.median(np.concatenate([groups[g] for g in row])) for row in draws])
    a = 0.5 * (1.0 - level)
    return float(np.quantile(meds, a)), float(np.quantile(meds, 1.0 - a))


def cv_floor(frames: Iterable[Iterable], half_width: float = 0.25) -> dict:
    """TTI error of constant-velocity extrapolation of the truth itself: per TTI bin,
    {"median_s", "p90_s", "n"} of |range / closing_speed - time_to_impact| over the arriving,
    approaching TruthWave messages of all frames (docs/waves.md#evaluation)."""
    truth, err = [], []
    for waves in frames:
        for w in waves:
            if w.arrives and w.closing_speed > 0 and math.isfinite(w.time_to_impact) and w.range > 0:
                truth.append(float(w.time_to_impact))
                err.append(abs(w.range / w.closing_speed - w.time_to_impact))
    bins = tti_bins(truth, err, half_width=half_width)
    return {k: {'median_s': bins[k][0], 'p90_s': bins[k][1], 'n': bins[k][2]} for k in TTI_KEYS}


@dataclass
class TrackScores:
    """Pooled track metrics over frames (definitions: docs/waves.md#evaluation)."""

    params: EvalParams = field(default_factory=EvalParams)
    n_frames: int = 0
    n_confirmed: int = 0  # confirmed track samples over all frames
    n_associated: int = 0
    confirmed_ids: set = field(default_factory=set)
    tti_truth: list = field(default_factory=list)
    tti_err: list = field(default_factory=list)
    tti_z: list = field(default_factory=list)  # |TTI error| / the track's TTI std (arrival-time truth)
    kin_truth: list = field(default_factory=list)  # s, truth range / truth closing speed now
    kin_err: list = field(default_factory=list)
    speed_pairs: list = field(default_factory=list)  # (track, truth) closing speeds, m/s
    range_pairs: list = field(default_factory=list)  # (track along-heading range, truth range), m
    sequences: dict = field(default_factory=dict)  # (scene, truth wave id) -> [track id, ...]
    cover_truth: list = field(default_factory=list)  # s, TTI of each arriving scored truth wave sample
    cover_hit: list = field(default_factory=list)  # 1 if a confirmed track was associated with it
    tti_wave: list = field(default_factory=list)  # (scene, truth wave id) of each tti_err sample
    associated_ids: set = field(default_factory=set)  # (scene, track id) ever associated with a wave
    height_pairs: list = field(default_factory=list)  # (track, truth) trough-to-crest heights, m
    scene: int = 0  # bump (next_scene) when pooling several bags: wave and track ids restart per bag

    def next_scene(self) -> None:
        """Start scoring another bag: its truth wave and track ids are other waves and tracks."""
        self.scene += 1

    def add(self, tracks: Sequence[Track], waves: Sequence[Wave]) -> None:
        """Score one frame's tracks against the truth waves of the same stamp (call in time order)."""
        self.n_frames += 1
        conf = [t for t in tracks if t.confirmed]
        self.n_confirmed += len(conf)
        self.confirmed_ids.update((self.scene, t.id) for t in conf)
        pairs = associate(tracks, waves, self.params)
        tracked = {id(w) for _, w in pairs}
        for w in waves:
            if math.isfinite(w.time_to_impact) and w.height >= self.params.min_height_m:
                self.cover_truth.append(w.time_to_impact)
                self.cover_hit.append(1.0 if id(w) in tracked else 0.0)
        for t, w in pairs:
            self.n_associated += 1
            self.associated_ids.add((self.scene, t.id))
            if math.isfinite(t.height) and math.isfinite(w.height) and w.height > 0:
                self.height_pairs.append((t.height, w.height))
            self.sequences.setdefault((self.scene, w.id), []).append(t.id)
            self.speed_pairs.append((t.closing_speed, w.closing_speed))
            self.range_pairs.append((t.range * math.cos(t.bearing) if math.isfinite(t.bearing) else t.range, w.range))
            tt = t.time_to_impact if math.isfinite(t.time_to_impact) else math.inf
            if math.isfinite(w.time_to_impact):
                self.tti_truth.append(w.time_to_impact)
                self.tti_wave.append((self.scene, w.id))
                # a track that says "not approaching" for an arriving wave is as wrong as it gets
                self.tti_err.append(abs(tt - w.time_to_impact) if math.isfinite(tt) else math.inf)
                sd = t.time_to_impact_std
                self.tti_z.append(abs(tt - w.time_to_impact) / sd if math.isfinite(tt) and sd > 0 else math.inf)
            if math.isfinite(w.closing_speed) and w.closing_speed > 0 and w.range > 0:
                kin = w.range / w.closing_speed
                self.kin_truth.append(kin)
                self.kin_err.append(abs(tt - kin) if math.isfinite(tt) else math.inf)

    def summary(self) -> dict:
        """Metrics and counts as a JSON-ready dict."""
        hw = self.params.tti_half_width_s
        # an infinite error (track not approaching) stays in the bin as a huge one (JSON has no inf)
        errs = np.array([e if math.isfinite(e) else 1e6 for e in self.tti_err], float)
        bins = tti_bins(self.tti_truth, errs, half_width=hw)
        kbins = tti_bins(self.kin_truth, [e if math.isfinite(e) else 1e6 for e in self.kin_err], half_width=hw)
        ci, n_waves = {}, {}
        for c, k in zip(TTI_CENTRES, TTI_KEYS):
            sel = np.flatnonzero(in_tti_bin(self.tti_truth, c, hw))
            ci[k] = median_ci_by_cluster(errs[sel], [self.tti_wave[i] for i in sel]) if sel.size else None
            n_waves[k] = len({self.tti_wave[i] for i in sel})
        cover_h = np.asarray(self.cover_hit, float)
        in_bin = {k: in_tti_bin(self.cover_truth, c, hw) for c, k in zip(TTI_CENTRES, TTI_KEYS)}
        sp = np.asarray(self.speed_pairs, float).reshape(-1, 2)
        rp = np.asarray(self.range_pairs, float).reshape(-1, 2)
        hp = np.asarray(self.height_pairs, float).reshape(-1, 2)
        h_rel = (hp[:, 0] - hp[:, 1]) / hp[:, 1]
        approaching = sp[:, 1] > 0 if sp.size else np.zeros(0, bool)
        ok_speed = np.isfinite(sp).all(axis=1) if sp.size else np.zeros(0, bool)
        return {
            'tti_abs_error_median_s': {k: bins[k][0] for k in TTI_KEYS},
            'tti_abs_error_p90_s': {k: bins[k][1] for k in TTI_KEYS},
            'n_tti_samples': {k: bins[k][2] for k in TTI_KEYS},
            'tti_abs_error_median_ci95_s': {k: (list(ci[k]) if ci[k] is not None else None) for k in TTI_KEYS},
            # every associated sample of an arriving wave, whatever its TTI (the bins miss most of a
            # short bag's samples)
            'tti_abs_error_median_all_s': float(np.median(errs)) if errs.size else None,
            'n_tti_samples_all': int(errs.size),
            'n_tti_waves': n_waves,
            'tti_kinematic_abs_error_median_s': {k: kbins[k][0] for k in TTI_KEYS},
            'tti_kinematic_abs_error_p90_s': {k: kbins[k][1] for k in TTI_KEYS},
            'n_tti_kinematic_samples': {k: kbins[k][2] for k in TTI_KEYS},
            # share of the arriving truth waves (at least min_height_m high) in each TTI bin that a
            # confirmed track reports: the medians above say nothing about the waves not tracked
            'tti_coverage': {k: float(cover_h[in_bin[k]].mean()) if in_bin[k].any() else None for k in TTI_KEYS},
            'n_tti_truth_samples': {k: int(in_bin[k].sum()) for k in TTI_KEYS},
            'id_switches': count_id_switches(self.sequences),
            # how honest the reported TTI std is: fraction of arrival-time samples within 3 sigma
            'tti_within_3_sigma_fraction': (float(np.mean(np.asarray(self.tti_z) <= 3.0)) if self.tti_z else None),
            'n_track_frames': self.n_frames,
            'n_confirmed_track_samples': self.n_confirmed,
            'n_confirmed_tracks': len(self.confirmed_ids),
            # confirmed tracks never associated with a truth wave: on a calm sea (no truth wave),
            # phantom waves reported to the autopilot; on a wavy one an upper bound of them
            'n_confirmed_tracks_never_associated': len(self.confirmed_ids - self.associated_ids),
            'track_height_rel_error_signed_median': float(np.median(h_rel)) if h_rel.size else None,
            'track_height_rel_error_median': float(np.median(np.abs(h_rel))) if h_rel.size else None,
            'n_track_height_samples': int(h_rel.size),
            'n_associated_samples': self.n_associated,
            'n_truth_waves_tracked': len(self.sequences),
            'closing_speed_positive_fraction': (
                float((sp[approaching & ok_speed, 0] > 0).mean()) if (approaching & ok_speed).any() else None
            ),
            'closing_speed_abs_error_median': (
                float(np.median(np.abs(sp[ok_speed, 0] - sp[ok_speed, 1]))) if ok_speed.any() else None
            ),
            'track_range_abs_error_median_m': float(np.median(np.abs(rp[:, 0] - rp[:, 1]))) if rp.size else None,
        }


# --------------------------------------------------------------------------- geometry helpers
def frame_camera_height(crests: Sequence[Crest], camera, horizon: tuple[float, float]) -> float:
    """m, camera height over the mean water estimated from the truth crests of one frame:
    median of range * tan(depression of the crest's image midpoint) + crest elevation (NaN if
    no crest is usable). camera: wave_lines.CameraModel; horizon: (slope, intercept) px."""
    from wave_perception.geometry.sea_plane import attitude_from_horizon, sea_point

    if not crests:
        return math.nan
    roll, pitch = attitude_from_horizon(horizon[0], horizon[1], camera)
    u = np.array([0.5 * (c.seg.u1 + c.seg.u2) for c in crests])
    v = np.array([0.5 * (c.seg.v1 + c.seg.v2) for c in crests])
    _, _, dep = sea_point(u, v, camera, roll, pitch)
    r = np.array([c.range for c in crests])
    z = np.array([c.crest_elevation for c in crests])
    h = r * np.tan(dep) + z
    h = h[np.isfinite(h) & (dep > 0)]
    return float(np.median(h)) if h.size else math.nan


def sea_ranges(segments: Sequence[Segment], camera, horizon: tuple[float, float], height: float) -> list[float]:
    """m, sea-plane range of each segment's midpoint for a camera ``height`` m over the water whose
    horizon is (slope, intercept) px; NaN at or above the horizon."""
    from wave_perception.geometry.sea_plane import attitude_from_horizon, sea_point

    if not segments or not math.isfinite(height) or height <= 0:
        return [math.nan] * len(segments)
    roll, pitch = attitude_from_horizon(horizon[0], horizon[1], camera)
    u = np.array([0.5 * (s.u1 + s.u2) for s in segments])
    v = np.array([0.5 * (s.v1 + s.v2) for s in segments])
    _, _, dep = sea_point(u, v, camera, roll, pitch)
    with np.errstate(divide='ignore', invalid='ignore'):
        rng = np.where(dep > 0, height / np.tan(dep), np.nan)
    return [float(x) for x in rng]


# --------------------------------------------------------------------------- bag reading


def _read(bag: str, types: dict, duplicates: dict | None = None) -> dict:
    """{topic: {stamp_ns: msg}} for the topics of ``types`` present in the bag.

    A second message with the same stamp on a topic (another graph on the same ROS domain, or a
    node publishing twice) is not used; ``duplicates[topic]`` counts them.
    """
    from rclpy.serialization import deserialize_message

    from wave_perception.bag.bagio import open_bag
    from wave_perception.ros.messages import stamp_ns

    reader = open_bag(bag)
    out: dict = {t: {} for t in types}
    conns = [c for c in reader.connections if c.topic in types]
    for conn, _, data in reader.messages(connections=conns):
        msg = deserialize_message(bytes(data), types[conn.topic])
        stamp = stamp_ns(msg.header.stamp)
        if stamp in out[conn.topic]:
            if duplicates is not None:
                duplicates[conn.topic] = duplicates.get(conn.topic, 0) + 1
            continue
        out[conn.topic][stamp] = msg
    return out


def _first(bag: str, topic: str, msgtype):
    """The first message of ``topic`` in the bag, or None."""
    from rclpy.serialization import deserialize_message

    from wave_perception.bag.bagio import open_bag

    reader = open_bag(bag)
    conns = [c for c in reader.connections if c.topic == topic]
    for _, _, data in reader.messages(connections=conns):
        return deserialize_message(bytes(data), msgtype)
    return None


def _crests(msg) -> list[Crest]:
    return [
        Crest(
            Segment(c.u1, c.v1, c.u2, c.v2),
            float(c.range),
            int(c.wave_id),
            bool(c.hides_water),
            float(c.crest_elevation),
            float(c.height),
        )
        for c in msg.crests
    ]


def _node_config(node: str) -> dict:
    """The ros__parameters of the package's config/<node>.yaml ({} without an installed config:
    the dataclass defaults are the node's too)."""
    import yaml

    try:
        from ament_index_python.packages import get_package_share_directory

        path = Path(get_package_share_directory('wave_perception')) / 'config' / f'{node}.yaml'
        return dict(yaml.safe_load(path.read_text())[node]['ros__parameters'])
    except Exception:  # noqa: BLE001 - see the docstring
        return {}


def _params_of(cls, values: dict, overrides: dict | None = None, **fixed):
    """cls (a parameter dataclass) from a node's config values, overridden; validated."""
    names = {f.name for f in fields(cls)}
    bad = sorted(set(overrides or {}) - names)
    if bad:
        raise ValueError(f'{cls.__name__} has no parameter {", ".join(bad)}')
    kw = {k: v for k, v in {**values, **(overrides or {})}.items() if k in names and k not in fixed}
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in kw.items()}
    params = cls(**kw, **fixed)
    params.validate()
    return params


def _detector_params(source: str, overrides: dict | None = None):
    """WaveLineParams of the package's config/wave_lines.yaml with this source (and overrides)."""
    from wave_perception.waves.lines import WaveLineParams

    values = _node_config('wave_lines')
    return _params_of(WaveLineParams, values, overrides, source=source), values


def evaluate(
    bag: str,
    input_bag: str | None = None,
    params: EvalParams | None = None,
    by_input: bool = True,
    camera_height: float | None = None,
) -> dict:
    """Metrics of one graph output bag (see the module docstring); JSON-ready dict."""
    return evaluate_runs([(bag, input_bag)], params, by_input=by_input, camera_height=camera_height)


@dataclass
class _Pool:
    """What the runs of one evaluation add up to."""

    params: EvalParams
    recorded: LineScores = field(init=False)  # the graph's lines
    shifted: LineScores = field(init=False)  # the same lines moved off their crests
    tracks: TrackScores = field(init=False)
    impacts: ImpactScores = field(init=False)
    ceiling: ImpactScores = field(init=False)  # a perfect crest tracker on the same frames
    sources: dict = field(default_factory=dict)  # source -> LineScores of the offline detector
    no_horizon: dict = field(default_factory=dict)  # source -> frames without a horizon
    floor_frames: list = field(default_factory=list)  # truth waves of every scored track frame
    heights: list = field(default_factory=list)  # m, camera height estimated in every frame
    runs: list = field(default_factory=list)  # per run: bag, camera, heights, duplicates

    def __post_init__(self) -> None:
        self.recorded, self.shifted = LineScores(self.params), LineScores(self.params)
        self.tracks = TrackScores(self.params)
        self.impacts, self.ceiling = (
            ImpactScores(
                min_height_m=self.params.min_hit_height_m,
                tolerance_s=self.params.impact_tolerance_s,
                half_width_s=self.params.tti_half_width_s,
            )
            for _ in range(2)
        )


def evaluate_runs(
    runs: Sequence[tuple[str, str | None]],
    params: EvalParams | None = None,
    by_input: bool = True,
    camera_height: float | None = None,
) -> dict:
    """Metrics pooled over several graph output bags, each with its simulator input bag (or None);
    JSON-ready dict with the keys of :func:`evaluate` and ``runs`` (per bag: its camera, camera
    heights and repeated stamps).

    Pooled means: line counts and range errors over all frames of all bags, TTI samples of all
    bags in the same bins, the bootstrap resampling whole truth waves of all bags, id switches
    summed (a bag's wave and track ids are its own).
    """
    params = params or EvalParams()
    params.validate()
    if not runs:
        raise ValueError('no run to evaluate')
    pool = _Pool(params)
    for bag, input_bag in runs:
        _score_run(pool, bag, input_bag, by_input, camera_height)
        pool.tracks.next_scene()
    return _pooled_metrics(pool)


def _score_run(pool: _Pool, bag: str, input_bag: str | None, by_input: bool, camera_height: float | None) -> None:
    """Score one graph output bag into the pool."""
    from sensor_msgs.msg import CameraInfo, Image
    from stereo_msgs.msg import DisparityImage

    from wave_perception.bag.bagio import bag_topics, open_bag
    from wave_perception.ros.images import disparity_to_array, image_to_array, to_gray
    from wave_perception.waves.lines import WaveLineDetector, camera_from_projections
    from wave_stereo_msgs.msg import HorizonLine, TrackedWaveArray, TruthBow, TruthWaveArray, WaveLineArray

    params = pool.params
    topics = bag_topics(open_bag(bag))
    for needed in ('/truth/waves', '/truth/horizon', '/waves/lines', '/waves/tracks'):
        if needed not in topics:
            raise ValueError(f'{bag}: no {needed} (need a graph output of a simulator bag with its truth)')
    types = {
        '/truth/waves': TruthWaveArray,
        '/truth/horizon': HorizonLine,
        '/waves/lines': WaveLineArray,
        '/waves/tracks': TrackedWaveArray,
        '/horizon': HorizonLine,
    }
    want_inputs = by_input and '/stereo/disparity' in topics
    if want_inputs:
        types.update({'/stereo/disparity': DisparityImage, '/stereo/confidence': Image})
    img_types = {'/stereo/left/camera_info': CameraInfo, '/stereo/right/camera_info': CameraInfo}
    if want_inputs:
        img_types['/stereo/left/image_raw'] = Image
    dups: dict[str, int] = {}
    data = _read(bag, {**types, **{k: v for k, v in img_types.items() if k in topics}}, dups)
    if input_bag is not None:
        in_topics = bag_topics(open_bag(input_bag))
        if '/stereo/left/camera_info' not in in_topics:
            raise ValueError(f'{input_bag}: no /stereo/left/camera_info (not a simulator input bag)')
        extra = {k: v for k, v in img_types.items() if k in in_topics and not data.get(k)}
        data.update(_read(input_bag, extra))
    truth = data['/truth/waves']
    if not truth:
        raise ValueError(f'{bag}: /truth/waves is empty')
    bow = _read(bag, {'/truth/bow': TruthBow}).get('/truth/bow', {}) if '/truth/bow' in topics else {}
    if not bow and input_bag is not None and '/truth/bow' in in_topics:
        bow = _read(input_bag, {'/truth/bow': TruthBow})['/truth/bow']

    # camera of the left image: camera_info if recorded, else the disparity's focal length
    info = next(iter(data.get('/stereo/left/camera_info', {}).values()), None)
    rinfo = next(iter(data.get('/stereo/right/camera_info', {}).values()), None)
    disp_msgs = data.get('/stereo/disparity', {})
    any_disp = next(iter(disp_msgs.values()), None)
    if any_disp is None and '/stereo/disparity' in topics:
        any_disp = _first(bag, '/stereo/disparity', DisparityImage)
    yaml_values = _detector_params('disparity')[1]
    # the offline detector's camera height: the one the graph's wave_lines node used (it reports it)
    used = [
        m.camera_height for m in data['/waves/lines'].values() if math.isfinite(m.camera_height) and m.camera_height > 0
    ]
    h_nominal = float(
        camera_height
        if camera_height is not None
        else (np.median(used) if used else (yaml_values.get('camera_height') or DEFAULT_CAMERA_HEIGHT_M))
    )
    if info is not None:
        left_p, right_p = info.p, None if rinfo is None else rinfo.p
        camera_source = 'camera_info'
    else:
        if any_disp is None:
            raise ValueError(
                f'{bag}: no camera_info and no /stereo/disparity to take the camera from (pass --input SIM_BAG)'
            )
        f, w, hh = float(any_disp.f), any_disp.image.width, any_disp.image.height
        left_p, right_p = [f, 0.0, (w - 1) / 2.0, 0.0, 0.0, f, (hh - 1) / 2.0, 0.0, 0.0, 0.0, 1.0, 0.0], None
        camera_source = 'disparity f, principal point at the image centre'
    baseline = float(any_disp.t) if any_disp is not None else 0.0
    camera = camera_from_projections(
        left_p,
        right_p,
        baseline or 0.12,
        h_nominal,
        math.radians(float(yaml_values.get('nominal_roll_deg', 0.0))),
        math.radians(float(yaml_values.get('nominal_pitch_deg', -8.0))),
    )

    thorizon = data['/truth/horizon']
    heights: dict[int, float] = {}
    for stamp, msg in truth.items():
        th = thorizon.get(stamp)
        if camera_height is not None:
            heights[stamp] = float(camera_height)
        elif th is not None:
            heights[stamp] = frame_camera_height(_crests(msg), camera, (th.slope, th.intercept))

    def score_lines(scores: LineScores, stamp: int, segs: list[Segment], ranges) -> None:
        msg = truth[stamp]
        th = thorizon.get(stamp)
        sea = None
        if th is not None:
            sea = sea_ranges(segs, camera, (th.slope, th.intercept), heights.get(stamp, math.nan))
        scores.add(segs, _crests(msg), ranges, sea if sea is not None else [math.nan] * len(segs))

    # the graph's own lines
    recorded = pool.recorded
    n_before = recorded.n_frames
    for stamp, msg in sorted(data['/waves/lines'].items()):
        if stamp not in truth:
            continue
        segs = [Segment(ln.u1, ln.v1, ln.u2, ln.v2) for ln in msg.lines]
        score_lines(recorded, stamp, segs, [ln.range for ln in msg.lines])
    if recorded.n_frames == n_before:
        raise ValueError(f'{bag}: no /waves/lines message has a /truth/waves of the same stamp')
    # chance level: the same lines moved off their crests by twice the match distance, up and
    # down; where crests lie a few px apart (far away) these still match, and the scores there
    # say little about the detector
    shift = 2.0 * params.max_dist_px
    shifted = pool.shifted
    for stamp, msg in sorted(data['/waves/lines'].items()):
        if stamp in truth:
            for dv in (-shift, shift):
                segs = [Segment(ln.u1, ln.v1 + dv, ln.u2, ln.v2 + dv) for ln in msg.lines]
                score_lines(shifted, stamp, segs, [math.nan] * len(segs))

    tracks = pool.tracks
    for stamp, msg in sorted(data['/waves/tracks'].items()):
        if stamp not in truth or msg.predicted:  # a prediction between frames has no truth of its own
            continue
        trk = [
            Track(
                int(t.id),
                bool(t.confirmed),
                float(t.range),
                float(t.bearing),
                float(t.closing_speed),
                float(t.time_to_impact),
                float(t.time_to_impact_std),
                float(t.height),
            )
            for t in msg.tracks
        ]
        wav = [
            Wave(
                int(w.id),
                float(w.range),
                float(w.closing_speed),
                float(w.time_to_impact) if w.arrives else math.nan,
                float(w.height),
            )
            for w in truth[stamp].waves
        ]
        tracks.add(trk, wav)

    if bow:
        score_impacts(pool.impacts, data['/waves/tracks'], bow)
        score_ceiling(pool.ceiling, truth, sorted(data['/waves/tracks']), bow)
    pool.floor_frames.extend(truth[st].waves for st in sorted(data['/waves/tracks']) if st in truth)
    pool.heights.extend(h for h in heights.values() if math.isfinite(h))
    pool.runs.append(
        {
            'bag': str(bag),
            'input': None if input_bag is None else str(input_bag),
            'camera': camera_source,
            'detector_camera_height_m': h_nominal,
            'duplicate_stamps': dups,
            'camera_height_estimated_m': (
                float(np.nanmedian(list(heights.values())))
                if heights and np.isfinite(list(heights.values())).any()
                else None
            ),
        }
    )

    # the detector's inputs side by side, run here with the node's parameters
    if want_inputs and disp_msgs:
        conf_msgs = data.get('/stereo/confidence', {})
        images = data.get('/stereo/left/image_raw', {})
        horizons = sorted((s, m) for s, m in data.get('/horizon', {}).items() if m.valid)
        hstamps = np.array([s for s, _ in horizons], np.int64)
        max_age = float(yaml_values.get('horizon_max_age', 0.15)) * 1e9

        def horizon_at(stamp: int):
            if hstamps.size == 0:
                return None
            k = int(np.argmin(np.abs(hstamps - stamp)))
            if abs(int(hstamps[k]) - stamp) > max_age:
                return None
            m = horizons[k][1]
            return float(m.slope), float(m.intercept)

        for source in SOURCES:
            if source == 'rgb' and not images:
                continue
            det = WaveLineDetector(_detector_params(source)[0])
            sc = pool.sources.setdefault(source, LineScores(params))
            n_no_horizon = 0
            for stamp in sorted(disp_msgs):
                if stamp not in truth or stamp not in conf_msgs:
                    continue
                if source == 'rgb' and stamp not in images:
                    continue
                dmsg = disp_msgs[stamp]
                disp = disparity_to_array(dmsg)
                conf = image_to_array(conf_msgs[stamp])
                if source == 'disparity':
                    image, mask = disp, conf
                elif source == 'confidence':
                    image, mask = conf, None
                else:
                    im = images[stamp]
                    image, mask = to_gray(image_to_array(im), im.encoding), None
                hz = horizon_at(stamp)
                n_no_horizon += hz is None
                res = det.detect(image, mask, camera=camera, horizon=hz, stamp_s=stamp / 1e9, disparity=disp)
                segs = [Segment(ln.u1, ln.v1, ln.u2, ln.v2) for ln in res.lines]
                score_lines(sc, stamp, segs, [ln.range for ln in res.lines])
            pool.no_horizon[source] = pool.no_horizon.get(source, 0) + n_no_horizon


def predictions_from_tracks(track_msgs: dict) -> list[Prediction]:
    """What a subscriber reads in /waves/tracks (stamp ns -> TrackedWaveArray, predicted messages
    included): a hit at stamp + time to impact for every confirmed track with a finite, positive
    time to impact."""
    out = []
    for stamp, msg in sorted(track_msgs.items()):
        made = stamp * 1e-9
        for t in msg.tracks:
            tti = float(t.time_to_impact)
            if t.confirmed and math.isfinite(tti) and tti > 0:
                nxt = bool(msg.has_next_impact) and int(t.id) == int(msg.next_impact_id)
                out.append(Prediction(made, made + tti, nxt))
    return out


def score_impacts(scores: ImpactScores, track_msgs: dict, bow_msgs: dict) -> None:
    """Score one run's /waves/tracks against its /truth/bow (stamp ns -> TruthBow)."""
    score_predictions(scores, predictions_from_tracks(track_msgs), sorted(track_msgs), bow_msgs)


def score_ceiling(scores: ImpactScores, truth_msgs: dict, made_ns: list[int], bow_msgs: dict) -> None:
    """Score the perfect crest tracker (waves.impacts.ceiling_predictions) on the truth crests
    (stamp ns -> TruthWaveArray) of the frames a subscriber listened over (made_ns, sorted)."""
    span = (made_ns[0], made_ns[-1]) if made_ns else (0, -1)
    frames = (
        (st * 1e-9, [(int(w.id), float(w.range)) for w in truth_msgs[st].waves])
        for st in sorted(truth_msgs)
        if span[0] <= st <= span[1]
    )
    score_predictions(scores, ceiling_predictions(frames), made_ns, bow_msgs)


def score_predictions(scores: ImpactScores, predictions: list[Prediction], made_ns: list[int], bow_msgs: dict) -> None:
    """Score predictions made at the stamps made_ns (sorted, ns) against /truth/bow (stamp ns ->
    TruthBow): the stamps are the span a subscriber listened over (none: the whole run, and every
    hit is missed)."""
    stamps = sorted(bow_msgs)
    t = np.array(stamps, float) * 1e-9
    eta = np.array([bow_msgs[k].elevation for k in stamps], float)
    span = (made_ns[0] * 1e-9, made_ns[-1] * 1e-9) if made_ns else (float(t[0]), float(t[-1]))
    scores.add_run(predictions, t, eta, *span)


def replay_offline(run_bag: str, sim_bag: str, line_overrides: dict, tracker_overrides: dict) -> dict:
    """The wave_lines detector and the tracker run here, frame by frame, on a graph run's recorded
    disparity, confidence, horizon and camera height, with their config files' parameters and these
    overrides: what the graph would have published with other parameters, in seconds instead of a
    replay (a tuning loop). Differences from the graph: the horizon of the same stamp or the
    nominal attitude (no IMU fallback), and no predictions between frames. Returns predictions,
    the stamps of the frames (ns), and the ids of the tracks that were confirmed."""
    from sensor_msgs.msg import CameraInfo, Image
    from stereo_msgs.msg import DisparityImage

    from wave_perception.ros.images import disparity_to_array, image_to_array
    from wave_perception.waves.lines import WaveLineDetector, WaveLineParams, camera_from_projections
    from wave_perception.waves.tracker import TrackerParams, WaveTracker, measurements_from_lines
    from wave_stereo_msgs.msg import HorizonLine, WaveLineArray

    data = _read(
        run_bag,
        {
            '/stereo/disparity': DisparityImage,
            '/stereo/confidence': Image,
            '/horizon': HorizonLine,
            '/waves/lines': WaveLineArray,
        },
    )
    if not data['/stereo/disparity']:
        raise ValueError(f'{run_bag}: no /stereo/disparity (not a graph output of a sea scene)')
    info = _read(sim_bag, {'/stereo/left/camera_info': CameraInfo, '/stereo/right/camera_info': CameraInfo})
    left = next(iter(info['/stereo/left/camera_info'].values()), None)
    right = next(iter(info['/stereo/right/camera_info'].values()), None)
    if left is None or right is None:
        raise ValueError(f'{sim_bag}: no stereo camera_info')
    line_values = _node_config('wave_lines')
    detector = WaveLineDetector(_params_of(WaveLineParams, line_values, line_overrides, source='disparity'))
    tracker = WaveTracker(_params_of(TrackerParams, _node_config('wave_tracker'), tracker_overrides))
    roll0 = math.radians(float(line_values.get('nominal_roll_deg', 0.0)))
    pitch0 = math.radians(float(line_values.get('nominal_pitch_deg', -8.0)))
    predictions, made, confirmed = [], [], set()
    for stamp in sorted(k for k in data['/stereo/disparity'] if k in data['/stereo/confidence']):
        dmsg = data['/stereo/disparity'][stamp]
        disp = disparity_to_array(dmsg)
        lines_msg = data['/waves/lines'].get(stamp)
        height = lines_msg.camera_height if lines_msg is not None else DEFAULT_CAMERA_HEIGHT_M
        hz = data['/horizon'].get(stamp)
        camera = camera_from_projections(left.p, right.p, dmsg.t, height, roll0, pitch0)
        result = detector.detect(
            disp,
            image_to_array(data['/stereo/confidence'][stamp]),
            camera=camera,
            horizon=(hz.slope, hz.intercept) if hz is not None and hz.valid else None,
            stamp_s=stamp * 1e-9,
            disparity=disp,
        )
        snap = tracker.update(stamp * 1e-9, measurements_from_lines(result.lines))
        made.append(stamp)
        for t in snap.tracks:
            if t.confirmed:
                confirmed.add(t.id)
            if t.confirmed and math.isfinite(t.time_to_impact) and t.time_to_impact > 0:
                nxt = snap.has_next_impact and t.id == snap.next_impact_id
                predictions.append(Prediction(stamp * 1e-9, stamp * 1e-9 + t.time_to_impact, nxt))
    return {'predictions': predictions, 'made_ns': made, 'confirmed_ids': confirmed}


def _pooled_metrics(pool: _Pool) -> dict:
    """The JSON-ready metrics of everything scored into the pool."""
    params = pool.params
    line_sum = pool.recorded.summary()
    chance = pool.shifted.summary()
    trk_sum = pool.tracks.summary()
    trk_sum['tti_cv_floor'] = cv_floor(pool.floor_frames, half_width=params.tti_half_width_s)
    shift = 2.0 * params.max_dist_px

    def same(key: str, differ):
        values = {json.dumps(r[key]) for r in pool.runs}
        return pool.runs[0][key] if len(values) == 1 else differ

    dups: dict[str, int] = {}
    for r in pool.runs:
        for topic, n in r['duplicate_stamps'].items():
            dups[topic] = dups.get(topic, 0) + n
    out = {
        'precision': line_sum['precision'],
        'recall': line_sum['recall'],
        'range_rel_error_median': line_sum['range_rel_error_median'],
        'tti_abs_error_median_s': trk_sum['tti_abs_error_median_s'],
        'tti_abs_error_p90_s': trk_sum['tti_abs_error_p90_s'],
        'id_switches': trk_sum['id_switches'],
        'by_input': dict.fromkeys(SOURCES),
        'n_frames': line_sum['n_frames'],
        'n_truth_crests': line_sum['n_truth_crests'],
        'n_detections': line_sum['n_detections'],
        'n_tti_samples': trk_sum['n_tti_samples'],
        'tti_coverage': trk_sum['tti_coverage'],
        'tti_abs_error_median_ci95_s': trk_sum['tti_abs_error_median_ci95_s'],
        'n_tti_waves': trk_sum['n_tti_waves'],
        'lines': line_sum,
        'lines_shifted_control': {
            'shift_px': shift,
            'precision': chance['precision'],
            'recall': chance['recall'],
            'precision_by_range': chance['precision_by_range'],
            'recall_by_range': chance['recall_by_range'],
        },
        'tracks': trk_sum,
        # judged by the water at the bow (/truth/bow): every prediction a subscriber reads, phantoms too
        'impacts': pool.impacts.summary() if pool.impacts.bow_hs_m else None,
        # the same frames, a perfect crest tracker: the simulator's crests on the track at constant speed
        'impacts_ceiling': pool.ceiling.summary() if pool.ceiling.bow_hs_m else None,
        'max_range_m': params.max_range_m,
        'match': {
            'max_dist_px': params.max_dist_px,
            'max_angle_deg': params.max_angle_deg,
            'min_overlap': params.min_overlap,
            'min_height_m': params.min_height_m,
            'min_truth_length_px': params.min_truth_length_px,
        },
        'camera': same('camera', 'differs between runs (see runs)'),
        'detector_camera_height_m': same('detector_camera_height_m', None),
        'duplicate_stamps': dups,
        'camera_height_estimated_m': float(np.median(pool.heights)) if pool.heights else None,
        'n_runs': len(pool.runs),
        'runs': pool.runs,
    }
    for source, sc in pool.sources.items():
        s = sc.summary()
        out['by_input'][source] = {
            'precision': s['precision'],
            'recall': s['recall'],
            'recall_hiding': s['recall_hiding'],
            'range_rel_error_median': s['range_rel_error_median'],
            'n_frames': s['n_frames'],
            'n_detections': s['n_detections'],
            'n_frames_without_horizon': pool.no_horizon.get(source, 0),
        }
    return out


# --------------------------------------------------------------------------- command line
def _fmt(x, spec: str = '.3f') -> str:
    if x is None:
        return '-'
    return format(x, spec) if abs(x) < 1e4 else format(x, '.2g')  # a TTI of a stalled track


def print_table(out: dict) -> None:
    """Human-readable summary of :func:`evaluate`'s result."""
    ln = out['lines']
    if out.get('n_runs', 1) > 1:
        print(f'pooled over {out["n_runs"]} runs: ' + ', '.join(Path(r['bag']).name for r in out['runs']))
    print(
        f'wave lines (truth crests within {out["max_range_m"]:g} m; match <= {out["match"]["max_dist_px"]:g} px, '
        f'<= {out["match"]["max_angle_deg"]:g} deg, overlap >= {out["match"]["min_overlap"]:g})'
    )
    print(f'  {"input":<22}{"precision":>10}{"recall":>8}{"rec.hide":>9}{"range err":>10}{"detections":>11}')
    print(
        f'  {"graph /waves/lines":<22}{_fmt(ln["precision"]):>10}{_fmt(ln["recall"]):>8}'
        f'{_fmt(ln["recall_hiding"]):>9}{_fmt(ln["range_rel_error_median"]):>10}{ln["n_detections"]:>11}'
    )
    for src, s in out['by_input'].items():
        if s is None:
            print(f'  {"offline " + src:<22}{"(no input)":>10}')
        else:
            print(
                f'  {"offline " + src:<22}{_fmt(s["precision"]):>10}{_fmt(s["recall"]):>8}'
                f'{_fmt(s["recall_hiding"]):>9}{_fmt(s["range_rel_error_median"]):>10}{s["n_detections"]:>11}'
            )

    def by_range(d):
        return '{' + ', '.join(f'{k}: {_fmt(v, ".2f")}' for k, v in d.items()) + '}'

    print(
        f'  frames {out["n_frames"]}, in-range truth crests {out["n_truth_crests"]}, '
        f'recall by range {by_range(ln["recall_by_range"])}, precision by range {by_range(ln["precision_by_range"])}'
    )
    ctl = out.get('lines_shifted_control')
    if ctl:
        print(
            f"  chance level, the graph's lines moved {ctl['shift_px']:g} px up and down: precision "
            f'{_fmt(ctl["precision"])}, recall {_fmt(ctl["recall"])}; by range: recall '
            f'{by_range(ctl["recall_by_range"])}, precision {by_range(ctl["precision_by_range"])}'
        )
    bad = {k: v for k, v in out.get('duplicate_stamps', {}).items() if k.startswith('/waves')}
    if bad:
        print(f'  WARNING: repeated stamps {bad} (kept the first): another graph on this ROS domain?')
    tr = out['tracks']
    print('time to impact, |TTI_track - TTI_truth| (s), confirmed tracks associated by range')
    print(
        f'  {"TTI truth":<10}{"n":>6}{"waves":>6}{"median":>9}{"95% interval":>15}{"p90":>9}{"covered":>9}'
        f'   kinematic truth (range/speed now):{"n":>6}{"median":>9}{"p90":>9}'
    )
    for k in TTI_KEYS:
        ci = tr['tti_abs_error_median_ci95_s'][k]
        ci_text = f'{_fmt(ci[0], ".2f")}-{_fmt(ci[1], ".2f")}' if ci else '-'
        print(
            f'  {k + " s":<10}{out["n_tti_samples"][k]:>6}{tr["n_tti_waves"][k]:>6}'
            f'{_fmt(out["tti_abs_error_median_s"][k], ".2f"):>9}{ci_text:>15}'
            f'{_fmt(out["tti_abs_error_p90_s"][k], ".2f"):>9}{_fmt(tr["tti_coverage"][k], ".2f"):>9}'
            f'{"":>35}{tr["n_tti_kinematic_samples"][k]:>6}'
            f'{_fmt(tr["tti_kinematic_abs_error_median_s"][k], ".2f"):>9}'
            f'{_fmt(tr["tti_kinematic_abs_error_p90_s"][k], ".2f"):>9}'
        )
    print(
        f'  every associated sample of an arriving wave: n {tr["n_tti_samples_all"]}, '
        f'median {_fmt(tr["tti_abs_error_median_all_s"], ".2f")}'
    )
    fl = tr.get('tti_cv_floor')
    if fl:
        print(
            '  constant-velocity floor (truth range / truth speed now vs arrival), median s: '
            + ', '.join(f'{k} s {_fmt(fl[k]["median_s"], ".2f")} (n {fl[k]["n"]})' for k in TTI_KEYS)
        )
    print(
        f'  confirmed tracks {tr["n_confirmed_tracks"]} ({tr["n_confirmed_tracks_never_associated"]} never '
        f'associated with a truth wave), associated samples {tr["n_associated_samples"]}, '
        f'truth waves tracked {tr["n_truth_waves_tracked"]}, id switches {out["id_switches"]}'
    )
    print(
        f'  wave height (track vs truth trough-to-crest): relative error median '
        f'{_fmt(tr["track_height_rel_error_median"], ".2f")}, '
        f'signed {_fmt(tr["track_height_rel_error_signed_median"], ".2f")} '
        f'(n {tr["n_track_height_samples"]})'
    )
    print(
        f'  closing speed > 0 for approaching waves: {_fmt(tr["closing_speed_positive_fraction"])}, '
        f'|speed error| median {_fmt(tr["closing_speed_abs_error_median"], ".2f")} m/s, '
        f'|range error| median {_fmt(tr["track_range_abs_error_median_m"], ".2f")} m'
    )
    im, ceil = out.get('impacts'), out.get('impacts_ceiling') or {}
    if im:
        print(
            f'impacts judged by the water at the bow (hits: crests of waves >= {im["min_hit_height_m"]:g} m, '
            f'{im["n_hits"]}; recall on waves >= 0.5 Hs, {im["n_recall_hits"]}; right within '
            f'{im["tolerance_s"]:g} s); every confirmed approaching track / the next impact only / the '
            f"ceiling (the simulator's crests on the track at constant speed)"
        )
        print(
            f'  {"lead":<8}{"n":>7}{"precision":>10}{"median":>8}{"recall":>8}   {"n":>7}{"precision":>10}'
            f'{"median":>8}{"recall":>8}   {"ceiling P":>9}{"median":>8}'
        )
        for k, a in im['all'].items():
            b = im['next_impact'][k]
            c = (ceil.get('all') or {}).get(k, {})
            print(
                f'  {k + " s":<8}{a["n_predictions"]:>7}{_fmt(a["precision"], ".2f"):>10}'
                f'{_fmt(a["median_abs_error_s"], ".2f"):>8}{_fmt(a["recall"], ".2f"):>8}   {b["n_predictions"]:>7}'
                f'{_fmt(b["precision"], ".2f"):>10}{_fmt(b["median_abs_error_s"], ".2f"):>8}'
                f'{_fmt(b["recall"], ".2f"):>8}   {_fmt(c.get("precision"), ".2f"):>9}'
                f'{_fmt(c.get("median_abs_error_s"), ".2f"):>8}'
            )


def main(argv: list[str]) -> int:
    """``wave eval waves``: see the module docstring."""
    parser = argparse.ArgumentParser(
        prog='wave eval waves',
        description='Wave lines and tracks of a graph output bag against the simulator truth it recorded.',
    )
    parser.add_argument(
        '--bag', required=True, action='append', help='graph output (./wave run --out); repeat to pool several runs'
    )
    parser.add_argument(
        '--input',
        action='append',
        help='the simulator bag that was replayed (left images, camera_info); with several '
        '--bag, one --input per --bag, in the same order',
    )
    parser.add_argument('--json', type=Path, help='write the metrics as JSON')
    parser.add_argument(
        '--max-range',
        type=float,
        default=EvalParams.max_range_m,
        help='m, effective range: truth crests beyond it are not scored (default 20)',
    )
    parser.add_argument('--max-dist', type=float, default=EvalParams.max_dist_px, help='px, match distance')
    parser.add_argument(
        '--min-height', type=float, default=EvalParams.min_height_m, help='m, smallest scored crest (prominence)'
    )
    parser.add_argument('--max-angle', type=float, default=EvalParams.max_angle_deg, help='deg, match angle')
    parser.add_argument(
        '--min-hit-height',
        type=float,
        default=EvalParams.min_hit_height_m,
        help='m, smallest wave at the bow (trough to crest) whose crest counts as a real hit (default 0.06)',
    )
    parser.add_argument(
        '--camera-height',
        type=float,
        default=None,
        help='m, camera over the water (default: estimated per frame from the truth crests)',
    )
    parser.add_argument('--no-by-input', action='store_true', help='skip the offline detector comparison')
    args = parser.parse_args(argv)
    params = EvalParams(
        max_dist_px=args.max_dist,
        max_angle_deg=args.max_angle,
        max_range_m=args.max_range,
        min_height_m=args.min_height,
        min_hit_height_m=args.min_hit_height,
    )
    inputs = args.input or [None] * len(args.bag)
    if len(inputs) != len(args.bag):
        raise ValueError(f'{len(args.bag)} --bag but {len(inputs)} --input: give one --input per --bag, or none')
    out = evaluate_runs(
        list(zip(args.bag, inputs)), params, by_input=not args.no_by_input, camera_height=args.camera_height
    )
    print_table(out)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1, default=float))
    return 0
