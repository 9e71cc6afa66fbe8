"""In-process closed loop: glory_sim's dynamic model + a camera model + the planner (no ROS).

The "camera" samples the simulated centre at the camera rate, adds Gaussian noise and
delivers each fix `latency_frames` frames later, stamped with its capture time (what the
tracker does); or glory_sim's renderer and glory_vision's tracker find the ball in a drawn
frame. Optionally the stripe orientation is delivered too, with noise and a confidence. The
planner never sees the model's state otherwise.

`Mission` builds the parts of mission_parts.py from a `MissionSpec` and `Mission.run` ticks
them once per step: the event script (frozen events: `Goal`, `StopRequest`, `Blackout`, `Decoy`,
`PlannerDies`), the camera, the goal sender, the onboard robot (with the stop schedule,
stop_schedule.py, while the planner lives) and the track recorder; the result is a frozen
`MissionResult`. `run_mission(spec)` is the one call. Used by the tests (Sec. 6.2 mission,
seeded disturbed goals) and the benches (bench/eval_missions.py, eval_navigation.py, ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

from glory_common.rotations import quat_wxyz_from_axis_angle, quat_wxyz_multiply
from glory_sim.model import Disturbances, Model, RobotParams, make_params, preset_quaternion
from glory_sim.onboard_stop import OnboardStop
import numpy as np

from .goals import GoalRequest
from .mission_figures import DeathFigures, death_figures
from .mission_parts import (
    CameraSpec,
    CircleTarget,
    GoalSender,
    OnboardRobot,
    SimulatedCamera,
    TrackRecorder,
)
from .outcomes import Phase
from .planner import Planner, PlannerConfig
from .stop_schedule import DelayedStopWorker

__all__ = [
    'Blackout',
    'CameraSpec',
    'CircleTarget',
    'Decoy',
    'Goal',
    'Mission',
    'MissionResult',
    'MissionSpec',
    'OnboardSpec',
    'PlannerDies',
    'StopRequest',
    'WorldSpec',
    'disturbed_spec',
    'run_mission',
]


# ---------------------------------------------------------------------- events
@dataclass(frozen=True)
class Goal:
    """At t s a new goal (x, y) m preempts (as /goal_pose)."""

    t: float
    x: float
    y: float


@dataclass(frozen=True)
class StopRequest:
    """At t s the planner's ~/stop."""

    t: float


@dataclass(frozen=True)
class Blackout:
    """From t s every camera fix is dropped for ``seconds``."""

    t: float
    seconds: float


@dataclass(frozen=True)
class Decoy:
    """From t s, for ``seconds``, every fix is replaced by one at (x, y) m of that position
    confidence, the orientation unknown (the tracker's stripeless disc)."""

    t: float
    seconds: float
    x: float
    y: float
    confidence: float


@dataclass(frozen=True)
class PlannerDies:
    """At t s the planner stops for good: the robot then does what the microcontroller does
    (glory_sim's OnboardStop: the last stop sequence, refreshed every stop_sequence_period
    while the planner lived, runs after watchdog_timeout without commands, then a hold)."""

    t: float


MissionEvent = Goal | StopRequest | Blackout | Decoy | PlannerDies


class EventScript:
    """The scripted events in time order; `due` hands out those whose time has come."""

    def __init__(self, events: tuple[MissionEvent, ...]) -> None:
        self.events = sorted(events, key=lambda e: e.t)

    @property
    def planner_dies(self) -> bool:
        """A `PlannerDies` is scripted."""
        return any(isinstance(e, PlannerDies) for e in self.events)

    def due(self, t: float) -> list[MissionEvent]:
        """The events due at ``t`` (s), removed from the script."""
        out = []
        while self.events and self.events[0].t <= t + 1e-9:
            out.append(self.events.pop(0))
        return out


# ---------------------------------------------------------------------- spec
@dataclass(frozen=True)
class WorldSpec:
    """The simulated robot's disturbances (the planner knows none of them)."""

    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, body frame
    floor_max_slope: float = 0.0  # rad, glory_sim's floor field
    missed_step_prob: float = 0.0
    # a uniform floor tilt (slope rad, downhill direction rad in map), glory_sim's constant
    # floor gradient (Disturbances.floor_slope): the arena-edge test's "1 deg toward the edge"
    floor_tilt: tuple[float, float] | None = None

    def disturbances(self) -> Disturbances:
        gradient = (0.0, 0.0)
        if self.floor_tilt is not None:
            slope, downhill = self.floor_tilt  # a plane falling toward the map direction downhill
            g = -math.tan(slope)
            gradient = (g * math.cos(downhill), g * math.sin(downhill))
        return Disturbances(
            com_offset=self.com_offset,
            floor_max_slope=self.floor_max_slope,
            missed_step_prob=self.missed_step_prob,
            floor_slope=gradient,
        )


@dataclass(frozen=True)
class OnboardSpec:
    """The microcontroller's side after a `PlannerDies` (SI units)."""

    watchdog_timeout: float = 0.3  # s
    stop_max_age: float = 1.0  # s
    stop_sequences: bool = True  # False: none is kept (the robot then only holds, as v1)
    # s: each stop sequence reaches the robot this long after its snapshot, predicted for it
    # (the node's computation time in its worker thread; 0: at once)
    stop_compute_delay: float = 0.0


@dataclass(frozen=True)
class MissionSpec:
    """One mission of the in-process closed loop (SI units, angles in rad unless named)."""

    goal: tuple[float, float] = (1.6, 2.4)
    start: tuple[float, float] = (0.0, 0.0)
    duration: float = 25.0  # s simulated
    step_rate: float = 100.0
    quat0: tuple[float, float, float, float] = preset_quaternion('paper_6_1')
    steps0: tuple[int, int, int, int] | None = None
    heading_error: float = 0.0  # rad, planner's initial yaw error
    friction_factor: float = 1.0  # planner friction = factor * the simulator's
    level: str = 'static'
    strategy: str = 'closed_loop'
    seed: int = 0
    stop_when_settled: float = 3.0  # s after entering 1 cm and slow, stop early (0: never)
    # the goal as a request (waypoints, a path) instead of ``goal``; sent at the first pose
    request: GoalRequest | None = None
    target: CircleTarget | None = None  # a moving goal (streamed as /goal_pose)
    world: WorldSpec = field(default_factory=WorldSpec)
    camera: CameraSpec = field(default_factory=CameraSpec)
    onboard: OnboardSpec = field(default_factory=OnboardSpec)
    events: tuple[MissionEvent, ...] = ()


# ---------------------------------------------------------------------- result
@dataclass(frozen=True)
class MissionResult:
    """The figures of one mission (SI units; tracks per step, ground truth unless named)."""

    t: np.ndarray  # (N,) s, the end of each step
    true_xy: np.ndarray  # (N, 2) m
    est_xy: np.ndarray  # (N, 2) m, the planner's estimate
    phase: np.ndarray  # (N,) the planner's Phase
    final_error: float  # m from the goal
    max_cross_track: float  # m from the start-goal line
    time_to_2cm: float  # first time within 2 cm and staying within for the rest (s); inf
    first_2cm: float  # s, first time within 2 cm (inf: never)
    reached: bool  # within 2 cm at the end
    invalid_commands: int  # planner commands breaking no-reversal or the travel
    refused: int  # commands the simulator refused
    top_speed: float  # m/s
    final_phase: Phase  # the planner's at the end
    final_text: str  # its status text at the end
    bias_est: np.ndarray  # (3,) m, the planner's COM bias estimate at the end
    friction_est: float  # N m s/rad, its rolling resistance estimate at the end
    true_friction: float  # N m s/rad, the simulated robot's
    disturbance_est: np.ndarray  # (2,) m/s^2, its floor disturbance estimate at the end
    orientation_error_max: float  # rad, estimated against true orientation (every 10 steps)
    orientation_used: int  # stripe orientation fixes used by the estimator
    orientation_rejected: int  # and gated
    poses_low_confidence: int  # fixes below min_pose_confidence (not used)
    frames_lost: int  # rendered frames without a ball found (tracker='render')
    first_refusal: str  # the simulator's first refusal ('' none)
    route: np.ndarray | None  # (M, 2) m, the planner's route when the goal was sent
    t_goal: float  # s, when the goal was sent (NaN: never)
    targets: np.ndarray  # (N, 2) m, a moving goal's true position per step
    reached_time: float | None  # s, the planner's first REACHED (None: never)
    death: DeathFigures | None  # after a PlannerDies (None without one)


class Mission:
    """The parts of one mission built from its spec (module docstring); `run` ticks them."""

    def __init__(
        self,
        spec: MissionSpec,
        planner_config: PlannerConfig | None = None,
        params: RobotParams | None = None,
    ) -> None:
        self.spec = spec
        p = params if params is not None else make_params()
        self.model = Model(
            p,
            level=spec.level,
            position=spec.start,
            quat=spec.quat0,
            steps=spec.steps0,
            disturbances=spec.world.disturbances(),
            seed=spec.seed,
            dt=1.0 / spec.step_rate,
        )
        q_plan = quat_wxyz_multiply(
            quat_wxyz_from_axis_angle((0.0, 0.0, 1.0), spec.heading_error), spec.quat0
        )
        cfg = replace(
            planner_config if planner_config is not None else PlannerConfig(),
            strategy=spec.strategy,
            step_rate=spec.step_rate,
            friction=spec.friction_factor * p.rolling_resistance,
            initial_steps=tuple(self.model.steps),
            initial_quat=tuple(q_plan),
        )
        self.planner = Planner(cfg, p)
        rng = np.random.default_rng(spec.seed + 1000)
        self.camera = SimulatedCamera(spec.camera, self.model, rng)
        self.sender = GoalSender(spec.goal, spec.start, spec.request, spec.target)
        self.script = EventScript(spec.events)
        self.robot = self._robot(spec, cfg)
        self.track = TrackRecorder()

    def _robot(self, spec: MissionSpec, cfg: PlannerConfig) -> OnboardRobot:
        """The robot; with the onboard rule and the stop schedule when the planner dies."""
        if not self.script.planner_dies:
            return OnboardRobot(self.model, None, None)
        ob = spec.onboard
        pl = self.planner
        compute = pl.stop_sequencer.compute if ob.stop_sequences else lambda st, c: None
        robot = OnboardRobot(self.model, OnboardStop(ob.watchdog_timeout, ob.stop_max_age), None)
        robot.worker = DelayedStopWorker(
            cfg.stop_sequence, pl.stop_state, compute, robot.store, ob.stop_compute_delay
        )
        return robot

    def play(self, t: float) -> None:
        """The scripted events due at ``t`` (s)."""
        for event in self.script.due(t):
            match event:
                case Goal(x=x, y=y):
                    self.sender.new_goal(t, x, y, self.planner)
                case StopRequest():
                    self.planner.stop(t)
                case Blackout(seconds=s):
                    self.camera.blackout(t, float(s))
                case Decoy(seconds=s, x=x, y=y, confidence=c):
                    self.camera.start_decoy(t, float(s), float(x), float(y), float(c))
                case PlannerDies():
                    self.robot.planner_dies(t)
                case other:
                    raise ValueError(f'unknown mission event {other!r}')

    def run(self) -> MissionResult:
        """Tick every part once per step until the duration (or settled at the goal)."""
        spec, model, planner = self.spec, self.model, self.planner
        dt = 1.0 / spec.step_rate
        for k in range(int(round(spec.duration * spec.step_rate))):
            t = k * dt
            self.play(t)
            self.camera.tick(t, model, planner)
            self.sender.tick(t, dt, planner)
            self.robot.tick(t, planner)
            model.step()
            self.track.tick(k, t, dt, model, planner)
            hold = spec.stop_when_settled
            if hold > 0 and self.robot.dead_at is None:
                if self.track.settled(t, self.sender.goal, model, hold):
                    break
        return self.result()

    def result(self) -> MissionResult:
        """The frozen figures of the run so far."""
        tr, sender, pl, robot = self.track, self.sender, self.planner, self.robot
        t = np.asarray(tr.t)
        xy = np.asarray(tr.true_xy)
        goal = sender.goal
        dists = np.hypot(xy[:, 0] - goal[0], xy[:, 1] - goal[1])
        outside = np.nonzero(dists > 0.02)[0]
        if len(outside) == 0:
            t2 = 0.0
        elif outside[-1] + 1 < len(dists):
            t2 = float(t[outside[-1] + 1])
        else:
            t2 = math.inf
        inside = np.nonzero(dists <= 0.02)[0]
        if sender.length > 1e-9:
            ct = np.abs((xy - sender.start) @ sender.normal)
        else:
            ct = np.zeros(len(xy))
        death = None
        if robot.dead_at is not None:
            computed = robot.worker.computed
            counters = robot.onboard.counters.as_dict()
            death = death_figures(robot.dead_at, t, xy, np.asarray(tr.speed), counters, computed)
        est = pl.est
        return MissionResult(
            t=t,
            true_xy=xy,
            est_xy=np.asarray(tr.est_xy),
            phase=np.asarray(tr.phase),
            final_error=float(dists[-1]),
            max_cross_track=float(ct.max()),
            time_to_2cm=t2,
            first_2cm=float(t[inside[0]]) if len(inside) else math.inf,
            reached=bool(dists[-1] <= 0.02),
            invalid_commands=robot.invalid,
            refused=self.model.refused,
            top_speed=max([0.0, *tr.speed]),
            final_phase=pl.phase,
            final_text=pl.text,
            bias_est=est.bias.copy(),
            friction_est=est.friction,
            true_friction=self.model.params.rolling_resistance,
            disturbance_est=est.disturbance.copy(),
            orientation_error_max=tr.orientation_error_max,
            orientation_used=est.orientation_used,
            orientation_rejected=est.orientation_rejected,
            poses_low_confidence=pl.inputs.poses_low_confidence,
            frames_lost=self.camera.frames_lost,
            first_refusal=robot.refusals[0] if robot.refusals else '',
            route=sender.route,
            t_goal=sender.t_goal,
            targets=np.asarray(sender.targets),
            reached_time=pl.phases.reached_time,
            death=death,
        )


def run_mission(
    spec: MissionSpec,
    planner_config: PlannerConfig | None = None,
    params: RobotParams | None = None,
) -> MissionResult:
    """Run one mission closed loop (`Mission`); return its figures."""
    return Mission(spec, planner_config, params).run()


def disturbed_spec(seed: int, strategy: str = 'closed_loop', **over) -> MissionSpec:
    """A seeded random goal in the arena with all disturbances of issue 5 on."""
    rng = np.random.default_rng(seed)
    while True:
        goal = (float(rng.uniform(-0.3, 1.9)), float(rng.uniform(-0.3, 2.7)))
        if math.hypot(*goal) > 0.3:
            break
    az = rng.uniform(0.0, 2.0 * math.pi)
    el = rng.uniform(-1.0, 1.0)
    off = 0.003 * np.array(
        [math.cos(az) * math.sqrt(1 - el * el), math.sin(az) * math.sqrt(1 - el * el), el]
    )
    spec = MissionSpec(
        goal=goal,
        world=WorldSpec(
            com_offset=tuple(float(v) for v in off),
            floor_max_slope=math.radians(0.5),
            missed_step_prob=0.01,
        ),
        heading_error=math.radians(float(rng.choice([-5.0, 5.0]))),
        friction_factor=float(rng.choice([0.5, 1.5])),
        seed=seed,
        strategy=strategy,
        duration=40.0,
    )
    return replace(spec, **over)
