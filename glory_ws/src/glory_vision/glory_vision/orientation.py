"""Orientation of the Glory ball from its two red stripes (no ROS imports).

The stripes are two perpendicular great circles with unit normals n_a, n_b in the body frame
(``glory_vision.ball``). With the ball's rotation R (body -> map), a shell point with unit
direction u (map, from the centre) is on stripe k when u . (R n_k) ~ 0.

Steps:

1. Red pixels inside the silhouette are turned into rays (camera model) and intersected with
   the sphere of radius R at the estimated centre; points seen at grazing incidence (near the
   limb, where a pixel spans a long arc) are dropped. This gives unit vectors u_i.
2. Fit: without a usable reference, RANSAC finds the first circle's normal from point pairs
   (m = u_i x u_j), the second from one point and perpendicularity (m_b = m_a x u_k). When
   the second stripe has no support it lies near the limb, so its normal is taken as the
   direction perpendicular to m_a closest to the vertical. Then an ICP-like Gauss-Newton
   refinement on the rotation group: each point is assigned to the nearer circle and the
   small rotation delta minimising sum (u_i . (m_c + delta x m_c))^2 is applied.
3. Symmetry: two identical perpendicular great circles look the same under 8 rotations of
   the body (the dihedral group D4: quarter turns about n_a x n_b and half turns about n_a,
   n_b and the diagonals). A single image cannot tell them apart. The estimate is snapped to
   the member nearest a reference rotation: the previous estimate propagated with the rolling
   motion of the track (no slip: omega = (-v_y / R, v_x / R, 0)), or a prior given from
   outside (e.g. the planner's model). Without any reference the result is the member
   nearest the identity (a convention) and flagged ``resolved=False``.

Angles in rad, lengths in m.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import cv2
from glory_common.params import setting, validate_fields
from glory_common.rotations import matrix_yaw, rotation_angle, rotvec_to_matrix
import numpy as np

__all__ = [
    'OrientationEstimate',
    'StripeOptions',
    'fit_stripes',
    'snap_to_reference',
    'stripe_points',
    'stripe_vectors_in',
    'symmetry_group',
]


@dataclass(frozen=True)
class StripeOptions:
    """Options of the stripe orientation fit.

    Each field is a parameter of the tracker node (``stripes.<name>``); ranges enforced here.
    """

    enabled: bool = setting(True, 'estimate the orientation from the stripes at all')
    max_points: int = setting(150, 'red pixels used at most per frame (evenly subsampled)', min=6)
    min_points: int = setting(25, 'fewer usable red points than this: no estimate', min=6)
    max_incidence_deg: float = setting(
        72.0,
        'points seen under a larger angle between the view ray and the shell normal are dropped',
        unit='deg',
        min=0.0,
        max=90.0,
        min_open=True,
        max_open=True,
    )
    inlier_factor: float = setting(
        1.8,
        'a point is on a stripe when its angle to the great circle is below inlier_factor * '
        '(half width angle of the stripe)',
        min=0.0,
        min_open=True,
    )
    ransac_pairs: int = setting(96, 'RANSAC hypotheses for the first circle', min=1)
    ransac_points: int = setting(48, 'RANSAC hypotheses for the second circle', min=1)
    icp_iterations: int = setting(4, 'refinement iterations', min=0)
    min_circle_points: int = setting(12, 'support needed to call a stripe visible', min=1)
    max_reference_deg: float = setting(
        40.0,
        'a fit from the reference that ends further than this from it is redone from scratch '
        '(RANSAC)',
        unit='deg',
        min=0.0,
        max=180.0,
        min_open=True,
    )
    min_confidence: float = setting(
        0.4,
        'below this the orientation is reported as yaw only or not known',
        min=0.0,
        max=1.0,
    )
    seed: int = setting(1, 'seed of the RANSAC sampling (deterministic results)', min=0)

    def __post_init__(self) -> None:
        validate_fields(self)
        if self.max_points < self.min_points:
            raise ValueError(
                f'need min_points <= max_points, got {self.min_points}, {self.max_points}'
            )


@dataclass
class OrientationEstimate:
    """Stripe orientation of one frame.

    Attributes:
        rotation: 3x3 rotation body -> map.
        confidence: 0..1.
        yaw: rotation about the vertical, atan2(R[1, 0], R[0, 0]), rad.
        n_points: red shell points used.
        support: points on stripe a and on stripe b.
        resolved: the 8-fold stripe symmetry was resolved with a reference.
        rms: RMS angle of the inliers to their great circle, rad.
    """

    rotation: np.ndarray
    confidence: float
    yaw: float
    n_points: int
    support: tuple[int, int]
    resolved: bool
    rms: float


# ---------------------------------------------------------------------------------- rotations


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) (or broadcastable (3,)) arrays; cheaper than np.cross."""
    a = np.asarray(a)
    b = np.asarray(b)
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _body_basis(normals: np.ndarray) -> np.ndarray:
    a = np.asarray(normals[0], dtype=float)
    b = np.asarray(normals[1], dtype=float)
    return np.column_stack([a, b, np.cross(a, b)])


def symmetry_group(normals: np.ndarray) -> list[np.ndarray]:
    """The 8 body rotations S that map the two stripes onto themselves (R and R S look alike).

    Built in the basis (n_a, n_b, n_a x n_b): quarter turns about the third axis, and half
    turns about n_a, n_b and the two diagonals.
    """
    B = _body_basis(normals)
    mats = []
    for s in (
        np.diag([1.0, 1.0, 1.0]),
        np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
        np.diag([-1.0, -1.0, 1.0]),
        np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
        np.diag([1.0, -1.0, -1.0]),
        np.diag([-1.0, 1.0, -1.0]),
        np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
        np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
    ):
        mats.append(B @ s @ B.T)
    return mats


def snap_to_reference(
    R: np.ndarray, reference: np.ndarray, group: list[np.ndarray]
) -> tuple[np.ndarray, float]:
    """The member R S (S in the symmetry group) nearest ``reference``, and its angle to it."""
    best, best_ang = R, math.inf
    for S in group:
        cand = R @ S
        ang = rotation_angle(cand, reference)
        if ang < best_ang:
            best, best_ang = cand, ang
    return best, best_ang


# ---------------------------------------------------------------------------------- points


def stripe_points(
    pixels: np.ndarray,
    camera: Any,
    center: np.ndarray,
    radius: float,
    max_incidence_deg: float = 72.0,
) -> np.ndarray:
    """Unit vectors (N, 3) in map from the ball centre to the shell points seen at ``pixels``.

    Ray-sphere intersection (front side) with the sphere of ``radius`` (m) at ``center``
    (m); pixels whose ray misses the sphere or meets it at more than ``max_incidence_deg``
    from the shell normal are dropped.
    """
    if pixels.shape[0] == 0:
        return np.zeros((0, 3))
    o, d = camera.pixel_rays(pixels)
    oc = o - np.asarray(center, dtype=float)
    b = d @ oc
    c = float(oc @ oc) - radius * radius
    disc = b * b - c
    ok = disc > 0
    t = -b[ok] - np.sqrt(disc[ok])
    n = (oc + t[:, None] * d[ok]) / radius
    cos_inc = -np.einsum('ij,ij->i', d[ok], n)
    keep = cos_inc > math.cos(math.radians(max_incidence_deg))
    n = n[keep]
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def stripe_vectors_in(
    mask: np.ndarray,
    offset: tuple[int, int],
    camera: Any,
    center: np.ndarray,
    radius: float,
    options: StripeOptions,
) -> np.ndarray:
    """:func:`stripe_points` of the stripe pixels of ``mask`` (uint8, an ROI whose top-left
    pixel is ``offset`` (x0, y0) in the image): at most ``options.max_points`` of them, evenly
    subsampled; (0, 3) when there are none."""
    nz = cv2.findNonZero(mask)  # (N, 1, 2) x, y; far cheaper than np.nonzero
    if nz is None:
        return np.zeros((0, 3))
    nz = nz.reshape(-1, 2)
    m = options.max_points
    if nz.shape[0] > m:
        nz = nz[(np.arange(m) * (nz.shape[0] / m)).astype(int)]
    px = (nz + np.array(offset)).astype(float)
    return stripe_points(px, camera, center, radius, options.max_incidence_deg)


# ---------------------------------------------------------------------------------- fit


def _icp(
    U: np.ndarray,
    R: np.ndarray,
    normals: np.ndarray,
    tol: float,
    iterations: int,
    first_tol: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Refine R so that every point lies on its nearer great circle.

    Points within ``tol`` (sine of the angle) of their circle count; the first iteration uses
    ``first_tol`` when given (a wider capture range). Returns (R, assignment (N,) 0/1,
    signed sines (N,) to the assigned circle), the last two for the returned R.
    """
    na, nb = normals
    for it in range(iterations):
        tol_it = first_tol if (it == 0 and first_tol is not None) else tol
        ma, mb = R @ na, R @ nb
        sa, sb = U @ ma, U @ mb
        to_a = np.abs(sa) <= np.abs(sb)
        s = np.where(to_a, sa, sb)
        inl = np.abs(s) < tol_it
        if np.count_nonzero(inl) < 6:
            break
        m = np.where(to_a[:, None], ma, mb)
        J = _cross(m[inl], U[inl])
        JtJ = J.T @ J
        A = JtJ + (1e-4 * float(np.trace(JtJ)) + 1e-9) * np.eye(3)
        delta = -np.linalg.solve(A, J.T @ s[inl])
        R = rotvec_to_matrix(delta) @ R
        if float(np.linalg.norm(delta)) < 2e-4:  # 0.01 deg
            break
    ma, mb = R @ na, R @ nb
    sa, sb = U @ ma, U @ mb
    to_a = np.abs(sa) <= np.abs(sb)
    return R, np.where(to_a, 0, 1), np.where(to_a, sa, sb)


def _ransac(
    U: np.ndarray,
    normals: np.ndarray,
    tol: float,
    opt: StripeOptions,
    rng: np.random.Generator,
    view: np.ndarray,
) -> np.ndarray | None:
    """Initial rotation from scratch (one of the 8 symmetric solutions)."""
    n = U.shape[0]
    i = rng.integers(0, n, opt.ransac_pairs)
    j = rng.integers(0, n, opt.ransac_pairs)
    M = _cross(U[i], U[j])
    norm = np.linalg.norm(M, axis=1)
    good = norm > 0.15
    if not np.any(good):
        return None
    M = M[good] / norm[good, None]
    counts = np.count_nonzero(np.abs(U @ M.T) < tol, axis=0)
    m1 = M[int(np.argmax(counts))]
    rest = U[np.abs(U @ m1) >= tol]
    m2 = None
    if rest.shape[0] >= opt.min_circle_points:
        k = rng.integers(0, rest.shape[0], opt.ransac_points)
        M2 = _cross(m1, rest[k])
        norm2 = np.linalg.norm(M2, axis=1)
        good2 = norm2 > 0.3
        if np.any(good2):
            M2 = M2[good2] / norm2[good2, None]
            c2 = np.count_nonzero(np.abs(rest @ M2.T) < tol, axis=0)
            if int(c2.max()) >= opt.min_circle_points:
                m2 = M2[int(np.argmax(c2))]
    if m2 is None:
        # The second stripe is not seen: it runs near the limb, so its normal is near the
        # direction towards the camera.
        m2 = view - (view @ m1) * m1
        if np.linalg.norm(m2) < 1e-6:
            m2 = np.cross(m1, [1.0, 0.0, 0.0])
        m2 /= np.linalg.norm(m2)
    m2 = m2 - (m2 @ m1) * m1
    m2 /= np.linalg.norm(m2)
    # R maps the body basis (n_a, n_b, n_a x n_b) onto (m1, m2, m1 x m2).
    Bm = np.column_stack([m1, m2, np.cross(m1, m2)])
    return Bm @ _body_basis(normals).T


def fit_stripes(
    U: np.ndarray,
    normals: np.ndarray,
    half_width_angle: float,
    options: StripeOptions | None = None,
    reference: np.ndarray | None = None,
    group: list[np.ndarray] | None = None,
    view: np.ndarray | None = None,
) -> OrientationEstimate | None:
    """Fit the ball's rotation to unit shell vectors U (N, 3) of red (stripe) points.

    Args:
        U: unit vectors from the centre to stripe points, map frame.
        normals: (2, 3) stripe normals n_a, n_b in the body frame.
        half_width_angle: half width of a stripe as an angle at the centre, rad.
        options: fit options.
        reference: rotation the result should be near (the symmetry is resolved with it), or
            None (the result is one of the 8 symmetric solutions, ``resolved`` False).
        group: the symmetry group (computed from ``normals`` when None).
        view: unit vector from the ball centre towards the camera (default: up); a stripe
            that is not seen is assumed to run along the limb, its normal along ``view``.
    Returns None when there are too few points.
    """
    opt = options or StripeOptions()
    if U.shape[0] < opt.min_points:
        return None
    normals = np.asarray(normals, dtype=float)
    group = group if group is not None else symmetry_group(normals)
    tol = math.sin(opt.inlier_factor * half_width_angle)
    R = None
    from_reference = False
    if reference is not None:
        R, assign, s = _icp(U, reference, normals, tol, opt.icp_iterations + 1, 2.0 * tol)
        inl = float(np.count_nonzero(np.abs(s) < tol)) / U.shape[0]
        if rotation_angle(R, reference) > math.radians(opt.max_reference_deg) or inl < 0.6:
            R = None
        else:
            from_reference = True  # within 40 deg of the reference: its own nearest member
    if R is None:
        rng = np.random.default_rng(opt.seed)
        v = np.array([0.0, 0.0, 1.0]) if view is None else np.asarray(view, dtype=float)
        R0 = _ransac(U, normals, tol, opt, rng, v / np.linalg.norm(v))
        if R0 is None:
            return None
        R, _, _ = _icp(U, R0, normals, 2.0 * tol, opt.icp_iterations)
        R, _, _ = _icp(U, R, normals, tol, opt.icp_iterations)
    # Without a reference the canonical member is the one nearest the identity.
    if not from_reference:
        R, _ = snap_to_reference(R, reference if reference is not None else np.eye(3), group)
        _, assign, s = _icp(U, R, normals, tol, 0)
    inl = np.abs(s) < tol
    n_a = int(np.count_nonzero(inl & (assign == 0)))
    n_b = int(np.count_nonzero(inl & (assign == 1)))
    n_in = n_a + n_b
    rms = float(np.sqrt(np.mean(np.arcsin(np.clip(s[inl], -1, 1)) ** 2))) if n_in else math.pi
    frac = n_in / U.shape[0]
    both = min(n_a, n_b) >= opt.min_circle_points
    support = min(1.0, n_in / (2.0 * opt.min_points))
    # A short arc of the second stripe fixes the rotation about the first one only weakly.
    arc = min(1.0, min(n_a, n_b) / (4.0 * opt.min_circle_points))
    # A stripe band of half width h has an RMS of h / sqrt(3) about its centre line.
    spread = math.exp(-max(0.0, rms / (half_width_angle / math.sqrt(3.0)) - 1.0))
    # One stripe only: the rotation about its normal rests on the limb assumption or the
    # reference (the yaw still follows from the seen stripe): below the default threshold.
    confidence = frac * support * spread * (arc if both else 0.35)
    return OrientationEstimate(
        rotation=R,
        confidence=float(max(0.0, min(1.0, confidence))),
        yaw=matrix_yaw(R),
        n_points=int(U.shape[0]),
        support=(n_a, n_b),
        resolved=reference is not None,
        rms=rms,
    )
