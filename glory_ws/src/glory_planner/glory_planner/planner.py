"""The planner core: one robot's goals, inputs, phases and per-step decision (no ROS).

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
rule and the travel limits (it is drawn from the allowed rows of motor_movement).

`Planner` composes small parts and dispatches each step between them; it never names a
strategy (the strategy answers for itself, strategy.py; registry.py builds it):

    goals   goal_intake.GoalIntake     requests, preemption, stop, moving goals, the route
    inputs  inputs.PoseIntake          poses, TrackerStatus pairing, orientation, camera silence
    weights inputs.WeightFeedback      commands sent, /glory/weights
    phases  phases.PhaseMachine        phase, text, REACHED / stopped bookkeeping
    configure(config)                  changed NEXT_GOAL settings, taken at the next goal
    loss    camera_loss.CameraLossPolicy  HOLDING, the dead-reckoning brake, resume
    stop_state() / stop_sequence()     the stop-state snapshot (stop_state.py) and sequence
"""

from __future__ import annotations

from dataclasses import dataclass, fields, is_dataclass
import math

from glory_common.rotations import quat_wxyz_to_matrix
from glory_sim.model import Model, RobotParams, make_params
import numpy as np

from .arena import Arena, default_arena
from .brake import BrakePolicy
from .camera_loss import CameraLossPolicy
from .config import STRATEGIES, PlannerConfig, PlannerConfigError
from .estimator import Estimator
from .goal_intake import GoalIntake, GoalResult, ScheduledRoute
from .goals import GoalKind, GoalRequest
from .inputs import PoseIntake, Quat, WeightFeedback
from .motor import HOLD, MOTOR_MOVEMENT, allowed_mask, is_valid_command
from .outcomes import Phase
from .phases import PhaseMachine
from .registry import make_strategy
from .robot import RobotConstants
from .stop_schedule import cruise_for
from .stop_sequence import StopPlan, StopSequencer
from .stop_state import StopState, snapshot

__all__ = [
    'NEXT_GOAL',
    'STRATEGIES',
    'GoalResult',
    'Planner',
    'PlannerConfig',
    'PlannerConfigError',
    'Status',
]


#: The settings a running planner takes at the next goal (`Planner.configure`), with why that
#: is safe: each is read when a goal is checked, planned or driven, none is state carried from
#: one goal to the next. Names of PlannerConfig's fields or of its sub-configs' (unique).
NEXT_GOAL: dict[str, str] = {
    'goal_tolerance': 'a goal keeps the tolerance it was accepted with',
    'moving_goal_window': 'read as each /goal_pose arrives',
    'cruise_fraction': "a goal's cruise is derived when it is accepted",
    'adaptive_cruise': "a goal's cruise is derived when it is accepted",
    'brake_decel': "a goal's route and braking are planned when it begins",
    'moment_fraction': "the paper's profile is planned when a goal begins",
    'optimum_speed': "the paper's profile is planned when a goal begins",
    'corner_deviation': "a goal's route is built when it begins",
    'lateral_accel_max': "a goal's route is built when it begins",
    'max_waypoints': 'a limit checked when a goal arrives',
    'max_path_points': 'a limit checked when a goal arrives',
}


def fixed_changes(old: PlannerConfig, new: PlannerConfig) -> list[str]:
    """The settings that differ between ``old`` and ``new`` and are not in `NEXT_GOAL`."""
    changed = []
    for f in fields(PlannerConfig):
        a, b = getattr(old, f.name), getattr(new, f.name)
        if is_dataclass(a):
            changed += [g.name for g in fields(a) if getattr(a, g.name) != getattr(b, g.name)]
        elif a != b:
            changed.append(f.name)
    return [name for name in changed if name not in NEXT_GOAL]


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


class Planner:
    """Goal-driven planner (the configured strategy) for one robot (module docstring)."""

    def __init__(self, config: PlannerConfig, params: RobotParams | None = None) -> None:
        cfg = self.cfg = config
        self.params = params if params is not None else make_params()
        rb = self.robot = RobotConstants.from_params(self.params)
        self.friction = (
            float(cfg.friction) if cfg.friction >= 0 else self.params.rolling_resistance
        )
        self.steps = _initial_steps(cfg, rb, self.params)
        self.lim_lo, self.lim_hi = _travel_limits(cfg, rb)
        self.previous = HOLD.copy()
        self.v_ref = math.nan  # the strategy's reference speed at the last step, m/s
        self.R0 = quat_wxyz_to_matrix(cfg.start_quat())
        self.est = Estimator(rb, cfg.estimator, self.friction)
        self.strategy = make_strategy(cfg, rb, self.params, self.friction)
        self.arena = (
            Arena.from_values(cfg.arena)
            if len(cfg.arena) != 1
            else default_arena(rb.R, cfg.arena_margin, cfg.camera_calibration)
        )
        self.dt = 1.0 / cfg.step_rate
        self.t_last_step: float | None = None
        self.n_steps = 0
        self.phases = PhaseMachine()
        self.goals = GoalIntake(
            cfg, rb, self.friction, self.arena, self.strategy, self.est, self.phases
        )
        self.inputs = PoseIntake(
            self.est,
            self.R0,
            cfg.min_pose_confidence,
            cfg.pose_timeout,
            lambda now: self.goals.begin_pending(now, self.steps),
        )
        self.weights = WeightFeedback(rb, cfg.step_rate)
        brake = BrakePolicy(cfg.loss_brake_decel, cfg.loss_brake_com_max, cfg.loss_brake_com_z)
        self.loss = CameraLossPolicy(
            brake, cfg.pose_timeout, cfg.dead_reckoning_time, cfg.reached_speed
        )
        # set by the node when the motor commands go nowhere (the reason); '' = delivered
        self.output_lost = ''
        self.stop_sequencer = self._stop_sequencer()
        self._next_cfg: PlannerConfig | None = None  # changed settings for the next goal

    def _stop_sequencer(self) -> StopSequencer:
        """The stop sequencer of the current configuration (it models the closed loop)."""
        cfg = self.cfg
        return StopSequencer(
            cfg.stop_sequence,
            self.params,
            self.robot,
            cfg.step_rate,
            self.lim_lo,
            self.lim_hi,
            self.friction,
            cfg.closed_loop,
        )

    # ------------------------------------------------------------------ state, read-only
    @property
    def phase(self) -> Phase:
        return self.phases.phase

    @property
    def text(self) -> str:
        return self.phases.text

    @property
    def running(self) -> bool:
        """A goal is being driven to (not reached, stopped or refused)."""
        return self.goals.running

    # ------------------------------------------------------------------ configuration
    def configure(self, config: PlannerConfig) -> None:
        """Take ``config`` at the next goal (`set_goal`, `start_goal`): the goal running now
        keeps the settings it began with. Only `NEXT_GOAL` settings may differ from the
        running configuration (PlannerConfigError naming the others)."""
        fixed = fixed_changes(self.cfg, config)
        if fixed:
            raise PlannerConfigError(
                f'planner: {", ".join(fixed)} cannot change while the planner runs'
            )
        self._next_cfg = config

    @property
    def next_config(self) -> PlannerConfig | None:
        """The configuration waiting for the next goal (None: nothing changed)."""
        return self._next_cfg

    def _take_next_config(self) -> None:
        cfg, self._next_cfg = self._next_cfg, None
        if cfg is None:
            return
        self.cfg = self.goals.cfg = cfg
        self.strategy.reconfigure(cfg)
        self.stop_sequencer = self._stop_sequencer()

    # ------------------------------------------------------------------ goals
    def set_goal(self, x: float, y: float, frame_id: str, now: float) -> GoalResult:
        """A /goal_pose: accept (preempting the current goal) or refuse with the reason.

        Goals arriving within ``moving_goal_window`` of the previous one form a moving goal:
        the planner follows the latest with the stream's estimated velocity."""
        self._take_next_config()
        return self.goals.set_goal(x, y, frame_id, now, self.steps)

    def start_goal(
        self, req: GoalRequest, now: float, schedule: ScheduledRoute | None = None
    ) -> GoalResult:
        """Accept a goal request (preempting the current goal) or refuse it with the error
        code and the reason; a refusal while another goal runs changes nothing.
        ``schedule``: several robots (arena_plan): the route and its time law to follow."""
        self._take_next_config()
        return self.goals.start_goal(req, now, self.steps, schedule=schedule)

    def stop(self, now: float) -> None:
        """Decelerate and hold (the strategy's brake; closed loop: to the stop point ahead)."""
        self.goals.stop(now, self.steps)

    # ------------------------------------------------------------------ inputs
    def on_pose(
        self,
        stamp: float,
        x: float,
        y: float,
        quat: Quat | None,
        orientation_confidence: float,
        now: float,
        confidence: float = 1.0,
    ) -> bool:
        """A tracked centre (m) with its confidence; False if unusable (`PoseIntake`)."""
        return self.inputs.on_pose(stamp, x, y, quat, orientation_confidence, now, confidence)

    def on_pose_message(self, stamp: float, x: float, y: float, quat: Quat, now: float) -> bool:
        """A /glory/pose, paired with its TrackerStatus when one is expected (`PoseIntake`)."""
        return self.inputs.on_pose_message(stamp, x, y, quat, now)

    def on_tracker_status(
        self,
        stamp: float,
        lost: bool,
        confidence: float,
        orientation_confidence: float,
        now: float,
    ) -> bool:
        """A TrackerStatus (LOST: the camera-loss brake at once; `PoseIntake`)."""
        return self.inputs.on_tracker_status(stamp, lost, confidence, orientation_confidence, now)

    def on_weights(self, stamp: float, steps: np.ndarray | list[int]) -> bool:
        """Weight feedback: step counts at ``stamp`` (`WeightFeedback.steps_now`); False, and
        nothing changes, for a message that does not fit."""
        now_steps = self.weights.steps_now(stamp, steps)
        if now_steps is None:
            return False
        self.steps = now_steps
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
        direction = self.decide(now)
        if not is_valid_command(
            self.previous, direction, self.steps, self.robot.step_min, self.robot.step_max
        ):  # cannot happen (drawn from the allowed rows); never send an illegal command
            direction = HOLD.copy()
        self.steps = self.steps + direction
        self.previous = direction
        self.weights.record(now, direction)
        self.strategy.after_step(direction)
        self.n_steps += 1
        return direction

    def decide(self, now: float) -> np.ndarray:
        """This step's status: held while the output is lost, the camera-loss policy without
        a fix, else the strategy's decision with the phase bookkeeping."""
        if self.output_lost:
            self.phases.output_lost(self.output_lost)
            return HOLD.copy()
        self.phases.output_back()
        goals = self.goals
        if self.inputs.silent(now):
            motion = (self.previous, self.steps, self.lim_lo, self.lim_hi)
            controller = self.strategy.loss_brake()
            return self.loss.step(
                now, self.inputs, self.phases, self.est, controller, goals.driving, motion
            )
        self.loss.resume(self.phases, goals.goal is not None)
        if goals.route is None or (self.phases.stopped and self.strategy.open_loop):
            return HOLD.copy()
        allowed = allowed_mask(self.previous, self.steps, self.lim_lo, self.lim_hi)
        ctx = goals.step_context(now, self.steps, self.previous, allowed)
        decision = self.strategy.decide_step(ctx)
        self.v_ref = decision.v_ref
        self.phases.after_decision(
            now,
            decision,
            open_loop=self.strategy.open_loop,
            progress=ctx.progress,
            est=self.est,
            goal=goals.goal,
            reached_speed=self.cfg.reached_speed,
            moving=ctx.target_point is not None,
        )
        return MOTOR_MOVEMENT[decision.index].copy()

    # ------------------------------------------------------------------ outputs
    def status(self, now: float) -> Status:
        """The PlannerStatus content: phase, goal (NaN without one), distance still to go
        (along the route for waypoints and paths), speed, cross-track, strategy, text."""
        g = self.goals
        goal = (math.nan, math.nan) if g.goal is None else (float(g.goal[0]), float(g.goal[1]))
        speed, dist, ct = 0.0, math.nan, 0.0
        if self.est.initialised:
            p, v = self.est.position, self.est.velocity
            speed = math.hypot(v[0], v[1])
            if g.goal is not None:
                dist = math.hypot(g.goal[0] - p[0], g.goal[1] - p[1])
                along = g.request is not None and g.request.kind is not GoalKind.POSE
                if along and g.progress is not None and not self.phases.stopping:
                    dist = g.progress.distance_remaining
                ct = g.progress.cross_track if g.progress is not None else 0.0
        return Status(self.phase, goal, dist, speed, ct, self.strategy.name, self.text)

    def stop_state(self) -> StopState | None:
        """A copy of what the stop sequence is computed from (`stop_state.snapshot`), or
        None when there is nothing to stop."""
        if not self.inputs.pose_ever:
            return None
        return snapshot(
            self.est, self.steps, self.previous, self.running, self.v_ref, self.cfg.reached_speed
        )

    def stop_sequence(self, delay: float = 0.0) -> StopPlan | None:
        """The stop sequence the robot should hold now (None: clear it, the robot holds):
        computed synchronously (the node computes ``stop_state()`` in its worker thread);
        ``delay``: it reaches the robot this long (s) after now (``cruise_for``)."""
        st = self.stop_state()
        if st is None:
            return None
        return self.stop_sequencer.compute(st, cruise_for(self.cfg.stop_sequence, delay))

    def eta(self) -> float:
        """Estimated time still to go on the active route, s (0 without one)."""
        return self.goals.eta.at(self.goals.progress)


def _initial_steps(cfg: PlannerConfig, rb: RobotConstants, params: RobotParams) -> np.ndarray:
    """The weight steps at start: ``initial_steps``, else glory_sim's default (mid-travel)."""
    if len(cfg.initial_steps) != 4:
        steps = Model(params).steps  # glory_sim's default: middle of the travel
    else:
        steps = tuple(int(s) for s in cfg.initial_steps)
        for i, s in enumerate(steps):
            if not rb.step_min <= s <= rb.step_max:
                raise PlannerConfigError(
                    f'planner initial_steps[{i}] = {s}: outside the travel '
                    f'[{rb.step_min}, {rb.step_max}] steps'
                )
    return np.array(steps, dtype=np.int64)


def _travel_limits(cfg: PlannerConfig, rb: RobotConstants) -> tuple[int, int]:
    """The steps the planner commands within: the travel less ``travel_margin`` each end."""
    m = int(cfg.travel_margin)
    if m < 0 or 2 * m >= rb.step_max - rb.step_min:
        raise PlannerConfigError(
            f'planner travel_margin = {m}: must be >= 0 and leave travel (range '
            f'{rb.step_max - rb.step_min} steps)'
        )
    return rb.step_min + m, rb.step_max - m
