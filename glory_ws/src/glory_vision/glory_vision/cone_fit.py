"""The circular cone of a sphere's silhouette rays (detection step 4; docs/vision.md).

The rays of a sphere's silhouette form a circular cone tangent to the sphere, whose axis passes
through the sphere's centre: linear least squares d_i . w = 1 (axis w / |w|, cos(half angle) =
1 / |w|) with outlier trimming, or RANSAC over 3-ray cones when much of the outline is not the
sphere's (an occluder, a touching blue object). No ROS imports.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

__all__ = ['ConeFit', 'cone_coverage', 'fit_cone']


@dataclass
class ConeFit:
    """A circular cone through the origin: unit axis, half angle, inliers and residuals."""

    axis: np.ndarray
    half_angle: float
    inliers: np.ndarray  # bool (N,)
    residual: np.ndarray  # (N,) angular residual, rad (positive = outside the cone)


def _cone_ls(
    dirs: np.ndarray, keep: np.ndarray, outlier_angle: float, iterations: int, shrink: bool
) -> ConeFit | None:
    """Least squares d_i . w = 1 on the kept rays, refitted without the outliers."""
    n = dirs.shape[0]
    w = None
    res = np.zeros(n)
    cos_a = 1.0
    for _ in range(iterations + 1):
        d = dirs[keep]
        if d.shape[0] < 6:
            return None
        try:
            w = np.linalg.solve(d.T @ d, d.sum(axis=0))
        except np.linalg.LinAlgError:
            return None
        nw = float(np.linalg.norm(w))
        if not math.isfinite(nw) or nw <= 1.0:
            return None
        cos_a = 1.0 / nw
        sin_a = math.sqrt(max(1.0 - cos_a * cos_a, 1e-12))
        # d.w - 1 = |w| (cos(theta) - cos(alpha)) ~ -|w| sin(alpha) (theta - alpha)
        res = -(dirs @ w - 1.0) / (nw * sin_a)
        if shrink:
            sigma = 1.2533 * float(np.mean(np.abs(res[keep])))  # mean |r| of a Gaussian
            new_keep = np.abs(res) < max(outlier_angle, 3.0 * sigma)
        else:
            new_keep = np.abs(res) < outlier_angle
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    axis = w / np.linalg.norm(w)
    return ConeFit(axis=axis, half_angle=math.acos(min(1.0, cos_a)), inliers=keep, residual=res)


def fit_cone(
    dirs: np.ndarray,
    outlier_angle: float,
    iterations: int = 3,
    ransac: int = 40,
    rng: np.random.Generator | None = None,
) -> ConeFit | None:
    """Fit a circular cone (apex at the camera) to unit ray directions (N, 3).

    Linear least squares d_i . w = 1 (the cone's axis is w / |w|, cos(half angle) = 1 / |w|),
    then up to ``iterations`` refits without the rays further than ``outlier_angle`` (rad,
    floored at 3 robust sigmas) from the cone. If that leaves many outliers or a large
    residual (part of the outline is not the sphere's: an occluder's edge), ``ransac`` cones
    through three rays spread around the outline are tried, and the one with most rays within
    ``outlier_angle`` is refitted on those. Returns None when degenerate.
    """
    n = dirs.shape[0]
    if n < 6:
        return None
    fit = _cone_ls(dirs, np.ones(n, dtype=bool), outlier_angle, iterations, True)
    if fit is not None:
        rms = float(np.sqrt(np.mean(fit.residual[fit.inliers] ** 2)))
        if np.count_nonzero(fit.inliers) >= 0.9 * n and rms < 0.75 * outlier_angle:
            return fit
    if ransac <= 0:
        return fit
    rng = rng if rng is not None else np.random.default_rng(0)
    # Triples about a third of the outline apart (well conditioned), random phase.
    i0 = rng.integers(0, n, ransac)
    j = (i0 + n // 3 + rng.integers(-n // 12, n // 12 + 1, ransac)) % n
    k = (i0 + 2 * n // 3 + rng.integers(-n // 12, n // 12 + 1, ransac)) % n
    A = np.stack([dirs[i0], dirs[j], dirs[k]], axis=1)  # (ransac, 3, 3)
    good = np.abs(np.linalg.det(A)) > 1e-12
    if not np.any(good):
        return fit
    W = np.linalg.solve(A[good], np.ones((int(np.count_nonzero(good)), 3, 1)))[..., 0]
    nw = np.linalg.norm(W, axis=1)
    ok = nw > 1.0
    if not np.any(ok):
        return fit
    W, nw = W[ok], nw[ok]
    sin_a = np.sqrt(np.maximum(1.0 - 1.0 / nw**2, 1e-12))
    R = np.abs(dirs @ W.T - 1.0) / (nw * sin_a)  # (n, hypotheses) angular residuals
    counts = np.count_nonzero(R < outlier_angle, axis=0)
    best = int(np.argmax(counts))
    keep = R[:, best] < outlier_angle
    refit = _cone_ls(dirs, keep, outlier_angle, iterations, False)
    if refit is None:
        return fit
    if fit is None or np.count_nonzero(np.abs(refit.residual) < outlier_angle) > np.count_nonzero(
        np.abs(fit.residual) < outlier_angle
    ):
        return refit
    return fit


def cone_coverage(axis: np.ndarray, dirs: np.ndarray) -> float:
    """Fraction of 36 sectors of 10 deg around the cone ``axis`` (unit) that the rays ``dirs``
    (N, 3) fall in: how much of a silhouette the outline shows (0..1)."""
    ax = axis
    e1 = np.array([0.0, ax[2], -ax[1]])  # axis x (1, 0, 0)
    if float(e1 @ e1) < 0.01:
        e1 = np.array([-ax[2], 0.0, ax[0]])  # axis x (0, 1, 0)
    e1 /= math.sqrt(float(e1 @ e1))
    e2 = np.array(
        [
            ax[1] * e1[2] - ax[2] * e1[1],
            ax[2] * e1[0] - ax[0] * e1[2],
            ax[0] * e1[1] - ax[1] * e1[0],
        ]
    )
    ang = np.arctan2(dirs @ e2, dirs @ e1)
    seen = np.zeros(36, dtype=bool)
    seen[((ang + math.pi) * (36 / (2 * math.pi))).astype(int) % 36] = True
    return float(np.count_nonzero(seen)) / 36.0
