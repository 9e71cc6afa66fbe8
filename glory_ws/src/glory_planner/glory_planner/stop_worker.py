"""The node's stop sequences: the renewal schedule driven by a sliced computation (no ROS).

`StopSequenceWorker` is what the planner node does on its stop-sequence timer, with its I/O
injected: ``submit(fn, *args)`` starts a computation (``fn`` is the sliced
`StopSequencer.compute_sliced`; the node's `slices.SliceRunner` runs one slice after each
step's command; a concurrent.futures-like future back), ``out.publish(plan, wall_s, t_s)``
sends the sequence (None: an empty one, the robot then holds on a loss) stamped with the
time of the snapshot it was computed from (the robot judges its age by it),
``out.renew()`` re-sends the last one on a tick skipped while the worker is busy (so the
bridge's stop_timeout does not clear the robot's copy), ``clock()`` the wall clock (s). A
computation is predicted for the smoothed wall time the previous ones took
(stop_schedule.py). A snapshot of nothing to stop is published as a clear at once; a
failed computation publishes nothing.

In the node's own thread, in slices, not in a process (issue 24): on glory_sim's compiled
integrator a refresh costs about 20 ms of CPU (docs/planner.md, "Stop sequence"), spread
over a few step periods in slices of a few ms, so no command waits more than a slice. A
worker process took 0.4-1.2 s wall per refresh on a loaded machine (a second interpreter
at nice 10), so the sequence on the robot was old; a worker thread held the GIL against
the step timer (bench/bench_stop_jitter.py: ticks missed at load 20).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
import time
from typing import Any, Protocol

from .planner import Planner
from .stop_schedule import StopJob, StopSchedule
from .stop_sequence import StopPlan


@dataclass
class StopStats:
    """Counters of the node's stop sequences (its /diagnostics)."""

    published: int = 0
    cleared: int = 0
    refused: int = 0
    skipped_busy: int = 0
    steps: int = 0  # of the last published sequence
    compute_ms: float = 0.0  # wall time of the last published sequence
    cpu_ms: float = 0.0  # CPU time (its thread's) of the last published sequence

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class StopOutput(Protocol):
    """Where the sequences go (the node's glory/stop_sequence publisher)."""

    def publish(self, plan: StopPlan | None, wall: float, t: float) -> None: ...

    def renew(self) -> None: ...


class StopSequenceWorker:
    """The planner node's stop sequences (module docstring): the planner's snapshot
    (`Planner.stop_state`) computed by its sequencer (`StopSequencer.compute_sliced`, run
    by ``submit``); ``warn`` / ``error``: the node's log. The sequencer's compiled
    integrator is made ready here (`StopSequencer.warm`; from numba's cache 0.1-0.2 s of
    CPU, ``warm_cpu_s``), so that no computation compiles on the control path."""

    def __init__(
        self,
        planner: Planner,
        submit: Callable[..., Any],
        out: StopOutput,
        clock: Callable[[], float],
        warn: Callable[[str], None],
        error: Callable[[str], None],
    ) -> None:
        self.planner = planner  # its sequencer is rebuilt when a goal takes new settings
        c0 = time.process_time()
        planner.stop_sequencer.warm()
        self.warm_cpu_s = time.process_time() - c0
        self.submit, self.out = submit, out
        self.clock, self.warn, self.error = clock, warn, error
        self.stats = StopStats()
        cfg = planner.cfg.stop_sequence
        self.schedule = StopSchedule(cfg, planner.stop_state, self._start, renew=self._skipped)

    def tick(self, now: float) -> None:
        """The node's stop-sequence timer."""
        self.schedule.tick(now)

    def _skipped(self) -> None:
        self.stats.skipped_busy += 1
        self.out.renew()

    def _start(self, job: StopJob) -> None:
        if job.state is None:  # nothing to stop (no estimate yet, at rest without a goal)
            self.schedule.done(None, 0.0)
            self.sent(None, 0.0, job.t)
            return
        t0 = self.clock()
        try:
            fut = self.submit(self.planner.stop_sequencer.compute_sliced, job.state, job.cruise_s)
        except RuntimeError:  # shutting down
            self.schedule.done(None, 0.0)
            return
        fut.add_done_callback(lambda f, t0=t0, t=job.t: self._finished(f, t0, t))

    def _finished(self, fut: Any, t0: float, t: float) -> None:
        if fut.cancelled():
            return
        try:
            plan = fut.result()
        except Exception as exc:  # never publish from a failed computation
            self.stats.refused += 1
            self.schedule.done(None, 0.0)
            self.error(f'stop sequence not computed: {exc!r}')
            return
        wall = self.clock() - t0
        self.schedule.done(plan, wall)
        if plan is None:
            self.stats.refused += 1
            self.warn(
                'stop sequence refused: the estimate is not finite (NaN) or no candidate fits '
                'the limits; the robot is told to hold instead'
            )
        self.sent(plan, wall, t)

    def sent(self, plan: StopPlan | None, wall: float, t: float) -> None:
        """Publish ``plan`` (computed in ``wall`` s from the snapshot taken at ``t`` s, the
        node's clock) and count it."""
        self.out.publish(plan, wall, t)
        self.stats.published += plan is not None
        self.stats.cleared += plan is None
        self.stats.steps = plan.n_steps if plan is not None else 0
        self.stats.compute_ms = round(wall * 1e3, 1)
        self.stats.cpu_ms = round(plan.cpu_s * 1e3, 1) if plan is not None else 0.0
