"""Synthetic board views and floor points, for tests and for checking the pipeline end to end
without a camera: exact renders of the checkerboard through a known lens."""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import cv2
import numpy as np

from glory_vision.camera import CameraModel, undistort_points

from .errors import CalibrationError
from .floor_points import FloorPoint
from .floor_pose import project_points
from .options import BoardSpec


@lru_cache(maxsize=4)
def _normalized_rays(
    k: tuple[float, ...], d: tuple[float, ...], width: int, height: int, ss: int, model: str
) -> np.ndarray:
    """Undistorted normalized (x, y) of each sub-pixel centre of an ss-times supersampled image."""
    K = np.array(k).reshape(3, 3)
    D = np.array(d)
    u = (np.arange(width * ss) + 0.5) / ss - 0.5
    v = (np.arange(height * ss) + 0.5) / ss - 0.5
    uu, vv = np.meshgrid(u, v)
    px = np.stack([uu.ravel(), vv.ravel()], axis=1).reshape(-1, 1, 2)
    lens = D if model == 'equidistant' or (D.size and np.any(D != 0)) else None
    n = undistort_points(px, K, lens, model)
    n = n.reshape(height * ss, width * ss, 2).astype(np.float64)
    n.setflags(write=False)
    return n


def render_board_image(
    K: np.ndarray,
    D: np.ndarray,
    rvec: np.ndarray,
    tvec: np.ndarray,
    board: BoardSpec,
    size: tuple[int, int],
    texel_per_square: int = 64,
    supersample: int = 2,
    background: int = 96,
    distortion_model: str = 'plumb_bob',
) -> np.ndarray:
    """A grey image (height, width) uint8 of the board seen by a camera (K, D of
    ``distortion_model``: plumb_bob, rational_polynomial or equidistant), board -> camera pose
    (rvec, tvec), the board's white margin included.

    Each output (sub-)pixel is undistorted to its ray, the ray is intersected with the board
    plane (homography of the pose), and the checkerboard texture is sampled there with
    cv2.remap; ``supersample`` x ``supersample`` sub-pixels are averaged (cv2.INTER_AREA), so
    edges are anti-aliased like a real sensor's. The board's first inner corner is the board
    frame origin, as in :meth:`BoardSpec.object_points`.
    """
    width, height = int(size[0]), int(size[1])
    ss = int(supersample)
    tps = int(texel_per_square)
    n = _normalized_rays(
        tuple(np.asarray(K, float).ravel()),
        tuple(np.asarray(D, float).ravel()),
        width,
        height,
        ss,
        str(distortion_model),
    )
    r, _ = cv2.Rodrigues(np.asarray(rvec, dtype=float).reshape(3, 1))
    hom = np.column_stack([r[:, 0], r[:, 1], np.asarray(tvec, dtype=float).reshape(3)])
    hinv = np.linalg.inv(hom)
    x, y = n[..., 0], n[..., 1]
    bx = hinv[0, 0] * x + hinv[0, 1] * y + hinv[0, 2]
    by = hinv[1, 0] * x + hinv[1, 1] * y + hinv[1, 2]
    bw = hinv[2, 0] * x + hinv[2, 1] * y + hinv[2, 2]
    # (x, y, 1) * depth = hom @ (bx, by, 1): bw = 1 / depth, so bw <= 0 is behind the camera.
    behind = bw <= 0
    with np.errstate(divide='ignore', invalid='ignore'):
        bx, by = bx / bw, by / bw
    margin = 1  # white border, in squares, around the (cols + 1) x (rows + 1) squares
    nx, ny = board.cols + 1 + 2 * margin, board.rows + 1 + 2 * margin
    squares = (np.add.outer(np.arange(ny), np.arange(nx)) % 2).astype(np.uint8) * 255
    squares[:margin, :] = squares[-margin:, :] = 255
    squares[:, :margin] = squares[:, -margin:] = 255
    tex = np.kron(squares, np.ones((tps, tps), np.uint8))
    off = 1 + margin  # board corner (0, 0) lies off squares from the texture's edge
    map_x = ((bx / board.square + off) * tps - 0.5).astype(np.float32)
    map_y = ((by / board.square + off) * tps - 0.5).astype(np.float32)
    map_x[behind | ~np.isfinite(map_x)] = -1e6
    map_y[behind | ~np.isfinite(map_y)] = -1e6
    big = cv2.remap(
        tex,
        map_x,
        map_y,
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=int(background),
    )
    if ss == 1:
        return big
    return cv2.resize(big, (width, height), interpolation=cv2.INTER_AREA)


def board_view_poses(
    K: np.ndarray,
    D: np.ndarray,
    board: BoardSpec,
    size: tuple[int, int],
    n: int,
    seed: int = 0,
    distance: tuple[float, float] = (0.55, 0.9),
    max_tilt: float = 0.6,
    distortion_model: str = 'plumb_bob',
) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` board -> camera poses (rvec, tvec) of a good calibration set, seeded.

    The board's centre is aimed at points spread over the image (centre, corners, edges),
    tilted up to ``max_tilt`` rad about two axes and turned about its normal, at a distance in
    ``distance`` (m); every pose keeps the whole board with its white margin inside the image.
    """
    rng = np.random.default_rng(seed)
    K = np.asarray(K, dtype=float)
    D = np.asarray(D, dtype=float)
    width, height = int(size[0]), int(size[1])
    obj = board.object_points().astype(float)
    centre = obj.mean(axis=0)
    s = board.square
    outline = np.array(
        [
            [-2 * s, -2 * s, 0.0],
            [(board.cols + 1) * s, -2 * s, 0.0],
            [-2 * s, (board.rows + 1) * s, 0.0],
            [(board.cols + 1) * s, (board.rows + 1) * s, 0.0],
        ]
    )
    aims = [(0.5, 0.5), (0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)]
    aims += [(0.5, 0.25), (0.5, 0.75), (0.2, 0.5), (0.8, 0.5), (0.4, 0.4), (0.6, 0.6)]
    poses: list[tuple[np.ndarray, np.ndarray]] = []
    k = 0
    while len(poses) < int(n):
        fu, fv = aims[k % len(aims)]
        k += 1
        for _ in range(200):
            ax, ay = rng.uniform(-max_tilt, max_tilt, 2)
            az = rng.uniform(-0.4, 0.4)
            z = rng.uniform(*distance)
            r_tilt, _ = cv2.Rodrigues(np.array([ax, ay, 0.0]))
            r_turn, _ = cv2.Rodrigues(np.array([0.0, 0.0, az]))
            r = r_tilt @ r_turn
            ray = np.linalg.solve(K, [fu * width, fv * height, 1.0])
            t = ray * z - r @ centre
            rvec, _ = cv2.Rodrigues(r)
            px = project_points(outline, rvec, t.reshape(3, 1), K, D, str(distortion_model))
            inside = (px[:, 0] > 5) & (px[:, 0] < width - 5) & (px[:, 1] > 5)
            inside &= px[:, 1] < height - 5
            if np.all(inside) and float(r[:, 2] @ t) > 0:
                poses.append((rvec.reshape(3), t.reshape(3)))
                break
        else:
            raise CalibrationError(
                f'no board pose at {distance} m fits the {width}x{height} image; '
                'change the distance range or the board'
            )
    return poses


def mounted_camera(
    K: np.ndarray,
    D: np.ndarray,
    size: tuple[int, int] = (800, 600),
    position: Sequence[float] = (0.8, 1.2, 2.6),
    yaw_rad: float = 0.2,
    tilt_rotvec: Sequence[float] = (0.03, -0.02, 0.0),
) -> CameraModel:
    """A known mounted camera for tests: looking down from ``position`` (m), turned ``yaw_rad``
    about z and tilted by ``tilt_rotvec`` (rad, about 2 deg by default)."""
    down = CameraModel.overhead(width=size[0], height=size[1], position=position, yaw=yaw_rad)
    tilt, _ = cv2.Rodrigues(np.asarray(tilt_rotvec, dtype=float))
    K = np.asarray(K, dtype=float)
    return CameraModel(
        width=size[0],
        height=size[1],
        K=K,
        D=np.asarray(D, dtype=float),
        distortion_model='plumb_bob',
        R=np.eye(3),
        P=np.hstack([K, np.zeros((3, 1))]),
        position=np.asarray(position, dtype=float),
        rotation=tilt @ down.rotation,
    )


def floor_grid(n: int = 5) -> np.ndarray:
    """n x n marked floor points (z = 0) over the arena and its margin, m."""
    xs = np.linspace(-0.3, 1.9, n)
    ys = np.linspace(-0.5, 2.9, n)
    return np.array([[x, y, 0.0] for x in xs for y in ys])


def seen_floor_points(
    camera: CameraModel, xyz: np.ndarray, noise_px: float, seed: int
) -> list[FloorPoint]:
    """Floor points ``xyz`` (N, 3) as the camera sees them, with Gaussian pixel noise (px).

    Raises ValueError when one of them is not in view (a test set-up error).
    """
    px = camera.project(xyz)
    if not np.all(camera.in_image(px, margin=5)):
        raise ValueError('the synthetic floor points must be in view')
    px = px + np.random.default_rng(seed).normal(0.0, noise_px, px.shape)
    return [
        FloorPoint(f'm{i}', tuple(p), tuple(q))
        for i, (p, q) in enumerate(zip(xyz, px, strict=True))
    ]
