"""``./wave bench sim``: simulator stereo pairs per second (numbers to report, never test asserts)."""

from __future__ import annotations

import time

from wave_perception.sim.sea import SeaScenario, SeaSimulation


def benchmark(n_frames: int = 20, **scenario_kwargs) -> dict:
    """Render n_frames stereo pairs of the default 640x360 scenario; returns timing numbers.

    {'pairs_per_s', 'ms_per_pair' (wall clock), 'cpu_ms_per_pair' (all threads), 'n_frames',
    'width', 'height', 'setup_s'}. scenario_kwargs go to SeaScenario (e.g. baseline='vertical').
    """
    t_setup = time.perf_counter()
    sc = SeaScenario(duration=n_frames / 10.0, rate_hz=10.0, **scenario_kwargs)
    sim = SeaSimulation(sc)
    sim.frame(0.0)  # warm-up (builds the truth-wave window, caches)
    t_setup = time.perf_counter() - t_setup
    t0 = time.perf_counter()
    c0 = time.process_time()
    for i, t in enumerate(sim.frame_times()):
        sim.frame(float(t) + 0.05, i)
    dt = time.perf_counter() - t0
    dc = time.process_time() - c0
    return {
        'pairs_per_s': n_frames / dt,
        'ms_per_pair': 1000.0 * dt / n_frames,
        'cpu_ms_per_pair': 1000.0 * dc / n_frames,
        'n_frames': n_frames,
        'width': sc.width,
        'height': sc.height,
        'setup_s': t_setup,
    }


def bench_sim(args) -> dict:
    out = benchmark(n_frames=args.frames or 20)
    print(
        f'simulator: {out["pairs_per_s"]:.2f} stereo pairs/s at {out["width"]}x{out["height"]} '
        f'({out["ms_per_pair"]:.0f} ms per pair)'
    )
    return out
