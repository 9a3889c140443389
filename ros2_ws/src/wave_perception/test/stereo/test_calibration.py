"""Tests of wave_perception.stereo.calibration against simulated scenes with known intrinsics and extrinsics."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from wave_perception.stereo import calibration as cal
from wave_perception.stereo import cli

# ------------------------------------------------------------------ synthetic stereo rig looking at a board
W, H = 640, 480
K_L = np.array([[600.0, 0, 322.0], [0, 598.0, 241.0], [0, 0, 1]])
K_R = np.array([[604.0, 0, 317.0], [0, 603.0, 238.0], [0, 0, 1]])
D_L = np.array([-0.10, 0.03, 0.0008, -0.0005, 0.0])
D_R = np.array([-0.08, 0.02, -0.0006, 0.0004, 0.0])
BASELINE = 0.12
R_LR = cv2.Rodrigues(np.array([0.012, -0.02, 0.006]))[0]  # left -> right camera rotation (~1.4 deg)
T_LR = -R_LR @ np.array([BASELINE, 0.0, 0.0])  # right camera centre at +B along left x
PX_SQ = 48  # texture px per square
SUPER = 2  # supersampling per axis (anti-aliasing)


def _ray_grid(K: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Normalised undistorted rays (H*S, W*S, 2) of sub-pixel samples (pixel centres at integer coords)."""
    off = (np.arange(SUPER) + 0.5) / SUPER - 0.5
    u = (np.arange(W)[:, None] + off[None, :]).ravel()
    v = (np.arange(H)[:, None] + off[None, :]).ravel()
    uu, vv = np.meshgrid(u, v)
    pts = np.stack([uu.ravel(), vv.ravel()], 1).reshape(-1, 1, 2)
    und = cv2.undistortPoints(pts, K, D, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10))
    return und.reshape(H * SUPER, W * SUPER, 2)


RAYS = {}


def _rays(which: str) -> np.ndarray:
    if which not in RAYS:
        RAYS[which] = _ray_grid(K_L, D_L) if which == 'left' else _ray_grid(K_R, D_R)
    return RAYS[which]


def _texture(board: cal.BoardSpec) -> np.ndarray:
    """Board texture with a one-square white margin; texture px = PX_SQ*(1 + x/square) - 0.5."""
    size = (board.cols * PX_SQ + 2 * PX_SQ, board.rows * PX_SQ + 2 * PX_SQ)
    if board.kind == 'charuco':
        return board.charuco_board().generateImage(size, marginSize=PX_SQ)
    img = np.full((size[1], size[0]), 255, np.uint8)
    for j in range(board.rows):
        for i in range(board.cols):
            if (i + j) % 2 == 0:
                img[PX_SQ * (j + 1) : PX_SQ * (j + 2), PX_SQ * (i + 1) : PX_SQ * (i + 2)] = 0
    return img


def _render(tex: np.ndarray, board: cal.BoardSpec, Rb: np.ndarray, tb: np.ndarray, which: str) -> np.ndarray:
    """Grey image of the board plane (X_cam = Rb X_board + tb) seen by camera ``which``, on a textured wall."""
    r = _rays(which)
    n = Rb[:, 2]
    denom = r[..., 0] * n[0] + r[..., 1] * n[1] + n[2]
    lam = (n @ tb) / denom
    Xc = np.stack([r[..., 0] * lam, r[..., 1] * lam, lam], -1) - tb
    Xb = Xc @ Rb  # R^T (X - t) row-wise
    mx = (PX_SQ * (1 + Xb[..., 0] / board.square) - 0.5).astype(np.float32)
    my = (PX_SQ * (1 + Xb[..., 1] / board.square) - 0.5).astype(np.float32)
    # background: a smooth grey ramp, so that blur and the board are the only strong edges
    yy, xx = np.mgrid[0 : H * SUPER, 0 : W * SUPER]
    bg = (110 + 30 * np.sin(xx / 90.0) * np.cos(yy / 70.0)).astype(np.float32)
    out = cv2.remap(tex.astype(np.float32), mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=-1)
    out = np.where((out < 0) | (lam[..., None][..., 0] <= 0), bg, 40 + out * (180 / 255.0))
    small = cv2.resize(out, (W, H), interpolation=cv2.INTER_AREA)
    return np.clip(cv2.GaussianBlur(small, (0, 0), 0.6) + 0.5, 0, 255).astype(np.uint8)


def _poses(n: int, rng: np.random.Generator, board: cal.BoardSpec) -> list[tuple[np.ndarray, np.ndarray]]:
    """Board poses in the left camera frame, centred between the cameras, tilted up to ~35 deg."""
    bw, bh = board.cols * board.square, board.rows * board.square
    out = []
    for _ in range(n):
        ang = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-0.3, 0.3)])
        Rb = cv2.Rodrigues(ang)[0]
        z = rng.uniform(0.55, 0.8)
        centre = np.array([BASELINE / 2 + rng.uniform(-0.06, 0.06), rng.uniform(-0.05, 0.05), z])
        tb = centre - Rb @ np.array([bw / 2, bh / 2, 0.0])
        out.append((Rb, tb))
    return out


SCENES = {}


def _scene(board: cal.BoardSpec, n: int = 12, seed: int = 1) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """n named (left, right) views of the board (cached: several tests share the renders)."""
    key = (board.kind, n, seed)
    if key not in SCENES:
        SCENES[key] = _render_scene(board, n, seed)
    return SCENES[key]


def _render_scene(board: cal.BoardSpec, n: int, seed: int) -> list[tuple[str, np.ndarray, np.ndarray]]:
    tex = _texture(board)
    rng = np.random.default_rng(seed)
    views = []
    for k, (Rb, tb) in enumerate(_poses(n, rng, board)):
        left = _render(tex, board, Rb, tb, 'left')
        right = _render(tex, board, R_LR @ Rb, R_LR @ tb + T_LR, 'right')
        views.append((f'{k:02d}', left, right))
    return views


def _bad_views(views):
    """A blurred copy of a good view and a view of the wall without a board."""
    _, l0, r0 = views[0]
    blurred = ('blur', cv2.GaussianBlur(l0, (0, 0), 6), cv2.GaussianBlur(r0, (0, 0), 6))
    rng = np.random.default_rng(5)
    noise = (rng.random((H // 8, W // 8)) * 255).astype(np.uint8)
    wall = cv2.resize(noise, (W, H), interpolation=cv2.INTER_NEAREST)  # sharp, but no board
    return [blurred, ('noboard', wall, wall.copy())]


def _check_stereo(res: cal.StereoCalibrationResult) -> tuple[float, float]:
    b_err = abs(res.baseline_m - BASELINE) / BASELINE
    r_err = cal.rotation_angle_deg(res.R @ R_LR.T)
    return b_err, r_err


@pytest.mark.parametrize('kind', ['chessboard', 'charuco'])
def test_stereo_board_recovers_extrinsics(kind):
    board = cal.BoardSpec(kind=kind, cols=9, rows=7, square=0.03, marker=0.022 if kind == 'charuco' else None)
    views = _scene(board, n=12, seed=1 if kind == 'chessboard' else 2)
    bad = _bad_views(views)
    res = cal.calibrate_stereo_board(views[:6] + bad + views[6:], board)
    b_err, r_err = _check_stereo(res)
    assert b_err < 0.01, f'baseline error {100 * b_err:.2f} %'
    assert r_err < 0.1, f'rotation error {r_err:.3f} deg'
    assert res.rms_px < 0.5
    skipped = {v.name: v.reason for v in res.views if not v.used}
    assert set(skipped) == {'blur', 'noboard'}
    assert skipped['blur'].startswith('blurred')
    assert skipped['noboard'].startswith('board not found')
    used = [v for v in res.views if v.used]
    assert len(used) == 12 and all(0 < v.rms_left_px < 1.0 and 0 < v.rms_right_px < 1.0 for v in used)
    # intrinsics close to truth, and the rectified projection encodes the baseline: P_right[0,3] = -fx*B
    assert np.allclose(res.left.K, K_L, rtol=0.01, atol=2.0)
    assert np.allclose(res.right.K, K_R, rtol=0.01, atol=2.0)
    assert res.right.P[0, 3] == pytest.approx(-res.right.P[0, 0] * res.baseline_m, rel=1e-9)
    assert res.left.P[0, 3] == 0.0


def test_stereo_cli_writes_yaml_and_json(tmp_path):
    board = cal.BoardSpec(kind='chessboard', cols=9, rows=7, square=0.03)
    chess = _scene(board, n=12, seed=1)
    views = chess[:8] + _bad_views(chess)
    img = tmp_path / 'img'
    (img / 'left').mkdir(parents=True)
    (img / 'right').mkdir()
    for name, l, r in views:
        cv2.imwrite(str(img / 'left' / f'{name}.png'), l)
        cv2.imwrite(str(img / 'right' / f'{name}.png'), r)
    out = tmp_path / 'out'
    js = tmp_path / 'stereo.json'
    rc = cli.stereo_main(
        [
            '--images',
            str(img),
            '--board',
            'chessboard',
            '--cols',
            '9',
            '--rows',
            '7',
            '--square',
            '0.03',
            '--out',
            str(out),
            '--json',
            str(js),
        ]
    )
    assert rc == 0
    left, right = cal.read_camera_yaml(str(out / 'left.yaml')), cal.read_camera_yaml(str(out / 'right.yaml'))
    assert (left.width, left.height) == (W, H)
    assert -right.P[0, 3] / right.P[0, 0] == pytest.approx(BASELINE, rel=0.01)
    doc = json.loads(js.read_text())
    assert sorted(v['name'] for v in doc['views'] if not v['used']) == ['blur', 'noboard']
    assert doc['baseline_m'] == pytest.approx(BASELINE, rel=0.01)


def test_find_image_pairs_conventions(tmp_path):
    img = np.zeros((4, 4), np.uint8)
    flat = tmp_path / 'flat'
    flat.mkdir()
    for n in ('b', 'a'):
        cv2.imwrite(str(flat / f'left_{n}.png'), img)
        cv2.imwrite(str(flat / f'right_{n}.png'), img)
    (flat / 'notes.txt').write_text('x')
    got = cal.find_image_pairs(str(flat))
    assert [g[0] for g in got] == ['a', 'b'] and got[0][1].endswith('left_a.png') and got[0][2].endswith('right_a.png')
    cv2.imwrite(str(flat / 'left_c.png'), img)
    with pytest.raises(ValueError, match='without a partner: c'):
        cal.find_image_pairs(str(flat))
    with pytest.raises(ValueError, match='no left_'):
        cal.find_image_pairs(str(tmp_path / 'empty') if (tmp_path / 'empty').mkdir() is None else '')


# ------------------------------------------------------------------ camera_info files
def test_yaml_round_trip_and_opencv_intrinsics(tmp_path):
    c = cal.CameraCalibration(W, H, K_L, D_L, np.eye(3), None, camera_name='left')
    p = tmp_path / 'left.yaml'
    cal.write_camera_yaml(str(p), c)
    back = cal.read_camera_yaml(str(p))
    assert np.allclose(back.K, K_L) and np.allclose(back.D, D_L) and back.camera_name == 'left'
    assert np.allclose(back.P[:, :3], K_L) and back.distortion_model == 'plumb_bob'
    assert back.camera_info()['k'] == pytest.approx(K_L.ravel().tolist())
    for ext in ('xml', 'yml'):
        f = tmp_path / f'ocv.{ext}'
        fs = cv2.FileStorage(str(f), cv2.FILE_STORAGE_WRITE)
        fs.write('image_width', W)
        fs.write('image_height', H)
        fs.write('camera_matrix', K_R)
        fs.write('distortion_coefficients', D_R.reshape(1, -1))
        fs.release()
        got = cal.read_intrinsics(str(f))
        assert np.allclose(got.K, K_R) and np.allclose(got.D, D_R) and (got.width, got.height) == (W, H)
    assert np.allclose(cal.read_intrinsics(str(p)).K, K_L)


@pytest.mark.parametrize(
    'text, msg',
    [
        ('image_width: 640\nimage_height: [1\n', 'not valid YAML'),
        ('hello: 1\n', 'no camera_matrix'),
        ('image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1, 2, 3]}\n', '3x3'),
    ],
)
def test_bad_intrinsics_raise(tmp_path, text, msg):
    p = tmp_path / 'bad.yaml'
    p.write_text(text)
    with pytest.raises(ValueError, match=msg):
        cal.read_intrinsics(str(p))
    x = tmp_path / 'bad.xml'
    x.write_text('<?xml version="1.0"?>\n<opencv_storage><nothing>1</nothing></opencv_storage>\n')
    with pytest.raises(ValueError, match='no 3x3 camera matrix'):
        cal.read_intrinsics(str(x))
    x.write_text('<opencv_storage><camera_matrix')
    with pytest.raises(ValueError, match='nor an OpenCV FileStorage'):
        cal.read_intrinsics(str(x))
    with pytest.raises(ValueError, match='does not exist'):
        cal.read_intrinsics(str(tmp_path / 'missing.yaml'))


def test_stereo_bad_input():
    board = cal.BoardSpec(kind='chessboard', cols=9, rows=7, square=0.03)
    views = _scene(board, n=12, seed=1)[:2]
    small = cv2.resize(views[1][2], (320, 240))
    with pytest.raises(ValueError, match='same size'):
        cal.calibrate_stereo_board([views[0], (views[1][0], views[1][1], small)], board)
    wall = _bad_views(views)[1]
    with pytest.raises(ValueError, match='not found in any'):
        cal.calibrate_stereo_board([wall, wall], board)
    with pytest.raises(ValueError, match='board must be'):
        cal.BoardSpec(kind='circles')


# ------------------------------------------------------------------ feature self-calibration on the sea
def _sea_pairs(n: int = 2):
    from wave_perception.sim.sea import SeaScenario, SeaSimulation

    sc = SeaScenario(hs=0.3, tp=4.0, camera_height=1.5, baseline_length=0.3, mount_pitch_deg=12.0, seed=3, duration=5.0)
    sim = SeaSimulation(sc)
    frames = [sim.frame(0.5 + 1.7 * k, k) for k in range(n)]
    return frames, sim.rig.K.copy(), sc


R_SEA = cv2.Rodrigues(np.radians([1.5, -1.2, 1.0]))[0]  # right camera rotated about its optical centre


def _rotate_right(img: np.ndarray, K: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Right image of a camera rotated by R (X' = R X) about its centre: pixels move by H = K R K^-1."""
    Hm = K @ R @ np.linalg.inv(K)
    return cv2.warpPerspective(
        img, Hm, (img.shape[1], img.shape[0]), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
    )


@pytest.fixture(scope='module')
def sea():
    frames, K, sc = _sea_pairs(2)
    pairs = [(f.left, _rotate_right(f.right, K, R_SEA)) for f in frames]
    return frames, K, sc, pairs


def test_features_recover_rotation(sea):
    frames, K, sc, pairs = sea
    c = cal.CameraCalibration(sc.width, sc.height, K, np.zeros(5))
    res = cal.calibrate_from_features(pairs, c, c, sc.baseline_length)
    t_true = R_SEA @ np.array([-sc.baseline_length, 0, 0])
    r_err = cal.rotation_angle_deg(res.R @ R_SEA.T)
    t_err = math.degrees(
        math.acos(np.clip(np.dot(res.t, t_true) / (np.linalg.norm(res.t) * sc.baseline_length), -1, 1))
    )
    stages = res.matches_per_stage
    print(
        'features:',
        dict(stages),
        f'rot err {r_err:.3f} deg, t dir err {t_err:.2f} deg, median |dy| {res.median_abs_dy_px:.3f} px',
    )
    assert list(stages) == ['matched', 'below_horizon', 'extreme_angle', 'linearity', 'subpixel', 'essential_inliers']
    counts = list(stages.values())
    assert all(a >= b for a, b in zip(counts, counts[1:])) and counts[-1] >= 100
    assert r_err < 0.3, f'rotation error {r_err:.3f} deg'
    assert np.linalg.norm(res.t) == pytest.approx(sc.baseline_length)
    assert res.median_abs_dy_px < 0.5
    assert res.right.P[0, 3] == pytest.approx(-res.right.P[0, 0] * sc.baseline_length, rel=1e-6)
    # rectify the images themselves with the result and match afresh: rows must agree
    l, r = pairs[1]
    size = (sc.width, sc.height)
    ml = cv2.initUndistortRectifyMap(res.left.K, res.left.D, res.left.R, res.left.P, size, cv2.CV_32FC1)
    mr = cv2.initUndistortRectifyMap(res.right.K, res.right.D, res.right.R, res.right.P, size, cv2.CV_32FC1)
    rl, rr = cv2.remap(l, *ml, cv2.INTER_LINEAR), cv2.remap(r, *mr, cv2.INTER_LINEAR)
    pl, pr = cal.match_features(rl, rr)
    pr, ok = cal.refine_matches(rl, rr, pl, pr)
    dy = np.abs(pl[ok, 1] - pr[ok, 1])
    print(f'rectified images: {ok.sum()} matches, median |dy| {np.median(dy):.3f} px')
    assert ok.sum() > 500 and np.median(dy) < 0.5
    # the unrectified pair is far from it (the injected rotation moves rows by pixels)
    pl, pr = cal.match_features(l, r)
    pr, ok = cal.refine_matches(l, r, pl, pr)
    assert np.median(np.abs(pl[ok, 1] - pr[ok, 1])) > 3.0


def test_features_cli(sea, tmp_path):
    frames, K, sc, pairs = sea
    c = cal.CameraCalibration(sc.width, sc.height, K, np.zeros(5))
    cal.write_camera_yaml(str(tmp_path / 'il.yaml'), c)
    fs = cv2.FileStorage(str(tmp_path / 'ir.xml'), cv2.FILE_STORAGE_WRITE)
    fs.write('image_width', sc.width)
    fs.write('image_height', sc.height)
    fs.write('camera_matrix', K)
    fs.write('distortion_coefficients', np.zeros((1, 5)))
    fs.release()
    args = ['--intrinsics-left', str(tmp_path / 'il.yaml'), '--intrinsics-right', str(tmp_path / 'ir.xml')]
    for k, (l, r) in enumerate(pairs):
        cv2.imwrite(str(tmp_path / f'l{k}.png'), l[:, :, ::-1])
        cv2.imwrite(str(tmp_path / f'r{k}.png'), r[:, :, ::-1])
        args += ['--left', str(tmp_path / f'l{k}.png'), '--right', str(tmp_path / f'r{k}.png')]
    js = tmp_path / 'f.json'
    assert (
        cli.features_main(
            args + ['--baseline', str(sc.baseline_length), '--out', str(tmp_path / 'o'), '--json', str(js)]
        )
        == 0
    )
    doc = json.loads(js.read_text())
    assert list(doc['matches_per_stage'])[0] == 'matched'
    assert cal.rotation_angle_deg(np.array(doc['R']) @ R_SEA.T) < 0.3
    assert np.linalg.norm(doc['t']) == pytest.approx(sc.baseline_length)
    assert doc['median_abs_dy_px'] < 0.5
    right = cal.read_camera_yaml(str(tmp_path / 'o' / 'right.yaml'))
    assert right.P[0, 3] < 0
    with pytest.raises(ValueError, match='--left and --right'):
        cli.features_main(args[:4] + ['--left', 'a.png', '--baseline', '0.3', '--out', str(tmp_path / 'o')])


def test_filter_horizon_removes_sky_matches(sea):
    frames, K, sc, _ = sea
    from horizon_imu.horizon import HorizonDetector

    f = frames[0]
    hz = HorizonDetector().detect(cv2.cvtColor(f.left, cv2.COLOR_RGB2GRAY))
    assert hz.valid
    rng = np.random.default_rng(0)
    u = rng.uniform(0, sc.width, 200)
    v_sea = hz.v_at(0) + rng.uniform(10, sc.height - hz.v_at(0) - 1, 200)
    sea_l = np.column_stack([u, v_sea])
    sky_l = np.column_stack([u[:50], rng.uniform(0, hz.v_at(0) - 10, 50)])
    pl = np.vstack([sea_l, sky_l])
    pr = pl - [5.0, 0.0]
    keep = cal.filter_horizon(pl, pr, (hz.slope, hz.intercept), 3.0)
    assert keep[:200].all() and not keep[200:].any()


def test_filter_extreme_angle_removes_steep_matches(sea):
    frames, K, sc, pairs = sea
    pl, pr = cal.match_features(*pairs[0])
    rng = np.random.default_rng(1)
    n_bad = 60
    bad_l = rng.uniform([0, 150], [sc.width, sc.height], (n_bad, 2))
    bad_r = bad_l + np.column_stack(
        [rng.uniform(-40, 0, n_bad), rng.choice([-1, 1], n_bad) * rng.uniform(40, 150, n_bad)]
    )  # jumps across rows: steep line
    keep = cal.filter_extreme_angle(
        np.vstack([pl, bad_l]), np.vstack([pr, bad_r]), sc.width, sc.height, 'horizontal', 2.0
    )
    assert not keep[len(pl) :].any()
    assert keep[: len(pl)].mean() > 0.8  # most real matches (rotated rig included) survive


def test_filter_linearity_removes_off_line_matches(sea):
    frames, K, sc, pairs = sea
    f = frames[0]
    # clean sea matches from the simulator's truth disparity (rectified pair): d linear in v
    rng = np.random.default_rng(2)
    v = rng.integers(int(sc.height * 0.45), sc.height - 1, 400)
    u = rng.integers(40, sc.width - 40, 400)
    d = f.truth_disparity[v, u]
    ok = np.isfinite(d) & (d > 1.0)
    pl = np.column_stack([u[ok], v[ok]]).astype(float)
    pr = pl - np.column_stack([d[ok], np.zeros(ok.sum())])
    n_good = len(pl)
    # injected matches pass the angle test (same row) but have a disparity far off the row-disparity line
    bad_l = pl[:40].copy()
    bad_r = bad_l - np.column_stack([d[ok][:40] * 2.5 + 8.0, np.zeros(40)])
    keep, coef = cal.filter_linearity(np.vstack([pl, bad_l]), np.vstack([pr, bad_r]), 'horizontal', 2.0, 0.3)
    assert not keep[n_good:].any()
    assert keep[:n_good].mean() > 0.9
    assert coef[1] > 0  # disparity grows towards the bottom of the image


def test_horizon_offset_measures_convergence_error(sea):
    frames, K, sc, _ = sea
    from wave_perception.sim.camera import horizon_line

    f = frames[0]
    rng = np.random.default_rng(3)
    v = rng.integers(int(sc.height * 0.4), sc.height - 1, 600)
    u = rng.integers(20, sc.width - 20, 600)
    d = f.truth_disparity[v, u]
    ok = np.isfinite(d) & (d > 0.5)
    pl = np.column_stack([u[ok], v[ok]]).astype(float)
    pr = pl - np.column_stack([d[ok], np.zeros(ok.sum())])
    c = cal.CameraCalibration(sc.width, sc.height, K, np.zeros(5))
    hz = [horizon_line(K, f.R_world_optical)]
    k = np.zeros(len(pl), int)
    t = np.array([-sc.baseline_length, 0.0, 0.0])
    a, slope = cal.horizon_disparity_offset(c, c, np.eye(3), t, pl, pr, k, hz)
    # true rig: the sea disparity nearly vanishes on the horizon (about 1 px left here: near the horizon only the
    # crests are visible, which bends the row-disparity line; the prior's horizon_sigma_px covers it)
    assert abs(a) < 1.5 and slope > 0
    # a 0.5 deg convergence error shifts each disparity by f_rectified * 0.5 deg * (1 + x^2/f^2), x the column
    # from the centre (~4.5 px here)
    R_err = cv2.Rodrigues(np.radians([0.0, 0.5, 0.0]))[0]
    a_err, _ = cal.horizon_disparity_offset(c, c, R_err, t, pl, pr, k, hz)
    f_rect = cal.rectify_pair(c, c, R_err, t)[0].P[0, 0]
    x = pl[:, 0] - K[0, 2]
    expect = f_rect * math.radians(0.5) * np.mean(1 + (x / f_rect) ** 2)
    assert abs(abs(a_err - a) - expect) < 0.3


def test_features_bad_input(sea):
    frames, K, sc, pairs = sea
    c = cal.CameraCalibration(sc.width, sc.height, K, np.zeros(5))
    l, r = pairs[0]
    with pytest.raises(ValueError, match='left image is 640x360 but right is 320x180'):
        cal.calibrate_from_features([(l, cv2.resize(r, (320, 180)))], c, c, 0.3)
    flat = np.full_like(l, 90)
    with pytest.raises(ValueError, match='matches left after the filters'):
        cal.calibrate_from_features([(flat, flat)], c, c, 0.3)
    with pytest.raises(ValueError, match='intrinsics are for'):
        cal.calibrate_from_features([(l[:300], r[:300])], c, c, 0.3)


# ------------------------------------------------------------------ resolution (seed 000 Eq. 2-5)
def test_resolution_reproduces_seed_test_c():
    g = cal.TEST_C_GEOMETRY
    b = cal.resolution_budget(g['distance_m'], g['focal_px'], g['baseline_m'], height_m=g['height_m'], c_px=g['c_px'])
    assert b.e_xy_m[0] == pytest.approx(0.0056, rel=0.01)  # seed: "E_xy is ~5.6 mm"
    assert g['marker_m'] / b.e_xy_m[0] == pytest.approx(7, abs=0.5)  # seed: "markers take up ~7 pixels"
    assert b.min_marker_m[0] < g['marker_m']  # c = 4 px marker smaller than the ball
    assert b.e_z_lab_m[0] == pytest.approx(0.034, rel=0.05)  # seed: "Ez_lab ... is equal to 3.4 cm"
    # limits of Eq. 5: looking horizontally only E_xy reaches the vertical; looking straight down only E_z
    flat = cal.resolution_budget([5.0, 10.0], 1000.0, 0.5, tilt_deg=0.0)
    assert np.allclose(flat.e_z_lab_m, flat.e_xy_m)
    down = cal.resolution_budget([5.0, 10.0], 1000.0, 0.5, tilt_deg=90.0)
    assert np.allclose(down.e_z_lab_m, down.e_z_m) and np.allclose(down.e_z_m, [0.05, 0.2])


def test_resolution_cli(tmp_path):
    js = tmp_path / 'r.json'
    assert (
        cli.resolution_main(
            [
                '--distance',
                '15',
                '--focal-px',
                '2666.667',
                '--baseline',
                '0.7',
                '--tilt-deg',
                '15.466',
                '--json',
                str(js),
            ]
        )
        == 0
    )
    doc = json.loads(js.read_text())
    assert doc['e_xy_m'] == pytest.approx(15 / 2666.667)
    assert doc['e_z_m'] == pytest.approx(15**2 / (0.7 * 2666.667))
    assert doc['e_z_lab_m'] == pytest.approx(0.0326, abs=0.0005)
    with pytest.raises(ValueError, match='focal length'):
        cal.resolution_budget(10.0, -1.0, 0.5)
