"""In-process arena mission: several robots, one camera, planners that plan together (no ROS).

Each robot is what `mission.Mission` makes of one: glory_sim's `Model` with its own
disturbances (COM offset, floor, missed steps, its rolling resistance), a `Planner`, the
onboard side (`OnboardRobot`, with glory_sim's `OnboardStop` and the stop schedule when its
planner is scripted to die); plus what several robots add (mission_arena_parts.py): an
`ArenaMember` per planner, the reservation topics between them with their latency
(`ReservationLink`), and contact detection from the truth (glory_sim.contact). One camera
for all (mission_arena_camera.py, `ArenaCamera`: 30 Hz, one frame of latency): per frame the
identity hook ``ArenaSpec.identify`` gives each robot its pose (the noise model's truth, or
`TrackerIdentities`: every ball rendered in one image and the arena tracker's assignment),
which goes to that robot's planner and, as its tracked pose, to every other live member (the
graph's /robotK/glory/pose); a robot given no pose gets the tracker's LOST (the planner's
camera-loss brake). Every frame is scored against the truth (swaps, unidentified frames:
`ArenaResult.camera`). Scripted events (frozen): `RobotGoal` (a goal for one robot, by name:
a robot that does not exist is refused), `PlannerLost` (that robot's planner and member
stop; the robot runs its stop sequence), `CameraLost` (every robot's fixes dropped).
`ArenaMission(spec).run()` returns a frozen `ArenaResult`; `run_arena(spec)` is the one call
(bench/eval_arena.py, test_arena_mission.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

from glory_common.rotations import (
    quat_wxyz_from_axis_angle,
    quat_wxyz_multiply,
    quat_wxyz_to_matrix,
)
from glory_sim.contact import ClosestApproach, Contact, ContactMonitor
from glory_sim.model import Model, make_params, preset_quaternion
from glory_sim.onboard_stop import OnboardStop
import numpy as np

from .arena_plan.bounds import ArenaPlanConfig
from .arena_plan.member import ArenaMember
from .arena_plan.verdicts import ArenaEvent, ArenaVerdict, resolve_robot
from .mission import EventScript, OnboardSpec, WorldSpec
from .mission_arena_camera import (
    ArenaCamera,
    CameraFigures,
    IdentitySpec,
    NoiseModelIdentities,
    Sighting,
    TrueBall,
)
from .mission_arena_parts import ArenaRobot, ReservationLink
from .mission_figures import DeathFigures, death_figures
from .mission_parts import CameraSpec, OnboardRobot
from .planner import Planner, PlannerConfig
from .stop_schedule import DelayedStopWorker


@dataclass(frozen=True)
class RobotGoal:
    """At t s a goal (x, y) m for ``robot`` (its goal_pose)."""

    t: float
    robot: str
    x: float
    y: float


@dataclass(frozen=True)
class PlannerLost:
    """At t s ``robot``'s planner stops for good (its member too): the robot runs its stop
    sequence (glory_sim's OnboardStop) and rests; the others see it fall silent."""

    t: float
    robot: str


@dataclass(frozen=True)
class CameraLost:
    """From t s, for ``seconds``, no robot gets a fix (the one camera is lost)."""

    t: float
    seconds: float


ArenaEventSpec = RobotGoal | PlannerLost | CameraLost


@dataclass(frozen=True)
class ArenaRobotSpec:
    """One robot: its name, start (m), the goal sent at the arena's ``goal_time`` (None: no
    goal), its disturbances, its rolling resistance as a factor of the nominal (the planner
    knows only the nominal), its planner's heading error (rad) and its seed."""

    name: str
    start: tuple[float, float]
    goal: tuple[float, float] | None = None
    world: WorldSpec = field(default_factory=WorldSpec)
    rolling_resistance_factor: float = 1.0
    heading_error: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class ArenaSpec:
    """An arena mission (SI units)."""

    robots: tuple[ArenaRobotSpec, ...]
    duration: float = 120.0  # s simulated at most
    goal_time: float = 1.0  # s: the robots' goals are sent (every robot settles first)
    step_rate: float = 100.0
    link_latency: float = 0.05  # s, a reservation message from one planner to the others
    member_period: float = 0.05  # s between two ticks of each member
    camera: CameraSpec = field(default_factory=CameraSpec)
    onboard: OnboardSpec = field(default_factory=OnboardSpec)
    arena_plan: ArenaPlanConfig = field(default_factory=ArenaPlanConfig)
    quat0: tuple[float, float, float, float] = preset_quaternion('paper_6_1')
    level: str = 'static'
    stop_when_settled: float = 3.0  # s every live robot with a goal within 1 cm and slow
    events: tuple[ArenaEventSpec, ...] = ()
    # who gets which pose, per frame (mission_arena_camera): the truth with the camera model's
    # noise, or TrackerIdentities (the arena graph's renderer and tracker)
    identify: IdentitySpec = field(default_factory=NoiseModelIdentities)


@dataclass(frozen=True)
class ArenaRobotResult:
    """One robot's figures (ground truth; SI units)."""

    name: str
    goal: tuple[float, float] | None
    final_xy: tuple[float, float]
    final_error: float  # m from its goal (NaN without one)
    reached: bool  # within 2 cm of its goal at the end
    time_to_2cm: float  # s, within 2 cm from then on (inf: not at the end; NaN: no goal)
    tracking_error_max: float  # m, true centre from its reservation while following it
    estimate_error_max: float  # m, the planner's estimate from the true centre (from 1 s on)
    events: tuple[ArenaEvent, ...]
    counters: dict[str, int]
    invalid_commands: int
    death: DeathFigures | None
    t: np.ndarray  # (N,) s
    true_xy: np.ndarray  # (N, 2) m


@dataclass(frozen=True)
class ArenaResult:
    """The arena mission's figures (ground truth)."""

    robots: tuple[ArenaRobotResult, ...]
    closest: ClosestApproach
    contacts: tuple[Contact, ...]
    makespan: float  # s: every goal within 2 cm from then on (inf: not all)
    duration: float  # s simulated
    messages: int  # reservation messages sent
    camera: CameraFigures  # the identities frame by frame against the truth (swaps, none)

    def robot(self, name: str) -> ArenaRobotResult:
        return next(r for r in self.robots if r.name == name)


class ArenaMission:
    """The robots and the shared parts of one arena mission (module docstring)."""

    def __init__(self, spec: ArenaSpec, planner_config: PlannerConfig | None = None) -> None:
        self.spec = spec
        names = tuple(r.name for r in spec.robots)
        if len(set(names)) != len(names) or not names:
            raise ValueError(f'arena robots need distinct names, got {names!r}')
        self.roster = names
        self.script = EventScript(spec.events)
        dying = {e.robot for e in spec.events if isinstance(e, PlannerLost)}
        for e in spec.events:
            if isinstance(e, (RobotGoal, PlannerLost)):
                resolve_robot(e.robot, names)
        base = planner_config if planner_config is not None else PlannerConfig()
        self.robots = {r.name: self._robot(r, base, r.name in dying) for r in spec.robots}
        self.link = ReservationLink(spec.link_latency)
        self.contacts = ContactMonitor(names, make_params().shell_radius)
        source = spec.identify.make(names, tuple(r.seed for r in spec.robots), spec.camera)
        self.camera = ArenaCamera(spec.camera, source, names)
        self.goals_sent = False

    def _robot(self, r: ArenaRobotSpec, base: PlannerConfig, dies: bool) -> ArenaRobot:
        spec = self.spec
        nominal = make_params()
        params = make_params(
            {'rolling_resistance': nominal.rolling_resistance * r.rolling_resistance_factor}
        )
        model = Model(
            params,
            level=spec.level,
            position=r.start,
            quat=spec.quat0,
            disturbances=r.world.disturbances(),
            seed=r.seed,
            dt=1.0 / spec.step_rate,
        )
        q_plan = quat_wxyz_multiply(
            quat_wxyz_from_axis_angle((0.0, 0.0, 1.0), r.heading_error), spec.quat0
        )
        cfg = replace(
            base,
            step_rate=spec.step_rate,
            friction=nominal.rolling_resistance,
            initial_steps=tuple(model.steps),
            initial_quat=tuple(q_plan),
        )
        planner = Planner(cfg, nominal)
        member = ArenaMember(r.name, self.roster, planner, spec.arena_plan)
        onboard = OnboardRobot(model, None, None)
        if dies:
            ob = spec.onboard
            onboard = OnboardRobot(model, OnboardStop(ob.watchdog_timeout, ob.stop_max_age), None)
            onboard.worker = DelayedStopWorker(
                cfg.stop_sequence,
                planner.stop_state,
                planner.stop_sequencer.compute,
                onboard.store,
                ob.stop_compute_delay,
            )
        return ArenaRobot(r.name, model, planner, member, onboard)

    def _peers_of(self, name: str) -> list[ArenaMember]:
        return [a.member for n, a in self.robots.items() if n != name and a.alive]

    # ------------------------------------------------------------------ the camera
    def _balls(self) -> list[TrueBall]:
        """Every ball's truth now (the camera's capture)."""
        return [
            TrueBall(n, *a.model.position, quat_wxyz_to_matrix(a.model.quat))
            for n, a in self.robots.items()
        ]

    def _priors(self) -> dict[str, np.ndarray]:
        """Every live robot's model orientation (its planner's estimate, its start before
        the first fix): the tracker's priors, as each planner node publishes its own."""
        out = {}
        for name, a in self.robots.items():
            if a.alive:
                est = a.planner.est
                out[name] = est.R if est.initialised else a.planner.R0
        return out

    def _deliver(self, robot: str, stamp: float, seen: Sighting | None, now: float) -> None:
        """Robot ``robot``'s pose of the frame at ``stamp`` into its planner and, as its
        tracked pose, into every other live member; None: the tracker's LOST status."""
        planner = self.robots[robot].planner
        if seen is None:
            planner.on_tracker_status(stamp, True, 0.0, 0.0, now)
            return
        planner.on_pose(
            stamp,
            seen.x,
            seen.y,
            seen.quat_wxyz,
            seen.orientation_confidence,
            now,
            confidence=seen.confidence,
        )
        for m in self._peers_of(robot):
            m.on_peer_pose(robot, stamp, seen.x, seen.y)

    # ------------------------------------------------------------------ events
    def send_goal(self, robot: str, x: float, y: float, t: float) -> ArenaEvent:
        """A goal for ``robot`` at ``t`` (UnknownRobotError for a robot not in the arena)."""
        a = self.robots[resolve_robot(robot, self.roster)]
        a.goal = np.array([x, y], dtype=float)
        return a.member.request_goal(x, y, 'map', t)

    def play(self, t: float) -> None:
        if not self.goals_sent and t >= self.spec.goal_time - 1e-9:
            self.goals_sent = True
            for r in self.spec.robots:
                if r.goal is not None:
                    self.send_goal(r.name, r.goal[0], r.goal[1], t)
        for event in self.script.due(t):
            match event:
                case RobotGoal(robot=robot, x=x, y=y):
                    self.send_goal(robot, x, y, t)
                case PlannerLost(robot=robot):
                    a = self.robots[robot]
                    a.alive = False
                    a.robot.planner_dies(t)
                case CameraLost(seconds=s):
                    self.camera.blackout(t, float(s))
                case other:
                    raise ValueError(f'unknown arena event {other!r}')

    # ------------------------------------------------------------------ run
    def run(self) -> ArenaResult:
        """Tick every part once per step until the duration, or every live robot settled."""
        spec = self.spec
        dt = 1.0 / spec.step_rate
        every = max(1, round(spec.member_period * spec.step_rate))
        alive = {n for n, a in self.robots.items() if a.alive}
        t = 0.0
        for k in range(int(round(spec.duration * spec.step_rate))):
            t = k * dt
            self.play(t)
            alive = {n for n, a in self.robots.items() if a.alive}
            self.camera.tick(t, self._balls, self._deliver, self._priors)
            self.link.deliver(t, {n: a.member for n, a in self.robots.items()}, alive)
            if k % every == 0:
                for name in sorted(alive):
                    msg = self.robots[name].member.tick(t)
                    if msg is not None:
                        self.link.publish(msg, t)
            for a in self.robots.values():
                a.robot.tick(t, a.planner)
                a.model.step()
                a.track.tick(k, t, dt, a.model, a.planner)
                if a.alive:
                    a.reserved.tick(t + dt, a.member, a.model.position)
            self.contacts.tick(t + dt, np.array([a.model.position for a in self.robots.values()]))
            if self._settled(t):
                break
        return self._result(t + dt)

    def _settled(self, t: float) -> bool:
        hold = self.spec.stop_when_settled
        if hold <= 0 or not self.goals_sent or self.script.events:
            return False
        done = True
        for a in self.robots.values():
            if not a.alive:
                continue
            busy = a.member.goal is not None or a.member.mode.value != 'idle'
            goal = a.goal if a.goal is not None else np.asarray(a.model.position)
            if busy or not a.track.settled(t, goal, a.model, hold):
                done = False
        return done

    def _result(self, t_end: float) -> ArenaResult:
        results = tuple(self._robot_result(a) for a in self.robots.values())
        with_goals = [r for r in results if r.goal is not None and self.robots[r.name].alive]
        makespan = max((r.time_to_2cm for r in with_goals), default=0.0)
        return ArenaResult(
            robots=results,
            closest=self.contacts.closest,
            contacts=tuple(self.contacts.all_contacts()),
            makespan=makespan,
            duration=t_end,
            messages=self.link.sent,
            camera=self.camera.figures(),
        )

    def _robot_result(self, a: ArenaRobot) -> ArenaRobotResult:
        tr = a.track
        t = np.asarray(tr.t)
        xy = np.asarray(tr.true_xy)
        goal = None if a.goal is None else (float(a.goal[0]), float(a.goal[1]))
        err, t2, reached = math.nan, math.nan, False
        if goal is not None:
            d = np.hypot(xy[:, 0] - goal[0], xy[:, 1] - goal[1])
            err = float(d[-1])
            reached = bool(err <= 0.02)
            outside = np.nonzero(d > 0.02)[0]
            if not len(outside):
                t2 = 0.0
            elif outside[-1] + 1 < len(d):
                t2 = float(t[outside[-1] + 1])
            else:
                t2 = math.inf
        death = None
        rb = a.robot
        if rb.dead_at is not None:
            death = death_figures(
                rb.dead_at,
                t,
                xy,
                np.asarray(tr.speed),
                rb.onboard.counters.as_dict(),
                rb.worker.computed,
            )
        return ArenaRobotResult(
            name=a.name,
            goal=goal,
            final_xy=(float(xy[-1, 0]), float(xy[-1, 1])),
            final_error=err,
            reached=reached,
            time_to_2cm=t2,
            tracking_error_max=a.reserved.max,
            estimate_error_max=_estimate_error(t, xy, np.asarray(tr.est_xy), a.alive),
            events=tuple(a.member.events),
            counters=dict(a.member.counters),
            invalid_commands=rb.invalid,
            death=death,
            t=t,
            true_xy=xy,
        )


def _estimate_error(t: np.ndarray, true_xy: np.ndarray, est_xy: np.ndarray, alive: bool) -> float:
    """Largest distance of the planner's estimate from the true centre after the first second
    (the estimator's start); 0 for a robot whose planner died (its estimate stops)."""
    k = t > 1.0
    if not alive or not np.any(k):
        return 0.0
    d = np.hypot(*(est_xy[k] - true_xy[k]).T)
    return float(np.nanmax(d))


def run_arena(spec: ArenaSpec, planner_config: PlannerConfig | None = None) -> ArenaResult:
    """Run one arena mission (`ArenaMission`); return its figures."""
    return ArenaMission(spec, planner_config).run()


def verdicts(result: ArenaResult, robot: str, verdict: ArenaVerdict) -> list[ArenaEvent]:
    """The events of one verdict of one robot (tests, bench)."""
    return [e for e in result.robot(robot).events if e.verdict is verdict]
