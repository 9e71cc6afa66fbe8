"""Freshness experiments on protocol v2 (issue 25): delayed delivery, recordings played at
power-up, held stop frames, stop sequences sent some time after they were computed (the age
a stop frame carries, issue 24), bridge restarts and base-station clock steps.

Shared by ``test_freshness.py`` (the Python receiver), ``test_firmware_c2.py`` (the C receiver
on the same streams) and the bench. A scenario is a :class:`Scenario`: the byte chunks with
their receive times [us] (the receiver's step clock, which is also its real-time clock in
these experiments, as ``McuV2`` without an RTC), when the receiver powers up, and which frames
were live (sent and delivered at once) so that a verdict can tell live steps from delayed ones.
Times start at ``T0`` (2026-01-01 UTC), as a base station's clock would.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from glory_radio.keys import LinkKey
from glory_radio.protocol_v2 import COUNTER_TICK_US, FrameEncoderV2, FrameKind

from glory_testing.radio_injection_v2 import SendClock, time_counter

T0 = 1_767_225_600_000_000  # 2026-01-01 00:00:00 UTC [us]
S = 1_000_000
DELAY = 3000  # us from a frame's send time to its receive time on a live link
F = (0, 1, 0, 0)
Z = (0, 0, 0, 0)


@dataclass
class Scenario:
    """Chunks (receive time [us], bytes), the power-up time, the live frames' counters, and
    the counters of the frames that were held back (their steps must never execute)."""

    chunks: list[tuple[int, bytes]] = field(default_factory=list)
    power_up_us: int = T0
    live: set[int] = field(default_factory=set)
    held: set[int] = field(default_factory=set)
    marks: dict[str, int] = field(default_factory=dict)  # named receive times
    end_us: int = T0


class Bridge:
    """A transmitter as the bridge frames a planner's stream: batches of 3 steps every 30 ms,
    a long frame every second (and first), optionally a stop frame every 0.5 s."""

    def __init__(self, key: LinkKey, path=None, clock: SendClock | None = None) -> None:
        self.key = key
        self.counter, self.clock = time_counter(path, clock or SendClock(T0))
        self.enc = FrameEncoderV2(key, self.counter)
        self._last_long = -(10**18)
        self._last_stop = -(10**18)
        self.offset_us = 0  # the base station's clock minus the true time (a clock step)

    def frames(
        self, t0: int, t1: int, stop: tuple | None = None, steps=F, stop_age: int = 0
    ) -> list[tuple[int, int, bytes]]:
        """(send time, counter, bytes) of the frames sent from ``t0`` to ``t1`` [true us];
        the stop frames state the sequence ``stop_age`` ticks old."""
        out = []
        t = t0
        while t < t1:
            self.clock.t_us = t + self.offset_us
            if stop is not None and t - self._last_stop >= S // 2:
                self._last_stop = t
                codes = [_code(s) for s in stop]
                out.append(self._frame(t, FrameKind.STOP, codes, stop_age))
            else:
                out.append(self._frame(t, FrameKind.STEPS, [_code(steps)] * 3))
            t += 30_000
        return out

    def _frame(
        self, t: int, kind: FrameKind, codes: list[int], age: int = 0
    ) -> tuple[int, int, bytes]:
        long = t - self._last_long >= S
        data = self.enc.encode(kind, codes, long, age)
        if self.enc.last_long:
            self._last_long = t
        return t, self.enc.last_counter, data


def _code(directions) -> int:
    from glory_radio.protocol import CODE_OF

    return CODE_OF[tuple(directions)]


def deliver(sc: Scenario, frames, delay_us: int = DELAY, live: bool = True) -> None:
    for t, c, data in frames:
        sc.chunks.append((t + delay_us, data))
        (sc.live if live else sc.held).add(c)
    if frames:
        sc.end_us = max(sc.end_us, frames[-1][0] + delay_us)


def idle(sc: Scenario, until_us: int, step_us: int = 5000) -> None:
    """Receive nothing until ``until_us`` (ticks only: the watchdogs and the playout act)."""
    t = sc.end_us + step_us
    while t <= until_us:
        sc.chunks.append((t, b''))
        t += step_us
    sc.end_us = max(sc.end_us, until_us)


def recorded_while_off(key: LinkKey, age_us: int = 2 * S) -> Scenario:
    """The bridge sends 3 s while the robot is off; the robot powers up ``age_us`` after the
    recording's end, hears it played back at once, then the live bridge."""
    b = Bridge(key)
    recording = b.frames(T0, T0 + 3 * S)
    on = T0 + 3 * S + age_us
    sc = Scenario(power_up_us=on, end_us=on)
    sc.chunks.append((on, b''))
    deliver(sc, [(on + 1000 * k - DELAY, c, d) for k, (_, c, d) in enumerate(recording)])
    sc.held = {c for _, c, _ in recording}
    sc.live -= sc.held
    t = sc.end_us + 100_000
    sc.marks['live'] = t
    deliver(sc, b.frames(t, t + S))
    idle(sc, sc.end_us + S)
    return sc


def held_back(key: LinkKey, late_us: int, stop: tuple | None = None) -> Scenario:
    """Live for 2 s; the next 2 s are jammed and recorded; the bridge goes on (not heard); the
    recording is delivered ``late_us`` after it was sent, then the live bridge is heard again."""
    b = Bridge(key)
    sc = Scenario()
    deliver(sc, b.frames(T0, T0 + 2 * S, stop))
    held = b.frames(T0 + 2 * S, T0 + 4 * S, stop)
    # the bridge goes on meanwhile (unheard): its counters move on with its clock
    b.frames(T0 + 4 * S, T0 + 4 * S + late_us, stop)
    sc.marks['delivered'] = held[0][0] + late_us
    idle(sc, held[0][0] + late_us - 5000, 100_000)  # the receiver ticks on meanwhile
    deliver(sc, held, late_us, live=False)
    t = sc.end_us + S
    sc.marks['live'] = t
    deliver(sc, b.frames(t, t + S))
    idle(sc, sc.end_us + 2 * S)
    return sc


def held_stop_frame(key: LinkKey, late_us: int) -> Scenario:
    """Live with a stop sequence renewed every 0.5 s; then jammed: a long stop frame of the
    jammed part is delivered ``late_us`` after it was sent, and the link stays silent (the
    watchdog would run whatever sequence the robot holds)."""
    b = Bridge(key)
    sc = Scenario()
    stop = (F, F, Z)  # runs of the sequence: 2 steps forward, one hold ... (3 codes)
    deliver(sc, b.frames(T0, T0 + 2 * S, stop))
    jammed = b.frames(T0 + 2 * S, T0 + 4 * S, stop)
    first_long = next(x for x in jammed if x[2][1] & 0xC0 == 0xC0)  # long stop frame
    sc.marks['delivered'] = first_long[0] + late_us
    sc.held = {first_long[1]}
    idle(sc, first_long[0] + late_us - 5000, 10_000)
    deliver(sc, [first_long], late_us, live=False)
    idle(sc, sc.end_us + 3 * S)
    return sc


def aged_stop_sequence(key: LinkKey, age_ticks: int) -> Scenario:
    """Live for 2 s with a stop sequence whose frames state it ``age_ticks`` old (computed
    that long before it was sent: a slow computation, a renewal re-sent), the last stop frame
    30 ms before the silence; then silence: the watchdog fires 0.3 s after the last frame, and
    the sequence runs only if it was computed within stop_max_age + watchdog_timeout (1.3 s)
    by then: about 1.0 s of age at most."""
    b = Bridge(key)
    sc = Scenario()
    stop = (F, F, Z)
    frames = b.frames(T0, T0 + 2 * S - 60_000, stop, stop_age=age_ticks)
    b._last_stop = -(10**18)  # a stop frame last, just before the silence
    frames += b.frames(T0 + 2 * S - 60_000, T0 + 2 * S - 30_000, stop, stop_age=age_ticks)
    deliver(sc, frames)
    sc.marks['silence'] = sc.end_us
    idle(sc, sc.end_us + 2 * S)
    return sc


def restart_and_clock_step(key: LinkKey, path, step_us: int) -> Scenario:
    """Live 2.1 s; the bridge restarts at once (its counter file kept: the reservation written
    at 2 s reaches 2 s further) and sends 2 s; then the base station's clock steps by
    ``step_us`` and it sends 2 s more."""
    clock = SendClock(T0)
    b = Bridge(key, path, clock)
    sc = Scenario()
    deliver(sc, b.frames(T0, T0 + 2_100_000))
    b = Bridge(key, path, clock)  # restarted: counters from its file's reservation
    t = sc.end_us + 300_000  # a process start
    sc.marks['restart'] = t
    deliver(sc, b.frames(t, t + 2 * S))
    t = sc.end_us + 30_000
    sc.marks['step'] = t
    b.offset_us = step_us
    deliver(sc, b.frames(t, t + 2 * S))
    idle(sc, sc.end_us + S)
    return sc


def selectively_jammed(key: LinkKey, drop_every: int, seconds: int = 4) -> Scenario:
    """Live, with every ``drop_every``-th short frame dropped for ``seconds``, then clean."""
    b = Bridge(key)
    sc = Scenario()
    deliver(sc, b.frames(T0, T0 + S))
    sent = b.frames(T0 + S, T0 + (1 + seconds) * S)
    sc.marks['jam'] = T0 + S
    kept = [x for k, x in enumerate(sent) if x[2][1] & 0x80 or k % drop_every]
    deliver(sc, kept)
    t = sc.end_us + 30_000
    sc.marks['clean'] = t
    deliver(sc, b.frames(t, t + 3 * S))
    idle(sc, sc.end_us + S)
    return sc


def tick_of(counter: int) -> int:
    """The base station's time of a counter [us]."""
    return counter * COUNTER_TICK_US
