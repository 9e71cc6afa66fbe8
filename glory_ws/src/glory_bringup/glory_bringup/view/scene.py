"""The one scene description of the live views (pure numpy, no rclpy, no Foxglove).

:class:`SceneState` keeps what the graph said (tracked pose, weights, goal, travelled path,
the simulator's ground truth) and :meth:`SceneState.items` describes the scene as a list of
:class:`SceneItem` in the ``map`` frame: the ball (translucent sphere oriented by the pose),
its stripes, the four spokes and the weights, the goal, the planned line (through the
accepted route's waypoints), the
travelled path, the ground-truth ghost ball, the arena (floor outline and grid) and the
camera's field of view on the floor. ``markers_node`` turns the items into a
visualization_msgs/MarkerArray for RViz, ``viewer_node`` into a foxglove.SceneUpdate: two
encodings of one description, never two descriptions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import enum
import math

import numpy as np

from .markers import MarkerOptions, PathTrace, ball_geometry

Vec3 = tuple[float, float, float]
QUAT_IDENTITY_XYZW = (0.0, 0.0, 0.0, 1.0)


class LineKind(enum.IntEnum):
    """How a polyline's points join (the values are foxglove.LinePrimitive's)."""

    STRIP = 0
    LOOP = 1
    LIST = 2


@dataclass(frozen=True)
class Rgba:
    """A colour, each channel in [0, 1]."""

    r: float
    g: float
    b: float
    a: float = 1.0


@dataclass(frozen=True)
class Sphere:
    """Spheres of one ``diameter`` [m] at ``centres`` (N, 3), oriented by ``quat_xyzw``."""

    centres: np.ndarray
    diameter: float
    quat_xyzw: tuple[float, float, float, float] = QUAT_IDENTITY_XYZW


@dataclass(frozen=True)
class Lines:
    """A polyline (STRIP/LOOP) or segment pairs (LIST), points (N, 3) [m], ``width`` [m]."""

    points: np.ndarray
    kind: LineKind
    width: float


@dataclass(frozen=True)
class Disc:
    """A flat cylinder (goal marker): centre (3,) [m], ``diameter`` and ``height`` [m]."""

    centre: np.ndarray
    diameter: float
    height: float


@dataclass(frozen=True)
class SceneItem:
    """One drawn thing: ``name`` (RViz namespace, Foxglove entity id), ``index``, shape."""

    name: str
    index: int
    colour: Rgba
    shape: Sphere | Lines | Disc


# Colours of the shared ball convention (blue shell, red stripes).
BALL = Rgba(0.1, 0.3, 0.9, 0.35)
GHOST = Rgba(0.6, 0.6, 0.6, 0.25)
STRIPE = Rgba(0.9, 0.1, 0.1)
SPOKE = Rgba(0.6, 0.6, 0.6)
WEIGHT = Rgba(0.95, 0.75, 0.1)
GOAL = Rgba(0.1, 0.8, 0.2, 0.8)
WAYPOINT = Rgba(0.1, 0.8, 0.2, 0.45)
LINE = Rgba(0.0, 0.0, 0.0, 0.7)
PATH = Rgba(0.1, 0.7, 0.1)
ARENA = Rgba(0.3, 0.3, 0.3, 0.8)
GRID = Rgba(0.5, 0.5, 0.5, 0.4)
FOV = Rgba(0.2, 0.6, 1.0, 0.8)


@dataclass(frozen=True)
class ScenePalette:
    """The colours of one robot's items (the defaults: the one-robot ball's, red stripes; an
    arena's robots differ in their stripe colour: view/arena_scene.py)."""

    ball: Rgba = BALL
    ghost: Rgba = GHOST
    stripe: Rgba = STRIPE
    spoke: Rgba = SPOKE
    weight: Rgba = WEIGHT
    goal: Rgba = GOAL
    waypoint: Rgba = WAYPOINT
    line: Rgba = LINE
    path: Rgba = PATH


@dataclass(frozen=True)
class SceneStyle:
    """Line widths [m] and the arena: floor rectangle (x_min, y_min, x_max, y_max) [m]."""

    stripe_width: float = 0.03
    spoke_width: float = 0.01
    weight_diameter: float = 0.05
    path_width: float = 0.01
    arena: tuple[float, float, float, float] | None = None
    grid_step: float = 0.5


def camera_footprint(camera, n_per_side: int = 16) -> np.ndarray:
    """The camera's field of view on the floor (z = 0): (M, 3) polygon in map [m].

    ``camera`` is a glory_vision CameraModel; the image border is sampled ``n_per_side``
    times per side so that lens distortion bends the outline as it does the image.
    """
    w, h = float(camera.width), float(camera.height)
    t = np.linspace(0.0, 1.0, n_per_side, endpoint=False)
    border = np.concatenate(
        [
            np.stack([t * w, np.zeros_like(t)], 1),
            np.stack([np.full_like(t, w), t * h], 1),
            np.stack([w - t * w, np.full_like(t, h)], 1),
            np.stack([np.zeros_like(t), h - t * h], 1),
        ]
    )
    floor = camera.pixels_to_plane(border, 0.0)
    return floor[np.all(np.isfinite(floor), axis=1)]


def arena_of(footprint: np.ndarray, tile: float = 0.5) -> tuple[float, float, float, float]:
    """The floor rectangle that holds ``footprint``, its sides on whole ``tile``s [m]."""
    lo = np.floor(footprint[:, :2].min(axis=0) / tile) * tile
    hi = np.ceil(footprint[:, :2].max(axis=0) / tile) * tile
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def _finite(values: Sequence[float]) -> bool:
    return all(math.isfinite(float(v)) for v in values)


def _checked_pose(centre: Sequence[float], quat_xyzw: Sequence[float]):
    """(centre, quaternion) as float tuples; None for a non-finite centre; a non-finite
    quaternion becomes the identity (orientation not known)."""
    if len(centre) != 3 or not _finite(centre):
        return None
    q = tuple(float(v) for v in quat_xyzw)
    return tuple(float(v) for v in centre), (q if _finite(q) else QUAT_IDENTITY_XYZW)


@dataclass
class SceneState:
    """What the graph has said so far; :meth:`items` is the scene. Inputs are checked here.

    Every ``on_*`` returns False (and counts ``rejected``) for a non-finite input, which is
    never drawn.
    """

    options: MarkerOptions = field(default_factory=MarkerOptions)
    style: SceneStyle = field(default_factory=SceneStyle)
    footprint: np.ndarray | None = None  # camera FOV polygon on the floor (M, 3)
    palette: ScenePalette = field(default_factory=ScenePalette)
    centre: Vec3 | None = None
    quat_xyzw: tuple[float, float, float, float] = QUAT_IDENTITY_XYZW
    weights: list[float] | None = None
    goal: Vec3 | None = None
    line_start: Vec3 | None = None
    route: list[Vec3] = field(default_factory=list)  # the accepted goal's waypoints, z = R
    truth_centre: Vec3 | None = None
    truth_quat_xyzw: tuple[float, float, float, float] = QUAT_IDENTITY_XYZW
    rejected: int = 0
    path: PathTrace = field(init=False)

    def __post_init__(self) -> None:
        self.path = PathTrace(self.options)

    def _refuse(self) -> bool:
        self.rejected += 1
        return False

    def on_pose(self, centre: Sequence[float], quat_xyzw: Sequence[float]) -> bool:
        """The tracked ball centre [m] and orientation (body -> map, x y z w)."""
        pose = _checked_pose(centre, quat_xyzw)
        if pose is None:
            return self._refuse()
        self.centre, self.quat_xyzw = pose
        self.path.add(self.centre)
        return True

    def on_weights(self, positions: Sequence[float]) -> bool:
        """Weight distances from the centre along each spoke [m]."""
        if len(positions) != 4 or not _finite(positions):
            return self._refuse()
        self.weights = [float(v) for v in positions]
        return True

    def on_goal(self, x: float, y: float) -> bool:
        """A new goal on the floor [m]: the planned line starts where the ball is now."""
        if not _finite((x, y)):
            return self._refuse()
        self.goal = (float(x), float(y), 0.0)
        r = self.options.shell_radius
        self.line_start = None if self.centre is None else (self.centre[0], self.centre[1], r)
        self.route = [(float(x), float(y), r)]
        return True

    def on_route(self, points: Sequence[Sequence[float]]) -> bool:
        """The route of the goal the planner accepted (``glory/planner/route``: every waypoint
        [m], whatever the goal came by: topic, NavigateToPose, FollowWaypoints, FollowPath):
        the goal is its last point, the planned line runs from where the ball is through it.
        An empty or non-finite route is refused (the drawn one stays)."""
        if not points or any(len(p) < 2 or not _finite(p[:2]) for p in points):
            return self._refuse()
        r = self.options.shell_radius
        route = [(float(p[0]), float(p[1]), r) for p in points]
        if route != self.route or self.goal is None:  # a new route (not the topic goal's echo)
            self.line_start = None if self.centre is None else (self.centre[0], self.centre[1], r)
        self.route = route
        self.goal = (route[-1][0], route[-1][1], 0.0)
        return True

    def on_ground_truth(self, centre: Sequence[float], quat_xyzw: Sequence[float]) -> bool:
        """The simulator's ground truth (drawn as a ghost ball)."""
        pose = _checked_pose(centre, quat_xyzw)
        if pose is None:
            return self._refuse()
        self.truth_centre, self.truth_quat_xyzw = pose
        return True

    # ----------------------------------------------------------------------------- the scene

    def static_items(self) -> list[SceneItem]:
        """Arena outline, floor grid and camera field of view (change only with the config)."""
        cached = self.__dict__.get('_static')
        if cached is None:
            cached = self.__dict__['_static'] = self._build_static()
        return list(cached)

    def _build_static(self) -> list[SceneItem]:
        items: list[SceneItem] = []
        st = self.style
        if st.arena is not None:
            x0, y0, x1, y1 = st.arena
            outline = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], float)
            items.append(SceneItem('arena', 0, ARENA, Lines(outline, LineKind.LOOP, 0.02)))
            segs = []
            for x in np.arange(x0, x1 + 1e-9, st.grid_step):
                segs += [(x, y0, 0.0), (x, y1, 0.0)]
            for y in np.arange(y0, y1 + 1e-9, st.grid_step):
                segs += [(x0, y, 0.0), (x1, y, 0.0)]
            items.append(
                SceneItem('floor_grid', 0, GRID, Lines(np.array(segs), LineKind.LIST, 0.005))
            )
        if self.footprint is not None and len(self.footprint) >= 3:
            fov = np.array(self.footprint, float) + [0.0, 0.0, 0.002]
            items.append(SceneItem('camera_fov', 0, FOV, Lines(fov, LineKind.LOOP, 0.01)))
        return items

    def items(self, with_static: bool = True) -> list[SceneItem]:
        """The whole scene (``with_static``: include the arena, grid and camera FOV)."""
        items = self.static_items() if with_static else []
        st, opts, pal = self.style, self.options, self.palette
        r = opts.shell_radius
        if self.centre is not None:
            c = np.array(self.centre)
            geo = ball_geometry(c, self.quat_xyzw, self.weights, opts)
            items.append(SceneItem('ball', 0, pal.ball, Sphere(c[None], 2 * r, self.quat_xyzw)))
            for i, circle in enumerate(geo.stripes):
                items.append(
                    SceneItem(
                        'stripes', i, pal.stripe, Lines(circle, LineKind.STRIP, st.stripe_width)
                    )
                )
            spokes = geo.spokes.reshape(-1, 3)
            items.append(
                SceneItem('spokes', 0, pal.spoke, Lines(spokes, LineKind.LIST, st.spoke_width))
            )
            items.append(
                SceneItem('weights', 0, pal.weight, Sphere(geo.weights, st.weight_diameter))
            )
        if self.truth_centre is not None:
            c = np.array(self.truth_centre)
            items.append(
                SceneItem('ghost', 0, pal.ghost, Sphere(c[None], 2 * r, self.truth_quat_xyzw))
            )
        if self.goal is not None:
            g = np.array([self.goal[0], self.goal[1], 0.005])
            items.append(SceneItem('goal', 0, pal.goal, Disc(g, 0.04, 0.01)))
            if self.line_start is not None:
                route = self.route or [(self.goal[0], self.goal[1], r)]
                pts = np.array([self.line_start, *route])
                items.append(
                    SceneItem('planned_line', 0, pal.line, Lines(pts, LineKind.STRIP, 0.005))
                )
            for i, wp in enumerate(self.route[:-1]):  # the waypoints before the goal
                w = np.array([wp[0], wp[1], 0.005])
                items.append(SceneItem('waypoints', i, pal.waypoint, Disc(w, 0.025, 0.01)))
        if len(self.path.points) >= 2:
            pts = np.array(self.path.points)
            items.append(SceneItem('path', 0, pal.path, Lines(pts, LineKind.STRIP, st.path_width)))
        return items
