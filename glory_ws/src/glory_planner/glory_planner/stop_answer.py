"""The answer of the planner's ``~/stop`` service: success only once the ball is at rest (no ROS).

Issue 24 Sec. 4: the stop service answered ``success=True`` while the ball wandered with a NaN
estimate. Now a stop request waits (the service answers asynchronously) until the ball is seen
at rest, and fails when it is not within ``timeout`` s, saying why. At rest means, for
``rest_time`` s without a break: the planner neither drives nor brakes (stopped, reached,
idle), the ball's state is known (a usable fix within the pose timeout, a finite estimate,
one tracker) and its speed (the track's, `RestReading.speed`) is at most ``rest_speed``.
Times are the caller's monotonic seconds (wall time: the answer comes also when the node
clock stops).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math

Reply = Callable[[tuple[bool, str]], None]


@dataclass(frozen=True)
class RestReading:
    """The ball as the planner sees it now.

    ``unknown``: why its state is not known ('' when it is: camera lost, estimate reset, two
    trackers); ``driving``: a goal or a stop's brake is still being driven; ``speed`` m/s;
    ``where``: a short description for the answer (position, phase).
    """

    unknown: str
    driving: bool
    speed: float
    where: str = ''


@dataclass
class _Request:
    at: float  # s, monotonic
    reply: Reply


class StopAnswers:
    """Pending stop requests and the rest they wait for (module docstring)."""

    def __init__(self, rest_speed: float, rest_time: float, timeout: float) -> None:
        self.rest_speed = rest_speed
        self.rest_time = rest_time
        self.timeout = timeout
        self.rest_since: float | None = None
        self._pending: list[_Request] = []
        self.answered_success = 0
        self.answered_failure = 0

    @property
    def pending(self) -> int:
        return len(self._pending)

    def request(self, now: float, reply: Reply) -> None:
        """A stop request at ``now``; ``reply((success, message))`` is called once."""
        self._pending.append(_Request(now, reply))

    def check(self, now: float, reading: RestReading) -> None:
        """Look at the ball once (call it periodically): answer what can be answered."""
        at_rest = not reading.unknown and not reading.driving
        at_rest = at_rest and reading.speed <= self.rest_speed
        if not at_rest:
            self.rest_since = None
        elif self.rest_since is None:
            self.rest_since = now
        if not self._pending:
            return
        rested = self.rest_since is not None and now - self.rest_since >= self.rest_time
        keep = []
        for req in self._pending:
            if rested:
                self.answered_success += 1
                req.reply((True, f'at rest: {self._state(reading)}'))
            elif now - req.at >= self.timeout:
                self.answered_failure += 1
                req.reply(
                    (
                        False,
                        f'not at rest {self.timeout:g} s after the stop: ' + self._why(reading),
                    )
                )
            else:
                keep.append(req)
        self._pending = keep

    def _state(self, reading: RestReading) -> str:
        where = f' {reading.where}' if reading.where else ''
        return (
            f'speed {reading.speed:.3f} m/s <= {self.rest_speed:g} m/s for '
            f'{self.rest_time:g} s{where}'
        )

    def _why(self, reading: RestReading) -> str:
        if reading.unknown:
            return f"the ball's state is unknown ({reading.unknown})"
        if reading.driving:
            return f'still braking at {reading.speed:.3f} m/s'
        return f'moving at {reading.speed:.3f} m/s (> {self.rest_speed:g} m/s)'


def rest_reading(planner, now: float, window: float = 0.5) -> RestReading:
    """How ``planner`` (a `glory_planner.planner.Planner`) sees the ball at node time ``now``:
    its speed is the estimated track's over the last ``window`` s (the velocity state jumps by
    about 1 cm/s at every fix)."""
    inputs, est, phases = planner.inputs, planner.est, planner.phases
    unknown = inputs.loss_reason() if inputs.silent(now) else ''
    driving = planner.running or (phases.stopping and not phases.stopped)
    if not est.initialised:
        return RestReading(unknown or 'no estimate', driving, float('nan'))
    v = est.track_velocity(est.t, window)
    v = est.velocity if v is None else v
    p = est.position
    where = f'at ({p[0]:.3f}, {p[1]:.3f}) m, {planner.phase.name}'
    return RestReading(unknown, driving, float(math.hypot(v[0], v[1])), where)
