"""Impacts judged by the water at the bow: the hits that really came, and how the predicted ones fare.

A real hit is the crest of a zero-upcrossing wave of the sea-surface elevation under the bow
(a series sampled from the sea's physics, not from any bookkeeping of crests): the time the
elevation peaks between two up-crossings of the mean water level, for waves at least
``min_height_m`` from trough to crest. A prediction is what a subscriber reads in one
/waves/tracks message: a confirmed, approaching track predicts a hit at the message's stamp plus
its time to impact, ``lead_s`` ahead. Scored by lead-time bin (s):

* precision: share of the predictions in the bin whose hit lies within ``tolerance_s`` of a real
  hit (a phantom track, near no truth wave, is a miss like any other);
* median_abs_error_s: median distance of the predicted hits to the nearest real hit;
* recall: share of the real hits of waves at least ``recall_height_m`` high (0.5 Hs) that some
  prediction made ``lead`` before them (within the bin) put within ``tolerance_s``; hits too
  early in the run to have been seen at that lead are not counted.

The same metrics for the "next impact" alone (the track each message names as next).
Times are in seconds on one clock (the message stamps and the bow samples' stamps).

The ceiling (:func:`ceiling_predictions`) scores, the same way, a perfect crest tracker: the
simulator's own crests on the boat's track (``/truth/waves``, maxima of the physical surface along
the centreline), each extrapolated at the closing speed it had over the last second. What it
misses, no tracker of crests at constant velocity can get: crests that fade in their wave group,
change speed or leave the track before they reach the bow.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from wave_perception.seastate import zero_upcrossing_waves

LEAD_CENTRES_S = (1.0, 2.0, 3.0, 5.0, 8.0)


@dataclass(frozen=True)
class Hit:
    """A crest at the bow: time_s when the elevation peaks, crest_m above mean water, height_m
    trough to crest of its zero-upcrossing wave."""

    time_s: float
    crest_m: float
    height_m: float


@dataclass(frozen=True)
class Prediction:
    """A predicted hit: made_s the message stamp, hit_s = made_s + time to impact, next_impact
    True for the track the message names as the next impact."""

    made_s: float
    hit_s: float
    next_impact: bool = False

    @property
    def lead_s(self) -> float:
        return self.hit_s - self.made_s


def bow_hits(t: Sequence[float], eta: Sequence[float], min_height_m: float) -> list[Hit]:
    """The crests of the zero-upcrossing waves of eta (m, about the mean water level 0) sampled at
    t (s, increasing) that are at least min_height_m high; each at its highest sample, refined by
    a parabola through it and its neighbours."""
    t = np.asarray(t, float)
    eta = np.asarray(eta, float)
    if t.shape != eta.shape or t.ndim != 1:
        raise ValueError(f'bow_hits: t and eta must be 1-D of one length, got {t.shape} and {eta.shape}')
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise ValueError('bow_hits: sample times must increase')
    hits = []
    for height, period, start in zero_upcrossing_waves(t, eta, start='upcrossing'):
        if height < min_height_m:
            continue
        inside = np.flatnonzero((t >= start) & (t < start + period))
        if inside.size == 0:
            continue
        k = int(inside[np.argmax(eta[inside])])
        t_peak, crest = float(t[k]), float(eta[k])
        if 0 < k < t.size - 1:
            a, b, c = eta[k - 1], eta[k], eta[k + 1]
            den = a - 2.0 * b + c
            if den < 0:
                off = 0.5 * (a - c) / den
                t_peak += off * 0.5 * (t[k + 1] - t[k - 1])
                crest = float(b - 0.25 * (a - c) * off)
        hits.append(Hit(t_peak, crest, float(height)))
    return hits


def ceiling_predictions(
    frames: Iterable[tuple[float, Sequence[tuple[int, float]]]], history_s: float = 1.0
) -> list[Prediction]:
    """Predicted hits of a perfect crest tracker: frames are (stamp s, [(crest id, range m), ...]) in
    time order; each crest seen over at least 0.8 history_s predicts a hit at stamp + range / speed,
    speed = the closing speed (m/s) of a least-squares line through its ranges of the last
    history_s, if positive. The nearest hit of each frame is its next impact. Memory: the crests of
    the last history_s only."""
    if not history_s > 0:
        raise ValueError(f'ceiling_predictions: history_s must be > 0, got {history_s}')
    seen: dict[int, deque] = {}
    out: list[Prediction] = []
    for stamp_s, crests in frames:
        frame: list[tuple[float, float]] = []
        for crest_id, range_m in crests:
            hist = seen.setdefault(int(crest_id), deque())
            hist.append((float(stamp_s), float(range_m)))
            while hist[0][0] < stamp_s - history_s - 1e-6:
                hist.popleft()
            if len(hist) < 2 or hist[-1][0] - hist[0][0] < 0.8 * history_s:
                continue
            t, r = np.array(hist).T
            speed = -float(np.polyfit(t - t[-1], r, 1)[0])
            if speed > 0 and range_m > 0:
                frame.append((float(stamp_s), float(stamp_s) + float(range_m) / speed))
        for crest_id in [k for k, h in seen.items() if h[-1][0] < stamp_s - history_s]:
            del seen[crest_id]
        nearest = min((h for _, h in frame), default=None)
        out.extend(Prediction(made, hit, hit == nearest) for made, hit in frame)
    return out


def significant_height(eta: Sequence[float]) -> float:
    """Hs = 4 std of the elevation series (m)."""
    eta = np.asarray(eta, float)
    return 4.0 * float(np.std(eta)) if eta.size > 1 else 0.0


def _nearest_distance(times: np.ndarray, hits: np.ndarray) -> np.ndarray:
    """Distance (s) of each time to the nearest hit (inf without hits); hits sorted."""
    if hits.size == 0:
        return np.full(times.shape, math.inf)
    i = np.clip(np.searchsorted(hits, times), 1, hits.size) - 1
    j = np.clip(i + 1, 0, hits.size - 1)
    return np.minimum(np.abs(times - hits[i]), np.abs(times - hits[j]))


@dataclass
class _Bin:
    """One lead bin's pooled samples."""

    dist: list = field(default_factory=list)  # s, each prediction's distance to the nearest real hit
    seen: int = 0  # recall hits that could have been foreseen at this lead
    found: int = 0  # of those, foreseen

    def summary(self, tolerance_s: float) -> dict:
        d = np.asarray(self.dist, float)
        return {
            'precision': float(np.mean(d <= tolerance_s)) if d.size else None,
            'median_abs_error_s': float(np.median(d)) if d.size and np.isfinite(d).any() else None,
            'n_predictions': int(d.size),
            'recall': self.found / self.seen if self.seen else None,
            'n_recall_hits': self.seen,
        }


@dataclass
class ImpactScores:
    """Predicted hits against the bow's real hits, pooled over runs (see the module docstring)."""

    min_height_m: float = 0.06  # m, trough to crest: the smallest wave whose crest is a real hit
    recall_fraction_of_hs: float = 0.5  # recall is measured on waves at least this x Hs (bow) high
    tolerance_s: float = 0.5  # s, a predicted hit this close to a real one is right
    half_width_s: float = 0.25  # s, half width of the lead bins
    centres_s: tuple = LEAD_CENTRES_S
    n_hits: int = 0
    n_recall_hits: int = 0
    bow_hs_m: list = field(default_factory=list)  # per run
    recall_height_m: list = field(default_factory=list)  # per run
    bins: dict = field(default_factory=dict)  # ('all' | 'next_impact', centre) -> _Bin

    def add_run(
        self,
        predictions: Sequence[Prediction],
        bow_t: Sequence[float],
        bow_eta: Sequence[float],
        observed_from_s: float,
        observed_to_s: float,
    ) -> None:
        """Score one run: its predictions (stamps on the bow samples' clock), its bow series, and the
        span of its /waves/tracks stamps (a hit is only counted in a bin's recall if a prediction at
        that lead could have been made inside it)."""
        hs = significant_height(bow_eta)
        hits = bow_hits(bow_t, bow_eta, self.min_height_m)
        recall_height = max(self.min_height_m, self.recall_fraction_of_hs * hs)
        recall_hits = [h.time_s for h in hits if h.height_m >= recall_height]
        self.bow_hs_m.append(hs)
        self.recall_height_m.append(recall_height)
        self.n_hits += len(hits)
        self.n_recall_hits += len(recall_hits)
        hit_times = np.sort(np.array([h.time_s for h in hits], float))
        for kind in ('all', 'next_impact'):
            chosen = [p for p in predictions if kind == 'all' or p.next_impact]
            made = np.array([p.made_s for p in chosen], float)
            lead = np.array([p.lead_s for p in chosen], float)
            dist = _nearest_distance(made + lead, hit_times)
            for c in self.centres_s:
                b = self.bins.setdefault((kind, c), _Bin())
                sel = np.abs(lead - c) <= self.half_width_s
                b.dist.extend(dist[sel].tolist())
                for h in recall_hits:
                    first, last = h - c - self.half_width_s, h - c + self.half_width_s
                    if first < observed_from_s or last > observed_to_s:
                        continue
                    b.seen += 1
                    window = sel & (made >= first) & (made <= last)
                    b.found += bool(np.any(np.abs(made[window] + lead[window] - h) <= self.tolerance_s))

    def summary(self) -> dict:
        """JSON-ready: per kind ('all', 'next_impact') and lead bin ('1', '2', ...), precision,
        median_abs_error_s, recall and their counts; the thresholds used."""
        out = {
            kind: {f'{c:g}': self.bins.get((kind, c), _Bin()).summary(self.tolerance_s) for c in self.centres_s}
            for kind in ('all', 'next_impact')
        }
        out.update(
            min_hit_height_m=float(self.min_height_m),
            recall_hit_height_m=[float(h) for h in self.recall_height_m],
            bow_hs_m=[float(h) for h in self.bow_hs_m],
            n_hits=self.n_hits,
            n_recall_hits=self.n_recall_hits,
            tolerance_s=float(self.tolerance_s),
            lead_half_width_s=float(self.half_width_s),
        )
        return out
