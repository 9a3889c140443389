"""``./wave bench stereo``: the disparity node's whole path against the bare OpenCV matcher.

Image messages in, DisparityImage and confidence messages out, as the node's callbacks run, at
640x360/64 and 1280x720/128 (full resolution and the real-time mode, downscale 2);
``latency_ms`` is from the pair's arrival to the publish call. Numbers to report, never test
assertions. ``python -m wave_perception.stereo.bench`` times the matcher alone on other sizes.
"""

from __future__ import annotations

import os
import time

import cv2
import numpy as np

from wave_perception.stereo.matcher import CameraModel, StereoMatcher, StereoParams, rectified_camera_pair
from wave_perception.stereo.source import (
    ENCODINGS,
    CameraStream,
    MediaClock,
    SideBySideSource,
    SyntheticCapture,
    VideoSideBySideSource,
    VideoStream,
)


# --------------------------------------------------------------------------- benchmark
def _synthetic_frames(
    width: int, height: int, disparities: int, n: int, seed: int = 0
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Textured sea-like rectified pairs (disparity rising with row), BGR uint8."""
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(n):
        tex = cv2.GaussianBlur(rng.random((height, width + disparities)).astype(np.float32), (0, 0), 1.2)
        tex = cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX)
        v = np.arange(height, dtype=np.float32)[:, None]
        d = np.clip((v - 0.2 * height) * (0.8 * disparities / height), 1, disparities - 2)
        u = np.arange(width, dtype=np.float32)[None, :] + disparities
        mx_l = np.broadcast_to(u, (height, width)).astype(np.float32)
        mx_r = (mx_l + d).astype(np.float32)
        my = np.broadcast_to(v, (height, width)).astype(np.float32)
        left = cv2.remap(tex, mx_l, my, cv2.INTER_LINEAR).astype(np.uint8)
        right = cv2.remap(tex, mx_r, my, cv2.INTER_LINEAR).astype(np.uint8)
        frames.append((cv2.cvtColor(left, cv2.COLOR_GRAY2BGR), cv2.cvtColor(right, cv2.COLOR_GRAY2BGR)))
    return frames


def benchmark(
    width: int = 640,
    height: int = 360,
    disparities: int = 64,
    n_frames: int = 20,
    params: StereoParams | None = None,
    rectify: bool = True,
    vertical: bool = False,
) -> dict[str, float]:
    """Node path vs bare OpenCV matcher on the same frames, interleaved in one run.

    Node path: BGR -> mono conversion, rectification (maps active when ``rectify``:
    a mildly distorted calibration), matching, confidence. Bare matcher: the same
    matcher on pre-converted grey images (already downscaled when params.downscale > 1).
    Returns node_hz, matcher_hz, ratio
    (node_hz / matcher_hz; 0.8 means 25 % overhead), the median per-stage ms and
    overhead_pct. Medians of per-frame times resist other load on a shared CPU;
    cpu_ratio (matcher / node process CPU time, all threads) is the same ratio measured
    in work rather than wall time, steadier when other processes compete for cores.
    """
    if width <= 0 or height <= 0 or n_frames <= 0:
        raise ValueError('benchmark: width, height and n_frames must be > 0')
    if params is None:
        params = StereoParams(disparity_range=disparities)
    n_distinct = min(n_frames, 4)
    if vertical:
        # a vertical pair is the transpose of a horizontal one (see the module docstring)
        frames = [
            (np.ascontiguousarray(np.swapaxes(x, 0, 1)), np.ascontiguousarray(np.swapaxes(y, 0, 1)))
            for x, y in _synthetic_frames(height, width, disparities, n_distinct)
        ]
    else:
        frames = _synthetic_frames(width, height, disparities, n_distinct)
    fx = 0.8 * width
    first, second = rectified_camera_pair(fx, fx, width / 2, height / 2, 0.12, width, height, vertical=vertical)
    if rectify:
        dist = np.array([-0.05, 0.01, 0.0, 0.0, 0.0])
        first = CameraModel(first.K, dist, first.R, first.P, width, height)
        second = CameraModel(second.K, dist, second.R, second.P, width, height)
    node = StereoMatcher(params, first, second)
    bare = params.create_matcher()
    greys = [(cv2.cvtColor(x, cv2.COLOR_BGR2GRAY), cv2.cvtColor(y, cv2.COLOR_BGR2GRAY)) for x, y in frames]
    if vertical:
        greys = [
            (cv2.rotate(x, cv2.ROTATE_90_COUNTERCLOCKWISE), cv2.rotate(y, cv2.ROTATE_90_COUNTERCLOCKWISE))
            for x, y in greys
        ]
    if params.downscale > 1:  # the bare matcher gets the images it would match
        sz = (greys[0][0].shape[1] // params.downscale, greys[0][0].shape[0] // params.downscale)
        greys = [
            (cv2.resize(x, sz, interpolation=cv2.INTER_AREA), cv2.resize(y, sz, interpolation=cv2.INTER_AREA))
            for x, y in greys
        ]
    node.compute(*frames[0])  # warm-up (allocations, thread pool)
    bare.compute(*greys[0])
    t_node, t_bare, c_node, c_bare, stages = [], [], [], [], []
    for i in range(n_frames):
        a, b = frames[i % len(frames)]
        ga, gb = greys[i % len(greys)]
        t, c = time.perf_counter(), time.process_time()
        bare.compute(ga, gb)
        t_bare.append(time.perf_counter() - t)
        c_bare.append(time.process_time() - c)
        t, c = time.perf_counter(), time.process_time()
        r = node.compute(a, b)
        t_node.append(time.perf_counter() - t)
        c_node.append(time.process_time() - c)
        stages.append(r.timings)
    node_s, bare_s = float(np.median(t_node)), float(np.median(t_bare))
    out = {
        'width': float(width),
        'height': float(height),
        'disparities': float(disparities),
        'node_hz': 1.0 / node_s,
        'matcher_hz': 1.0 / bare_s,
        'ratio': bare_s / node_s,
        'overhead_pct': 100.0 * (node_s / bare_s - 1.0),
        'cpu_ratio': float(np.sum(c_bare) / max(np.sum(c_node), 1e-9)),
    }
    for k in stages[0]:
        out[k] = float(np.median([s[k] for s in stages]))
    return out


# --------------------------------------------------------------------------- command line
def main(argv: list[str] | None = None) -> int:
    """``wave stereo-bench``: print benchmark() results as one JSON object."""
    import argparse
    import json
    import sys

    ap = argparse.ArgumentParser(prog='wave stereo-bench', description='Disparity node path vs bare OpenCV matcher.')
    ap.add_argument('--width', type=int, default=640, help='image width (px)')
    ap.add_argument('--height', type=int, default=360, help='image height (px)')
    ap.add_argument('--disparities', type=int, default=64, help='disparity range (px)')
    ap.add_argument('--frames', type=int, default=30, help='frames to time')
    ap.add_argument('--matcher', default='sgbm', choices=['sgbm', 'bm'])
    ap.add_argument('--downscale', type=int, default=1, help='1, 2 or 4')
    ap.add_argument('--lr-check', default='order', choices=['order', 'warp', 'flipped'])
    ap.add_argument('--vertical', action='store_true', help='vertical (stacked) rig')
    ap.add_argument(
        '--photometric-tolerance',
        type=float,
        default=StereoParams.photometric_tolerance,
        help='photometric confidence factor tolerance (0 disables it)',
    )
    ap.add_argument('--no-rectify', action='store_true', help='rectified input (pass-through)')
    args = ap.parse_args(argv)
    try:
        params = StereoParams(
            matcher=args.matcher,
            disparity_range=args.disparities,
            downscale=args.downscale,
            lr_check=args.lr_check,
            photometric_tolerance=args.photometric_tolerance,
            correlation_window_size=5 if args.matcher == 'sgbm' else 15,
        )
        out = benchmark(
            args.width,
            args.height,
            args.disparities,
            args.frames,
            params=params,
            rectify=not args.no_rectify,
            vertical=args.vertical,
        )
    except (ValueError, OSError) as exc:
        print(f'wave stereo-bench: error: {exc}', file=sys.stderr)
        return 2
    print(json.dumps({k: round(v, 4) for k, v in out.items()}))
    return 0


def _stereo_case(width: int, height: int, disparities: int, downscale: int, n_frames: int) -> dict:
    import cv2
    from rclpy.parameter import Parameter
    from std_msgs.msg import Header

    from wave_perception.ros.images import array_to_image, camera_info_msg
    from wave_perception.stereo.disparity_node import DisparityNode

    frames = _synthetic_frames(width, height, disparities, 4)
    fx = 0.8 * width
    cams = rectified_camera_pair(fx, fx, width / 2, height / 2, 0.12, width, height)
    node = DisparityNode(
        parameter_overrides=[Parameter('disparity_range', value=disparities), Parameter('downscale', value=downscale)]
    )
    published = []
    node.disparity_pub.publish = lambda m: published.append(time.perf_counter())
    node.confidence_pub.publish = lambda m: None
    for side, cam in zip(('left', 'right'), cams):
        node._on_info(
            side,
            camera_info_msg(
                {
                    'width': width,
                    'height': height,
                    'd': cam.D,
                    'k': cam.K.ravel(),
                    'r': cam.R.ravel(),
                    'p': cam.P.ravel(),
                }
            ),
        )
    msgs = []
    for i, (a, b) in enumerate(frames):
        h = Header()
        h.stamp.sec = i + 1
        msgs.append((array_to_image(a, 'bgr8', h), array_to_image(b, 'bgr8', h)))
    params = node.params
    bare = params.create_matcher()
    greys = []
    for a, b in frames:
        ga, gb = cv2.cvtColor(a, cv2.COLOR_BGR2GRAY), cv2.cvtColor(b, cv2.COLOR_BGR2GRAY)
        if downscale > 1:
            size = (width // downscale, height // downscale)
            ga, gb = (cv2.resize(x, size, interpolation=cv2.INTER_AREA) for x in (ga, gb))
        greys.append((ga, gb))
    node_s, bare_s, latency = [], [], []
    for i in range(n_frames + 1):
        left, right = msgs[i % len(msgs)]
        left.header.stamp.sec = right.header.stamp.sec = 100 + i  # a new pair each time
        t0 = time.perf_counter()
        node._on_image('left', left)
        t1 = time.perf_counter()
        node._on_image('right', right)
        t2 = time.perf_counter()
        ga, gb = greys[i % len(greys)]
        bare.compute(ga, gb)
        t3 = time.perf_counter()
        if i == 0:
            continue  # warm-up
        node_s.append(t2 - t0)
        bare_s.append(t3 - t2)
        latency.append(published[-1] - t1)
    node.destroy_node()
    n, b = float(np.median(node_s)), float(np.median(bare_s))
    return {
        'width': width,
        'height': height,
        'disparities': disparities,
        'downscale': downscale,
        'node_hz': 1.0 / n,
        'matcher_hz': 1.0 / b,
        'ratio': b / n,
        'latency_ms': 1000.0 * float(np.median(latency)),
        'latency_p90_ms': 1000.0 * float(np.percentile(latency, 90)),
    }


def bench_stereo(args) -> dict:
    import rclpy

    rclpy.init(args=[])
    try:
        n = args.frames or 30
        results = [
            _stereo_case(640, 360, 64, 1, n),
            _stereo_case(1280, 720, 128, 1, max(n // 3, 5)),
            _stereo_case(1280, 720, 128, 2, n),
        ]
    finally:
        rclpy.try_shutdown()
    for r in results:
        mode = 'full resolution' if r['downscale'] == 1 else f'real-time mode (downscale {r["downscale"]})'
        print(
            f'{r["width"]}x{r["height"]}, {r["disparities"]} disparities, {mode}: node {r["node_hz"]:.1f} '
            f'pairs/s, bare matcher {r["matcher_hz"]:.1f} pairs/s, ratio {r["ratio"]:.2f}, '
            f'latency {r["latency_ms"]:.1f} ms'
        )
    return {'results': results}


# ============================================================================ benchmark
def source_benchmark(width: int = 1280, height: int = 720, frames: int = 30) -> dict[str, float]:
    """Pairs/s of reading a side-by-side MJPG video of ``width`` x ``height`` per camera (as fast as possible).

    Measures decode + split + encoding conversion (what the node does before building messages), for
    bgr8 and mono8; also the pairs/s of the synthetic side-by-side capture path (no decoding).
    """
    import tempfile

    out: dict[str, float] = {'width': float(width), 'height': float(height), 'frames': float(frames)}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, 'sbs.avi')
        synth = SyntheticCapture(width, height, 32, 'sbs')
        writer = cv2.VideoWriter(path, cv2.VideoWriter.fourcc(*'MJPG'), 30.0, (2 * width, height))
        for _ in range(frames):
            writer.write(synth.read()[1])
        writer.release()
        for encoding in ENCODINGS:
            src = VideoSideBySideSource(VideoStream(path), MediaClock(time.time_ns, realtime=False), encoding)
            t0 = time.perf_counter()
            for _ in range(frames):
                src.read()
            out[f'video_{encoding}_pairs_per_s'] = frames / (time.perf_counter() - t0)
            src.close()
    cam = SideBySideSource(CameraStream('synthetic', lambda: SyntheticCapture(width, height, 32, 'sbs')))
    t0 = time.perf_counter()
    for _ in range(frames):
        cam.read()
    out['synthetic_sbs_pairs_per_s'] = frames / (time.perf_counter() - t0)
    return out


if __name__ == '__main__':
    raise SystemExit(main())
