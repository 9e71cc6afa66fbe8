"""Step 1: camera matrix K and lens distortion D from checkerboard images.

``cv2.findChessboardCorners`` + ``cv2.cornerSubPix`` per image, then
``cv2.calibrateCameraExtended`` (or ``cv2.fisheye.calibrate``) over all usable images.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
import math

import cv2
import numpy as np

from glory_vision.camera import CameraModel

from .board import find_board
from .errors import CalibrationError, format_problems
from .options import BoardSpec, CalibrationOptions


@dataclass(frozen=True)
class Intrinsics:
    """Result of the intrinsic calibration.

    Attributes:
        width, height: image size, px.
        K: 3x3 camera matrix, px.  D: distortion coefficients (ROS order).
        distortion_model: 'plumb_bob', 'rational_polynomial' or 'equidistant' (or what a
            loaded file had).
        rms_px: RMS reprojection error of all board corners, px (NaN when loaded from a file).
        focal_rel_std: estimated standard deviation of fx relative to fx (NaN when loaded).
        per_image_rms: image name -> RMS reprojection error of its corners, px.
        used: names of the images that went into the calibration.
        rejected: (name, reason) of the images that did not.
    """

    width: int
    height: int
    K: np.ndarray
    D: np.ndarray
    distortion_model: str
    rms_px: float = math.nan
    focal_rel_std: float = math.nan
    per_image_rms: dict[str, float] = field(default_factory=dict)
    used: tuple[str, ...] = ()
    rejected: tuple[tuple[str, str], ...] = ()


def calibrate_intrinsics(
    images: Iterable[tuple[str, np.ndarray]],
    board: BoardSpec,
    options: CalibrationOptions | None = None,
    size: tuple[int, int] | None = None,
    rejected: Iterable[tuple[str, str]] = (),
) -> Intrinsics:
    """K and D from named checkerboard images.

    Args:
        images: (name, image) pairs; grey, BGR or BGRA.
        board: the checkerboard (inner corners and square size in m).
        options: see :class:`CalibrationOptions`.
        size: expected (width, height) px; images of another size are rejected. Default: the
            most common size among the images.
        rejected: (name, reason) of inputs already found unusable (unreadable files), carried
            into the report and the error.

    Images without the board, or of the wrong size, are named in ``Intrinsics.rejected`` and
    skipped. Raises CalibrationError when fewer than ``min_images`` remain (naming every
    rejected image and why), or when the result does not meet the options' quality bounds.
    """
    opts = options or CalibrationOptions()
    images = list(images)
    bad: list[tuple[str, str]] = list(rejected)
    if size is None:
        shapes = [tuple(int(v) for v in img.shape[1::-1]) for _, img in images]
        if shapes:
            size = max(set(shapes), key=lambda s: (shapes.count(s), s))
    obj_list, img_list, used = _board_views(images, board, size, bad)
    if len(used) < int(opts.min_images):
        total = len(used) + len(bad)
        hint = (
            f'--board counts INNER corners ({board.cols}x{board.rows}: a board of '
            f'{board.cols + 1}x{board.rows + 1} squares); the whole board must be visible, '
            'sharp and evenly lit'
        )
        raise CalibrationError(
            f'only {len(used)} of {total} images are usable (need at least '
            f'{opts.min_images}):\n{format_problems(bad)}\n{hint}',
            bad,
        )
    assert size is not None
    width, height = int(size[0]), int(size[1])
    solve = _solve_fisheye if opts.fisheye else _solve_pinhole
    rms, K, D, rvecs, focal_rel_std, per_view = solve(obj_list, img_list, (width, height), opts)
    # Views whose corners fit much worse than the others (a corner that jumped, a bent or
    # moving board) are dropped once and named, if enough views remain.
    limit = max(float(opts.outlier_view_factor) * float(np.median(per_view)), 0.5)
    keep = [i for i, e in enumerate(per_view) if e <= limit]
    if len(keep) < len(used) and len(keep) >= int(opts.min_images):
        for i, e in enumerate(per_view):
            if e > limit:
                bad.append((used[i], f'corners fit the other views badly ({e:.2f} px RMS)'))
        used = [used[i] for i in keep]
        obj_list = [obj_list[i] for i in keep]
        img_list = [img_list[i] for i in keep]
        rms, K, D, rvecs, focal_rel_std, per_view = solve(
            obj_list, img_list, (width, height), opts
        )
    per_image = {n: float(e) for n, e in zip(used, per_view, strict=True)}
    _check_result(K, D, float(rms), rvecs, focal_rel_std, per_image, opts)
    return Intrinsics(
        width=width,
        height=height,
        K=K,
        D=D,
        distortion_model=opts.distortion_model,
        rms_px=float(rms),
        focal_rel_std=focal_rel_std,
        per_image_rms=per_image,
        used=tuple(used),
        rejected=tuple(bad),
    )


def _board_views(
    images: list[tuple[str, np.ndarray]],
    board: BoardSpec,
    size: tuple[int, int] | None,
    bad: list[tuple[str, str]],
) -> tuple[list[np.ndarray], list[np.ndarray], list[str]]:
    """The board's object points, image corners and name of every image of ``size`` (w, h)
    px that shows the board; the others appended to ``bad`` with the reason."""
    obj = board.object_points()
    obj_list: list[np.ndarray] = []
    img_list: list[np.ndarray] = []
    used: list[str] = []
    for name, img in images:
        h, w = img.shape[:2]
        if size is not None and (w, h) != tuple(size):
            bad.append((name, f'size {w}x{h} px, expected {size[0]}x{size[1]}'))
            continue
        try:
            corners = find_board(img, board)
        except CalibrationError as exc:
            bad.append((name, str(exc)))
            continue
        if corners is None:
            bad.append((name, f'no {board.cols}x{board.rows} board found'))
            continue
        obj_list.append(obj)
        img_list.append(corners.reshape(-1, 1, 2))
        used.append(name)
    return obj_list, img_list, used


def _check_result(
    K: np.ndarray,
    D: np.ndarray,
    rms: float,
    rvecs: Sequence[np.ndarray],
    focal_rel_std: float,
    per_image: dict[str, float],
    opts: CalibrationOptions,
) -> None:
    """CalibrationError (what to do in its text) unless the result converged, the board was
    tilted enough, the corners reproject within the limit and the focal length is determined
    (reprojection and focal std in px / relative)."""
    used = len(per_image)
    if not np.all(np.isfinite(K)) or not np.all(np.isfinite(D)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise CalibrationError(
            f'calibrateCamera did not converge (K = {K.tolist()}); use more images with the '
            'board tilted and in different parts of the view'
        )
    spread = _normal_spread_deg(rvecs)
    if spread < float(opts.min_tilt_spread_deg):
        raise CalibrationError(
            f'the board faces the same way in all {used} usable images (its normals '
            f'differ by at most {spread:.1f} deg, need {opts.min_tilt_spread_deg} deg): the '
            'focal length cannot be told from the distance; add images with the board tilted '
            'by 20-45 degrees towards and away from the camera in different directions'
        )
    if rms > float(opts.max_reprojection_px):
        worst = sorted(per_image.items(), key=lambda kv: -kv[1])[:5]
        raise CalibrationError(
            f'board corners reproject with {rms:.3f} px RMS (limit {opts.max_reprojection_px} '
            'px): check the square size and board dimensions, and remove blurred images; '
            f'worst images:\n{format_problems([(n, f"{e:.3f} px") for n, e in worst])}',
            [(n, f'{e:.3f} px RMS') for n, e in worst],
        )
    if not opts.fisheye and not (focal_rel_std <= float(opts.max_focal_rel_std)):
        raise CalibrationError(
            f'the {used} usable images do not determine the focal length (relative '
            f'standard deviation {focal_rel_std:.3g}, limit {opts.max_focal_rel_std}): add '
            'images with the board tilted by 20-45 degrees in different directions and '
            'covering the corners of the view'
        )


def _initial_k(width: int, height: int, focal: float) -> np.ndarray:
    return np.array(
        [[focal, 0.0, (width - 1) / 2.0], [0.0, focal, (height - 1) / 2.0], [0.0, 0.0, 1.0]]
    )


def _solve_pinhole(obj_list, img_list, size, opts):
    """cv2.calibrateCameraExtended: (rms, K, D, rvecs, focal_rel_std, per-view RMS)."""
    width, height = size
    flags = 0
    if int(opts.k_coefficients) == 2:
        flags |= cv2.CALIB_FIX_K3
    elif int(opts.k_coefficients) == 6:
        flags |= cv2.CALIB_RATIONAL_MODEL
    if opts.fix_tangential:
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
    if opts.fix_principal_point:
        flags |= cv2.CALIB_FIX_PRINCIPAL_POINT
    if opts.fix_aspect_ratio:
        flags |= cv2.CALIB_FIX_ASPECT_RATIO
    # An initial guess keeps FIX_PRINCIPAL_POINT / FIX_ASPECT_RATIO meaningful.
    k0 = _initial_k(width, height, float(max(width, height)))
    if opts.fix_principal_point or opts.fix_aspect_ratio:
        flags |= cv2.CALIB_USE_INTRINSIC_GUESS
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    n_dist = 8 if int(opts.k_coefficients) == 6 else 5
    rms, K, D, rvecs, _tvecs, std_in, _std_ex, per_view = cv2.calibrateCameraExtended(
        obj_list, img_list, (width, height), k0, np.zeros(n_dist), flags=flags, criteria=criteria
    )
    D = np.asarray(D, dtype=float).reshape(-1)[:n_dist]
    std_in = np.asarray(std_in, dtype=float).reshape(-1)
    focal_rel_std = float(std_in[0] / K[0, 0]) if std_in.size else math.nan
    return float(rms), K, D, rvecs, focal_rel_std, np.asarray(per_view).reshape(-1).tolist()


def _solve_fisheye(obj_list, img_list, size, opts):
    """cv2.fisheye.calibrate (equidistant k1..k4): (rms, K, D, rvecs, NaN, per-view RMS).

    OpenCV's fisheye calibration gives no parameter uncertainties: the focal length's
    standard deviation is NaN (the board-tilt check still applies).
    """
    width, height = size
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
    if opts.fix_principal_point:
        flags |= cv2.fisheye.CALIB_FIX_PRINCIPAL_POINT
    obj = [np.asarray(o, np.float64).reshape(-1, 1, 3) for o in obj_list]
    img = [np.asarray(i, np.float64).reshape(-1, 1, 2) for i in img_list]
    k0 = _initial_k(width, height, float(max(width, height)) / 2.0)
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    try:
        rms, K, D, rvecs, tvecs = cv2.fisheye.calibrate(
            obj, img, (width, height), k0, np.zeros(4), flags=flags, criteria=criteria
        )
    except cv2.error as exc:
        raise CalibrationError(
            f'fisheye calibration failed ({str(exc).strip().splitlines()[-1]}); use more '
            'images with the board tilted and covering the whole view'
        ) from None
    D = np.asarray(D, dtype=float).reshape(-1)
    per_view = []
    for o, i, rv, tv in zip(obj, img, rvecs, tvecs, strict=True):
        proj, _ = cv2.fisheye.projectPoints(o, rv, tv, K, D)
        per_view.append(float(np.sqrt(np.mean(np.sum((proj - i) ** 2, axis=2)))))
    return float(rms), K, D, rvecs, math.nan, per_view


def _normal_spread_deg(rvecs: Sequence[np.ndarray]) -> float:
    """Largest angle between the board normals of the views, deg."""
    normals = np.array([cv2.Rodrigues(np.asarray(r, float).reshape(3, 1))[0][:, 2] for r in rvecs])
    cosines = np.clip(normals @ normals.T, -1.0, 1.0)
    return float(np.degrees(np.arccos(cosines.min())))


def intrinsics_from_camera(model: CameraModel) -> Intrinsics:
    """The intrinsics of an existing calibration (to redo only the floor pose)."""
    return Intrinsics(
        width=model.width,
        height=model.height,
        K=np.array(model.K),
        D=np.array(model.D),
        distortion_model=model.distortion_model,
    )
