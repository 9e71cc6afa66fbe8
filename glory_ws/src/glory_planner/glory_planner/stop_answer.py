"""The answer of the planner's ``~/stop`` service: success only once the ball is at rest (no ROS).

Issue 24 Sec. 4: the stop service answered ``success=True`` while the ball wandered with a NaN
estimate. Now a stop request waits (the service answers asynchronously) until the ball is seen
at rest, and fails when it is not within ``timeout`` s, saying why. At rest means, for
``rest_time`` s without a break: the planner neither drives nor brakes (stopped, reached,
idle), the ball's state is known (a usable fix within the pose timeout, a finite estimate,
one tracker) and its speed (the track's, `RestReading.speed`) is at most ``rest_speed``.

Two clocks. ``rest_time`` and ``timeout`` are the robot's seconds: the node's clock (the
simulated time with ``use_sim_time``), so that a simulation slower than real time (lockstep on
a loaded machine: ci28 took 7.9 s of wall time for a stop of about 3 simulated seconds) is
judged by what the ball did, not by the CPU. The wall clock (monotonic) watches the node's
clock: when it has not advanced for ``clock_stall`` wall seconds (the simulator stopped
stepping, /clock lost) every pending request fails at once, saying so: an answer comes also
when the node clock stops.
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
    at: float  # s, the node's clock
    reply: Reply


class StopAnswers:
    """Pending stop requests and the rest they wait for (module docstring)."""

    def __init__(
        self, rest_speed: float, rest_time: float, timeout: float, clock_stall: float = 2.0
    ) -> None:
        self.rest_speed = rest_speed
        self.rest_time = rest_time
        self.timeout = timeout
        self.clock_stall = clock_stall
        self.rest_since: float | None = None
        self._pending: list[_Request] = []
        self._clock: float | None = None  # the node's clock at its last advance, s
        self._advanced_at = 0.0  # wall s (monotonic) of that advance
        self.answered_success = 0
        self.answered_failure = 0

    @property
    def pending(self) -> int:
        return len(self._pending)

    def request(self, now: float, reply: Reply, wall: float | None = None) -> None:
        """A stop request at ``now`` (the node's clock, s; ``wall``: monotonic s, when the
        node's clock is watched from then on); ``reply((success, message))`` is called once."""
        self._pending.append(_Request(now, reply))
        if wall is not None:
            self._clock_stalled(now, wall)

    def check(self, now: float, reading: RestReading, wall: float | None = None) -> None:
        """Look at the ball once (call it periodically) at ``now`` on the node's clock (s):
        answer what can be answered. ``wall`` (monotonic s): watch the node's clock; every
        pending request fails once it has not advanced for ``clock_stall`` s."""
        if wall is not None and self._clock_stalled(now, wall):
            for req in self._pending:
                self.answered_failure += 1
                req.reply(
                    (
                        False,
                        f"the node's clock has not advanced for {wall - self._advanced_at:.1f} s "
                        f'of wall time (at {now:.3f} s): is the simulator stepping, /clock '
                        'published?',
                    )
                )
            self._pending = []
            self.rest_since = None
            return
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

    def _clock_stalled(self, now: float, wall: float) -> bool:
        """Note the node's clock at ``wall``; True when it has not moved for ``clock_stall``
        (any change counts: a simulated clock that jumps back restarts the pending requests'
        times)."""
        if self._clock is None or now != self._clock:
            if self._clock is not None and now < self._clock:
                for req in self._pending:
                    req.at = min(req.at, now)
                self.rest_since = None
            self._clock, self._advanced_at = now, wall
            return False
        return bool(self._pending) and wall - self._advanced_at >= self.clock_stall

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
