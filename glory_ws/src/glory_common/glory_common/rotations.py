"""Rotations: the one home of every quaternion, matrix and rotation-vector conversion.

Conventions, in every name:
- ``wxyz``: a quaternion (w, x, y, z), the model's order (glory_sim, scenarios, robot files);
- ``xyzw``: a quaternion (x, y, z, w), the ROS message order (geometry_msgs/Quaternion);
- a matrix is a 3x3 rotation that maps body (``base_link``) vectors to map vectors;
- a rotation vector (``rotvec``) is axis * angle [rad].

The ``quat_wxyz_*`` functions take and return plain-float tuples: the dynamic model calls them
every 10 ms step and numpy's call overhead on 3-vectors costs ten times the arithmetic.
The matrix conversions return numpy arrays. A zero or non-finite quaternion is a ValueError
everywhere (a caller that wants a fallback catches it and says so).
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import Any

import numpy as np

Vec3 = tuple[float, float, float]
QuatWxyz = tuple[float, float, float, float]
QuatXyzw = tuple[float, float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

IDENTITY_WXYZ: QuatWxyz = (1.0, 0.0, 0.0, 0.0)


def _norm4(q: Sequence[float]) -> tuple[float, float, float, float, float]:
    a, b, c, d = (float(v) for v in q)
    n = math.sqrt(a * a + b * b + c * c + d * d)
    if not math.isfinite(n) or n < 1e-12:
        raise ValueError(f'quaternion {tuple(q)} has zero or non-finite norm ({n})')
    return a / n, b / n, c / n, d / n, n


# ------------------------------------------------------------------ (w, x, y, z), plain floats


def quat_wxyz_normalize(q: Sequence[float]) -> QuatWxyz:
    """Unit quaternion (w, x, y, z); ValueError for a zero or non-finite one."""
    w, x, y, z, _ = _norm4(q)
    return (w, x, y, z)


def quat_wxyz_multiply(a: Sequence[float], b: Sequence[float]) -> QuatWxyz:
    """Hamilton product a * b of (w, x, y, z) quaternions (apply b first, then a)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_wxyz_from_axis_angle(axis: Sequence[float], angle_rad: float) -> QuatWxyz:
    """(w, x, y, z) of a rotation by ``angle_rad`` about ``axis`` (normalised here)."""
    ax, ay, az = (float(c) for c in axis)
    n = math.sqrt(ax * ax + ay * ay + az * az)
    if n < 1e-15:
        return IDENTITY_WXYZ
    s = math.sin(0.5 * angle_rad) / n
    return (math.cos(0.5 * angle_rad), ax * s, ay * s, az * s)


def quat_wxyz_from_rotvec(theta: Sequence[float]) -> QuatWxyz:
    """exp of the rotation vector theta [rad] as (w, x, y, z)."""
    tx, ty, tz = theta
    a = math.sqrt(tx * tx + ty * ty + tz * tz)
    if a < 1e-8:
        s = 0.5 - a * a / 48.0
        return (1.0 - a * a / 8.0, tx * s, ty * s, tz * s)
    s = math.sin(0.5 * a) / a
    return (math.cos(0.5 * a), tx * s, ty * s, tz * s)


def quat_wxyz_to_matrix_tuple(q: Sequence[float]) -> Mat3:
    """Rotation matrix (rows, plain floats) of a unit (w, x, y, z) quaternion."""
    w, x, y, z = q
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


def quat_wxyz_rotate(q: Sequence[float], v: Sequence[float]) -> Vec3:
    """Body vector v expressed in the map frame, q a unit (w, x, y, z) quaternion."""
    r = quat_wxyz_to_matrix_tuple(q)
    return (
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    )


def quat_wxyz_rotate_inverse(q: Sequence[float], v: Sequence[float]) -> Vec3:
    """Map vector v expressed in the body frame, q a unit (w, x, y, z) quaternion."""
    r = quat_wxyz_to_matrix_tuple(q)
    return (
        r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
        r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
        r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
    )


# ------------------------------------------------------------------------------ conversions


def quat_wxyz_to_xyzw(q: Sequence[float]) -> QuatXyzw:
    """(w, x, y, z) -> (x, y, z, w)."""
    return (float(q[1]), float(q[2]), float(q[3]), float(q[0]))


def quat_xyzw_to_wxyz(q: Sequence[float]) -> QuatWxyz:
    """(x, y, z, w) -> (w, x, y, z)."""
    return (float(q[3]), float(q[0]), float(q[1]), float(q[2]))


def quat_wxyz_to_matrix(q: Sequence[float]) -> np.ndarray:
    """Rotation matrix of a (w, x, y, z) quaternion (normalised here; ValueError if zero)."""
    w, x, y, z, _ = _norm4(q)
    return np.array(quat_wxyz_to_matrix_tuple((w, x, y, z)))


def quat_xyzw_to_matrix(q: Sequence[float]) -> np.ndarray:
    """Rotation matrix of a ROS (x, y, z, w) quaternion (normalised; ValueError if zero)."""
    return quat_wxyz_to_matrix(quat_xyzw_to_wxyz(q))


def matrix_to_quat_xyzw(R: Any) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (Shepperd's method)."""
    m = np.asarray(R, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x = 0.25 * s, (m[2, 1] - m[1, 2]) / s
        y, z = (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x = (m[2, 1] - m[1, 2]) / s, 0.25 * s
        y, z = (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s
        y, z = 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s
        y, z = (m[1, 2] + m[2, 1]) / s, 0.25 * s
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def matrix_to_quat_wxyz(R: Any) -> QuatWxyz:
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix."""
    x, y, z, w = matrix_to_quat_xyzw(R)
    return (float(w), float(x), float(y), float(z))


def rotvec_to_matrix(theta: Any) -> np.ndarray:
    """Rotation matrix exp([theta]x) of a rotation vector [rad] (Rodrigues' formula)."""
    tx, ty, tz = (float(v) for v in np.asarray(theta, dtype=float).reshape(3))
    a2 = tx * tx + ty * ty + tz * tz
    if a2 < 1e-24:
        return np.eye(3)
    a = math.sqrt(a2)
    s = math.sin(a) / a
    c = (1.0 - math.cos(a)) / a2
    return np.array(
        [
            [1.0 - c * (ty * ty + tz * tz), c * tx * ty - s * tz, c * tx * tz + s * ty],
            [c * tx * ty + s * tz, 1.0 - c * (tx * tx + tz * tz), c * ty * tz - s * tx],
            [c * tx * tz - s * ty, c * ty * tz + s * tx, 1.0 - c * (tx * tx + ty * ty)],
        ]
    )


def matrix_to_rotvec(R: Any) -> np.ndarray:
    """Rotation vector [rad] of a rotation matrix (the log map), angle in [0, pi]."""
    Rm = np.asarray(R, dtype=float)
    c = max(-1.0, min(1.0, 0.5 * (float(np.trace(Rm)) - 1.0)))
    a = math.acos(c)
    w = np.array([Rm[2, 1] - Rm[1, 2], Rm[0, 2] - Rm[2, 0], Rm[1, 0] - Rm[0, 1]])
    if a < 1e-9:
        return 0.5 * w
    if a > math.pi - 1e-6:
        # Near pi the antisymmetric part vanishes: the axis from the symmetric part.
        B = 0.5 * (Rm + np.eye(3))
        k = np.sqrt(np.clip(np.diag(B), 0.0, None))
        i = int(np.argmax(k))
        k = B[i] / max(k[i], 1e-12)
        return a * k / np.linalg.norm(k)
    return a * w / (2.0 * math.sin(a))


def rotation_angle(A: Any, B: Any) -> float:
    """Angle [rad] of the rotation A^T B: the angle between two orientations."""
    c = (float(np.trace(np.asarray(A).T @ np.asarray(B))) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, c)))


# ------------------------------------------------------------------------- yaw and rolling


def yaw_to_quat_xyzw(yaw_rad: float) -> QuatXyzw:
    """(x, y, z, w) of a rotation by ``yaw_rad`` about the map's z axis (REP-103)."""
    return (0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0))


def matrix_yaw(R: Any) -> float:
    """Yaw [rad] of a rotation (ZYX convention): atan2(R[1, 0], R[0, 0])."""
    return math.atan2(float(R[1][0]), float(R[0][0]))


def rolling_rotvec(displacement_xy: Sequence[float], radius_m: float) -> Vec3:
    """Rotation vector [rad] of a ball of radius ``radius_m`` rolling without slip.

    No slip (paper Sec. 4.5): v = omega x (R e_z), so a floor displacement d turns the ball by
    (-d_y / R, d_x / R, 0) in the map frame; spin about the vertical is not visible in a track
    and is taken as zero.
    """
    dx, dy = float(displacement_xy[0]), float(displacement_xy[1])
    return (-dy / radius_m, dx / radius_m, 0.0)


def rolling_rotation(displacement_xy: Sequence[float], radius_m: float) -> np.ndarray:
    """Rotation matrix (map frame, left-multiplied) of a no-slip roll by ``displacement_xy``."""
    return rotvec_to_matrix(rolling_rotvec(displacement_xy, radius_m))
