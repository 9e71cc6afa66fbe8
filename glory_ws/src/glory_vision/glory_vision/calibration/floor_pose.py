"""Step 2: the pose of the camera optical frame in ``map`` from the floor points.

``cv2.solvePnPGeneric`` (IPPE for coplanar points, SQPnP otherwise) refined with
``cv2.solvePnPRefineLM``, the camera kept on the upper side of the floor; and the
:class:`~glory_vision.camera.CameraModel` made of both steps.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from glory_vision.camera import CameraModel, undistort_points

from .errors import CalibrationError, format_problems
from .floor_points import FloorPoint, check_floor_points
from .intrinsics import Intrinsics
from .options import CalibrationOptions


@dataclass(frozen=True)
class FloorPose:
    """Camera pose from the floor points.

    Attributes:
        position: (3,) optical centre in map, m.
        rotation: 3x3 rotation camera optical frame -> map.
        rms_px: RMS reprojection error of the floor points, px.
        residuals_px: (N,) reprojection error of each point, px, in input order.
        names: the points' names, in input order.
        position_std: (3,) standard deviation of ``position``, m, from the fit's Jacobian with
            a pixel noise of max(fitted residual, ``CalibrationOptions.pixel_noise_px``).
    """

    position: np.ndarray
    rotation: np.ndarray
    rms_px: float
    residuals_px: np.ndarray
    names: tuple[str, ...]
    position_std: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))


def project_points(
    obj: np.ndarray, rvec: np.ndarray, tvec: np.ndarray, K: np.ndarray, D: np.ndarray, model: str
) -> np.ndarray:
    """Pixels (N, 2) of the points ``obj`` (N, 3; m) under the map->camera pose (rvec, tvec)
    and the lens (K, D, distortion ``model``; 'equidistant' is OpenCV's fisheye)."""
    o = np.ascontiguousarray(obj.reshape(-1, 1, 3), dtype=np.float64)
    if model == 'equidistant':
        img, _ = cv2.fisheye.projectPoints(o, rvec.reshape(3, 1), tvec.reshape(3, 1), K, D)
    else:
        img, _ = cv2.projectPoints(o, rvec, tvec, K, D if D.size else None)
    return img.reshape(-1, 2)


def _solve_pose(
    xyz: np.ndarray, uv: np.ndarray, K: np.ndarray, D: np.ndarray, model: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(rvec, tvec, residuals px) of the map->camera pose with the camera above the points."""
    # Work in undistorted normalized coordinates so that every distortion model fits.
    src = np.ascontiguousarray(uv.reshape(-1, 1, 2), dtype=np.float64)
    lens = D if model == 'equidistant' or (D.size and np.any(D != 0)) else None
    norm = undistort_points(src, K, lens, model)
    norm = norm.reshape(-1, 2)
    # Pixel-scaled undistorted points with K (pinhole): solve and refine in px units.
    und_px = norm * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    und_px[:, 0] += K[0, 1] * norm[:, 1]
    obj = np.ascontiguousarray(xyz, dtype=np.float64)
    img = np.ascontiguousarray(und_px, dtype=np.float64)
    coplanar = np.linalg.svd(obj - obj.mean(axis=0), compute_uv=False)[2] < 1e-6
    # Candidates from more than one solver: each can fail or return NaN on some geometry.
    methods = [cv2.SOLVEPNP_IPPE, cv2.SOLVEPNP_SQPNP] if coplanar else [cv2.SOLVEPNP_SQPNP]
    methods.append(cv2.SOLVEPNP_ITERATIVE)
    rvecs, tvecs = [], []
    for method in methods:
        try:
            _n, rv_m, tv_m, _err = cv2.solvePnPGeneric(obj, img, K, None, flags=method)
        except cv2.error:
            continue
        rvecs.extend(rv_m)
        tvecs.extend(tv_m)
    best = None
    top = float(obj[:, 2].max())
    for rv, tv in zip(rvecs, tvecs, strict=True):
        rv, tv = np.asarray(rv, float).reshape(3, 1), np.asarray(tv, float).reshape(3, 1)
        if not (np.all(np.isfinite(rv)) and np.all(np.isfinite(tv))):
            continue
        rv_r, tv_r = cv2.solvePnPRefineLM(obj, img, K, None, rv.copy(), tv.copy())
        if np.all(np.isfinite(rv_r)) and np.all(np.isfinite(tv_r)):
            rv, tv = rv_r, tv_r
        r_wc, _ = cv2.Rodrigues(rv)
        cam = (-r_wc.T @ tv).reshape(3)
        depth = (obj @ r_wc.T + tv.reshape(1, 3))[:, 2]
        if cam[2] <= top or np.any(depth <= 0):
            continue  # camera below the floor or points behind it: the mirror solution
        res = np.linalg.norm(project_points(obj, rv, tv, K, D, model) - uv, axis=1)
        rms = float(np.sqrt(np.mean(res**2)))
        if best is None or rms < best[0]:
            best = (rms, rv, tv, res)
    if best is None:
        return None
    return best[1], best[2], best[3]


def estimate_floor_pose(
    intrinsics: Intrinsics,
    points: Sequence[FloorPoint],
    options: CalibrationOptions | None = None,
) -> FloorPose:
    """Pose of the camera optical frame in map from marked floor points (solvePnP).

    Raises CalibrationError for bad points (see :func:`check_floor_points`), when no pose puts
    the camera above the floor with every point in front of it, and when the points do not fit
    a single pose within ``max_floor_rms_px`` (naming the point that fits worst, found by
    leaving each point out in turn when there are five or more).
    """
    opts = options or CalibrationOptions()
    check_floor_points(points, intrinsics.width, intrinsics.height, opts)
    K = np.asarray(intrinsics.K, dtype=float)
    D = np.asarray(intrinsics.D, dtype=float).reshape(-1)
    model = intrinsics.distortion_model
    xyz = np.array([pt.map_xyz for pt in points], dtype=float)
    uv = np.array([pt.pixel for pt in points], dtype=float)
    names = tuple(pt.name for pt in points)
    sol = _solve_pose(xyz, uv, K, D, model)
    if sol is None:
        raise CalibrationError(
            f'no camera pose above the floor fits the points {", ".join(names)}: check that '
            'each pixel belongs to its map point (x, y in m, map frame) and u, v are not swapped'
        )
    rvec, tvec, res = sol
    rms = float(np.sqrt(np.mean(res**2)))
    if rms > float(opts.max_floor_rms_px):
        culprit = ''
        if len(points) >= 5:
            gains = []
            for i in range(len(points)):
                keep = np.arange(len(points)) != i
                s = _solve_pose(xyz[keep], uv[keep], K, D, model)
                if s is not None:
                    gains.append((float(np.sqrt(np.mean(s[2] ** 2))), i))
            if gains:
                r_wo, i = min(gains)
                culprit = (
                    f'; without {names[i]} the others fit with {r_wo:.2f} px: '
                    f'check {names[i]} first'
                )
        table = [(n, f'{e:.2f} px') for n, e in zip(names, res, strict=True)]
        raise CalibrationError(
            f'the floor points do not fit one camera pose: {rms:.2f} px RMS (limit '
            f'{opts.max_floor_rms_px} px){culprit}\nresiduals:\n{format_problems(table, 50)}',
            table,
        )
    r_wc, _ = cv2.Rodrigues(rvec)
    position = (-r_wc.T @ tvec).reshape(3)
    dof = 2 * len(points) - 6
    sigma = max(
        float(np.sqrt(np.sum(res**2) / dof)) if dof > 0 else 0.0, float(opts.pixel_noise_px)
    )
    return FloorPose(
        position=position,
        rotation=r_wc.T.copy(),
        rms_px=rms,
        residuals_px=res,
        names=names,
        position_std=_position_std(xyz, rvec, position, K, D, model, sigma),
    )


def _position_std(
    xyz: np.ndarray,
    rvec: np.ndarray,
    position: np.ndarray,
    K: np.ndarray,
    D: np.ndarray,
    model: str,
    sigma_px: float,
) -> np.ndarray:
    """Std (3,) of the camera position, m: sigma^2 (J^T J)^-1 over (rvec, position)."""

    def pixels(theta: np.ndarray) -> np.ndarray:
        rv = theta[:3].reshape(3, 1)
        r, _ = cv2.Rodrigues(rv)
        tv = (-r @ theta[3:]).reshape(3, 1)
        return project_points(xyz, rv, tv, K, D, model).reshape(-1)

    theta0 = np.concatenate([np.asarray(rvec, float).reshape(3), np.asarray(position, float)])
    J = np.empty((2 * len(xyz), 6))
    for k in range(6):
        h = 1e-6 if k < 3 else 1e-6 * max(1.0, float(np.abs(position).max()))
        e = np.zeros(6)
        e[k] = h
        J[:, k] = (pixels(theta0 + e) - pixels(theta0 - e)) / (2 * h)
    try:
        cov = np.linalg.inv(J.T @ J) * sigma_px**2
    except np.linalg.LinAlgError:
        return np.full(3, np.inf)
    return np.sqrt(np.clip(np.diag(cov)[3:], 0.0, None))


def make_camera_model(
    intrinsics: Intrinsics, pose: FloorPose, camera_name: str = 'overhead'
) -> CameraModel:
    """The shared CameraModel: K, D, R = I, P as ROS's monocular calibrator writes it.

    P is ``cv2.getOptimalNewCameraMatrix(K, D, size, alpha=0)`` for the rectified image (for
    image_proc on a real install); the project's geometry uses K, D and the pose.
    """
    K = np.asarray(intrinsics.K, dtype=float)
    D = np.asarray(intrinsics.D, dtype=float).reshape(-1)
    size = (int(intrinsics.width), int(intrinsics.height))
    if intrinsics.distortion_model == 'equidistant':
        new_k = cv2.fisheye.estimateNewCameraMatrixForUndistortRectify(
            K, D, size, np.eye(3), balance=0.0
        )
    elif D.size and np.any(D != 0):
        new_k, _roi = cv2.getOptimalNewCameraMatrix(K, D, size, 0.0, size)
    else:
        new_k = K.copy()
    P = np.hstack([np.asarray(new_k, dtype=float), np.zeros((3, 1))])
    return CameraModel(
        width=size[0],
        height=size[1],
        K=K,
        D=D,
        distortion_model=intrinsics.distortion_model,
        R=np.eye(3),
        P=P,
        position=np.asarray(pose.position, dtype=float),
        rotation=np.asarray(pose.rotation, dtype=float),
        camera_name=camera_name,
    )
