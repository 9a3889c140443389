"""Evaluate :class:`HorizonDetector` against ground-truth horizon points (e.g. InfML-HDD frames).

Ground truth: a JSON-lines file, one object per image with ``x_coordinate`` and ``y_coordinate``
(lists of horizon points, px) and ``raw_file`` (image path relative to the file's folder, or to
``images_dir``).  The truth line is the least-squares fit v = a u + b through those points.

Per frame: position error = |v_det(w/2) - v_truth(w/2)| in px at the image's centre column u = w/2,
angle error = |atan(slope_det) - atan(slope_truth)| in degrees.  A frame the detector calls
invalid counts as an infinite error.  Frames are processed independently: the detector is given
``stamp_s=None`` (track and temporal filter reset every frame) because the frames of the data set
are not a continuous video (their file-name timestamps jump by seconds to minutes).  With
``sequence=True`` (``--sequence``) the frames are instead tracked in file-name time order with
those stamps, the detector resetting itself on gaps longer than ``max_gap_s``.

Command line: ``python -m horizon_imu.horizon_eval --images DIR --gt FILE.jsonl --json OUT.json``
(``./wave horizon-eval``). Results on ``horizon_ir``: docs/horizon_imu.md#accuracy-and-speed-on-infrared-frames.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import cv2
import numpy as np

from horizon_imu.horizon import HorizonDetector, HorizonParams


def load_ground_truth(gt_path: str) -> list[dict]:
    """Read the JSON-lines truth; returns dicts with raw_file, slope, intercept (truth line, px)."""
    rows = []
    with open(gt_path, encoding='utf-8') as fh:
        for n, line in enumerate(fh, 1):
            if not line.strip():
                continue
            try:
                d = json.loads(line)
                x = np.asarray(d['x_coordinate'], dtype=float)
                y = np.asarray(d['y_coordinate'], dtype=float)
                raw = str(d['raw_file'])
            except (json.JSONDecodeError, KeyError, TypeError) as exc:
                raise ValueError(f'{gt_path}:{n}: bad ground-truth line ({exc})') from None
            if len(x) < 2 or len(x) != len(y) or np.ptp(x) <= 0:
                raise ValueError(f'{gt_path}:{n}: need >= 2 horizon points with distinct x')
            a, b = np.polyfit(x, y, 1)
            rows.append({'raw_file': raw, 'slope': float(a), 'intercept': float(b)})
    if not rows:
        raise ValueError(f'{gt_path}: no ground-truth lines')
    return rows


def _resolve(images_dir: str, gt_path: str, raw: str) -> str:
    """Image path: try images_dir/raw, images_dir/basename(raw), then gt folder/raw."""
    for cand in (
        os.path.join(images_dir, raw),
        os.path.join(images_dir, os.path.basename(raw)),
        os.path.join(os.path.dirname(os.path.abspath(gt_path)), raw),
    ):
        if os.path.isfile(cand):
            return cand
    raise ValueError(f'image {raw!r} of the ground truth not found under {images_dir}')


def load_frames(images_dir: str, gt_path: str) -> tuple[list[np.ndarray], list[dict]]:
    """Preload the grey images (uint8, H x W) listed in the truth, in truth order."""
    if not os.path.isdir(images_dir):
        raise ValueError(f'--images {images_dir!r} is not a directory')
    truth = load_ground_truth(gt_path)
    frames = []
    for t in truth:
        path = _resolve(images_dir, gt_path, t['raw_file'])
        img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise ValueError(f'cannot read image {path}')
        frames.append(img)
    return frames, truth


def frame_errors(result, truth: dict, width: int) -> tuple[float, float]:
    """(position error px at u = w/2, angle error deg); inf for an invalid result."""
    if not result.valid:
        return math.inf, math.inf
    u = width / 2.0
    v_t = truth['slope'] * u + truth['intercept']
    pos = abs(result.slope * u + result.intercept - v_t)
    ang = abs(math.degrees(math.atan(result.slope) - math.atan(truth['slope'])))
    return pos, ang


def benchmark(frames: list[np.ndarray], params: HorizonParams | None = None, repeats: int = 3) -> dict:
    """Detection speed on preloaded frames: fps of the fastest of ``repeats`` passes.

    The fastest pass is reported because the machine is shared: slower passes measure the other
    processes, not the detector.  Also returns the mean-pass fps.
    """
    if not frames:
        raise ValueError('benchmark needs at least one frame')
    det = HorizonDetector(params)
    det.detect(frames[0], None)  # builds the cached line geometry
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        for f in frames:
            det.detect(f, None)
        times.append(time.perf_counter() - t0)
    best, mean = min(times), sum(times) / len(times)
    return {
        'fps': len(frames) / best if best > 0 else math.inf,
        'fps_mean': len(frames) / mean if mean > 0 else math.inf,
        'ms_per_frame': 1e3 * best / len(frames),
    }


def stamp_from_name(path: str) -> float | None:
    """Seconds since the epoch from a name like 2021-08-29-20-39-19.png (UTC assumed), else None."""
    import calendar

    stem = os.path.splitext(os.path.basename(path))[0]
    try:
        return float(calendar.timegm(time.strptime(stem, '%Y-%m-%d-%H-%M-%S')))
    except ValueError:
        return None


def evaluate(
    images_dir: str, gt_path: str, params: HorizonParams | None = None, timing_repeats: int = 3, sequence: bool = False
) -> dict:
    """Run the detector on every frame independently and summarise the errors.

    Returns median_position_px, p90_position_px, median_angle_deg, p90_angle_deg,
    within_2px_05deg (share of frames with both errors within 2 px and 0.5 deg), fps (detection
    only, images preloaded, single process, fastest of ``timing_repeats`` passes), n_frames,
    n_invalid, and per-frame ``frames``.
    """
    frames, truth = load_frames(images_dir, gt_path)
    det = HorizonDetector(params)
    if sequence:
        # frames sorted by the time in their names, tracked with those stamps; the detector
        # resets itself wherever the gap exceeds params.max_gap_s
        stamps = [stamp_from_name(t['raw_file']) for t in truth]
        if any(st is None for st in stamps):
            raise ValueError('sequence mode needs YYYY-mm-dd-HH-MM-SS image names')
        order = sorted(range(len(frames)), key=lambda i: stamps[i])
        results = [None] * len(frames)
        for i in order:
            results[i] = det.detect(frames[i], stamps[i])
    else:
        results = [det.detect(f, None) for f in frames]
    # timing on preloaded images, detection alone
    fps = benchmark(frames, params, repeats=timing_repeats)['fps']
    pos, ang, per = [], [], []
    for f, r, t in zip(frames, results, truth):
        e_p, e_a = frame_errors(r, t, f.shape[1])
        pos.append(e_p)
        ang.append(e_a)
        per.append(
            {
                'raw_file': t['raw_file'],
                'valid': bool(r.valid),
                'position_px': e_p if math.isfinite(e_p) else None,
                'angle_deg': e_a if math.isfinite(e_a) else None,
                'confidence': float(r.confidence),
            }
        )
    pos_a, ang_a = np.array(pos), np.array(ang)

    def pct(a: np.ndarray, q: float) -> float:
        # 'inverted_cdf' keeps inf (invalid frames) meaningful instead of producing nan
        return float(np.percentile(a, q, method='inverted_cdf'))

    return {
        'median_position_px': pct(pos_a, 50),
        'p90_position_px': pct(pos_a, 90),
        'median_angle_deg': pct(ang_a, 50),
        'p90_angle_deg': pct(ang_a, 90),
        'within_2px_05deg': float(np.mean((pos_a <= 2.0) & (ang_a <= 0.5))),
        'fps': float(fps),
        'n_frames': len(frames),
        'n_invalid': int(sum(not r.valid for r in results)),
        'mode': (
            'sequence (stamps from file names, reset on gaps > max_gap_s)'
            if sequence
            else 'independent frames (stamp_s=None, detector reset every frame)'
        ),
        'n_roi': int(sum(bool(r.valid and r.used_roi) for r in results)),
        'frames': per,
    }


def _json_safe(x: float) -> float | str:
    return x if math.isfinite(x) else 'inf'


def main(argv: list[str] | None = None) -> int:
    """``--images DIR --gt FILE.jsonl --json OUT.json``; prints the summary, returns 0 (2 on error)."""
    ap = argparse.ArgumentParser(prog='wave horizon-eval', description=__doc__.splitlines()[0])
    ap.add_argument('--images', required=True, help="folder of the images (or the truth's folder)")
    ap.add_argument('--gt', required=True, help='ground-truth JSON-lines file')
    ap.add_argument('--json', required=True, help='where to write the summary JSON')
    ap.add_argument('--repeats', type=int, default=3, help='timing passes over the frames')
    ap.add_argument('--method', default='gradient', help='gradient (default) or seed_canny (baseline)')
    ap.add_argument(
        '--sequence',
        action='store_true',
        help='track frames in file-name time order instead of treating them independently',
    )
    ap.add_argument('--max-gap', type=float, default=None, help='with --sequence: reset gap (s)')
    args = ap.parse_args(argv)
    try:
        params = HorizonParams(method=args.method)
        if args.max_gap is not None:
            params.max_gap_s = args.max_gap
        summary = evaluate(args.images, args.gt, params=params, timing_repeats=args.repeats, sequence=args.sequence)
        out = {k: (_json_safe(v) if isinstance(v, float) else v) for k, v in summary.items()}
        with open(args.json, 'w', encoding='utf-8') as fh:
            json.dump(out, fh, indent=1)
    except (ValueError, OSError) as exc:
        print(f'wave horizon-eval: error: {exc}', file=sys.stderr)
        return 2
    keys = (
        'median_position_px',
        'p90_position_px',
        'median_angle_deg',
        'p90_angle_deg',
        'within_2px_05deg',
        'fps',
        'n_frames',
        'n_invalid',
    )
    print(' '.join(f'{k}={out[k]:.3f}' if isinstance(out[k], float) else f'{k}={out[k]}' for k in keys))
    return 0


if __name__ == '__main__':
    sys.exit(main())
