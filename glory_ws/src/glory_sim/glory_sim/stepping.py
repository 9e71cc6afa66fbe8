"""One simulator step with its command, and what the simulator reports, without ROS.

`SimStepper.advance(cmd)` is the step both timing modes run (the real-time timer and the
lockstep loop of `glory_sim.lockstep`): apply the step's motor command (a refused one is
counted and logged, never applied), or with none and an onboard stop rule (the robot without
a microcontroller, issue 13) the stop sequence's next status; then step the core and publish
through the callables of `StepIO`. `SimStepper.diagnostics()` is the simulator's status for
/diagnostics. The node (`glory_sim.sim_node`) only wires topics and timers to it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import time
from typing import Any, Protocol

from glory_sim.lockstep import CommandQueue
from glory_sim.onboard_stop import OnboardStop
from glory_sim.sim_core import SimConfig, SimCore

LOG_PERIOD_S = 1.0  # at most one refusal and one drop warning per second (wall clock)


class MotorCommandLike(Protocol):
    """What the stepper reads of a motor command (glory_msgs/MotorCommand)."""

    seq: int
    direction: Any


@dataclass(frozen=True)
class StepIO:
    """The ROS side of a step (all callables)."""

    publish_frame: Callable[[], float | None]  # the due camera frame; its stamp [s]
    publish_clock: Callable[[], None]
    publish_state: Callable[[], None]  # odometry and weights
    warn: Callable[[str], None]


@dataclass(frozen=True)
class SimDiagnostics:
    """The simulator's status: ``problems`` empty when all is well (then OK, else WARN)."""

    problems: tuple[str, ...]
    values: dict[str, object]

    @property
    def summary(self) -> str:
        return ', '.join(self.problems) or 'running'


class SimStepper:
    """The step of both timing modes (see the module docstring); counts what it refused."""

    def __init__(
        self,
        config: SimConfig,
        core: SimCore,
        queue: CommandQueue,
        onboard: OnboardStop | None,
        io: StepIO,
        finished: Callable[[], bool],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.config, self.core, self.queue = config, core, queue
        self.onboard, self.io = onboard, io
        self.finished = finished
        self.clock = clock
        self.refused = 0
        self.last_refusal = ''
        self._last_refusal_log = -float('inf')
        self._last_drop_log = -float('inf')
        self._dropped_logged = 0

    def advance(self, cmd: MotorCommandLike | None, clock_published: bool = False) -> None:
        """One step with ``cmd`` (None: hold, or the onboard stop sequence); in real time the
        due frame first; the clock after the step unless the lockstep loop published it."""
        if self.finished():
            return
        if not self.config.lockstep and self.core.frame_due():
            self.io.publish_frame()
        if cmd is not None:
            if self.onboard is not None:
                self.onboard.on_command(self.core.t)
            result = self.core.apply(cmd.direction)
            if not result.applied:
                self._refuse(cmd, result.reason)
        elif self.onboard is not None:
            self._onboard_stop()
        self.core.step()
        if not clock_published:
            self.io.publish_clock()
        if self.core.state_due():
            self.io.publish_state()
        if self.queue.counters.stale > self._dropped_logged:
            self.log_drops()

    def _onboard_stop(self) -> None:
        runs = self.onboard.counters.runs
        status = self.onboard.next_status(self.core.t)
        if self.onboard.counters.runs > runs:
            self.io.warn(
                f'no motor command for {self.config.watchdog_timeout} s: running the stop '
                f'sequence ({self.onboard.counters.runs} run so far), then holding'
            )
        if status is not None:
            self.core.apply(status)

    def _refuse(self, cmd: MotorCommandLike, reason: str) -> None:
        self.refused += 1
        self.last_refusal = f'seq {cmd.seq}: {reason}'
        now = self.clock()
        if now - self._last_refusal_log > LOG_PERIOD_S:
            self._last_refusal_log = now
            self.io.warn(
                f'refused motor command seq {cmd.seq} {list(cmd.direction)}: {reason} '
                f'({self.refused} refused so far); motors hold'
            )

    def log_drops(self) -> None:
        """Warn (at most once a second) that commands overflowed the queue or went stale."""
        c = self.queue.counters
        now = self.clock()
        if now - self._last_drop_log < LOG_PERIOD_S:
            return
        self._last_drop_log = now
        self._dropped_logged = c.stale
        self.io.warn(
            f'motor commands dropped: {c.overflowed} overflowed the {self.queue.depth}-deep '
            f'queue, {c.stale} stale (stamped over {self.queue.max_age_s} s before their '
            'step); the publisher outruns the step rate'
        )

    def diagnostics(self, command_timeouts: int, tracker_timeouts: int) -> SimDiagnostics:
        """The status: refused, overflowed and stale commands are problems; the lockstep
        loop's timeouts and the onboard stop rule's counters are values."""
        q = self.queue.counters
        problems = []
        if self.refused:
            problems.append(f'{self.refused} commands refused')
        if q.overflowed:
            problems.append(f'{q.overflowed} commands overflowed the queue')
        if q.stale:
            problems.append(f'{q.stale} stale commands dropped')
        values: dict[str, object] = {
            'sim_time': f'{self.core.t:.3f}',
            'commands_received': q.received,
            'commands_refused': self.refused,
            'commands_overflowed': q.overflowed,
            'commands_stale': q.stale,
            'command_timeouts': command_timeouts,
            'tracker_timeouts': tracker_timeouts,
            'last_refusal': self.last_refusal,
        }
        if self.onboard is not None:
            values.update(
                {f'stop_sequence_{k}': v for k, v in self.onboard.counters.as_dict().items()}
            )
        return SimDiagnostics(tuple(problems), values)
