"""``./wave calibrate stereo|features|resolution``: camera_info for both cameras of a stereo rig, and its resolution.

stereo      board calibration from a folder of image pairs. Folder convention: ``left_<name>.png`` and
            ``right_<name>.png`` side by side (any of png/jpg/bmp/tif), or subfolders ``left/<name>.png`` and
            ``right/<name>.png``; pairs are matched by <name>. --cols/--rows count SQUARES (a board with 8x6 inner
            corners is --cols 9 --rows 7). Writes OUT/left.yaml and OUT/right.yaml (ROS camera_calibration YAML).
features    rotation and baseline direction from simultaneous sea images, given each camera's intrinsics (ROS YAML
            or OpenCV XML/YAML); the baseline length comes from --baseline. Writes the same YAML pair.
resolution  seed 000 Eq. 2-5: pixel footprint, depth step and vertical resolution on the water vs distance.
"""

from __future__ import annotations

import argparse
import json
import os

import cv2
import numpy as np

from wave_perception.stereo import calibration as cal


def _read_image(path: str) -> np.ndarray:
    img = cv2.imread(path, cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError(f'{path}: cannot read image')
    return img


def _write_json(path: str | None, doc: dict) -> None:
    text = json.dumps(doc, indent=2)
    if path in (None, '-'):
        print(text)
    else:
        with open(path, 'w', encoding='utf-8') as fh:
            fh.write(text + '\n')


def _write_pair(out: str, left: cal.CameraCalibration, right: cal.CameraCalibration) -> None:
    os.makedirs(out, exist_ok=True)
    cal.write_camera_yaml(os.path.join(out, 'left.yaml'), left)
    cal.write_camera_yaml(os.path.join(out, 'right.yaml'), right)


def stereo_main(argv: list[str]) -> int:
    """Board calibration of a stereo pair; prints per-view and total RMS and the skipped views."""
    ap = argparse.ArgumentParser(
        prog='wave calibrate stereo',
        description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument('--images', required=True, help='folder with left_*/right_* images or left/ and right/')
    ap.add_argument('--board', choices=('chessboard', 'charuco'), default='chessboard')
    ap.add_argument('--cols', type=int, required=True, help='squares along the board x')
    ap.add_argument('--rows', type=int, required=True, help='squares along the board y')
    ap.add_argument('--square', type=float, required=True, help='square side, m')
    ap.add_argument('--marker', type=float, default=None, help='ChArUco marker side, m (default 0.75 square)')
    ap.add_argument('--dictionary', default='DICT_4X4_50', help='ChArUco ArUco dictionary')
    ap.add_argument(
        '--min-sharpness',
        type=float,
        default=cal.StereoBoardParams.min_sharpness,
        help='variance of the Laplacian below which a view counts as blurred',
    )
    ap.add_argument('--alpha', type=float, default=0.0, help='stereoRectify alpha (0 valid pixels .. 1 all)')
    ap.add_argument('--out', required=True, help='output folder for left.yaml and right.yaml')
    ap.add_argument('--json', nargs='?', const='-', default=None, help='write a JSON report (no value: stdout)')
    a = ap.parse_args(argv)
    board = cal.BoardSpec(a.board, a.cols, a.rows, a.square, a.marker, a.dictionary)
    pairs = [(name, _read_image(lp), _read_image(rp)) for name, lp, rp in cal.find_image_pairs(a.images)]
    res = cal.calibrate_stereo_board(pairs, board, cal.StereoBoardParams(min_sharpness=a.min_sharpness, alpha=a.alpha))
    _write_pair(a.out, res.left, res.right)
    if a.json != '-':
        for v in res.views:
            if v.used:
                print(f'{v.name:<20} rms left {v.rms_left_px:.3f} px  right {v.rms_right_px:.3f} px')
            else:
                print(f'{v.name:<20} SKIPPED: {v.reason}')
        n_used = sum(v.used for v in res.views)
        print(
            f'stereo rms {res.rms_px:.3f} px over {n_used} views (mono: left {res.rms_left_px:.3f}, '
            f'right {res.rms_right_px:.3f} px); baseline {res.baseline_m:.4f} m, rotation '
            f'{cal.rotation_angle_deg(res.R):.3f} deg; wrote {a.out}/left.yaml, right.yaml'
        )
    if a.json is not None:
        _write_json(a.json, res.to_json())
    return 0


def features_main(argv: list[str]) -> int:
    """Feature self-calibration of the pair's rotation and baseline direction from sea images."""
    ap = argparse.ArgumentParser(prog='wave calibrate features', description=features_main.__doc__)
    ap.add_argument('--intrinsics-left', required=True, help='ROS YAML or OpenCV XML/YAML of the left camera')
    ap.add_argument('--intrinsics-right', required=True, help='same for the right (second) camera')
    ap.add_argument('--left', action='append', default=[], help='left image (repeat, one per pair)')
    ap.add_argument('--right', action='append', default=[], help='right image (repeat, same order)')
    ap.add_argument('--baseline', type=float, required=True, help='measured baseline length, m')
    ap.add_argument('--rig', choices=('horizontal', 'vertical'), default='horizontal')
    ap.add_argument('--detector', choices=('orb', 'sift', 'akaze'), default='orb')
    ap.add_argument(
        '--horizon',
        type=float,
        nargs=2,
        metavar=('SLOPE', 'INTERCEPT'),
        default=None,
        help='horizon v = slope*u + intercept (px) for every pair (default: detect it)',
    )
    ap.add_argument('--no-horizon', action='store_true', help='skip the horizon filter (and the horizon prior)')
    ap.add_argument(
        '--no-horizon-prior',
        action='store_true',
        help='do not fuse the convergence angle with zero sea disparity on the horizon',
    )
    ap.add_argument('--out', required=True, help='output folder for left.yaml and right.yaml')
    ap.add_argument('--json', default='-', help='JSON report path (default stdout)')
    a = ap.parse_args(argv)
    if not a.left or len(a.left) != len(a.right):
        raise ValueError(f'give --left and --right once per pair (got {len(a.left)} left, {len(a.right)} right)')
    lc, rc = cal.read_intrinsics(a.intrinsics_left), cal.read_intrinsics(a.intrinsics_right)
    lc.camera_name, rc.camera_name = 'left', 'right'
    pairs = [(_read_image(lp), _read_image(rp)) for lp, rp in zip(a.left, a.right)]
    horizons = None if a.no_horizon else ([tuple(a.horizon)] * len(pairs) if a.horizon else 'detect')
    res = cal.calibrate_from_features(
        pairs,
        lc,
        rc,
        a.baseline,
        cal.FeatureCalibParams(detector=a.detector, rig=a.rig, horizon_prior=not a.no_horizon_prior),
        horizons,
    )
    _write_pair(a.out, res.left, res.right)
    _write_json(a.json, res.to_json())
    return 0


def resolution_main(argv: list[str]) -> int:
    """Seed 000 resolution budget (Eq. 2-5) for one or more shooting distances."""
    ap = argparse.ArgumentParser(prog='wave calibrate resolution', description=resolution_main.__doc__)
    ap.add_argument('--distance', type=float, nargs='+', required=True, help='shooting distance(s) D, m')
    ap.add_argument('--focal-px', type=float, required=True, help='focal length f, px')
    ap.add_argument('--baseline', type=float, required=True, help='baseline B, m')
    g = ap.add_mutually_exclusive_group()
    g.add_argument('--tilt-deg', type=float, default=None, help='camera depression beta, deg (default 0)')
    g.add_argument('--height', type=float, default=None, help='camera height above the water, m (sin beta = H/D)')
    ap.add_argument('--c-px', type=int, default=4, help='pixels a marker must span (seed: 4)')
    ap.add_argument('--json', default=None, help='write the budget as JSON (e_xy_m, e_z_m, e_z_lab_m)')
    a = ap.parse_args(argv)
    b = cal.resolution_budget(a.distance, a.focal_px, a.baseline, tilt_deg=a.tilt_deg, height_m=a.height, c_px=a.c_px)
    print(f'{"D m":>8} {"tilt deg":>9} {"E_xy mm":>9} {"E_z mm":>9} {"E_z_lab mm":>11} {"min marker mm":>14}')
    for k in range(len(b.distance_m)):
        print(
            f'{b.distance_m[k]:8.2f} {b.tilt_deg[k]:9.2f} {1e3 * b.e_xy_m[k]:9.2f} {1e3 * b.e_z_m[k]:9.1f} '
            f'{1e3 * b.e_z_lab_m[k]:11.1f} {1e3 * b.min_marker_m[k]:14.1f}'
        )
    if a.json:
        _write_json(a.json, b.to_json())
    return 0
