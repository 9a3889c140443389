"""The demo's report: read a run's bags, compute the summary numbers, draw the figures (PNG)
and write ``report.html``. Plain module (matplotlib with the Agg backend, no rclpy graph).
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message

from wave_perception.bag.bagio import bag_topics, open_bag
from wave_perception.ros.messages import import_message_type, stamp_ns


def read_topics(bag: Path, topics: list[str]) -> dict[str, list]:
    """Deserialized messages of ``topics`` (those present), in bag order."""
    reader = open_bag(bag)
    have = bag_topics(reader)
    out: dict[str, list] = {t: [] for t in topics}
    conns = [c for c in reader.connections if c.topic in topics]
    classes = {t: import_message_type(have[t].msgtype) for t in topics if t in have}
    for conn, _, data in reader.messages(connections=conns):
        out[conn.topic].append(deserialize_message(bytes(data), classes[conn.topic]))
    reader.close()
    return out


@dataclass
class SeaSummary:
    """What the sea run produced (numbers for the summary and the figures)."""

    n_frames: int = 0
    n_tracks_confirmed: int = 0
    next_impact: tuple[int, float, float] | None = None  # (id, TTI s, std s) at the last frame
    tti_error_median: float = math.nan  # s, confirmed tracks vs truth waves
    horizon_imu_rms_deg: tuple[float, float] = (math.nan, math.nan)  # roll, pitch
    figures: dict[str, str] = field(default_factory=dict)


def _tti_pairs(tracks: list, truths: list) -> tuple[dict, dict, list]:
    """Per track id and per truth wave id: (t, tti) series; and |error| samples of matched pairs."""
    by_track: dict[int, list] = {}
    by_truth: dict[int, list] = {}
    truth_at = {stamp_ns(m.header.stamp): m for m in truths}
    errors = []
    t0 = min([stamp_ns(m.header.stamp) for m in tracks] + [stamp_ns(m.header.stamp) for m in truths] or [0])
    for m in tracks:
        t = (stamp_ns(m.header.stamp) - t0) / 1e9
        truth = truth_at.get(stamp_ns(m.header.stamp))
        for tr in m.tracks:
            if not tr.confirmed or not math.isfinite(tr.time_to_impact):
                continue
            by_track.setdefault(tr.id, []).append((t, tr.time_to_impact, tr.time_to_impact_std))
            if truth is not None:
                near = [w for w in truth.waves if w.arrives and abs(w.range - tr.range) < max(1.0, 0.2 * w.range)]
                if near:
                    w = min(near, key=lambda w: abs(w.range - tr.range))
                    errors.append(abs(tr.time_to_impact - w.time_to_impact))
    for m in truths:
        t = (stamp_ns(m.header.stamp) - t0) / 1e9
        for w in m.waves:
            if w.arrives and 0 <= w.time_to_impact <= 15:
                by_truth.setdefault(w.id, []).append((t, w.time_to_impact))
    return by_track, by_truth, errors


def sea_figures(run_bag: Path, input_bag: Path, out_dir: Path, camera_imu: tuple[float, float, float]) -> SeaSummary:
    """Figures and numbers of a sea run. camera_imu: (mount roll, mount pitch rad, clock offset s)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from wave_perception.geometry.attitude import camera_attitude_from_imu
    from wave_perception.operator.viz import colourise, draw_horizon, draw_lines
    from wave_perception.ros.images import image_to_array

    s = SeaSummary()
    run = read_topics(
        run_bag,
        ['/waves/tracks', '/waves/lines', '/horizon', '/stereo/disparity', '/stereo/confidence', '/truth/waves'],
    )
    imu = read_topics(input_bag, ['/imu/data'])['/imu/data']
    truths = run['/truth/waves']
    tracks = [m for m in run['/waves/tracks'] if not m.predicted]  # one message per frame
    s.n_frames = len(run['/stereo/disparity'])
    s.n_tracks_confirmed = len({t.id for m in tracks for t in m.tracks if t.confirmed})
    if tracks and tracks[-1].has_next_impact:
        s.next_impact = (tracks[-1].next_impact_id, tracks[-1].next_time_to_impact, tracks[-1].next_time_to_impact_std)

    # 1. time to impact of each track against the truth
    by_track, by_truth, errors = _tti_pairs(tracks, truths)
    s.tti_error_median = float(np.median(errors)) if errors else math.nan
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for wid, rows in by_truth.items():
        a = np.array(rows)
        ax.plot(a[:, 0], a[:, 1], color='0.6', lw=3, alpha=0.6, label='truth' if wid == next(iter(by_truth)) else None)
    for tid, rows in by_track.items():
        a = np.array(rows)
        ax.errorbar(a[:, 0], a[:, 1], yerr=a[:, 2], fmt='.-', capsize=2, label=f'track {tid}')
    ax.set_xlabel('time since the first frame [s]')
    ax.set_ylabel('time to impact [s]')
    # a track that barely closes has a huge, uninformative TTI: show what matters to a helmsman
    ax.set_ylim(0, 12)
    ax.set_title('Time to impact: confirmed tracks (with 1-sigma) against simulator truth (grey)')
    ax.grid(alpha=0.3)
    if by_track or by_truth:
        ax.legend(fontsize=7, ncol=3)
    s.figures['tti'] = _save(fig, out_dir / 'tti.png')

    # 2. a disparity and a confidence frame with the lines and the horizon drawn on
    if run['/stereo/disparity']:
        lines = {stamp_ns(m.header.stamp): m for m in run['/waves/lines']}
        horizons = {stamp_ns(m.header.stamp): m for m in run['/horizon']}
        with_lines = [
            d
            for d in run['/stereo/disparity']
            if lines.get(stamp_ns(d.header.stamp)) is not None and lines[stamp_ns(d.header.stamp)].lines
        ]
        dmsg = (with_lines or run['/stereo/disparity'])[len(with_lines or run['/stereo/disparity']) // 2]
        stamp = stamp_ns(dmsg.header.stamp)
        disp = image_to_array(dmsg.image)
        conf = next((image_to_array(c) for c in run['/stereo/confidence'] if stamp_ns(c.header.stamp) == stamp), None)
        pics = [('disparity', colourise(disp, dmsg.min_disparity, dmsg.max_disparity, disp >= dmsg.min_disparity))]
        if conf is not None:
            pics.append(('confidence', colourise(conf, 0.0, 1.0, None, colormap=_viridis())))
        for name, rgb in pics:
            if stamp in lines:
                ln = lines[stamp].lines
                draw_lines(rgb, [(x.u1, x.v1, x.u2, x.v2) for x in ln], [x.size_class for x in ln])
            if stamp in horizons and horizons[stamp].valid:
                draw_horizon(rgb, horizons[stamp].slope, horizons[stamp].intercept, thickness=2)
            fig, ax = plt.subplots(figsize=(8, 4.8))
            ax.imshow(rgb)
            ax.set_axis_off()
            n = len(lines[stamp].lines) if stamp in lines else 0
            ax.set_title(
                f'{name} at t = {(stamp - stamp_ns(run["/stereo/disparity"][0].header.stamp)) / 1e9:.1f} s: '
                f'{n} wave lines (by size class), horizon in magenta'
            )
            s.figures[name] = _save(fig, out_dir / f'{name}.png')

    # 3. horizon-derived roll / pitch against the IMU's
    if run['/horizon'] and imu:
        imu_t = np.array([stamp_ns(m.header.stamp) for m in imu], dtype=np.int64)
        q = np.array([(m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w) for m in imu])
        rows = []
        t0 = stamp_ns(run['/horizon'][0].header.stamp)
        for h in run['/horizon']:
            if not h.valid:
                continue
            k = int(np.argmin(np.abs(imu_t - (stamp_ns(h.header.stamp) + int(camera_imu[2] * 1e9)))))
            roll, pitch = camera_attitude_from_imu(q[k], camera_imu[0], camera_imu[1])
            rows.append(((stamp_ns(h.header.stamp) - t0) / 1e9, h.roll, h.pitch, roll, pitch))
        if rows:
            a = np.degrees(np.array(rows))
            a[:, 0] = np.radians(a[:, 0])
            d_roll, d_pitch = a[:, 1] - a[:, 3], a[:, 2] - a[:, 4]
            s.horizon_imu_rms_deg = (float(np.sqrt(np.mean(d_roll**2))), float(np.sqrt(np.mean(d_pitch**2))))
            fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
            for ax, col, name in ((axes[0], 1, 'roll'), (axes[1], 2, 'pitch (up +)')):
                ax.plot(a[:, 0], a[:, col], '.-', label='horizon')
                ax.plot(a[:, 0], a[:, col + 2], '-', label='IMU (camera-IMU calibration applied)')
                ax.set_ylabel(f'camera {name} [deg]')
                ax.grid(alpha=0.3)
            axes[0].legend(fontsize=8)
            axes[1].set_xlabel('time [s]')
            axes[0].set_title(
                f'Horizon vs IMU attitude: rms difference roll {s.horizon_imu_rms_deg[0]:.2f} deg, '
                f'pitch {s.horizon_imu_rms_deg[1]:.2f} deg'
            )
            s.figures['attitude'] = _save(fig, out_dir / 'attitude.png')
    return s


def tank_figures(results: dict, out_dir: Path) -> dict[str, str]:
    """Elevation series and spectrum of the tank's series (seastate results by name)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figures = {}
    fig, ax = plt.subplots(figsize=(8, 4))
    for name, r in results.items():
        ax.plot(
            r.t, r.eta * 1000, lw=1.5 if name == 'probe' else 0.8, label=name, color='k' if name == 'probe' else None
        )
    ax.set_xlabel('time [s]')
    ax.set_ylabel('elevation [mm]')
    ax.set_title('Tank: surface elevation at the floating markers and at the probe')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=5)
    figures['tank_elevation'] = _save(fig, out_dir / 'tank_elevation.png')
    fig, ax = plt.subplots(figsize=(8, 4))
    for name, r in results.items():
        ok = r.freq > 0
        ax.semilogy(
            r.freq[ok],
            np.maximum(r.psd[ok], 1e-12),
            lw=1.5 if name == 'probe' else 0.8,
            label=name,
            color='k' if name == 'probe' else None,
        )
    ax.set_xlabel('frequency [Hz]')
    ax.set_ylabel('spectral density [m^2/Hz]')
    ax.set_title('Tank: Welch spectra')
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=7, ncol=5)
    figures['tank_spectrum'] = _save(fig, out_dir / 'tank_spectrum.png')
    return figures


def _viridis() -> int:
    import cv2

    return cv2.COLORMAP_VIRIDIS


def _save(fig, path: Path) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path.name


def write_html(path: Path, summary_text: str, figures: dict[str, tuple[str, str]]) -> None:
    """report.html: the summary and every figure (name -> (file, caption))."""
    parts = [
        '<!doctype html><html><head><meta charset="utf-8"><title>Wave sensing demo</title>',
        '<style>body{font-family:sans-serif;max-width:60em;margin:auto}img{max-width:100%}'
        'pre{background:#f4f4f4;padding:1em;overflow:auto}</style></head><body>',
        '<h1>Wave sensing demo</h1>',
        f'<pre>{html.escape(summary_text)}</pre>',
    ]
    for _, (file, caption) in figures.items():
        parts.append(
            f'<figure><img src="{html.escape(file)}" alt="{html.escape(caption)}">'
            f'<figcaption>{html.escape(caption)}</figcaption></figure>'
        )
    parts.append('</body></html>')
    path.write_text('\n'.join(parts))
