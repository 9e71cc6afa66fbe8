"""Goals: what a user asks for (a pose, waypoints, a path), its validation, and its progress.

A `GoalRequest` comes from /goal_pose or one of the navigation actions. `check_request`
refuses it with a `GoalError` and a reason (frame, non-finite, arena, size, the strategy,
speed, tolerance), or returns the speed it will use (a max_speed above the strategy's cap is
clipped and the clipping reported). `Progress` follows an accepted goal along its `Route`:
nearest point, cross-track, the waypoints passed within the tolerance and those missed, the
distance still to go (the time: goal_intake.RouteEta). Pure numpy, no ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
import math

import numpy as np

from .arena import Arena
from .outcomes import GoalError
from .path import PathConfig, Route


class GoalKind(enum.Enum):
    """Which interface a goal came from."""

    POSE = 'pose'  # /goal_pose or NavigateToPose
    WAYPOINTS = 'waypoints'  # FollowWaypoints
    PATH = 'path'  # FollowPath


@dataclass(frozen=True)
class GoalRequest:
    """A goal as given: points (x, y) in map [m], one frame per point ('' = none given).

    path_frame: the frame of a nav_msgs/Path header (a pose with '' inherits it);
    tolerance, max_speed: 0 = the planner's defaults; from_topic: /goal_pose (an empty frame
    may be taken as map there, `accept_empty_frame`).
    """

    kind: GoalKind
    points: tuple[tuple[float, float], ...]
    frames: tuple[str, ...]
    tolerance: float = 0.0
    max_speed: float = 0.0
    stop_at_waypoints: bool = False
    path_frame: str = ''
    from_topic: bool = False

    @staticmethod
    def pose(x: float, y: float, frame: str, **kw) -> GoalRequest:
        return GoalRequest(GoalKind.POSE, ((float(x), float(y)),), (frame,), **kw)


@dataclass(frozen=True)
class Refusal:
    error: GoalError
    reason: str


@dataclass(frozen=True)
class Accepted:
    speed: float  # m/s ceiling for this goal
    tolerance: float  # m
    note: str = ''  # e.g. the clipped max_speed


def check_request(
    req: GoalRequest,
    *,
    frame_id: str,
    accept_empty_frame: bool,
    arena: Arena,
    paths: PathConfig,
    default_tolerance: float,
    sustainable_speed: float,
    follows_routes: bool,
    strategy: str,
) -> Refusal | Accepted:
    """Refuse a bad goal with its error code and reason, or return the speed and tolerance
    (``follows_routes``: the strategy, named ``strategy``, drives waypoints and paths)."""
    n = len(req.points)
    what = {GoalKind.POSE: 'goal', GoalKind.WAYPOINTS: 'waypoint', GoalKind.PATH: 'path pose'}[
        req.kind
    ]
    if n == 0:
        return Refusal(GoalError.EMPTY, f'no {what}s given; send at least one')
    limit = paths.max_waypoints if req.kind is GoalKind.WAYPOINTS else paths.max_path_points
    if req.kind is not GoalKind.POSE and n > limit:
        return Refusal(
            GoalError.TOO_MANY_POINTS,
            f'{n} {what}s is more than the {limit} accepted; split the {req.kind.value}',
        )
    if req.kind is not GoalKind.POSE and not follows_routes:
        return Refusal(
            GoalError.UNSUPPORTED,
            f'strategy {strategy!r} drives single straight goals only; use strategy '
            "'closed_loop' for waypoints and paths",
        )
    if req.kind is GoalKind.PATH and req.path_frame != frame_id:
        return Refusal(
            GoalError.UNKNOWN_FRAME,
            f'path frame {req.path_frame!r} is unknown; give the path in frame {frame_id!r}',
        )
    for i, f in enumerate(req.frames):
        ok = f == frame_id or (
            f == '' and ((req.from_topic and accept_empty_frame) or req.kind is GoalKind.PATH)
        )
        if not ok:
            where = f' {i}' if n > 1 else ''
            return Refusal(
                GoalError.UNKNOWN_FRAME,
                f'{what}{where} frame {f!r} is unknown; give it in frame {frame_id!r}',
            )
    pts = np.asarray(req.points, dtype=float)
    for i, (x, y) in enumerate(pts):
        where = f' {i}' if n > 1 else ''
        if not (math.isfinite(x) and math.isfinite(y)):
            return Refusal(
                GoalError.NOT_FINITE,
                f'{what}{where} position ({x}, {y}) is not finite; send finite x, y in metres',
            )
    for i, (x, y) in enumerate(pts):
        if not arena.contains((x, y)):
            where = f' {i}' if n > 1 else ''
            return Refusal(
                GoalError.OUTSIDE_ARENA,
                f'{what}{where} ({x:.3f}, {y:.3f}) m is outside the arena '
                f'({arena.describe()}; {-arena.clearance((x, y)):.3f} m out)',
            )
    tol = req.tolerance
    if not math.isfinite(tol) or tol < 0:
        return Refusal(GoalError.INVALID_TOLERANCE, f'tolerance {tol} m: give a value >= 0')
    tol = tol if tol > 0 else default_tolerance
    v = req.max_speed
    if not math.isfinite(v) or v < 0:
        return Refusal(
            GoalError.INVALID_SPEED, f'max_speed {v} m/s: give a value >= 0 (0 = the cruise)'
        )
    note = ''
    if v == 0:
        v = sustainable_speed
    elif v > sustainable_speed:
        note = f'max_speed {v:.3f} m/s clipped to the sustainable {sustainable_speed:.3f} m/s'
        v = sustainable_speed
    return Accepted(speed=v, tolerance=tol, note=note)


@dataclass
class Progress:
    """Where the ball is on the active route (updated every step by the planner)."""

    route: Route
    tolerance: float
    n_waypoints: int  # the request's waypoints are the last n of route.waypoints
    index: int = 0  # nearest sample
    s: float = 0.0  # arc length of the nearest point, m
    s_free: float = 0.0  # the same, continued along the tangent beyond the ends, m
    cross_track: float = 0.0  # m, left positive
    foot: np.ndarray = field(default_factory=lambda: np.zeros(2))  # nearest route point, m
    stop_index: int = 0  # next stop (into route.stops) not yet made
    s_min: float = -math.inf  # arc length of the last stop made, m
    min_dist: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        self.min_dist = np.full(self.n_waypoints, math.inf)

    @property
    def waypoints(self) -> np.ndarray:
        return self.route.waypoints[-self.n_waypoints :]

    @property
    def waypoint_s(self) -> np.ndarray:
        return self.route.waypoint_s[-self.n_waypoints :]

    def update(self, p: np.ndarray, window: float, lost: float = 0.15) -> None:
        self.index, self.s, self.s_free, self.cross_track, self.foot = self.route.project(
            p, self.index, window, lost, self.next_stop(), self.s_min
        )
        d = np.hypot(self.waypoints[:, 0] - p[0], self.waypoints[:, 1] - p[1])
        np.minimum(self.min_dist, d, out=self.min_dist)

    def stop_made(self) -> None:
        """The ball came to rest at the next stop: go on from there (never back before it)."""
        st = self.next_stop()
        self.stop_index += 1
        self.s_min = st
        self.index = self.route.index_at(st)

    @property
    def reached(self) -> list[int]:
        return [int(i) for i in np.nonzero(self.min_dist <= self.tolerance)[0]]

    def missed(self, finished: bool) -> list[int]:
        """Waypoints not passed within the tolerance that are behind the ball (all unreached
        ones when the goal has ended)."""
        behind = self.waypoint_s < self.s - 2.0 * self.tolerance
        out = (self.min_dist > self.tolerance) & (behind | finished)
        return [int(i) for i in np.nonzero(out)[0]]

    @property
    def current_waypoint(self) -> int:
        """Index of the first waypoint not yet passed."""
        todo = np.nonzero(
            (self.min_dist > self.tolerance) & (self.waypoint_s >= self.s - 2.0 * self.tolerance)
        )[0]
        return int(todo[0]) if len(todo) else self.n_waypoints - 1

    def next_stop(self) -> float:
        """Arc length of the next stop (the route's end at the latest), m."""
        stops = self.route.stops
        return float(stops[min(self.stop_index, len(stops) - 1)])

    @property
    def distance_remaining(self) -> float:
        """Along the route to its end, m."""
        return max(0.0, self.route.length - self.s)
