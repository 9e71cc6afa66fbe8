"""The one camera model of the Glory project: the overhead camera of paper Sec. 3.2.

A calibrated pinhole camera with lens distortion (OpenCV / ROS models) and its pose in the
``map`` frame. The tracker (``glory_vision``) and the simulator's renderer (``glory_sim``)
both use this module and the same calibration file, ``config/camera.yaml`` of this package.

File format: the ROS ``camera_calibration_parsers`` YAML (``image_width``, ``image_height``,
``camera_name``, ``camera_matrix``, ``distortion_model``, ``distortion_coefficients``,
``rectification_matrix``, ``projection_matrix``) plus the pose of the camera optical frame in
``map``::

    pose_in_map:
      position: [x, y, z]              # m, optical centre in map
      orientation_xyzw: [x, y, z, w]   # rotation camera optical frame -> map

The optical frame follows REP-103 / OpenCV: x right in the image, y down, z along the view.
Pixel coordinates follow OpenCV: the centre of the top-left pixel is (0, 0).

Images are the raw (distorted) camera images: ``K`` and ``D`` map rays to pixels of
``/camera/image_raw``. ``R`` and ``P`` (rectification, projection of the rectified image) are
carried for ``sensor_msgs/CameraInfo`` and validated, but the geometry here uses ``K``, ``D``
and the pose.

No ROS imports: nodes fill ``sensor_msgs/CameraInfo`` from :meth:`CameraModel.camera_info_fields`.

The validation of every calibration field (an error naming the field) and the reading of the
file's layout are in :mod:`glory_vision.camera_yaml`; the sphere-image geometry is in
:mod:`glory_vision.sphere_image`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
from pathlib import Path
from typing import Any

import cv2
from glory_common.rotations import matrix_to_quat_xyzw
import numpy as np
import yaml

from glory_vision import sphere_image
from glory_vision.camera_yaml import (
    DISTORTION_MODELS,
    CameraConfigError,
    check_distortion,
    check_matrix,
    check_rotation,
    model_fields,
)
from glory_vision.config_files import default_config_path
from glory_vision.sphere_image import SphereEllipse, ellipse_conic, frozen_array

__all__ = [
    'CAMERA_FRAME_ID',
    'DISTORTION_MODELS',
    'CameraConfigError',
    'CameraModel',
    'SphereEllipse',
    'default_camera_path',
    'ellipse_conic',
    'load_camera',
    'save_camera',
]

#: frame_id of the camera images and of CameraInfo.
CAMERA_FRAME_ID = 'camera_optical_frame'

# Iterations for undistortion: converge to far below a pixel even for strong distortion.
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-10)


def undistort_points(
    src: np.ndarray, K: np.ndarray, D: np.ndarray | None, model: str = 'plumb_bob'
) -> np.ndarray:
    """Pixels (N, 1, 2) -> undistorted normalized coordinates (N, 1, 2), iterated to
    convergence, on OpenCV 4.x (Ubuntu 24.04 ships 4.6) and 5.x alike.

    OpenCV 4 takes the termination criteria only through ``undistortPointsIter``; OpenCV 5
    folded them into ``undistortPoints``. ``model`` 'equidistant' is OpenCV's fisheye model.
    """
    if D is None:
        return cv2.undistortPoints(src, K, None)
    if model == 'equidistant':
        try:
            return cv2.fisheye.undistortPoints(
                src, K, D, criteria=(_UNDISTORT_CRITERIA[0], 100, 1e-12)
            )
        except (TypeError, cv2.error):
            return cv2.fisheye.undistortPoints(src, K, D)
    if hasattr(cv2, 'undistortPointsIter'):
        return cv2.undistortPointsIter(src, K, D, None, None, _UNDISTORT_CRITERIA)
    return cv2.undistortPoints(src, K, D, criteria=_UNDISTORT_CRITERIA)


# ---------------------------------------------------------------------------------------------
# The model
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CameraModel:
    """Calibrated camera and its pose in ``map``; validated at construction.

    Attributes:
        width, height: image size in px.
        K: 3x3 camera matrix of the raw image (fx, fy, cx, cy in px).
        D: distortion coefficients (length set by ``distortion_model``).
        distortion_model: 'plumb_bob', 'rational_polynomial', 'equidistant' or 'none'.
        R: 3x3 rectification matrix (identity for a monocular camera).
        P: 3x4 projection matrix of the rectified image.
        position: (3,) optical centre in map, m.
        rotation: 3x3 rotation camera optical frame -> map (columns: the camera's x, y, z axes
            expressed in map).
        camera_name: name written to the YAML.
    """

    width: int
    height: int
    K: np.ndarray
    D: np.ndarray
    distortion_model: str
    R: np.ndarray
    P: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    camera_name: str = 'overhead'
    # Derived (not arguments): world -> camera Rodrigues vector and translation for OpenCV.
    _rvec: np.ndarray = field(init=False, repr=False)
    _tvec: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        def setf(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        for name in ('width', 'height'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) <= 0:
                raise CameraConfigError(f'image_{name}: must be a positive integer, got {v!r}')
            setf(name, int(v))
        K = check_matrix('camera_matrix', self.K, (3, 3))
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise CameraConfigError(
                f'camera_matrix: focal length must be > 0 px, got fx = {K[0, 0]}, fy = {K[1, 1]}'
            )
        if not np.allclose(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0.0:
            raise CameraConfigError(
                f'camera_matrix: must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {K.tolist()}'
            )
        model, D = check_distortion(self.distortion_model, self.D)
        R = check_matrix('rectification_matrix', self.R, (3, 3))
        check_rotation('rectification_matrix', R)
        P = check_matrix('projection_matrix', self.P, (3, 4))
        if P[0, 0] <= 0 or P[1, 1] <= 0:
            raise CameraConfigError(
                f"projection_matrix: focal length must be > 0 px, got fx' = {P[0, 0]}, "
                f"fy' = {P[1, 1]}"
            )
        pos = check_matrix('pose_in_map.position', self.position, (1, 3)).reshape(3)
        rot = check_matrix('pose_in_map rotation', self.rotation, (3, 3))
        check_rotation('pose_in_map rotation (camera -> map)', rot)
        setf('K', frozen_array(K))
        setf('D', frozen_array(D))
        setf('distortion_model', model)
        setf('R', frozen_array(R))
        setf('P', frozen_array(P))
        setf('position', frozen_array(pos))
        setf('rotation', frozen_array(rot))
        setf('camera_name', str(self.camera_name))
        r_wc = rot.T  # map -> camera
        rvec, _ = cv2.Rodrigues(r_wc)
        setf('_rvec', frozen_array(rvec.reshape(3)))
        setf('_tvec', frozen_array(-r_wc @ pos))

    # ----------------------------------------------------------------------------- builders

    @classmethod
    def overhead(
        cls,
        width: int = 800,
        height: int = 600,
        focal_px: float = 440.0,
        position: Any = (0.8, 1.2, 2.6),
        yaw: float = 0.0,
        D: Any = None,
        distortion_model: str = 'plumb_bob',
        camera_name: str = 'overhead',
    ) -> CameraModel:
        """A camera looking straight down (optical axis = -z of map).

        With ``yaw = 0`` the image u axis (right) is map +y and the v axis (down) is map +x.
        ``yaw`` (rad) turns the camera about the map z axis. cx, cy = image centre.
        """
        fx = float(focal_px)
        cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
        K = np.array([[fx, 0.0, cx], [0.0, fx, cy], [0.0, 0.0, 1.0]])
        c, s = math.cos(yaw), math.sin(yaw)
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        down = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        if D is None:
            D = np.zeros(DISTORTION_MODELS.get(distortion_model, (0,))[0])
        P = np.hstack([K, np.zeros((3, 1))])
        return cls(
            width=width,
            height=height,
            K=K,
            D=np.asarray(D, dtype=float),
            distortion_model=distortion_model,
            R=np.eye(3),
            P=P,
            position=np.asarray(position, dtype=float),
            rotation=rz @ down,
            camera_name=camera_name,
        )

    # ----------------------------------------------------------------------------- properties

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def has_distortion(self) -> bool:
        return bool(self.D.size and np.any(self.D != 0.0))

    @property
    def quat_xyzw(self) -> np.ndarray:
        """Orientation camera -> map as a quaternion (x, y, z, w)."""
        return matrix_to_quat_xyzw(self.rotation)

    # ----------------------------------------------------------------------------- geometry

    def map_to_camera(self, points_map: Any) -> np.ndarray:
        """Points (N, 3) in map (m) -> points (N, 3) in the camera optical frame (m)."""
        p = np.asarray(points_map, dtype=float).reshape(-1, 3)
        return (p - self.position) @ self.rotation

    def project(self, points_map: Any) -> np.ndarray:
        """Project points (N, 3) in map (m) to raw-image pixels (N, 2), lens distortion included.

        Points at or behind the camera's plane z_cam <= 0 give NaN. Pixels may lie outside
        the image; check with :meth:`in_image`.
        """
        p = np.asarray(points_map, dtype=float).reshape(-1, 3)
        out = np.full((p.shape[0], 2), np.nan)
        if p.shape[0] == 0:
            return out
        zc = self.map_to_camera(p)[:, 2]
        ok = zc > 1e-9
        if not np.any(ok):
            return out
        obj = np.ascontiguousarray(p[ok].reshape(-1, 1, 3))
        if self.distortion_model == 'equidistant':
            img, _ = cv2.fisheye.projectPoints(
                obj, self._rvec.reshape(3, 1), self._tvec.reshape(3, 1), self.K, self.D
            )
        else:
            D = self.D if self.D.size else np.zeros(5)
            img, _ = cv2.projectPoints(
                obj, self._rvec.reshape(3, 1), self._tvec.reshape(3, 1), self.K, D
            )
        out[ok] = img.reshape(-1, 2)
        return out

    def undistort_normalized(self, pixels: Any) -> np.ndarray:
        """Raw-image pixels (N, 2) -> undistorted normalized coordinates (N, 2) (x/z, y/z)."""
        px = np.asarray(pixels, dtype=float).reshape(-1, 2)
        if px.shape[0] == 0:
            return np.zeros((0, 2))
        src = np.ascontiguousarray(px.reshape(-1, 1, 2))
        D = self.D if self.has_distortion else None
        return undistort_points(src, self.K, D, self.distortion_model).reshape(-1, 2)

    def undistort_pixels(self, pixels: Any) -> np.ndarray:
        """Raw-image pixels (N, 2) -> pixels (N, 2) of the ideal pinhole K (distortion removed).

        Fit ellipses to silhouette points in these coordinates: there a sphere's image is
        exactly the conic of :meth:`sphere_conic`.
        """
        xy = self.undistort_normalized(pixels)
        return xy @ self.K[:2, :2].T + self.K[:2, 2]

    def pixel_rays(self, pixels: Any) -> tuple[np.ndarray, np.ndarray]:
        """Rays through raw-image pixels (N, 2).

        Returns (origin (3,), dirs (N, 3)): the optical centre and unit ray directions, both in
        map (m, unitless). Lens distortion is removed with cv2.undistortPoints.
        """
        xy = self.undistort_normalized(pixels)
        d = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return self.position.copy(), d @ self.rotation.T

    def pixels_to_plane(self, pixels: Any, z: float) -> np.ndarray:
        """Intersect the rays of pixels (N, 2) with the horizontal plane z (m) -> (N, 3) in map.

        The tracker uses z = R (0.29 m), the plane of the ball centre, not the floor (see the
        parallax note in docs/camera.md). Rays parallel to the plane or pointing away from it
        give NaN.
        """
        o, d = self.pixel_rays(pixels)
        out = np.full(d.shape, np.nan)
        dz = d[:, 2]
        with np.errstate(divide='ignore', invalid='ignore'):
            t = (float(z) - o[2]) / dz
        ok = (np.abs(dz) > 1e-12) & (t > 0)
        out[ok] = o + t[ok, None] * d[ok]
        return out

    def in_image(self, pixels: Any, margin: float = 0.0) -> np.ndarray:
        """Boolean (N,): pixel inside the image area (edges at -0.5 and W-0.5), with margin px."""
        px = np.asarray(pixels, dtype=float).reshape(-1, 2)
        with np.errstate(invalid='ignore'):
            return (
                (px[:, 0] >= -0.5 + margin)
                & (px[:, 0] <= self.width - 0.5 - margin)
                & (px[:, 1] >= -0.5 + margin)
                & (px[:, 1] <= self.height - 0.5 - margin)
            )

    # ----------------------------------------------------------------------------- spheres
    # The geometry is in glory_vision.sphere_image; these are its functions as methods.

    def sphere_outline(self, center_map: Any, radius: float, n: int = 64) -> np.ndarray:
        """Pixels (n, 2) of a sphere's silhouette: :func:`sphere_image.sphere_outline`."""
        return sphere_image.sphere_outline(self, center_map, radius, n)

    def sphere_conic(self, center_map: Any, radius: float) -> np.ndarray:
        """3x3 conic of a sphere's image: :func:`sphere_image.sphere_conic`."""
        return sphere_image.sphere_conic(self, center_map, radius)

    def sphere_ellipse(self, center_map: Any, radius: float) -> sphere_image.SphereEllipse:
        """The ellipse a sphere projects to: :func:`sphere_image.sphere_ellipse`."""
        return sphere_image.sphere_ellipse(self, center_map, radius)

    def sphere_from_conic(
        self, conic: Any, radius: float, plane_z: float | None = None
    ) -> np.ndarray:
        """Centre of a sphere from its image: :func:`sphere_image.sphere_from_conic`."""
        return sphere_image.sphere_from_conic(self, conic, radius, plane_z)

    # ----------------------------------------------------------------------------- ROS / YAML

    def camera_info_fields(self) -> dict[str, Any]:
        """Fields of sensor_msgs/CameraInfo: width, height, distortion_model, d, k, r, p.

        Plain Python lists/ints/str, ready for ``setattr(msg, key, value)``. The header's
        frame_id is :data:`CAMERA_FRAME_ID`. A model 'none' is written as 'plumb_bob' with
        five zero coefficients (the ROS convention for an ideal camera).
        """
        model, d = self.distortion_model, self.D.tolist()
        if model == 'none':
            model, d = 'plumb_bob', [0.0] * 5
        return {
            'width': self.width,
            'height': self.height,
            'distortion_model': model,
            'd': [float(v) for v in d],
            'k': [float(v) for v in self.K.reshape(-1)],
            'r': [float(v) for v in self.R.reshape(-1)],
            'p': [float(v) for v in self.P.reshape(-1)],
        }

    def to_yaml_dict(self) -> dict[str, Any]:
        """The calibration as a dict in the camera_calibration_parsers layout + pose_in_map."""

        def mat(a: np.ndarray, rows: int, cols: int) -> dict[str, Any]:
            return {'rows': rows, 'cols': cols, 'data': [float(v) for v in a.reshape(-1)]}

        return {
            'image_width': self.width,
            'image_height': self.height,
            'camera_name': self.camera_name,
            'camera_matrix': mat(self.K, 3, 3),
            'distortion_model': self.distortion_model,
            'distortion_coefficients': mat(self.D, 1, int(self.D.size)),
            'rectification_matrix': mat(self.R, 3, 3),
            'projection_matrix': mat(self.P, 3, 4),
            'pose_in_map': {
                'position': [float(v) for v in self.position],
                'orientation_xyzw': [float(v) for v in self.quat_xyzw],
            },
        }

    @classmethod
    def from_yaml_dict(cls, data: Any) -> CameraModel:
        """Build and validate a model from the YAML dict (see the module docstring)."""
        return cls(**model_fields(data))


# ---------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------


def default_camera_path() -> Path:
    """Path of the package's config/camera.yaml (source tree first, then the share dir)."""
    return default_config_path('camera.yaml', 'camera calibration')


def load_camera(path: str | os.PathLike | None = None) -> CameraModel:
    """Load and validate a calibration YAML (default: this package's config/camera.yaml).

    Raises FileNotFoundError for a missing file and CameraConfigError (a ValueError) naming
    the file, the field and the value for anything invalid.
    """
    p = Path(path) if path is not None else default_camera_path()
    if not p.is_file():
        raise FileNotFoundError(f'camera calibration file not found: {p}')
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise CameraConfigError(f'{p}: not valid YAML: {exc}') from exc
    except UnicodeDecodeError as exc:
        raise CameraConfigError(f'{p}: not a text file: {exc}') from exc
    try:
        return CameraModel.from_yaml_dict(data)
    except CameraConfigError as exc:
        raise CameraConfigError(f'{p}: {exc}') from exc


def save_camera(model: CameraModel, path: str | os.PathLike) -> None:
    """Write the calibration YAML (camera_calibration_parsers layout + pose_in_map)."""
    text = yaml.safe_dump(model.to_yaml_dict(), sort_keys=False, default_flow_style=None)
    Path(path).write_text(text)
