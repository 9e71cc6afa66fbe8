"""The simulator's timing, without ROS: the command queue and the lockstep scheduler.

`CommandQueue` holds the motor commands received for the coming steps (thread-safe, bounded:
beyond ``depth`` the oldest is dropped and counted as overflowed; a command stamped more than
``max_age`` seconds before the step about to run is dropped and counted as stale, so that a
flood never makes the robot execute old commands).

`Lockstep` is the lockstep mode (the simulator is the clock): before each step it publishes
the camera frame when one is due and waits for the tracker's status for that frame, then
publishes the clock and waits for the step's command, each wait at most ``consumer_timeout``
seconds, after which the motors hold and the miss is counted. It talks to the ROS side only
through the callables of `LockstepIO`, so the node stays thin and this loop is testable alone.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
import threading
import time
from typing import Any, Generic, TypeVar

from glory_sim.sim_core import SimConfig, SimCore

Cmd = TypeVar('Cmd')


@dataclass
class QueueCounters:
    """What the queue did with the commands it was given."""

    received: int = 0
    overflowed: int = 0
    stale: int = 0


class CommandQueue(Generic[Cmd]):
    """Bounded FIFO of (command, stamp [s]) for the coming steps; stale ones are dropped."""

    def __init__(self, depth: int, max_age_s: float) -> None:
        if depth < 1 or not max_age_s > 0.0:
            raise ValueError(f'CommandQueue: depth {depth} >= 1 and max_age {max_age_s} > 0 s')
        self.depth = depth
        self.max_age_s = max_age_s
        self.counters = QueueCounters()
        self._items: deque[tuple[Cmd, float]] = deque()
        self._lock = threading.Lock()
        self._event = threading.Event()

    def __len__(self) -> int:
        with self._lock:
            return len(self._items)

    def push(self, cmd: Cmd, stamp_s: float) -> bool:
        """Queue a command stamped ``stamp_s`` (0 = unstamped, never stale); False on overflow."""
        with self._lock:
            self.counters.received += 1
            overflow = len(self._items) >= self.depth
            if overflow:
                self._items.popleft()
                self.counters.overflowed += 1
            self._items.append((cmd, stamp_s))
        self._event.set()
        return not overflow

    def pop(self, now_s: float) -> Cmd | None:
        """The oldest command still current at simulated time ``now_s``, or None."""
        with self._lock:
            return self._pop_locked(now_s)

    def _pop_locked(self, now_s: float) -> Cmd | None:
        while self._items:
            cmd, stamp = self._items.popleft()
            if stamp > 0.0 and stamp < now_s - self.max_age_s - 1e-9:
                self.counters.stale += 1
                continue
            return cmd
        return None

    def wait_pop(self, now_s: float, timeout_s: float, stop: threading.Event) -> Cmd | None:
        """Like `pop`, waiting up to ``timeout_s`` for a command; None on timeout or stop."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self._lock:
                cmd = self._pop_locked(now_s)
                if cmd is not None:
                    return cmd
                self._event.clear()
            if stop.is_set():
                return None
            remaining = deadline - time.monotonic()
            if remaining <= 0.0 or not self._event.wait(remaining):
                return None

    def wake(self) -> None:
        """Release a waiter (at shutdown)."""
        self._event.set()


class TrackerGate:
    """The newest tracker status stamp [s] and a wait for the one of a given frame."""

    def __init__(self) -> None:
        self.stamp_s = -1.0
        self._event = threading.Event()

    def seen(self, stamp_s: float) -> None:
        self.stamp_s = max(self.stamp_s, stamp_s)
        self._event.set()

    def wait_for(self, frame_t: float, timeout_s: float, stop: threading.Event) -> bool:
        """True once a status for the frame at ``frame_t`` arrived; False on timeout/stop."""
        deadline = time.monotonic() + timeout_s
        while self.stamp_s < frame_t - 1e-6:
            self._event.clear()
            if self.stamp_s >= frame_t - 1e-6:
                return True
            if stop.is_set():
                return False
            remaining = deadline - time.monotonic()
            if remaining <= 0.0 or not self._event.wait(remaining):
                return False
        return True

    def wake(self) -> None:
        self._event.set()


@dataclass
class LockstepIO:
    """The ROS side of the lockstep loop (all callables; counts are matched endpoints)."""

    image_subscribers: Callable[[], int]
    tracker_publishers: Callable[[], int]
    command_publishers: Callable[[], int]
    publish_frame: Callable[[], float | None]  # publish the due frame; its stamp [s]
    publish_clock: Callable[[], None]
    advance: Callable[[Any], None]  # apply the command (or None: hold) and step
    warn: Callable[[str], None]
    info: Callable[[str], None]


@dataclass
class LockstepCounters:
    command_timeouts: int = 0
    tracker_timeouts: int = 0


class Lockstep:
    """The lockstep loop: run it in a thread; `stop()` ends it at the next wait."""

    def __init__(
        self, config: SimConfig, core: SimCore, queue: CommandQueue, io: LockstepIO
    ) -> None:
        self.config = config
        self.core = core
        self.queue = queue
        self.tracker = TrackerGate()
        self.io = io
        self.counters = LockstepCounters()
        self.stopping = threading.Event()
        self._last_tracker_warning = -1e9

    def stop(self) -> None:
        self.stopping.set()
        self.queue.wake()
        self.tracker.wake()

    def finished(self) -> bool:
        d = self.config.duration
        return d > 0.0 and self.core.t >= d - 1e-9

    def run(self, running: Callable[[], bool]) -> None:
        """Step until stopped, ``running()`` is False or the duration is reached."""
        # Give readers a moment to match before the first frame and wait for the consumers
        # this graph expects, so that no step runs before they listen.
        if self.stopping.wait(self.config.startup_delay):
            return
        self.wait_consumers()
        while not self.stopping.is_set() and running():
            if self.finished():
                break
            t = self.core.t
            if self.core.frame_due():
                stamp = self.io.publish_frame()  # capture + camera_latency (<= t)
                if self.io.image_subscribers() > 0:
                    self.wait_tracker(t if stamp is None else stamp)
            self.io.publish_clock()
            self.io.advance(self.wait_command())

    def consumers_ready(self) -> bool:
        c = self.config
        ready = True
        if c.expect_tracker:
            ready &= self.io.image_subscribers() > 0 and self.io.tracker_publishers() > 0
        if c.expect_planner:
            ready &= self.io.command_publishers() > 0
        return ready

    def wait_consumers(self) -> None:
        c = self.config
        deadline = time.monotonic() + c.startup_timeout
        while not self.consumers_ready() and not self.stopping.is_set():
            if time.monotonic() > deadline:
                self.io.warn(
                    f'expected consumers not matched after {c.startup_timeout} s '
                    f'(tracker: {c.expect_tracker}, planner: {c.expect_planner}); stepping anyway'
                )
                return
            self.stopping.wait(0.05)
        # Matching is symmetric only eventually: give the readers a moment more.
        self.stopping.wait(c.startup_delay)
        if c.expect_tracker or c.expect_planner:
            self.io.info('expected consumers matched; stepping')

    def wait_tracker(self, t: float) -> None:
        if not self.config.expect_tracker and self.io.tracker_publishers() == 0:
            return
        if self.tracker.wait_for(t, self.config.consumer_timeout, self.stopping):
            return
        if self.stopping.is_set():
            return
        self.counters.tracker_timeouts += 1
        now = time.monotonic()
        if now - self._last_tracker_warning > 5.0:
            self._last_tracker_warning = now
            self.io.warn(
                f'no tracker status for the frame at t = {t:.3f} s within '
                f'{self.config.consumer_timeout} s; stepping on '
                f'({self.counters.tracker_timeouts} so far)'
            )

    def wait_command(self) -> Any:
        t = self.core.t
        if not self.config.expect_planner and self.io.command_publishers() == 0:
            return self.queue.pop(t)
        cmd = self.queue.wait_pop(t, self.config.consumer_timeout, self.stopping)
        if cmd is None and not self.stopping.is_set():
            self.counters.command_timeouts += 1
        return cmd
