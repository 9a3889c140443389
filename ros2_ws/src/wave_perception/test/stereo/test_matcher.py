"""Stereo disparity + confidence against synthetic pairs with known truth.

The scene: a textured sea plane whose disparity rises with image row,
d = a*(v - v_h), a nearer textured strip (a crest-like occluder) at constant
disparity, and a flat (textureless) patch painted on the sea surface. Textures are
attached to the surfaces, so both cameras see the same pattern; the occluded band
(visible in the first camera only) and the truth disparity follow from the geometry.
"""

import cv2
import numpy as np
import pytest
from scipy.stats import rankdata

from wave_perception.stereo.bench import benchmark, main
from wave_perception.stereo.matcher import (
    CameraModel,
    Rectifier,
    StereoGeometry,
    StereoMatcher,
    StereoParams,
    depth_from_disparity,
    disparity_to_points,
    is_rectified,
    rectified_camera_pair,
    to_mono8,
)

H, W = 360, 640
FX = 500.0
BASELINE = 0.12  # m
STRIP = (360, 440, 100, 300)  # u0, u1, v0, v1 of the occluder in the first image
D_FG = 50.0  # px
FLAT = (120, 220, 250, 320)  # textureless patch (u0, u1, v0, v1) on the sea surface


def texture(h, w, seed, sigma=1.5):
    rng = np.random.default_rng(seed)
    t = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), sigma)
    return cv2.normalize(t, None, 10, 245, cv2.NORM_MINMAX)


def auc(score, label):
    """ROC AUC = P(score of a positive > score of a negative), ties half (rank formula)."""
    s = np.asarray(score, float).ravel()
    y = np.asarray(label, bool).ravel()
    npos, nneg = int(y.sum()), int(y.size - y.sum())
    assert npos > 0 and nneg > 0
    r = rankdata(s)
    return (r[y].sum() - npos * (npos + 1) / 2) / (npos * nneg)


def sea_scene(a=0.09, v_h=-45.0, seed=1):
    """Left/right uint8 images, truth disparity, occluded and textureless masks (left)."""
    v = np.arange(H, dtype=np.float32)[:, None]
    u = np.arange(W, dtype=np.float32)[None, :]
    d_bg = (a * (v - v_h)) * np.ones((1, W), np.float32)
    tb = texture(H, W + 80, seed)
    fu0, fu1, fv0, fv1 = FLAT
    tb[fv0:fv1, fu0:fu1] = 128.0
    tf = texture(H, W + 80, seed + 1)
    u0, u1, v0, v1 = STRIP
    uu = np.broadcast_to(u, (H, W)).astype(np.float32)
    vv = np.broadcast_to(v, (H, W)).astype(np.float32)

    def sample(t, mx):
        return cv2.remap(t, mx.astype(np.float32), vv, cv2.INTER_LINEAR)

    left = sample(tb, uu)
    right = sample(tb, uu + d_bg)  # right pixel u_r sees the sea point of left column u_r + d
    rows = (vv >= v0) & (vv < v1)
    fg_l = rows & (uu >= u0) & (uu < u1)
    left[fg_l] = sample(tf, uu - u0)[fg_l]
    src = uu + D_FG
    fg_r = rows & (src >= u0) & (src < u1)
    right[fg_r] = sample(tf, src - u0)[fg_r]
    truth = np.where(fg_l, D_FG, d_bg).astype(np.float32)
    target = uu - d_bg
    occluded = ~fg_l & ((rows & (target >= u0 - D_FG) & (target < u1 - D_FG)) | (target < 0))
    flat = ~fg_l & (uu >= fu0) & (uu < fu1) & (vv >= fv0) & (vv < fv1)
    to8 = lambda x: np.clip(np.rint(x), 0, 255).astype(np.uint8)  # noqa: E731
    return to8(left), to8(right), truth, occluded, flat


@pytest.fixture(scope='module')
def scene():
    return sea_scene()


def eval_mask():
    m = np.zeros((H, W), bool)
    m[5:-5, 64 + 3 : -5] = True  # the matcher cannot search the first 64 columns fully
    return m


def horizontal_matcher(**kw):
    return StereoMatcher(StereoParams(**kw), *rectified_camera_pair(FX, FX, W / 2, H / 2, BASELINE, W, H))


# ----------------------------------------------------------------------------- accuracy
@pytest.mark.parametrize('lr_check', ['order', 'warp', 'flipped'])
def test_sea_plane_accuracy_and_confidence(scene, lr_check):
    left, right, truth, occ, flat = scene
    r = horizontal_matcher(lr_check=lr_check).compute(left, right)
    ev = eval_mask()
    err = np.abs(r.disparity - truth)
    vis = ev & ~occ & ~flat
    assert r.disparity.dtype == np.float32 and r.confidence.dtype == np.float32
    assert np.all(np.isnan(r.disparity[~r.valid])) and np.all(np.isfinite(r.disparity[r.valid]))
    assert 0.0 <= r.confidence.min() and r.confidence.max() <= 1.0
    # visible textured water: dense and accurate, and trusted
    assert r.valid[vis].mean() > 0.95
    assert (err[vis & r.valid] > 1.0).mean() < 0.02
    assert (r.confidence[vis] > 0.5).mean() > 0.85
    # occluded water (behind the strip / outside the second view): low confidence
    assert (r.confidence[ev & occ] < 0.5).mean() >= 0.8
    # textureless patch: low confidence even where the smoothness prior guessed right
    assert (r.confidence[ev & flat] < 0.5).mean() >= 0.8
    # confidence ranks errors: invalid or |error| > 1 px is the positive class
    bad = ~r.valid | (err > 1.0)
    assert auc(1.0 - r.confidence[ev], bad[ev]) >= 0.85
    # also among the disparities the matcher did publish
    vm = ev & r.valid
    assert auc(1.0 - r.confidence[vm], (err > 1.0)[vm]) >= 0.85


def test_subpixel_equalisation_removes_pixel_locking(scene):
    left, right, truth, occ, flat = scene
    vis = eval_mask() & ~occ & ~flat
    locked = horizontal_matcher(subpixel_equalize=False).compute(left, right)
    fixed = horizontal_matcher().compute(left, right)
    ok = vis & locked.valid & fixed.valid & (np.abs(locked.disparity - truth) < 1.0)

    def near_integer(d):  # share of fractional parts within 1/8 px of a whole pixel
        f = d[ok] % 1.0
        return float(((f < 0.125) | (f > 0.875)).mean())

    # SGBM pulls the slanted plane's fractions to whole pixels (measured: truth 0.31, SGBM 0.47,
    # equalised 0.27), and the equalised disparity is closer to the truth (MAE 0.111 -> 0.059 px)
    assert near_integer(locked.disparity) > near_integer(truth) + 0.1
    assert near_integer(fixed.disparity) < near_integer(truth) + 0.05
    mae = lambda r: float(np.abs(r.disparity - truth)[ok].mean())  # noqa: E731
    assert mae(fixed) < 0.7 * mae(locked)
    # validity and confidence are untouched; the integer parts too (a move of under 1/2 px)
    assert np.array_equal(fixed.valid, locked.valid) and np.array_equal(fixed.confidence, locked.confidence)
    assert np.nanmax(np.abs(fixed.disparity - locked.disparity)) < 0.5


def test_subpixel_equalisation_leaves_a_fronto_parallel_plane_alone():
    # one disparity everywhere: its fractions are not uniform, so nothing may be moved
    tex = texture(H, W + 80, 7)
    left = np.clip(np.rint(tex[:, 20 : 20 + W]), 0, 255).astype(np.uint8)
    right = np.clip(np.rint(tex[:, 20 + 12 : 20 + 12 + W]), 0, 255).astype(np.uint8)
    a = horizontal_matcher(subpixel_equalize=False).compute(left, right)
    b = horizontal_matcher().compute(left, right)
    np.testing.assert_array_equal(a.disparity, b.disparity)
    assert np.nanmedian(b.disparity[eval_mask()]) == pytest.approx(12.0, abs=0.1)


@pytest.mark.parametrize('lr_check', ['order', 'warp', 'flipped'])
def test_occlusion_found_without_matcher_checks(scene, lr_check):
    """BM with its own LR / uniqueness / texture / speckle checks off publishes a disparity
    for every occluded pixel; the confidence's LR factor must still reject them."""
    left, right, truth, occ, flat = scene
    r = horizontal_matcher(
        matcher='bm',
        correlation_window_size=11,
        lr_check=lr_check,
        disp12_max_diff=-1,
        uniqueness_ratio=0,
        speckle_size=0,
        texture_threshold=0,
    ).compute(left, right)
    ev = eval_mask()
    assert r.valid[ev & occ].mean() > 0.9  # the matcher itself did not reject them
    assert (r.confidence[ev & occ] < 0.5).mean() >= 0.8
    vis = ev & ~occ & ~flat
    assert (r.confidence[vis] > 0.5).mean() > 0.8
    err = np.abs(r.disparity - truth)
    assert auc(1.0 - r.confidence[ev], (~r.valid | (err > 1.0))[ev]) >= 0.85


def test_steep_sea_plane_keeps_confidence():
    """Close to a low camera the sea's disparity rises ~B/h px per row (here 0.6 px/row in
    the lower half): a slanted plane is no discontinuity, so its confidence must stay high."""
    v = np.arange(H, dtype=np.float32)[:, None]
    d = np.maximum(0.6 * (v - 175.0), 3.0) * np.ones((1, W), np.float32)  # 3 .. 110 px
    tex = texture(H, W + 130, seed=7)
    uu = np.broadcast_to(np.arange(W, dtype=np.float32)[None, :], (H, W)).astype(np.float32)
    vv = np.broadcast_to(v, (H, W)).astype(np.float32)
    left = cv2.remap(tex, uu, vv, cv2.INTER_LINEAR).astype(np.uint8)
    right = cv2.remap(tex, uu + d, vv, cv2.INTER_LINEAR).astype(np.uint8)
    r = horizontal_matcher(disparity_range=128).compute(left, right)
    ev = np.zeros((H, W), bool)
    ev[190:-5, 128 + 3 : -5] = True
    err = np.abs(r.disparity - d)
    assert r.valid[ev].mean() > 0.95 and (err[ev & r.valid] > 1.0).mean() < 0.02
    assert (r.confidence[ev] > 0.5).mean() > 0.9


def limb_scene(a=0.09, v_h=-45.0, seed=3, rows=range(110, 340, 20), u0=120, u1=600):
    """Textured sea plane d = a*(v - v_h) whose left pixels on 1-px rows (u0..u1) the second
    camera does not see: where they land in the right image it sees other water (a crest
    silhouette one pixel higher from its viewpoint). Returns left, right, truth, hidden."""
    v = np.arange(H, dtype=np.float32)[:, None]
    d = (a * (v - v_h)) * np.ones((1, W), np.float32)
    tb = texture(H, W + 80, seed)
    uu = np.broadcast_to(np.arange(W, dtype=np.float32)[None, :], (H, W)).astype(np.float32)
    vv = np.broadcast_to(v, (H, W)).astype(np.float32)
    left = cv2.remap(tb, uu, vv, cv2.INTER_LINEAR)
    right = cv2.remap(tb, uu + d, vv, cv2.INTER_LINEAR)
    other = texture(H, W, seed + 1)
    hidden = np.zeros((H, W), bool)
    for r in rows:
        hidden[r, u0:u1] = True
        cols = np.unique(np.rint(np.arange(u0, u1) - d[r, 0]).astype(int))
        right[r, cols] = other[r, cols]
    to8 = lambda x: np.clip(np.rint(x), 0, 255).astype(np.uint8)  # noqa: E731
    return to8(left), to8(right), d, hidden


@pytest.fixture(scope='module')
def limb():
    return limb_scene()


def test_thin_hidden_strips_get_low_confidence(limb):
    """1-px strips the second camera cannot see (as just beyond crest silhouettes on the
    simulated sea): the 5x5 window still finds their disparity from the visible rows, so
    only the photometric factor can tell; visible water keeps its confidence."""
    left, right, truth, hidden = limb
    ev = eval_mask()
    near = ev & ~hidden & (np.roll(hidden, 1, 0) | np.roll(hidden, -1, 0))  # 3x3 window
    vis = ev & ~hidden & ~near
    old = horizontal_matcher(photometric_tolerance=0.0).compute(left, right)
    new = horizontal_matcher().compute(left, right)
    for r in (old, new):
        assert r.valid[ev & hidden].mean() > 0.95
        assert (np.abs(r.disparity - truth)[ev & hidden & r.valid] <= 1.0).mean() > 0.95
    assert (old.confidence[ev & hidden] < 0.5).mean() < 0.1  # the other factors are blind
    assert (new.confidence[ev & hidden] < 0.5).mean() >= 0.75
    assert (new.confidence[vis] > 0.5).mean() > 0.95
    # the factor only lowers: disabled, the confidence is the old product
    assert np.all(new.confidence <= old.confidence + 1e-6)


def test_photometric_check_ignores_brightness_offset(limb):
    """The two cameras of a rig see the sky's reflection differently (the simulator's
    vertical rig: ~8-10 grey levels): the high-pass before the residual removes it."""
    left, right, truth, hidden = limb
    brighter = np.clip(right.astype(np.int16) + 12, 0, 255).astype(np.uint8)
    r = horizontal_matcher().compute(left, brighter)
    ev = eval_mask()
    vis = ev & ~hidden & ~(np.roll(hidden, 1, 0) | np.roll(hidden, -1, 0))
    assert (r.confidence[vis] > 0.5).mean() > 0.95
    assert (r.confidence[ev & hidden] < 0.5).mean() >= 0.75


def test_bm_matcher_runs_with_same_conventions(scene):
    left, right, truth, occ, flat = scene
    r = horizontal_matcher(matcher='bm', correlation_window_size=11).compute(left, right)
    vis = eval_mask() & ~occ & ~flat
    assert r.valid[vis].mean() > 0.8
    assert np.median(np.abs(r.disparity - truth)[vis & r.valid]) < 0.5


def test_downscale_keeps_full_resolution_output(scene):
    left, right, truth, occ, flat = scene
    r = horizontal_matcher(downscale=2).compute(left, right)
    assert r.disparity.shape == (H, W) and r.delta_d == pytest.approx(2 / 16)
    assert np.all(r.confidence[~r.valid] == 0.0)
    vis = eval_mask() & ~occ & ~flat
    assert r.valid[vis].mean() > 0.9
    assert np.median(np.abs(r.disparity - truth)[vis & r.valid]) < 0.5
    assert (r.confidence[eval_mask() & occ] < 0.5).mean() >= 0.8


def test_disparity_image_fields(scene):
    left, right, *_ = scene
    r = horizontal_matcher(min_disparity=0, disparity_range=64).compute(left, right)
    assert (r.f, r.t) == (pytest.approx(FX), pytest.approx(BASELINE))
    assert (r.min_disparity, r.max_disparity, r.delta_d) == (0.0, 63.0, 1.0 / 16.0)
    msg = r.message_disparity()
    assert np.all(msg[~r.valid] == -1.0) and np.array_equal(msg[r.valid], r.disparity[r.valid])
    z = r.depth()
    np.testing.assert_allclose(z[r.valid], FX * BASELINE / r.disparity[r.valid], rtol=1e-5)


def test_principal_point_offset_is_removed(scene):
    """cx_r = cx_l - 5 shifts the second image by 5 px; d = x_l - x_r - (cx_l - cx_r)."""
    left, right, truth, occ, flat = scene
    first, second = rectified_camera_pair(FX, FX, W / 2, H / 2, BASELINE, W, H)
    P2 = second.P.copy()
    P2[0, 2] -= 5.0
    K2 = P2[:3, :3].copy()
    second = CameraModel.from_arrays(K2, second.D, second.R, P2, W, H)
    shifted = np.zeros_like(right)
    shifted[:, :-5] = right[:, 5:]  # x_r' = x_r - 5
    r = StereoMatcher(StereoParams(), first, second).compute(left, shifted)
    vis = eval_mask() & ~occ & ~flat
    vis[:, -20:] = False
    assert np.median(np.abs(r.disparity - truth)[vis & r.valid]) < 0.25


# ----------------------------------------------------------------------------- vertical rigs
@pytest.mark.parametrize('downscale', [1, 2])
def test_vertical_rig_matches_horizontal(scene, downscale):
    """Transposing a horizontal pair gives a vertical pair with the P convention
    P2[1,3] = -fy*B: the bottom image row is v_top - d. Same scene, same disparities."""
    left, right, truth, occ, flat = scene
    rh = horizontal_matcher(downscale=downscale).compute(left, right)
    top, bottom = np.ascontiguousarray(left.T), np.ascontiguousarray(right.T)
    cams = rectified_camera_pair(FX, FX, H / 2, W / 2, BASELINE, H, W, vertical=True)
    assert cams[1].P[1, 3] == pytest.approx(-FX * BASELINE)
    m = StereoMatcher(StereoParams(downscale=downscale), *cams)
    assert m.geometry.vertical
    rv = m.compute(top, bottom)
    assert rv.vertical and rv.disparity.shape == (W, H)  # top camera's image frame
    ev = eval_mask()
    both = ev & rh.valid & rv.valid.T
    assert both.sum() > 0.9 * ev.sum()
    diff = np.abs(rv.disparity.T - rh.disparity)[both]
    assert np.median(diff) < 0.25 and (diff > 1.0).mean() < 0.01
    assert np.median(np.abs(rv.disparity.T - truth)[both]) < 0.25
    assert (rv.confidence.T[ev & occ] < 0.5).mean() >= 0.8
    assert np.median(np.abs(rv.confidence.T - rh.confidence)[ev]) < 0.05


def test_rotation_direction_for_vertical_rig(scene):
    """Counter-clockwise rotation turns the top image into the matcher's left image with
    positive disparities; clockwise would need negative disparities and fails."""
    left, right, truth, occ, flat = scene
    top, bottom = left.T, right.T
    sgbm = StereoParams().create_matcher()
    ccw = [cv2.rotate(np.ascontiguousarray(x), cv2.ROTATE_90_COUNTERCLOCKWISE) for x in (top, bottom)]
    cw = [cv2.rotate(np.ascontiguousarray(x), cv2.ROTATE_90_CLOCKWISE) for x in (top, bottom)]
    d_ccw = sgbm.compute(*ccw).astype(np.float32) / 16
    d_cw = sgbm.compute(*cw).astype(np.float32) / 16
    # undo the rotation: CCW of a transpose is a vertical flip of the original
    truth_ccw = cv2.rotate(np.ascontiguousarray(truth.T), cv2.ROTATE_90_COUNTERCLOCKWISE)
    truth_cw = cv2.rotate(np.ascontiguousarray(truth.T), cv2.ROTATE_90_CLOCKWISE)
    good_ccw = (d_ccw >= 0) & (np.abs(d_ccw - truth_ccw) <= 1)
    good_cw = (d_cw >= 0) & (np.abs(d_cw - truth_cw) <= 1)
    assert good_ccw.mean() > 0.7 and good_cw.mean() < 0.1


def test_bottom_camera_above_is_rejected():
    first, second = rectified_camera_pair(FX, FX, H / 2, W / 2, -BASELINE, H, W, vertical=True)
    with pytest.raises(ValueError, match='below'):
        StereoMatcher(StereoParams(), first, second)


# ----------------------------------------------------------------------------- rectification
def rot(rx, ry, rz):
    return cv2.Rodrigues(np.array([rx, ry, rz], np.float64))[0]


def unrectify(rect, K_raw, D, R, P):
    """Raw image (distorted, unrotated) whose rectification with (K_raw, D, R, P) is rect."""
    uu, vv = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    pts = np.stack([uu.ravel(), vv.ravel()], -1).reshape(-1, 1, 2)
    rp = cv2.undistortPoints(pts, K_raw, D, R=R, P=P[:3, :3]).reshape(H, W, 2).astype(np.float32)
    return cv2.remap(rect, rp[..., 0], rp[..., 1], cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)


@pytest.mark.parametrize('downscale', [1, 2])
def test_unrectified_input_gives_same_disparity(scene, downscale):
    left, right, truth, *_ = scene
    first, second = rectified_camera_pair(FX, FX, W / 2, H / 2, BASELINE, W, H)
    params = StereoParams(downscale=downscale)
    ref = StereoMatcher(params, first, second).compute(left, right)
    K1 = np.array([[505.0, 0, 316], [0, 503, 183], [0, 0, 1]])
    K2 = np.array([[498.0, 0, 324], [0, 499, 177], [0, 0, 1]])
    D1 = np.array([-0.08, 0.02, 0.001, -0.001, 0.0])
    D2 = np.array([-0.06, 0.015, -0.001, 0.001, 0.0])
    R1, R2 = rot(0.01, -0.012, 0.008), rot(-0.008, 0.01, -0.006)
    raw1, raw2 = unrectify(left, K1, D1, R1, first.P), unrectify(right, K2, D2, R2, second.P)
    c1 = CameraModel.from_arrays(K1.ravel(), D1, R1.ravel(), first.P.ravel(), W, H)
    c2 = CameraModel.from_arrays(K2.ravel(), D2, R2.ravel(), second.P.ravel(), W, H)
    m = StereoMatcher(params, c1, c2)
    assert not m.rectifier.passthrough
    r = m.compute(raw1, raw2)
    ev = np.zeros((H, W), bool)
    ev[30:-30, 100:-40] = True  # away from borders the distortion pulls in
    both = ev & ref.valid & r.valid
    assert both.sum() > 0.9 * ev.sum()
    assert np.median(np.abs(r.disparity - ref.disparity)[both]) <= 0.5
    assert np.median(np.abs(r.disparity - truth)[both]) <= 0.5
    # raw images used directly (no rectification) are clearly worse
    r_bad = StereoMatcher(params, first, second).compute(raw1, raw2)
    ok_bad = ev & r_bad.valid & (np.abs(r_bad.disparity - truth) <= 1.0)
    ok = ev & r.valid & (np.abs(r.disparity - truth) <= 1.0)
    assert ok.sum() > ok_bad.sum() + 0.1 * ev.sum()


def test_is_rectified_detection():
    first, second = rectified_camera_pair(FX, FX, W / 2, H / 2, BASELINE, W, H)
    assert is_rectified(first.K, first.D, first.R, first.P)
    assert is_rectified(second.K, second.D, second.R, second.P)  # P[:,3] may be non-zero
    assert is_rectified(first.K, [], first.R, first.P)
    assert not is_rectified(first.K, [-0.1, 0, 0, 0, 0], first.R, first.P)
    assert not is_rectified(first.K, first.D, rot(0, 0.01, 0), first.P)
    P = first.P.copy()
    P[0, 0] += 3
    assert not is_rectified(first.K, first.D, first.R, P)
    rect = Rectifier(first, second)
    assert rect.passthrough
    img = np.zeros((H, W), np.uint8)
    assert rect.rectify(img, img)[0] is img


# ----------------------------------------------------------------------------- conversions
def test_input_encodings_agree(scene):
    left, right, *_ = scene
    m = horizontal_matcher()
    ref = m.compute(left, right)
    variants = [
        (cv2.cvtColor(left, cv2.COLOR_GRAY2BGR), cv2.cvtColor(right, cv2.COLOR_GRAY2BGR)),
        (cv2.cvtColor(left, cv2.COLOR_GRAY2BGRA), cv2.cvtColor(right, cv2.COLOR_GRAY2BGRA)),
        (left.astype(np.uint16) * 257, right.astype(np.uint16) * 257),
        (left.astype(np.float32) / 255, right.astype(np.float32) / 255),
        (left[:, :, None], right[:, :, None]),
    ]
    for a, b in variants:
        r = m.compute(a, b)
        assert np.array_equal(r.valid, ref.valid)
        np.testing.assert_array_equal(r.disparity[r.valid], ref.disparity[ref.valid])
    assert np.array_equal(to_mono8(left.astype(np.float64) / 255), left)


# ----------------------------------------------------------------------------- points
def test_disparity_to_points_on_sea_plane():
    """d = a*(v - cy) below the principal row is a horizontal plane Y = B/a."""
    a, cx, cy = 0.1, W / 2, H / 2
    v = np.arange(H, dtype=np.float32)[:, None]
    d = np.where(v > cy, a * (v - cy), np.nan) * np.ones((1, W), np.float32)
    first, _ = rectified_camera_pair(FX, FX, cx, cy, BASELINE, W, H)
    pts = disparity_to_points(d, first.P, BASELINE)
    ok = np.isfinite(d)
    assert np.all(np.isnan(pts[~ok]))
    np.testing.assert_allclose(pts[..., 1][ok], BASELINE / a, rtol=1e-4)
    np.testing.assert_allclose(pts[..., 2][ok], FX * BASELINE / d[ok], rtol=1e-5)
    u = np.broadcast_to(np.arange(W, dtype=np.float32)[None, :], (H, W))
    np.testing.assert_allclose(pts[..., 0][ok], (u[ok] - cx) * pts[..., 2][ok] / FX, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(
        depth_from_disparity(np.array([10.0, 0.0, -1.0]), FX, BASELINE), [FX * BASELINE / 10, np.nan, np.nan]
    )
    with pytest.raises(ValueError, match='baseline'):
        depth_from_disparity(d, FX, 0.0)


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    'kwargs, word',
    [
        ({'matcher': 'census'}, 'matcher'),
        ({'sgbm_mode': 'fast'}, 'sgbm_mode'),
        ({'disparity_range': 60}, 'disparity_range'),
        ({'downscale': 3}, 'downscale'),
        ({'downscale': 4, 'disparity_range': 48}, 'disparity_range'),
        ({'correlation_window_size': 4}, 'correlation_window_size'),
        ({'matcher': 'bm', 'correlation_window_size': 3}, 'correlation_window_size'),
        ({'P1': 900.0, 'P2': 800.0}, 'P1'),
        ({'uniqueness_ratio': 150}, 'uniqueness_ratio'),
        ({'prefilter_size': 4}, 'prefilter_size'),
        ({'prefilter_cap': 0}, 'prefilter_cap'),
        ({'speckle_size': -1}, 'speckle'),
        ({'lr_check': 'none'}, 'lr_check'),
        ({'edge_scale': -1.0}, 'edge_scale'),
        ({'confidence_window': 4}, 'confidence_window'),
        ({'texture_gradient': 0.0}, 'texture_gradient'),
        ({'photometric_tolerance': -1.0}, 'photometric_tolerance'),
        ({'photometric_tolerance': float('nan')}, 'photometric_tolerance'),
    ],
)
def test_bad_params(kwargs, word):
    with pytest.raises(ValueError, match=word):
        StereoParams(**kwargs)


def test_params_from_ros_names():
    p = StereoParams.from_mapping(
        {'stereo_algorithm': 0, 'correlation_window_size': 15, 'disparity_range': 128, 'uniqueness_ratio': 15.0}
    )
    assert (p.matcher, p.correlation_window_size, p.max_disparity) == ('bm', 15, 127)
    assert StereoParams.from_mapping({'full_dp': True}).sgbm_mode == 'hh'
    assert StereoParams.from_mapping({'full_dp': False}).sgbm_mode == '3way'
    with pytest.raises(ValueError, match="unknown parameter 'sad_window'"):
        StereoParams.from_mapping({'sad_window': 5})
    with pytest.raises(ValueError, match='stereo_algorithm'):
        StereoParams.from_mapping({'stereo_algorithm': 2})
    with pytest.raises(ValueError, match='disparity_range'):
        StereoParams.from_mapping({'disparity_range': 50})


def test_bad_images():
    m = horizontal_matcher()
    img = np.zeros((H, W), np.uint8)
    cases = [
        ((img, np.zeros((H, W - 2), np.uint8)), 'differ'),
        ((img.astype(np.int64), img), 'dtype'),
        ((np.zeros((H, W, 2), np.uint8), img), 'channel'),
        ((np.full((H, W), np.nan, np.float32), img.astype(np.float32)), 'NaN'),
        ((np.zeros((0, 0), np.uint8), np.zeros((0, 0), np.uint8)), 'non-empty'),
        ((np.zeros((H // 2, W // 2), np.uint8),) * 2, 'camera info'),
        (([[1, 2], [3, 4]], img), 'numpy'),
    ]
    for (a, b), word in cases:
        with pytest.raises(ValueError, match=word):
            m.compute(a, b)


def test_bad_cameras():
    first, second = rectified_camera_pair(FX, FX, W / 2, H / 2, BASELINE, W, H)
    K0 = first.K.copy()
    K0[0, 0] = 0.0
    with pytest.raises(ValueError, match='fx > 0'):
        CameraModel.from_arrays(K0, first.D, first.R, first.P, W, H)
    with pytest.raises(ValueError, match='K must have 9'):
        CameraModel.from_arrays([1, 2, 3], first.D, first.R, first.P, W, H)
    with pytest.raises(ValueError, match='NaN'):
        CameraModel.from_arrays(first.K, [np.nan] * 5, first.R, first.P, W, H)
    with pytest.raises(ValueError, match='D must have'):
        CameraModel.from_arrays(first.K, [0.1, 0.2], first.R, first.P, W, H)
    P = second.P.copy()
    P[1, 3] = P[0, 3]  # diagonal baseline
    with pytest.raises(ValueError, match='neither horizontal nor vertical'):
        StereoGeometry.from_projections(first.P, P)
    with pytest.raises(ValueError, match='zero baseline'):
        StereoGeometry.from_projections(first.P, first.P)
    small = CameraModel.from_arrays(first.K, first.D, first.R, first.P, W // 2, H)
    with pytest.raises(ValueError, match='sizes differ'):
        StereoMatcher(StereoParams(), small, second)


def test_benchmark_reports_both_paths():
    b = benchmark(160, 96, 32, n_frames=3)
    for k in ('node_hz', 'matcher_hz', 'ratio', 'match_ms', 'confidence_ms', 'rectify_ms'):
        assert np.isfinite(b[k]) and b[k] > 0, k
    assert b['ratio'] == pytest.approx(b['node_hz'] / b['matcher_hz'])


def test_cli(capsys):
    import json

    assert main(['--width', '160', '--height', '96', '--disparities', '32', '--frames', '2']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['width'] == 160 and out['node_hz'] > 0 and out['matcher_hz'] > 0
    assert main(['--disparities', '30', '--frames', '1']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('wave stereo-bench: error:') and '16' in err[0]
    assert main(['--frames', '1', '--photometric-tolerance', '-1']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'photometric_tolerance' in err[0]
