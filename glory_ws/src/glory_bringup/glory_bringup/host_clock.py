"""A host's own clock in a simulated graph of two hosts (issue 24 Sec. 3). No rclpy.

In simulation the time is the simulator's ``/clock``, on the camera host. A base host that
took it straight from the link would stop its clock whenever the link is cut, and with it
every timer of its planner: a cut would then look like nothing at all to the planner instead
of a camera loss. A real base station has its own clock, kept in step with the other host over
the network (as NTP does) and running on by itself while the network is down. So does
:class:`HostClock`: it follows the world's time while samples arrive, runs on at the rate it
last measured (the simulator may run slower than real time on a loaded machine) while none
do, and never goes back: ahead of the world when samples return, it runs at half that rate
until the world catches up.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

RATE_MIN, RATE_MAX = 0.05, 2.0  # world seconds per wall second that a measurement may give


@dataclass(frozen=True)
class ClockReading:
    """The host's time [s] and whether it follows the world (False: running on by itself)."""

    time: float
    following: bool


class HostClock:
    """World time samples in, a monotonic host time out (see the module doc).

    ``window``: seconds of wall time the rate is measured over; ``stale``: a host clock with
    no world sample for this long [s] is running on by itself.
    """

    def __init__(self, window: float = 2.0, stale: float = 0.1) -> None:
        self.window = window
        self.stale = stale
        self._samples: deque[tuple[float, float]] = deque()  # (wall, world)
        self._anchor: tuple[float, float] | None = None  # (wall, host time) of the last update
        self._measured = 1.0  # the world's rate
        self._slew = 1.0  # 0.5 while ahead of the world
        self._last_out = -float('inf')

    @property
    def rate(self) -> float:
        """The rate the host clock runs at now (host s per wall s)."""
        return self._measured * self._slew

    def _extrapolate(self, wall: float) -> float:
        assert self._anchor is not None
        wall0, host0 = self._anchor
        return host0 + self.rate * max(0.0, wall - wall0)

    def on_world(self, world: float, wall: float) -> None:
        """A sample of the world's time [s], received at monotonic ``wall`` [s]."""
        if self._samples and wall - self._samples[-1][0] > self.stale:
            self._samples.clear()  # a gap: measure the rate afresh
        if self._samples and world < self._samples[-1][1]:
            self._samples.clear()  # the world restarted
        self._samples.append((wall, world))
        while len(self._samples) > 2 and wall - self._samples[0][0] > self.window:
            self._samples.popleft()
        (w0, t0), (w1, t1) = self._samples[0], self._samples[-1]
        host = world if self._anchor is None else max(world, self._extrapolate(wall))
        if w1 - w0 >= 0.25:
            self._measured = min(RATE_MAX, max(RATE_MIN, (t1 - t0) / (w1 - w0)))
        self._slew = 0.5 if host > world else 1.0  # ahead: the world catches up
        self._anchor = (wall, host)

    def now(self, wall: float) -> ClockReading | None:
        """The host's time at monotonic ``wall`` (None before the first world sample)."""
        if self._anchor is None:
            return None
        time = max(self._last_out, self._extrapolate(wall))
        self._last_out = time
        following = bool(self._samples) and wall - self._samples[-1][0] <= self.stale
        return ClockReading(time, following)
