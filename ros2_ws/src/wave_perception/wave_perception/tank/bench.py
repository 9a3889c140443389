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
