"""Cooperative slices: a long computation as a generator that yields between its slices.

The stop sequence (about 20 ms of CPU per refresh) is such a generator
(`StopSequencer.compute_sliced`). `finish` runs one to its end at once (the in-process
mission, the benches); `SliceRunner` runs it one slice per call in the caller's own thread:
the planner node calls `SliceRunner.tick` right after each step's command, which runs slices
while they fit in 40 % of the step period, so a refresh spreads over a few step periods and
never delays a command by more than about one slice (a few ms), with no second thread
holding the GIL against the step timer and no second process. A tick that came late (the
node starved of CPU) runs no slice, the commands first, unless the oldest computation has run
longer than ``OVERDUE``: then it runs one. So a refresh of k slices ends within about
``OVERDUE`` + k ticks however starved the node is (the robot judges a stop sequence by its
age: one that starved for seconds was refused there, and the robot held instead of braking;
issue 24, the two-host cut on a loaded machine, 1.0-4.2 s per refresh before this rule).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Generator
from concurrent.futures import Future
import time
from typing import Any, TypeVar

T = TypeVar('T')
Sliced = Generator[None, None, T]
BUDGET = 0.4  # of a tick's period the slices of one tick may take (a 10 ms tick: 4 ms)
OVERDUE = 0.2  # s: a computation running longer gets one slice even on a late tick


def finish(gen: Sliced[T]) -> T:
    """Run the sliced computation ``gen`` to its end; its result."""
    while True:
        try:
            next(gen)
        except StopIteration as stop:
            return stop.value


class SliceRunner:
    """Runs submitted sliced computations in order, one slice per `step` (the caller's
    thread). ``submit(fn, *args)`` takes a generator function and returns a
    concurrent.futures ``Future`` set when it ends (its done-callbacks run in `step`).
    ``last_slice_s`` / ``max_slice_s``: the wall time of the last / longest slice, s."""

    def __init__(self, clock: Callable[[], float] = time.perf_counter) -> None:
        self.clock = clock
        self._jobs: deque[tuple[Sliced[Any], Future]] = deque()
        self._started = 0.0  # when the oldest job was submitted or became the oldest
        self.closed = False
        self.last_slice_s = 0.0
        self.max_slice_s = 0.0
        self.skipped = 0  # ticks without a slice: the caller was behind
        self.overdue_slices = 0  # slices on late ticks: the computation was overdue
        self._last_tick = -1e9

    @property
    def busy(self) -> bool:
        return bool(self._jobs)

    def submit(self, fn: Callable[..., Sliced[Any]], *args: Any) -> Future:
        if self.closed:
            raise RuntimeError('the slice runner is shut down')
        fut: Future = Future()  # pending until it ends (so that shutdown can cancel it)
        if not self._jobs:
            self._started = self.clock()
        self._jobs.append((fn(*args), fut))
        return fut

    def tick(self, period: float, budget: float = BUDGET, overdue: float = OVERDUE) -> None:
        """The caller's periodic tick (every ``period`` s): slices while they fit in
        ``budget`` of the period (at least one). A tick that came more than 1.5 periods after
        the previous one (the caller is behind: its own work first) runs none, unless the
        oldest computation has run ``overdue`` s or more: then one."""
        now = self.clock()
        late = now - self._last_tick > 1.5 * period
        self._last_tick = now
        if late:
            if self._jobs and now - self._started >= overdue:
                self.overdue_slices += 1
                self.step()
            else:
                self.skipped += bool(self._jobs)
            return
        self.step()
        while self._jobs and self.clock() - now + self.last_slice_s < budget * period:
            self.step()

    def step(self) -> None:
        """One slice of the oldest computation (nothing if none)."""
        if not self._jobs:
            return
        gen, fut = self._jobs[0]
        t0 = self.clock()
        try:
            next(gen)
            done = False
        except StopIteration as stop:
            self._next_job()
            done, result, error = True, stop.value, None
        except Exception as exc:  # the computation failed: its future says so
            self._next_job()
            done, result, error = True, None, exc
        self.last_slice_s = self.clock() - t0
        self.max_slice_s = max(self.max_slice_s, self.last_slice_s)
        if done:
            if error is not None:
                fut.set_exception(error)
            else:
                fut.set_result(result)

    def counts(self) -> dict[str, int]:
        """For /diagnostics: ticks that ran no slice (late) and slices on late ticks."""
        return {'slices_late': self.skipped, 'slices_overdue': self.overdue_slices}

    def _next_job(self) -> None:
        self._jobs.popleft()
        self._started = self.clock()

    def shutdown(self) -> None:
        """Drop what is pending (its futures are cancelled); refuse new work."""
        self.closed = True
        while self._jobs:
            gen, fut = self._jobs.popleft()
            gen.close()
            fut.cancel()
