"""The stop-sequence renewal schedule: when a sequence is computed, with what predicted
delay, and when it reaches the robot (no ROS). The node and the in-process mission use it.

Every ``stop_sequence_period`` a tick (the node's timer; `DelayedStopWorker.tick` in the
mission) takes the planner's snapshot and hands it, with the predicted delay, to the
worker, unless the previous computation is still running: then the tick is skipped (the
node re-sends its last sequence, ``renew``), so a computation of ``compute_s`` renews every
`renewal_periods` periods. The sequence is predicted for a loss half a renewal after it is
on the robot (`cruise_for`). The delay is the worker's smoothed wall time (the node's
worker thread) or a fixed one (the mission's stand-in, `DelayedStopWorker`, in which every
computation takes that long, a clear included).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
import math

from .stop_sequence import StopPlan, StopSequenceConfig
from .stop_state import StopState


def renewal_periods(config: StopSequenceConfig, compute_s: float) -> int:
    """Periods between two renewals when a computation takes ``compute_s`` (s): the node's
    timer skips its ticks while the worker is busy."""
    return max(1, math.ceil(compute_s / config.stop_sequence_period - 1e-9))


def cruise_for(config: StopSequenceConfig, compute_s: float) -> float:
    """How long (s) after its snapshot the loss is expected, for a sequence on the robot
    ``compute_s`` after it (the computation, at most 1 s counted): half a renewal later."""
    wall = min(max(compute_s, 0.0), 1.0)
    return wall + config.stop_cruise_time * renewal_periods(config, wall)


@dataclass(frozen=True)
class StopJob:
    """One computation to make: the snapshot (None: nothing to stop, clear the robot's
    sequence), the time (s) the planner is assumed to live on after it, and when it was
    taken (s, the caller's clock)."""

    state: StopState | None
    cruise_s: float
    t: float


class StopSchedule:
    """When to compute (module docstring). ``snapshot``: the planner's `stop_state`;
    ``submit``: starts a job (the worker calls `done` when it ends); ``renew``: called on a
    skipped tick; ``fixed_delay``: the delay to predict (s) instead of the smoothed wall
    time of the computations."""

    def __init__(
        self,
        config: StopSequenceConfig,
        snapshot: Callable[[], StopState | None],
        submit: Callable[[StopJob], None],
        renew: Callable[[], None] | None = None,
        fixed_delay: float | None = None,
    ) -> None:
        self.cfg = config
        self.snapshot = snapshot
        self.submit = submit
        self.renew = renew
        self.fixed_delay = fixed_delay
        self.wall = 0.0  # smoothed wall time of one computation, s
        self.busy = False  # a job is running
        self.skipped_busy = 0

    @property
    def delay(self) -> float:
        """The predicted time (s) from a snapshot to its sequence on the robot."""
        return self.wall if self.fixed_delay is None else self.fixed_delay

    def tick(self, now: float) -> None:
        """One renewal tick at ``now`` (s): submit a job, or skip while one runs."""
        if self.busy:
            self.skipped_busy += 1
            if self.renew is not None:
                self.renew()
            return
        self.busy = True
        self.submit(StopJob(self.snapshot(), cruise_for(self.cfg, self.delay), now))

    def done(self, plan: StopPlan | None, wall: float) -> None:
        """The running job ended (``plan`` None: refused or nothing to stop) after ``wall``
        s; a computed sequence updates the smoothed wall time."""
        self.busy = False
        if plan is not None:
            self.wall = 0.7 * self.wall + 0.3 * wall


class DelayedStopWorker:
    """The in-process stand-in for the node's timer and worker thread: ticks the schedule
    every period from t = 0, computes each job at once (``compute``) and delivers its
    sequence ``delay`` s later (``deliver(plan, t, t_snapshot)``: the robot judges its age
    from the snapshot), in order. ``computed`` lists (snapshot time s, plan) of every job."""

    def __init__(
        self,
        config: StopSequenceConfig,
        snapshot: Callable[[], StopState | None],
        compute: Callable[[StopState, float], StopPlan | None],
        deliver: Callable[[StopPlan | None, float, float], None],
        delay: float,
    ) -> None:
        self.compute = compute
        self.deliver = deliver
        self.delay = delay
        self.period = config.stop_sequence_period
        self.schedule = StopSchedule(config, snapshot, self._submit, fixed_delay=delay)
        # (arrival s, plan, snapshot s)
        self.pending: deque[tuple[float, StopPlan | None, float]] = deque()
        self.computed: list[tuple[float, StopPlan | None]] = []
        self.next_tick = 0.0

    def _submit(self, job: StopJob) -> None:
        plan = self.compute(job.state, job.cruise_s) if job.state is not None else None
        self.pending.append((job.t + self.delay, plan, job.t))
        self.computed.append((job.t, plan))

    def _arrivals(self, t: float) -> None:
        while self.pending and self.pending[0][0] <= t + 1e-9:
            _, plan, t_snapshot = self.pending.popleft()
            self.schedule.done(plan, self.delay)
            self.deliver(plan, t, t_snapshot)

    def tick(self, t: float) -> None:
        """Step time ``t`` (s): deliver what arrived, tick the schedule when a period is up,
        deliver again (a job of no delay arrives at once)."""
        self._arrivals(t)
        if t >= self.next_tick - 1e-9:
            self.schedule.tick(t)
            self.next_tick = t + self.period
        self._arrivals(t)
