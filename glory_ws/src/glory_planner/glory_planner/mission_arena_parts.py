"""The parts of the in-process arena mission (mission_arena.py) that one robot does not
have (no ROS):

- `ReservationLink`: the glory/reservation topics between the planners: every message
  reaches every other live planner ``latency`` s after it was published (DDS between
  processes), in order;
- `PoseTap`: stands between a robot's `SimulatedCamera` and its planner: every fix the
  planner gets is also the peers' tracked pose of that robot (the multi-ball tracker's
  /robotK/glory/pose, which every planner subscribes to), through ``identify`` (the hook
  for the tracker's identities: the truth in-process);
- `ArenaRobot`: one robot's model, planner, member, camera, onboard side and tracks;
- `ReservedTrack`: per step the distance of the true centre from its reservation while the
  robot follows it (the tracking error e of the proof, measured).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
import math

from glory_sim.model import Model
import numpy as np

from .arena_plan.member import ArenaMember, MemberMode
from .arena_plan.reservation import Reservation
from .mission_parts import OnboardRobot, SimulatedCamera, TrackRecorder
from .planner import Planner

#: the tracker's identity of a fix: (robot the ball is, its true centre) -> robot it is given
#: to ('' = unidentified); the truth in-process, the multi-ball tracker later
Identify = Callable[[str, float, float], str]


def true_identity(robot: str, x: float, y: float) -> str:
    """In-process the tracker never mistakes a ball (the hook of the multi-ball tracker)."""
    return robot


class ReservationLink:
    """Reservation messages in flight between the planners (module docstring)."""

    def __init__(self, latency: float) -> None:
        if not (math.isfinite(latency) and latency >= 0.0):
            raise ValueError(f'reservation link latency {latency!r} s: must be >= 0')
        self.latency = float(latency)
        self.flight: deque[tuple[float, Reservation]] = deque()
        self.sent = 0

    def publish(self, msg: Reservation, t: float) -> None:
        self.flight.append((t + self.latency, msg))
        self.sent += 1

    def deliver(self, t: float, members: dict[str, ArenaMember], alive: set[str]) -> None:
        """Every message due by ``t`` (s) to every live member but its sender."""
        while self.flight and self.flight[0][0] <= t + 1e-9:
            _, msg = self.flight.popleft()
            for name, m in members.items():
                if name != msg.robot and name in alive:
                    m.on_reservation(msg, t)


class PoseTap:
    """A planner for `SimulatedCamera` that also hands each fix to the peers (module
    docstring); everything else is the planner's."""

    def __init__(
        self,
        robot: str,
        planner: Planner,
        peers: Callable[[], list[ArenaMember]],
        identify: Identify,
    ) -> None:
        self._robot = robot
        self._planner = planner
        self._peers = peers
        self._identify = identify
        self.unidentified = 0

    def __getattr__(self, name: str):
        return getattr(self._planner, name)

    def on_pose(self, stamp, x, y, quat, orientation_confidence, now, confidence=1.0) -> bool:
        used = self._planner.on_pose(stamp, x, y, quat, orientation_confidence, now, confidence)
        who = self._identify(self._robot, x, y)
        if not who:
            self.unidentified += 1
        for m in self._peers():
            if who:
                m.on_peer_pose(who, stamp, x, y)
        return used


@dataclass
class ReservedTrack:
    """Distance (m) of the true centre from its reservation, per step while following it
    (started, not braking): the measured tracking error."""

    error: list[float] = field(default_factory=list)
    t: list[float] = field(default_factory=list)

    def tick(self, t: float, member: ArenaMember, true_xy: tuple[float, float]) -> None:
        if member.mode is not MemberMode.FOLLOWING or member.res is None:
            return
        if t < member.schedule.t_start:
            return
        xy, _, _ = member.res.states(np.array([t]))
        self.error.append(math.hypot(true_xy[0] - xy[0, 0], true_xy[1] - xy[0, 1]))
        self.t.append(t)

    @property
    def max(self) -> float:
        return max(self.error, default=0.0)


@dataclass
class ArenaRobot:
    """One robot of the arena mission (module docstring)."""

    name: str
    model: Model
    planner: Planner
    member: ArenaMember
    camera: SimulatedCamera
    tap: PoseTap
    robot: OnboardRobot
    track: TrackRecorder = field(default_factory=TrackRecorder)
    reserved: ReservedTrack = field(default_factory=ReservedTrack)
    goal: np.ndarray | None = None  # the latest goal sent (m)
    alive: bool = True
