"""What a robot's planner publishes about itself: its reservation in space and time (pure).

A `Reservation` is the content of one glory_msgs/Reservation message (docs/topics.md,
"Several robots"): the robot, its state (`ReservationState`), its priority (when its goal
was requested: older first), the reserved centre sampled every ``dt`` from ``t0`` (before
``t0`` the first sample, after the last sample the last one, at rest: a robot holds its end
for ever), the reserved speed along it, the goal, when the motion begins (``t_start``), since
when it brakes (``brake_time``), the fastest it may roll (``speed_max``, what a peer needs to
plan it in a batch) and its estimate now. Every planner publishes its own every
``publish_period`` and on every change, and keeps the newest of every peer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
import math

import numpy as np

from .schedule import Schedule


class ReservationState(enum.IntEnum):
    """What a reservation means (= the glory_msgs/Reservation state constants)."""

    HOLDING = 0  # at rest at its point, no goal driven (or the goal reached): for ever
    PENDING = 1  # a goal waits for its plan; at rest at its point until planned
    FOLLOWING = 2  # following the samples (holding the first until t_start)
    BRAKING = 3  # off its samples: inside the stop capsule of the samples at brake_time


NO_GOAL = (math.nan, math.nan)


@dataclass(frozen=True)
class Reservation:
    """One robot's reservation (module docstring; SI units, map frame, node clock)."""

    robot: str
    state: ReservationState
    stamp: float  # s, when published
    priority: float  # s, when the current goal was requested; -inf: never yields (idle)
    plan_id: int  # increments with every new plan of this robot
    t0: float  # s, time of the first sample
    dt: float  # s, sample period
    x: np.ndarray  # (n,) m
    y: np.ndarray  # (n,) m
    v: np.ndarray  # (n,) m/s, reserved speed along the path
    goal: tuple[float, float] = NO_GOAL
    t_start: float = math.nan  # s, the motion begins (FOLLOWING); the wait began (PENDING)
    brake_time: float = math.nan  # s, braking since (BRAKING)
    speed_max: float = 0.0  # m/s, the fastest its reservation may roll
    position: tuple[float, float] = (math.nan, math.nan)  # m, its estimate at stamp
    velocity: tuple[float, float] = (0.0, 0.0)  # m/s, its estimate at stamp
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.x)
        if n < 1 or len(self.y) != n or len(self.v) != n:
            raise ValueError(
                f'reservation of {self.robot!r}: x, y, v must be of one length >= 1 '
                f'(got {len(self.x)}, {len(self.y)}, {len(self.v)})'
            )
        if not (self.dt > 0 and math.isfinite(self.t0)):
            raise ValueError(f'reservation of {self.robot!r}: dt {self.dt!r} s must be > 0')
        pts = np.stack([self.x, self.y], axis=1)
        if not np.all(np.isfinite(pts)) or not np.all(np.isfinite(self.v)):
            raise ValueError(f'reservation of {self.robot!r}: samples must be finite')

    # ------------------------------------------------------------------ constructors
    @staticmethod
    def hold(
        robot: str,
        point: tuple[float, float] | np.ndarray,
        now: float,
        *,
        state: ReservationState = ReservationState.HOLDING,
        priority: float = -math.inf,
        plan_id: int = 0,
        goal: tuple[float, float] = NO_GOAL,
        speed_max: float = 0.0,
        brake_time: float = math.nan,
        t_start: float = math.nan,
    ) -> Reservation:
        """At rest at ``point`` (m) from ``now`` (s) on (a PENDING one: ``t_start`` is when
        its goal began to wait)."""
        p = np.asarray(point, dtype=float)
        return Reservation(
            robot,
            state,
            now,
            priority,
            plan_id,
            now,
            1.0,
            np.array([p[0]]),
            np.array([p[1]]),
            np.zeros(1),
            goal=goal,
            t_start=t_start,
            brake_time=brake_time,
            speed_max=speed_max,
            position=(float(p[0]), float(p[1])),
        )

    @staticmethod
    def from_schedule(
        robot: str,
        schedule: Schedule,
        now: float,
        dt: float,
        *,
        priority: float,
        plan_id: int,
        speed_max: float,
    ) -> Reservation:
        """The samples of ``schedule`` every ``dt`` (s) from ``now`` to its end."""
        n = max(1, int(math.ceil((schedule.t_end - now) / dt)) + 1)
        times = now + dt * np.arange(n)
        xy, v, _ = schedule.states(times)
        end = schedule.route.xy[-1]
        return Reservation(
            robot,
            ReservationState.FOLLOWING,
            now,
            priority,
            plan_id,
            now,
            dt,
            xy[:, 0].copy(),
            xy[:, 1].copy(),
            v.copy(),
            goal=(float(end[0]), float(end[1])),
            t_start=schedule.t_start,
            speed_max=speed_max,
            position=(float(xy[0, 0]), float(xy[0, 1])),
        )

    def with_state(self, state: ReservationState, now: float, **changes) -> Reservation:
        """The same samples in another state, published at ``now``."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != '_cache'}
        d.update(state=state, stamp=now, **changes)
        return Reservation(**d)

    # ------------------------------------------------------------------ queries
    @property
    def t_end(self) -> float:
        """s: at rest at the last sample from then on."""
        return self.t0 + self.dt * (len(self.x) - 1)

    @property
    def end(self) -> np.ndarray:
        """The reserved rest point at the end (2,) m."""
        return np.array([self.x[-1], self.y[-1]])

    @property
    def has_goal(self) -> bool:
        return math.isfinite(self.goal[0])

    def _directions(self) -> np.ndarray:
        """Unit direction of motion at each sample (n, 2) (0 where the samples stand)."""
        u = self._cache.get('u')
        if u is None:
            pts = np.stack([self.x, self.y], axis=1)
            d = np.zeros_like(pts)
            if len(pts) > 1:
                d[:-1] = pts[1:] - pts[:-1]
                d[-1] = d[-2]
            n = np.hypot(d[:, 0], d[:, 1])
            u = np.where(n[:, None] > 1e-9, d / np.maximum(n, 1e-12)[:, None], 0.0)
            self._cache['u'] = u
        return u

    def states(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reserved centre (n, 2) m, speed (n,) m/s and direction of motion (n, 2) at
        ``times`` (n,) s (linear between samples; held before the first and after the last)."""
        t = np.asarray(times, dtype=float)
        k = (t - self.t0) / self.dt
        n = len(self.x)
        kc = np.clip(k, 0.0, n - 1)
        i = np.minimum(np.floor(kc).astype(int), max(n - 2, 0))
        f = kc - i if n > 1 else np.zeros_like(kc)
        j = np.minimum(i + 1, n - 1)
        x = self.x[i] + f * (self.x[j] - self.x[i])
        y = self.y[i] + f * (self.y[j] - self.y[i])
        v = self.v[i] + f * (self.v[j] - self.v[i])
        v = np.where(k >= n - 1, 0.0, v)
        u = self._directions()[np.rint(kc).astype(int)]
        return np.stack([x, y], axis=-1), v, u
