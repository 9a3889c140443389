"""``./wave bench soak``: the sea bag looped through the whole graph at camera rate for ``--minutes``.

Reports each node's memory after a warm-up and at the end, the frames dropped per output topic,
the latency from a frame's publication to its /waves/tracks (median, p99), and the rate and
largest gaps of /waves/tracks as a consumer gets it (predictions between frames included). The
nodes keep their live input queues, so drops and latency are those of the boat. Numbers to
report, never test assertions.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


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

    from wave_perception.bag.bagio import open_bag
    from wave_perception.operator.runner import load_graph, run_graph
    from wave_perception.ros.messages import stamp_ns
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
    run_graph(
        str(bag),
        work / 'out',
        graph=load_graph(),
        loop_for_s=minutes * 60.0,
        keep_inputs=['/stereo/left/camera_info'],
        monitor=monitor,
        progress=False,
        log_dir=work / 'logs',
        input_queue_depth=None,
    )  # the live queues: a soak measures drops and latency as on the boat
    published: list[tuple[int, int]] = []  # (receive ns, stamp ns) of each input frame
    counts: dict[str, int] = {}
    latencies = []
    last_input: dict[int, int] = {}
    track_times: list[int] = []  # receive ns of every /waves/tracks message, predicted ones too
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
                continue  # not a frame's: neither a frame received nor a latency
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
    out = {
        'minutes': minutes,
        'frames_published': frames,
        'dropped': {
            t: frames - counts.get(t, 0)
            for t in ('/stereo/disparity', '/stereo/confidence', '/horizon', '/waves/lines', '/waves/tracks')
        },
        'latency_ms_median': float(np.median(latencies)) if latencies else float('nan'),
        'latency_ms_p99': float(np.percentile(latencies, 99)) if latencies else float('nan'),
        # /waves/tracks as a consumer gets it, predictions between frames included
        'tracks_predicted': n_predicted,
        'tracks_rate_hz': (
            float((len(track_times) - 1) / ((track_times[-1] - track_times[0]) / 1e9))
            if len(track_times) > 1 and track_times[-1] > track_times[0]
            else float('nan')
        ),
        'tracks_gap_ms_p99': float(np.percentile(gaps, 99)) if gaps.size else float('nan'),
        'tracks_gap_ms_max': float(gaps.max()) if gaps.size else float('nan'),
        'memory': mem,
    }
    print(f'frames published: {frames}')
    for topic, n in out['dropped'].items():
        print(f'  {topic:<24} dropped {n} ({100.0 * n / max(frames, 1):.1f} %)')
    print(
        f'latency image -> /waves/tracks: median {out["latency_ms_median"]:.1f} ms, p99 {out["latency_ms_p99"]:.1f} ms'
    )
    print(
        f'/waves/tracks: {out["tracks_rate_hz"]:.1f} Hz ({out["tracks_predicted"]} predicted between frames), '
        f'gap p99 {out["tracks_gap_ms_p99"]:.0f} ms, max {out["tracks_gap_ms_max"]:.0f} ms'
    )
    for name, m in mem.items():
        print(
            f'  {name:<16} RSS {m["start_mb"]:.0f} MB after warm-up -> {m["end_mb"]:.0f} MB at the end '
            f'({m["growth_mb"]:+.1f} MB)'
        )
    return out
