"""The planner in an arena (issue 26 phase B): its `ArenaMember` wired to the graph.

Pure parts (rclpy messages, no node), after glory_sim/lockstep.py (injected I/O):

- `arena_roster` checks the ``arena_robots`` parameter (names ``robot1`` .. ``robot9``, no
  duplicates), `robot_of_namespace` names this robot after its namespace (``/robot2`` ->
  robot2; not in the roster: a ParamError, exit 2); a peer's absolute topic names
  (``/robotJ/glory/pose``) from `glory_common.arena_names.robot_topic`;
- `reservation_msg` / `reservation_of` convert `arena_plan.Reservation` <->
  glory_msgs/Reservation (node-clock seconds <-> builtin_interfaces/Time; a zero Time is
  "none": an idle priority, no start, no brake); a message that does not convert is a
  `RefusedMessageError` with its `Refusal` cause;
- `ArenaWiring` owns the member's side of the graph: the peers' reservations and poses in
  (a refused one counted by cause and logged once per cause, never acted on), the member's
  tick out (``publish``), the goals through `ArenaMember.request_goal`, the PlannerStatus text
  and phase, the /diagnostics values (the member's counters, each peer's health).

`wire_arena` is the few ROS lines: the publisher, the peers' subscriptions and the 20 Hz tick
timer on the node clock (docs/planner.md, "The planner node in an arena").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import enum
import math
from typing import Any

from builtin_interfaces.msg import Time
from glory_common.arena_names import check_robot_names, robot_topic
from glory_common.node import DiagLevel
from glory_common.params import ParamError, config_kwargs, set_hint
from glory_msgs.msg import PlannerStatus
from glory_msgs.msg import Reservation as ReservationMsg
import numpy as np

from .arena_plan.bounds import ArenaPlanConfig
from .arena_plan.member import ArenaMember, MemberMode
from .arena_plan.peers import PeerHealth
from .arena_plan.reservation import Reservation, ReservationState
from .arena_plan.verdicts import ArenaEvent, ArenaVerdict
from .node_params import NODE_NAME
from .outcomes import GoalError, Phase
from .planner import Planner

TICK_PERIOD = 0.05  # s: the member's tick (20 Hz, node clock)
#: A tick this many periods after the last one follows a stall of this node: the peers'
#: messages that waited meanwhile are taken first (the tick is deferred once), so that a
#: stall of our own is not taken for the peers' silence.
STALL_TICKS = 3.0


def arena_roster(names: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """The ``arena_robots`` parameter checked (glory_common.arena_names.check_robot_names: a
    ParamError in one line); empty = no arena."""
    return check_robot_names(names, 'arena_robots')


def robot_of_namespace(namespace: str, roster: tuple[str, ...]) -> str:
    """This robot's name: the last part of the node's namespace (``/robot2`` -> robot2);
    ParamError (one line) when it is not in ``roster``."""
    name = namespace.rstrip('/').split('/')[-1]
    if name not in roster:
        where = f'namespace {namespace!r}'
        raise ParamError(
            f'parameter arena_robots: the planner in {where} is no robot of the arena '
            f'{list(roster)}; start it with -r __ns:=/robotK for a robot of arena_robots'
        )
    return name


def arena_config(values: dict) -> ArenaPlanConfig:
    """The arena scheme's config from the node's declared values (ParamError on a bad one)."""
    return ArenaPlanConfig(**config_kwargs(ArenaPlanConfig, values))


# ------------------------------------------------------------------ conversion


def time_msg(t: float) -> Time:
    """builtin_interfaces/Time of ``t`` s; zero for a non-finite or non-positive time."""
    if not (math.isfinite(t) and t > 0.0):
        return Time()
    sec = math.floor(t)
    nsec = round((t - sec) * 1e9)
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return Time(sec=int(sec), nanosec=int(nsec))


def seconds(stamp: Time, zero: float = 0.0) -> float:
    """Seconds of a builtin_interfaces/Time; ``zero`` for a zero Time ("none")."""
    if stamp.sec == 0 and stamp.nanosec == 0:
        return zero
    return stamp.sec + stamp.nanosec * 1e-9


class Refusal(enum.Enum):
    """Why a peer's message is refused (counted, logged once per cause, never acted on)."""

    NOT_IN_ROSTER = 'robot not in the arena'
    WRONG_TOPIC = "robot field differs from its topic's robot"
    LENGTHS_DIFFER = 'sample arrays of different lengths or empty'
    NOT_FINITE = 'non-finite samples, or a bad t0 or sample period'
    BAD_STATE = 'unknown state'
    OLDER = 'older than the newest held'
    BAD_POSE = 'pose not finite or in another frame'


class RefusedMessageError(ValueError):
    """A message that does not convert (``cause``; the text is one line)."""

    def __init__(self, cause: Refusal, text: str) -> None:
        super().__init__(text)
        self.cause = cause


def reservation_msg(res: Reservation, frame_id: str = 'map') -> ReservationMsg:
    """glory_msgs/Reservation of ``res`` (stamped with its publication time)."""
    msg = ReservationMsg()
    msg.header.stamp = time_msg(res.stamp)
    msg.header.frame_id = frame_id
    msg.robot = res.robot
    msg.state = int(res.state)
    msg.priority = time_msg(res.priority)
    msg.plan_id = int(res.plan_id)
    msg.t0 = time_msg(res.t0)
    msg.dt = float(res.dt)
    msg.x = [float(v) for v in res.x]
    msg.y = [float(v) for v in res.y]
    msg.speed = [float(v) for v in res.v]
    msg.goal.x, msg.goal.y = (float(c) for c in res.goal)
    msg.t_start = time_msg(res.t_start)
    msg.brake_time = time_msg(res.brake_time)
    msg.speed_max = float(res.speed_max)
    msg.position.x, msg.position.y = (float(c) for c in res.position)
    msg.velocity.x, msg.velocity.y = (float(c) for c in res.velocity)
    return msg


def reservation_of(msg: ReservationMsg, roster: tuple[str, ...], sender: str) -> Reservation:
    """The `Reservation` of a message received on ``sender``'s topic; RefusedMessageError (one
    line, its cause) when it is not one of the roster's, not ``sender``'s, or malformed."""
    who = f'reservation on {robot_topic(sender, "glory/reservation")}'
    if msg.robot not in roster:
        raise RefusedMessageError(
            Refusal.NOT_IN_ROSTER, f'{who}: robot {msg.robot!r} is not in the arena {roster}'
        )
    if msg.robot != sender:
        text = f'{who}: robot {msg.robot!r} is not {sender}'
        raise RefusedMessageError(Refusal.WRONG_TOPIC, text)
    n = (len(msg.x), len(msg.y), len(msg.speed))
    if n[0] < 1 or len(set(n)) != 1:
        raise RefusedMessageError(Refusal.LENGTHS_DIFFER, f'{who}: x, y, speed of lengths {n}')
    try:
        state = ReservationState(msg.state)
    except ValueError:
        raise RefusedMessageError(Refusal.BAD_STATE, f'{who}: state {msg.state}') from None
    x, y, v = (np.asarray(a, dtype=float) for a in (msg.x, msg.y, msg.speed))
    t0, dt = seconds(msg.t0), float(msg.dt)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(v))):
        raise RefusedMessageError(Refusal.NOT_FINITE, f'{who}: non-finite samples')
    if not (math.isfinite(dt) and dt > 0.0 and t0 > 0.0):
        raise RefusedMessageError(Refusal.NOT_FINITE, f'{who}: t0 {t0!r} s, dt {dt!r} s')
    try:
        return Reservation(
            msg.robot,
            state,
            seconds(msg.header.stamp),
            seconds(msg.priority, -math.inf),
            int(msg.plan_id),
            t0,
            dt,
            x,
            y,
            v,
            goal=(float(msg.goal.x), float(msg.goal.y)),
            t_start=seconds(msg.t_start, math.nan),
            brake_time=seconds(msg.brake_time, math.nan),
            speed_max=float(msg.speed_max),
            position=(float(msg.position.x), float(msg.position.y)),
            velocity=(float(msg.velocity.x), float(msg.velocity.y)),
        )
    except ValueError as exc:  # the dataclass's own checks (a cause not caught above)
        raise RefusedMessageError(Refusal.NOT_FINITE, f'{who}: {exc}') from None


# ------------------------------------------------------------------ the member's wiring


@dataclass(frozen=True)
class ArenaIO:
    """What the wiring does to the world (injected; the node's publisher and logger)."""

    publish: Callable[[ReservationMsg], None]  # my reservation message
    info: Callable[[str], None]
    warning: Callable[[str], None]
    on_event: Callable[[float, ArenaEvent], None]  # a verdict of my goal (status, route)
    clock: Callable[[], float]  # s, the node clock now (how long a tick took)


class ArenaWiring:
    """One planner's member and its messages (module docstring)."""

    def __init__(self, member: ArenaMember, io: ArenaIO, frame_id: str = 'map') -> None:
        self.member = member
        self.io = io
        self.frame_id = frame_id
        self.refused = {c: 0 for c in Refusal}
        self.published = 0
        self.deferred = 0  # ticks deferred after a stall of this node
        self.slow_plans = 0  # plans that took half the commit_delay or more (node clock)
        self._last_tick = math.nan  # s
        self._just_deferred = False
        self._seen = 0  # member events handled
        self._rejected_at = -math.inf  # s, the newest rejection (the status reports it once)

    @property
    def peers(self) -> tuple[str, ...]:
        return tuple(self.member.peers.peers)

    def refuse(self, cause: Refusal, text: str) -> None:
        """Count a refused message; log the first of each cause."""
        self.refused[cause] += 1
        if self.refused[cause] == 1:
            self.io.warning(f'{text}: refused and counted (logged once per cause)')

    def on_reservation(self, sender: str, msg: ReservationMsg, now: float) -> bool:
        """A message on ``sender``'s reservation topic (False: refused, counted)."""
        try:
            res = reservation_of(msg, self.member.roster, sender)
        except RefusedMessageError as exc:
            self.refuse(exc.cause, str(exc))
            return False
        if not self.member.on_reservation(res, now):
            self.refuse(Refusal.OLDER, f'reservation of {sender} stamped {res.stamp:.3f} s')
            return False
        return True

    def on_pose(self, robot: str, stamp: float, x: float, y: float, frame: str) -> bool:
        """``robot``'s tracked centre (m) of the image at ``stamp`` (s)."""
        ok = frame in (self.frame_id, '') and self.member.on_peer_pose(robot, stamp, x, y)
        if not ok:
            where = robot_topic(robot, 'glory/pose')
            self.refuse(Refusal.BAD_POSE, f'{where}: ({x}, {y}) m in frame {frame!r}')
        return ok

    def tick(self, now: float) -> None:
        """The member's tick: its message published, its new verdicts handed on; deferred
        once after a stall (`STALL_TICKS`)."""
        late = now - self._last_tick > STALL_TICKS * TICK_PERIOD
        self._last_tick = now
        if late and not self._just_deferred:  # never two in a row: a slow node still ticks
            self.deferred += 1
            self._just_deferred = True
            return
        self._just_deferred = False
        plans = self.member.counters['plans']
        res = self.member.tick(now)
        if self.member.counters['plans'] > plans:
            self._check_plan_time(now, self.io.clock() - now)
        if res is not None:
            self.io.publish(reservation_msg(res, self.frame_id))
            self.published += 1
        self._hand_on(now)

    def _check_plan_time(self, now: float, took: float) -> None:
        """A plan that took half the commit_delay or more (planning runs in the node's
        executor): the peers may hear of it only after it starts; counted, warned once."""
        commit = self.member.cfg.commit_delay
        if not took >= 0.5 * commit:  # (NaN: unknown, not counted)
            return
        self.slow_plans += 1
        if self.slow_plans == 1:
            self.io.warning(
                f'planning took {took:.2f} s of the {commit:g} s commit_delay: the others may '
                'hear of a plan after it starts (brakes, re-plans); on a loaded machine raise '
                f'it ({set_hint("commit_delay", "3.0")} on every planner of the arena)'
            )

    def _hand_on(self, now: float) -> None:
        events = self.member.events
        while self._seen < events.total:  # also those its handling adds
            fresh, self._seen = events.since(self._seen), events.total
            for ev in fresh:
                self._hand_on_one(now, ev)

    def _hand_on_one(self, now: float, ev: ArenaEvent) -> None:
        """One verdict to the log and to the node (its status, an action's end)."""
        if ev.verdict is ArenaVerdict.REJECTED:
            self._rejected_at = ev.t
            self.io.warning(f'{ev.text} [{ev.error.name}]')
        elif ev.verdict in (ArenaVerdict.BRAKED, ArenaVerdict.PEER_FAILED):
            self.io.warning(f'arena {ev.verdict.value}: {ev.text}')
        else:
            self.io.info(f'arena {ev.verdict.value}: {ev.text}')
        self.io.on_event(now, ev)

    def request_goal(self, x: float, y: float, frame_id: str, now: float) -> ArenaEvent:
        """A pose goal for this robot (goal_pose, navigate_to_pose) through the member."""
        ev = self.member.request_goal(x, y, frame_id, now)
        self._hand_on(now)
        return ev

    def stop(self, now: float, why: str = 'stop requested') -> None:
        """~/stop, an action's cancel: the goal dropped, braking to rest if rolling, then
        holding."""
        self.member.stop(now, why)
        self._hand_on(now)

    @property
    def status_text(self) -> str:
        """The PlannerStatus text: the member's newest verdict (a rejection with its code)."""
        last = self.member.events.last
        if last is not None and last.error is not GoalError.NONE:
            return f'{last.text} [{last.error.name}]'
        return self.member.status_text

    def dress(self, msg: PlannerStatus, now: float) -> None:
        """The planner's status as the arena tells it: the member's text and goal; REJECTED
        once, right at a rejection, unless a goal runs on."""
        m = self.member
        msg.text = self.status_text
        if m.goal is not None:
            msg.goal.x, msg.goal.y = m.goal
        if self._rejected_at == now and m.mode is MemberMode.IDLE and m.goal is None:
            msg.phase = int(Phase.REJECTED)

    def diagnostics(
        self, level: DiagLevel, text: str, values: dict[str, Any]
    ) -> tuple[str, DiagLevel, str]:
        """The planner's /diagnostics status in an arena: its name (``glory_planner:
        robotK``, one per robot, as the arena simulator's), level (at least WARN while a peer
        is failed or a message was refused), message (the phase and the member's text);
        ``values`` gains the member's counters, the refusals by cause and every peer's health."""
        m = self.member
        values.update(
            arena_robot=m.name,
            arena_mode=m.mode.value,
            arena_reservations_published=self.published,
            arena_ticks_deferred=self.deferred,
            arena_slow_plans=self.slow_plans,
            arena_messages_ignored=m.peers.ignored,
            **{f'arena_{k}': v for k, v in m.counters.items()},
            **{f'arena_refused_{c.name.lower()}': n for c, n in self.refused.items()},
        )
        failed = False
        for robot, view in m.peers.peers.items():
            health = view.health.value + (f': {view.failure}' if view.failure else '')
            values[f'arena_peer_{robot}'] = health
            failed |= view.health is PeerHealth.FAILED
        if failed or any(self.refused.values()):
            level = max(level, DiagLevel.WARN)
        phase = text.split(':', 1)[0]
        return f'{NODE_NAME}: {m.name}', level, f'{phase}: {self.status_text}'


def build_member(node: Any, planner: Planner, values: dict) -> ArenaMember | None:
    """The planner's `ArenaMember` (None: ``arena_robots`` empty, the one-robot planner);
    ParamError (exit 2) for a bad roster, a namespace outside it or a bad arena row."""
    roster = arena_roster(values['arena_robots'])
    if not roster:
        return None
    name = robot_of_namespace(node.get_namespace(), roster)
    return ArenaMember(name, roster, planner, arena_config(values))


def wire_arena(
    node: Any,
    member: ArenaMember,
    accepted: Callable[[], None],
    status: Callable[[float], None],
    qos: Any,
) -> ArenaWiring:
    """The ROS lines: ``glory/reservation`` published, every peer's reservation and pose
    subscribed, the member ticked at 20 Hz on the node clock; at every verdict of this
    robot's goal the node's ``status(now)`` is published, after ``accepted()`` for a plan
    (the planner's goal now: counted, its route published)."""
    from geometry_msgs.msg import PoseStamped

    def on_event(t: float, ev: ArenaEvent) -> None:
        if ev.verdict is ArenaVerdict.PLANNED:
            accepted()
        status(t)

    log = node.get_logger()
    pub = node.create_publisher(ReservationMsg, 'glory/reservation', qos)

    def now() -> float:
        return node.get_clock().now().nanoseconds * 1e-9

    io = ArenaIO(pub.publish, log.info, log.warning, on_event, now)
    wiring = ArenaWiring(member, io, member.planner.cfg.frame_id)

    for robot in wiring.peers:

        def on_res(msg, robot=robot):
            wiring.on_reservation(robot, msg, now())

        def on_pose(msg, robot=robot):
            p, s = msg.pose.position, msg.header.stamp
            wiring.on_pose(robot, seconds(s), float(p.x), float(p.y), msg.header.frame_id)

        node.create_subscription(
            ReservationMsg, robot_topic(robot, 'glory/reservation'), on_res, qos
        )
        node.create_subscription(PoseStamped, robot_topic(robot, 'glory/pose'), on_pose, qos)
    node.create_timer(TICK_PERIOD, lambda: wiring.tick(now()))
    log.info(f'arena: {member.name} of {", ".join(member.roster)}')
    return wiring
