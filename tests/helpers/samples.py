"""One filled-in message of every wave_stereo_msgs type, with distinct non-trivial values."""

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import Header

from wave_stereo_msgs.msg import (
    HorizonLine,
    MarkerArray,
    MarkerObservation,
    SeaState,
    TrackedWave,
    TrackedWaveArray,
    WaveLine,
    WaveLineArray,
)


def _header(frame: str) -> Header:
    return Header(stamp=Time(sec=1_700_000_123, nanosec=456_789_000), frame_id=frame)


def sample_messages() -> dict:
    line = WaveLine(
        u1=10.5,
        v1=200.25,
        u2=600.0,
        v2=190.0,
        rho=180.5,
        theta=1.55,
        range=12.5,
        range_std=0.75,
        bearing=-0.125,
        range_source=WaveLine.RANGE_FROM_HORIZON,
        occlusion_area=345.0,
        size_class=WaveLine.SIZE_LARGE,
        score=0.875,
        crest_height=0.1875,
    )
    track = TrackedWave(
        id=42,
        confirmed=True,
        range=8.25,
        range_std=0.5,
        closing_speed=1.5,
        closing_speed_std=0.125,
        time_to_impact=5.5,
        time_to_impact_std=0.625,
        bearing=0.0625,
        size_class=WaveLine.SIZE_MEDIUM,
        occlusion_area=120.0,
        height=0.25,
        first_seen=Time(sec=1_700_000_100, nanosec=5),
        age=23.5,
        hits=70,
        misses=1,
    )
    marker = MarkerObservation(
        name='M5',
        status=MarkerObservation.STATUS_INTERPOLATED,
        u_left=960.25,
        v_left=540.5,
        u_right=900.75,
        v_right=540.5,
        radius_px=6.5,
        position=Point(x=1.25, y=13.0, z=-0.0125),
        elevation=-0.0125,
        failures=3,
    )
    return {
        'WaveLine': line,
        'WaveLineArray': WaveLineArray(
            header=_header('stereo_left_optical'),
            source=WaveLineArray.SOURCE_CONFIDENCE,
            dominant_theta=1.5,
            horizon_used=True,
            camera_height=0.2,
            lines=[line, WaveLine(u1=1.0, theta=0.5)],
        ),
        'TrackedWave': track,
        'TrackedWaveArray': TrackedWaveArray(
            header=_header('base_link'),
            reference=TrackedWaveArray.REFERENCE_IMU,
            tracks=[track],
            has_next_impact=True,
            next_impact_id=42,
            next_time_to_impact=5.5,
            next_time_to_impact_std=0.625,
        ),
        'HorizonLine': HorizonLine(
            header=_header('stereo_left_optical'),
            valid=True,
            points_u=[0.0, 128.0, 256.0],
            points_v=[100.5, 101.0, 101.5],
            slope=0.00390625,
            intercept=100.5,
            roll=-0.00390625,
            pitch=0.05,
            confidence=0.9375,
        ),
        'MarkerObservation': marker,
        'MarkerArray': MarkerArray(header=_header('tank'), markers=[marker, MarkerObservation(name='M1')]),
        'SeaState': SeaState(
            header=_header('tank'),
            series_name='probe',
            n_samples=9000,
            sample_rate=30.0,
            duration=300.0,
            min=-0.08,
            max=0.09,
            std=0.025,
            skewness=0.125,
            kurtosis=3.25,
            n_waves=290,
            hmax=0.18,
            hmean=0.0625,
            hrms=0.07,
            h1_10=0.125,
            t1_10=1.0625,
            h1_3=0.1,
            t1_3=1.03125,
            tmean=0.875,
            hm0=0.1015625,
            tp=1.0,
            fp=1.0,
            tm01=0.9,
            tm02=0.85,
        ),
    }


def as_dict(msg) -> dict:
    """Field name -> plain value, recursively, for comparisons across readers."""
    out = {}
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if hasattr(value, 'get_fields_and_field_types'):
            out[name] = as_dict(value)
        elif isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
            out[name] = [
                as_dict(v) if hasattr(v, 'get_fields_and_field_types') else float(v) if isinstance(v, float) else v
                for v in value
            ]
        else:
            out[name] = value
    return out


def close(a, b, path='') -> None:
    """Assert two plain structures are equal (floats to float32 precision)."""
    if isinstance(a, dict):
        assert set(a) == set(b), f'{path}: fields {sorted(a)} != {sorted(b)}'
        for key in a:
            close(a[key], b[key], f'{path}.{key}')
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), f'{path}: length {len(a)} != {len(b)}'
        for i, (x, y) in enumerate(zip(a, b)):
            close(x, y, f'{path}[{i}]')
    elif isinstance(a, float) or isinstance(b, float):
        assert math.isclose(float(a), float(b), rel_tol=1e-6, abs_tol=1e-6), f'{path}: {a} != {b}'
    else:
        assert a == b, f'{path}: {a!r} != {b!r}'
