"""The arena simulator's core, without ROS: N robots, one camera, contact from the truth.

Issue 26 phase B. `ArenaSim` holds one `ArenaRobot` per name of ``arena_robots``; each is a
one-robot simulator as the simulator node runs it: its own `SimCore` (its robot file and
scenario, seeded ``seed + k``: its disturbances; no camera of its own), its own
`CommandQueue`, its own `OnboardStop` (the microcontroller's rule: when its commands stop it
runs its stored stop sequence, then holds) and its own `SimStepper` (refusals, drops, its
diagnostics), placed at its start of the arena file (`glory_sim.arena_file`).

`ArenaSim.tick` is one step of every robot (the real-time timer's; dt s of simulated time):
the camera frame first when one is due (`OverheadRenderer.render_balls`, every ball in its
robot's appearance from glory_vision.arena_balls, stamped at its capture), then each robot's
step with its oldest current command (`ArenaSim.advance`, then the `ContactMonitor` on the
true centres), then `/clock`. In lockstep the node's `glory_sim.lockstep.Lockstep` runs
the same parts (`frame_due`, `publish_frame`, `advance`), one member per robot.

**Contact** (centres closer than 2R): both balls are **held** from that step on, for the rest
of the run: each is frozen where the contact was found (at rest: its angular velocity set to
zero, its weights kept), its commands are taken from its queue and dropped (counted,
``held_commands``), its stop sequence is not run; the contact is reported (`ArenaIO.on_contact`:
the node logs it and publishes its ERROR on /diagnostics at once) and stays in every later
report. Stopping the pair, not a collision model: a contact is a failure of the planners'
promise (no two balls closer than 2R + 2 cm), and what a bounce would do next is nothing the
graph should rely on; the others run on. The ball images may overlap by the few millimetres
of the step in which the contact was found.

`ArenaSim.statuses` is the simulator's /diagnostics content as data (`ArenaStatus`): one per
robot, one for the arena (the closest approach so far, the contacts), one per contact.
Times are simulated seconds; positions metres in ``map``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
import math
from typing import Any

from glory_common.arena_names import check_robot_names
from glory_common.params import (
    ParamError,
    config_kwargs,
    fill_defaults,
    params_of,
    setting,
    validate_fields,
)
from glory_common.rotations import (
    quat_wxyz_from_axis_angle,
    quat_wxyz_multiply,
    quat_wxyz_to_matrix,
)
from glory_vision.arena_balls import MAX_ROBOTS
import numpy as np

from glory_sim.arena_file import ArenaFile, ArenaStart, load_arena_file
from glory_sim.contact import Contact, ContactMonitor
from glory_sim.lockstep import CommandQueue, Lockstep, LockstepMember
from glory_sim.model import LEVELS, robot_file_block
from glory_sim.onboard_stop import OnboardStop
from glory_sim.sim_core import SimConfig, SimCore, make_renderer
from glory_sim.stepping import MotorCommandLike, SimStepper, StepIO

#: keys of a robot file's ``glory_sim:`` block (mission.py fit) a robot of the arena takes;
#: camera_latency is the camera's (one shared camera, without latency here)
ROBOT_BLOCK_KEYS = ('com_offset', 'floor_slope', 'missed_step_prob')
#: the one-robot simulator's diagnostics values that its lockstep mode fills (the arena's
#: own: per robot, `ArenaSim.statuses`)
LOCKSTEP_ONLY = ('command_timeouts', 'tracker_timeouts')
COMMANDER = 'glory_planner'  # robot K's commander: the node /robotK/glory_planner


@dataclass(frozen=True)
class ArenaSimConfig:
    """Options of the arena simulator (units: m, s, rad, Hz); each field is a node parameter
    row, its range enforced here."""

    arena_robots: tuple[str, ...] = setting(
        ('robot1', 'robot2', 'robot3'),
        'the robots (namespaces /robotK), robot1 .. robot9, each once, 1..4 of them',
        item='str',
    )
    arena_file: str = setting('', 'arena file: starts and robot files ("" = config/arena.yaml)')
    arena_balls_file: str = setting(
        '', 'the robots\' appearances ("" = glory_vision config/arena_balls.yaml)'
    )
    camera_file: str = setting('', 'camera calibration YAML ("" = glory_vision default)')
    model_level: str = setting(
        'static', 'dynamic model: static (Eq. 2) or complete (Eq. 1)', choices=LEVELS
    )
    dt: float = setting(
        0.01, 'integration and stepper step period', unit='s', min=0.0, min_open=True, max=0.1
    )
    camera_rate: float = setting(
        30.0, 'camera frame rate; 0 disables images', unit='Hz', min=0.0, max=240.0
    )
    real_time_factor: float = setting(
        1.0, 'real-time mode speed-up', min=0.0, min_open=True, max=1000.0
    )
    lockstep: bool = setting(
        False,
        "advance as fast as the tracker and every robot's planner allow (the simulator is the "
        'clock; glory_sim.lockstep)',
    )
    consumer_timeout: float = setting(
        5.0,
        "lockstep: longest wait for the tracker's statuses of a frame, and for the step's "
        "commands (then that robot's motors hold; it is not waited for until it sends again)",
        unit='s',
        min=0.0,
        min_open=True,
        max=3600.0,
    )
    startup_delay: float = setting(
        0.5, 'lockstep: pause for readers to match, before the first frame', unit='s', min=0.0
    )
    expect_tracker: bool = setting(
        False, "lockstep: wait for the tracker (image reader, every robot's status writer)"
    )
    expect_planner: bool = setting(
        False, "lockstep: wait for every robot's motor command publisher before stepping"
    )
    startup_timeout: float = setting(
        120.0,
        'lockstep: longest wait for the expected consumers',
        unit='s',
        min=0.0,
        min_open=True,
        max=3600.0,
    )
    seed: int = setting(0, 'seed: robot k (1-based) is seeded seed + k - 1; image noise', min=0)
    floor_max_slope: float = setting(
        0.0,
        "largest floor slope (each robot's seeded field)",
        unit='rad',
        min=0.0,
        max=0.3,
        max_open=True,
    )
    missed_step_prob: float = setting(
        0.0,
        "probability that an accepted step is not executed (a robot file's glory_sim block "
        'sets its own)',
        min=0.0,
        max=1.0,
    )
    image_noise: float = setting(0.0, 'camera noise std', unit='grey levels', min=0.0, max=255.0)
    image_blur: int = setting(0, 'camera blur kernel (odd), 0 = none', unit='px', min=0, max=99)
    duration: float = setting(0.0, 'stop after this simulated time; 0 = never', unit='s', min=0.0)
    weights_rate: float = setting(
        100.0, 'odometry and weight publish rate', unit='Hz', min=0.0, min_open=True, max=1000.0
    )
    command_queue: int = setting(
        100, "each robot's command queue; beyond, the oldest is dropped (counted)", min=1
    )
    command_max_age: float = setting(
        0.05,
        'a queued command stamped this long before its step is stale: dropped, counted',
        unit='s',
        min=0.0,
        min_open=True,
        max=10.0,
    )
    watchdog_timeout: float = setting(
        0.3,
        'no command for this long after commands: the robot runs its stop sequence, then holds',
        unit='s',
        min=0.0,
        min_open=True,
        max=10.0,
    )
    stop_max_age: float = setting(
        1.0,
        'run a stop sequence only if received at most this long (+ watchdog_timeout) before',
        unit='s',
        min=0.0,
        min_open=True,
        max=10.0,
    )

    def __post_init__(self) -> None:
        validate_fields(self)
        names = check_robot_names(self.arena_robots)
        if not 1 <= len(names) <= MAX_ROBOTS:
            raise ParamError(
                f'arena_robots: {list(names)} has {len(names)} robots, the arena takes 1..'
                f'{MAX_ROBOTS} (one robot without an arena: sim_node.py)'
            )

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> ArenaSimConfig:
        """Build from node parameters (other keys ignored); ParamError naming a value."""
        return cls(**config_kwargs(cls, values))


def robot_sim_config(config: ArenaSimConfig, index: int, start: ArenaStart) -> SimConfig:
    """Robot ``index``'s (0-based) one-robot options: the arena's, its start, its files,
    seeded ``seed + index``, no camera; its robot file's ``glory_sim:`` block fills
    `ROBOT_BLOCK_KEYS` (ParamError naming the robot and the file)."""
    shared = config_kwargs(SimConfig, config.__dict__)
    values: dict[str, Any] = {
        **{k: list(v) if isinstance(v, tuple) else v for k, v in shared.items()},
        'robot_file': start.robot_file,
        'scenario_file': start.scenario_file,
        'camera_rate': 0.0,
        'initial_position': (start.x, start.y),
        'seed': config.seed + index,
    }
    where = f'{start.name}: robot_file {start.robot_file}: glory_sim'
    try:
        block = robot_file_block(start.robot_file, 'glory_sim')
        checked = dict(values)  # every key of the block checked, as sim_node checks it
        fill_defaults(params_of(SimConfig), checked, block, where)
        values.update({k: checked[k] for k in ROBOT_BLOCK_KEYS if k in checked})
        return SimConfig.from_mapping(values)
    except ParamError as exc:
        raise ParamError(f'{start.name}: {exc}') from None


class ArenaRobot:
    """One robot of the arena: its core, queue, onboard stop rule and stepper; ``held``: the
    contact that stopped it (None: it runs)."""

    def __init__(
        self, name: str, config: SimConfig, start: ArenaStart, ball: Any, io: StepIO
    ) -> None:
        self.name = name
        self.config = config
        self.ball = ball
        self.core = SimCore(config)
        _place(self.core, start)
        self.queue: CommandQueue[MotorCommandLike] = CommandQueue(
            config.command_queue, config.command_max_age
        )
        self.onboard = OnboardStop(config.watchdog_timeout, config.stop_max_age)
        self.stepper = SimStepper(config, self.core, self.queue, self.onboard, io, lambda: False)
        self.held: Contact | None = None
        self.held_commands = 0
        self._publish_state = io.publish_state

    @property
    def centre(self) -> tuple[float, float]:
        """True centre (x, y), m, map."""
        return self.core.model.position

    def step(self, cmd: MotorCommandLike | None) -> None:
        """One step with its command (None: its stop sequence, or hold); held, none."""
        if self.held is None:
            self.stepper.advance(cmd, clock_published=True)
            return
        if cmd is not None:
            self.held_commands += 1
        frozen = self.core.model.state
        self.core.step()
        self.core.model.set_state(replace(frozen, t=self.core.model.t))
        if self.core.state_due():
            self._publish_state()

    def hold(self, contact: Contact) -> None:
        """Stop it where it is, at rest, for the rest of the run (the first contact kept)."""
        if self.held is None:
            self.held = contact
        s = self.core.model.state
        self.core.model.set_state(replace(s, omega=(0.0, 0.0, 0.0)))


def _place(core: SimCore, start: ArenaStart) -> None:
    """Put the model's centre at the start, turned by its yaw about the map's z axis (the
    model as SimCore built it: its robot file's or its scenario's orientation and state)."""
    s = core.model.state
    q = s.quat
    if start.yaw:
        q = quat_wxyz_multiply(quat_wxyz_from_axis_angle((0.0, 0.0, 1.0), start.yaw), q)
    core.model.set_state(replace(s, position=(start.x, start.y), quat=tuple(q)))


@dataclass(frozen=True)
class ArenaIO:
    """The ROS side of the arena (all callables)."""

    publish_frame: Callable[[np.ndarray, float], None]  # BGR image, its stamp [s]
    publish_clock: Callable[[float], None]  # simulated time [s]
    publish_state: Callable[[ArenaRobot], None]  # its odometry and weights
    on_contact: Callable[[Contact], None]  # a contact began (both balls already held)
    warn: Callable[[str], None]


@dataclass(frozen=True)
class ArenaStatus:
    """One /diagnostics status as data: ``level`` 'OK', 'WARN' or 'ERROR'."""

    name: str
    hardware_id: str
    level: str
    message: str
    values: dict[str, object]


class ArenaSim:
    """Every robot of the arena and the camera over them (see the module docstring)."""

    def __init__(
        self,
        config: ArenaSimConfig,
        io: ArenaIO,
        arena: ArenaFile | None = None,
        balls: Any = None,
    ) -> None:
        from glory_vision.arena_balls import load_arena_balls

        self.config = config
        self.io = io
        arena = arena or load_arena_file(config.arena_file or None, config.camera_file or None)
        balls = balls or load_arena_balls(config.arena_balls_file or None)
        starts = arena.starts(config.arena_robots)
        robots = []
        for i, start in enumerate(starts):
            ball = _appearance(balls, start.name)
            sim_config = robot_sim_config(config, i, start)
            robots.append(ArenaRobot(start.name, sim_config, start, ball, self._step_io(start)))
        self.robots: tuple[ArenaRobot, ...] = tuple(robots)
        self._by_name = {r.name: r for r in self.robots}
        self.radius = _one_radius(self.robots)
        names = [r.name for r in self.robots]
        self.monitor = ContactMonitor(names, self.radius) if len(names) >= 2 else None
        self.step_index = 0
        self._next_frame = 0.0
        self.renderer = None
        self.camera_info: dict[str, Any] = {}
        if config.camera_rate > 0:
            self.renderer, self.camera_info = make_renderer(
                config.camera_file,
                self.robots[0].ball,
                config.image_noise,
                config.image_blur,
                config.seed,
            )

    def _step_io(self, start: ArenaStart) -> StepIO:
        name = start.name
        return StepIO(
            publish_frame=lambda: None,  # no camera of its own: the arena's
            publish_clock=lambda: None,  # one clock: the arena's
            publish_state=lambda: self.io.publish_state(self._by_name[name]),
            warn=lambda text: self.io.warn(f'{name}: {text}'),
        )

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self.step_index * self.config.dt

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.robots)

    def robot(self, name: str) -> ArenaRobot:
        return self._by_name[name]

    def finished(self) -> bool:
        d = self.config.duration
        return d > 0.0 and self.t >= d - 1e-9

    def tick(self) -> None:
        """One step of every robot in real time (module docstring): the due frame, every
        robot's oldest current command, then the clock; nothing once the duration is over."""
        if self.finished():
            return
        if self.frame_due():
            self.publish_frame()
        self.advance(tuple(r.queue.pop(r.core.t) for r in self.robots))
        self.io.publish_clock(self.t)

    def publish_frame(self) -> float:
        """Render every ball now and publish the frame; its stamp [s] (capture time)."""
        self.io.publish_frame(self.render(), self.t)
        return self.t

    def advance(self, commands: Sequence[MotorCommandLike | None]) -> None:
        """One step of every robot with its command (in the order of `robots`; None: its
        stop sequence or hold), then the contacts on the true centres."""
        for r, cmd in zip(self.robots, commands, strict=True):
            r.step(cmd)
        self.step_index += 1
        if self.monitor is None:
            return
        centres = np.array([r.centre for r in self.robots])
        for contact in self.monitor.tick(self.t, centres):
            self.robot(contact.a).hold(contact)
            self.robot(contact.b).hold(contact)
            self.io.on_contact(contact)

    def frame_due(self) -> bool:
        """A camera frame is due now (call once per step, before it)."""
        if self.renderer is None or self.t < self._next_frame - 1e-9:
            return False
        while self._next_frame <= self.t + 1e-9:
            self._next_frame += 1.0 / self.config.camera_rate
        return True

    def render(self) -> np.ndarray:
        """The camera's frame of every ball now (HxWx3 BGR uint8)."""
        from glory_sim.render import SceneBall

        balls = [
            SceneBall((*r.centre, self.radius), quat_wxyz_to_matrix(r.core.model.quat), r.ball)
            for r in self.robots
        ]
        return self.renderer.render_balls(balls)

    # ----- the diagnostics ------------------------------------------------------------
    def statuses(self, lockstep: Lockstep | None = None) -> list[ArenaStatus]:
        """One status per robot, the arena's, then one ERROR per contact (oldest first);
        with the ``lockstep`` loop, each robot's command timeouts and the tracker's."""
        members = {m.name: m for m in lockstep.members} if lockstep is not None else {}
        out = [self._robot_status(r, members.get(r.name)) for r in self.robots]
        contacts = self.monitor.all_contacts() if self.monitor is not None else []
        out.append(self._arena_status(contacts))
        if lockstep is not None:
            out[-1].values['tracker_timeouts'] = lockstep.counters.tracker_timeouts
        out += [contact_status(c, self.radius) for c in contacts]
        return out

    def _robot_status(self, r: ArenaRobot, member: LockstepMember | None) -> ArenaStatus:
        d = r.stepper.diagnostics(0, 0)
        x, y = r.centre
        values = {k: v for k, v in d.values.items() if k not in LOCKSTEP_ONLY}
        values.update(x=f'{x:.4f}', y=f'{y:.4f}', held=r.held is not None)
        values['held_commands'] = r.held_commands
        problems = d.problems
        if member is not None:  # lockstep: the commands that did not come in time
            values.update(command_timeouts=member.command_timeouts, absent=member.absent)
            if member.absent:
                problems = (
                    f'no command within {self.config.consumer_timeout} s ('
                    f'{member.command_timeouts} timeouts): motors hold, not waited for',
                    *problems,
                )
        summary = ', '.join(problems) or d.summary
        level, message = ('WARN', summary) if problems else ('OK', summary)
        if r.held is not None:
            other = r.held.b if r.held.a == r.name else r.held.a
            level = 'ERROR'
            message = ', '.join(
                (f'held: in contact with {other} since t = {r.held.t:.3f} s', *problems)
            )
        return ArenaStatus(f'glory_arena_sim: {r.name}', r.name, level, message, values)

    def _arena_status(self, contacts: Sequence[Contact]) -> ArenaStatus:
        closest = 'none yet (one robot)' if self.monitor is None else 'none yet'
        values: dict[str, object] = {
            'sim_time': f'{self.t:.3f}',
            'robots': ' '.join(self.names),
            'contacts': len(contacts),
            'contact_distance_m': f'{2.0 * self.radius:.3f}',
        }
        if self.monitor is not None and math.isfinite(self.monitor.closest.distance):
            c = self.monitor.closest
            closest = f'{c.distance:.3f} m ({c.a}-{c.b} at t = {c.t:.3f} s)'
            values.update(
                closest_m=f'{c.distance:.4f}', closest_pair=f'{c.a} {c.b}', closest_t=f'{c.t:.3f}'
            )
        if contacts:
            message = f'{len(contacts)} contact(s), robots held; closest approach {closest}'
            return ArenaStatus('glory_arena_sim: arena', 'arena', 'ERROR', message, values)
        message = f'no contact; closest approach {closest}'
        return ArenaStatus('glory_arena_sim: arena', 'arena', 'OK', message, values)


def contact_status(c: Contact, radius: float) -> ArenaStatus:
    """The ERROR status of one contact: the pair, the smallest distance, the time."""
    message = (
        f'{c.a} and {c.b} in contact at t = {c.t:.3f} s: centres {c.distance:.3f} m apart '
        f'(< 2R = {2.0 * radius:.3f} m); both held'
    )
    values = {'a': c.a, 'b': c.b, 't': f'{c.t:.3f}', 'distance_m': f'{c.distance:.4f}'}
    name = f'glory_arena_sim: contact {c.a}-{c.b} at {c.t:.3f} s'
    return ArenaStatus(name, f'{c.a} {c.b}', 'ERROR', message, values)


def _appearance(balls: Any, name: str) -> Any:
    try:
        return balls.appearance(name)
    except ValueError as exc:
        raise ParamError(f'arena_robots: {exc} (arena_balls_file)') from None


def _one_radius(robots: Sequence[ArenaRobot]) -> float:
    """The shell radius every robot file and every appearance must share (m)."""
    radius = robots[0].core.radius
    for r in robots:
        if abs(r.core.radius - radius) > 1e-9 or abs(r.ball.radius - radius) > 1e-9:
            raise ParamError(
                f'{r.name}: shell radius {r.core.radius} m (robot file) and {r.ball.radius} m '
                f'(appearance) differ from {radius} m: every ball of an arena has one radius'
            )
    return radius
