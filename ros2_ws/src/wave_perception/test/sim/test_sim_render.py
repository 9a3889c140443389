"""Renderer truth against exact geometry, and images that a stereo matcher can match."""

import math

import cv2
import numpy as np
import pytest

from wave_perception.sim.camera import StereoRig, attitude_matrix, horizon_line, project
from wave_perception.sim.render import RenderOptions, StereoRenderer
from wave_perception.sim.sea import SeaScenario, SeaSimulation
from wave_perception.sim.spectrum import WaveComponents
from wave_perception.sim.surface import SeaSurface


def _flat_depth(rig: StereoRig, C: np.ndarray, R_wc: np.ndarray) -> np.ndarray:
    """Exact depth (along the optical axis) of the plane z = 0 for every pixel, NaN above the horizon."""
    uu, vv = np.meshgrid(np.arange(rig.width, dtype=float), np.arange(rig.height, dtype=float))
    rays = np.stack([(uu - rig.K[0, 2]) / rig.focal_px, (vv - rig.K[1, 2]) / rig.focal_px, np.ones_like(uu)], -1)
    dz = rays @ R_wc[2]  # world z of each ray with optical z = 1
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(dz < -1e-9, -C[2] / dz, np.nan)


def _render_attitude(rig, surface, roll, pitch, yaw, t=0.0, heave=0.0):
    R_wb = attitude_matrix(roll, pitch, yaw)
    C_l, C_r, R_wc = rig.poses_world(np.array([0.0, 0.0, heave]), R_wb)
    ren = StereoRenderer(surface, rig, RenderOptions())
    return ren.render(t, C_l, C_r, R_wc, boat_yaw=yaw), C_l, R_wc


@pytest.mark.parametrize(
    'baseline,roll,pitch', [('horizontal', 0.0, 0.0), ('vertical', 0.0, 0.0), ('horizontal', 0.12, -0.04)]
)
def test_flat_sea_disparity_is_fB_over_Z(baseline, roll, pitch):
    rig = StereoRig(
        width=320,
        height=180,
        focal_px=220.0,
        baseline=baseline,
        baseline_m=0.12,
        camera_height=0.5,
        mount_pitch_rad=math.radians(10),
    )
    flat = SeaSurface(WaveComponents.single(0.0, 10.0))
    r, C_l, R_wc = _render_attitude(rig, flat, roll, pitch, 0.3)
    z_true = _flat_depth(rig, C_l, R_wc)
    slope, icpt = horizon_line(rig.K, R_wc)
    uu, vv = np.meshgrid(np.arange(rig.width), np.arange(rig.height))
    below = vv > slope * uu + icpt + 3.0  # at least 3 px below the horizon
    assert below.sum() > 0.5 * rig.width * rig.height
    assert np.isfinite(r.disparity[below]).mean() > 0.999
    ok = below & np.isfinite(r.disparity)
    expected = rig.focal_px * rig.baseline_m / z_true[ok]
    rel = np.abs(r.disparity[ok] - expected) / expected
    assert np.max(rel) < 0.01 and np.median(rel) < 0.001
    assert not r.occlusion.any()  # a flat sea hides nothing
    above = vv < slope * uu + icpt - 2.0
    assert np.all(np.isnan(r.disparity[above]))  # sky has no disparity


def _boundary_rows(gray: np.ndarray, drop: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
    """Per column, the sub-pixel sky/sea boundary: the sky is smooth, so walk down to the first
    sharp drop and measure how much of the transition rows the (darker) sea covers."""
    g = gray.astype(np.float64)
    cols = np.arange(gray.shape[1])
    rows = np.full(len(cols), np.nan)
    for u in cols:
        col = g[:, u]
        hits = np.nonzero(col[4:] < col[2:-2] - drop)[0]
        if len(hits) == 0:
            continue
        v0 = int(hits[0]) + 4
        if v0 + 8 >= len(col):
            continue
        sky = col[v0 - 3]
        sea = np.median(col[v0 + 2 : v0 + 8])
        if sky - sea < 2 * drop:
            continue
        a, b = v0 - 2, v0 + 1
        cover = np.clip((sky - col[a : b + 1]) / (sky - sea), 0.0, 1.0).sum()
        rows[u] = b + 0.5 - cover
    return cols.astype(float), rows


def test_rendered_horizon_matches_attitude():
    sc = SeaScenario(
        hs=0.3, tp=3.0, heading_deg=40.0, spreading_deg=30, camera_height=0.4, speed=1.0, width=640, height=360, seed=4
    )
    sim = SeaSimulation(sc)
    frame = sim.frame(3.0)
    assert abs(frame.roll) > 0.005 and abs(frame.pitch) > 0.005  # the boat really moves
    gray = cv2.cvtColor(frame.left, cv2.COLOR_RGB2GRAY)
    u, v = _boundary_rows(gray)
    good = np.isfinite(v)
    a, b = np.polyfit(u[good], v[good], 1)
    res = v[good] - (a * u[good] + b)
    keep = np.abs(res) < 3 * np.median(np.abs(res)) + 0.3
    a, b = np.polyfit(u[good][keep], v[good][keep], 1)
    slope, icpt = frame.horizon
    # the exact horizon from the attitude, found back in the picture
    assert a == pytest.approx(slope, abs=0.002)
    mid = sc.width / 2
    assert a * mid + b == pytest.approx(slope * mid + icpt, abs=0.5)
    # and it is the one the boat's attitude implies
    R_wc = attitude_matrix(frame.roll, frame.pitch, frame.yaw) @ sim.rig.R_base_optical
    assert horizon_line(sim.rig.K, R_wc) == pytest.approx(frame.horizon)


def test_same_seed_same_frames_other_seed_differs():
    kw = dict(hs=0.3, tp=3.0, width=160, height=90, duration=0.2, rate_hz=10)
    f1 = list(SeaSimulation(SeaScenario(seed=11, **kw)).frames())
    f2 = list(SeaSimulation(SeaScenario(seed=11, **kw)).frames())
    f3 = list(SeaSimulation(SeaScenario(seed=12, **kw)).frames())
    assert len(f1) == 2
    for a, b in zip(f1, f2):
        assert a.stamp_ns == b.stamp_ns
        assert np.array_equal(a.left, b.left) and np.array_equal(a.right, b.right)
        assert np.array_equal(a.truth_disparity, b.truth_disparity, equal_nan=True)
    assert not np.array_equal(f1[0].left, f3[0].left)
    assert f1[1].stamp_ns - f1[0].stamp_ns == 100_000_000


def test_truth_depth_lies_on_the_simulated_surface():
    sim = SeaSimulation(SeaScenario(hs=0.4, tp=3.0, camera_height=0.6, width=320, height=180, seed=2))
    fr = sim.frame(1.5)
    rig = fr.rig
    ok = np.isfinite(fr.truth_depth)
    ok[::2] = False  # subsample for speed
    vv, uu = np.nonzero(ok)
    z = fr.truth_depth[vv, uu].astype(float)
    rays = np.stack([(uu - rig.K[0, 2]) / rig.focal_px * z, (vv - rig.K[1, 2]) / rig.focal_px * z, z], -1)
    pw = fr.camera_left_world + rays @ fr.R_world_optical.T
    near = np.hypot(pw[:, 0] - fr.camera_left_world[0], pw[:, 1] - fr.camera_left_world[1]) < 30
    dz = pw[near, 2] - sim.surface.elevation(pw[near, 0], pw[near, 1], fr.t)
    assert np.median(np.abs(dz)) < 0.02 * sim.scenario.hs
    assert np.percentile(np.abs(dz), 95) < 0.1 * sim.scenario.hs


def test_both_cameras_see_the_same_texture_and_sgbm_matches_it():
    # camera 0.5 m above a 0.25 m sea: crests stay below the lens (see the renderer notes for 0.2 m)
    sim = SeaSimulation(SeaScenario(hs=0.25, tp=3.0, seed=5, camera_height=0.5))
    fr = sim.frame(2.0)
    L = cv2.cvtColor(fr.left, cv2.COLOR_RGB2GRAY)
    R = cv2.cvtColor(fr.right, cv2.COLOR_RGB2GRAY)
    H, W = L.shape
    uu, vv = np.meshgrid(np.arange(W, dtype=np.float32), np.arange(H, dtype=np.float32))
    d = np.nan_to_num(fr.truth_disparity)
    warped = cv2.remap(R.astype(np.float32), uu - d, vv, cv2.INTER_LINEAR)
    m = np.isfinite(fr.truth_disparity) & ~fr.truth_occlusion & ~fr.truth_out_of_frame

    def hp(x):
        return x.astype(np.float32) - cv2.GaussianBlur(x.astype(np.float32), (0, 0), 3)

    assert np.corrcoef(hp(L)[m], hp(warped)[m])[0, 1] > 0.88
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=64,
        blockSize=5,
        P1=200,
        P2=800,
        uniquenessRatio=5,
        speckleWindowSize=50,
        speckleRange=2,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    est = sgbm.compute(L, R).astype(np.float32) / 16.0
    sel = m & (fr.truth_disparity > 1) & (fr.truth_disparity < 60)
    valid = sel & (est >= 0)
    assert valid.sum() > 0.7 * sel.sum()
    assert np.median(np.abs(est[valid] - fr.truth_disparity[valid])) < 0.4


def test_crest_hides_far_water_from_the_lower_camera():
    # a steep long-crested wave coming at a low vertical rig
    rig = StereoRig(
        width=320,
        height=180,
        focal_px=220.0,
        baseline='vertical',
        baseline_m=0.12,
        camera_height=0.25,
        mount_pitch_rad=math.radians(6),
    )
    surf = SeaSurface(WaveComponents.single(0.15, 6.0, direction=math.pi, phase=0.0))
    r, C_l, R_wc = _render_attitude(rig, surf, 0.0, 0.0, 0.0)
    assert r.occlusion.sum() > 50
    ren_crests = [c for c in r.crests if c.range < 15]
    assert ren_crests and any(c.hides_from_other for c in ren_crests)
    for c in ren_crests:
        # the lower camera loses more water behind each crest than the upper one
        assert c.shadow_length_other >= c.shadow_length
    # occluded pixels are water just beyond a crest: their depth exceeds the nearest crest's range
    vv, uu = np.nonzero(r.occlusion)
    nearest = min(c.range for c in r.crests)
    assert np.median(r.depth[vv, uu]) > nearest
    # each occluded pixel has, a few rows below it in its column, nearer water (the crest)
    below = np.array([np.nanmin(r.depth[v + 1 : min(v + 8, rig.height), u]) for v, u in zip(vv, uu)])
    assert np.mean(below < r.depth[vv, uu] * 0.9) > 0.8


def test_a_crest_that_hides_nothing_is_drawn_on_its_ridge():
    # Hs 0.3 m sea under a camera 0.5 m up: the near crests hide no water; ripples on their back
    # faces hide some of their own. A crest's image line follows its own silhouette, never a
    # ripple metres behind it (that had put crest lines 20 px above their ridges).
    sc = SeaScenario(hs=0.3, tp=3.0, spreading_deg=10.0, camera_height=0.5, speed=1.0, duration=4.0, seed=21)
    f = SeaSimulation(sc).frame(3.0, 30)
    checked = 0
    for c in f.crests:
        if c.range > 10.0 or not c.shadow_length < 0.5:  # m: nothing hidden behind the ridge
            continue
        u, v, _ = project(f.rig.K, f.R_world_optical, f.camera_left_world, np.array([c.midpoint_world]))
        a, b = np.array([c.u1, c.v1]), np.array([c.u2, c.v2])
        t = (b - a) / np.linalg.norm(b - a)
        off = np.array([u[0], v[0]]) - a
        assert abs(off[0] * t[1] - off[1] * t[0]) <= 3.0, (c.range, c.u1, c.v1, c.u2, c.v2, u[0], v[0])
        checked += 1
    assert checked >= 8  # measured 12 pieces at 4.5-9.6 m


def test_invalid_render_geometry_raises():
    rig = StereoRig(mount_pitch_rad=math.radians(60))
    flat = SeaSurface(WaveComponents.single(0.0, 10.0))
    with pytest.raises(ValueError):
        _render_attitude(rig, flat, 0.0, 1.2, 0.0)
