"""Transmit side of the radio link: pacing to the link budget and the overflow policy.

Pure Python with injected time (no rclpy, no serial port), used by the bridge node.

Pacing: the link is modelled as busy until ``free_at``; writing ``n`` bytes at time ``t``
sets ``free_at = max(free_at, t) + n / bytes_per_s``. A write may start up to
``burst_bytes`` of air time before ``free_at`` (those bytes wait in the radio's buffer), so a
writer thread that wakes a little late does not lose link capacity, while the bytes ahead
of the air never exceed ``burst_bytes`` and an idle link is never caught up later.

Overflow policy (commands come faster than the link carries them): the queue holds at
most ``queue_depth`` steps; a new step arriving at a full queue drops the OLDEST queued
step (counted ``dropped_overflow``), and a step older than ``max_age`` when its turn comes
is dropped (``dropped_stale``). So at most ``queue_depth`` steps wait, none older than
``max_age``; ``queue_depth = 1`` is "latest wins". While the port is down, steps are not
queued at all (``dropped_port_down``): after a reconnect only fresh steps are sent.

Heartbeat: when nothing was sent for ``heartbeat_period`` while the planner's commands
still arrive (a pause shorter than ``command_timeout``), a heartbeat frame is sent so the
microcontroller's watchdog knows the link is alive.

Planner silence (issue 13): the planner publishes one command per step, holds included, for as
long as it lives. When no command came for ``command_timeout`` the transmitter sends nothing at
all (no heartbeat, no stop frame, no clear), so the microcontroller's own watchdog fires and
runs the stop sequence it holds (if fresh) or holds. It never clears or refreshes the robot's
copy once the planner is gone. When commands come back the first ``RESYNC_LONG_FRAMES``
frames are long ones (the robot is unsynced after its watchdog).

Batching (protocol v2, ``V2Framer``): a frame is sent when ``batch_steps`` steps wait, when no
new step came for ``batch_gap``, or with everything that accumulated (up to 10) while the link
was busy; v1 (``V1Framer``) sends one step per frame. The stop sequence (v2) is sent between
batches: a new one at the next gap (at most one stop frame per ``stop_period / 4``), the same
one again every ``stop_period`` while it is younger than ``stop_timeout``; when a command
comes more than ``stop_timeout`` after it (the planner lives on without renewing it), one
empty stop frame clears it. Its age counts from when it was computed (``set_stop``'s
``computed``: its message's stamp), and every stop frame carries that age (issue 24), so the
robot judges a repeat as old as the sequence is.
docs/radio_protocol.md section 5 gives the latency / load trade-off.

Counters (v2) are the base station's time and must be durably reserved before use
(``nvstore.TxCounter``): when the counter file cannot be written, or the counter reached its
top, nothing is sent (``counter_error`` says why, ``counter_failures`` counts the polls) and
the robot stops on its watchdog; a later poll retries.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
import enum
import math

from glory_common.params import setting, validate_fields

from glory_radio.framers import V1Framer, V2Framer
from glory_radio.nvstore import CounterExhaustedError, CounterWriteError
from glory_radio.protocol import BITS_PER_BYTE_8N1, DELIMITER, LinkProfile
from glory_radio.protocol_v2 import (
    COUNTER_TICK_US,
    MAX_BATCH,
    STOP_AGE_MAX,
    FrameKind,
    code_of,
    pack_stop,
    wire_len,
)

STAMP_LEAD = 0.05  # s a stop sequence's stamp may lead the node clock (granularity), no more


@dataclass(frozen=True)
class TxOptions:
    """The transmitter's settings (also the bridge node's parameters, with their ranges)."""

    link_bitrate: float = setting(
        6200.0,
        'air bit rate of the radio link (paper Sec. 3.3)',
        unit='bit/s',
        min=0.0,
        min_open=True,
        max=1e7,
    )
    bits_per_byte: int = setting(
        BITS_PER_BYTE_8N1,
        'bits per byte on the link, start and stop bits included (8N1: 10)',
        min=8,
        max=12,
    )
    queue_depth: int = setting(
        8,
        'steps waiting for the link at most; a full queue drops the oldest',
        unit='steps',
        min=1,
        max=1000,
    )
    max_age: float = setting(
        0.1,
        'a queued step older than this is dropped instead of sent',
        unit='s',
        min=0.0,
        min_open=True,
        max=60.0,
    )
    heartbeat_period: float = setting(
        0.1,
        'send a heartbeat frame when the link was idle this long',
        unit='s',
        min=0.01,
        max=10.0,
    )
    burst_bytes: int = setting(
        12,
        'bytes that may be written ahead of the air (radio buffer)',
        unit='B',
        min=0,
        max=4096,
    )
    batch_steps: int = setting(
        3,
        'v2: steps per frame when commands stream (fewer after batch_gap of silence)',
        unit='steps',
        min=1,
        max=MAX_BATCH,
    )
    batch_gap: float = setting(
        0.015,
        'v2: send the pending steps when no new step came for this long',
        unit='s',
        min=0.0,
        max=1.0,
    )
    sync_period: float = setting(
        1.0,
        'v2: send a long frame (full counter) at least this often',
        unit='s',
        min=0.05,
        max=60.0,
    )
    stop_period: float = setting(
        0.5,
        'v2: send the current stop sequence at most (and at least) this often',
        unit='s',
        min=0.05,
        max=60.0,
    )
    stop_timeout: float = setting(
        1.0,
        'v2: a stop sequence not renewed for this long (the planner still commanding) is '
        'cleared on the robot',
        unit='s',
        min=0.05,
        max=60.0,
    )
    command_timeout: float = setting(
        0.2,
        'no command for this long: the planner is silent and nothing is sent (no heartbeat, '
        'no stop frame), so the robot watchdog runs its stop sequence or holds; longer than '
        "the planner's step period",
        unit='s',
        min=0.05,
        max=10.0,
    )
    profile: LinkProfile = field(default_factory=LinkProfile)

    def __post_init__(self) -> None:
        validate_fields(self)

    @property
    def bytes_per_s(self) -> float:
        return self.link_bitrate / self.bits_per_byte

    @property
    def max_step_rate(self) -> float:
        """Steps per second the link carries with the v1 profile (one step per frame)."""
        return self.profile.max_rate(self.link_bitrate, self.bits_per_byte)


#: after a counter error the next attempt comes this much later [s]
COUNTER_RETRY = 0.5


class OfferOutcome(enum.IntEnum):
    """What ``TxScheduler.offer`` / ``set_stop`` did with a step or a stop sequence."""

    QUEUED = 0
    DROPPED = 1  # port down
    REFUSED = 2  # malformed (not four directions in {-1, 0, 1}, or too long)


@dataclass
class TxStats:
    offered: int = 0
    refused_malformed: int = 0
    dropped_overflow: int = 0
    dropped_stale: int = 0
    dropped_port_down: int = 0
    steps_sent: int = 0
    step_frames_sent: int = 0
    heartbeats_sent: int = 0
    stop_frames_sent: int = 0
    stop_clears_sent: int = 0
    stop_refused: int = 0
    planner_silences: int = 0  # commands stopped for command_timeout (then nothing is sent)
    long_frames_sent: int = 0
    bytes_sent: int = 0
    counter_failures: int = 0  # polls that sent nothing: the counter could not be reserved

    @property
    def frames_sent(self) -> int:
        return self.step_frames_sent + self.heartbeats_sent + self.stop_frames_sent

    @property
    def dropped(self) -> int:
        return self.dropped_overflow + self.dropped_stale + self.dropped_port_down

    def as_dict(self) -> dict[str, int]:
        d = dict(self.__dict__)
        d['frames_sent'] = self.frames_sent
        d['dropped'] = self.dropped
        return d


def _directions(directions: Sequence[int]) -> tuple[int, ...]:
    """Four directions in {-1, 0, 1} as ints; ValueError/TypeError otherwise."""
    dirs = tuple(int(d) for d in directions)
    if len(dirs) != 4 or any(
        d not in (-1, 0, 1) or d != x for d, x in zip(dirs, directions, strict=True)
    ):
        raise ValueError(f'{list(directions)} is not four values in {{-1, 0, 1}}')
    return dirs


class TxScheduler:
    """Queue, batching, pacing, stop sequence and heartbeats of the transmitter.

    Not thread-safe: lock around it. ``framer`` is a V1Framer (default, from the options'
    profile) or a V2Framer.
    """

    def __init__(
        self,
        options: TxOptions | None = None,
        now: float = 0.0,
        framer: V1Framer | V2Framer | None = None,
    ) -> None:
        self.options = options or TxOptions()
        self.framer = framer or V1Framer(self.options.profile)
        self.stats = TxStats()
        self.connected = False
        self._queue: deque[tuple[float, tuple[int, ...]]] = deque()
        self._free_at = now
        self._last_tx = -math.inf
        self._last_offer = -math.inf
        self._preamble = False
        self._stop: tuple[tuple[int, ...], ...] | None = None  # None: none known
        self._stop_rx = -math.inf  # when the stop sequence was computed (this clock, s)
        self._stop_sent = -math.inf
        self._stop_new = False  # received since the last stop frame
        self._silent = True  # no command for command_timeout (or none yet): send nothing
        self.counter_error = ''  # why nothing can be sent (the counter file), or ''

    @property
    def batch_steps(self) -> int:
        return min(self.options.batch_steps, self.framer.max_batch)

    @property
    def queued(self) -> int:
        return len(self._queue)

    @property
    def free_at(self) -> float:
        """When the link has carried everything written so far [s, the caller's clock]."""
        return self._free_at

    def planner_silent(self, now: float) -> bool:
        """No command for ``command_timeout`` (or none yet): the transmitter sends nothing."""
        return now - self._last_offer > self.options.command_timeout

    def silent_for(self, now: float) -> float:
        """Seconds since the last command (inf: none yet)."""
        return now - self._last_offer

    @property
    def max_step_rate(self) -> float:
        """Steps per second the link carries at most (v2: full frames of 10 steps)."""
        if self.framer.version == 1:
            return self.options.max_step_rate
        n = self.framer.max_batch
        return self.options.bytes_per_s / wire_len(FrameKind.STEPS, n, long=False) * n

    def set_connected(self, connected: bool, now: float) -> None:
        """Port opened (send a leading delimiter first) or lost (drop what is queued)."""
        if connected and not self.connected:
            self._preamble = True
            self._free_at = now
            self._last_tx = -math.inf
            self._stop_sent = -math.inf
            self.framer.on_connect(now)
        if not connected:
            self.stats.dropped_port_down += len(self._queue)
            self._queue.clear()
        self.connected = connected

    def offer(self, directions: Sequence[int], now: float) -> OfferOutcome:
        """Queue one step received at ``now``.

        Raises nothing: a malformed step (not four directions in {-1, 0, 1}) is refused
        and counted, and never reaches the link.
        """
        self.stats.offered += 1
        try:
            dirs = _directions(directions)
        except (TypeError, ValueError):
            self.stats.refused_malformed += 1
            return OfferOutcome.REFUSED
        if not self.connected:
            self.stats.dropped_port_down += 1
            return OfferOutcome.DROPPED
        if len(self._queue) >= self.options.queue_depth:
            self._queue.popleft()
            self.stats.dropped_overflow += 1
        if self.planner_silent(now):
            # The planner is back (or here for the first time): the robot's watchdog may have
            # fired (it is then unsynced), so the next frame states the full counter.
            self.framer.on_connect(now)
        self._queue.append((now, dirs))
        self._last_offer = now
        self._silent = False
        return OfferOutcome.QUEUED

    def set_stop(
        self, steps: Sequence[Sequence[int]], now: float, computed: float | None = None
    ) -> OfferOutcome:
        """Make ``steps`` the stop sequence sent ahead (v2); an empty one clears it.
        ``computed``: when it was computed (s, this scheduler's clock; default ``now``)."""
        try:
            if not self.framer.supports_stop:
                raise ValueError('protocol v1 has no stop sequence')
            seq = tuple(_directions(s) for s in steps)
            pack_stop([code_of(s) for s in seq])  # the same limits as on the air
        except (TypeError, ValueError):
            self.stats.stop_refused += 1
            return OfferOutcome.REFUSED
        self._stop = seq
        self._stop_rx = now if computed is None else min(float(computed), now)
        self._stop_new = True
        return OfferOutcome.QUEUED

    @property
    def _stop_life(self) -> float:
        """How long (s) after its computation a stop sequence is sent: ``stop_timeout``, at
        most the age a stop frame can state (``STOP_AGE_MAX`` ticks)."""
        return min(self.options.stop_timeout, STOP_AGE_MAX * COUNTER_TICK_US * 1e-6)

    def _stop_due(self, now: float) -> float:
        """Time the next stop frame is due (inf: none): a new sequence at once (but not
        sooner than ``stop_period / 4`` after the last stop frame), a repeat after
        ``stop_period``; once older than ``stop_timeout``, the clear, but only when a command
        came after that (the planner lives on without renewing it: stale). A planner that
        died before never gets its sequence cleared (nothing races the robot's watchdog)."""
        if self._stop is None:
            return math.inf
        expiry = self._stop_rx + self._stop_life
        if now > expiry:
            return now if self._last_offer > expiry else math.inf
        period = self.options.stop_period
        return self._stop_sent + (period / 4 if self._stop_new else period)

    def _go_silent(self) -> tuple[None, float]:
        if not self._silent:
            self._silent = True
            self.stats.planner_silences += 1
        return None, math.inf

    def _frame(self, now: float, batch_due: float) -> bytes | None:
        """The frame due at ``now``: a batch, a stop frame, a heartbeat, or None. The state
        changes only once the frame is built (building it may raise a counter error)."""
        opts = self.options
        if self._queue and now >= batch_due:
            n = min(len(self._queue), self.framer.max_batch)
            data = self.framer.steps([self._queue[i][1] for i in range(n)], now)
            for _ in range(n):
                self._queue.popleft()
            self.stats.steps_sent += n
            self.stats.step_frames_sent += 1
            return data
        if self._stop is not None and now >= self._stop_due(now):
            if now - self._stop_rx > self._stop_life:
                # The planner still commands but stopped renewing it: stale, clear it.
                data = self.framer.stop((), now)
                self._stop = None
                self.stats.stop_clears_sent += 1
            else:
                data = self.framer.stop(self._stop, now, stop_age_ticks(now - self._stop_rx))
            self._stop_sent = now
            self._stop_new = False
            self.stats.stop_frames_sent += 1
            return data
        if now - self._last_tx >= opts.heartbeat_period:
            self.stats.heartbeats_sent += 1
            return self.framer.heartbeat(now)
        return None

    def poll(self, now: float) -> tuple[bytes | None, float]:
        """Bytes to write at ``now`` (or None) and the time [s] until the next poll is due.

        A new ``offer`` may make a poll due sooner than the returned wait.
        """
        if not self.connected:
            return None, math.inf
        opts = self.options
        # Issue 13: when the planner is gone (or not there yet) its last steps still go out,
        # then nothing at all: nothing feeds the robot's watchdog, nothing clears or
        # refreshes its stop sequence. offer() wakes the caller.
        silent = self.planner_silent(now)
        if silent and not self._queue:
            return self._go_silent()
        start = self._free_at - opts.burst_bytes / opts.bytes_per_s
        if now < start:
            return None, start - now
        while self._queue and now - self._queue[0][0] > opts.max_age:
            self._queue.popleft()
            self.stats.dropped_stale += 1
        if silent and not self._queue:
            return self._go_silent()
        batch_due = (
            self._last_offer + opts.batch_gap if len(self._queue) < self.batch_steps else -math.inf
        )
        try:
            data = self._frame(now, batch_due)
        except (CounterWriteError, CounterExhaustedError) as err:
            # Never send a counter that is not durably reserved: nothing goes out, the robot
            # stops on its watchdog, and the next poll retries.
            self.counter_error = str(err)
            self.stats.counter_failures += 1
            return None, COUNTER_RETRY
        self.counter_error = ''
        if data is None:
            due = [
                self._last_tx + opts.heartbeat_period,
                self._stop_due(now),
                self._last_offer + opts.command_timeout,  # silence begins
            ]
            if self._queue:
                due.append(batch_due)
            return None, max(0.0, min(due) - now)
        if self._preamble:
            data = DELIMITER + data
            self._preamble = False
        self.stats.long_frames_sent = self.framer.long_frames
        self.stats.bytes_sent += len(data)
        self._free_at = max(self._free_at, now) + len(data) / opts.bytes_per_s
        self._last_tx = now
        return data, max(0.0, self._free_at - opts.burst_bytes / opts.bytes_per_s - now)


def stop_age_ticks(age_s: float) -> int:
    """A stop sequence's age (s) in counter ticks for its frame, rounded up (the robot never
    takes it for younger than it is), at most ``STOP_AGE_MAX``."""
    ticks = math.ceil(max(age_s, 0.0) * 1e6 / COUNTER_TICK_US - 1e-9)
    return min(ticks, STOP_AGE_MAX)
