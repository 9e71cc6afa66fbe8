"""The simulator's timing, without ROS: the command queue and the lockstep scheduler.

`CommandQueue` holds the motor commands received for the coming steps (thread-safe, bounded:
beyond ``depth`` the oldest is dropped and counted as overflowed; a command stamped more than
``max_age`` seconds before the step about to run is dropped and counted as stale, so that a
flood never makes the robot execute old commands).

`Lockstep` is the lockstep mode (the simulator is the clock), of one robot (sim_node) or of
an arena (arena_sim_node: every robot one `LockstepMember`, its own queue and tracker gate):
before each step it publishes the camera frame when one is due and waits for the tracker's
status for that frame (every member's: the arena tracker publishes one per robot), then
publishes the clock and waits for the step's command of every member, each wait at most
``consumer_timeout`` seconds from its start (one deadline for all the members: a missing
robot costs one timeout, not one per robot), after which that robot's motors hold for the
step and the miss is counted for it. It talks to the ROS side only through the callables of
`LockstepIO`, so the nodes stay thin and this loop is testable alone.

The first step (t = 0) waits for no command: a planner on /clock ticks first one period
after time 0 (a wait would only cost a timeout per start). A member whose command timed out
is **absent**: it is not waited for again (its step takes whatever its queue holds, else its
motors hold, and the simulator runs its stop sequence as the robot's microcontroller would)
until a command of its arrives, then it is waited for again. Decided so because a planner
that is gone (killed: its DDS writer stays matched until its lease expires, tens of seconds)
would otherwise cost ``consumer_timeout`` of wall time per step and freeze the others, while
a planner that is only slow for longer than the timeout (far longer than any plan takes)
loses the steps of its absence and then rejoins. In lockstep the command of step t is the
one stamped t: one stamped before (by over dt / 2) belongs to a step gone by and is dropped as
stale (counted), so that a late answer never shifts the commands by a step. A tracker whose
status of a frame timed out is absent the same way (`TrackerGate`): the frames go on without
waiting for it until a status of it arrives, so a lost camera path costs one timeout and the
planners' camera-loss stop runs at the simulation's own pace.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
import threading
import time
from typing import Any, Generic, Protocol, TypeVar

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

    def pop(self, now_s: float, max_age_s: float | None = None) -> Cmd | None:
        """The oldest command still current at simulated time ``now_s`` (stamped at most
        ``max_age_s``, default the queue's, before it), or None."""
        with self._lock:
            return self._pop_locked(now_s, self.max_age_s if max_age_s is None else max_age_s)

    def _pop_locked(self, now_s: float, max_age_s: float) -> Cmd | None:
        while self._items:
            cmd, stamp = self._items.popleft()
            if stamp > 0.0 and stamp < now_s - max_age_s - 1e-9:
                self.counters.stale += 1
                continue
            return cmd
        return None

    def wait_pop(
        self,
        now_s: float,
        timeout_s: float,
        stop: threading.Event,
        max_age_s: float | None = None,
    ) -> Cmd | None:
        """Like `pop`, waiting up to ``timeout_s`` for a command; None on timeout or stop."""
        deadline = time.monotonic() + timeout_s
        age = self.max_age_s if max_age_s is None else max_age_s
        while True:
            with self._lock:
                cmd = self._pop_locked(now_s, age)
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
    """The newest tracker status stamp [s] and a wait for the one of a given frame.

    ``absent``: its wait for the frame at ``missed_s`` timed out and no status of that frame
    or a later one came since; frames are not waited for until one does (a killed or frozen
    tracker costs one timeout, not one per frame: the planners' camera-loss stop runs at the
    simulation's pace). A status of an older frame delivered late does not bring it back.
    """

    def __init__(self) -> None:
        self.stamp_s = -1.0
        self.absent = False
        self.missed_s = -1.0
        self._event = threading.Event()

    def back(self) -> bool:
        """An absent tracker answered the frame it missed, or a later one: waited for again."""
        if self.absent and self.stamp_s >= self.missed_s - 1e-6:
            self.absent = False
        return not self.absent

    def timed_out(self, frame_t: float) -> None:
        self.absent, self.missed_s = True, frame_t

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
    """The ROS side of the lockstep loop (all callables; counts are matched endpoints, of the
    member named by the argument: its tracker status writers, its command writers)."""

    image_subscribers: Callable[[], int]
    tracker_publishers: Callable[[str], int]
    command_publishers: Callable[[str], int]
    publish_frame: Callable[[], float | None]  # publish the due frame; its stamp [s]
    publish_clock: Callable[[], None]
    advance: Callable[[tuple[Any, ...]], None]  # every member's command (None: hold); step
    warn: Callable[[str], None]
    info: Callable[[str], None]


class SteppedWorld(Protocol):
    """What the loop reads of the simulation: its time [s] and whether a frame is due now
    (`SimCore`, `glory_sim.arena_sim.ArenaSim`; ``frame_due`` is called once per step)."""

    @property
    def t(self) -> float: ...

    def frame_due(self) -> bool: ...


class LockstepTiming(Protocol):
    """The options the loop reads (`SimConfig`, `glory_sim.arena_sim.ArenaSimConfig`), s."""

    dt: float
    consumer_timeout: float
    startup_delay: float
    startup_timeout: float
    expect_tracker: bool
    expect_planner: bool
    duration: float


@dataclass
class LockstepMember:
    """One robot the loop waits for: its command queue, the gate of its tracker status and
    its counters. ``absent``: its last wait for a command timed out and none came since
    (``seen`` = the queue's received count then); it is not waited for until one does."""

    name: str
    queue: CommandQueue
    tracker: TrackerGate = field(default_factory=TrackerGate)
    command_timeouts: int = 0
    absent: bool = False
    seen: int = 0

    def back(self) -> bool:
        """An absent member sent a command since its timeout: waited for again (True)."""
        if self.absent and self.queue.counters.received > self.seen:
            self.absent = False
        return not self.absent


@dataclass
class LockstepCounters:
    command_timeouts: int = 0  # every member's
    tracker_timeouts: int = 0  # waits for a frame's statuses that timed out (then: absent)


class Lockstep:
    """The lockstep loop of one robot or of an arena: run it in a thread; `stop()` ends it at
    the next wait. ``members``: the robots in the order `LockstepIO.advance` gets their
    commands (one, named '', for the one-robot simulator)."""

    def __init__(
        self,
        config: LockstepTiming,
        world: SteppedWorld,
        members: Sequence[LockstepMember],
        io: LockstepIO,
    ) -> None:
        if not members:
            raise ValueError('Lockstep: at least one member (robot)')
        self.config = config
        self.world = world
        self.members = tuple(members)
        self.io = io
        self.counters = LockstepCounters()
        self.stopping = threading.Event()
        self._last_tracker_warning = -1e9

    @property
    def queue(self) -> CommandQueue:
        """The first member's queue (the one-robot simulator's)."""
        return self.members[0].queue

    @property
    def tracker(self) -> TrackerGate:
        """The first member's tracker gate (the one-robot simulator's)."""
        return self.members[0].tracker

    def member(self, name: str) -> LockstepMember:
        return next(m for m in self.members if m.name == name)

    def stop(self) -> None:
        self.stopping.set()
        for m in self.members:
            m.queue.wake()
            m.tracker.wake()

    def finished(self) -> bool:
        d = self.config.duration
        return d > 0.0 and self.world.t >= d - 1e-9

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
            self.step()

    def step(self) -> None:
        """One step: the due frame and its tracker statuses, the clock, every command."""
        t = self.world.t
        if self.world.frame_due():
            stamp = self.io.publish_frame()  # capture + camera_latency (<= t)
            if self.io.image_subscribers() > 0:
                self.wait_tracker(t if stamp is None else stamp)
        self.io.publish_clock()
        self.io.advance(self.wait_commands())

    def consumers_ready(self) -> bool:
        c = self.config
        ready = True
        if c.expect_tracker:
            ready &= self.io.image_subscribers() > 0
            ready &= all(self.io.tracker_publishers(m.name) > 0 for m in self.members)
        if c.expect_planner:
            ready &= all(self.io.command_publishers(m.name) > 0 for m in self.members)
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
        """Wait for every member's tracker status of the frame at ``t`` (one deadline)."""
        c = self.config
        deadline = time.monotonic() + c.consumer_timeout
        late = []
        for m in self.members:
            if not c.expect_tracker and self.io.tracker_publishers(m.name) == 0:
                continue
            if not m.tracker.back():
                continue
            left = max(0.0, deadline - time.monotonic())
            if not m.tracker.wait_for(t, left, self.stopping):
                late.append(m)
        if not late or self.stopping.is_set():
            return
        for m in late:
            m.tracker.timed_out(t)
        self.counters.tracker_timeouts += 1
        now = time.monotonic()
        if now - self._last_tracker_warning > 5.0:
            self._last_tracker_warning = now
            names = ', '.join(m.name or 'the robot' for m in late)
            self.io.warn(
                f'no tracker status ({names}) for the frame at t = {t:.3f} s within '
                f'{c.consumer_timeout} s; stepping on without waiting for it until it sends '
                f'again ({self.counters.tracker_timeouts} so far)'
            )

    def wait_commands(self) -> tuple[Any, ...]:
        """Every member's command for this step (None: its motors hold), one deadline."""
        deadline = time.monotonic() + self.config.consumer_timeout
        return tuple(self._wait_command(m, deadline) for m in self.members)

    def _wait_command(self, m: LockstepMember, deadline: float) -> Any:
        t = self.world.t
        waited = (
            m.back()
            and t > 0.5 * self.config.dt  # no command at t = 0 (module docstring)
            and (self.config.expect_planner or self.io.command_publishers(m.name) > 0)
        )
        # the command of step t is stamped t (the planner answers each /clock): an older
        # one is of a step gone by (a late answer after a timeout), stale, dropped, counted
        age = 0.5 * self.config.dt
        if not waited:
            return m.queue.pop(t, age)
        left = max(0.0, deadline - time.monotonic())
        cmd = m.queue.wait_pop(t, left, self.stopping, age)
        if cmd is None and not self.stopping.is_set():
            m.command_timeouts += 1
            self.counters.command_timeouts += 1
            m.absent, m.seen = True, m.queue.counters.received
            who = f'{m.name}: ' if m.name else ''
            self.io.warn(
                f'{who}no motor command for the step at t = {t:.3f} s within '
                f'{self.config.consumer_timeout} s: its motors hold (its stop sequence runs), '
                'the others step on without waiting for it until it sends again '
                f'({m.command_timeouts} timeouts so far)'
            )
        return cmd
