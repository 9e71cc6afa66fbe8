"""The microcontroller's stop-sequence rule for a simulated robot without a radio (pure).

When the simulator is the robot (the ``sim`` profiles: no radio bridge, no microcontroller
emulator) it does what the microcontroller does on its watchdog (docs/radio_protocol.md
section 7; glory_radio's McuV2 is the radio's implementation, which glory_sim must not
import: glory_radio stands alone):

- the newest stop sequence received is stored with the time it was computed (its message's
  stamp: the planner's snapshot it was computed from; issue 24: its age is judged from when
  it was computed, not when it arrived, as the microcontroller judges a stop frame by the
  time the frame carries); an empty one clears it; a stamp after its arrival (another
  clock: the planner not on the simulator's /clock) is refused, the previous one kept;
- when no command came for ``watchdog_timeout`` after commands, the stored sequence runs, one
  status per step, **if** it was computed at most ``stop_max_age`` + ``watchdog_timeout``
  before; it is cleared when it starts (it runs once); then the motors hold;
- a command arriving while it runs takes over at once (the rest is dropped).

The reversal rule and the travel limits are the model's own (a refused status holds), as the
microcontroller's reversal rule. Times are the simulated time in seconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

Status = tuple[int, int, int, int]
STAMP_LEAD = 0.05  # s a stamp may lead the arrival (the clocks' granularity), no more


@dataclass
class OnboardStopCounters:
    received: int = 0  # stop sequences stored (non-empty)
    cleared: int = 0  # empty ones received
    runs: int = 0  # sequences started on a command timeout
    steps: int = 0  # statuses of a sequence executed
    stale: int = 0  # timeouts with a stored sequence too old to run
    holds: int = 0  # timeouts with nothing to run (plain hold)
    interrupted: int = 0  # sequences cut short by new commands
    future: int = 0  # refused: stamped after their arrival (another clock)

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class OnboardStop:
    """Stores the newest stop sequence and runs it once on the command timeout."""

    def __init__(self, watchdog_timeout: float, stop_max_age: float) -> None:
        if not watchdog_timeout > 0.0 or not stop_max_age > 0.0:
            raise ValueError(
                f'onboard stop: watchdog_timeout {watchdog_timeout!r} s and stop_max_age '
                f'{stop_max_age!r} s must be > 0'
            )
        self.watchdog_timeout = float(watchdog_timeout)
        self.stop_max_age = float(stop_max_age)
        self.counters = OnboardStopCounters()
        self._stored: tuple[Status, ...] = ()
        self._stored_t = 0.0
        self._running: tuple[Status, ...] = ()
        self._cursor = 0
        self._last_command: float | None = None  # None: no command since the last timeout

    @property
    def running(self) -> bool:
        """A stop sequence is being executed."""
        return self._cursor < len(self._running)

    @property
    def stored_steps(self) -> int:
        return len(self._stored)

    def store(self, direction: Sequence[int], now: float, computed: float | None = None) -> str:
        """A StopSequence message's flattened statuses (4 per step) received at ``now``,
        computed at ``computed`` (its stamp, s; None: at ``now``); '' if stored (or cleared,
        when empty), else why it was refused (nothing changes)."""
        d = [int(v) for v in direction]
        if len(d) % 4 or any(v not in (-1, 0, 1) for v in d):
            return f'stop sequence of {len(d)} values: need 4 per step, each -1, 0 or 1'
        t = float(now) if computed is None else float(computed)
        if t > now + STAMP_LEAD:
            self.counters.future += 1
            return (
                f'stop sequence stamped {t:.3f} s, {t - now:.3f} s after its arrival at '
                f'{now:.3f} s: another clock (is the planner on use_sim_time?)'
            )
        self._stored = tuple(tuple(d[i : i + 4]) for i in range(0, len(d), 4))  # type: ignore[misc]
        self._stored_t = t
        if self._stored:
            self.counters.received += 1
        else:
            self.counters.cleared += 1
        return ''

    def on_command(self, now: float) -> None:
        """A motor command is executed at ``now``: it takes over a running sequence."""
        if self.running:
            self.counters.interrupted += 1
            self._running, self._cursor = (), 0
        self._last_command = float(now)

    def next_status(self, now: float) -> Status | None:
        """For a step at ``now`` without a command: the stop sequence's next status, or None
        (the motors hold)."""
        if (
            not self.running
            and self._last_command is not None
            and now - self._last_command > self.watchdog_timeout + 1e-9
        ):
            self._last_command = None  # one trigger per silence
            if self._stored and now - self._stored_t <= self.stop_max_age + (
                self.watchdog_timeout + 1e-9
            ):
                self._running, self._cursor = self._stored, 0
                self.counters.runs += 1
            elif self._stored:
                self.counters.stale += 1
            else:
                self.counters.holds += 1
            self._stored = ()  # runs once
        if not self.running:
            return None
        s = self._running[self._cursor]
        self._cursor += 1
        self.counters.steps += 1
        return s
