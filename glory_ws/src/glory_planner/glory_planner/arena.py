"""The arena: the convex floor polygon the ball's centre must stay in (map frame, m; no ROS).

Default (`camera_arena`): the part of the floor the calibrated camera sees, minus the ball's
radius and a margin: the image border back-projected through the camera model (lens
distortion included) onto the floor z = 0, its convex hull shrunk by R + margin, so the
ball's footprint stays on the floor the camera sees. Near that edge the top of the ball can
leave the image (parallax: with the shipped calibration the whole silhouette is in the image
only inside the footprint at z = 2R shrunk by R, x [-0.27, 1.87], y [-0.34, 2.74] m; the
tracker then sees a cut outline); set `arena` to restrict the floor further.

Everything here is convex: inside = on the inner side of every edge, and the clearance of a
point (its distance to the nearest edge line, negative outside) is one min over the edges.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import functools

import numpy as np


class ArenaError(ValueError):
    """An arena that is not a convex polygon with positive area (the text says what)."""


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (K, 2) of points (N, 2) (Andrew's monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points, dtype=float)})
    if len(pts) < 3:
        return np.asarray(pts, dtype=float)

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-12:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-12:
            upper.pop()
        upper.append(p)
    return np.asarray(lower[:-1] + upper[:-1], dtype=float)


@dataclass(frozen=True)
class Arena:
    """Convex polygon, vertices (N, 2) counter-clockwise in map [m]."""

    vertices: np.ndarray

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3 or not np.all(np.isfinite(v)):
            raise ArenaError(f'arena needs >= 3 finite (x, y) vertices, got {v.tolist()}')
        area2 = float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
        if abs(area2) < 1e-9:
            raise ArenaError(f'arena {v.tolist()} has no area')
        if area2 < 0:
            v = v[::-1].copy()
        edges = np.roll(v, -1, axis=0) - v
        lengths = np.hypot(edges[:, 0], edges[:, 1])
        if np.any(lengths < 1e-9):
            raise ArenaError(f'arena {v.tolist()} has repeated vertices')
        inward = np.stack([-edges[:, 1], edges[:, 0]], axis=1) / lengths[:, None]
        turn = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
        if np.any(turn < -1e-12):
            raise ArenaError(f'arena {v.tolist()} is not convex; give a convex polygon')
        object.__setattr__(self, 'vertices', v)
        object.__setattr__(self, '_normals', inward)
        object.__setattr__(self, '_offsets', np.einsum('ij,ij->i', inward, v))

    @staticmethod
    def from_values(values: Sequence[float]) -> Arena:
        """From a parameter list: 4 values = [x_min, x_max, y_min, y_max]; an even number
        >= 6 = polygon [x0, y0, x1, y1, ...]. ArenaError otherwise."""
        a = [float(v) for v in values]
        if len(a) == 4:
            x0, x1, y0, y1 = a
            if not (x0 < x1 and y0 < y1):
                raise ArenaError(f'arena box {a} needs x_min < x_max and y_min < y_max (m)')
            return Arena(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))
        if len(a) >= 6 and len(a) % 2 == 0:
            return Arena(np.asarray(a).reshape(-1, 2))
        raise ArenaError(
            f'arena {a}: give 4 values [x_min, x_max, y_min, y_max] or a polygon '
            '[x0, y0, x1, y1, ...] of >= 3 points (m), or [0] for the camera-derived default'
        )

    @property
    def normals(self) -> np.ndarray:
        """Inward unit normals of the edges (N, 2); edge i runs from vertex i to i + 1."""
        return self._normals  # type: ignore[attr-defined]

    def edge_clearances(self, p: Sequence[float]) -> np.ndarray:
        """Signed distance of p to each edge line (N,), m, positive inside."""
        return self.normals @ np.asarray(p, dtype=float)[:2] - self._offsets  # type: ignore

    def clearance(self, p: Sequence[float]) -> float:
        """Distance of p to the boundary, m (positive inside; outside: negative, a bound)."""
        return float(np.min(self.edge_clearances(p)))

    def contains(self, p: Sequence[float], margin: float = 0.0) -> bool:
        """True when p is inside with at least ``margin`` m to every edge."""
        return self.clearance(p) >= margin

    def shrunk(self, distance: float) -> Arena:
        """The arena with every edge moved ``distance`` m inward (ArenaError if nothing is
        left)."""
        n, c = self.normals, self._offsets + distance  # type: ignore[attr-defined]
        k = len(n)
        out = []
        for i in range(k):
            j = (i + 1) % k
            A = np.array([n[i], n[j]])
            if abs(np.linalg.det(A)) < 1e-12:
                continue
            out.append(np.linalg.solve(A, np.array([c[i], c[j]])))
        pts = np.asarray(out)
        ok = [bool(np.all(n @ q - c >= -1e-9)) for q in pts]
        pts = pts[ok] if len(pts) else pts
        try:
            return Arena(convex_hull(pts))
        except ArenaError:
            raise ArenaError(
                f'arena {self.vertices.tolist()} shrunk by {distance} m leaves no area'
            ) from None

    def describe(self) -> str:
        """Short text for messages: the bounding box of the polygon."""
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        return (
            f'convex polygon of {len(self.vertices)} vertices within x [{lo[0]:.2f}, '
            f'{hi[0]:.2f}], y [{lo[1]:.2f}, {hi[1]:.2f}] m'
        )


def camera_arena(camera, radius_m: float, margin_m: float, samples: int = 16) -> Arena:
    """The floor the camera sees minus the ball radius and ``margin_m`` (module docstring).

    camera: glory_vision.camera.CameraModel. The border of the image is sampled ``samples``
    times per side and back-projected to the floor (z = 0).
    """
    W, H = camera.width, camera.height
    s = np.linspace(0.0, 1.0, samples, endpoint=False)
    border = (
        np.concatenate(
            [
                np.stack([s * W, np.zeros_like(s)], axis=1),
                np.stack([np.full_like(s, W), s * H], axis=1),
                np.stack([W - s * W, np.full_like(s, H)], axis=1),
                np.stack([np.zeros_like(s), H - s * H], axis=1),
            ]
        )
        - 0.5
    )
    pts = camera.pixels_to_plane(border, 0.0)[:, :2]
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 3:
        raise ArenaError('the camera does not see the floor (no image border ray hits it)')
    # the hull of the samples is inside the (slightly curved) true footprint only up to the
    # chord sag; the margin covers it
    return Arena(convex_hull(pts)).shrunk(radius_m + margin_m)


@functools.lru_cache(maxsize=8)
def default_arena(radius_m: float, margin_m: float, camera_path: str = '') -> Arena:
    """`camera_arena` of the calibration file (glory_vision's config/camera.yaml if '');
    cached per file (the file is read once per process)."""
    from glory_vision.camera import load_camera

    return camera_arena(load_camera(camera_path or None), radius_m, margin_m)
