"""``./wave bench waves``: wave-line detector and tracker time per frame at 640x360.

On the frames of ``bags/sea`` (disparity and confidence computed first by the disparity node's
matcher with config/disparity.yaml, the bag's truth horizon; ``detector_ms``, ``tracker_ms``) and
on a synthetic sea plane with three clean holes (``synthetic``: much less work than a rendered
sea). Numbers to report, never test assertions.
"""

from __future__ import annotations

import random
import time
from pathlib import Path

import numpy as np

from wave_perception.geometry.sea_plane import DEFAULT_CAMERA_HEIGHT_M, CameraModel
from wave_perception.waves.lines import WaveLineDetector, synthetic_sea_disparity
from wave_perception.waves.tracker import TrackerParams, WaveMeasurement, WaveTracker, measurements_from_lines


def lines_benchmark(width: int = 640, height: int = 360, n_frames: int = 30) -> dict:
    """Per-frame time (ms, median and mean) of the detector and of the tracker on a synthetic
    sea-plane disparity map with three crest holes (level camera at 1 m, 640x360 default)."""
    cam = CameraModel(fx=500.0, fy=500.0, cx=width / 2.0, cy=height / 2.0, baseline=0.12, camera_height=1.0)
    det = WaveLineDetector()
    # the holes are cut into a flat plane: crests of height 0, which the default tracker would not
    # track (min_line_height_m), and then time nothing
    trk = WaveTracker(TrackerParams(min_line_height_m=0.0))
    # level camera at 1 m: sea-plane disparity (B/h)(v - cy), horizon at v = cy; three crests
    # approaching (moving down the image) with holes of 8, 16 and 30 px
    sy = height / 360.0
    frames = [
        synthetic_sea_disparity(
            width,
            height,
            v_horizon=height / 2.0,
            slope_a=0.12,
            crests=(
                (sy * (220.0 + 0.5 * k), 8.0, 40.0, width - 140.0),
                (sy * (260.0 + 0.5 * k), 16.0, 120.0, width - 80.0),
                (sy * (320.0 + 0.5 * k), 30.0, 60.0, width - 40.0),
            ),
            seed=k,
        )
        for k in range(n_frames)
    ]
    horizon = (0.0, height / 2.0)
    td, tt, cd, ct = [], [], [], []
    n_lines = 0
    for k, d in enumerate(frames):
        t0, c0 = time.perf_counter(), time.process_time()
        res = det.detect(d, camera=cam, horizon=horizon, stamp_s=0.1 * k)
        t1, c1 = time.perf_counter(), time.process_time()
        trk.update(0.1 * k, measurements_from_lines(res.lines))
        t2, c2 = time.perf_counter(), time.process_time()
        td.append(t1 - t0)
        tt.append(t2 - t1)
        cd.append(c1 - c0)
        ct.append(c2 - c1)
        n_lines += len(res.lines)
    # medians: the machine is shared, a mean would mostly measure other people's load spikes;
    # *_cpu_ms is the process CPU time (all threads), less sensitive to that load
    return {
        'detector_ms': 1e3 * float(np.median(td)),
        'tracker_ms': 1e3 * float(np.median(tt)),
        'detector_ms_mean': 1e3 * float(np.mean(td)),
        'tracker_ms_mean': 1e3 * float(np.mean(tt)),
        'detector_cpu_ms': 1e3 * float(np.sum(cd)) / n_frames,
        'tracker_cpu_ms': 1e3 * float(np.sum(ct)) / n_frames,
        'lines_per_frame': n_lines / n_frames,
        'width': width,
        'height': height,
    }


def tracker_benchmark(n_frames: int = 200, n_waves: int = 4, n_clutter: int = 3, seed: int = 0) -> dict:
    """Mean tracker update time (ms) on scripted waves + clutter, and the detector's time."""
    rnd = random.Random(seed)
    trk = WaveTracker()
    total = 0.0
    for k in range(n_frames):
        t = 0.1 * k
        ms = [WaveMeasurement(20.0 + 15.0 * i + 30.0 - 6.2 * (t % 5.0), 0.5, 0.1 * i) for i in range(n_waves)]
        ms += [WaveMeasurement(rnd.uniform(5, 80), 1.0, rnd.uniform(-0.5, 0.5)) for _ in range(n_clutter)]
        t0 = time.perf_counter()
        trk.update(t, ms)
        total += time.perf_counter() - t0
    out = lines_benchmark()
    out['tracker_only_ms'] = 1e3 * total / n_frames
    return out


def _sea_bag_frames(bag: Path, n_frames: int):
    """Up to n_frames pairs of a simulator bag as ([(disparity, confidence, horizon (slope,
    intercept) or None, stamp s), ...], wave_lines.CameraModel, WaveLineParams): the disparity as
    the disparity node computes it with config/disparity.yaml, the detector as config/wave_lines.yaml
    sets it up."""
    import math

    import yaml
    from sensor_msgs.msg import CameraInfo, Image

    from wave_perception.geometry.sea_plane import CameraModel
    from wave_perception.ros.images import image_to_array
    from wave_perception.ros.launch import package_share
    from wave_perception.stereo.matcher import CameraModel as StereoCamera
    from wave_perception.stereo.matcher import StereoGeometry, StereoMatcher, StereoParams
    from wave_perception.waves.eval import _detector_params, _read
    from wave_stereo_msgs.msg import HorizonLine

    data = _read(
        str(bag),
        {
            '/stereo/left/image_raw': Image,
            '/stereo/right/image_raw': Image,
            '/stereo/left/camera_info': CameraInfo,
            '/stereo/right/camera_info': CameraInfo,
            '/truth/horizon': HorizonLine,
        },
    )
    infos = [next(iter(data[t].values()), None) for t in ('/stereo/left/camera_info', '/stereo/right/camera_info')]
    if None in infos:
        raise ValueError(f'{bag}: needs /stereo/left and /stereo/right camera_info')
    cams = [StereoCamera.from_arrays(i.k, i.d, i.r, i.p, i.width, i.height) for i in infos]
    disp_cfg = yaml.safe_load((package_share('wave_perception') / 'config' / 'disparity.yaml').read_text())
    disp_values = disp_cfg['disparity']['ros__parameters']
    matcher = StereoMatcher(
        StereoParams(**{k: v for k, v in disp_values.items() if k in StereoParams.__dataclass_fields__}),
        cams[0],
        cams[1],
    )
    params, lines_values = _detector_params('disparity')
    geo = StereoGeometry.from_projections(infos[0].p, infos[1].p)
    p = infos[0].p
    camera = CameraModel(
        p[0],
        p[5],
        p[2],
        p[6],
        abs(geo.baseline),
        float(lines_values.get('camera_height') or DEFAULT_CAMERA_HEIGHT_M),
        0.0,
        math.radians(float(lines_values.get('nominal_pitch_deg', -8.0))),
        'v' if geo.vertical else 'u',
    )
    stamps = sorted(set(data['/stereo/left/image_raw']) & set(data['/stereo/right/image_raw']))[:n_frames]
    frames = []
    for st in stamps:
        r = matcher.compute(
            image_to_array(data['/stereo/left/image_raw'][st]), image_to_array(data['/stereo/right/image_raw'][st])
        )
        h = data['/truth/horizon'].get(st)
        frames.append((r.disparity, r.confidence, (h.slope, h.intercept) if h is not None else None, st * 1e-9))
    return frames, camera, params


def bench_waves(args) -> dict:
    import os

    bag = Path(os.environ.get('WAVE_ROOT', '.')) / 'bags' / 'sea'
    frames, camera, params = _sea_bag_frames(bag, args.frames or 30)
    det, trk = WaveLineDetector(params), WaveTracker()
    td, tt, n_lines = [], [], 0
    for d, c, horizon, stamp in frames:
        t0 = time.perf_counter()
        res = det.detect(d, c, camera=camera, horizon=horizon, stamp_s=stamp, disparity=d)
        t1 = time.perf_counter()
        trk.update(stamp, measurements_from_lines(res.lines))
        td.append(t1 - t0)
        tt.append(time.perf_counter() - t1)
        n_lines += len(res.lines)
    synthetic = lines_benchmark(n_frames=args.frames or 30)
    # medians: the machine is shared, a mean would mostly measure other processes' load spikes
    out = {
        'detector_ms': 1e3 * float(np.median(td)),
        'tracker_ms': 1e3 * float(np.median(tt)),
        'detector_ms_p90': 1e3 * float(np.percentile(td, 90)),
        'frames': len(frames),
        'lines_per_frame': n_lines / max(len(frames), 1),
        'bag': str(bag),
        'synthetic': synthetic,
    }
    print(
        f'wave lines on {len(frames)} frames of {bag} (640x360): detector {out["detector_ms"]:.2f} ms '
        f'(p90 {out["detector_ms_p90"]:.2f}), tracker {out["tracker_ms"]:.2f} ms per frame (together '
        f'{out["detector_ms"] + out["tracker_ms"]:.2f} ms), {out["lines_per_frame"]:.1f} lines per frame'
    )
    print(
        f'synthetic sea plane with three holes: detector {synthetic["detector_ms"]:.2f} ms, '
        f'tracker {synthetic["tracker_ms"]:.2f} ms'
    )
    return out
