"""Sea simulator: JONSWAP sea, boat response, stereo rig and renderer with per-pixel truth.

Plain modules (no rclpy). Typical use::

    sim = SeaSimulation(SeaScenario(hs=0.3, tp=4.0, baseline='vertical'))
    for frame in sim.frames():
        frame.left, frame.right          # uint8 RGB images (H, W, 3)
        frame.truth_disparity            # float32 px, NaN invalid
        frame.truth_waves                # centreline crests with arrival time at the bow
    imu = sim.imu_samples(0.0, 10.0, 100.0)

World frame: x, y horizontal, z up, z = 0 mean water; the boat starts at the origin heading
along +x (yaw 0). Boat, camera and image conventions: see camera.py and boat.py.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from wave_perception.sim.boat import BoatModel, BoatParams, BoatState
from wave_perception.sim.camera import StereoRig
from wave_perception.sim.render import CrestLine, RenderOptions, StereoRender, StereoRenderer
from wave_perception.sim.spectrum import jonswap_components, swell_components, wavenumber
from wave_perception.sim.surface import CentrelineCrests, SeaSurface, TruthWave

__all__ = ['SeaScenario', 'SeaSimulation', 'SimFrame', 'ImuSamples', 'BowSamples']


@dataclass(frozen=True)
class SeaScenario:
    """Everything that defines one simulated run. Units SI, angles in degrees where named *_deg.

    Directions are relative to the bow, positive to port, and name where the waves come FROM
    (0 = head seas, 90 = beam seas from port, 180 = following seas).
    """

    hs: float = 0.25  # m, JONSWAP significant wave height (>= 0)
    tp: float = 4.0  # s, JONSWAP peak period
    gamma: float = 3.3  # JONSWAP peak enhancement (>= 1)
    heading_deg: float = 0.0  # deg, direction the wind sea comes from, relative to the bow (> 0 to port)
    spreading_deg: float = 25.0  # deg, directional spread (circular std; 0 = long-crested)
    spreading_model: str = 'cos2s_half'  # 'cos2s_half' (cos^2s(dtheta/2)) or 'cos2s' (cos^2s(dtheta))
    depth: float = math.inf  # m, water depth (math.inf = deep)
    n_components: int = 96  # wave components of the wind sea
    swell_hs: float = 0.0  # m, significant height of an optional long-crested swell (0: none)
    swell_tp: float = 10.0  # s, swell peak period
    swell_heading_deg: float = 0.0  # deg, direction the swell comes from, relative to the bow
    camera_height: float = 0.2  # m, rig centre above mean water
    baseline: str = 'horizontal'  # 'horizontal' | 'vertical'
    baseline_length: float = 0.12  # m, stereo baseline
    width: int = 640  # px, image width
    height: int = 360  # px, image height
    focal_px: float | None = None  # px (None: from hfov_deg)
    hfov_deg: float = 72.0  # deg, horizontal field of view, used when focal_px is None
    mount_pitch_deg: float = 8.0  # deg, optical axis below the deck plane (> 0 looks down)
    rate_hz: float = 10.0  # Hz, frame rate
    speed: float = 0.0  # m/s, boat speed
    duration: float = 10.0  # s, length of the run
    t0: float = 0.0  # s, simulation time of the first frame
    seed: int = 0  # random seed of the sea (phases, frequencies, directions)
    boat_length: float = 1.0  # m, hull footprint length (boat.py)
    boat_beam: float = 0.3  # m, hull footprint beam
    boat_time_constant: float = 0.3  # s, low-pass time constant of the boat response
    crest_threshold: float | None = None  # m, crest elevation of a truth wave on the centreline (None: 0.3 hs)
    crest_min_height: float | None = None  # m, smallest trough-to-crest height of an image crest (None: 0.1 hs)
    start_stamp_ns: int = 1_767_225_600_000_000_000  # ns, ROS time of t = 0
    render: RenderOptions = field(default_factory=RenderOptions)  # renderer settings

    def __post_init__(self) -> None:
        def bad(msg: str) -> None:
            raise ValueError(f'invalid scenario: {msg}')

        for name in (
            'hs',
            'tp',
            'gamma',
            'camera_height',
            'baseline_length',
            'rate_hz',
            'duration',
            'speed',
            'mount_pitch_deg',
            'heading_deg',
            'spreading_deg',
            'swell_hs',
            'swell_tp',
            'hfov_deg',
            'boat_length',
            'boat_beam',
            'boat_time_constant',
            't0',
        ):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                bad(f'{name} must be a finite number, got {v!r}')
        if self.hs < 0:
            bad(f'hs must be >= 0 m, got {self.hs}')
        if self.tp <= 0:
            bad(f'tp must be > 0 s, got {self.tp}')
        if self.gamma < 1:
            bad(f'gamma must be >= 1, got {self.gamma}')
        if not (0 <= self.spreading_deg < 80):
            bad(f'spreading_deg must be in [0, 80), got {self.spreading_deg}')
        if self.spreading_model not in ('cos2s_half', 'cos2s'):
            bad(f"spreading_model must be 'cos2s_half' or 'cos2s', got {self.spreading_model!r}")
        if not (self.depth > 0):
            bad(f'depth must be > 0 m, got {self.depth}')
        if self.n_components < 1:
            bad(f'n_components must be >= 1, got {self.n_components}')
        if self.baseline not in ('horizontal', 'vertical'):
            bad(f"baseline must be 'horizontal' or 'vertical', got {self.baseline!r}")
        if self.baseline_length <= 0:
            bad(f'baseline_length must be > 0 m, got {self.baseline_length}')
        if self.width < 64 or self.height < 48:
            bad(f'resolution {self.width}x{self.height} is too small (need at least 64x48)')
        if self.width > 4096 or self.height > 4096:
            bad(f'resolution {self.width}x{self.height} is too large (at most 4096 px a side)')
        if self.focal_px is not None and not (self.focal_px > 0):
            bad(f'focal_px must be > 0 px, got {self.focal_px}')
        if not (10 <= self.hfov_deg <= 150):
            bad(f'hfov_deg must be in [10, 150], got {self.hfov_deg}')
        if not (-30 <= self.mount_pitch_deg <= 60):
            bad(f'mount_pitch_deg must be in [-30, 60] deg, got {self.mount_pitch_deg}')
        if self.camera_height <= 0:
            bad(f'camera under water: camera_height must be > 0 m, got {self.camera_height}')
        if self.rate_hz <= 0 or self.duration <= 0:
            bad(f'rate_hz and duration must be > 0, got {self.rate_hz}, {self.duration}')
        if self.speed < 0:
            bad(f'speed must be >= 0 m/s, got {self.speed}')
        if self.swell_hs < 0 or self.swell_tp <= 0:
            bad(f'swell_hs must be >= 0 m and swell_tp > 0 s, got {self.swell_hs}, {self.swell_tp}')
        rig = self.rig()
        low = rig.lowest_camera_height()
        if low <= 0:
            bad(
                f'camera under water: the lower camera of the {self.baseline} rig is {low:.3f} m above the '
                f'mean water (camera_height {self.camera_height} m, baseline {self.baseline_length} m)'
            )
        lp = 2 * math.pi / float(wavenumber(2 * math.pi / self.tp, self.depth))
        if self.hs / lp > 1.0 / 7.0:
            bad(f'hs / peak wavelength = {self.hs / lp:.3f} > 1/7: such a sea would be breaking everywhere')
        if math.isfinite(self.depth) and self.hs > 0.78 * self.depth:
            bad(f'hs {self.hs} m > 0.78 x depth {self.depth} m: depth-limited breaking')
        if self.crest_threshold is not None and self.crest_threshold <= 0:
            bad(f'crest_threshold must be > 0 m, got {self.crest_threshold}')
        if self.crest_min_height is not None and self.crest_min_height <= 0:
            bad(f'crest_min_height must be > 0 m, got {self.crest_min_height}')

    @property
    def focal(self) -> float:
        """Focal length in px (given, or from hfov_deg)."""
        if self.focal_px is not None:
            return float(self.focal_px)
        return self.width / 2.0 / math.tan(math.radians(self.hfov_deg) / 2.0)

    def rig(self) -> StereoRig:
        """The StereoRig of this scenario (rig centre at the bow)."""
        return StereoRig(
            width=self.width,
            height=self.height,
            focal_px=self.focal,
            baseline_m=self.baseline_length,
            baseline=self.baseline,
            mount_pitch_rad=math.radians(self.mount_pitch_deg),
            camera_height=self.camera_height,
            mount_x=self.boat_length / 2.0,
        )

    @property
    def n_frames(self) -> int:
        return max(1, int(math.floor(self.duration * self.rate_hz + 1e-9)))


@dataclass
class SimFrame:
    """One simulated stereo frame with its truth.

    stamp_ns: ROS time (ns) the light hit both sensors; t: simulation time (s).
    left, right: uint8 RGB (H, W, 3) of the primary (left / upper) and second camera.
    rig: StereoRig (K, P_left, P_right, camera_info()). truth_*: see render.py.
    roll, pitch, yaw: boat attitude (rad, REP-103 base_link in world); camera_rpy: the same for
    the optical frame is not Euler-friendly, so R_world_optical is given instead.
    horizon: (slope, intercept), exact horizon v = slope u + intercept in the left image.
    heave: m, base_link origin height; surface_elevation: m, eta under base_link origin.
    """

    index: int
    t: float
    stamp_ns: int
    left: np.ndarray
    right: np.ndarray
    rig: StereoRig
    truth_disparity: np.ndarray
    truth_depth: np.ndarray
    truth_depth_right: np.ndarray
    truth_occlusion: np.ndarray
    truth_out_of_frame: np.ndarray
    truth_water: np.ndarray
    crests: list[CrestLine]
    truth_waves: list[TruthWave]
    roll: float
    pitch: float
    yaw: float
    horizon: tuple[float, float]
    heave: float
    surface_elevation: float
    camera_left_world: np.ndarray
    camera_right_world: np.ndarray
    R_world_optical: np.ndarray
    boat_xy: tuple[float, float]


@dataclass
class ImuSamples:
    """True boat motion at IMU sample times (arrays of length N).

    stamp_ns: ROS time; t: s; roll, pitch, yaw: rad (REP-103, base_link in world);
    angular_velocity: (N, 3) rad/s in base_link (FLU); linear_acceleration: (N, 3) m/s^2,
    specific force in base_link (what an ideal accelerometer at base_link measures, +g up at
    rest, as sensor_msgs/Imu carries it); heave, heave_rate, heave_acc: m, m/s, m/s^2.
    """

    stamp_ns: np.ndarray
    t: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray
    heave: np.ndarray
    heave_rate: np.ndarray
    heave_acc: np.ndarray


@dataclass
class BowSamples:
    """The sea at the bow from its physics (arrays of length N), independent of any crest bookkeeping.

    stamp_ns: ROS time; t: s; x, y: m, the bow (centreline at the bow, rest waterline) in the world;
    elevation: m, sea surface under the bow above mean water; heave: m, base_link; speed: m/s.
    """

    stamp_ns: np.ndarray
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    elevation: np.ndarray
    heave: np.ndarray
    speed: float


class SeaSimulation:
    """Builds the sea, the boat and the renderer of a SeaScenario and yields SimFrames."""

    def __init__(self, scenario: SeaScenario) -> None:
        self.scenario = sc = scenario
        self.rng = np.random.default_rng(sc.seed)
        heading_world = 0.0  # the boat heads along +x
        wave_dir = math.pi + math.radians(sc.heading_deg)  # waves travel TO this direction
        comps = jonswap_components(
            sc.hs,
            sc.tp,
            gamma=sc.gamma,
            mean_dir=wave_dir,
            spread_deg=sc.spreading_deg,
            depth=sc.depth,
            n=sc.n_components,
            rng=self.rng,
            model=sc.spreading_model,
        )
        if sc.swell_hs > 0:
            comps = comps.concat(
                swell_components(
                    sc.swell_hs,
                    sc.swell_tp,
                    direction=math.pi + math.radians(sc.swell_heading_deg),
                    depth=sc.depth,
                    rng=self.rng,
                )
            )
        self.components = comps
        self.surface = SeaSurface(comps, depth=sc.depth)
        self.boat = BoatModel(
            self.surface,
            BoatParams(
                length=sc.boat_length,
                beam=sc.boat_beam,
                time_constant=sc.boat_time_constant,
                speed=sc.speed,
                heading=heading_world,
            ),
        )
        self.rig = sc.rig()
        self.renderer = StereoRenderer(self.surface, self.rig, sc.render, texture_yaw=heading_world)
        lp = 2 * math.pi / float(wavenumber(2 * math.pi / sc.tp, sc.depth))
        thr = sc.crest_threshold if sc.crest_threshold is not None else max(0.3 * sc.hs, 1e-4)
        self.renderer.crest_min_height = sc.crest_min_height
        self.centreline = CentrelineCrests(
            self.surface,
            (sc.boat_length / 2.0, 0.0),
            heading_world,
            sc.speed,
            threshold=thr,
            look_ahead=min(self.renderer.max_range, 60.0),
            dx=min(lp / 40.0, 0.25),
            dt=min(0.05, 1.0 / sc.rate_hz),
            smooth_length=lp / 10.0,
            max_wave_speed=1.2 * float(np.max(comps.omega / np.maximum(comps.k, 1e-9))) if len(comps) else 1.0,
        )

    def frame_times(self) -> np.ndarray:
        """Simulation times (s) of all frames."""
        sc = self.scenario
        return sc.t0 + np.arange(sc.n_frames) / sc.rate_hz

    def frames(self) -> Iterator[SimFrame]:
        """Yield every frame of the scenario in time order."""
        for i, t in enumerate(self.frame_times()):
            yield self.frame(float(t), i)

    def frame(self, t: float, index: int = 0) -> SimFrame:
        """Render the frame at simulation time t (s)."""
        pos, R_wb, st = self.boat.pose(t)
        C_l, C_r, R_wc = self.rig.poses_world(pos, R_wb)
        r: StereoRender = self.renderer.render(t, C_l, C_r, R_wc, boat_yaw=float(st.yaw))
        waves = self.centreline.waves_at(t) if self.scenario.hs > 0 else []
        self._link_waves(r.crests, waves, pos, float(st.yaw))
        eta_b = float(self.surface.elevation(pos[0], pos[1], t))
        return SimFrame(
            index=index,
            t=t,
            stamp_ns=self.stamp_ns(t),
            left=r.left,
            right=r.right,
            rig=self.rig,
            truth_disparity=r.disparity,
            truth_depth=r.depth,
            truth_depth_right=r.depth_right,
            truth_occlusion=r.occlusion,
            truth_out_of_frame=r.out_of_frame,
            truth_water=r.water,
            crests=r.crests,
            truth_waves=waves,
            roll=float(st.roll),
            pitch=float(st.pitch),
            yaw=float(st.yaw),
            horizon=r.horizon,
            heave=float(st.heave),
            surface_elevation=eta_b,
            camera_left_world=C_l,
            camera_right_world=C_r,
            R_world_optical=R_wc,
            boat_xy=(float(pos[0]), float(pos[1])),
        )

    def _link_waves(self, crests: list[CrestLine], waves: list[TruthWave], pos: np.ndarray, yaw: float) -> None:
        """Give each crest line that crosses the centreline the id of the truth wave at that range."""
        if not waves:
            return
        sc = self.scenario
        lp = 2 * math.pi / float(wavenumber(2 * math.pi / sc.tp, sc.depth))
        bow = pos[:2] + np.array([math.cos(yaw), math.sin(yaw)]) * sc.boat_length / 2.0
        hd = np.array([math.cos(yaw), math.sin(yaw)])
        for c in crests:
            mx, my, _ = c.midpoint_world
            rel = np.array([mx, my]) - bow
            along = float(rel @ hd)
            best = min(waves, key=lambda w: abs(w.range - along))
            if (
                abs(best.range - along) < 0.25 * lp
                and abs(float(rel @ np.array([-hd[1], hd[0]]))) < 0.5 * c.length + 0.5
            ):
                c.wave_id = best.id

    def stamp_ns(self, t: float) -> int:
        """ROS time (ns) of simulation time t (s)."""
        return int(self.scenario.start_stamp_ns + round(t * 1e9))

    def bow_samples(self, t0: float, t1: float, rate_hz: float) -> BowSamples:
        """The surface elevation under the bow at rate_hz over [t0, t1) (s): what an impact is judged by."""
        if not (rate_hz > 0) or not (t1 > t0):
            raise ValueError(f'bow_samples needs rate_hz > 0 and t1 > t0, got {rate_hz}, [{t0}, {t1})')
        t = t0 + np.arange(int(math.ceil((t1 - t0) * rate_hz - 1e-9))) / rate_hz
        s: BoatState = self.boat.state(t)
        half = self.scenario.boat_length / 2.0
        x, y = s.x + half * np.cos(s.yaw), s.y + half * np.sin(s.yaw)
        eta = np.asarray(self.surface.elevation(x, y, t), float)
        stamps = np.array([self.stamp_ns(float(v)) for v in t], dtype=np.int64)
        return BowSamples(stamps, t, x, y, eta, np.asarray(s.heave, float), float(self.scenario.speed))

    def imu_samples(self, t0: float, t1: float, rate_hz: float) -> ImuSamples:
        """True attitude, body rates and specific force at rate_hz over [t0, t1) (s)."""
        if not (rate_hz > 0) or not (t1 > t0):
            raise ValueError(f'imu_samples needs rate_hz > 0 and t1 > t0, got {rate_hz}, [{t0}, {t1})')
        n = int(math.ceil((t1 - t0) * rate_hz - 1e-9))
        t = t0 + np.arange(n) / rate_hz
        s: BoatState = self.boat.state(t)
        stamps = np.array([self.stamp_ns(float(x)) for x in t], dtype=np.int64)
        return ImuSamples(
            stamps, t, s.roll, s.pitch, s.yaw, s.angular_velocity, s.specific_force, s.heave, s.heave_rate, s.heave_acc
        )
