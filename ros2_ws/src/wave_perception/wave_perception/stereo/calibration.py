"""Stereo rig calibration: camera_info files, board calibration, feature self-calibration, resolution budget.

Plain module (no rclpy). Three ways to obtain camera_info for both cameras of a stereo rig:

1. read existing files: ROS ``camera_calibration`` YAML (:func:`read_camera_yaml`) or OpenCV
   ``cv2.FileStorage`` XML/YAML intrinsics (:func:`read_intrinsics`); write with :func:`write_camera_yaml`;
2. :func:`calibrate_stereo_board`: Zhang calibration of each camera and of the pair from image pairs of a
   chessboard or ChArUco board (cv2.calibrateCamera, cv2.stereoCalibrate, cv2.stereoRectify);
3. :func:`calibrate_from_features`: the pair's rotation and baseline direction from sea images alone, given each
   camera's intrinsics, with the seed-001 wide-baseline match filters (horizon, "extreme angle", "linearity")
   before an essential-matrix estimate; the baseline length comes from a tape measure. The convergence angle
   (rotation that moves points along the epipolar lines) is weak in epipolar geometry; a flat-sea prior (zero
   disparity on the horizon, :func:`horizon_disparity_offset`) is fused with it by inverse variance.

:func:`resolution_budget` gives seed 000's Eq. 2-5 (pixel footprint, depth step, vertical resolution on the water
and the smallest visible marker).

Frames and conventions: images u right, v down (px); camera optical frames (REP-103 ``*_optical``: x right,
y down, z forward). ``R``, ``t`` of a pair map a point from the left (first) camera frame into the right (second)
camera frame, X_right = R X_left + t (OpenCV stereoCalibrate convention); t in metres, so a right camera 0.12 m
to the right of the left one has t = (-0.12, 0, 0).
"""

from __future__ import annotations

import glob
import math
import os
from collections import OrderedDict
from dataclasses import dataclass, field

import cv2
import numpy as np
import yaml

__all__ = [
    'CameraCalibration',
    'read_camera_yaml',
    'write_camera_yaml',
    'read_intrinsics',
    'BoardSpec',
    'StereoBoardParams',
    'ViewReport',
    'StereoCalibrationResult',
    'find_image_pairs',
    'detect_board',
    'calibrate_stereo_board',
    'FeatureCalibParams',
    'FeatureCalibrationResult',
    'match_features',
    'refine_matches',
    'filter_horizon',
    'filter_extreme_angle',
    'filter_linearity',
    'calibrate_from_features',
    'rectify_pair',
    'horizon_disparity_offset',
    'ResolutionBudget',
    'resolution_budget',
    'TEST_C_GEOMETRY',
    'rotation_angle_deg',
]


# ====================================================================== camera_info files
@dataclass
class CameraCalibration:
    """One camera's calibration, the content of a sensor_msgs/CameraInfo."""

    width: int  # image width, px
    height: int  # image height, px
    K: np.ndarray  # 3x3 camera matrix (fx, fy, cx, cy in px)
    D: np.ndarray = field(default_factory=lambda: np.zeros(5))  # distortion coefficients (plumb_bob: k1 k2 p1 p2 k3)
    R: np.ndarray = field(default_factory=lambda: np.eye(3))  # 3x3 rectification rotation (camera -> rectified)
    P: np.ndarray | None = None  # 3x4 projection matrix of the rectified camera (px); None: [K | 0]
    distortion_model: str = 'plumb_bob'  # ROS distortion model name
    camera_name: str = 'camera'  # camera_name field of the ROS YAML

    def __post_init__(self) -> None:
        self.K = np.asarray(self.K, dtype=float).reshape(3, 3)
        self.D = np.asarray(self.D, dtype=float).ravel()
        self.R = np.asarray(self.R, dtype=float).reshape(3, 3)
        if self.P is None:
            self.P = np.hstack([self.K, np.zeros((3, 1))])
        self.P = np.asarray(self.P, dtype=float).reshape(3, 4)
        if not (self.width > 0 and self.height > 0):
            raise ValueError(f'image size must be positive, got {self.width}x{self.height}')
        if not np.all(np.isfinite(self.K)) or self.K[0, 0] <= 0 or self.K[1, 1] <= 0:
            raise ValueError(f'camera matrix needs finite, positive fx and fy, got {self.K.ravel().tolist()}')

    def camera_info(self, frame_id: str = '') -> dict:
        """Fields of sensor_msgs/CameraInfo (row-major lists)."""
        return {
            'width': int(self.width),
            'height': int(self.height),
            'distortion_model': self.distortion_model,
            'd': self.D.tolist(),
            'k': self.K.ravel().tolist(),
            'r': self.R.ravel().tolist(),
            'p': self.P.ravel().tolist(),
            'frame_id': frame_id,
        }


def _matrix_field(doc: dict, key: str, rows: int | None, cols: int | None, path: str) -> np.ndarray:
    if key not in doc:
        raise ValueError(f'{path}: missing {key!r}')
    m = doc[key]
    if not isinstance(m, dict) or 'data' not in m:
        raise ValueError(f'{path}: {key!r} must be a mapping with rows, cols, data')
    try:
        data = np.asarray(m['data'], dtype=float).ravel()
        r, c = int(m.get('rows', rows or 1)), int(m.get('cols', cols or data.size))
    except (TypeError, ValueError) as e:
        raise ValueError(f'{path}: {key!r} is not numeric ({e})') from None
    if data.size != r * c or (rows is not None and r != rows) or (cols is not None and c != cols):
        raise ValueError(
            f'{path}: {key!r} should be {rows or r}x{cols or c} but has rows={r}, cols={c}, {data.size} values'
        )
    return data.reshape(r, c)


def read_camera_yaml(path: str) -> CameraCalibration:
    """Read a ROS camera_calibration YAML file (the format camera_info_manager loads)."""
    try:
        with open(path, encoding='utf-8') as fh:
            doc = yaml.safe_load(fh)
    except OSError as e:
        raise ValueError(f'{path}: cannot read camera YAML ({e.strerror})') from None
    except yaml.YAMLError as e:
        raise ValueError(f'{path}: not valid YAML ({str(e).splitlines()[0]})') from None
    if not isinstance(doc, dict) or 'camera_matrix' not in doc:
        raise ValueError(f'{path}: not a ROS camera_calibration YAML (no camera_matrix mapping)')
    try:
        width, height = int(doc['image_width']), int(doc['image_height'])
    except (KeyError, TypeError, ValueError):
        raise ValueError(f'{path}: image_width and image_height must be integers') from None
    K = _matrix_field(doc, 'camera_matrix', 3, 3, path)
    D = (
        _matrix_field(doc, 'distortion_coefficients', None, None, path).ravel()
        if 'distortion_coefficients' in doc
        else np.zeros(5)
    )
    R = _matrix_field(doc, 'rectification_matrix', 3, 3, path) if 'rectification_matrix' in doc else np.eye(3)
    P = _matrix_field(doc, 'projection_matrix', 3, 4, path) if 'projection_matrix' in doc else None
    try:
        return CameraCalibration(
            width,
            height,
            K,
            D,
            R,
            P,
            str(doc.get('distortion_model', 'plumb_bob')),
            str(doc.get('camera_name', 'camera')),
        )
    except ValueError as e:
        raise ValueError(f'{path}: {e}') from None


def _yaml_matrix(name: str, m: np.ndarray) -> str:
    m = np.atleast_2d(np.asarray(m, dtype=float))
    data = ', '.join(f'{x:.12g}' for x in m.ravel())
    return f'{name}:\n  rows: {m.shape[0]}\n  cols: {m.shape[1]}\n  data: [{data}]\n'


def write_camera_yaml(path: str, cal: CameraCalibration) -> None:
    """Write ``cal`` as a ROS camera_calibration YAML file (readable by camera_info_manager)."""
    text = (
        f'image_width: {int(cal.width)}\nimage_height: {int(cal.height)}\ncamera_name: {cal.camera_name}\n'
        + _yaml_matrix('camera_matrix', cal.K)
        + f'distortion_model: {cal.distortion_model}\n'
        + _yaml_matrix('distortion_coefficients', cal.D.reshape(1, -1))
        + _yaml_matrix('rectification_matrix', cal.R)
        + _yaml_matrix('projection_matrix', cal.P)
    )
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write(text)


_FS_K = ('camera_matrix', 'cameraMatrix', 'K', 'M', 'M1', 'intrinsics', 'Camera_Matrix')
_FS_D = ('distortion_coefficients', 'dist_coeffs', 'distCoeffs', 'D', 'D1', 'distortion', 'Distortion_Coefficients')


def read_intrinsics(path: str) -> CameraCalibration:
    """Read one camera's intrinsics from a ROS YAML or an OpenCV FileStorage XML/YAML file.

    FileStorage keys tried: camera_matrix|cameraMatrix|K|M|M1 and distortion_coefficients|distCoeffs|D|...,
    image_width/image_height (or width/height, or image_size [w, h]).
    """
    if not os.path.isfile(path):
        raise ValueError(f'{path}: intrinsics file does not exist')
    with open(path, 'rb') as fh:
        head = fh.read(200).lstrip()
    if path.lower().endswith(('.yaml', '.yml')) and not head.startswith(b'%YAML'):
        return read_camera_yaml(path)
    try:
        fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_FORMAT_AUTO)
    except Exception:  # noqa: BLE001 -- cv2.error, or SystemError from the binding on unparsable files
        fs = None
    if fs is None or not fs.isOpened():
        raise ValueError(f'{path}: not a ROS camera YAML nor an OpenCV FileStorage file')
    try:

        def mat(keys: tuple[str, ...]) -> np.ndarray | None:
            for k in keys:
                node = fs.getNode(k)
                if not node.empty():
                    m = node.mat()
                    if m is not None:
                        return np.asarray(m, dtype=float)
            return None

        def num(keys: tuple[str, ...]) -> int | None:
            for k in keys:
                node = fs.getNode(k)
                if not node.empty() and (node.isReal() or node.isInt()):
                    return int(node.real())
            return None

        K = mat(_FS_K)
        if K is None or K.size != 9:
            raise ValueError(f'{path}: no 3x3 camera matrix (keys {", ".join(_FS_K)})')
        D = mat(_FS_D)
        w, h = num(('image_width', 'width', 'imageWidth')), num(('image_height', 'height', 'imageHeight'))
        size = mat(('image_size', 'imageSize'))
        if (w is None or h is None) and size is not None and size.size == 2:
            w, h = int(size.ravel()[0]), int(size.ravel()[1])
        if w is None or h is None:
            raise ValueError(f'{path}: no image size (image_width/image_height or image_size)')
        return CameraCalibration(w, h, K, np.zeros(5) if D is None else D.ravel())
    finally:
        fs.release()


# ====================================================================== board calibration
_DICTS = {name: getattr(cv2.aruco, name) for name in dir(cv2.aruco) if name.startswith('DICT_')}


@dataclass
class BoardSpec:
    """Calibration target. cols/rows count SQUARES (a 9x7-square chessboard has 8x6 inner corners)."""

    kind: str = 'chessboard'  # 'chessboard' or 'charuco'
    cols: int = 9  # squares along the board's x (image width when upright)
    rows: int = 7  # squares along the board's y
    square: float = 0.03  # square side, m
    marker: float | None = None  # ChArUco marker side, m (None: 0.75 * square)
    dictionary: str = 'DICT_4X4_50'  # ChArUco ArUco dictionary name (cv2.aruco.DICT_*)

    def __post_init__(self) -> None:
        if self.kind not in ('chessboard', 'charuco'):
            raise ValueError(f"board must be 'chessboard' or 'charuco', got {self.kind!r}")
        if self.cols < 3 or self.rows < 3:
            raise ValueError(f'board needs at least 3x3 squares, got {self.cols}x{self.rows}')
        if not self.square > 0:
            raise ValueError(f'square size must be > 0 m, got {self.square}')
        if self.kind == 'charuco':
            if self.marker is None:
                self.marker = 0.75 * self.square
            if not 0 < self.marker < self.square:
                raise ValueError(f'marker side must be in (0, square = {self.square}) m, got {self.marker}')
            if self.dictionary not in _DICTS:
                raise ValueError(f'unknown ArUco dictionary {self.dictionary!r}')

    @property
    def inner(self) -> tuple[int, int]:
        """Inner corners (cols - 1, rows - 1)."""
        return self.cols - 1, self.rows - 1

    def object_points(self) -> np.ndarray:
        """(N, 3) float32 board-frame corners (m, z = 0), in detection order / ChArUco id order."""
        if self.kind == 'charuco':
            return np.asarray(self.charuco_board().getChessboardCorners(), np.float32).reshape(-1, 3)
        nx, ny = self.inner
        g = np.zeros((ny * nx, 3), np.float32)
        g[:, :2] = np.mgrid[0:nx, 0:ny].T.reshape(-1, 2) * self.square
        return g

    def charuco_board(self):
        d = cv2.aruco.getPredefinedDictionary(_DICTS[self.dictionary])
        return cv2.aruco.CharucoBoard((self.cols, self.rows), self.square, self.marker, d)


@dataclass
class StereoBoardParams:
    """Tuning of :func:`calibrate_stereo_board`."""

    min_sharpness: float = 15.0  # views whose variance of the Laplacian (8-bit grey) is lower are 'blurred'
    min_charuco_corners: int = 8  # ChArUco corners both cameras must see in a view
    min_views: int = 3  # usable pairs needed
    alpha: float = 0.0  # stereoRectify free scaling: 0 = only valid pixels, 1 = all source pixels
    fix_k3: bool = True  # keep k3 = 0 (plumb_bob with 4 free terms; k3 rarely helps normal lenses)


@dataclass
class ViewReport:
    """What happened to one image pair."""

    name: str  # pair name (file stem without the left_/right_ prefix)
    used: bool  # True when the pair went into the stereo calibration
    reason: str = ''  # why it was skipped ('' when used)
    rms_left_px: float = math.nan  # reprojection RMS of this view, left camera (px)
    rms_right_px: float = math.nan  # same, right camera (px)


@dataclass
class StereoCalibrationResult:
    """Result of a board calibration: both cameras' camera_info and the pair's extrinsics."""

    left: CameraCalibration  # left camera, with R1, P1 from stereoRectify
    right: CameraCalibration  # right camera, with R2, P2 (P[0,3] = -fx*B for a horizontal rig)
    R: np.ndarray  # 3x3 rotation left -> right camera frame
    t: np.ndarray  # (3,) translation left -> right camera frame, m
    rms_px: float  # stereo RMS reprojection error over all used views, px
    rms_left_px: float  # mono calibration RMS of the left camera, px
    rms_right_px: float  # mono calibration RMS of the right camera, px
    views: list[ViewReport]  # every pair in input order

    @property
    def baseline_m(self) -> float:
        return float(np.linalg.norm(self.t))

    def to_json(self) -> dict:
        return {
            'rms_px': self.rms_px,
            'rms_left_px': self.rms_left_px,
            'rms_right_px': self.rms_right_px,
            'baseline_m': self.baseline_m,
            'R': self.R.tolist(),
            't': self.t.tolist(),
            'K_left': self.left.K.tolist(),
            'D_left': self.left.D.tolist(),
            'K_right': self.right.K.tolist(),
            'D_right': self.right.D.tolist(),
            'views': [
                {
                    'name': v.name,
                    'used': v.used,
                    'reason': v.reason,
                    'rms_left_px': None if math.isnan(v.rms_left_px) else v.rms_left_px,
                    'rms_right_px': None if math.isnan(v.rms_right_px) else v.rms_right_px,
                }
                for v in self.views
            ],
        }


_IMG_EXT = ('.png', '.jpg', '.jpeg', '.bmp', '.tif', '.tiff', '.pgm', '.ppm')


def find_image_pairs(folder: str) -> list[tuple[str, str, str]]:
    """(name, left_path, right_path) of the pairs in ``folder``, sorted by name.

    Convention: ``left_<name>.<ext>`` / ``right_<name>.<ext>`` side by side, or subfolders ``left/<name>.<ext>`` and
    ``right/<name>.<ext>``. Images without a partner are an error (a silent mismatch would shift every pair).
    """
    if not os.path.isdir(folder):
        raise ValueError(f'{folder}: image folder does not exist')

    def index(pattern_dir: str, prefix: str) -> dict[str, str]:
        out = {}
        for p in glob.glob(os.path.join(pattern_dir, prefix + '*')):
            stem, ext = os.path.splitext(os.path.basename(p))
            if ext.lower() in _IMG_EXT:
                out[stem[len(prefix) :]] = p
        return out

    if os.path.isdir(os.path.join(folder, 'left')) and os.path.isdir(os.path.join(folder, 'right')):
        left, right = index(os.path.join(folder, 'left'), ''), index(os.path.join(folder, 'right'), '')
    else:
        left, right = index(folder, 'left_'), index(folder, 'right_')
    if not left and not right:
        raise ValueError(f'{folder}: no left_*/right_* images and no left/ right/ subfolders with images')
    lonely = sorted(set(left) ^ set(right))
    if lonely:
        raise ValueError(f'{folder}: images without a partner: {", ".join(lonely[:5])}')
    return [(n, left[n], right[n]) for n in sorted(left)]


def sharpness(gray: np.ndarray) -> float:
    """Variance of the Laplacian of an 8-bit grey image (blur measure; higher = sharper)."""
    return float(cv2.Laplacian(gray, cv2.CV_64F).var())


def detect_board(gray: np.ndarray, board: BoardSpec) -> tuple[np.ndarray, np.ndarray] | None:
    """Board corners in an 8-bit grey image: (image points (N, 2) float32 px, ids (N,) int) or None.

    Chessboard: all inner corners (ids 0..N-1 in object_points order) or None; findChessboardCornersSB first,
    then findChessboardCorners + cornerSubPix. ChArUco: the interpolated corners that were found.
    """
    if board.kind == 'charuco':
        det = cv2.aruco.CharucoDetector(board.charuco_board())
        corners, ids, _, _ = det.detectBoard(gray)
        if ids is None or len(ids) == 0:
            return None
        return corners.reshape(-1, 2).astype(np.float32), ids.ravel().astype(int)
    nx, ny = board.inner
    ok, corners = cv2.findChessboardCornersSB(
        gray, (nx, ny), flags=cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_ACCURACY
    )
    if not ok:
        ok, corners = cv2.findChessboardCorners(
            gray, (nx, ny), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        )
        if not ok:
            return None
        corners = cv2.cornerSubPix(
            gray, corners, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
        )
    corners = corners.reshape(-1, 2).astype(np.float32)
    # findChessboardCorners may start at either end of a symmetric board: order so the first corner is
    # nearer the top-left of the image, which keeps both cameras' orderings identical.
    if corners[0, 0] + corners[0, 1] > corners[-1, 0] + corners[-1, 1]:
        corners = corners[::-1].copy()
    return corners, np.arange(len(corners))


def _gray(img: np.ndarray) -> np.ndarray:
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    return img


def calibrate_stereo_board(
    pairs: list[tuple[str, np.ndarray, np.ndarray]], board: BoardSpec, params: StereoBoardParams | None = None
) -> StereoCalibrationResult:
    """Zhang calibration of each camera and of the pair from (name, left image, right image) views.

    Bad views (blurred, board not found in either image, too few common ChArUco corners) are listed in
    ``views`` with the reason and skipped. Raises ValueError when image sizes differ or fewer than
    ``min_views`` pairs are usable.
    """
    p = params or StereoBoardParams()
    if not pairs:
        raise ValueError('no image pairs given')
    size = None
    objp_all = board.object_points()
    reports: list[ViewReport] = []
    obj_l, img_l, obj_r, img_r, obj_s, img_sl, img_sr, used_idx = [], [], [], [], [], [], [], []
    for name, left, right in pairs:
        gl, gr = _gray(left), _gray(right)
        for which, g in (('left', gl), ('right', gr)):
            s = (g.shape[1], g.shape[0])
            if size is None:
                size = s
            elif s != size:
                raise ValueError(
                    f'image {name} ({which}) is {s[0]}x{s[1]} but the first image is '
                    f'{size[0]}x{size[1]}: all images must have the same size'
                )
        sh = min(sharpness(gl), sharpness(gr))
        if sh < p.min_sharpness:
            reports.append(ViewReport(name, False, f'blurred (variance of Laplacian {sh:.1f} < {p.min_sharpness})'))
            continue
        dl, dr = detect_board(gl, board), detect_board(gr, board)
        if dl is None or dr is None:
            miss = ' and '.join(w for w, d in (('left', dl), ('right', dr)) if d is None)
            reports.append(ViewReport(name, False, f'board not found ({miss})'))
            continue
        min_pts = p.min_charuco_corners if board.kind == 'charuco' else 4
        # mono calibrations use every view where that camera saw the board
        for d, objs, imgs in ((dl, obj_l, img_l), (dr, obj_r, img_r)):
            if len(d[1]) >= min_pts:
                objs.append(objp_all[d[1]])
                imgs.append(d[0].reshape(-1, 1, 2))
        common, il, ir = np.intersect1d(dl[1], dr[1], return_indices=True)
        if len(common) < min_pts:
            reports.append(ViewReport(name, False, f'only {len(common)} board corners seen by both cameras'))
            continue
        obj_s.append(objp_all[common])
        img_sl.append(dl[0][il].reshape(-1, 1, 2))
        img_sr.append(dr[0][ir].reshape(-1, 1, 2))
        reports.append(ViewReport(name, True))
        used_idx.append(len(reports) - 1)
    if not used_idx:
        raise ValueError(
            f'board ({board.kind} {board.cols}x{board.rows} squares) not found in any of the {len(pairs)} views'
        )
    if len(used_idx) < p.min_views:
        raise ValueError(f'only {len(used_idx)} usable views, need at least {p.min_views}')
    flags = cv2.CALIB_FIX_K3 if p.fix_k3 else 0
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-9)
    rms_l, K1, D1, *_ = cv2.calibrateCamera(obj_l, img_l, size, None, None, flags=flags, criteria=crit)
    rms_r, K2, D2, *_ = cv2.calibrateCamera(obj_r, img_r, size, None, None, flags=flags, criteria=crit)
    out = cv2.stereoCalibrateExtended(
        obj_s, img_sl, img_sr, K1, D1, K2, D2, size, None, None, flags=cv2.CALIB_FIX_INTRINSIC, criteria=crit
    )
    rms, K1, D1, K2, D2, R, T = out[:7]
    per_view = out[-1]
    for k, i in enumerate(used_idx):
        reports[i].rms_left_px, reports[i].rms_right_px = float(per_view[k, 0]), float(per_view[k, 1])
    left, right = rectify_pair(
        CameraCalibration(size[0], size[1], K1, D1.ravel(), camera_name='left'),
        CameraCalibration(size[0], size[1], K2, D2.ravel(), camera_name='right'),
        R,
        T.ravel(),
        p.alpha,
    )
    return StereoCalibrationResult(
        left, right, np.asarray(R), T.ravel().astype(float), float(rms), float(rms_l), float(rms_r), reports
    )


def rectify_pair(
    left: CameraCalibration, right: CameraCalibration, R: np.ndarray, t: np.ndarray, alpha: float = 0.0
) -> tuple[CameraCalibration, CameraCalibration]:
    """Copies of ``left``/``right`` with R and P from cv2.stereoRectify for extrinsics (R, t left -> right, m)."""
    if (left.width, left.height) != (right.width, right.height):
        raise ValueError(f'left image is {left.width}x{left.height} but right is {right.width}x{right.height}')
    size = (left.width, left.height)
    R1, R2, P1, P2, *_ = cv2.stereoRectify(
        left.K,
        left.D,
        right.K,
        right.D,
        size,
        np.asarray(R, float),
        np.asarray(t, float).reshape(3, 1),
        flags=cv2.CALIB_ZERO_DISPARITY,
        alpha=alpha,
    )

    def mk(c: CameraCalibration, Rr: np.ndarray, Pp: np.ndarray, name: str) -> CameraCalibration:
        return CameraCalibration(c.width, c.height, c.K, c.D, Rr, Pp, c.distortion_model, name)

    return mk(left, R1, P1, left.camera_name or 'left'), mk(right, R2, P2, right.camera_name or 'right')


# ====================================================================== feature self-calibration
@dataclass
class FeatureCalibParams:
    """Tuning of :func:`calibrate_from_features` (seed 001 wide-baseline filters)."""

    detector: str = 'orb'  # 'orb' (fast), 'sift', or 'akaze' (when the OpenCV build has it)
    n_features: int = 6000  # SIFT / ORB: features kept per image
    subpixel_refine: bool = True  # refine each match by Lucas-Kanade tracking of the left patch (sub-pixel)
    subpixel_max_shift_px: float = 2.0  # matches the refinement moves further than this are dropped, px
    ratio: float = 0.8  # Lowe ratio test (best / second-best distance); <= 0: cross-check instead
    rig: str = 'horizontal'  # 'horizontal' (right camera beside the left) or 'vertical' (second below)
    horizon_margin_px: float = 3.0  # matches less than this far below the horizon (or above it) are dropped
    max_angle_dev_deg: float = 2.0  # extreme-angle filter: max deviation of the side-by-side match line angle
    #                                 from the median angle, deg
    linearity_tol_px: float = 2.0  # linearity filter: absolute residual allowed about the row-disparity fit, px
    linearity_rel_tol: float = 0.3  # ... plus this fraction of the fitted disparity (waves change the range)
    linearity_use_u: bool = True  # fit disparity = a + b v + c u (a rolled rig tilts the sea plane), else a + b v
    ransac_thresh_px: float = 0.75  # essential-matrix RANSAC threshold, px (converted to normalised units)
    ransac_prob: float = 0.9999  # RANSAC confidence
    min_matches: int = 30  # fewer matches left after the filters is an error
    horizon_prior: bool = True  # fuse the weak convergence angle with zero sea disparity on the horizon
    horizon_sigma_px: float = 3.0  # 1-sigma of the horizon row used by that prior, px


@dataclass
class FeatureCalibrationResult:
    """Rig rotation and baseline direction recovered from sea images."""

    R: np.ndarray  # 3x3 rotation left -> right camera frame
    t: np.ndarray  # (3,) translation left -> right camera frame, m (|t| = the given baseline)
    left: CameraCalibration  # left camera with R1, P1 from stereoRectify(R, t)
    right: CameraCalibration  # right camera with R2, P2
    matches_per_stage: OrderedDict[str, int]  # matches remaining after each stage, in order
    median_abs_dy_px: float  # median |dy| of the inlier matches after rectification, px
    horizon_offset_before_px: float = math.nan  # sea-plane disparity on the horizon before the convergence fix, px
    horizon_offset_px: float = math.nan  # same after it (NaN: no horizon, no fix), px
    convergence_correction_deg: float = 0.0  # rotation applied about the weak axis by the horizon prior, deg
    pts_left: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 2)))  # inlier points, px
    pts_right: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 2)))  # inlier points, px

    def to_json(self) -> dict:
        return {
            'matches_per_stage': dict(self.matches_per_stage),
            'R': self.R.tolist(),
            't': self.t.tolist(),
            'median_abs_dy_px': self.median_abs_dy_px,
            'baseline_m': float(np.linalg.norm(self.t)),
            'rotation_deg': rotation_angle_deg(self.R),
            'horizon_offset_before_px': None
            if math.isnan(self.horizon_offset_before_px)
            else self.horizon_offset_before_px,
            'horizon_offset_px': None if math.isnan(self.horizon_offset_px) else self.horizon_offset_px,
            'convergence_correction_deg': self.convergence_correction_deg,
        }


def match_features(
    left: np.ndarray, right: np.ndarray, params: FeatureCalibParams | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Matched keypoints (N, 2) px in left and right grey/colour images (ratio test or cross-check)."""
    p = params or FeatureCalibParams()
    gl, gr = _gray(left), _gray(right)
    if p.detector == 'sift':
        det, norm = cv2.SIFT_create(nfeatures=p.n_features, contrastThreshold=0.02), cv2.NORM_L2
    elif p.detector == 'orb':
        det, norm = cv2.ORB_create(nfeatures=p.n_features, fastThreshold=5), cv2.NORM_HAMMING
    elif p.detector == 'akaze':
        if not hasattr(cv2, 'AKAZE_create'):  # OpenCV 5 moved AKAZE out of the main modules
            raise ValueError('detector akaze is not in this OpenCV build (use sift or orb)')
        det, norm = cv2.AKAZE_create(threshold=2e-4), cv2.NORM_HAMMING
    else:
        raise ValueError(f"detector must be 'sift', 'orb' or 'akaze', got {p.detector!r}")
    kl, dl = det.detectAndCompute(gl, None)
    kr, dr = det.detectAndCompute(gr, None)
    if dl is None or dr is None or len(kl) < 2 or len(kr) < 2:
        return np.zeros((0, 2)), np.zeros((0, 2))
    if p.ratio > 0:
        mm = cv2.BFMatcher(norm).knnMatch(dl, dr, k=2)
        good = [m[0] for m in mm if len(m) == 2 and m[0].distance < p.ratio * m[1].distance]
    else:
        good = cv2.BFMatcher(norm, crossCheck=True).match(dl, dr)
    a = np.array([kl[m.queryIdx].pt for m in good], float).reshape(-1, 2)
    b = np.array([kr[m.trainIdx].pt for m in good], float).reshape(-1, 2)
    return a, b


def refine_matches(
    left: np.ndarray, right: np.ndarray, pl: np.ndarray, pr: np.ndarray, max_shift_px: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel right points (N, 2) and keep-mask: Lucas-Kanade tracking of each left patch into the right image,
    started at the matched position. Keypoint positions are pyramid-quantised (ORB) or blob centres (SIFT); the
    tracked position is where the patches agree best. Matches that do not converge or move more than
    ``max_shift_px`` are dropped (their descriptors matched a patch that does not look alike)."""
    if len(pl) == 0:
        return pr.copy(), np.zeros(0, bool)
    gl, gr = _gray(left), _gray(right)
    b2, st, _ = cv2.calcOpticalFlowPyrLK(
        gl,
        gr,
        pl.astype(np.float32).reshape(-1, 1, 2),
        pr.astype(np.float32).reshape(-1, 1, 2).copy(),
        winSize=(15, 15),
        maxLevel=1,
        flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01),
    )
    b2 = b2.reshape(-1, 2).astype(float)
    ok = st.ravel().astype(bool) & np.all(np.isfinite(b2), axis=1) & (np.linalg.norm(b2 - pr, axis=1) < max_shift_px)
    return b2, ok


def filter_horizon(
    pl: np.ndarray,
    pr: np.ndarray,
    horizon: tuple[float, float] | None,
    margin_px: float = 3.0,
    horizon_right: tuple[float, float] | None = None,
) -> np.ndarray:
    """Keep-mask of matches whose points both lie at least ``margin_px`` below the horizon v = slope*u + intercept
    (px; ``horizon`` in the left image, ``horizon_right`` in the right one, default the same line).

    Points above the horizon are sky (clouds move, no stereo geometry of the sea) or mismatches.
    ``horizon=None`` keeps everything.
    """
    if horizon is None:
        return np.ones(len(pl), bool)
    s, c = horizon
    s2, c2 = horizon_right if horizon_right is not None else horizon
    return (pl[:, 1] > s * pl[:, 0] + c + margin_px) & (pr[:, 1] > s2 * pr[:, 0] + c2 + margin_px)


def _side_by_side_angle(pl: np.ndarray, pr: np.ndarray, width: int, height: int, rig: str) -> np.ndarray:
    """Angle (deg) of the line joining a match when the two images are drawn side by side (horizontal rig:
    right image to the right; vertical rig: second image below), measured from the baseline direction."""
    if rig == 'horizontal':
        return np.degrees(np.arctan2(pr[:, 1] - pl[:, 1], pr[:, 0] + width - pl[:, 0]))
    return np.degrees(np.arctan2(pr[:, 0] - pl[:, 0], pr[:, 1] + height - pl[:, 1]))


def filter_extreme_angle(
    pl: np.ndarray, pr: np.ndarray, width: int, height: int, rig: str = 'horizontal', max_dev_deg: float = 2.0
) -> np.ndarray:
    """Seed 001 "extreme criterion": keep-mask of matches whose side-by-side line angle is within ``max_dev_deg``
    of the median angle. True matches run nearly parallel to the baseline (the epipolar direction); gross
    mismatches jump across the image at steep angles. The median absorbs a common pitch/roll offset."""
    if len(pl) == 0:
        return np.zeros(0, bool)
    ang = _side_by_side_angle(pl, pr, width, height, rig)
    return np.abs(ang - np.median(ang)) <= max_dev_deg


def _disparity(pl: np.ndarray, pr: np.ndarray, rig: str) -> np.ndarray:
    return pl[:, 0] - pr[:, 0] if rig == 'horizontal' else pl[:, 1] - pr[:, 1]


def filter_linearity(
    pl: np.ndarray,
    pr: np.ndarray,
    rig: str = 'horizontal',
    tol_px: float = 2.0,
    rel_tol: float = 0.3,
    use_u: bool = True,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Seed 001 "linearity criterion": on the sea plane the image row v and the disparity d are near-linear
    (both proportional to 1/range). Fit d = a + b v (+ c u) robustly (RANSAC then least squares on the inliers)
    and keep matches within tol_px + rel_tol*|fit| of it. Returns (keep-mask, coefficients (a, b, c))."""
    n = len(pl)
    if n < 4:
        return np.ones(n, bool), np.zeros(3)
    d = _disparity(pl, pr, rig)
    v = pl[:, 1] if rig == 'horizontal' else pl[:, 0]  # the "height" axis across the baseline direction
    u = pl[:, 0] if rig == 'horizontal' else pl[:, 1]
    A = np.column_stack([np.ones(n), v, u if use_u else np.zeros(n)])
    k = 3 if use_u else 2
    rng = np.random.default_rng(seed)
    best, best_n = None, -1
    for _ in range(300):
        idx = rng.choice(n, k, replace=False)
        try:
            coef = np.linalg.lstsq(A[idx, :k], d[idx], rcond=None)[0]
        except np.linalg.LinAlgError:
            continue
        fit = A[:, :k] @ coef
        inl = np.abs(d - fit) <= tol_px + rel_tol * np.abs(fit)
        if inl.sum() > best_n:
            best, best_n = inl, int(inl.sum())
    coef = np.zeros(3)
    for _ in range(3):  # refit on inliers, re-select
        coef[:k] = np.linalg.lstsq(A[best, :k], d[best], rcond=None)[0]
        fit = A @ coef
        best = np.abs(d - fit) <= tol_px + rel_tol * np.abs(fit)
        if best.sum() < k:
            break
    return best, coef


def _skew(t: np.ndarray) -> np.ndarray:
    return np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])


def _sampson(params: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    R = cv2.Rodrigues(params[:3])[0]
    th, ph = params[3], params[4]
    t = np.array([math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)])
    E = _skew(t) @ R
    h1 = np.column_stack([x1, np.ones(len(x1))])
    h2 = np.column_stack([x2, np.ones(len(x2))])
    Ex1 = h1 @ E.T
    Etx2 = h2 @ E
    num = np.sum(h2 * Ex1, axis=1)
    den = Ex1[:, 0] ** 2 + Ex1[:, 1] ** 2 + Etx2[:, 0] ** 2 + Etx2[:, 1] ** 2
    return num / np.sqrt(den + 1e-30)


def _refine_pose(R: np.ndarray, t: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares (Huber) refinement of (R, unit t) on the Sampson error of normalised matches."""
    from scipy.optimize import least_squares

    t = t / np.linalg.norm(t)
    x0 = np.concatenate([cv2.Rodrigues(R)[0].ravel(), [math.acos(np.clip(t[2], -1, 1)), math.atan2(t[1], t[0])]])
    sol = least_squares(_sampson, x0, args=(x1, x2), loss='huber', f_scale=1e-3, x_scale='jac')
    Rr = cv2.Rodrigues(sol.x[:3])[0]
    th, ph = sol.x[3], sol.x[4]
    tr = np.array([math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)])
    return Rr, tr, float(sol.cost)


def rotation_angle_deg(R: np.ndarray) -> float:
    """Angle of a rotation matrix, deg."""
    return float(np.degrees(np.linalg.norm(cv2.Rodrigues(np.asarray(R, float))[0])))


def _nominal_t(rig: str) -> np.ndarray:
    # left camera frame -> right camera frame: the right camera sits at +x (horizontal) / +y (second below)
    return np.array([-1.0, 0.0, 0.0]) if rig == 'horizontal' else np.array([0.0, -1.0, 0.0])


def calibrate_from_features(
    pairs: list[tuple[np.ndarray, np.ndarray]],
    left: CameraCalibration,
    right: CameraCalibration,
    baseline_m: float,
    params: FeatureCalibParams | None = None,
    horizons: list[tuple[float, float] | None] | str | None = 'detect',
) -> FeatureCalibrationResult:
    """Rotation and baseline direction of the pair from simultaneous (left, right) sea images.

    Per pair: match features, then (in order) drop points above the horizon, the "extreme angle" matches and
    the "linearity" outliers, and refine the rest to sub-pixel (:func:`refine_matches`); the survivors of all
    pairs are stacked for one essential matrix (RANSAC on undistorted, normalised points), cv2.recoverPose, and a
    robust Sampson-error refinement that starts from both the RANSAC pose and the nominal rig (R = I, t along the
    baseline) and keeps the better one whose t points within 45 deg of the nominal baseline direction (a
    near-planar sea admits a second, spurious solution).
    ``horizons``: 'detect' (horizon_imu HorizonDetector on each image), None (no horizon filter) or one
    (slope, intercept) per pair (px, v = slope*u + intercept, used for both images).
    """
    p = params or FeatureCalibParams()
    if p.rig not in ('horizontal', 'vertical'):
        raise ValueError(f"rig must be 'horizontal' or 'vertical', got {p.rig!r}")
    if not baseline_m > 0:
        raise ValueError(f'baseline must be > 0 m, got {baseline_m}')
    if not pairs:
        raise ValueError('no image pairs given')
    if isinstance(horizons, list) and len(horizons) != len(pairs):
        raise ValueError(f'{len(horizons)} horizons given for {len(pairs)} image pairs')
    detector = None
    if horizons == 'detect':
        from horizon_imu.horizon import HorizonDetector, HorizonParams

        detector = HorizonDetector(
            HorizonParams(temporal=False, fx=left.K[0, 0], fy=left.K[1, 1], cx=left.K[0, 2], cy=left.K[1, 2])
        )
    stages: OrderedDict[str, int] = OrderedDict(
        (k, 0) for k in ('matched', 'below_horizon', 'extreme_angle', 'linearity', 'subpixel', 'essential_inliers')
    )
    all_l, all_r, all_k, hz_left = [], [], [], []
    for i, (il, ir) in enumerate(pairs):
        gl, gr = _gray(il), _gray(ir)
        if gl.shape != gr.shape:
            raise ValueError(
                f'pair {i}: left image is {gl.shape[1]}x{gl.shape[0]} but right is {gr.shape[1]}x{gr.shape[0]}'
            )
        if (gl.shape[1], gl.shape[0]) != (left.width, left.height):
            raise ValueError(
                f'pair {i}: images are {gl.shape[1]}x{gl.shape[0]} but the intrinsics are for '
                f'{left.width}x{left.height}'
            )
        pl, pr = match_features(gl, gr, p)
        stages['matched'] += len(pl)
        hz_r = None
        if detector is not None:
            # each camera's own horizon: a pitched second camera sees it rows away from the left one
            res, res_r = detector.detect(gl), detector.detect(gr)
            hz = (res.slope, res.intercept) if res.valid else None
            hz_r = (res_r.slope, res_r.intercept) if res_r.valid else hz
            hz = hz if hz is not None else hz_r
        elif isinstance(horizons, list):
            hz = horizons[i]
        else:
            hz = None
        hz_left.append(hz)
        keep = filter_horizon(pl, pr, hz, p.horizon_margin_px, hz_r)
        pl, pr = pl[keep], pr[keep]
        stages['below_horizon'] += len(pl)
        keep = filter_extreme_angle(pl, pr, gl.shape[1], gl.shape[0], p.rig, p.max_angle_dev_deg)
        pl, pr = pl[keep], pr[keep]
        stages['extreme_angle'] += len(pl)
        keep, _ = filter_linearity(pl, pr, p.rig, p.linearity_tol_px, p.linearity_rel_tol, p.linearity_use_u)
        pl, pr = pl[keep], pr[keep]
        stages['linearity'] += len(pl)
        if p.subpixel_refine:  # after the seed filters, so that their counts describe the raw matches
            pr, keep = refine_matches(gl, gr, pl, pr, p.subpixel_max_shift_px)
            pl, pr = pl[keep], pr[keep]
        stages['subpixel'] += len(pl)
        all_l.append(pl)
        all_r.append(pr)
        all_k.append(np.full(len(pl), i))
    pl, pr, pair_k = np.vstack(all_l), np.vstack(all_r), np.concatenate(all_k)
    if len(pl) < p.min_matches:
        raise ValueError(
            f'only {len(pl)} matches left after the filters (matches per stage: '
            f'{dict(stages)}), need at least {p.min_matches}'
        )
    x1 = cv2.undistortPoints(pl.reshape(-1, 1, 2), left.K, left.D).reshape(-1, 2)
    x2 = cv2.undistortPoints(pr.reshape(-1, 1, 2), right.K, right.D).reshape(-1, 2)
    f_mean = 0.25 * (left.K[0, 0] + left.K[1, 1] + right.K[0, 0] + right.K[1, 1])
    E, mask = cv2.findEssentialMat(
        x1, x2, np.eye(3), method=cv2.RANSAC, prob=p.ransac_prob, threshold=p.ransac_thresh_px / f_mean
    )
    if E is None or E.shape != (3, 3):
        raise ValueError(f'essential matrix estimate failed on {len(pl)} matches')
    inl = mask.ravel().astype(bool)
    _, R0, t0, _ = cv2.recoverPose(E, x1[inl], x2[inl], np.eye(3))
    t_nom = _nominal_t(p.rig)
    best = None
    for Rs, ts in ((R0, t0.ravel()), (np.eye(3), t_nom)):
        Rr, tr, cost = _refine_pose(Rs, ts, x1[inl], x2[inl])
        if np.dot(tr, t_nom) < 0:  # the Sampson error does not fix the sign of t: take the nominal side
            tr = -tr
        if np.dot(tr, t_nom) < math.cos(math.radians(45.0)):
            continue
        if best is None or cost < best[2] - 1e-12:
            best = (Rr, tr, cost)
    if best is None:
        raise ValueError(
            'recovered baseline direction is more than 45 deg from the nominal '
            f'{p.rig} rig: wrong --rig or too few good matches'
        )
    R, t_unit, _ = best
    # final inliers against the refined pose (Sampson distance in px)
    res = (
        np.abs(
            _sampson(
                np.concatenate(
                    [
                        cv2.Rodrigues(R)[0].ravel(),
                        [math.acos(np.clip(t_unit[2], -1, 1)), math.atan2(t_unit[1], t_unit[0])],
                    ]
                ),
                x1,
                x2,
            )
        )
        * f_mean
    )
    inl = res <= p.ransac_thresh_px * 2.0
    stages['essential_inliers'] = int(inl.sum())
    if inl.sum() < p.min_matches:
        raise ValueError(f'only {int(inl.sum())} essential-matrix inliers, need at least {p.min_matches}')
    offset0 = offset = math.nan
    correction = 0.0
    if p.horizon_prior and any(h is not None for h in hz_left):
        R, t_unit, offset0, offset, correction = _horizon_convergence(
            left, right, R, t_unit, x1[inl], x2[inl], pl[inl], pr[inl], pair_k[inl], hz_left, p.rig, p.horizon_sigma_px
        )
    t = t_unit * baseline_m
    lc, rc = rectify_pair(left, right, R, t)
    ql = cv2.undistortPoints(pl[inl].reshape(-1, 1, 2), left.K, left.D, R=lc.R, P=lc.P).reshape(-1, 2)
    qr = cv2.undistortPoints(pr[inl].reshape(-1, 1, 2), right.K, right.D, R=rc.R, P=rc.P).reshape(-1, 2)
    axis = 1 if p.rig == 'horizontal' else 0
    med = float(np.median(np.abs(ql[:, axis] - qr[:, axis])))
    return FeatureCalibrationResult(R, t, lc, rc, stages, med, offset0, offset, correction, pl[inl], pr[inl])


def _refine_t(R: np.ndarray, t: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Unit t minimising the robust Sampson error with R held fixed."""
    from scipy.optimize import least_squares

    rv = cv2.Rodrigues(R)[0].ravel()
    t = t / np.linalg.norm(t)
    x0 = np.array([math.acos(np.clip(t[2], -1, 1)), math.atan2(t[1], t[0])])
    sol = least_squares(lambda q: _sampson(np.concatenate([rv, q]), x1, x2), x0, loss='huber', f_scale=1e-3)
    th, ph = sol.x
    tr = np.array([math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)])
    return tr if np.dot(tr, t) > 0 else -tr


def horizon_disparity_offset(
    left: CameraCalibration,
    right: CameraCalibration,
    R: np.ndarray,
    t: np.ndarray,
    pl: np.ndarray,
    pr: np.ndarray,
    pair_k: np.ndarray,
    horizons: list[tuple[float, float] | None],
    rig: str = 'horizontal',
) -> tuple[float, float]:
    """Disparity (px) that the sea-plane fit predicts ON the horizon after rectifying with (R, t), and its slope.

    For a plane seen by a rectified pair the disparity is affine in (u, v) and zero on the plane's vanishing line:
    on a flat sea d = c (v - v_horizon(u)). A non-zero intercept is a convergence error of the pair (rotation
    about the axis perpendicular to the baseline in the image plane), which epipolar geometry alone hardly sees
    because it moves points ALONG the epipolar lines. Fit d = a + c (v - v_h(u)) robustly; returns (a, c).
    Waves bias a at grazing angles (near the horizon only crests are seen, which bends the line); horizon_sigma_px
    covers it (docs/stereo.md#feature-self-calibration).
    ``horizons`` are the left-image horizons per pair (v = slope*u + intercept, raw image px).
    """
    lc, rc = rectify_pair(left, right, R, t)
    ql = cv2.undistortPoints(pl.reshape(-1, 1, 2), left.K, left.D, R=lc.R, P=lc.P).reshape(-1, 2)
    qr = cv2.undistortPoints(pr.reshape(-1, 1, 2), right.K, right.D, R=rc.R, P=rc.P).reshape(-1, 2)
    d = ql[:, 0] - qr[:, 0] if rig == 'horizontal' else ql[:, 1] - qr[:, 1]
    y = np.full(len(pl), np.nan)
    for k, hz in enumerate(horizons):
        sel = pair_k == k
        if hz is None or not sel.any():
            continue
        ends = np.array([[0.0, hz[1]], [left.width - 1.0, hz[0] * (left.width - 1.0) + hz[1]]])
        e = cv2.undistortPoints(ends.reshape(-1, 1, 2), left.K, left.D, R=lc.R, P=lc.P).reshape(-1, 2)
        s = (e[1, 1] - e[0, 1]) / (e[1, 0] - e[0, 0])
        y[sel] = ql[sel, 1] - (e[0, 1] + s * (ql[sel, 0] - e[0, 0]))
    ok = np.isfinite(y) & (y > 0)
    if ok.sum() < 10:
        return math.nan, math.nan
    A = np.column_stack([np.ones(ok.sum()), y[ok]])
    dd = d[ok]
    keep = np.ones(len(dd), bool)
    for _ in range(5):  # waves scatter the disparity about the plane: trimmed least squares
        coef = np.linalg.lstsq(A[keep], dd[keep], rcond=None)[0]
        r = dd - A @ coef
        sig = 1.4826 * np.median(np.abs(r[keep] - np.median(r[keep]))) + 1e-6
        keep = np.abs(r) < 3.0 * sig
        if keep.sum() < 10:
            break
    return float(coef[0]), float(coef[1])


def _horizon_convergence(left, right, R, t_unit, x1, x2, pl, pr, pair_k, horizons, rig, horizon_sigma_px):
    """Fuse the epipolar estimate of the convergence angle with the flat-sea horizon prior.

    delta = rotation of the pair about its weak axis (left camera y for a horizontal rig, x for a vertical one),
    t re-fitted for each delta. The horizon prior wants the delta where the sea-plane disparity on the horizon
    vanishes (Newton steps); its 1-sigma is |c| * horizon_sigma_px / |d offset / d delta| (c: disparity per row).
    The epipolar 1-sigma comes from the curvature of the Sampson cost along delta. The result is the
    inverse-variance weighted mean, so a well-conditioned rig keeps its epipolar answer and a weak one (low
    camera, short baseline, few matches) follows the horizon. Returns (R, t_unit, offset before, offset after (px),
    correction (deg)).
    """
    axis = np.array([0.0, 1.0, 0.0]) if rig == 'horizontal' else np.array([1.0, 0.0, 0.0])

    def at(delta: float):
        Rd = R @ cv2.Rodrigues(axis * delta)[0]
        td = _refine_t(Rd, t_unit, x1, x2) if delta != 0.0 else t_unit
        a, c = horizon_disparity_offset(left, right, Rd, td, pl, pr, pair_k, horizons, rig)
        r = _sampson(
            np.concatenate(
                [cv2.Rodrigues(Rd)[0].ravel(), [math.acos(np.clip(td[2], -1, 1)), math.atan2(td[1], td[0])]]
            ),
            x1,
            x2,
        )
        return Rd, td, a, c, float(np.sum(r**2))

    _, _, a0, c0, q0 = at(0.0)
    if not math.isfinite(a0):
        return R, t_unit, a0, a0, 0.0
    h = 1e-3
    _, _, a1, _, q1 = at(h)
    _, _, _, _, qm = at(-h)
    slope = (a1 - a0) / h
    if not math.isfinite(slope) or abs(slope) < 1e-6:
        return R, t_unit, a0, a0, 0.0
    # epipolar variance of delta: sigma_r^2 / curvature (cost = sum r^2, curvature = d2cost/ddelta2 / 2)
    n = len(x1)
    curv = max((q1 + qm - 2.0 * q0) / (2.0 * h * h), 1e-30)
    sig_r2 = q0 / max(n - 5, 1)
    var_e = sig_r2 / curv
    delta_h = 0.0
    a = a0
    for _ in range(4):  # Newton steps with the secant slope (the offset is nearly linear in delta)
        delta_h = float(np.clip(delta_h - a / slope, -math.radians(3.0), math.radians(3.0)))
        _, _, a, _, _ = at(delta_h)
        if not math.isfinite(a) or abs(a) < 0.01:
            break
    var_h = (abs(c0) * horizon_sigma_px / abs(slope)) ** 2 + 1e-12
    delta = delta_h * var_e / (var_e + var_h)
    if not math.isfinite(delta):
        return R, t_unit, a0, a0, 0.0
    Rd, td, a, _, _ = at(delta)
    return Rd, td, a0, a, math.degrees(delta)


# ====================================================================== resolution (seed 000, Eq. 2-5)
#: Seed 000 Test C: Canon EOS 5D Mark III movie mode 1920x1080 on a 36 mm wide sensor (18.75 um pixels) with a
#: 50 mm lens -> f = 50 / 0.01875 = 2666.7 px; baseline ~0.70 m; cameras 4 m above the still water and
#: 15 m from the farthest marker; c = 4 px; 40 mm markers.
TEST_C_GEOMETRY = {
    'distance_m': 15.0,
    'focal_px': 50.0 / (36.0 / 1920.0),
    'baseline_m': 0.70,
    'height_m': 4.0,
    'marker_m': 0.040,
    'c_px': 4,
}


@dataclass
class ResolutionBudget:
    """Seed 000 resolution of a stereo rig at each shooting distance (arrays over distance_m)."""

    distance_m: np.ndarray  # shooting distance D along the optical axis, m
    focal_px: float  # focal length f, px
    baseline_m: float  # baseline B, m
    tilt_deg: np.ndarray  # beta: angle of the camera y axis to the vertical plane through the baseline, deg
    e_xy_m: np.ndarray  # Eq. 2: pixel footprint D/f, m (per pixel)
    e_z_m: np.ndarray  # Eq. 3: depth step D^2/(B f) for one pixel of disparity, m
    e_z_lab_m: np.ndarray  # Eq. 5: vertical resolution on the water for one pixel, m
    min_marker_m: np.ndarray  # smallest marker the rig can see: c * e_xy, m
    c_px: int  # pixels a marker must span to be segmented (seed: 4)

    def to_json(self) -> dict:
        scal = lambda a: float(a[0]) if np.size(a) == 1 else np.asarray(a).tolist()  # noqa: E731
        return {
            'distance_m': scal(self.distance_m),
            'focal_px': self.focal_px,
            'baseline_m': self.baseline_m,
            'tilt_deg': scal(self.tilt_deg),
            'e_xy_m': scal(self.e_xy_m),
            'e_z_m': scal(self.e_z_m),
            'e_z_lab_m': scal(self.e_z_lab_m),
            'min_marker_m': scal(self.min_marker_m),
            'c_px': self.c_px,
        }


def resolution_budget(
    distance_m,
    focal_px: float,
    baseline_m: float,
    tilt_deg=None,
    height_m: float | None = None,
    alpha_deg: float = 0.0,
    c_px: int = 4,
) -> ResolutionBudget:
    """Seed 000 Eq. 2-5 for one or more shooting distances D (m).

    E_xy = D/f (Eq. 2), E_z = D^2/(B f) (Eq. 3), and Eq. 4 projected on the vertical:
    E_z_lab = sqrt((E_x sin a)^2 + (E_y cos b cos a)^2 + (E_z sin b cos a)^2), which for a horizontal baseline
    (a = 0) is Eq. 5: sqrt(D^2/f^2 cos^2 b + D^4/(B^2 f^2) sin^2 b). The tilt b is the camera's depression
    (b = 0 looks horizontally, then only E_y reaches the vertical). Give ``tilt_deg`` or ``height_m`` (camera above
    the water; then sin b = H / D, the optical axis hitting the water at distance D).
    """
    D = np.atleast_1d(np.asarray(distance_m, dtype=float))
    if not np.all(D > 0) or not np.all(np.isfinite(D)):
        raise ValueError(f'distances must be finite and > 0 m, got {D.tolist()}')
    if not focal_px > 0:
        raise ValueError(f'focal length must be > 0 px, got {focal_px}')
    if not baseline_m > 0:
        raise ValueError(f'baseline must be > 0 m, got {baseline_m}')
    if c_px < 1:
        raise ValueError(f'c must be >= 1 px, got {c_px}')
    if tilt_deg is not None and height_m is not None:
        raise ValueError('give the tilt or the camera height, not both')
    if height_m is not None:
        if not np.all(height_m < D):
            raise ValueError(f'camera height {height_m} m must be below every shooting distance')
        beta = np.arcsin(height_m / D)
    else:
        beta = np.radians(np.broadcast_to(np.asarray(0.0 if tilt_deg is None else tilt_deg, float), D.shape))
    a = math.radians(alpha_deg)
    e_xy = D / focal_px
    e_z = D**2 / (baseline_m * focal_px)
    e_z_lab = np.sqrt(
        (e_xy * math.sin(a)) ** 2 + (e_xy * np.cos(beta) * math.cos(a)) ** 2 + (e_z * np.sin(beta) * math.cos(a)) ** 2
    )
    return ResolutionBudget(
        D, float(focal_px), float(baseline_m), np.degrees(beta), e_xy, e_z, e_z_lab, c_px * e_xy, int(c_px)
    )
