"""What one planner knows of the other robots: their reservations and tracked poses (pure).

`PeerBook` keeps, per peer of the roster, the newest `Reservation` received (and when) and
the peer's tracked centres (the camera's poses of that robot). From them `update` judges
each peer (`PeerHealth`):

- OK: its reservations arrive (newer than ``peer_timeout``) and its tracked centre is within
  ``tracking_margin`` (+ the pose noise allowance) of where the reservation puts it;
- FAILED: silent for ``peer_timeout`` (planner or link lost; ``pending_timeout`` while it
  waits for its plan, at rest: it may be planning), off its reservation, or
  BRAKING by its own word. Its **stop set** is frozen when the failure is seen: the stop
  capsules of its reservation from the last time it was known good to now (it may have
  failed anywhere in between and stops inside the capsule of that time). Once its tracked
  centre has stayed below ``rest_speed`` for ``rest_time`` it is an obstacle at rest at that
  centre (`rest_point`), until it publishes again;
- a peer that publishes again after a silence, or publishes a new reservation after it was
  off its old one, is judged by the new one.

`committed` lists what a new plan must avoid: every peer's reservation, a failed peer at
rest as a hold at its tracked rest point; `pending` the peers whose goals wait (a batch).
`moving_obstacles` names the failed peers not at rest yet (no plan is made while one rolls).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import enum
import math

import numpy as np

from .bounds import SeparationBounds
from .reservation import Reservation, ReservationState
from .separation import capsules
from .space_time import PlanRequest

POSE_NOISE = 0.01  # m: allowance for the tracked centre's noise in the off-reservation test


class PeerHealth(enum.Enum):
    """How a peer is judged (module docstring)."""

    UNKNOWN = 'unknown'  # nothing received yet
    OK = 'ok'
    FAILED = 'failed'


@dataclass
class PeerView:
    """One peer: its newest reservation and poses, and the judgement."""

    robot: str
    res: Reservation | None = None
    arrived: float = -math.inf  # s, when the newest reservation arrived
    poses: deque = field(default_factory=lambda: deque(maxlen=90))  # (stamp s, x m, y m)
    health: PeerHealth = PeerHealth.UNKNOWN
    failure: str = ''  # why FAILED
    good_until: float = -math.inf  # s, last time the peer was known on its reservation
    stop_set: tuple[np.ndarray, np.ndarray] | None = None  # capsules (n, 2) start, end
    rest_point: np.ndarray | None = None  # tracked centre at rest after a failure
    failed_on: tuple = ()  # (plan_id, state) of the reservation it failed on


class PeerBook:
    """The other robots of the roster as one planner knows them (module docstring)."""

    def __init__(self, me: str, roster: tuple[str, ...], bounds: SeparationBounds) -> None:
        self.me = me
        self.bounds = bounds
        self.peers = {r: PeerView(r) for r in roster if r != me}
        self.ignored = 0  # messages from unknown robots or older than the newest

    def on_reservation(self, res: Reservation, now: float) -> bool:
        """A peer's message arrives at ``now`` (s). False (ignored, counted) for myself, a
        robot outside the roster, or one older than the newest held."""
        view = self.peers.get(res.robot)
        if view is None or (view.res is not None and res.stamp < view.res.stamp):
            self.ignored += 1
            return False
        view.res = res
        view.arrived = now
        if view.health is PeerHealth.FAILED and res.state is not ReservationState.BRAKING:
            # back: after a silence any message; off its reservation, only a new one
            if view.failure.startswith('silent') or (res.plan_id, res.state) != view.failed_on:
                view.health, view.failure = PeerHealth.OK, ''
                view.stop_set = view.rest_point = None
        return True

    def on_pose(self, robot: str, stamp: float, x: float, y: float) -> bool:
        """A peer's tracked centre (m) of the image at ``stamp`` (s)."""
        view = self.peers.get(robot)
        if view is None or not (math.isfinite(x) and math.isfinite(y) and math.isfinite(stamp)):
            self.ignored += 1
            return False
        view.poses.append((float(stamp), float(x), float(y)))
        return True

    def update(self, now: float) -> list[str]:
        """Judge every peer at ``now`` (s); the peers newly FAILED."""
        cfg = self.bounds.config
        new = []
        for view in self.peers.values():
            res = view.res
            if res is None:
                continue
            reason = self._failure(view, now)
            if view.health is not PeerHealth.FAILED:
                if reason:
                    self._fail(view, reason, now)
                    new.append(view.robot)
                else:
                    view.health = PeerHealth.OK
            elif view.rest_point is None and _at_rest(view.poses, cfg.rest_speed, cfg.rest_time):
                view.rest_point = np.array(view.poses[-1][1:])
        return new

    def _failure(self, view: PeerView, now: float) -> str:
        """Why the peer counts as failed now ('' it does not)."""
        cfg = self.bounds.config
        res = view.res
        limit = cfg.pending_timeout if res.state is ReservationState.PENDING else cfg.peer_timeout
        if now - view.arrived > limit:
            return f'silent for more than {limit:g} s'
        if res.state is ReservationState.BRAKING:
            return 'braking off its reservation'
        if view.poses:
            stamp, x, y = view.poses[-1]
            xy, _, _ = res.states(np.array([stamp]))
            off = math.hypot(x - xy[0, 0], y - xy[0, 1])
            if off > cfg.tracking_margin + POSE_NOISE:
                return f'{off:.2f} m off its reservation'
            view.good_until = max(view.good_until, stamp)
        view.good_until = max(view.good_until, min(res.stamp, now))
        return ''

    def _fail(self, view: PeerView, reason: str, now: float) -> None:
        cfg = self.bounds.config
        res = view.res
        if res.state is ReservationState.BRAKING and math.isfinite(res.brake_time):
            t0 = res.brake_time - cfg.publish_period
        else:
            t0 = min(view.good_until, now) if math.isfinite(view.good_until) else now
        times = np.arange(t0, now + 0.05, 0.05)
        p, q, _ = capsules(res, times, self.bounds)
        view.stop_set = (p, q)
        view.health, view.failure = PeerHealth.FAILED, reason
        view.failed_on = (res.plan_id, res.state)
        view.rest_point = None

    # ------------------------------------------------------------------ for planning
    def committed(self, now: float) -> list[Reservation]:
        """What a new plan must avoid: every peer's reservation (a PENDING one holds where it
        waits), a failed peer at rest as a hold at its tracked centre."""
        out = []
        for view in self.peers.values():
            res = view.res
            if res is None:
                continue
            if view.health is PeerHealth.FAILED:
                if view.rest_point is not None:
                    out.append(
                        Reservation.hold(
                            view.robot, view.rest_point, now, state=ReservationState.BRAKING
                        )
                    )
                continue
            if res.state is ReservationState.PENDING:
                continue  # planned in the batch (pending), or waiting where it is (fallback)
            out.append(res)
        return out

    def pending(self) -> list[PlanRequest]:
        """The peers whose goals wait for a plan (OK, PENDING), as batch requests planned at
        their announced time (t_start of a PENDING reservation: when it began to wait)."""
        out = []
        for view in self.peers.values():
            res = view.res
            if res is None or view.health is PeerHealth.FAILED:
                continue
            if res.state is ReservationState.PENDING and res.has_goal:
                out.append(
                    PlanRequest(
                        res.robot,
                        (float(res.x[0]), float(res.y[0])),
                        res.goal,
                        res.speed_max,
                        res.t_start,
                        res.priority,
                    )
                )
        return out

    def moving_obstacles(self) -> list[str]:
        """Failed peers not yet at rest (a failed one rolling, a live one braking): no plan
        is made while one rolls."""
        return [
            v.robot
            for v in self.peers.values()
            if v.health is PeerHealth.FAILED and v.rest_point is None
        ]

    def stop_sets(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """(robot, capsule starts (n, 2), ends (n, 2)) of the failed peers: their rest point
        (a point capsule) once known."""
        out = []
        for view in self.peers.values():
            if view.health is not PeerHealth.FAILED:
                continue
            if view.rest_point is not None:
                p = view.rest_point[None, :]
                out.append((view.robot, p, p))
            elif view.stop_set is not None:
                out.append((view.robot, *view.stop_set))
        return out


def _at_rest(poses: deque, rest_speed: float, rest_time: float) -> bool:
    """The tracked centre moved less than rest_speed * rest_time over the last rest_time."""
    if len(poses) < 2:
        return False
    t_last, x_last, y_last = poses[-1]
    if t_last - poses[0][0] < rest_time:
        return False
    for t, x, y in reversed(poses):
        if t_last - t > rest_time:
            break
        if math.hypot(x - x_last, y - y_last) > max(rest_speed * rest_time, 0.005):
            return False
    return True
