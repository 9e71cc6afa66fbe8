"""The parts of the in-process arena mission (mission_arena.py) that one robot does not
have (no ROS):

- `ReservationLink`: the glory/reservation topics between the planners: every message
  reaches every other live planner ``latency`` s after it was published (DDS between
  processes), in order;
- `ArenaRobot`: one robot's model, planner, member, onboard side and tracks (the one camera
  of all: mission_arena_camera.py);
- `ReservedTrack`: per step the distance of the true centre from its reservation while the
  robot follows it (the tracking error e of the proof, measured).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import math

from glory_sim.model import Model
import numpy as np

from .arena_plan.member import ArenaMember, MemberMode
from .arena_plan.reservation import Reservation
from .mission_parts import OnboardRobot, TrackRecorder
from .planner import Planner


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
    robot: OnboardRobot
    track: TrackRecorder = field(default_factory=TrackRecorder)
    reserved: ReservedTrack = field(default_factory=ReservedTrack)
    goal: np.ndarray | None = None  # the latest goal sent (m)
    alive: bool = True
