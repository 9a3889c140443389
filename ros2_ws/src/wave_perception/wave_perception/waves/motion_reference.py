"""Which motion reference a frame's wave lines use: the detected horizon, the IMU, or neither.

Plain module behind the wave_lines node (no ROS). Stamps are ROS time in integer ns.

* ``horizon``: the valid horizon line whose stamp is nearest to the frame's, if within
  ``horizon_max_age_s``; the camera attitude is then exact from the line, so the boat's pitch
  and roll cancel.
* ``imu``: the IMU orientation nearest to the frame's capture time on the IMU clock (frame stamp
  + ``imu_time_offset_ns``), if within ``imu_max_gap_ns``, turned into the camera's attitude with
  the camera-IMU mounting (``attitude.camera_attitude_from_imu``) and then into the horizon line
  that attitude implies.
* ``auto``: the horizon if there is one, else the IMU, else ``none`` (the nominal attitude).
"""

from __future__ import annotations

import bisect
from collections import deque
from typing import Any

from wave_perception.geometry.attitude import camera_attitude_from_imu
from wave_perception.geometry.sea_plane import CameraModel, horizon_from_attitude

MODES = ('auto', 'horizon', 'imu', 'none')


class MotionReference:
    """Recent horizon lines and IMU orientations, and the choice between them per frame.

    mode: one of MODES; horizon_max_age_s: s; mount_roll, mount_pitch: rad, the camera body in
    the IMU body; imu_time_offset_ns: IMU clock minus camera clock; imu_max_gap_ns: the nearest
    IMU sample must be this close to the frame.
    """

    def __init__(
        self,
        mode: str = 'auto',
        horizon_max_age_s: float = 0.15,
        mount_roll: float = 0.0,
        mount_pitch: float = 0.0,
        imu_time_offset_ns: int = 0,
        imu_max_gap_ns: int = 50_000_000,
        horizons: int = 256,
        imu_samples: int = 2000,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f'reference must be one of {", ".join(MODES)}, got {mode!r}')
        if not horizon_max_age_s >= 0:
            raise ValueError(f'horizon_max_age must be >= 0 s, got {horizon_max_age_s!r}')
        self.mode = mode
        self.horizon_max_age_ns = int(horizon_max_age_s * 1e9)
        self.mount_roll, self.mount_pitch = float(mount_roll), float(mount_pitch)
        self.imu_time_offset_ns = int(imu_time_offset_ns)
        self.imu_max_gap_ns = int(imu_max_gap_ns)
        self._horizons: deque[tuple[int, float, float]] = deque(maxlen=horizons)
        self._newest_horizon_ns: int | None = None  # of any horizon message, valid or not
        self._imu_stamps: deque[int] = deque(maxlen=imu_samples)
        self._imu_quats: deque[tuple[float, float, float, float]] = deque(maxlen=imu_samples)

    def add_horizon(self, stamp_ns: int, slope: float, intercept: float, valid: bool = True) -> None:
        """A detected horizon v = slope u + intercept (px) of the frame captured at stamp_ns."""
        if self._newest_horizon_ns is None or stamp_ns > self._newest_horizon_ns:
            self._newest_horizon_ns = int(stamp_ns)
        if valid:
            self._horizons.append((int(stamp_ns), float(slope), float(intercept)))

    def horizon_pending(self, stamp_ns: int, publisher_seen: bool = False) -> bool:
        """True while the horizon of the frame at stamp_ns may still come: the mode uses the
        horizon, a horizon node is up (``publisher_seen``), and no horizon of this frame or a later
        one has arrived yet. (The buffers hold ``horizons`` lines and ``imu_samples`` orientations:
        enough for a frame that waited behind a replay's backlog.)"""
        if self.mode not in ('auto', 'horizon'):
            return False
        if not publisher_seen:
            return False
        return self._newest_horizon_ns is None or self._newest_horizon_ns < stamp_ns

    def add_imu(self, stamp_ns: int, quat_xyzw: tuple[float, float, float, float]) -> None:
        """An IMU orientation (ENU/FLU quaternion x, y, z, w) at stamp_ns on the IMU clock."""
        self._imu_stamps.append(int(stamp_ns))
        self._imu_quats.append(tuple(float(x) for x in quat_xyzw))

    def horizon_at(self, stamp_ns: int) -> tuple[float, float] | None:
        """(slope, intercept) of the fresh horizon nearest to stamp_ns, or None."""
        fresh = [h for h in self._horizons if abs(h[0] - stamp_ns) <= self.horizon_max_age_ns]
        if not fresh:
            return None
        best = min(fresh, key=lambda h: abs(h[0] - stamp_ns))
        return best[1], best[2]

    def imu_at(self, stamp_ns: int) -> tuple[float, float, float, float] | None:
        """The IMU orientation nearest to the frame's capture time (IMU clock), or None."""
        if not self._imu_stamps:
            return None
        t = stamp_ns + self.imu_time_offset_ns
        stamps = list(self._imu_stamps)
        i = bisect.bisect_left(stamps, t)
        best = min((j for j in (i - 1, i) if 0 <= j < len(stamps)), key=lambda j: abs(stamps[j] - t))
        return self._imu_quats[best] if abs(stamps[best] - t) <= self.imu_max_gap_ns else None

    def select(self, stamp_ns: int, camera: CameraModel) -> tuple[str, tuple[float, float] | None]:
        """(reference used: 'horizon' | 'imu' | 'none', horizon line (slope, intercept) or None)."""
        if self.mode in ('auto', 'horizon'):
            h = self.horizon_at(stamp_ns)
            if h is not None:
                return 'horizon', h
        if self.mode in ('auto', 'imu'):
            q = self.imu_at(stamp_ns)
            if q is not None:
                roll, pitch = camera_attitude_from_imu(q, self.mount_roll, self.mount_pitch)
                return 'imu', horizon_from_attitude(roll, pitch, camera)
        return 'none', None


class HorizonWait:
    """Frames held, in order, until their horizon has come (see MotionReference.horizon_pending).

    A frame goes on when its horizon (or a later one) has arrived, when no horizon node is up, when
    it has waited ``wait_s`` (wall clock), or when more than ``max_frames`` wait.  ``expect_first``
    makes frames wait for the first horizon before a horizon publisher is known (the start of a
    replay); it ends with the first horizon or the first wait that times out.
    """

    def __init__(self, motion: MotionReference, wait_s: float, max_frames: int, expect_first: bool = False):
        if not wait_s >= 0:
            raise ValueError(f'horizon_wait must be >= 0 s, got {wait_s}')
        self.motion = motion
        self.wait_s = float(wait_s)
        self.max_frames = int(max_frames)
        self.expect_first = bool(expect_first)
        self.gave_up_first = False  # set once, when a wait for the first horizon timed out
        self._frames: deque[tuple[float, int, Any]] = deque()

    def __len__(self) -> int:
        return len(self._frames)

    def add(self, stamp_ns: int, item: Any, now_s: float) -> None:
        """Hold the frame captured at stamp_ns (arrived at now_s, monotonic s)."""
        self._frames.append((now_s, int(stamp_ns), item))

    def horizon_arrived(self) -> None:
        """A horizon message came: from now on the discovered publisher decides."""
        self.expect_first = False

    def release(self, now_s: float, publisher_seen: bool) -> list:
        """The frames that may go on now, oldest first."""
        out = []
        expected = self.expect_first or publisher_seen
        while self._frames:
            arrived, stamp, item = self._frames[0]
            if self.motion.horizon_pending(stamp, expected):
                if now_s - arrived < self.wait_s and len(self._frames) <= self.max_frames:
                    break
                if self.expect_first:
                    self.expect_first = False
                    self.gave_up_first = True
                    expected = publisher_seen
            self._frames.popleft()
            out.append(item)
        return out
