"""The planner core: goals, phases, state estimation and the per-step decision (no ROS).

One `Planner` drives one robot. The node (planner_node.py) calls, on the node clock:

    planner.set_goal(x, y, frame_id, now)        -> GoalResult (/goal_pose; moving goals)
    planner.start_goal(GoalRequest, now)         -> GoalResult (the navigation actions)
    planner.stop(now)                            decelerate and hold
    planner.on_pose(stamp, x, y, quat, conf, now) tracked centre (m), stripe orientation
    planner.on_pose_message(stamp, x, y, quat, now)   the same, paired with its TrackerStatus:
    planner.on_tracker_status(stamp, lost, conf, orientation_conf, now)
    planner.on_weights(stamp, steps)             optional weight feedback
    planner.step(now)                            -> int8[4] motor status for this step

and publishes `planner.status(now)`. Every status returned by `step` obeys the no-reversal
rule and the travel limits (it is drawn from the allowed rows of motor_movement). The
strategy (closed loop or the paper's) is behind `strategy.Strategy`; the goal becomes a
`path.Route` (two points for a single goal) that `goals.Progress` follows.

Over 500 lines because goal handling (start, preemption, stop, moving goals), the inputs and
the per-step dispatch with its phase bookkeeping and the camera-loss brake all read and write
the one planner state; split, each part would take that state apart again.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math

from glory_common.rotations import quat_wxyz_to_matrix
from glory_sim.model import Model, RobotParams, make_params
import numpy as np

from .arena import Arena, default_arena
from .brake import BrakePolicy, brake_to_rest
from .closed_loop import ClosedLoopStrategy
from .config import STRATEGIES, PlannerConfig, PlannerConfigError
from .estimator import Estimator
from .goals import Accepted, GoalKind, GoalRequest, Progress, check_request
from .motor import HOLD, MOTOR_MOVEMENT, allowed_mask, is_valid_command
from .outcomes import GoalError, Phase, ProfilePhase
from .pairing import StampPairing
from .paper import PaperStrategy
from .path import PathError, Route, build_route, remaining_times
from .robot import RobotConstants
from .stop_sequence import StopPlan, StopSequencer, StopState, cruise_for
from .strategy import Decision, StepContext, Strategy

__all__ = [
    'STRATEGIES',
    'GoalResult',
    'Planner',
    'PlannerConfig',
    'PlannerConfigError',
    'Status',
]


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


@dataclass(frozen=True)
class Status:
    """What the node publishes as glory_msgs/PlannerStatus."""

    phase: Phase
    goal: tuple[float, float]
    distance_remaining: float
    speed: float
    cross_track: float
    strategy: str
    text: str


_PROFILE_PHASE = {
    ProfilePhase.ACCELERATE: Phase.ACCELERATING,
    ProfilePhase.CRUISE: Phase.CRUISING,
    ProfilePhase.DECELERATE: Phase.DECELERATING,
    ProfilePhase.DONE: Phase.REACHED,
}


class Planner:
    """Goal-driven planner (paper or closed-loop strategy) for one robot."""

    def __init__(self, config: PlannerConfig, params: RobotParams | None = None) -> None:
        self.cfg = config
        self.params = params if params is not None else make_params()
        self.robot = RobotConstants.from_params(self.params)
        rb = self.robot
        fr = self.cfg.friction
        self.friction = float(fr) if fr >= 0 else self.params.rolling_resistance
        if len(self.cfg.initial_steps) != 4:
            steps = Model(self.params).steps  # glory_sim's default: middle of the travel
        else:
            steps = tuple(int(s) for s in self.cfg.initial_steps)
            for i, s in enumerate(steps):
                if not rb.step_min <= s <= rb.step_max:
                    raise PlannerConfigError(
                        f'planner initial_steps[{i}] = {s}: outside the travel '
                        f'[{rb.step_min}, {rb.step_max}] steps'
                    )
        self.steps = np.array(steps, dtype=np.int64)
        m = int(self.cfg.travel_margin)
        if m < 0 or 2 * m >= rb.step_max - rb.step_min:
            raise PlannerConfigError(
                f'planner travel_margin = {m}: must be >= 0 and leave travel (range '
                f'{rb.step_max - rb.step_min} steps)'
            )
        self.lim_lo, self.lim_hi = rb.step_min + m, rb.step_max - m
        self.previous = HOLD.copy()
        self.v_ref = math.nan  # the strategy's reference speed at the last step, m/s
        self.R0 = quat_wxyz_to_matrix(self.cfg.start_quat())
        self.est = Estimator(rb, self.cfg.estimator, self.friction)
        self.closed = ClosedLoopStrategy(
            rb, self.cfg.closed_loop, self.cfg.step_rate, self.friction
        )
        self.paper = PaperStrategy(
            rb, self.cfg.paper, self.cfg.step_rate, self.friction, self.params
        )
        self.strategy: Strategy = self.paper if self.cfg.strategy == 'paper' else self.closed
        self.arena = (
            Arena.from_values(self.cfg.arena)
            if len(self.cfg.arena) != 1
            else default_arena(rb.R, self.cfg.arena_margin, self.cfg.camera_calibration)
        )
        self.dt = 1.0 / self.cfg.step_rate
        self.goal: np.ndarray | None = None  # end of the active route, m
        self.start = np.zeros(2)  # start of the active route, m
        self.route: Route | None = None
        self.progress: Progress | None = None
        self.request: GoalRequest | None = None
        self.accepted: Accepted | None = None
        self.goal_id = 0  # increments with every accepted goal (and stop)
        self._pending: tuple | None = None  # a goal accepted before the first pose
        self._eta: np.ndarray = np.zeros(1)
        # moving goal (a /goal_pose stream): last goal, its time, the velocity estimate
        self._topic_goal: tuple[float, np.ndarray] | None = None
        self.target_velocity = np.zeros(2)
        self._streaming = False
        self.phase = Phase.IDLE
        self.text = 'no goal yet'
        self.stopping = False
        self.stopped = False
        self.last_pose_time = -math.inf
        self.t_last_step: float | None = None
        self.pose_ever = False
        self.commands: deque = deque(maxlen=int(5 * self.cfg.step_rate))  # (stamp, dir)
        self.n_steps = 0
        self.n_rejected_goals = 0
        self.reached_time: float | None = None
        self.goal_time: float | None = None
        self._paused = False
        self.weights_used = 0
        self.weights_ignored = 0
        # poses wait for the TrackerStatus of their image (its confidence) once statuses are
        # expected: set by the node when glory/tracker/status has a publisher, or any came
        self.pairing = StampPairing()
        self.tracker_status_expected = False
        self.tracker_status_seen = False
        self.tracker_lost = False  # a LOST status since the last usable fix
        self.poses_low_confidence = 0
        self.low_confidence: float | None = None  # since the last usable fix
        self.loss_brake = BrakePolicy(
            self.cfg.loss_brake_decel, self.cfg.loss_brake_com_max, self.cfg.loss_brake_com_z
        )
        self._camera_hold = False  # HOLDING because of the camera (resumes when fixes return)
        # set by the node when the motor commands go nowhere (the reason); '' = delivered
        self.output_lost = ''
        self._held_phase: Phase | None = None
        self.stop_sequencer = StopSequencer(
            self.cfg.stop_sequence,
            self.params,
            rb,
            self.cfg.step_rate,
            self.lim_lo,
            self.lim_hi,
            self.friction,
            self.cfg.closed_loop,
        )

    # ------------------------------------------------------------------ goals
    def set_goal(self, x: float, y: float, frame_id: str, now: float) -> GoalResult:
        """A /goal_pose: accept (preempting the current goal) or refuse with the reason.

        Goals arriving within ``moving_goal_window`` of the previous one form a moving goal:
        the planner follows the latest with the stream's estimated velocity."""
        req = GoalRequest.pose(x, y, frame_id, from_topic=True)
        prev = self._topic_goal
        res = self.start_goal(req, now, _moving=True)
        if not res.accepted:
            return res
        g = np.array([float(x), float(y)])
        win = self.cfg.moving_goal_window
        if prev is not None and win > 0 and 1e-6 < now - prev[0] <= win:
            v_meas = (g - prev[1]) / (now - prev[0])
            self.target_velocity = self.target_velocity + 0.5 * (v_meas - self.target_velocity)
            self._streaming = True
        else:
            self.target_velocity = np.zeros(2)
            self._streaming = False
        self._topic_goal = (now, g)
        return res

    def start_goal(self, req: GoalRequest, now: float, _moving: bool = False) -> GoalResult:
        """Accept a goal request (preempting the current goal) or refuse it with the error
        code and the reason; a refusal while another goal runs changes nothing."""
        check = check_request(
            req,
            frame_id=self.cfg.frame_id,
            accept_empty_frame=self.cfg.accept_empty_frame,
            arena=self.arena,
            paths=self.cfg.paths,
            default_tolerance=self.cfg.goal_tolerance,
            sustainable_speed=self.closed.cruise_speed_cap(),
            strategy=self.cfg.strategy,
        )
        if isinstance(check, Accepted):
            try:
                points = np.asarray(req.points, dtype=float)
                if len(points) > 1:  # a path of one distinct point cannot be followed
                    build_route(points, self.cfg.paths, 1.0, 1.0)
            except PathError as exc:
                check = None
                error, reason = GoalError.DEGENERATE_PATH, f'{req.kind.value}: {exc}'
        else:
            error, reason = check.error, check.reason
        if not isinstance(check, Accepted):
            self.n_rejected_goals += 1
            if not self.running:  # nothing runs: the rejection is the planner's state
                self.phase = Phase.REJECTED
                self.text = f'goal rejected: {reason}'
            # else the running goal keeps its phase and text; the caller reports it once
            return GoalResult(False, reason, error)
        if not _moving:
            self._topic_goal = None
            self.target_velocity = np.zeros(2)
            self._streaming = False
        self.goal_id += 1
        self.request = req
        self.accepted = check
        self.stopping = False
        self.stopped = False
        self.reached_time = None
        self.goal_time = now
        self.phase = Phase.ACCELERATING
        pts = np.asarray(req.points, dtype=float)
        self.goal = pts[-1].copy()
        x, y = self.goal
        what = {
            GoalKind.POSE: 'goal',
            GoalKind.WAYPOINTS: f'{len(pts)} waypoints to',
            GoalKind.PATH: f'path of {len(pts)} poses to',
        }[req.kind]
        self.text = f'{what} ({x:.3f}, {y:.3f}) m accepted' + (
            f'; {check.note}' if check.note else ''
        )
        stops = range(len(pts)) if req.stop_at_waypoints else ()
        deviation = 0.25 * check.tolerance if req.kind is GoalKind.WAYPOINTS else None
        self._pending = (pts, stops, deviation)
        if self.est.initialised:
            # without a pose yet, the route (and the paper's profile) starts at the first
            self._begin_route(now, *self._pending)
        return GoalResult(True, '', GoalError.NONE, check.note, self.goal_id)

    def _begin_route(self, now: float, points: np.ndarray, stops, deviation: float | None) -> None:
        """Build the route from the ball's estimated position through ``points``."""
        self._pending = None
        here = self.est.position.copy()
        route = build_route(
            np.vstack([here[None, :], points]),
            self.cfg.paths,
            self.cfg.closed_loop.brake_decel,
            self.cfg.closed_loop.cruise_speed_max,
            corner_deviation=deviation,
            stop_at=[i + 1 for i in stops],
            robot=self.robot,
            step_rate=self.cfg.step_rate,
            friction=self.friction,
            allow_point=True,
        )
        self._set_route(now, route, len(points))

    def _set_route(self, now: float, route: Route, n_waypoints: int) -> None:
        self.route = route
        self.start = route.xy[0].copy()
        self.goal = route.end.copy()
        tol = self.accepted.tolerance if self.accepted else self.cfg.goal_tolerance
        stop_wp = bool(self.request and self.request.stop_at_waypoints)
        self.progress = Progress(route, tol, n_waypoints, stop_wp)
        if self.est.initialised:
            self.progress.update(self.est.position, self.cfg.paths.search_window)
        speed = self.accepted.speed if self.accepted else self.closed.cruise_speed
        self._eta = remaining_times(
            route, min(speed, self.closed.cruise_speed), self.cfg.closed_loop.brake_decel
        )
        self.strategy.begin(now, route, self.est, self.steps)

    @property
    def moving(self) -> bool:
        """Following a moving goal (a /goal_pose stream)."""
        return self._streaming

    @property
    def running(self) -> bool:
        """A goal is being driven to (not reached, stopped or refused)."""
        return (
            self.goal is not None
            and not self.stopped
            and self.phase not in (Phase.IDLE, Phase.REACHED, Phase.REJECTED)
        )

    def stop(self, now: float) -> None:
        """Decelerate and hold (closed loop: brake to the stop point ahead and hold it)."""
        self._streaming = False
        self.target_velocity = np.zeros(2)
        self._topic_goal = None
        if self.goal is None or self.phase in (Phase.IDLE, Phase.REJECTED) or (self.route is None):
            self.phase = Phase.HOLDING
            self.text = 'stop requested: holding'
            self.stopped = True
            self._pending = None
            return
        self.stopping = True
        self.phase = Phase.DECELERATING
        self.text = 'stop requested: decelerating'
        if self.cfg.strategy == 'paper':
            self.strategy.brake(now)
            return
        v = self.est.velocity
        sp = math.hypot(v[0], v[1])
        d = sp * sp / (2.0 * self.cfg.closed_loop.brake_decel)
        p = self.est.position
        target = p + (v / sp * max(d, 0.003) if sp > 1e-6 else np.array([0.003, 0.0]))
        route = build_route(
            np.array([p, target]),
            self.cfg.paths,
            self.cfg.closed_loop.brake_decel,
            self.cfg.closed_loop.cruise_speed_max,
            allow_point=True,
        )
        self.accepted = Accepted(self.closed.cruise_speed_cap(), self.cfg.goal_tolerance)
        self._set_route(now, route, 1)

    # ------------------------------------------------------------------ inputs
    def on_pose(
        self,
        stamp: float,
        x: float,
        y: float,
        quat: tuple[float, float, float, float] | None,
        orientation_confidence: float,
        now: float,
        confidence: float = 1.0,
    ) -> bool:
        """A tracked centre position (m) stamped with the image time and its confidence
        (0..1, the TrackerStatus's). False if unusable: not finite, or a low-confidence fix
        (below min_pose_confidence: counted, not used; only such fixes are a camera loss)."""
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(stamp)):
            return False
        if not confidence >= self.cfg.min_pose_confidence:  # NaN too
            self.poses_low_confidence += 1
            self.low_confidence = confidence if math.isfinite(confidence) else 0.0
            return False
        self.last_pose_time = now
        self.tracker_lost = False
        self.low_confidence = None
        z = np.array([x, y], dtype=float)
        R_meas = None
        if quat is not None and all(math.isfinite(c) for c in quat) and math.hypot(*quat) > 0.5:
            R_meas = quat_wxyz_to_matrix(quat)
        if not self.est.initialised:
            # the start orientation is the configured one: a stripe fit may be a symmetric
            # branch until the tracker has our prior; later fixes are gated against it
            self.est.reset(now, z, self.R0)
            self.pose_ever = True
            if self._pending is not None:
                self._begin_route(now, *self._pending)
            return True
        ok = self.est.update_position(min(stamp, self.est.t), z)
        if ok and R_meas is not None:
            self.on_orientation(stamp, quat, orientation_confidence)
        return ok

    def on_pose_message(
        self, stamp: float, x: float, y: float, quat: tuple[float, float, float, float], now: float
    ) -> bool:
        """A /glory/pose (centre m, stripe orientation w, x, y, z). While TrackerStatus
        messages are expected it waits for the one of the same image stamp (its confidence
        gates the position, `on_pose`); without any, it is used at once (orientation unused:
        its confidence is unknown). True when used now."""
        if not (self.tracker_status_expected or self.tracker_status_seen):
            return self.on_pose(stamp, x, y, quat, 0.0, now)
        pair = self.pairing.add_pose(stamp, (x, y, quat))
        return pair is not None and self._use_pair(pair, now)

    def on_tracker_status(
        self,
        stamp: float,
        lost: bool,
        confidence: float,
        orientation_confidence: float,
        now: float,
    ) -> bool:
        """A TrackerStatus: LOST starts the camera-loss brake at once; the confidences
        (0..1, non-finite taken as 0) go with the pose of the same stamp. True when that pose
        was waiting and is now used."""
        self.tracker_status_seen = True
        if lost:
            self.tracker_lost = True
        c = confidence if math.isfinite(confidence) else 0.0
        oc = orientation_confidence if math.isfinite(orientation_confidence) else 0.0
        pair = self.pairing.add_status(stamp, (c, oc))
        return pair is not None and self._use_pair(pair, now)

    def _use_pair(self, pair: tuple, now: float) -> bool:
        stamp, (x, y, quat), (conf, orientation_conf) = pair
        return self.on_pose(stamp, x, y, quat, orientation_conf, now, confidence=conf)

    def on_orientation(
        self, stamp: float, quat: tuple[float, float, float, float], confidence: float
    ) -> bool:
        """The tracker's stripe orientation (w, x, y, z) body -> map of the image at ``stamp``
        with its confidence (0..1). Used when confident and close to the estimate."""
        if not self.est.initialised or not math.isfinite(confidence):
            return False
        if not all(math.isfinite(c) for c in quat) or math.hypot(*quat) < 0.5:
            return False
        return self.est.update_orientation(
            min(stamp, self.est.t), quat_wxyz_to_matrix(quat), confidence
        )

    def on_weights(self, stamp: float, steps: np.ndarray | list[int]) -> bool:
        """Weight feedback: step counts at ``stamp``; commands stamped at or after it are
        added on top (they were not applied yet). Returns False (and changes nothing) for a
        message that does not fit: wrong size, outside the travel, or a stamp outside the
        span of the commands sent (another clock: check use_sim_time)."""
        s = np.asarray(steps, dtype=np.int64).reshape(-1)
        if s.shape != (4,) or not math.isfinite(stamp):
            return False
        if np.any(s < self.robot.step_min) or np.any(s > self.robot.step_max):
            return False
        if self.commands:
            t_first, t_last = self.commands[0][0], self.commands[-1][0]
            if stamp < t_first - 1.0 or stamp > t_last + 1.0:
                self.weights_ignored += 1
                return False
        pending = np.zeros(4, dtype=np.int64)
        for t, d in self.commands:
            if t >= stamp - 1e-9:
                pending += d
        self.steps = np.clip(s + pending, self.robot.step_min, self.robot.step_max)
        self.weights_used += 1
        return True

    # ------------------------------------------------------------------ per step
    def step(self, now: float) -> np.ndarray:
        """The motor status (int8[4]) for the step starting at ``now``."""
        dt = self.dt
        if self.t_last_step is not None and now > self.t_last_step:
            dt = min(now - self.t_last_step, 0.25)
        self.t_last_step = now
        if self.est.initialised:
            cb = self.robot.com_body(self.steps)
            self.est.predict(dt, cb)
        direction = self._decide(now)
        if not is_valid_command(
            self.previous, direction, self.steps, self.robot.step_min, self.robot.step_max
        ):  # cannot happen (drawn from the allowed rows); never send an illegal command
            direction = HOLD.copy()
        self.steps = self.steps + direction
        self.previous = direction
        self.commands.append((now, direction.astype(np.int64)))
        self.strategy.after_step(direction)
        self.n_steps += 1
        return direction

    def _driving(self) -> bool:
        """A route is being driven or braked (not before the first goal, after it was
        reached or after a stop that ended): only then may a camera loss move the weights (a
        planner without a goal, e.g. a respawned one, holds)."""
        return self.route is not None and not self.stopped and self.reached_time is None

    def _decide(self, now: float) -> np.ndarray:
        cfg = self.cfg
        pose_silent = self.tracker_lost or now - self.last_pose_time > cfg.pose_timeout
        if self.output_lost:
            if self.phase != Phase.HOLDING or self.text != self.output_lost:
                self._held_phase = self.phase
            self.phase = Phase.HOLDING
            self.text = self.output_lost
            return HOLD.copy()
        if self._held_phase is not None:  # the commands reach the robot again
            self.phase, self._held_phase = self._held_phase, None
            self.text = 'motor commands delivered again: resuming'
        if not self.pose_ever or pose_silent:
            entering = not self._camera_hold
            if self.pose_ever or self.phase not in (Phase.IDLE, Phase.REJECTED):
                self.phase = Phase.HOLDING
                self.text = f'{self._loss_reason()}: holding'
                self._camera_hold = True
            self._paused = True
            silent_for = now - self.last_pose_time - cfg.pose_timeout
            if (
                self.pose_ever
                and cfg.strategy == 'closed_loop'
                and self.est.initialised
                and self._driving()
                and silent_for <= cfg.dead_reckoning_time
            ):
                # camera loss (issue 13): brake to rest on the estimator's prediction from
                # the commands sent, then keep the COM over the contact point, lowered
                if entering:
                    # brake from the track's velocity, not the noisy velocity state
                    v = self.est.track_velocity(self.last_pose_time, self.loss_brake.track_window)
                    if v is not None:
                        self.est.set_velocity(v)
                moving = math.hypot(*self.est.velocity) > cfg.reached_speed
                self.text = f'{self._loss_reason()}: ' + (
                    'braking on dead reckoning'
                    if moving
                    else 'at rest by dead reckoning, weights rebalanced: holding'
                )
                allowed = allowed_mask(self.previous, self.steps, self.lim_lo, self.lim_hi)
                idx = brake_to_rest(self.closed, self.est, self.steps, allowed, self.loss_brake)
                return MOTOR_MOVEMENT[idx].copy()
            return HOLD.copy()
        if self._paused:
            self._paused = False
            if self.phase == Phase.HOLDING and self._camera_hold:
                self.phase = (
                    Phase.ACCELERATING
                    if self.goal is not None and not self.stopped
                    else Phase.IDLE
                )
                self.text = 'poses back: resuming' if self.goal is not None else 'no goal yet'
            self._camera_hold = False
        if self.route is None:
            return HOLD.copy()
        if self.stopped and cfg.strategy == 'paper':
            return HOLD.copy()
        allowed = allowed_mask(self.previous, self.steps, self.lim_lo, self.lim_hi)
        pr = self.progress
        pr.update(self.est.position, cfg.paths.search_window, cfg.paths.off_path_distance)
        target = None
        if self._streaming and self._topic_goal is not None and not self.stopping:
            age = now - self._topic_goal[0]
            if age <= cfg.moving_goal_window:
                target = self._topic_goal[1] + self.target_velocity * age
            else:  # the stream ended: the last goal is a fixed goal
                self._streaming = False
                self.target_velocity = np.zeros(2)
        ctx = StepContext(
            now=now,
            est=self.est,
            steps=self.steps,
            previous=self.previous,
            allowed=allowed,
            progress=pr,
            stopping=self.stopping,
            arena=self.arena,
            speed_limit=self.accepted.speed if self.accepted else math.inf,
            target_velocity=self.target_velocity if target is not None else np.zeros(2),
            target_point=target,
            off_path_distance=cfg.paths.off_path_distance,
            spacing=cfg.paths.spacing,
        )
        decision = self.strategy.decide_step(ctx)
        self.v_ref = decision.v_ref
        self._bookkeep(now, decision, moving=target is not None)
        return MOTOR_MOVEMENT[decision.index].copy()

    def _bookkeep(self, now: float, d: Decision, moving: bool) -> None:
        """Phase and stops from the decision and where the ball is."""
        cfg = self.cfg
        if d.motion is ProfilePhase.DONE or cfg.strategy == 'paper':
            done = d.motion is ProfilePhase.DONE
            if self.stopping:
                self.phase = Phase.HOLDING if done else Phase.DECELERATING
                if done:
                    self.stopped = True
                    self.text = 'stopped'
            else:
                self.phase = _PROFILE_PHASE[d.motion]
                if done:
                    self.text = 'profile complete (open loop): at the goal by the model'
            return
        pr = self.progress
        p = self.est.position
        speed = math.hypot(*self.est.velocity)
        tol = pr.tolerance
        stops = pr.route.stops
        # an intermediate stop made: go on to the next
        if pr.stop_index < len(stops) - 1:
            stop_xy = pr.route.xy[pr.route.index_at(stops[pr.stop_index])]
            if math.hypot(*(stop_xy - p)) <= tol and speed <= cfg.reached_speed:
                pr.stop_made()
        at_end = pr.stop_index >= len(stops) - 1 and pr.s >= pr.route.length - max(3.0 * tol, 0.05)
        dist = math.hypot(self.goal[0] - p[0], self.goal[1] - p[1])
        if not moving and at_end and dist <= tol and speed <= cfg.reached_speed:
            if self.stopping:
                self.phase = Phase.HOLDING
                self.text = 'stopped: holding position'
                self.stopped = True
            else:
                if self.phase != Phase.REACHED:
                    self.reached_time = now
                self.phase = Phase.REACHED
                self.text = 'goal reached: holding position'
        elif self.phase == Phase.REACHED and dist <= 3.0 * tol:
            pass
        elif not self.stopped:
            self.phase = _PROFILE_PHASE[d.motion]

    def _loss_reason(self) -> str:
        """Why the camera counts as lost (the HOLDING text's start)."""
        if self.tracker_lost:
            return 'tracker reports LOST'
        if self.low_confidence is not None:
            return (
                f'only low-confidence fixes ({self.low_confidence:.2f} < min_pose_confidence '
                f'{self.cfg.min_pose_confidence:g})'
                + (f' for more than {self.cfg.pose_timeout:g} s' if self.pose_ever else '')
            )
        if not self.pose_ever:
            return 'no pose received yet'
        return f'pose stream silent for more than {self.cfg.pose_timeout:g} s'

    # ------------------------------------------------------------------ outputs
    def status(self, now: float) -> Status:
        goal = (
            (math.nan, math.nan)
            if self.goal is None
            else (float(self.goal[0]), float(self.goal[1]))
        )
        if self.est.initialised:
            p = self.est.position
            v = self.est.velocity
            speed = math.hypot(v[0], v[1])
        else:
            p = None
            speed = 0.0
        if self.goal is not None and p is not None:
            dist = math.hypot(self.goal[0] - p[0], self.goal[1] - p[1])
            if (
                self.request is not None
                and self.request.kind is not GoalKind.POSE
                and (self.progress is not None and not self.stopping)
            ):
                dist = self.progress.distance_remaining
            ct = self.progress.cross_track if self.progress is not None else 0.0
        else:
            dist = math.nan
            ct = 0.0
        return Status(self.phase, goal, dist, speed, ct, self.cfg.strategy, self.text)

    def stop_state(self) -> StopState | None:
        """A copy of what the stop sequence is computed from (stop_sequence.py), or None when
        there is nothing to stop: no estimate yet, or at rest and not driving a goal (the
        robot's plain hold is then right). A non-finite state is returned as is: the
        sequencer refuses it (``StopState.finite``)."""
        if not self.est.initialised or not self.pose_ever:
            return None
        v = self.est.velocity
        if not self.running and math.hypot(v[0], v[1]) <= self.cfg.reached_speed:
            return None
        e = self.est
        # the planner would go on toward its reference speed (accelerating to the cruise, or
        # braking for the goal), along the motion
        speed = math.hypot(v[0], v[1])
        desired = v.copy()
        if self.running and speed > 0.05 and math.isfinite(self.v_ref):
            desired = v * (self.v_ref / speed)
        return StopState(
            position=e.position.copy(),
            velocity=v.copy(),
            R=e.R.copy(),
            bias=e.bias.copy(),
            friction=e.friction,
            disturbance=e.disturbance.copy(),
            steps=self.steps.copy(),
            previous=self.previous.copy(),
            desired=desired,
        )

    def stop_sequence(self, delay: float = 0.0) -> StopPlan | None:
        """The stop sequence the robot should hold now (None: clear it, the robot holds):
        computed synchronously (the node computes ``stop_state()`` in a worker process);
        ``delay``: it reaches the robot this long (s) after now, predicted as the node does
        (``cruise_for``)."""
        st = self.stop_state()
        if st is None:
            return None
        return self.stop_sequencer.compute(st, cruise_for(self.cfg.stop_sequence, delay))

    def eta(self) -> float:
        """Estimated time still to go on the active route, s (0 without one)."""
        if self.progress is None:
            return 0.0
        return float(self._eta[min(self.progress.index, len(self._eta) - 1)])
