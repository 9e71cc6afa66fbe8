"""Geometry of the drawn ball: stripes, spokes, weights, travelled path (pure numpy, no rclpy).

Everything is in the map frame, metres. The body frame ``base_link`` and its spoke unit
vectors are glory_sim's model (``glory_sim.model.geometry.SPOKES``: a tetrahedron, pairwise
dot -1/3, paper Appendix Eq. (31): 109.47 deg apart); the shell radius and the weights' travel
come from glory_sim's robot parameters (paper Table 1). The stripes are the great circles with
body normals n_a, n_b. :mod:`glory_bringup.view.scene` turns this into the one scene description
that both /glory/markers and the Foxglove viewer draw.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from glory_common.params import setting, validate_fields
from glory_common.rotations import quat_xyzw_to_matrix
from glory_sim.model.geometry import SPOKES as _SPOKES
from glory_sim.model.params import RobotParams
import numpy as np

#: Spoke unit vectors (4, 3) in base_link, from glory_sim's model.
SPOKES = np.array(_SPOKES, dtype=float)
_ROBOT = RobotParams()


@dataclass(frozen=True)
class MarkerOptions:
    """Sizes [m] and path sampling of the drawn ball (defaults: glory_sim's robot parameters)."""

    shell_radius: float = setting(
        _ROBOT.shell_radius, 'shell radius R (paper Table 1)', unit='m', min=0.0, min_open=True
    )
    spoke_length: float = setting(
        _ROBOT.travel_max,
        'drawn spoke length from the centre (end of the weight travel)',
        unit='m',
        min=0.0,
        min_open=True,
    )
    stripe_points: int = setting(72, 'points per drawn stripe circle', min=8, max=10000)
    path_min_step: float = setting(0.005, 'travelled path point spacing', unit='m', min=0.0)
    path_max_points: int = setting(
        5000, 'travelled path points kept (then thinned by half)', min=2, max=1000000
    )
    stripe_normals: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))

    def __post_init__(self) -> None:
        validate_fields(self)
        for n in self.stripe_normals:
            if len(n) != 3 or np.linalg.norm(n) < 1e-9:
                raise ValueError(f'stripe normal {n} must be a non-zero 3-vector')


def orientation_matrix(quat_xyzw: Sequence[float]) -> np.ndarray:
    """Body -> map rotation of a ROS quaternion; identity for a zero/non-finite one (not known)."""
    try:
        return quat_xyzw_to_matrix(quat_xyzw)
    except ValueError:
        return np.eye(3)


def great_circle(centre: np.ndarray, normal_map: np.ndarray, radius: float, n: int) -> np.ndarray:
    """(n+1, 3) closed polyline of the circle of ``radius`` about ``centre`` normal to it."""
    normal = normal_map / np.linalg.norm(normal_map)
    helper = np.array([0.0, 0.0, 1.0]) if abs(normal[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    return centre + radius * (np.outer(np.cos(a), u) + np.outer(np.sin(a), v))


@dataclass(frozen=True)
class BallGeometry:
    stripes: tuple[np.ndarray, ...]  # closed polylines on the shell
    spokes: np.ndarray  # (4, 2, 3) segment ends
    weights: np.ndarray  # (4, 3) weight centres


def ball_geometry(
    centre: Sequence[float],
    quat_xyzw: Sequence[float],
    weight_positions: Sequence[float] | None,
    options: MarkerOptions,
) -> BallGeometry:
    """Stripes, spokes and weights of the ball at ``centre`` with orientation ``quat_xyzw``.

    ``weight_positions``: distance of each weight from the centre along its spoke [m]
    (glory_msgs/WeightState.position); None = not known (weights drawn at mid-spoke).
    """
    c = np.asarray(centre, dtype=float)
    rot = orientation_matrix(quat_xyzw)
    spokes_map = SPOKES @ rot.T
    r = options.shell_radius
    stripes = tuple(
        great_circle(c, rot @ np.asarray(n, float), r, options.stripe_points)
        for n in options.stripe_normals
    )
    ends = np.stack([np.repeat(c[None], 4, 0), c + options.spoke_length * spokes_map], axis=1)
    pos = (
        np.full(4, options.spoke_length / 2)
        if weight_positions is None
        else np.asarray(weight_positions, float)
    )
    weights = c + pos[:, None] * spokes_map
    return BallGeometry(stripes, ends, weights)


class PathTrace:
    """Travelled path: keeps a point when the ball moved ``min_step`` m from the last one."""

    def __init__(self, options: MarkerOptions) -> None:
        self.options = options
        self.points: list[tuple[float, float, float]] = []

    def add(self, p: Sequence[float]) -> bool:
        q = tuple(float(v) for v in p)
        if not all(np.isfinite(q)):
            return False
        if (
            self.points
            and np.linalg.norm(np.subtract(q, self.points[-1])) < self.options.path_min_step
        ):
            return False
        self.points.append(q)
        if len(self.points) > self.options.path_max_points:
            self.points = self.points[::2]  # thin out, keep the shape
        return True

    def clear(self) -> None:
        self.points.clear()
