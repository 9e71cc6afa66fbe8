"""The robot's clock and the freshness of frames (pure, the RTC injected; no rclpy).

Every v2 frame carries the base station's time as its counter (``protocol_v2``: 10 ms ticks
since 1970). The robot keeps its own clock in a battery-backed real-time clock (the part:
docs/radio_protocol.md, "Freshness"; a DS3231, +-2 ppm) and judges each frame against it
*before* the MAC (the time is in clear, so a stale frame costs no MAC):

- ``lag = robot clock - frame time``. A frame that lags by more than ``max_frame_age`` (plus
  the drift allowance below) is refused (``STALE``): it was held back, recorded while the robot
  was off, or the base station's clock is behind.
- A frame more than ``max_clock_lead`` ahead is refused (``AHEAD``). A frame ahead by less
  moves the robot's clock forward to it at once (a bridge restart, a base station clock step):
  an authentic frame can only be ahead if the base station's clock was, so following it
  forward is safe; it is reported (``clock_jumps``) and never undone.
- The clock moves **back** only at the RTC's rated drift (``clock_drift_ppm``, with margin)
  and by at most ``max_clock_pullback`` in all since the last correction: old frames cannot
  pull it back, so a delay is refused whatever the attacker does (an attacker who holds every
  frame gains at most ``clock_drift_ppm`` of the time it keeps doing so).
- The RTC is read at every judgement; corrections below one tick (10 ms) stay in RAM and are
  written to the RTC once they reach it (an RTC write per frame would be an I2C transfer per
  frame). An RTC that lost time (its oscillator-stop flag) reads ``None``: nothing is fresh.

The C port is ``firmware/glory_rx2.c`` (``grx2_hw_t``: ``clock_read``/``clock_write``).
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import time
from typing import Protocol

from glory_radio.protocol_v2 import COUNTER_TICK_US, counter_time_us

#: forward moves above this are counted as clock jumps (a restart or a clock step) [us]
JUMP_US = 100_000


class Freshness(enum.IntEnum):
    """The judgement of a frame's time (the C port uses the same numbers)."""

    FRESH = 0
    STALE = 1  # lags the robot's clock by more than the allowed age
    AHEAD = 2  # more than max_clock_lead ahead of the robot's clock
    NO_CLOCK = 3  # the robot's clock lost time: nothing can be judged


class Rtc(Protocol):
    """The hardware interface of the robot's real-time clock (us since 1970-01-01 UTC)."""

    def read_us(self) -> int | None:
        """The clock, or None when it lost time (oscillator stopped: battery)."""

    def write_us(self, t_us: int) -> bool:
        """Set the clock; False when the write failed."""


class ModelRtc:
    """A battery-backed RTC in a simulated world: ``world_us`` (set by the simulation) plus
    the offset it was set to, running ``drift_ppm`` fast (negative: slow) since then."""

    def __init__(self, world_us: int = 0, drift_ppm: float = 0.0, valid: bool = True) -> None:
        """``drift_ppm`` models the part's error (a DS3231: within +-2)."""
        self.world_us = world_us
        self.drift_ppm = drift_ppm
        self.valid = valid
        self.offset_us = 0
        self.set_world_us = world_us
        self.writes = 0

    def read_us(self) -> int | None:
        if not self.valid:
            return None
        drift = round((self.world_us - self.set_world_us) * self.drift_ppm * 1e-6)
        return self.world_us + self.offset_us + drift

    def write_us(self, t_us: int) -> bool:
        self.offset_us = t_us - self.world_us
        self.set_world_us = self.world_us
        self.valid = True
        self.writes += 1
        return True


class SystemRtc:
    """This computer's clock as an RTC (a receiver on the base station, reading a live bridge:
    taps, tools); it cannot be set."""

    def read_us(self) -> int | None:
        return time.time_ns() // 1000

    def write_us(self, t_us: int) -> bool:
        return False


@dataclass
class ClockStats:
    stale_time: int = 0  # frames refused: too old
    ahead_time: int = 0  # frames refused: too far ahead
    no_clock: int = 0  # frames refused: the clock lost time
    clock_jumps: int = 0  # forward moves of more than JUMP_US
    clock_forward_us: int = 0  # all forward moves, in total
    clock_back_us: int = 0  # all drift corrections back, in total
    rtc_write_fail: int = 0
    worst_lag_us: int = 0  # the largest lag refused (for the alarm; reset by the alarm)
    worst_lead_us: int = 0  # the largest lead refused, or (if none) accepted
    last_jump_us: int = 0


class FreshnessJudge:
    """Judges frame times against the robot's clock and keeps that clock (module docstring).

    ``floor_us``: a time the base station's clock had certainly reached (the EEPROM
    reservation minus the reserve: the last accepted frame was at or after it); a clock found
    behind it at power-up is moved up to it (the robot's RTC was reset or never set). Integer
    arithmetic throughout (``drift_ppm`` an integer), as in the C port.
    """

    def __init__(
        self,
        rtc: Rtc,
        max_age_us: int,
        max_lead_us: int,
        drift_ppm: int,
        max_pullback_us: int,
        floor_us: int = 0,
    ) -> None:
        self.rtc = rtc
        self.max_age_us = max_age_us
        self.max_lead_us = max_lead_us
        self.drift_ppm = drift_ppm
        self.max_pullback_us = max_pullback_us
        self.stats = ClockStats()
        self._ram_us = 0  # corrections not yet written to the RTC (below one tick)
        self.boot_raise_us = 0
        self._floor_us = floor_us
        self._ref_us: int | None = None  # set when the clock first reads
        self.now_us()

    def _start(self, t: int) -> int:
        """The first reading of the clock: raised to the floor if behind it; the drift
        allowance accrues from the last time the clock agreed with the base station's (the
        last accepted frame, at or after the floor; nothing accepted yet: now)."""
        if t < self._floor_us:
            self.boot_raise_us = self._floor_us - t
            self._set(self._floor_us)
            t = self._floor_us
        self._ref_us = self._floor_us or t
        return t

    def now_us(self) -> int | None:
        """The robot's clock [us since 1970], or None when it lost time (or has none yet: a
        simulated world before its first clock message)."""
        t = self.rtc.read_us()
        if t is None:
            return None
        if self._ref_us is None:
            return self._start(t + self._ram_us)
        return t + self._ram_us

    def allowance_us(self, now_us: int) -> int:
        """How far the clock may still move back: the rated drift since it last agreed with
        the base station's, at most ``max_pullback`` in all (0 without a drift rating)."""
        if self.drift_ppm <= 0:
            return 0
        span = self.max_pullback_us * 1_000_000 // self.drift_ppm
        self._ref_us = max(self._ref_us or 0, now_us - span)
        return max(0, now_us - self._ref_us) * self.drift_ppm // 1_000_000

    def judge(self, counter: int) -> Freshness:
        """Is a frame with ``counter`` fresh? (Counts and remembers the refusals.)"""
        now = self.now_us()
        s = self.stats
        if now is None:
            s.no_clock += 1
            return Freshness.NO_CLOCK
        lag = now - counter_time_us(counter)
        if lag > self.max_age_us + self.allowance_us(now):
            s.stale_time += 1
            s.worst_lag_us = max(s.worst_lag_us, lag)
            return Freshness.STALE
        if -lag > self.max_lead_us:
            s.ahead_time += 1
            s.worst_lead_us = max(s.worst_lead_us, -lag)
            return Freshness.AHEAD
        return Freshness.FRESH

    def accept(self, counter: int) -> int:
        """An authentic, fresh frame: move the clock forward to it, or back within the drift
        allowance; the correction [us] (positive: forward)."""
        now = self.now_us()
        if now is None:
            return 0
        lag = now - counter_time_us(counter)
        s = self.stats
        if lag < 0:
            move = -lag
            self._ref_us = (self._ref_us or 0) + move  # a step forward earns no allowance
            s.clock_forward_us += move
            if move > JUMP_US:
                s.clock_jumps += 1
                s.last_jump_us = move
                s.worst_lead_us = max(s.worst_lead_us, move)
        else:
            move = -min(lag, self.allowance_us(now))
            if move:
                self._ref_us = (self._ref_us or 0) - move * 1_000_000 // self.drift_ppm
                s.clock_back_us -= move
        if move:
            self._ram_us += move
            if abs(self._ram_us) >= COUNTER_TICK_US:
                self._set(now + move)
        return move

    def _set(self, t_us: int) -> None:
        """Make the clock read ``t_us``: written to the RTC, or kept in RAM if that fails."""
        if self.rtc.write_us(t_us):
            self._ram_us = 0
        else:
            self.stats.rtc_write_fail += 1
            self._ram_us = t_us - (self.rtc.read_us() or 0)
