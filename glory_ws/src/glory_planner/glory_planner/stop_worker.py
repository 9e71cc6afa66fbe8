"""The node's stop sequences: the renewal schedule driven by a worker process (no ROS).

`StopSequenceWorker` is what the planner node does on its stop-sequence timer, with its I/O
injected: ``submit(fn, *args)`` starts a computation (the node's low-priority worker process;
a concurrent.futures-like future back), ``out.publish(plan, wall_s)`` sends the sequence
(None: an empty one, the robot then holds on a loss), ``out.renew()`` re-sends the last one
on a tick skipped while the worker is busy (so the bridge's stop_timeout does not clear the
robot's copy), ``clock()`` the wall clock (s). A computation is predicted for the smoothed
wall time the previous ones took (stop_schedule.py). A snapshot of nothing to stop is
published as a clear at once; a failed computation publishes nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
import multiprocessing
import os
import signal
import threading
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
    compute_ms: float = 0.0  # of the last published sequence

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class StopOutput(Protocol):
    """Where the sequences go (the node's glory/stop_sequence publisher)."""

    def publish(self, plan: StopPlan | None, wall: float) -> None: ...

    def renew(self) -> None: ...


class StopSequenceWorker:
    """The planner node's stop sequences (module docstring): the planner's snapshot
    (`Planner.stop_state`) computed by its sequencer (`StopSequencer.compute`, picklable: it
    runs in the worker); ``warn`` / ``error``: the node's log."""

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
        self.submit, self.out = submit, out
        self.clock, self.warn, self.error = clock, warn, error
        self.stats = StopStats()
        cfg = planner.cfg.stop_sequence
        self.schedule = StopSchedule(cfg, planner.stop_state, self._start, renew=self._skipped)

    def tick(self, now: float) -> None:
        """The node's stop-sequence timer."""
        self.schedule.tick(now)

    def wait_for(self, pool: Any) -> None:
        """Busy until ``pool`` has started its worker (its imports done before the first goal).

        The worker process is started with SIGINT ignored (kept through exec), so a Ctrl-C to
        the graph while it still imports ends it without a KeyboardInterrupt traceback."""
        self.schedule.busy = True
        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            future = pool.submit(_ready)  # starts the process
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)
        future.add_done_callback(lambda _f: self.schedule.done(None, 0.0))

    def _skipped(self) -> None:
        self.stats.skipped_busy += 1
        self.out.renew()

    def _start(self, job: StopJob) -> None:
        if job.state is None:  # nothing to stop (no estimate yet, at rest without a goal)
            self.schedule.done(None, 0.0)
            self.sent(None, 0.0)
            return
        t0 = self.clock()
        try:
            fut = self.submit(self.planner.stop_sequencer.compute, job.state, job.cruise_s)
        except RuntimeError:  # shutting down
            self.schedule.done(None, 0.0)
            return
        fut.add_done_callback(lambda f, t0=t0: self._finished(f, t0))

    def _finished(self, fut: Any, t0: float) -> None:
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
        self.sent(plan, wall)

    def sent(self, plan: StopPlan | None, wall: float) -> None:
        """Publish ``plan`` (computed in ``wall`` s) and count it."""
        self.out.publish(plan, wall)
        self.stats.published += plan is not None
        self.stats.cleared += plan is None
        self.stats.steps = plan.n_steps if plan is not None else 0
        self.stats.compute_ms = round(wall * 1e3, 1)


def worker_pool() -> ProcessPoolExecutor:
    """The node's stop-sequence worker: one spawned process at low priority (`_low_priority`)."""
    return ProcessPoolExecutor(
        max_workers=1, mp_context=multiprocessing.get_context('spawn'), initializer=_low_priority
    )


def _low_priority() -> None:
    """The stop-sequence worker process yields the CPU to the nodes (nice 10) and leaves
    SIGINT to the node (which shuts it down; it also ends when the node's pipe closes)."""
    os.nice(10)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _ready() -> bool:
    """Nothing: started at once so that the worker's imports are done before the first goal."""
    return True
