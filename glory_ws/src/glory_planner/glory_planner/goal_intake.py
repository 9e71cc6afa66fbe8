"""Goal intake: /goal_pose and action goals become the planner's route (no ROS).

`GoalIntake` checks a request (goals.check_request, the strategy's own limits), preempts the
running goal, turns it into a `path.Route` from the ball's estimated position (at once, or
at the first fix when there is none yet), follows a /goal_pose stream as a moving goal
(`MovingGoal`), replaces the route by the strategy's brake on a stop, and builds each step's
`StepContext`. The phase changes go through the `PhaseMachine`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Protocol

import numpy as np

from .arena import Arena
from .config import PlannerConfig
from .estimator import Estimator
from .goals import Accepted, GoalKind, GoalRequest, Progress, Refusal, check_request
from .outcomes import GoalError, Phase
from .path import PathError, Route, build_route, remaining_times
from .phases import PhaseMachine
from .robot import RobotConstants
from .strategy import SpeedSchedule, StepContext, Strategy


class ScheduledRoute(SpeedSchedule, Protocol):
    """A route with its time law (arena_plan.schedule.Schedule): a space-time reservation."""

    route: Route


@dataclass(frozen=True)
class GoalResult:
    """Outcome of a goal request: accepted (goal_id of the new goal) or refused (error,
    reason). note: something the user should know about an accepted goal (a clipped speed,
    merged points)."""

    accepted: bool
    reason: str
    error: GoalError = GoalError.NONE
    note: str = ''
    goal_id: int = 0


class MovingGoal:
    """A /goal_pose stream: the last goal (time s, position m) and its estimated velocity
    (m/s, a first-order filter over the differences, gain 0.5 per message)."""

    def __init__(self) -> None:
        self.last: tuple[float, np.ndarray] | None = None
        self.velocity = np.zeros(2)
        self.streaming = False

    def clear(self) -> None:
        """No stream (a goal of another kind, or a stop)."""
        self.last = None
        self.velocity = np.zeros(2)
        self.streaming = False

    def add(self, now: float, goal: np.ndarray, window: float) -> None:
        """A /goal_pose accepted at ``now`` (s): within ``window`` (s) of the previous one it
        continues the stream."""
        prev = self.last
        if prev is not None and window > 0 and 1e-6 < now - prev[0] <= window:
            v_meas = (goal - prev[1]) / (now - prev[0])
            self.velocity = self.velocity + 0.5 * (v_meas - self.velocity)
            self.streaming = True
        else:
            self.velocity = np.zeros(2)
            self.streaming = False
        self.last = (now, goal)

    def target(self, now: float, window: float) -> np.ndarray | None:
        """The predicted position of a streaming goal (m), None when not streaming; a stream
        silent for more than ``window`` ends (its last goal is then a fixed goal)."""
        if not self.streaming or self.last is None:
            return None
        age = now - self.last[0]
        if age <= window:
            return self.last[1] + self.velocity * age
        self.streaming = False
        self.velocity = np.zeros(2)
        return None


@dataclass(frozen=True)
class RouteEta:
    """Time still to go from each sample of a route, s (`path.remaining_times`)."""

    times: np.ndarray

    def at(self, progress: Progress | None) -> float:
        """At the nearest sample of ``progress`` (0 without one)."""
        if progress is None:
            return 0.0
        return float(self.times[min(progress.index, len(self.times) - 1)])


class GoalIntake:
    """The active goal, its route and its progress (module docstring)."""

    def __init__(
        self,
        cfg: PlannerConfig,
        robot: RobotConstants,
        friction: float,
        arena: Arena,
        strategy: Strategy,
        est: Estimator,
        phases: PhaseMachine,
    ) -> None:
        self.cfg, self.robot, self.friction, self.arena = cfg, robot, friction, arena
        self.strategy, self.est, self.phases = strategy, est, phases
        self.goal: np.ndarray | None = None  # end of the active route, m
        self.start = np.zeros(2)  # start of the active route, m
        self.route: Route | None = None
        self.progress: Progress | None = None
        self.request: GoalRequest | None = None
        self.accepted: Accepted | None = None
        self.goal_id = 0  # increments with every accepted goal
        self.n_rejected = 0
        self.pending: tuple | None = None  # (points, stops, deviation) waiting for a fix
        self.eta = RouteEta(np.zeros(1))
        self.moving = MovingGoal()
        self.schedule: ScheduledRoute | None = None  # several robots: the reservation followed

    @property
    def running(self) -> bool:
        """A goal is being driven to (not reached, stopped or refused)."""
        return (
            self.goal is not None
            and not self.phases.stopped
            and self.phases.phase not in (Phase.IDLE, Phase.REACHED, Phase.REJECTED)
        )

    @property
    def driving(self) -> bool:
        """A route is being driven or braked (not before the first goal, after it was
        reached or after a stop that ended)."""
        ph = self.phases
        return self.route is not None and not ph.stopped and ph.reached_time is None

    def set_goal(self, x: float, y: float, frame_id: str, now: float, steps) -> GoalResult:
        """A /goal_pose: accept (preempting the current goal) or refuse with the reason;
        within ``moving_goal_window`` of the previous one it is a moving goal."""
        req = GoalRequest.pose(x, y, frame_id, from_topic=True)
        res = self.start_goal(req, now, steps, moving=True)
        if res.accepted:
            g = np.array([float(x), float(y)])
            self.moving.add(now, g, self.cfg.moving_goal_window)
        return res

    def check(self, req: GoalRequest) -> Accepted | Refusal:
        """The request's verdict without acting on it: the speed and tolerance it will use,
        or the error code and the reason (goals.check_request, the strategy's limits, a path
        that cannot be followed)."""
        cfg = self.cfg
        check = check_request(
            req,
            frame_id=cfg.frame_id,
            accept_empty_frame=cfg.accept_empty_frame,
            arena=self.arena,
            paths=cfg.paths,
            default_tolerance=cfg.goal_tolerance,
            sustainable_speed=self.strategy.cruise_speed_cap(),
            follows_routes=self.strategy.follows_routes,
            strategy=self.strategy.name,
        )
        if isinstance(check, Accepted):
            try:
                points = np.asarray(req.points, dtype=float)
                if len(points) > 1:  # a path of one distinct point cannot be followed
                    build_route(points, cfg.paths, 1.0, 1.0)
            except PathError as exc:
                return Refusal(GoalError.DEGENERATE_PATH, f'{req.kind.value}: {exc}')
        return check

    def start_goal(
        self,
        req: GoalRequest,
        now: float,
        steps: np.ndarray,
        moving: bool = False,
        schedule: ScheduledRoute | None = None,
    ) -> GoalResult:
        """Accept a goal request (preempting the current goal) or refuse it with the error
        code and the reason; a refusal while another goal runs changes nothing.
        ``schedule``: several robots (arena_plan): follow this route on its time law (a
        space-time reservation) instead of a route built from the request."""
        check = self.check(req)
        if not isinstance(check, Accepted):
            self.n_rejected += 1
            self.phases.refuse(check.reason, self.running)
            return GoalResult(False, check.reason, check.error)
        self.schedule = schedule
        if not moving:
            self.moving.clear()
        self.goal_id += 1
        self.request = req
        self.accepted = check
        pts = np.asarray(req.points, dtype=float)
        self.goal = pts[-1].copy()
        x, y = self.goal
        what = {
            GoalKind.POSE: 'goal',
            GoalKind.WAYPOINTS: f'{len(pts)} waypoints to',
            GoalKind.PATH: f'path of {len(pts)} poses to',
        }[req.kind]
        note = f'; {check.note}' if check.note else ''
        self.phases.accept(f'{what} ({x:.3f}, {y:.3f}) m accepted' + note)
        stops = range(len(pts)) if req.stop_at_waypoints else ()
        deviation = 0.25 * check.tolerance if req.kind is GoalKind.WAYPOINTS else None
        self.pending = (pts, stops, deviation)
        if self.est.initialised:
            # without a pose yet, the route (and the paper's profile) starts at the first
            self.begin_pending(now, steps)
        return GoalResult(True, '', GoalError.NONE, check.note, self.goal_id)

    def begin_pending(self, now: float, steps: np.ndarray) -> None:
        """The route of the accepted goal from the ball's estimated position (if one waits)."""
        if self.pending is None:
            return
        points, stops, deviation = self.pending
        self.pending = None
        if self.schedule is not None:  # the reservation's route, planned from here
            self._set_route(now, self.schedule.route, len(points), steps)
            return
        cfg = self.cfg
        here = self.est.position.copy()
        route = build_route(
            np.vstack([here[None, :], points]),
            cfg.paths,
            cfg.closed_loop.brake_decel,
            cfg.closed_loop.cruise_speed_max,
            corner_deviation=deviation,
            stop_at=[i + 1 for i in stops],
            robot=self.robot,
            step_rate=cfg.step_rate,
            friction=self.friction,
            allow_point=True,
        )
        self._set_route(now, route, len(points), steps)

    def _set_route(self, now: float, route: Route, n_waypoints: int, steps: np.ndarray) -> None:
        cfg = self.cfg
        self.route = route
        self.start = route.xy[0].copy()
        self.goal = route.end.copy()
        tol = self.accepted.tolerance if self.accepted else cfg.goal_tolerance
        self.progress = Progress(route, tol, n_waypoints)
        if self.est.initialised:
            self.progress.update(self.est.position, cfg.paths.search_window)
        cap = self.strategy.cruise_speed_cap()
        speed = self.accepted.speed if self.accepted else cap
        self.eta = RouteEta(remaining_times(route, min(speed, cap), cfg.closed_loop.brake_decel))
        self.strategy.begin(now, route, self.est, steps)

    def stop(self, now: float, steps: np.ndarray) -> None:
        """Decelerate and hold: the strategy's brake (closed loop: to the braking point
        ahead, then hold it)."""
        self.moving.clear()
        self.schedule = None
        ph = self.phases
        if self.goal is None or ph.phase in (Phase.IDLE, Phase.REJECTED) or self.route is None:
            ph.stop_at_rest()
            self.pending = None
            return
        ph.stop_braking()
        route = self.strategy.brake(now, self.est, self.cfg.paths)
        if route is not None:
            self.accepted = Accepted(self.strategy.cruise_speed_cap(), self.cfg.goal_tolerance)
            self._set_route(now, route, 1, steps)

    def step_context(
        self, now: float, steps: np.ndarray, previous: np.ndarray, allowed: np.ndarray
    ) -> StepContext:
        """What the strategy decides this step from (the progress updated first)."""
        cfg = self.cfg
        pr = self.progress
        pr.update(self.est.position, cfg.paths.search_window, cfg.paths.off_path_distance)
        target = None
        if not self.phases.stopping:
            target = self.moving.target(now, cfg.moving_goal_window)
        return StepContext(
            now=now,
            est=self.est,
            steps=steps,
            previous=previous,
            allowed=allowed,
            progress=pr,
            stopping=self.phases.stopping,
            arena=self.arena,
            speed_limit=self.accepted.speed if self.accepted else math.inf,
            target_velocity=self.moving.velocity if target is not None else np.zeros(2),
            target_point=target,
            off_path_distance=cfg.paths.off_path_distance,
            spacing=cfg.paths.spacing,
            schedule=self.schedule,
        )
