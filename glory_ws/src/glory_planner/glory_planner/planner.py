"""The planner core: goals, phases, state estimation and the per-step decision (no ROS).

One `Planner` drives one robot. The node (planner_node.py) calls, on the node clock:

    planner.set_goal(x, y, frame_id, now)        -> GoalResult (accepted or the reason)
    planner.stop(now)                            decelerate and hold
    planner.on_pose(stamp, x, y, quat, conf, now) tracked centre (m), stripe orientation
    planner.on_weights(stamp, steps)             optional weight feedback
    planner.step(now)                            -> int8[4] motor status for this step

and publishes `planner.status(now)`. Every status returned by `step` obeys the no-reversal
rule and the travel limits (it is drawn from the allowed rows of motor_movement).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import math

from glory_common.params import ParamError, setting, validate_fields
from glory_common.rotations import quat_wxyz_normalize, quat_wxyz_to_matrix
from glory_sim.model import PRESETS, Model, RobotParams, make_params, preset_quaternion
import numpy as np

from .closed_loop import ClosedLoopConfig, ClosedLoopStrategy
from .estimator import Estimator, EstimatorConfig
from .motor import HOLD, MOTOR_MOVEMENT, allowed_mask, is_valid_command
from .outcomes import Phase, ProfilePhase
from .pairing import OrientationPairing
from .paper import PaperConfig, PaperStrategy
from .robot import RobotConstants

STRATEGIES = ('closed_loop', 'paper')


class PlannerConfigError(ParamError):
    """A planner setting is invalid (names the setting, the value and what is allowed)."""


@dataclass(frozen=True)
class PlannerConfig:
    """Planner options (SI units); ranges enforced here. config/planner.yaml: the node's."""

    strategy: str = setting(
        'closed_loop', "'closed_loop' (default) or 'paper' (Sec. 5, open loop)", choices=STRATEGIES
    )
    step_rate: float = setting(
        100.0,
        'stepper step rate: one MotorCommand per step period',
        unit='steps/s',
        min=1.0,
        max=1000.0,
    )
    frame_id: str = setting('map', 'the only frame goals and poses may be given in')
    accept_empty_frame: bool = setting(
        True, "take a /goal_pose with an empty frame_id as being in 'map'"
    )
    arena: tuple[float, ...] = setting(
        (-0.4, 2.0, -0.4, 2.8),
        'goal area [x_min, x_max, y_min, y_max] (map)',
        unit='m',
        lengths=(4,),
    )
    pose_timeout: float = setting(
        0.5,
        'without /glory/pose for this long: holding (all motors 0)',
        unit='s',
        min=0.0,
        min_open=True,
    )
    # steps kept free at each end of the travel: missed steps make the real weight lag the
    # commanded count, so a command at the very limit could be beyond it in reality
    travel_margin: int = setting(20, "steps kept free at each end of the weights' travel", min=0)
    goal_tolerance: float = setting(
        0.01, 'REACHED inside this distance of the goal', unit='m', min=0.0, min_open=True
    )
    reached_speed: float = setting(
        0.01, 'REACHED only below this speed', unit='m/s', min=0.0, min_open=True
    )
    friction: float = setting(
        -1.0,
        'rolling resistance the planner assumes (< 0: the robot parameters)',
        unit='N m s/rad',
        min=-1.0,
    )
    initial_orientation: str = setting(
        'paper_6_1',
        'orientation preset at start (glory_sim presets)',
        choices=tuple(sorted(PRESETS)),
    )
    initial_quat: tuple[float, ...] = setting(
        (0.0,), 'initial orientation (w, x, y, z) body->map; [0] = use the preset', lengths=(1, 4)
    )
    initial_steps: tuple[int, ...] = setting(
        (0,),
        'initial weight steps (4 ints); [0] = middle of the travel',
        lengths=(1, 4),
        item='int',
    )
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    closed_loop: ClosedLoopConfig = field(default_factory=ClosedLoopConfig)
    paper: PaperConfig = field(default_factory=PaperConfig)

    def __post_init__(self) -> None:
        if self.initial_steps is None:  # older callers: None = middle of the travel
            object.__setattr__(self, 'initial_steps', (0,))
        validate_fields(self)
        a = self.arena
        if a[0] >= a[1] or a[2] >= a[3]:
            raise ParamError(
                f"parameter 'arena': {list(a)} has min >= max; give [x_min, x_max, y_min, "
                'y_max] in m with min < max; set it with -p arena:=[...]'
            )
        if len(self.initial_quat) == 4 and math.hypot(*self.initial_quat) < 1e-9:
            raise ParamError(
                f"parameter 'initial_quat': {list(self.initial_quat)} is not a rotation; "
                'give a unit (w, x, y, z) or [0] for the preset'
            )

    def validate(self) -> PlannerConfig:
        """Kept for callers: the ranges are enforced at construction."""
        return self

    @property
    def friction_or_nan(self) -> float:
        """The configured friction, NaN when it is to come from the robot parameters."""
        return self.friction if self.friction >= 0 else math.nan

    def start_quat(self) -> tuple[float, float, float, float]:
        """The start orientation (w, x, y, z): initial_quat, else the preset."""
        if len(self.initial_quat) == 4:
            return quat_wxyz_normalize(self.initial_quat)
        return tuple(preset_quaternion(self.initial_orientation))


@dataclass(frozen=True)
class GoalResult:
    accepted: bool
    reason: str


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
        self.R0 = quat_wxyz_to_matrix(self.cfg.start_quat())
        self.est = Estimator(rb, self.cfg.estimator, self.friction)
        self.closed = ClosedLoopStrategy(
            rb, self.cfg.closed_loop, self.cfg.step_rate, self.friction
        )
        self.paper = PaperStrategy(
            rb, self.cfg.paper, self.cfg.step_rate, self.friction, self.params
        )
        self.dt = 1.0 / self.cfg.step_rate
        self.goal: np.ndarray | None = None
        self.start = np.zeros(2)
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
        self._start_pending = False
        self.weights_used = 0
        self.weights_ignored = 0
        self.pairing = OrientationPairing()

    # ------------------------------------------------------------------ inputs
    def set_goal(self, x: float, y: float, frame_id: str, now: float) -> GoalResult:
        """Accept or reject a goal; a valid goal preempts the current one."""
        reason = self._check_goal(x, y, frame_id)
        if reason:
            self.n_rejected_goals += 1
            if not self.running:
                # nothing runs: the rejection is the planner's state
                self.phase = Phase.REJECTED
                self.text = f'goal rejected: {reason}'
            # else the running goal keeps its phase and text; the caller reports it once
            return GoalResult(False, reason)
        self.goal = np.array([float(x), float(y)])
        self.start = self.est.position.copy() if self.est.initialised else np.zeros(2)
        self.stopping = False
        self.stopped = False
        self.reached_time = None
        self.goal_time = now
        self.phase = Phase.ACCELERATING
        self.text = f'goal ({x:.3f}, {y:.3f}) m accepted'
        # without a pose yet, the straight line (and the paper's profile) starts at the first
        self._start_pending = not self.est.initialised
        if self.cfg.strategy == 'paper' and not self._start_pending:
            self.paper.start_mission(now, self.start, self.goal, self.est.R, self.steps)
        return GoalResult(True, '')

    @property
    def running(self) -> bool:
        """A goal is being driven to (or held after stop/reach is not yet reported)."""
        return (
            self.goal is not None
            and not self.stopped
            and self.phase not in (Phase.IDLE, Phase.REACHED, Phase.REJECTED)
        )

    def _check_goal(self, x: float, y: float, frame_id: str) -> str:
        if not (math.isfinite(x) and math.isfinite(y)):
            return f'goal position ({x}, {y}) is not finite; send finite x, y in metres'
        frame = frame_id or ''
        if frame != self.cfg.frame_id and not (frame == '' and self.cfg.accept_empty_frame):
            return f'goal frame {frame!r} is unknown; give the goal in frame {self.cfg.frame_id!r}'
        x0, x1, y0, y1 = self.cfg.arena
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            return (
                f'goal ({x:.3f}, {y:.3f}) m is outside the arena x in [{x0}, {x1}], '
                f'y in [{y0}, {y1}] m'
            )
        return ''

    def stop(self, now: float) -> None:
        """Decelerate and hold (closed loop: brake to a stop point and hold it)."""
        if self.goal is None or self.phase in (Phase.IDLE, Phase.REJECTED):
            self.phase = Phase.HOLDING
            self.text = 'stop requested: holding'
            self.stopped = True
            return
        self.stopping = True
        self.phase = Phase.DECELERATING
        self.text = 'stop requested: decelerating'
        if self.cfg.strategy == 'paper':
            self.paper.stop(now)
        else:
            v = self.est.velocity
            sp = math.hypot(v[0], v[1])
            d = sp * sp / (2.0 * self.cfg.closed_loop.brake_decel)
            p = self.est.position
            target = p + (v / sp * d if sp > 1e-6 else 0.0)
            self.start = p.copy()
            self.goal = np.asarray(target, dtype=float)

    def on_pose(
        self,
        stamp: float,
        x: float,
        y: float,
        quat: tuple[float, float, float, float] | None,
        orientation_confidence: float,
        now: float,
    ) -> bool:
        """A tracked centre position (m) stamped with the image time. False if unusable."""
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(stamp)):
            return False
        self.last_pose_time = now
        z = np.array([x, y], dtype=float)
        R_meas = None
        if quat is not None and all(math.isfinite(c) for c in quat) and math.hypot(*quat) > 0.5:
            R_meas = quat_wxyz_to_matrix(quat)
        if not self.est.initialised:
            # the start orientation is the configured one: a stripe fit may be a symmetric
            # branch until the tracker has our prior; later fixes are gated against it
            self.est.reset(now, z, self.R0)
            self.pose_ever = True
            if self.goal is not None and self._start_pending:
                self._start_pending = False
                self.start = z.copy()
                if self.cfg.strategy == 'paper':
                    self.paper.start_mission(now, self.start, self.goal, self.R0, self.steps)
            return True
        ok = self.est.update_position(min(stamp, self.est.t), z)
        if ok and R_meas is not None:
            self.on_orientation(stamp, quat, orientation_confidence)
        return ok

    def on_pose_orientation(self, stamp: float, quat: tuple[float, float, float, float]) -> None:
        """A pose's stripe orientation; used once the TrackerStatus of the same image stamp
        (its confidence) is here too (whichever arrives first waits, `OrientationPairing`)."""
        pair = self.pairing.add_orientation(stamp, quat)
        if pair is not None:
            self.on_orientation(*pair)

    def on_tracker_confidence(self, stamp: float, confidence: float) -> None:
        """A TrackerStatus's orientation confidence (0..1; non-finite taken as 0)."""
        c = confidence if math.isfinite(confidence) else 0.0
        pair = self.pairing.add_confidence(stamp, c)
        if pair is not None:
            self.on_orientation(*pair)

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
        if self.cfg.strategy == 'paper' and self.paper.active:
            self.paper.advance(direction)
        self.n_steps += 1
        return direction

    def _decide(self, now: float) -> np.ndarray:
        cfg = self.cfg
        pose_silent = now - self.last_pose_time > cfg.pose_timeout
        if not self.pose_ever or pose_silent:
            if self.pose_ever or self.phase not in (Phase.IDLE, Phase.REJECTED):
                self.phase = Phase.HOLDING
                self.text = (
                    f'pose stream silent for more than {cfg.pose_timeout} s: holding'
                    if self.pose_ever
                    else 'no pose received yet: holding'
                )
            self._paused = True
            return HOLD.copy()
        if self._paused:
            self._paused = False
            if self.phase == Phase.HOLDING and self.text.startswith(('pose', 'no pose')):
                self.phase = (
                    Phase.ACCELERATING
                    if self.goal is not None and not self.stopped
                    else Phase.IDLE
                )
                self.text = 'poses back: resuming' if self.goal is not None else 'no goal yet'
        if self.goal is None:
            return HOLD.copy()
        if self.stopped and cfg.strategy == 'paper':
            return HOLD.copy()
        allowed = allowed_mask(self.previous, self.steps, self.lim_lo, self.lim_hi)
        if cfg.strategy == 'paper':
            return self._decide_paper(now, allowed)
        return self._decide_closed(now, allowed)

    def _decide_closed(self, now: float, allowed: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        est = self.est
        if cfg.closed_loop.adaptive_cruise:
            c = min(max(est.friction, 0.5 * self.friction), 2.0 * self.friction)
            self.closed.set_cruise_for_friction(cfg.step_rate, c)
        v_des, s, e_ct = self.closed.desired_velocity(
            est.position, self.start, self.goal, self.stopping
        )
        idx = self.closed.decide(est, v_des, self.steps, allowed)
        # phase bookkeeping
        p = est.position
        dist = math.hypot(self.goal[0] - p[0], self.goal[1] - p[1])
        speed = math.hypot(*est.velocity)
        if dist <= cfg.goal_tolerance and speed <= cfg.reached_speed:
            if self.stopping:
                self.phase = Phase.HOLDING
                self.text = 'stopped: holding position'
                self.stopped = True
            else:
                if self.phase != Phase.REACHED:
                    self.reached_time = now
                self.phase = Phase.REACHED
                self.text = 'goal reached: holding position'
        elif self.phase == Phase.REACHED and dist <= 3.0 * cfg.goal_tolerance:
            pass
        elif not self.stopped:
            vd = math.hypot(*v_des)
            if self.stopping or vd < speed - 0.01 or vd < 0.95 * self.closed.cruise_speed:
                self.phase = (
                    Phase.DECELERATING if speed > vd or self.stopping else Phase.ACCELERATING
                )
            else:
                self.phase = (
                    Phase.CRUISING
                    if speed >= 0.9 * self.closed.cruise_speed
                    else Phase.ACCELERATING
                )
        return MOTOR_MOVEMENT[idx].copy()

    def _decide_paper(self, now: float, allowed: np.ndarray) -> np.ndarray:
        ph = self.paper.phase(now)
        idx = self.paper.decide(now, self.steps, self.previous, allowed)
        if not allowed[idx]:
            idx = 0
        done = ph is ProfilePhase.DONE
        if self.stopping:
            self.phase = Phase.HOLDING if done else Phase.DECELERATING
            if done:
                self.stopped = True
                self.text = 'stopped'
        else:
            self.phase = _PROFILE_PHASE[ph]
            if done:
                self.text = 'profile complete (open loop): at the goal by the model'
        return MOTOR_MOVEMENT[idx].copy()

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
            line = self.goal - self.start
            L = math.hypot(*line)
            if L > 1e-9:
                n = np.array([-line[1], line[0]]) / L
                ct = float(n @ (p - self.start))
            else:
                ct = 0.0
        else:
            dist = math.nan
            ct = 0.0
        return Status(self.phase, goal, dist, speed, ct, self.cfg.strategy, self.text)
