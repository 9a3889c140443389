"""``./wave eval stereo --bag BAG --json OUT.json``: disparity and confidence against simulator truth.

The bag is either a simulator bag (the images are matched here with the disparity node's own
:class:`~wave_perception.stereo.matcher.StereoMatcher` and default parameters) or a graph output that
recorded ``/stereo/disparity`` and ``/stereo/confidence`` next to the truth topics. Metrics,
pooled over all frames:

* evaluated pixels: finite ``/truth/disparity`` (water), not ``/truth/occlusion``, and with the
  true disparity inside the matcher's search range (a near-field pixel beyond it cannot be
  matched; their share is ``out_of_range_fraction``, and they count in the AUC);
* ``bad_pixel_fraction``: share of evaluated pixels with an estimate whose |error| > 1 px;
  ``density``: share of evaluated pixels that have an estimate; ``bad_pixel_fraction_all``
  counts a missing estimate as bad too; ``mae_px``: mean |error| where estimated;
* ``occluded_low_conf_fraction``: share of truth-occluded water pixels with confidence < 0.5;
* ``auc``: ROC AUC of (1 - confidence) for telling erroneous pixels (no estimate, or
  |error| > 1 px) from good ones, over all water pixels, occluded ones included.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CameraInfo, Image
from stereo_msgs.msg import DisparityImage

from wave_perception.bag.bagio import bag_topics, open_bag
from wave_perception.ros.images import image_to_array
from wave_perception.ros.messages import stamp_ns
from wave_perception.stereo.matcher import CameraModel, StereoMatcher, StereoParams


def roc_auc(score: np.ndarray, label: np.ndarray) -> float:
    """Area under the ROC curve of ``score`` for the boolean ``label`` (rank formula, ties averaged)."""
    score = np.asarray(score, float).ravel()
    label = np.asarray(label, bool).ravel()
    n_pos, n_neg = int(label.sum()), int((~label).sum())
    if n_pos == 0 or n_neg == 0:
        return float('nan')
    order = np.argsort(score, kind='mergesort')
    ranks = np.empty(len(score), float)
    sorted_scores = score[order]
    # average ranks over ties
    boundaries = np.flatnonzero(np.diff(sorted_scores)) + 1
    starts = np.concatenate([[0], boundaries])
    ends = np.concatenate([boundaries, [len(score)]])
    for a, b in zip(starts, ends):
        ranks[order[a:b]] = 0.5 * (a + b - 1) + 1
    return float((ranks[label].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


@dataclass
class StereoScores:
    """Pooled pixel counts and samples for the metrics (see the module docstring)."""

    evaluated: int = 0
    water: int = 0
    out_of_range: int = 0
    estimated: int = 0
    bad: int = 0
    abs_error_sum: float = 0.0
    occluded: int = 0
    occluded_low_conf: int = 0
    frames: int = 0
    conf_samples: list = field(default_factory=list)
    error_samples: list = field(default_factory=list)

    def add(
        self,
        disparity: np.ndarray,
        valid: np.ndarray,
        confidence: np.ndarray,
        truth: np.ndarray,
        occluded: np.ndarray,
        search: tuple[float, float],
        rng: np.random.Generator,
        samples_per_frame: int = 20000,
    ) -> None:
        water = np.isfinite(truth)
        in_range = water & (truth >= search[0]) & (truth <= search[1])
        self.water += int(water.sum())
        self.out_of_range += int((water & ~in_range).sum())
        ev = in_range & ~occluded
        est = ev & valid
        err = np.abs(disparity - truth)
        self.evaluated += int(ev.sum())
        self.estimated += int(est.sum())
        self.bad += int((err[est] > 1.0).sum())
        self.abs_error_sum += float(err[est].sum())
        occ = water & occluded
        self.occluded += int(occ.sum())
        self.occluded_low_conf += int((confidence[occ] < 0.5).sum())
        wrong = water & (~valid | ~(err <= 1.0))
        idx = np.flatnonzero(water.ravel())
        if len(idx) > samples_per_frame:
            idx = rng.choice(idx, samples_per_frame, replace=False)
        self.conf_samples.append(confidence.ravel()[idx])
        self.error_samples.append(wrong.ravel()[idx])
        self.frames += 1

    def summary(self) -> dict:
        conf = np.concatenate(self.conf_samples) if self.conf_samples else np.zeros(0)
        wrong = np.concatenate(self.error_samples) if self.error_samples else np.zeros(0, bool)
        return {
            'bad_pixel_fraction': self.bad / max(self.estimated, 1),
            'mae_px': self.abs_error_sum / max(self.estimated, 1),
            'occluded_low_conf_fraction': self.occluded_low_conf / max(self.occluded, 1),
            'auc': roc_auc(1.0 - conf, wrong),
            'density': self.estimated / max(self.evaluated, 1),
            'out_of_range_fraction': self.out_of_range / max(self.water, 1),
            'bad_pixel_fraction_all': (self.bad + self.evaluated - self.estimated) / max(self.evaluated, 1),
            'frames': self.frames,
            'evaluated_pixels': self.evaluated,
            'occluded_pixels': self.occluded,
        }


def evaluate_bag(bag: str, params: StereoParams | None = None, max_frames: int | None = None) -> dict:
    """Metrics of one bag (see the module docstring)."""
    reader = open_bag(bag)
    topics = bag_topics(reader)
    for needed in ('/truth/disparity', '/truth/occlusion'):
        if needed not in topics:
            raise ValueError(f'{bag}: no {needed}: not a simulator bag (or its truth was not recorded)')
    recorded = '/stereo/disparity' in topics and '/stereo/confidence' in topics
    if not recorded and '/stereo/left/image_raw' not in topics:
        raise ValueError(f'{bag}: neither /stereo/disparity nor the stereo images to match')
    wanted = ['/truth/disparity', '/truth/occlusion'] + (
        ['/stereo/disparity', '/stereo/confidence']
        if recorded
        else [
            '/stereo/left/image_raw',
            '/stereo/right/image_raw',
            '/stereo/left/camera_info',
            '/stereo/right/camera_info',
        ]
    )
    by_stamp: dict[int, dict] = {}
    conns = [c for c in reader.connections if c.topic in wanted]
    types = {
        '/stereo/disparity': DisparityImage,
        '/stereo/left/camera_info': CameraInfo,
        '/stereo/right/camera_info': CameraInfo,
    }
    for conn, _, data in reader.messages(connections=conns):
        msg = deserialize_message(bytes(data), types.get(conn.topic, Image))
        by_stamp.setdefault(stamp_ns(msg.header.stamp), {})[conn.topic] = msg
    matcher = None
    scores = StereoScores()
    rng = np.random.default_rng(0)
    for stamp in sorted(by_stamp):
        item = by_stamp[stamp]
        if not all(t in item for t in wanted):
            continue
        truth = image_to_array(item['/truth/disparity'])
        occluded = image_to_array(item['/truth/occlusion']) > 127
        if recorded:
            dmsg = item['/stereo/disparity']
            disparity = image_to_array(dmsg.image).astype(np.float32)
            valid = disparity >= dmsg.min_disparity
            confidence = image_to_array(item['/stereo/confidence'])
            search = (dmsg.min_disparity, dmsg.max_disparity)
        else:
            if matcher is None:
                cams = [
                    CameraModel.from_arrays(i.k, i.d, i.r, i.p, i.width, i.height)
                    for i in (item['/stereo/left/camera_info'], item['/stereo/right/camera_info'])
                ]
                matcher = StereoMatcher(params or StereoParams(), cams[0], cams[1])
            result = matcher.compute(
                image_to_array(item['/stereo/left/image_raw']), image_to_array(item['/stereo/right/image_raw'])
            )
            disparity, valid, confidence = result.disparity, result.valid, result.confidence
            search = (result.min_disparity, result.max_disparity)
        scores.add(disparity, valid, confidence, truth, occluded, search, rng)
        if max_frames and scores.frames >= max_frames:
            break
    if scores.frames == 0:
        raise ValueError(f'{bag}: no frame has both an estimate and its truth')
    out = scores.summary()
    out['source'] = 'recorded /stereo/disparity' if recorded else 'matched here (StereoMatcher defaults)'
    return out


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog='wave eval stereo', description='Disparity and confidence against the simulator truth of a bag.'
    )
    parser.add_argument('--bag', required=True)
    parser.add_argument('--json', type=Path, help='write the metrics as JSON')
    parser.add_argument('--max-frames', type=int, default=None)
    args = parser.parse_args(argv)
    out = evaluate_bag(args.bag, max_frames=args.max_frames)
    for key in (
        'bad_pixel_fraction',
        'mae_px',
        'occluded_low_conf_fraction',
        'auc',
        'density',
        'out_of_range_fraction',
        'bad_pixel_fraction_all',
        'frames',
    ):
        print(f'{key:<28} {out[key]:.4f}' if isinstance(out[key], float) else f'{key:<28} {out[key]}')
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    return 0
