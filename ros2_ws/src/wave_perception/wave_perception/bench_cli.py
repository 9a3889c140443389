"""``./wave bench <what> [--json OUT.json]``: speed benchmarks (numbers to report, never test asserts).

* ``soak``: the sea bag looped through the whole graph at camera rate for ``--minutes``: each
  node's memory after a warm-up and at the end, frames dropped per output topic, latency from
  the frame's publication to its /waves/tracks (median, p99), and the rate and largest gaps of
  /waves/tracks as a consumer gets it (predictions between frames included);
* ``sim``: simulator stereo pairs per second at 640x360 (key ``pairs_per_s``);
* ``waves``: wave-line detector and tracker time per frame at 640x360 (``detector_ms``,
  ``tracker_ms``) on the frames of ``bags/sea`` (disparity and confidence computed first by the
  disparity node's matcher with config/disparity.yaml, the bag's truth horizon), and on the
  synthetic sea plane of ``wave_lines.benchmark`` (``synthetic``: three clean holes, much less work
  than a rendered sea);
* ``tank``: marker gauge frames per second at 1920x1080 with nine markers (``fps``);
* ``stereo``: the disparity node's whole path (Image messages in, DisparityImage and
  confidence messages out, as the node's callbacks run) against the bare OpenCV matcher on
  the same frames, at 640x360/64 and 1280x720/128 (full resolution and the real-time mode,
  downscale 2); ``latency_ms`` is from the pair's arrival to the publish call.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def bench_sim(args) -> dict:
    from wave_perception.sim import benchmark

    out = benchmark(n_frames=args.frames or 20)
    print(f'simulator: {out["pairs_per_s"]:.2f} stereo pairs/s at {out["width"]}x{out["height"]} '
          f'({out["ms_per_pair"]:.0f} ms per pair)')
    return out


def _stereo_case(width: int, height: int, disparities: int, downscale: int, n_frames: int) -> dict:
    import cv2
    from rclpy.parameter import Parameter
    from std_msgs.msg import Header

    from wave_perception.disparity_node import DisparityNode
    from wave_perception.image_msgs import array_to_image, camera_info_msg
    from wave_perception.stereo import _synthetic_frames, rectified_camera_pair

    frames = _synthetic_frames(width, height, disparities, 4)
    fx = 0.8 * width
    cams = rectified_camera_pair(fx, fx, width / 2, height / 2, 0.12, width, height)
    node = DisparityNode(parameter_overrides=[Parameter('disparity_range', value=disparities),
                                              Parameter('downscale', value=downscale)])
    published = []
    node.disparity_pub.publish = lambda m: published.append(time.perf_counter())
    node.confidence_pub.publish = lambda m: None
    for side, cam in zip(('left', 'right'), cams):
        node._on_info(side, camera_info_msg({'width': width, 'height': height, 'd': cam.D, 'k': cam.K.ravel(),
                                             'r': cam.R.ravel(), 'p': cam.P.ravel()}))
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
        left.header.stamp.sec = right.header.stamp.sec = 100 + i    # a new pair each time
        t0 = time.perf_counter()
        node._on_image('left', left)
        t1 = time.perf_counter()
        node._on_image('right', right)
        t2 = time.perf_counter()
        ga, gb = greys[i % len(greys)]
        bare.compute(ga, gb)
        t3 = time.perf_counter()
        if i == 0:
            continue   # warm-up
        node_s.append(t2 - t0)
        bare_s.append(t3 - t2)
        latency.append(published[-1] - t1)
    node.destroy_node()
    n, b = float(np.median(node_s)), float(np.median(bare_s))
    return {'width': width, 'height': height, 'disparities': disparities, 'downscale': downscale,
            'node_hz': 1.0 / n, 'matcher_hz': 1.0 / b, 'ratio': b / n, 'latency_ms': 1000.0 * float(
                np.median(latency)), 'latency_p90_ms': 1000.0 * float(np.percentile(latency, 90))}


def bench_stereo(args) -> dict:
    import rclpy

    rclpy.init(args=[])
    try:
        n = args.frames or 30
        results = [_stereo_case(640, 360, 64, 1, n), _stereo_case(1280, 720, 128, 1, max(n // 3, 5)),
                   _stereo_case(1280, 720, 128, 2, n)]
    finally:
        rclpy.try_shutdown()
    for r in results:
        mode = 'full resolution' if r['downscale'] == 1 else f'real-time mode (downscale {r["downscale"]})'
        print(f'{r["width"]}x{r["height"]}, {r["disparities"]} disparities, {mode}: node {r["node_hz"]:.1f} '
              f'pairs/s, bare matcher {r["matcher_hz"]:.1f} pairs/s, ratio {r["ratio"]:.2f}, '
              f'latency {r["latency_ms"]:.1f} ms')
    return {'results': results}


def _sea_bag_frames(bag: Path, n_frames: int):
    """Up to n_frames pairs of a simulator bag as ([(disparity, confidence, horizon (slope,
    intercept) or None, stamp s), ...], wave_lines.CameraModel, WaveLineParams): the disparity as
    the disparity node computes it with config/disparity.yaml, the detector as config/wave_lines.yaml
    sets it up."""
    import math

    import yaml
    from sensor_msgs.msg import CameraInfo, Image
    from wave_stereo_msgs.msg import HorizonLine

    from wave_perception.graph_runner import package_share
    from wave_perception.image_msgs import image_to_array
    from wave_perception.stereo import CameraModel as StereoCamera
    from wave_perception.stereo import StereoGeometry, StereoMatcher, StereoParams
    from wave_perception.wave_lines import CameraModel
    from wave_perception.waves_eval import _detector_params, _read

    data = _read(str(bag), {'/stereo/left/image_raw': Image, '/stereo/right/image_raw': Image,
                            '/stereo/left/camera_info': CameraInfo, '/stereo/right/camera_info': CameraInfo,
                            '/truth/horizon': HorizonLine})
    infos = [next(iter(data[t].values()), None) for t in ('/stereo/left/camera_info', '/stereo/right/camera_info')]
    if None in infos:
        raise ValueError(f'{bag}: needs /stereo/left and /stereo/right camera_info')
    cams = [StereoCamera.from_arrays(i.k, i.d, i.r, i.p, i.width, i.height) for i in infos]
    disp_cfg = yaml.safe_load((package_share('wave_perception') / 'config' / 'disparity.yaml').read_text())
    disp_values = disp_cfg['disparity']['ros__parameters']
    matcher = StereoMatcher(StereoParams(**{k: v for k, v in disp_values.items()
                                            if k in StereoParams.__dataclass_fields__}), cams[0], cams[1])
    params, lines_values = _detector_params('disparity')
    geo = StereoGeometry.from_projections(infos[0].p, infos[1].p)
    p = infos[0].p
    camera = CameraModel(p[0], p[5], p[2], p[6], abs(geo.baseline), float(lines_values.get('camera_height', 0.5)),
                         0.0, math.radians(float(lines_values.get('nominal_pitch_deg', -8.0))),
                         'v' if geo.vertical else 'u')
    stamps = sorted(set(data['/stereo/left/image_raw']) & set(data['/stereo/right/image_raw']))[:n_frames]
    frames = []
    for st in stamps:
        r = matcher.compute(image_to_array(data['/stereo/left/image_raw'][st]),
                            image_to_array(data['/stereo/right/image_raw'][st]))
        h = data['/truth/horizon'].get(st)
        frames.append((r.disparity, r.confidence, (h.slope, h.intercept) if h is not None else None, st * 1e-9))
    return frames, camera, params


def bench_waves(args) -> dict:
    import os

    from wave_perception.wave_lines import WaveLineDetector, benchmark
    from wave_perception.wave_tracker import WaveTracker, measurements_from_lines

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
    synthetic = benchmark(n_frames=args.frames or 30)
    # medians: the machine is shared, a mean would mostly measure other processes' load spikes
    out = {'detector_ms': 1e3 * float(np.median(td)), 'tracker_ms': 1e3 * float(np.median(tt)),
           'detector_ms_p90': 1e3 * float(np.percentile(td, 90)), 'frames': len(frames),
           'lines_per_frame': n_lines / max(len(frames), 1), 'bag': str(bag), 'synthetic': synthetic}
    print(f'wave lines on {len(frames)} frames of {bag} (640x360): detector {out["detector_ms"]:.2f} ms '
          f'(p90 {out["detector_ms_p90"]:.2f}), tracker {out["tracker_ms"]:.2f} ms per frame (together '
          f'{out["detector_ms"] + out["tracker_ms"]:.2f} ms), {out["lines_per_frame"]:.1f} lines per frame')
    print(f'synthetic sea plane with three holes: detector {synthetic["detector_ms"]:.2f} ms, '
          f'tracker {synthetic["tracker_ms"]:.2f} ms')
    return out


def bench_tank(args) -> dict:
    from wave_perception.tank_markers import benchmark

    out = benchmark(n_frames=args.frames or 60)
    print(f'marker gauges: {out["fps"]:.1f} frames/s at {int(out["width"])}x{int(out["height"])} with '
          f'{int(out["n_markers"])} markers (both cameras, search boxes; rendering not timed)')
    return out


def _rss_mb(pid: int) -> float:
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float('nan')


def bench_soak(args) -> dict:
    """Loop the sea bag through the graph at camera rate; memory, drops and latency."""
    import os
    import tempfile

    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import CameraInfo

    from wave_perception.bagio import open_bag
    from wave_perception.graph_runner import load_graph, run_graph
    from wave_perception.rosutil import stamp_ns
    from wave_stereo_msgs.msg import TrackedWaveArray

    minutes = args.minutes
    bag = Path(os.environ.get('WAVE_ROOT', '.')) / 'bags' / 'sea'
    work = Path(tempfile.mkdtemp(prefix='wave-soak-'))
    memory: dict[str, list[tuple[float, float]]] = {}
    next_sample = [0.0]

    def monitor(elapsed: float, pids: dict[str, int]) -> None:
        if elapsed >= next_sample[0]:
            for name, pid in pids.items():
                memory.setdefault(name, []).append((elapsed, _rss_mb(pid)))
            next_sample[0] = elapsed + 5.0

    print(f'soak: looping {bag} through the graph for {minutes:g} min', file=sys.stderr)
    run_graph(str(bag), work / 'out', graph=load_graph(), loop_for_s=minutes * 60.0,
              keep_inputs=['/stereo/left/camera_info'], monitor=monitor, progress=False, log_dir=work / 'logs',
              input_queue_depth=None)   # the live queues: a soak measures drops and latency as on the boat
    published: list[tuple[int, int]] = []          # (receive ns, stamp ns) of each input frame
    counts: dict[str, int] = {}
    latencies = []
    last_input: dict[int, int] = {}
    track_times: list[int] = []   # receive ns of every /waves/tracks message, predicted ones too
    n_predicted = 0
    for conn, t, data in open_bag(work / 'out').messages():
        counts[conn.topic] = counts.get(conn.topic, 0) + 1
        if conn.topic == '/stereo/left/camera_info':
            m = deserialize_message(bytes(data), CameraInfo)
            last_input[stamp_ns(m.header.stamp)] = t
            published.append((t, 0))
        elif conn.topic == '/waves/tracks':
            m = deserialize_message(bytes(data), TrackedWaveArray)
            track_times.append(t)
            if m.predicted:
                n_predicted += 1
                continue   # not a frame's: neither a frame received nor a latency
            t_in = last_input.get(stamp_ns(m.header.stamp))
            if t_in is not None and t >= t_in:
                latencies.append((t - t_in) / 1e6)
    counts['/waves/tracks'] = counts.get('/waves/tracks', 0) - n_predicted
    gaps = np.diff(np.sort(track_times)) / 1e6 if len(track_times) > 1 else np.zeros(0)
    frames = counts.get('/stereo/left/camera_info', 0)
    warm = 15.0
    mem = {}
    for name, rows in memory.items():
        after = [m for t, m in rows if t >= warm] or [m for _, m in rows]
        mem[name] = {'start_mb': after[0], 'end_mb': after[-1], 'growth_mb': after[-1] - after[0]}
    out = {'minutes': minutes, 'frames_published': frames,
           'dropped': {t: frames - counts.get(t, 0) for t in ('/stereo/disparity', '/stereo/confidence', '/horizon',
                                                               '/waves/lines', '/waves/tracks')},
           'latency_ms_median': float(np.median(latencies)) if latencies else float('nan'),
           'latency_ms_p99': float(np.percentile(latencies, 99)) if latencies else float('nan'),
           # /waves/tracks as a consumer gets it, predictions between frames included
           'tracks_predicted': n_predicted,
           'tracks_rate_hz': (float((len(track_times) - 1) / ((track_times[-1] - track_times[0]) / 1e9))
                              if len(track_times) > 1 and track_times[-1] > track_times[0] else float('nan')),
           'tracks_gap_ms_p99': float(np.percentile(gaps, 99)) if gaps.size else float('nan'),
           'tracks_gap_ms_max': float(gaps.max()) if gaps.size else float('nan'),
           'memory': mem}
    print(f'frames published: {frames}')
    for topic, n in out['dropped'].items():
        print(f'  {topic:<24} dropped {n} ({100.0 * n / max(frames, 1):.1f} %)')
    print(f'latency image -> /waves/tracks: median {out["latency_ms_median"]:.1f} ms, p99 {out["latency_ms_p99"]:.1f} ms')
    print(f'/waves/tracks: {out["tracks_rate_hz"]:.1f} Hz ({out["tracks_predicted"]} predicted between frames), '
          f'gap p99 {out["tracks_gap_ms_p99"]:.0f} ms, max {out["tracks_gap_ms_max"]:.0f} ms')
    for name, m in mem.items():
        print(f'  {name:<16} RSS {m["start_mb"]:.0f} MB after warm-up -> {m["end_mb"]:.0f} MB at the end '
              f'({m["growth_mb"]:+.1f} MB)')
    return out


BENCHES = {'soak': bench_soak, 'sim': bench_sim, 'stereo': bench_stereo, 'waves': bench_waves, 'tank': bench_tank}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog='wave bench', description='Speed benchmarks.')
    parser.add_argument('what', choices=sorted(BENCHES))
    parser.add_argument('--json', type=Path, help='write the numbers as JSON')
    parser.add_argument('--frames', type=int, default=0, help='frames to time (default per benchmark)')
    parser.add_argument('--minutes', type=float, default=10.0, help='soak: how long to loop the sea bag')
    args = parser.parse_args(argv)
    import os

    out = BENCHES[args.what](args)
    out['cpu_count'] = os.cpu_count()
    out['load_average'] = os.getloadavg()[0]
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    print(f'(load average {out["load_average"]:.1f} on {out["cpu_count"]} cores)', file=sys.stderr)
    return 0
