"""The image of a sphere through the camera model: its silhouette, its conic, its centre.

A sphere seen from the optical centre is bounded by a circular cone tangent to it; in the
undistorted pinhole image (K) that cone is a conic (an ellipse for a sphere entirely in front of
the camera), whose centre is NOT the projection of the sphere's centre. The tracker fits the
cone itself (glory_vision.detect); these functions are the exact references (the renderer's
tests, the tracker's region of interest) and the inverse, a sphere's centre from its conic.

``camera`` is a :class:`glory_vision.camera.CameraModel` (its methods of the same names call
these). Lengths in m (map frame), pixels in OpenCV convention, angles in rad.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import math
from typing import Any

import numpy as np

__all__ = [
    'SphereEllipse',
    'ellipse_conic',
    'sphere_camera',
    'sphere_conic',
    'sphere_ellipse',
    'sphere_from_conic',
    'sphere_outline',
]


def frozen_array(a: Any) -> np.ndarray:
    """``a`` as a read-only float array (the frozen results' arrays)."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class SphereEllipse:
    """The exact image of a sphere under the undistorted pinhole: an ellipse (a conic).

    ``center`` (px) is the centre of the ellipse, which is NOT the projection of the sphere's
    centre (that is ``center_projection``); ``semi_axes`` (px) = (major, minor);
    ``angle`` (rad) of the major axis from the image u axis (towards v);
    ``conic`` the 3x3 symmetric matrix Q with h^T Q h = 0 on the outline, < 0 inside
    (h = (u, v, 1)).
    """

    center: np.ndarray
    semi_axes: tuple[float, float]
    angle: float
    conic: np.ndarray
    center_projection: np.ndarray

    @property
    def area(self) -> float:
        """Area in px^2."""
        return math.pi * self.semi_axes[0] * self.semi_axes[1]

    def points(self, n: int = 64) -> np.ndarray:
        """n points (n, 2) on the ellipse, px."""
        t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
        a, b = self.semi_axes
        c, s = math.cos(self.angle), math.sin(self.angle)
        x, y = a * np.cos(t), b * np.sin(t)
        return np.stack([self.center[0] + c * x - s * y, self.center[1] + s * x + c * y], axis=1)


def sphere_camera(camera: Any, center_map: Any, radius: float) -> tuple[np.ndarray, float]:
    c = camera.map_to_camera(np.asarray(center_map, dtype=float).reshape(1, 3))[0]
    r = float(radius)
    if not r > 0:
        raise ValueError(f'sphere radius must be > 0 m, got {radius}')
    if float(c @ c) <= r * r:
        raise ValueError(f'the camera at {camera.position.tolist()} is inside the sphere')
    return c, r


def sphere_outline(camera: Any, center_map: Any, radius: float, n: int = 64) -> np.ndarray:
    """Pixels (n, 2) of the sphere's silhouette (occluding contour), distortion included.

    The contour is the circle of tangent points seen from the optical centre; each point
    is projected with ``camera.project``. Points behind the camera give NaN.
    """
    c_map = np.asarray(center_map, dtype=float).reshape(3)
    sphere_camera(camera, c_map, radius)
    r = float(radius)
    v = camera.position - c_map
    L = float(np.linalg.norm(v))
    u = v / L
    # Tangent circle: centre C + u r^2/L, radius r sqrt(L^2 - r^2)/L, in the plane normal u.
    cc = c_map + u * (r * r / L)
    rho = r * math.sqrt(L * L - r * r) / L
    a = _cross(u, (1.0, 0.0, 0.0) if abs(u[0]) < 0.9 else (0.0, 1.0, 0.0))
    a /= np.linalg.norm(a)
    b = _cross(u, a)
    cos_t, sin_t = _circle(int(n))
    pts = cc + rho * (cos_t * a + sin_t * b)
    return camera.project(pts)


def _cross(p: Any, q: Any) -> np.ndarray:
    """p x q of two 3-vectors (np.cross costs ten times more on one pair)."""
    return np.array(
        [p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0]]
    )


@lru_cache(maxsize=16)
def _circle(n: int) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin (n, 1) of n angles evenly around the circle from 0 (read-only)."""
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    c, s = np.cos(t)[:, None], np.sin(t)[:, None]
    c.flags.writeable = s.flags.writeable = False
    return c, s


def sphere_conic(camera: Any, center_map: Any, radius: float) -> np.ndarray:
    """3x3 conic Q of the sphere's image (undistorted pinhole, K): h^T Q h = 0 on it.

    Tangent cone at the optical centre: (d.c)^2 = |d|^2 (|c|^2 - r^2) with d = K^-1 h.
    Sign: h^T Q h < 0 inside the silhouette.
    """
    c, r = sphere_camera(camera, center_map, radius)
    kinv = np.linalg.inv(camera.K)
    m = (float(c @ c) - r * r) * np.eye(3) - np.outer(c, c)
    q = kinv.T @ m @ kinv
    return q / np.max(np.abs(q))


def sphere_ellipse(camera: Any, center_map: Any, radius: float) -> SphereEllipse:
    """The ellipse that the sphere projects to in the undistorted pinhole image (K only).

    Requires the whole sphere in front of the camera (z_cam > radius); raises ValueError
    otherwise (the silhouette is then a parabola or hyperbola). For a distorted camera use
    :func:`sphere_outline` for the raw image.
    """
    c, r = sphere_camera(camera, center_map, radius)
    if c[2] <= r:
        raise ValueError(
            f'sphere at z_cam = {c[2]:.3f} m with radius {r} m is not entirely in front of '
            'the camera: its image is not an ellipse'
        )
    q = sphere_conic(camera, center_map, radius)
    m = q[:2, :2]
    x0 = np.linalg.solve(m, -q[:2, 2])
    f0 = float(q[2, 2] + q[:2, 2] @ x0)
    w, vecs = np.linalg.eigh(m)  # ascending: smallest eigenvalue -> major axis
    if not (w[0] > 0 and f0 < 0):
        raise ValueError('sphere image is not a real ellipse (degenerate geometry)')
    a, b = math.sqrt(-f0 / w[0]), math.sqrt(-f0 / w[1])
    major = vecs[:, 0]
    angle = math.atan2(major[1], major[0])
    angle = (angle + math.pi / 2) % math.pi - math.pi / 2
    cp = camera.K @ (c / c[2])
    return SphereEllipse(
        center=frozen_array(x0),
        semi_axes=(a, b),
        angle=angle,
        conic=frozen_array(q),
        center_projection=frozen_array(cp[:2]),
    )


def sphere_from_conic(
    camera: Any, conic: Any, radius: float, plane_z: float | None = None
) -> np.ndarray:
    """Centre (3,) in map of a sphere of known radius whose image is ``conic``.

    ``conic`` is a 3x3 conic in undistorted pinhole pixels (from :func:`sphere_conic`, or
    :func:`ellipse_conic` of an ellipse fitted to ``camera.undistort_pixels`` of the
    silhouette; any scale and sign). The tangent cone K^T Q K has one eigenvalue of the
    other sign: its eigenvector is the direction to the sphere centre. With ``plane_z``
    the centre is where that ray meets the plane z = plane_z (the tracker: z = R, the most
    robust); without, the distance follows from the cone's opening,
    L = r sqrt(1 + 1/rho) with rho = -lambda_axis / lambda_perp. Raises ValueError if the
    conic is not the image of a sphere in front of the camera.
    """
    q = np.asarray(conic, dtype=float)
    if q.shape != (3, 3) or not np.all(np.isfinite(q)):
        raise ValueError(f'conic: expected a finite 3x3 matrix, got {np.shape(conic)}')
    m = camera.K.T @ q @ camera.K
    m = 0.5 * (m + m.T)
    w, v = np.linalg.eigh(m)
    if np.sum(w > 0) == 1:  # normalise the sign: two positive, one negative
        w, v = -w[::-1], v[:, ::-1]
    if not (w[0] < 0 < w[1] and w[2] > 0):
        raise ValueError(f'conic is not the image of a sphere (cone eigenvalues {w})')
    axis = v[:, 0] if v[2, 0] > 0 else -v[:, 0]
    d_map = camera.rotation @ axis
    if plane_z is not None:
        if abs(d_map[2]) < 1e-12:
            raise ValueError('the ray to the sphere centre is parallel to the plane')
        t = (float(plane_z) - camera.position[2]) / d_map[2]
        if t <= 0:
            raise ValueError(f'the plane z = {plane_z} is behind the ray to the sphere')
        return camera.position + t * d_map
    rho = -w[0] / (0.5 * (w[1] + w[2]))
    L = float(radius) * math.sqrt(1.0 + 1.0 / rho)
    return camera.position + L * d_map


def ellipse_conic(center: Any, semi_axes: Any, angle: float) -> np.ndarray:
    """3x3 conic (< 0 inside) of an ellipse: centre (px), semi-axes (a, b) px, angle rad.

    For ``cv2.fitEllipse`` output ((cx, cy), (w, h), deg) use
    ``ellipse_conic((cx, cy), (w / 2, h / 2), math.radians(deg))``.
    """
    c = np.asarray(center, dtype=float).reshape(2)
    a, b = (float(v) for v in semi_axes)
    if not (a > 0 and b > 0):
        raise ValueError(f'ellipse semi-axes must be > 0, got {semi_axes}')
    cs, sn = math.cos(angle), math.sin(angle)
    rot = np.array([[cs, -sn], [sn, cs]])
    A = rot @ np.diag([1.0 / (a * a), 1.0 / (b * b)]) @ rot.T
    q = np.empty((3, 3))
    q[:2, :2] = A
    q[:2, 2] = q[2, :2] = -A @ c
    q[2, 2] = float(c @ A @ c) - 1.0
    return q
