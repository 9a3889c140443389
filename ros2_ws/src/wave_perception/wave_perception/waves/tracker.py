"""Kalman tracking of wave crests and time to impact (seed 001, Section 3).

In: each frame's crest lines (range m, range_std m, bearing rad in base_link, size class, crest
height m) and capture stamp (s).  Out: every track (range, closing speed, time to impact and their
stds, bearing, height, age, hits) and the next impact.  Each wave is a 1-D constant-velocity Kalman
filter (filterpy) with state range r (m) and closing speed c (m/s, positive = approaching):
r(t + dt) = r(t) - c dt.  The speed is a random walk driven by white acceleration noise of density
q = ``accel_psd`` (m^2/s^3), Q = q [[dt^3/3, -dt^2/2], [-dt^2/2, dt]]: a crest speeds up and slows
down as it runs through its wave group.  The measurement is the line's range (H = [1, 0]) with a
std of a fraction of the range: where a line lands on the crest's face varies far more from frame
to frame than its stereo range_std says.

Lines are not tracked (they stay on /waves/lines) when their range_std exceeds
``max_range_rel_std`` of their range (beyond the rig's stereo range they jump by metres and steal
the crest's track) or their known crest height is below ``min_line_height_m`` (ripples, and small
crests on a wave's back that pull its track).  Each frame: predict to the capture time, gate
(Mahalanobis range innovation, absolute cap, bearing), assign optimally (Hungarian on the negative
log-likelihood), update, and start tentative tracks from unassigned lines that do not duplicate an
updated track.  Confirmation: a sequential likelihood-ratio test (Blackman & Popoli) and a
closing-speed certainty test, so that a time to impact means something.  TTI = r / c if c > 0,
else +inf; its std by first-order propagation.  Ids count up from 1, never reused; a frame not
newer than the last is dropped and counted.  Ranges are horizontal, from the camera, on the mean
water plane of a levelled frame (``reference``: horizon, imu or none; :func:`image_point_to_range`);
the tracker only labels its output with it.  Details and measurements: docs/waves.md#tracker.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field, replace

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment

from wave_perception.geometry.sea_plane import CameraModel, attitude_from_horizon, sea_point
from wave_perception.waves.lines import SIZE_UNKNOWN

REFERENCE_NONE, REFERENCE_HORIZON, REFERENCE_IMU = 0, 1, 2
REFERENCES = {'none': REFERENCE_NONE, 'horizon': REFERENCE_HORIZON, 'imu': REFERENCE_IMU}

_INF = float('inf')


# --------------------------------------------------------------------------- motion compensation
def image_point_to_range(
    u: float,
    v: float,
    camera: CameraModel,
    reference: str = 'horizon',
    *,
    horizon: tuple[float, float] | None = None,
    roll: float | None = None,
    pitch: float | None = None,
    heave: float = 0.0,
) -> tuple[float, float]:
    """(range m, bearing rad) on the mean water plane of image point (u, v) px.

    reference 'horizon': horizon = (slope, intercept) of v = slope*u + intercept is required; the
    attitude is computed from it (pitch/roll cancel).  'imu': roll and pitch (rad, camera attitude:
    pitch positive = optical axis up, roll positive = right side down) are required.  'none':
    the camera's nominal attitude.  heave: m, camera above its calm-sea height (positive up),
    used by 'horizon' and 'imu'.  range is NaN for points at or above the horizon.
    """
    if not (math.isfinite(u) and math.isfinite(v) and math.isfinite(heave)):
        raise ValueError(f'image point: u, v and heave must be finite, got ({u}, {v}, {heave})')
    if reference == 'horizon':
        if horizon is None:
            raise ValueError("reference 'horizon' needs a horizon line (slope, intercept)")
        r, p = attitude_from_horizon(float(horizon[0]), float(horizon[1]), camera)
    elif reference == 'imu':
        if roll is None or pitch is None or not (math.isfinite(roll) and math.isfinite(pitch)):
            raise ValueError("reference 'imu' needs finite roll and pitch (rad)")
        r, p = roll, pitch
    elif reference == 'none':
        r, p, heave = camera.nominal_roll, camera.nominal_pitch, 0.0
    else:
        raise ValueError(f"reference must be 'horizon', 'imu' or 'none', got {reference!r}")
    rng, bearing, _ = sea_point(u, v, camera, r, p, heave)
    return float(rng), float(bearing)


# --------------------------------------------------------------------------- data
@dataclass
class WaveMeasurement:
    """One crest line as the tracker needs it (units as WaveLine.msg)."""

    range: float  # m
    range_std: float = float('nan')  # m, NaN = unknown (fraction model is used)
    bearing: float = 0.0  # rad, base_link
    size_class: int = SIZE_UNKNOWN
    occlusion_area: float = 0.0  # px^2
    crest_height: float = float('nan')  # m, NaN = unknown
    track_range: float = float('nan')  # m, where the crest line crosses the boat's track; NaN = unknown


def _as_measurement(ln) -> WaveMeasurement:
    """A WaveMeasurement from an object with range/range_std/bearing/size_class/occlusion_area and
    optionally crest_height (wave_lines.DetectedLine or a WaveLine message)."""
    return WaveMeasurement(
        float(ln.range),
        float(ln.range_std),
        float(ln.bearing),
        int(ln.size_class),
        float(ln.occlusion_area),
        float(getattr(ln, 'crest_height', math.nan)),
        float(getattr(ln, 'track_range', math.nan)),
    )


def measurements_from_lines(lines: Iterable) -> list[WaveMeasurement]:
    """WaveMeasurements from wave_lines.DetectedLine or WaveLine messages; lines without a finite
    range are skipped."""
    return [_as_measurement(ln) for ln in lines if math.isfinite(float(ln.range)) and float(ln.range) > 0]


@dataclass
class TrackerParams:
    """Tracker parameters (SI units)."""

    gate_sigmas: float = 3.5  # Mahalanobis gate on the range innovation
    gate_max_m: float = 15.0  # m, absolute cap on the range innovation
    bearing_gate_rad: float = math.radians(10.0)  # rad, max bearing difference line - track
    accel_psd: float = 2.0  # m^2/s^3, white-noise acceleration spectral density (see module doc)
    meas_noise: str = 'fraction'  # 'fraction' (range_std_fraction x range) | 'line' (the line's range_std)
    range_std_fraction: float = 0.05  # range std as a fraction of range ('fraction' / fallback)
    min_range_std: float = 0.05  # m, floor of the measurement std
    max_range_rel_std: float = 0.15  # lines whose own range_std exceeds this fraction of their range are not tracked
    init_speed: float = 0.0  # m/s, closing speed of a new track
    init_speed_std: float = 8.0  # m/s, its 1-sigma (waves + boat rarely close faster)
    max_speed: float = 25.0  # m/s, tracks estimating a larger |closing speed| are deleted
    bearing_std_rad: float = math.radians(3.0)  # rad, frame-to-frame bearing jitter of a crest
    detection_prob: float = 0.9  # P_D, probability that the detector reports a visible crest
    clutter_density: float = 0.05  # false lines per m of range per rad of bearing per frame
    confirm_llr: float = 9.0  # track score to confirm (~ log(1/alpha), alpha = false-confirm prob.)
    delete_llr: float = -3.0  # tentative track deleted below this score
    confirm_hits: int = 3  # minimum hits before confirmation
    confirm_speed_std: float = 1.5  # m/s, a track is confirmed only once its speed is this certain
    confirm_speed_rel: float = 0.25  # a track is confirmed only once its speed std is <= this x max(|speed|, floor)
    confirm_speed_floor: float = 4.0  # m/s, the floor of that relative test (0.25 x 4 = 1 m/s for slow crests)
    max_misses: int = 3  # confirmed track deleted after more consecutive misses than this
    min_line_height_m: float = 0.06  # m, lines whose crest height is known and lower are not tracked; 0 = off
    along_track: bool = False  # track where each crest line crosses the boat's track (its impact), not its middle
    height_history: int = 10  # the track's height is the median of its last this many known line heights
    reference: str = 'horizon'  # 'horizon' | 'imu' | 'none' (reported in the snapshot)

    def validate(self) -> None:
        """Raise ValueError naming the first bad parameter."""
        for name in (
            'gate_sigmas',
            'gate_max_m',
            'bearing_gate_rad',
            'accel_psd',
            'max_range_rel_std',
            'range_std_fraction',
            'init_speed_std',
            'max_speed',
            'confirm_speed_std',
            'confirm_speed_rel',
            'confirm_speed_floor',
            'bearing_std_rad',
            'clutter_density',
            'confirm_llr',
        ):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f'tracker params: {name} must be a finite number > 0, got {val!r}')
        if self.meas_noise not in ('line', 'fraction'):
            raise ValueError(f"tracker params: meas_noise must be 'line' or 'fraction', got {self.meas_noise!r}")
        if self.reference not in REFERENCES:
            raise ValueError(f'tracker params: reference must be one of {sorted(REFERENCES)}, got {self.reference!r}')
        if not (self.min_line_height_m >= 0 and self.height_history >= 1):
            raise ValueError(
                f'tracker params: need min_line_height_m >= 0 and height_history >= 1, got '
                f'{self.min_line_height_m}, {self.height_history}'
            )
        if self.confirm_hits < 1 or self.max_misses < 0:
            raise ValueError('tracker params: confirm_hits must be >= 1 and max_misses >= 0')
        if not 0.0 < self.detection_prob < 1.0:
            raise ValueError(f'tracker params: detection_prob must be in (0, 1), got {self.detection_prob}')
        if not self.delete_llr < self.confirm_llr:
            raise ValueError('tracker params: delete_llr must be < confirm_llr')


@dataclass
class TrackState:
    """One track at the snapshot time; fields and units as TrackedWave.msg (first_seen in s)."""

    id: int
    confirmed: bool
    range: float  # m
    range_std: float  # m
    closing_speed: float  # m/s, positive = approaching
    closing_speed_std: float  # m/s
    time_to_impact: float  # s, +inf when not approaching
    time_to_impact_std: float  # s (+inf when not approaching)
    bearing: float  # rad
    size_class: int
    occlusion_area: float  # px^2
    height: float  # m, median of the last known line crest heights (NaN = unknown)
    first_seen: float  # s, capture time of the first line
    age: float  # s
    hits: int
    misses: int


@dataclass
class TrackSnapshot:
    """All tracks at one capture time (or, predicted, at one time between captures); fields as
    TrackedWaveArray.msg (header.stamp = stamp_s)."""

    stamp_s: float | None
    reference: int
    tracks: list[TrackState] = field(default_factory=list)
    has_next_impact: bool = False
    next_impact_id: int = 0
    next_time_to_impact: float = _INF
    next_time_to_impact_std: float = _INF
    dropped: bool = False  # True if this call's frame was dropped (out of order)
    dropped_frames: int = 0  # total frames dropped so far
    predicted: bool = False  # True: no new frame; the latest frame's tracks predicted to stamp_s (then
    #   stamp_s is the prediction's time, not a capture time)


class _Track:
    __slots__ = (
        'id',
        'kf',
        'hits',
        'misses',
        'score',
        'first_seen',
        'bearing',
        'size_class',
        'occlusion_area',
        'confirmed',
        'heights',
        'height',
    )

    def __init__(self, tid: int, m: WaveMeasurement, r_var: float, stamp: float, p: TrackerParams):
        kf = KalmanFilter(dim_x=2, dim_z=1)
        kf.x = np.array([[m.range], [p.init_speed]])
        kf.P = np.diag([r_var, p.init_speed_std**2])
        kf.H = np.array([[1.0, 0.0]])
        kf.R = np.array([[r_var]])
        self.id, self.kf = tid, kf
        self.hits, self.misses, self.score, self.first_seen = 1, 0, 0.0, stamp
        self.bearing, self.size_class, self.occlusion_area = m.bearing, m.size_class, m.occlusion_area
        self.confirmed = False
        self.heights: deque[float] = deque(maxlen=p.height_history)
        self.height = math.nan  # m, median of self.heights; NaN while none was known
        self.add_height(m.crest_height)

    def add_height(self, h: float) -> None:
        if math.isfinite(h):
            self.heights.append(h)
            s = sorted(self.heights)  # a few values: cheaper than np.median
            n = len(s)
            self.height = 0.5 * (s[(n - 1) // 2] + s[n // 2])


def _checked_stamp(stamp_s) -> float:
    """stamp_s as float seconds; ValueError unless it is a finite number."""
    if not isinstance(stamp_s, (int, float, np.floating, np.integer)) or not math.isfinite(stamp_s):
        raise ValueError(f'stamp_s: must be a finite number of seconds, got {stamp_s!r}')
    return float(stamp_s)


def _transition(dt: float, accel_psd: float) -> tuple[np.ndarray, np.ndarray]:
    """(F, Q) of the constant-velocity model over dt s (module docstring)."""
    F = np.array([[1.0, -dt], [0.0, 1.0]])
    Q = accel_psd * np.array([[dt**3 / 3.0, -(dt**2) / 2.0], [-(dt**2) / 2.0, dt]])
    return F, Q


class WaveTracker:
    """Multi-wave Kalman tracker; feed it one list of measurements per image, in stamp order."""

    def __init__(self, params: TrackerParams | None = None):
        self.params = params or TrackerParams()
        self.params.validate()
        self._tracks: list[_Track] = []
        self._next_id = 1
        self._last: float | None = None
        self._snapshot: TrackSnapshot | None = None
        self.dropped_frames = 0
        self.rejected_measurements = 0
        self.uncertain_measurements = 0  # lines beyond the rig's range precision (max_range_rel_std)
        self.low_measurements = 0  # lines of crests known to be lower than min_line_height_m

    def _r_var(self, m: WaveMeasurement) -> float:
        p = self.params
        s = m.range_std
        if p.meas_noise == 'fraction' or not (math.isfinite(s) and s > 0):
            s = p.range_std_fraction * m.range
        return max(s, p.min_range_std) ** 2

    def update(self, stamp_s: float, measurements: Iterable) -> TrackSnapshot:
        """Advance to capture time stamp_s (s) with this frame's measurements (WaveMeasurement, or
        anything with range/range_std/bearing/size_class/occlusion_area); returns the snapshot."""
        stamp_s = _checked_stamp(stamp_s)
        p = self.params
        if self._last is not None and stamp_s <= self._last:
            self.dropped_frames += 1
            snap = self._snapshot if self._snapshot is not None else TrackSnapshot(self._last, REFERENCES[p.reference])
            return TrackSnapshot(
                **{**snap.__dict__, 'tracks': list(snap.tracks), 'dropped': True, 'dropped_frames': self.dropped_frames}
            )
        meas = []
        for m in measurements:
            try:
                r, b = float(m.range), float(m.bearing)
            except (AttributeError, TypeError, ValueError):
                self.rejected_measurements += 1
                continue
            if not (math.isfinite(r) and r > 0 and math.isfinite(b)):
                self.rejected_measurements += 1
                continue
            if not isinstance(m, WaveMeasurement):
                m = _as_measurement(m)
            if m.range_std > p.max_range_rel_std * r:  # False for NaN (unknown std): kept
                self.uncertain_measurements += 1
                continue
            if m.crest_height < p.min_line_height_m:  # False for NaN (unknown height): kept
                self.low_measurements += 1
                continue
            if p.along_track and math.isfinite(m.track_range) and m.track_range > 0:
                m = replace(m, range=m.track_range)
            meas.append(m)
        dt = 0.0 if self._last is None else stamp_s - self._last
        self._last = stamp_s

        F, Q = _transition(dt, p.accel_psd)
        for t in self._tracks:
            t.kf.F = F
            t.kf.Q = Q
            t.kf.predict()

        nt, nm = len(self._tracks), len(meas)
        r_vars = [self._r_var(m) for m in meas]
        assigned_t, assigned_m = set(), set()
        gated = np.zeros((nt, nm), bool)
        if nt and nm:
            x = np.array([t.kf.x[0, 0] for t in self._tracks])
            pv = np.array([t.kf.P[0, 0] for t in self._tracks])
            tb = np.array([t.bearing for t in self._tracks])
            z = np.array([m.range for m in meas])
            mb = np.array([m.bearing for m in meas])
            y = z[None, :] - x[:, None]
            S = pv[:, None] + np.array(r_vars)[None, :]
            d2 = y * y / S
            db = np.abs((mb[None, :] - tb[:, None] + np.pi) % (2 * np.pi) - np.pi)
            gated = (d2 <= p.gate_sigmas**2) & (np.abs(y) <= p.gate_max_m) & (db <= p.bearing_gate_rad)
            nb2 = (db / p.bearing_std_rad) ** 2
            cost = np.where(gated, d2 + np.log(S) + nb2, 1e9)
            rows, cols = linear_sum_assignment(cost)
            hit_llr = (
                math.log(p.detection_prob)
                - math.log(p.clutter_density)
                - math.log(2 * math.pi * p.bearing_std_rad)
                - 0.5 * (d2 + np.log(S) + nb2)
            )
            for i, j in zip(rows, cols):
                if gated[i, j]:
                    t, m = self._tracks[i], meas[j]
                    t.kf.update(np.array([[m.range]]), R=np.array([[r_vars[j]]]))
                    t.hits += 1
                    t.misses = 0
                    t.score += float(hit_llr[i, j])
                    t.bearing, t.size_class, t.occlusion_area = m.bearing, m.size_class, m.occlusion_area
                    t.add_height(m.crest_height)
                    c_std2 = t.kf.P[1, 1]
                    if (
                        not t.confirmed
                        and t.score >= p.confirm_llr
                        and t.hits >= p.confirm_hits
                        and c_std2 <= p.confirm_speed_std**2
                        and c_std2 <= (p.confirm_speed_rel * max(abs(t.kf.x[1, 0]), p.confirm_speed_floor)) ** 2
                    ):
                        t.confirmed = True
                    assigned_t.add(i)
                    assigned_m.add(j)
        keep = []
        for i, t in enumerate(self._tracks):
            if i not in assigned_t:
                t.misses += 1
                t.score += math.log(1.0 - p.detection_prob)
                if t.misses > p.max_misses if t.confirmed else t.score < p.delete_llr:
                    continue
            if abs(t.kf.x[1, 0]) > p.max_speed:
                continue
            keep.append(t)
        for j, m in enumerate(meas):
            if j in assigned_m:
                continue
            # a second line inside the gate of an updated track is the same crest, not a new wave
            if any(gated[i, j] for i in assigned_t):
                continue
            keep.append(_Track(self._next_id, m, r_vars[j], stamp_s, p))
            self._next_id += 1
        self._tracks = keep
        self._snapshot = self._make_snapshot(stamp_s)
        return self._snapshot

    def predict(self, stamp_s: float) -> TrackSnapshot:
        """The latest frame's tracks predicted (constant velocity, with the process noise) to time
        stamp_s (s, not before the latest frame), without changing the tracker: no miss is counted,
        no track confirmed or deleted, and the next frame is tracked as if this call never
        happened.  For publishing between frames (a camera slower than the consumer's rate, or a
        dropped frame); ``predicted`` is True in the result."""
        stamp_s = _checked_stamp(stamp_s)
        if self._last is None:
            raise ValueError('predict: no frame tracked yet')
        dt = stamp_s - self._last
        if dt < 0:
            raise ValueError(f'predict: stamp_s {stamp_s} is before the latest frame ({self._last})')
        snap = self._make_snapshot(stamp_s, dt)
        snap.predicted = True
        return snap

    def _make_snapshot(self, stamp_s: float, dt: float = 0.0) -> TrackSnapshot:
        """Snapshot of the tracks, predicted dt s past their last update (0: as they are)."""
        snap = TrackSnapshot(
            stamp_s=stamp_s, reference=REFERENCES[self.params.reference], dropped_frames=self.dropped_frames
        )
        if dt > 0:
            F, Q = _transition(dt, self.params.accel_psd)
        best = None
        for t in self._tracks:
            x, P = t.kf.x, t.kf.P
            if dt > 0:
                x, P = F @ x, F @ P @ F.T + Q
            r, c = float(x[0, 0]), float(x[1, 0])
            if c > 0:
                tti = r / c
                J = np.array([1.0 / c, -r / (c * c)])
                tti_std = float(math.sqrt(max(J @ P @ J, 0.0)))
            else:
                tti, tti_std = _INF, _INF
            st = TrackState(
                id=t.id,
                confirmed=t.confirmed,
                range=r,
                range_std=float(math.sqrt(P[0, 0])),
                closing_speed=c,
                closing_speed_std=float(math.sqrt(P[1, 1])),
                time_to_impact=tti,
                time_to_impact_std=tti_std,
                bearing=float(t.bearing),
                size_class=int(t.size_class),
                occlusion_area=float(t.occlusion_area),
                height=t.height,
                first_seen=t.first_seen,
                age=stamp_s - t.first_seen,
                hits=t.hits,
                misses=t.misses,
            )
            snap.tracks.append(st)
            # a crest at or behind the bow (r <= 0, coasting on misses) has arrived: not the next impact
            if t.confirmed and c > 0 and r > 0 and (best is None or tti < best.time_to_impact):
                best = st
        if best is not None:
            snap.has_next_impact = True
            snap.next_impact_id = best.id
            snap.next_time_to_impact = best.time_to_impact
            snap.next_time_to_impact_std = best.time_to_impact_std
        return snap

    @property
    def n_tracks(self) -> int:
        """Number of live tracks (tentative + confirmed)."""
        return len(self._tracks)


class PredictionSchedule:
    """When to publish the tracks predicted between two frames, and to which stamp, so that a
    camera slower than ``min_rate_hz`` still gives tracks at that rate.

    Integer ns throughout (stamps near 1.7e18 ns: float seconds would round them).  Predicted
    stamps are the last frame's capture stamp plus whole periods (1 / min_rate_hz), each due as
    long after that frame's arrival on the caller's clock, so a prediction keeps the frame's
    latency.  A period is predicted only if it ends at least 5 % of the frame interval (median of
    the recent stamp differences) before the next frame is expected, or once that frame is half an
    interval overdue (dropped), so predicted stamps stay before the next frame's.  None past
    ``max_prediction_s``, none before two frames, none for a camera at min_rate_hz or faster;
    min_rate_hz 0 turns predictions off (docs/waves.md#predictions-between-frames)."""

    def __init__(self, min_rate_hz: float, max_prediction_s: float, history: int = 8):
        if not (
            math.isfinite(min_rate_hz) and min_rate_hz >= 0 and math.isfinite(max_prediction_s) and max_prediction_s > 0
        ):
            raise ValueError(
                f'prediction schedule: need min_rate_hz >= 0 and max_prediction_s > 0, got '
                f'{min_rate_hz}, {max_prediction_s}'
            )
        self.period_ns = round(1e9 / min_rate_hz) if min_rate_hz > 0 else 0
        self.max_prediction_ns = round(max_prediction_s * 1e9)
        self._intervals: deque[int] = deque(maxlen=history)
        self._frame: tuple[int, int] | None = None  # (arrival on the caller's clock, capture stamp), ns
        self._periods = 0  # periods predicted since that frame

    def frame(self, now_ns: int, stamp_ns: int) -> None:
        """A frame with capture stamp stamp_ns (ns) was tracked and published at now_ns."""
        if self._frame is not None and stamp_ns > self._frame[1]:
            self._intervals.append(stamp_ns - self._frame[1])
        self._frame = (int(now_ns), int(stamp_ns))
        self._periods = 0

    def frame_interval_ns(self) -> int | None:
        """Median of the recent frame intervals (ns), None before two frames."""
        if not self._intervals:
            return None
        s = sorted(self._intervals)
        return s[len(s) // 2]

    def due(self, now_ns: int) -> int | None:
        """The stamp (ns) to predict to and publish now, or None; a returned stamp counts as sent."""
        interval = self.frame_interval_ns()
        if not self.period_ns or self._frame is None or interval is None:
            return None
        arrived, stamp = self._frame
        offset = (self._periods + 1) * self.period_ns
        since = now_ns - arrived
        if offset > self.max_prediction_ns or since < offset:
            return None
        if offset > interval - interval // 20 and 2 * since < 3 * interval:
            return None  # the next frame is due before this stamp: wait for it
        self._periods += 1
        return stamp + offset
