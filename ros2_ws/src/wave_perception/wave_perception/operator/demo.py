"""``./wave demo``: the main job on the default bags in ``bags/``.

Replays ``bags/sea`` (a small boat's stereo rig and Pixhawk at sea) and ``bags/tank`` (seed
000's wave tank) through the whole graph with ``./wave run``'s machinery, then prints a
summary (waves tracked, the next impact and its uncertainty, how well the horizon and the IMU
agree after a camera-IMU alignment of this very recording, the tank's sea-state tables) and
writes ``out/demo/report.html`` with its figures.
"""

from __future__ import annotations

import argparse
import io
import math
import os
import shutil
import sys
import time
from contextlib import redirect_stdout
from pathlib import Path

from wave_perception.operator.runner import load_graph, run_graph

#: the default bags, in the order they are replayed, with their playback rates (the replay is
#: lossless: a node that falls behind works through its queue)
DEFAULT_BAGS = (('sea', 1.0), ('tank', 1.0))


def repo_root() -> Path:
    return Path(os.environ.get('WAVE_ROOT', Path.cwd()))


def _say(text: str) -> None:
    print(f'wave demo: {text}', file=sys.stderr, flush=True)


def _camera_imu(run_bag: Path, input_bag: Path) -> tuple[tuple[float, float, float], str]:
    """Camera-IMU alignment of this recording (mount roll, pitch rad, clock offset s) and a line."""
    from horizon_imu.camera_imu import align  # the demo is the one tool that spans both packages
    from wave_perception.operator.report import read_topics

    horizons = [h for h in read_topics(run_bag, ['/horizon'])['/horizon'] if h.valid]
    imu = read_topics(input_bag, ['/imu/data'])['/imu/data']
    try:
        r = align(
            [(h.header.stamp.sec + h.header.stamp.nanosec * 1e-9) for h in horizons],
            [h.roll for h in horizons],
            [h.pitch for h in horizons],
            [(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) for m in imu],
            [(m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w) for m in imu],
        )
    except ValueError as exc:
        return (0.0, math.radians(8.0), 0.0), f'camera-IMU alignment not possible: {exc}'
    return (r.roll_offset, r.pitch_offset, r.time_offset), (
        f'camera-IMU alignment from {r.n_frames} frames: roll {math.degrees(r.roll_offset):+.2f} deg, '
        f'pitch {math.degrees(r.pitch_offset):+.2f} deg, clock offset {r.time_offset * 1000:+.0f} ms'
    )


def demo_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog='wave demo',
        description='Replay the default bags in bags/ through '
        'the graph, print a summary and write out/demo/report.html.',
    )
    parser.add_argument('--out', type=Path, help='output folder (default out/demo)')
    args = parser.parse_args(argv)
    t_start = time.monotonic()
    if 'ROS_DOMAIN_ID' not in os.environ:
        # an offline replay: keep it off the default domain, where a live graph may be running
        from wave_perception.operator.domains import acquire_domain_id

        os.environ['ROS_DOMAIN_ID'] = str(acquire_domain_id())
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    root = repo_root()
    out_dir = args.out or root / 'out' / 'demo'
    bags = {name: (root / 'bags' / name, rate) for name, rate in DEFAULT_BAGS}
    missing = [str(p) for p, _ in bags.values() if not p.exists()]
    if missing:
        raise ValueError(f'default bag(s) missing: {", ".join(missing)}')
    if out_dir.exists():
        shutil.rmtree(out_dir)
    out_dir.mkdir(parents=True)
    graph = load_graph()
    runs = {}
    for name, (bag, rate) in bags.items():
        _say(f'replaying {bag} through {len(graph)} nodes (rate {rate:g})')
        runs[name] = run_graph(
            str(bag), out_dir / f'{name}_run', graph=graph, rate=rate, log_dir=out_dir / f'{name}_logs'
        )
        _say(f'{name}: recorded {sum(runs[name].counts.values())} messages')

    from wave_perception.operator.report import sea_figures, tank_figures, write_html
    from wave_perception.seastate import analyse_series
    from wave_perception.tank.cli import print_tables, series_from_bag

    lines = []
    camera_imu, cal_line = _camera_imu(runs['sea'].output, bags['sea'][0])
    sea = sea_figures(runs['sea'].output, bags['sea'][0], out_dir, camera_imu)
    lines.append(f'SEA ({bags["sea"][0].name}: {sea.n_frames} stereo frames processed)')
    lines.append(f'  waves tracked (confirmed tracks): {sea.n_tracks_confirmed}')
    if sea.next_impact:
        tid, tti, std = sea.next_impact
        lines.append(f'  next impact: wave {tid} in {tti:.2f} s +- {std:.2f} s (1 sigma)')
    else:
        lines.append('  next impact: no confirmed approaching wave at the end of the bag')
    if math.isfinite(sea.tti_error_median):
        lines.append(f'  time-to-impact error against simulator truth: median {sea.tti_error_median:.2f} s')
    lines.append(f'  {cal_line}')
    lines.append(
        f'  horizon vs IMU after that alignment: rms roll {sea.horizon_imu_rms_deg[0]:.2f} deg, '
        f'pitch {sea.horizon_imu_rms_deg[1]:.2f} deg'
    )
    figures = {
        k: (v, c)
        for k, v, c in (
            ('tti', sea.figures.get('tti'), 'Time to impact of each confirmed track against the truth'),
            ('disparity', sea.figures.get('disparity'), 'Disparity with the detected wave lines and the horizon'),
            ('confidence', sea.figures.get('confidence'), 'Confidence with the detected wave lines and the horizon'),
            ('attitude', sea.figures.get('attitude'), 'Horizon-derived camera roll and pitch against the IMU'),
        )
        if v
    }

    lines.append('')
    lines.append(f'TANK ({bags["tank"][0].name})')
    try:
        series = series_from_bag(str(runs['tank'].output))
        results = {}
        for name, (t, eta) in series.items():
            try:
                results[name] = analyse_series(name, t, eta)
            except ValueError as exc:
                lines.append(f'  {name}: no statistics ({exc})')
        if results:
            buf = io.StringIO()
            with redirect_stdout(buf):
                print_tables(results, unit='mm')
            lines.append(buf.getvalue().rstrip())
            for k, v in tank_figures(results, out_dir).items():
                figures[k] = (
                    v,
                    {
                        'tank_elevation': 'Tank: elevation at the markers and the probe',
                        'tank_spectrum': 'Tank: spectra (log axis)',
                    }[k],
                )
    except ValueError as exc:
        lines.append(f'  no sea state: {exc}')
    summary = '\n'.join(lines)
    print(summary)
    write_html(out_dir / 'report.html', summary, figures)
    _say(f'finished in {time.monotonic() - t_start:.0f} s; report: {out_dir / "report.html"}')
    return 0
