"""Command line for sea-state statistics: text file in, tables / JSON / PNG out.

    wave seastate --csv FILE [--rate HZ] [--column N] [--json OUT.json] [--plots DIR]
                  [--nperseg N] [--noverlap N] [--window W] [--detrend D]
                  [--reference mean|LEVEL_M] [--start trough|upcrossing] [--unit m|mm]

FILE: whitespace- or comma-separated columns, time (s) then elevation (m);
lines starting with '#' and one non-numeric header line are skipped.  --column
picks the elevation column (default 1, or 0 when the file has one column).
Time comes from --rate when it is given or when the file has one column.

print_tables() and write_outputs() are reused by the tank / bag tools.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from typing import TextIO

import numpy as np

from wave_perception.ros.messages import stamp_ns
from wave_perception.seastate import SeaStateResult, analyse_series

PROG = 'wave seastate'


# --------------------------------------------------------------------------
# input


def read_columns(path: str) -> np.ndarray:
    """Numeric table (rows x columns) from a whitespace/comma separated text file."""
    rows: list[list[float]] = []
    with open(path, encoding='utf-8') as fh:
        for lineno, line in enumerate(fh, 1):
            text = line.split('#', 1)[0].strip()
            if not text:
                continue
            parts = [p for p in re.split(r'[,\s;]+', text) if p]
            try:
                values = [float(p) for p in parts]
            except ValueError:
                if not rows:  # one header line before the data is fine
                    continue
                raise ValueError(f'{path}:{lineno}: not a number in {text[:60]!r}') from None
            if rows and len(values) != len(rows[0]):
                raise ValueError(f'{path}:{lineno}: {len(values)} columns, expected {len(rows[0])}')
            rows.append(values)
    if not rows:
        raise ValueError(f'{path}: no numeric rows')
    return np.array(rows, dtype=float)


def series_from_table(table: np.ndarray, column: int | None, rate: float | None) -> tuple[np.ndarray, np.ndarray]:
    """(t s, eta m) from a numeric table following the CLI rules."""
    ncols = table.shape[1]
    col = (1 if ncols >= 2 else 0) if column is None else column
    if not 0 <= col < ncols:
        raise ValueError(f'--column {col} out of range: the file has {ncols} column(s)')
    eta = table[:, col]
    if rate is not None:
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f'--rate must be positive, got {rate}')
        return np.arange(eta.size) / rate, eta
    if ncols == 1:
        raise ValueError('the file has one column: give the sample rate with --rate')
    if col == 0:
        raise ValueError('--column 0 is the time column; give --rate to use it as elevation')
    return table[:, 0], eta


# --------------------------------------------------------------------------
# output


_ELEV_COLS = (
    ('Min. el.', 'min', True),
    ('Max. el.', 'max', True),
    ('St. Dev.', 'std', True),
    ('Skewness', 'skewness', False),
    ('Kurtosis', 'kurtosis', False),
)
_WAVE_COLS = (
    ('Nwaves', 'n_waves', None),
    ('Hmax', 'hmax', True),
    ('Hmean', 'hmean', True),
    ('Tmean', 'tmean', False),
    ('Hrms', 'hrms', True),
    ('H1/10', 'h1_10', True),
    ('T1/10', 't1_10', False),
    ('H1/3', 'h1_3', True),
    ('T1/3', 't1_3', False),
)
_SPEC_COLS = (
    ('Hm0', 'hm0', True),
    ('Tp', 'tp', False),
    ('fp', 'fp', False),
    ('Tm01', 'tm01', False),
    ('Tm02', 'tm02', False),
)
_TIME_UNITS = {'tp': 's', 'fp': 'Hz', 'tm01': 's', 'tm02': 's', 'tmean': 's', 't1_10': 's', 't1_3': 's'}


def _table(title: str, cols: tuple, results: dict[str, SeaStateResult], unit: str, scale: float) -> list[str]:
    heads = ['Instrument']
    for label, key, is_len in cols:
        u = unit if is_len else _TIME_UNITS.get(key, '')
        heads.append(f'{label} [{u}]' if u else label)
    rows = []
    for name, r in results.items():
        cells = [name]
        for _label, key, is_len in cols:
            v = getattr(r, key)
            if is_len is None:
                cells.append(str(int(v)))
            else:
                cells.append(f'{v * scale:.{2 if unit == "mm" else 3}f}' if is_len else f'{v:.3f}')
        rows.append(cells)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(heads)]
    line = '  '.join(h.rjust(w) for h, w in zip(heads, widths))
    out = [title, line, '-' * len(line)]
    out += ['  '.join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return out + ['']


def format_tables(results: dict[str, SeaStateResult], unit: str = 'm') -> str:
    """The seed's tables as text, one row per series: elevation statistics
    (seed Table 2), zero-upcrossing wave parameters (seed Table 3) and the
    spectral parameters.  unit: 'm' or 'mm' for heights and elevations."""
    if unit not in ('m', 'mm'):
        raise ValueError(f"unit must be 'm' or 'mm', got {unit!r}")
    if not results:
        raise ValueError('no series to tabulate')
    scale = 1000.0 if unit == 'mm' else 1.0
    lines = _table('STATISTICS OF WATER SURFACE ELEVATIONS (seed Table 2)', _ELEV_COLS, results, unit, scale)
    lines += _table('ZERO-UPCROSSING WAVE PARAMETERS (seed Table 3)', _WAVE_COLS, results, unit, scale)
    lines += _table('SPECTRAL PARAMETERS (Welch)', _SPEC_COLS, results, unit, scale)
    return '\n'.join(lines)


def print_tables(results: dict[str, SeaStateResult], file: TextIO | None = None, unit: str = 'm') -> str:
    """Print format_tables(results, unit) to file (default stdout); return the text."""
    text = format_tables(results, unit)
    print(text, file=file if file is not None else sys.stdout)
    return text


def _safe_name(name: str) -> str:
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', name).strip('_') or 'series'


def write_plots(result: SeaStateResult, plots_dir: str) -> list[str]:
    """Elevation time series, wave-height histogram and log-axis spectrum of one
    series as PNG files in plots_dir; returns the paths."""
    import matplotlib  # imported here so the module loads without a display

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    os.makedirs(plots_dir, exist_ok=True)
    stem = os.path.join(plots_dir, _safe_name(result.name))
    paths = []

    fig, ax = plt.subplots(figsize=(10, 3.5))
    ax.plot(result.t, result.eta, lw=0.6)
    ax.axhline(0.0, color='k', lw=0.5)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('elevation [m]')
    ax.set_title(f'{result.name}: elevation about level {result.reference_level:.4g} m')
    fig.tight_layout()
    paths.append(stem + '_elevation.png')
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    heights = [w[0] for w in result.waves]
    ax.hist(heights, bins=max(5, int(math.sqrt(len(heights)))), edgecolor='k')
    for value, label, style in ((result.h1_3, 'H1/3', '--'), (result.hmean, 'Hmean', ':')):
        ax.axvline(value, color='r', ls=style, label=f'{label} {value:.3g} m')
    ax.set_xlabel('zero-upcrossing wave height [m]')
    ax.set_ylabel('count')
    ax.set_title(f'{result.name}: {result.n_waves} waves')
    ax.legend()
    fig.tight_layout()
    paths.append(stem + '_height_hist.png')
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    keep = result.psd > 0  # log axis cannot show zeros
    ax.semilogy(result.freq[keep], result.psd[keep], lw=0.8)
    ax.axvline(result.fp, color='r', ls='--', label=f'fp {result.fp:.3g} Hz')
    ax.set_xlabel('frequency [Hz]')
    ax.set_ylabel('S(f) [m$^2$/Hz]')
    ax.set_title(f'{result.name}: Hm0 {result.hm0:.3g} m, Tp {result.tp:.3g} s')
    ax.legend()
    fig.tight_layout()
    paths.append(stem + '_spectrum.png')
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths


def write_outputs(results: dict[str, SeaStateResult], json_path: str | None, plots_dir: str | None) -> list[str]:
    """Write {name: result.to_json_dict()} to json_path and the PNG plots of every
    series to plots_dir (either may be None); return the written paths."""
    written: list[str] = []
    if json_path:
        parent = os.path.dirname(os.path.abspath(json_path))
        os.makedirs(parent, exist_ok=True)
        with open(json_path, 'w', encoding='utf-8') as fh:
            json.dump({name: r.to_json_dict() for name, r in results.items()}, fh, indent=1)
        written.append(json_path)
    if plots_dir:
        for r in results.values():
            written += write_plots(r, plots_dir)
    return written


# --------------------------------------------------------------------------
# command line


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one-line error, no usage dump
        raise ValueError(message)


def series_from_bag(bag: str, depth_m: float | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Elevation series of a tank run: each marker of /tank/markers (its longest stretch without
    a LOST frame: a lost marker is never bridged) and the probe of /truth/probe over the same span.
    With the water depth ``depth_m``, also each marker's series corrected to its mooring point
    (``<name>_eulerian``, tank/eulerian.py) from its own lab x, y track.

    Times in s from the first marker frame, elevations in m.
    """
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import deserialize_message

    from wave_perception.bag.bagio import bag_topics, open_bag
    from wave_perception.tank.eulerian import eulerian_elevation
    from wave_stereo_msgs.msg import MarkerArray, MarkerObservation

    reader = open_bag(bag)
    topics = bag_topics(reader)
    if '/tank/markers' not in topics:
        raise ValueError(f'{bag}: no /tank/markers (record a ./wave run of a tank bag)')
    marks: dict[str, list[tuple[int, float, float, float]]] = {}
    probe: list[tuple[int, float]] = []
    conns = [c for c in reader.connections if c.topic in ('/tank/markers', '/truth/probe')]
    for conn, _, data in reader.messages(connections=conns):
        if conn.topic == '/tank/markers':
            msg = deserialize_message(bytes(data), MarkerArray)
            stamp = stamp_ns(msg.header.stamp)
            for m in msg.markers:
                lost = m.status == MarkerObservation.STATUS_LOST
                eta = float('nan') if lost else m.elevation
                marks.setdefault(m.name, []).append((stamp, eta, m.position.x, m.position.y))
        else:
            msg = deserialize_message(bytes(data), PointStamped)
            probe.append((stamp_ns(msg.header.stamp), msg.point.z))
    if not marks:
        raise ValueError(f'{bag}: /tank/markers holds no marker')
    t0 = min(rows[0][0] for rows in marks.values())
    t1 = max(rows[-1][0] for rows in marks.values())
    out = {}
    for name in sorted(marks, key=lambda n: (len(n), n)):
        rows = sorted(marks[name])
        t = (np.array([r[0] for r in rows]) - t0) * 1e-9
        eta = np.array([r[1] for r in rows])
        runs = list(_finite_runs(eta))
        if not runs:
            continue
        a, b = max(runs, key=lambda ab: t[ab[1] - 1] - t[ab[0]])
        out[name] = (t[a:b], eta[a:b])
        if depth_m is not None:
            xy = np.array([r[2:] for r in rows[a:b]])
            try:
                rate = 1.0 / float(np.median(np.diff(t[a:b])))
                out[f'{name}_eulerian'] = (t[a:b], eulerian_elevation(eta[a:b], xy, rate, depth_m)[0])
            except ValueError as exc:
                print(f'{PROG}: {name}: no Eulerian series: {exc}', file=sys.stderr)
    if probe:
        rows = sorted(r for r in probe if t0 <= r[0] <= t1)
        if rows:
            out['probe'] = ((np.array([r[0] for r in rows]) - t0) * 1e-9, np.array([r[1] for r in rows]))
    return out


def _finite_runs(eta: np.ndarray):
    """(start, end) index ranges of the stretches of eta without NaN, at least 2 long."""
    bad = ~np.isfinite(eta)
    edges = np.flatnonzero(np.diff(np.concatenate([[1], bad.astype(int), [1]])))
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a >= 2:
            yield int(a), int(b)


def _reference(text: str) -> str | float:
    return text if text == 'mean' else float(text)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        description='Sea-state statistics of an elevation series '
        '(zero-upcrossing, WAFO convention, and Welch spectrum).',
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument('--csv', metavar='FILE', help='text file: time [s] then elevation [m] columns')
    src.add_argument('--bag', metavar='BAG', help='bag with /tank/markers (M1..M9) and /truth/probe (probe)')
    p.add_argument('--rate', type=float, help='sample rate [Hz]; time is built from it')
    p.add_argument('--column', type=int, help='elevation column index (default 1)')
    p.add_argument('--json', metavar='OUT.json', help='write results as JSON')
    p.add_argument('--plots', metavar='DIR', help='write PNG plots into DIR')
    p.add_argument('--nperseg', type=int, help='Welch segment length [samples]')
    p.add_argument('--noverlap', type=int, help='Welch overlap [samples]')
    p.add_argument('--window', default='hann', help='Welch window (default hann)')
    p.add_argument('--detrend', default='constant', choices=['constant', 'linear', 'none'], help='Welch detrend')
    p.add_argument('--reference', type=_reference, default='mean', help="zero level: 'mean' (default) or a level in m")
    p.add_argument(
        '--start',
        default='trough',
        choices=['trough', 'upcrossing'],
        help='first wave: WAFO trough rule (default) or first up-crossing',
    )
    p.add_argument('--unit', default='m', choices=['m', 'mm'], help='table unit')
    p.add_argument('--name', default='elevation', help='series name (default elevation)')
    p.add_argument(
        '--depth',
        type=float,
        metavar='M',
        help='with --bag: the water depth, m; adds each marker corrected to its mooring point (<name>_eulerian)',
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the sea-state command line; 0 on success, 2 on bad input."""
    try:
        args = build_parser().parse_args(argv)
        if args.csv:
            series = {args.name: series_from_table(read_columns(args.csv), args.column, args.rate)}
        else:
            if args.depth is not None and not (args.depth > 0):
                raise ValueError(f'--depth must be > 0 m, got {args.depth}')
            series = series_from_bag(args.bag, args.depth)
        results = {}
        for name, (t, eta) in series.items():
            try:
                results[name] = analyse_series(
                    name,
                    t,
                    eta,
                    nperseg=args.nperseg,
                    noverlap=args.noverlap,
                    window=args.window,
                    detrend=False if args.detrend == 'none' else args.detrend,
                    reference=args.reference,
                    start=args.start,
                )
            except ValueError as exc:
                if len(series) == 1:
                    raise
                print(f'{PROG}: {name}: no statistics: {exc}', file=sys.stderr)
        if not results:
            raise ValueError('no series long and clean enough for statistics')
        print_tables(results, unit=args.unit)
        for path in write_outputs(results, args.json, args.plots):
            print(f'wrote {path}')
    except (ValueError, OSError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
