"""The microcontroller's rules for protocol v2, as a pure class with injected time (no rclpy).

What the robot executes for the well-formed frames of ``glory_radio.protocol_v2`` (the
specification is docs/radio_protocol.md, part II; ``firmware/glory_rx2.c`` is the C port,
tested equal):

- **Counters.** The receiver keeps the last accepted frame counter. A long frame carries the
  full counter; a short one its low 6 bits, reconstructed as the smallest counter above the
  last accepted one. A counter not above the last accepted one is never executed
  (``stale_counter``). After power-up, after a watchdog trip and ``sync_timeout`` after the
  last long frame the receiver is *unsynced* and accepts only long frames (``unsynced`` counts
  the short ones it ignores), so a reconstruction can never be ambiguous. A reconstruction
  past the 40-bit top is refused before the MAC; an authentic counter within
  ``COUNTER_TOP_WINDOW`` of the top exhausts the receiver (everything refused: rekey).
- **Freshness.** The counter is the base station's time: a frame whose time lags the robot's
  clock by more than ``max_frame_age`` (or leads it by more than ``max_clock_lead``) is refused
  before the MAC (``glory_radio.robot_clock``); an accepted one keeps the clock in step.
- **Authentication.** The MAC is checked over the full (reconstructed) counter; a mismatch is
  ``mac_fail``: a forged frame, a replayed short frame, a wrong key or a counter
  reconstructed after more than 63 lost frames (then the next long frame resynchronises).
- **Non-volatile counter.** Before executing a counter at or above the stored reservation the
  receiver stores ``counter + counter_reserve`` (``nvstore.EepromCounterStore``) and accepts
  the frame only if the store says it is durable (``nv_fail`` otherwise); at power-up the
  last accepted counter is the stored reservation minus one. A reboot therefore never reopens
  a replay, at the cost of ignoring the counters of at most ``counter_reserve`` ticks after
  it (``boot_gap``).
- **Loss rate.** Long frames state how many frames were sent; more than ``max_loss`` of them
  lost over ``loss_window`` (selective jamming) stops the robot as a lost link does, and no
  steps run until a window with less loss (``glory_radio.loss``).
- **Playout.** A steps frame carries 1..10 steps; they are executed one per step period
  (``step_rate``), the first at once if the motors are idle; while at least as many steps wait as
  the last frame carried (a backlog after a late frame), the clock runs ``catchup`` faster, so
  the delay returns to one frame's worth instead of staying. The reversal rule of v1 applies
  to every executed step (paper Sec. 5.4); a heartbeat with nothing queued means "motors at
  rest".
- **Stop sequence.** A stop frame replaces the stored stop sequence (an empty one clears it).
  When the link is lost (no valid frame for ``watchdog_timeout``) or the steps stop while
  the link is alive (no step for ``watchdog_timeout`` after steps, e.g. the planner died),
  the receiver runs the stored stop sequence, if it was computed (its frame's time less the
  age the frame states) at most ``stop_max_age`` + ``watchdog_timeout`` before the robot's
  clock, one step per period, then holds; otherwise it holds at once as v1 did (and forgets
  it). The sequence runs once.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import enum

from glory_radio.keys import LinkKey
from glory_radio.loss import LossMonitor, LossVerdict
from glory_radio.mcu_v2_options import McuV2Options
from glory_radio.nvstore import EepromCounterStore
from glory_radio.protocol import DIRECTIONS_OF_CODE, HOLD_CODE
from glory_radio.protocol_v2 import (
    COUNTER_MAX,
    COUNTER_TOP_WINDOW,
    LOW_MASK,
    FrameKind,
    FrameV2,
    counter_time_us,
    tag_ok,
)
from glory_radio.robot_clock import Freshness, FreshnessJudge, ModelRtc, Rtc

HOLD = (0, 0, 0, 0)


class Reason(enum.IntEnum):
    """Why a step was executed (the C port uses the same numbers)."""

    STEP = 0  # as received
    REVERSAL = 2  # refused 1 <-> -1, executed as a hold
    WATCHDOG = 3  # the hold after a lost link / stopped steps (after the stop sequence)
    STOP = 4  # a step of the stop sequence


class McuState(enum.IntEnum):
    WAITING = 0  # no valid frame since power-up
    RUNNING = 1
    HOLDING = 2  # watchdog fired: motors held until a valid long frame
    STOPPING = 3  # running the stop sequence


class FrameOutcome(enum.IntEnum):
    """What the receiver did with one well-formed frame."""

    ACCEPTED = 0
    MAC_FAIL = 1
    STALE = 2  # counter not above the last accepted one
    BOOT_GAP = 3
    UNSYNCED = 4
    STALE_TIME = 5  # its time lags the robot's clock too much (held, recorded, replayed)
    AHEAD_TIME = 6  # its time is too far ahead of the robot's clock
    NO_CLOCK = 7  # the robot's clock lost time
    NV_FAIL = 8  # the counter reservation could not be stored
    EXHAUSTED = 9  # the counter is at its top: rekey


_REFUSAL = {
    Freshness.STALE: FrameOutcome.STALE_TIME,
    Freshness.AHEAD: FrameOutcome.AHEAD_TIME,
    Freshness.NO_CLOCK: FrameOutcome.NO_CLOCK,
}


@dataclass(frozen=True)
class AppliedV2:
    """One executed step: directions, the counter of the frame that carried it and its index
    in that frame (-1, 0 for the watchdog hold), reason, execution time [us]."""

    directions: tuple[int, int, int, int]
    counter: int
    index: int
    reason: Reason
    t_us: int


@dataclass
class McuV2Stats:
    frames_ok: int = 0
    mac_fail: int = 0
    stale_counter: int = 0
    boot_gap: int = 0
    unsynced: int = 0
    beyond_top: int = 0
    exhausted: int = 0
    nv_fail: int = 0
    steps: int = 0
    heartbeats: int = 0
    stop_frames: int = 0
    stop_runs: int = 0
    stop_steps: int = 0
    refused_reversal: int = 0
    watchdog_trips: int = 0
    playout_overflow: int = 0
    dropped_on_watchdog: int = 0
    dropped_on_probation: int = 0
    nv_writes: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class McuV2:
    """The v2 receiver state machine; time is an integer microsecond count (as on the MCU).

    ``now_us``: the step clock (playout, watchdogs). ``rtc``: the robot's real-time clock, for
    the freshness of frames and the age of the stop sequence (``robot_clock``); by default a
    perfect one that reads the step clock (a world whose time is the step clock, for tests and
    experiments with injected time: counters then count 10 ms ticks of that clock).
    """

    def __init__(
        self,
        key: LinkKey,
        options: McuV2Options | None = None,
        store: EepromCounterStore | None = None,
        now_us: int = 0,
        rtc: Rtc | None = None,
        nv_lead: int | None = None,
    ) -> None:
        """``nv_lead``: the most a stored reservation may lead the last counter the base
        station certainly reached [ticks] (None: ``counter_reserve``, as this store writes
        exactly counter + reserve; the AVR firmware writes ahead: glory_rx2.h's nv_lead)."""
        self.key = key
        o = self.options = options or McuV2Options()
        self.store = store if store is not None else EepromCounterStore()
        self.stats = McuV2Stats()
        self.state = McuState.WAITING
        floor = self.store.load()
        self._boot_floor = floor
        self._reserved = floor
        self._last = floor - 1  # -1: nothing ever accepted
        self._world = ModelRtc(now_us) if rtc is None else None
        self.clock = FreshnessJudge(
            rtc if rtc is not None else self._world,
            o.us('max_frame_age'),
            o.us('max_clock_lead'),
            o.clock_drift_ppm,
            o.us('max_clock_pullback'),
            counter_time_us(max(floor - (nv_lead or o.counter_reserve), 0)) if floor else 0,
        )
        self.loss = LossMonitor(o.max_loss, o.us('loss_window'))
        self._exhausted = floor > COUNTER_MAX - COUNTER_TOP_WINDOW
        self._probation = False  # after a loss trip: no steps until a window with less loss
        self._accepted_since_boot = False
        self._synced = False
        self._last_long_rx = now_us
        self._link_alive = False
        self._last_valid = now_us
        self._last_step_rx: int | None = None  # last steps frame with steps (step watchdog)
        self._queue: deque[tuple[int, int, int]] = deque()  # received steps: code, counter, index
        self._stop_play: tuple[int, ...] = ()  # the stop sequence being run ...
        self._stop_play_counter = -1
        self._stop_cursor = 0  # ... and the next of its steps
        self._hold_pending = False  # the hold that ends a stop
        self._next_due = now_us
        self._last_batch = 0  # steps of the last steps frame
        self._last_exec: int | None = None
        self._prev = HOLD
        self._stop: tuple[int, ...] = ()
        self._stop_counter = -1
        self._stop_age = 0  # ticks from its computation to its frame's counter

    # ---------------------------------------------------------------- frames
    @property
    def last_counter(self) -> int:
        return self._last

    @property
    def exhausted(self) -> bool:
        """The counter reached its top: nothing is accepted until a new key (rekey)."""
        return self._exhausted

    def _counter_of(self, frame: FrameV2, now_us: int) -> int | FrameOutcome:
        """The frame's full counter, or why it is refused (before any MAC)."""
        s = self.stats
        if self._exhausted:
            s.exhausted += 1
            return FrameOutcome.EXHAUSTED
        if frame.counter is not None:
            c = frame.counter
            if c <= self._last:
                reserve = self.options.counter_reserve
                if not self._accepted_since_boot and c >= self._boot_floor - reserve:
                    s.boot_gap += 1
                    return FrameOutcome.BOOT_GAP
                s.stale_counter += 1
                return FrameOutcome.STALE
            return c
        if self._synced and now_us - self._last_long_rx > self.options.us('sync_timeout'):
            self._unsync()  # long frames are due every sync_period: one is needed now
        if not self._synced:
            s.unsynced += 1
            return FrameOutcome.UNSYNCED
        delta = (frame.low - self._last) & LOW_MASK
        c = self._last + (delta or LOW_MASK + 1)
        if c > COUNTER_MAX:
            s.beyond_top += 1
            return FrameOutcome.STALE
        return c

    def on_frame(self, frame: FrameV2, now_us: int) -> FrameOutcome:
        """Authenticate and accept one well-formed frame received at ``now_us``."""
        if self._world is not None:
            self._world.world_us = now_us
        c = self._counter_of(frame, now_us)
        if isinstance(c, FrameOutcome):
            return c
        fresh = self.clock.judge(c)
        if fresh != Freshness.FRESH:
            return _REFUSAL[fresh]
        if not tag_ok(self.key, frame, c):
            self.stats.mac_fail += 1
            return FrameOutcome.MAC_FAIL
        if c > COUNTER_MAX - COUNTER_TOP_WINDOW:
            self._exhausted = True
            self.stats.exhausted += 1
            return FrameOutcome.EXHAUSTED
        if c >= self._reserved:
            # Durable before anything executes: a reboot resumes above every used counter.
            if not self.store.write(c + self.options.counter_reserve):
                self.stats.nv_fail += 1
                return FrameOutcome.NV_FAIL
            self._reserved = c + self.options.counter_reserve
            self.stats.nv_writes += 1
        self.clock.accept(c)
        self._last = c
        self._accepted_since_boot = True
        if frame.long:
            self._last_long_rx = now_us
        self._synced = True
        self._link_alive = True
        self._last_valid = now_us
        self.stats.frames_ok += 1
        verdict = self.loss.on_frame(frame.fseq, now_us)
        if verdict == LossVerdict.TRIP:
            self._lose_link(now_us)
            self._probation = True
            if frame.kind == FrameKind.STEPS:
                self.stats.dropped_on_probation += len(frame.codes)
            return FrameOutcome.ACCEPTED
        if verdict == LossVerdict.OK:
            self._probation = False
        self._take(frame, c, now_us)
        return FrameOutcome.ACCEPTED

    def _take(self, frame: FrameV2, c: int, now_us: int) -> None:
        """Store a stop sequence or queue the steps of an accepted frame."""
        if frame.kind == FrameKind.STOP:
            self.stats.stop_frames += 1
            self._stop = frame.codes
            self._stop_counter = c
            self._stop_age = frame.age
            if self.state != McuState.STOPPING:
                self.state = McuState.RUNNING
            return
        if self._probation:  # motors held until a window with less loss
            self.stats.dropped_on_probation += len(frame.codes)
            return
        if self.state == McuState.STOPPING and frame.codes:
            # Commands are back: the rest of the stop gives way to them.
            self._stop_play, self._hold_pending = (), False
        if frame.codes or self.state != McuState.STOPPING:
            self.state = McuState.RUNNING
        if not frame.codes:
            self.stats.heartbeats += 1
            if not self._pending() and self.state == McuState.RUNNING:
                self._prev = HOLD
            return
        self._last_step_rx = now_us
        self._last_batch = len(frame.codes)
        for i, code in enumerate(frame.codes):
            self._enqueue(code, c, i, now_us)

    def _pending(self) -> bool:
        return (
            bool(self._queue) or self._stop_cursor < len(self._stop_play) or (self._hold_pending)
        )

    def _wake(self, now_us: int) -> None:
        """Something became due while nothing was: the step clock restarts at once, but never
        sooner than the fast (catch-up) period after the last step."""
        earliest = (
            now_us if self._last_exec is None else self._last_exec + self.options.catchup_period_us
        )
        self._next_due = max(now_us, earliest)

    def _enqueue(self, code: int, counter: int, index: int, now_us: int) -> None:
        if not self._pending():
            self._wake(now_us)
        if len(self._queue) >= self.options.playout_depth:
            self._queue.popleft()
            self.stats.playout_overflow += 1
        self._queue.append((code, counter, index))

    @property
    def period_us(self) -> int:
        return self.options.period_us

    # ---------------------------------------------------------------- time
    def next_event_us(self) -> int:
        """When ``tick`` next has something to do (a due step or the watchdog) [us]."""
        timeout = self.options.us('watchdog_timeout')
        t = self._last_valid + timeout + 1 if self._link_alive else 1 << 62
        if self._last_step_rx is not None:
            t = min(t, self._last_step_rx + timeout + 1)
        return min(self._next_due, t) if self._pending() else t

    def tick(self, now_us: int) -> list[AppliedV2]:
        """Execute the steps due at ``now_us`` and check the watchdogs; the executed steps."""
        if self._world is not None:
            self._world.world_us = now_us
        out: list[AppliedV2] = []
        self._play(now_us, out)
        timeout = self.options.us('watchdog_timeout')
        if self._link_alive and now_us - self._last_valid > timeout:
            # The link is lost: no valid frame for watchdog_timeout.
            self.stats.watchdog_trips += 1
            self._lose_link(now_us)
        elif (
            self._last_step_rx is not None
            and not self._pending()
            and now_us - self._last_step_rx > timeout
        ):
            # Link alive, but the steps stopped (planner gone): stop on board.
            self._last_step_rx = None
            if self._stop and self._stop_fresh():
                self._trigger_stop(now_us)
                self.state = McuState.STOPPING
            else:
                self._stop = ()  # stale: forgotten, so it can never look fresh again
        self._play(now_us, out)
        if self.state == McuState.STOPPING and not self._pending():
            self.state = McuState.RUNNING if self._link_alive else McuState.HOLDING
        return out

    def _unsync(self) -> None:
        self._synced = False
        self.loss.reset()

    def _lose_link(self, now_us: int) -> None:
        """As on a lost link: drop the queued steps, run the stop sequence (if fresh), hold."""
        self._link_alive = False
        self._unsync()
        self._last_step_rx = None
        if self.state != McuState.STOPPING:  # (a running stop sequence keeps running)
            self.stats.dropped_on_watchdog += len(self._queue)
            self._queue.clear()
            self._trigger_stop(now_us)
        self.state = McuState.STOPPING

    def _stop_fresh(self) -> bool:
        """The stored stop sequence was computed recently on the robot's clock: its frame's
        time less the age the frame states."""
        now = self.clock.now_us()
        limit = self.options.us('stop_max_age') + self.options.us('watchdog_timeout')
        computed = counter_time_us(self._stop_counter - self._stop_age)
        return now is not None and now - computed <= limit

    def _trigger_stop(self, now_us: int) -> None:
        """Start the stop sequence (if fresh), then the final hold."""
        if not self._pending():
            self._wake(now_us)
        if self._stop and self._stop_fresh():
            self.stats.stop_runs += 1
            self._stop_play, self._stop_play_counter = self._stop, self._stop_counter
            self._stop_cursor = 0
        self._stop = ()
        self._hold_pending = True

    def _next_step(self) -> tuple[int, int, int, Reason]:
        """The next step to execute: received steps first, then the stop, then the hold."""
        if self._queue:
            return (*self._queue.popleft(), Reason.STEP)
        if self._stop_cursor < len(self._stop_play):
            i = self._stop_cursor
            self._stop_cursor += 1
            return self._stop_play[i], self._stop_play_counter, i, Reason.STOP
        self._hold_pending = False
        return HOLD_CODE, -1, 0, Reason.WATCHDOG

    def _play(self, now_us: int, out: list[AppliedV2]) -> None:
        while self._pending() and self._next_due <= now_us:
            code, counter, index, reason = self._next_step()
            t = self._next_due
            dirs = DIRECTIONS_OF_CODE[code]
            if reason == Reason.STOP:
                self.stats.stop_steps += 1
            if reason == Reason.WATCHDOG:
                dirs = HOLD
            elif any(p * d < 0 for p, d in zip(self._prev, dirs, strict=True)):
                self.stats.refused_reversal += 1
                dirs, reason = HOLD, Reason.REVERSAL
            if reason != Reason.WATCHDOG:
                self.stats.steps += 1
            self._prev = dirs
            self._last_exec = t
            # A backlog (a whole frame's worth still waiting) drains at the faster clock.
            backlog = len(self._queue) >= self._last_batch > 0
            self._next_due = t + (self.options.catchup_period_us if backlog else self.period_us)
            out.append(AppliedV2(dirs, counter, index, reason, t))
