"""``./wave bench tank``: marker gauge frames per second at 1920x1080 with nine markers, on
simulated Test C frames (rendering not timed); the sea-state statistics' time per series.
Numbers to report, never test assertions."""

from __future__ import annotations

import time

import numpy as np
from scipy import signal

from wave_perception.seastate import analyse_elevation
from wave_perception.sim.tank import TankScenario, TankSimulation
from wave_perception.tank.markers import MarkerTracker, TrackerParams


def markers_benchmark(n_frames: int = 60, small: bool = False) -> dict[str, float]:
    """Tracker speed on simulated Test C frames (rendering not timed).

    Returns {'fps', 'ms_per_frame', 'width', 'height', 'n_markers'}.
    """
    sc = TankScenario(small=small, duration_s=max(n_frames, 1) / 30.0 + 0.1)
    sim = TankSimulation(sc)
    tracker = None
    busy = 0.0
    for f in sim.frames(n_frames, copy=False):
        if tracker is None:
            tracker = MarkerTracker(f.K_left, f.P_right, TrackerParams.small_images() if small else None)
            t0 = time.perf_counter()
            tracker.initialise(f.left, f.right)
            busy += time.perf_counter() - t0
        t0 = time.perf_counter()
        tracker.update(f.left, f.right, f.stamp_ns)
        busy += time.perf_counter() - t0
    w, h = sc.image_size
    return {
        'fps': n_frames / max(busy, 1e-9),
        'ms_per_frame': 1e3 * busy / max(n_frames, 1),
        'width': float(w),
        'height': float(h),
        'n_markers': float(tracker.n_markers if tracker else 0),
    }


def seastate_benchmark(n_samples: int = 20000, repeats: int = 5) -> dict[str, float]:
    """Mean wall time (s) of analyse_elevation on a random series."""
    rng = np.random.default_rng(0)
    x = signal.lfilter([1.0], [1.0, -1.6, 0.8], rng.standard_normal(n_samples))
    t0 = time.perf_counter()
    for _ in range(repeats):
        analyse_elevation(x, sample_rate=4.0)
    return {'n_samples': float(n_samples), 'seconds_per_series': (time.perf_counter() - t0) / repeats}


def bench_tank(args) -> dict:
    out = markers_benchmark(n_frames=args.frames or 60)
    print(
        f'marker gauges: {out["fps"]:.1f} frames/s at {int(out["width"])}x{int(out["height"])} with '
        f'{int(out["n_markers"])} markers (both cameras, search boxes; rendering not timed)'
    )
    return out


#: ``./wave bench tank-jpeg`` variants: (label, format, JPEG quality, chroma subsampling)
JPEG_VARIANTS = (
    ('raw', 'raw', 0, ''),
    ('png', 'png', 0, ''),
    ('jpeg q95 4:4:4', 'jpeg', 95, '444'),
    ('jpeg q95 4:2:0', 'jpeg', 95, '420'),
    ('jpeg q90 4:4:4', 'jpeg', 90, '444'),
    ('jpeg q80 4:4:4', 'jpeg', 80, '444'),
)


def _tank_frames(bag: str):
    """(stamp ns, left RGB, right RGB, right P (3, 4), truth MarkerArray) per frame of a raw tank bag,
    streamed (the images of a pair and its truth share their stamp)."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import CameraInfo, Image

    from wave_perception.bag.bagio import open_bag
    from wave_perception.ros.images import image_to_array
    from wave_stereo_msgs.msg import MarkerArray

    reader = open_bag(bag)
    topics = ('/tank/left/image_raw', '/tank/right/image_raw', '/tank/right/camera_info', '/truth/markers')
    conns = [c for c in reader.connections if c.topic in topics]
    if len({c.topic for c in conns}) < len(topics):
        raise ValueError(f'{bag}: need {", ".join(topics)} (a raw ./wave sim tank bag)')
    pending: dict[int, dict] = {}
    P = None
    for conn, _, data in reader.messages(connections=conns):
        if conn.topic == '/tank/right/camera_info':
            P = np.array(deserialize_message(bytes(data), CameraInfo).p, float).reshape(3, 4)
            continue
        msg = deserialize_message(bytes(data), MarkerArray if conn.topic == '/truth/markers' else Image)
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        item = pending.setdefault(stamp, {})
        item[conn.topic.split('/')[2]] = msg if conn.topic == '/truth/markers' else image_to_array(msg)
        if len(item) == 3 and P is not None:
            del pending[stamp]
            yield stamp, item['left'], item['right'], P, item['markers']


def jpeg_cost(bag: str, still_frames: int = 30) -> dict[str, dict]:
    """Per image format: bytes per image and each marker's elevation RMS against the truth (mm),
    the tracker run online (pop_final) on the bag's frames after an encode/decode round trip."""
    from wave_perception.ros.images import array_to_compressed, compressed_to_rgb
    from wave_stereo_msgs.msg import MarkerObservation

    def convert(img: np.ndarray, fmt: str, quality: int, chroma: str) -> tuple[np.ndarray, int]:
        """The image after a round trip through ``fmt``, and its size in bytes."""
        if fmt == 'raw':
            return img, img.nbytes
        msg = array_to_compressed(img, 'rgb8', fmt, quality or 95, jpeg_chroma=chroma or '444')
        return compressed_to_rgb(msg), len(msg.data)

    out = {}
    for label, *variant in JPEG_VARIANTS:
        tracker, truth, errors, size, n = None, {}, [], 0, 0
        for stamp, left, right, P, markers in _tank_frames(bag):
            (a, na), (b, nb) = convert(left, *variant), convert(right, *variant)
            size += na + nb
            n += 1
            if tracker is None:
                small = left.shape[1] < 1280
                tracker = MarkerTracker(P[:, :3], P, TrackerParams.small_images() if small else TrackerParams())
            tracker.update(a, b, stamp)
            truth[stamp] = [m.elevation for m in markers.markers]
            if n == still_frames:
                tracker.calibrate_still_water(0, still_frames)
            if n >= still_frames:
                series = tracker.pop_final()
                if series is not None:
                    for k, s in enumerate(series.stamps_ns):
                        ok = series.status[k] == MarkerObservation.STATUS_MEASURED
                        errors.append(np.where(ok, series.elevation[k] - truth.pop(int(s)), np.nan))
        e = np.array(errors)
        out[label] = {
            'bytes_per_image': size / max(2 * n, 1),
            'rms_mm': [float(x) for x in 1e3 * np.sqrt(np.nanmean(e**2, axis=0))],
            'not_measured': int(np.isnan(e).sum()),
            'frames': n,
        }
    return out


def bench_tank_jpeg(args) -> dict:
    bag = args.bag or 'bags/tank'
    out = jpeg_cost(bag)
    raw = out['raw']['bytes_per_image']
    print(f'{bag}: marker elevation RMS against the truth (mm) per image format, tracker online')
    for label, r in out.items():
        rms = ' '.join(f'{x:.2f}' for x in r['rms_mm'])
        print(
            f'  {label:<16} {r["bytes_per_image"] / 1e3:8.1f} kB/image ({raw / r["bytes_per_image"]:5.1f}x)  '
            f'RMS {rms}  not measured {r["not_measured"]}'
        )
    return out
