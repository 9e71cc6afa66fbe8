"""Protocol v2 experiments: noisy channel, forgery and replay against the receiver.

Shared by the tests and ``bench/bench_radio.py``. A *transmission* is a planner-like step
stream (``injection.planner_like_codes``) cut into frames as the bridge cuts it (batches of
``batch`` steps, a heartbeat where the planner was idle, a long frame every ``sync_every``
frames, a stop-sequence frame every ``stop_every`` frames), with the time each byte leaves
the transmitter (the step clock sets the frame times, the link rate the byte times). Counters
are that send time in 10 ms ticks (a :class:`SendClock` the counter reads), and the receiver's
clock is its step clock, so a frame received ``d`` us after it was sent lags by ``d``.

:func:`receive` feeds byte chunks with receive times to ``StreamDecoderV2`` + ``McuV2`` and
returns what executed; :func:`judge` matches every executed step to the transmitted frames by
(counter, index): a step is *wrong* when no transmitted frame with that counter carried that
status at that index, or when it executes out of order or twice. Holds of the reversal rule and
of the watchdog are legitimate and counted apart.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from cobs import cobs
from glory_radio.channel import ChannelOptions, NoisyChannel
from glory_radio.keys import LinkKey
from glory_radio.mcu_v2 import AppliedV2, McuV2, McuV2Options, Reason
from glory_radio.nvstore import EepromCounterStore, TxCounter
from glory_radio.protocol import DIRECTIONS_OF_CODE, HEARTBEAT_CODE
from glory_radio.protocol_v2 import (
    MAX_PAYLOAD,
    MIN_PAYLOAD,
    FrameEncoderV2,
    FrameKind,
    StreamDecoderV2,
    pack_steps,
)
import numpy as np

from glory_testing.radio_injection import planner_like_codes

BYTES_PER_S = 620.0


class SendClock:
    """The transmitter's time [us] in an experiment, read by its ``TxCounter``."""

    def __init__(self, t_us: int = 0) -> None:
        self.t_us = t_us

    def __call__(self) -> int:
        return self.t_us


def time_counter(path=None, clock: SendClock | None = None) -> tuple[TxCounter, SendClock]:
    """A bridge counter (file ``path`` or in memory) on an experiment's send clock."""
    clock = clock or SendClock()
    return TxCounter(path, wall_us=clock), clock


@dataclass
class Transmission:
    """Wire bytes, their send times [us], and what each counter carried."""

    wire: bytes
    byte_us: np.ndarray
    frames: dict[int, tuple[FrameKind, tuple[int, ...]]]
    frame_spans: list[tuple[int, int]]  # (start, end) byte offsets of each frame
    steps: int


def transmit(
    key: LinkKey,
    n_frames: int,
    seed: int = 0,
    batch: int = 3,
    sync_every: int = 33,
    stop_every: int = 50,
    counter: TxCounter | None = None,
    step_rate: float = 100.0,
    t0_us: int = 0,
    clock: SendClock | None = None,
    pauses: dict[int, int] | None = None,
) -> Transmission:
    """About ``n_frames`` frames of a planner-like stream under ``key``, sent from ``t0_us``
    (``pauses``: frame index -> extra silence [us] before it). A given ``counter`` must read
    ``clock`` (:func:`time_counter`), which this moves on to the send times."""
    rng = np.random.default_rng(seed)
    codes = planner_like_codes(n_frames * batch, seed=seed).tolist()
    if counter is None:
        counter, clock = time_counter(None, clock)
    elif clock is None:
        raise ValueError('transmit: pass the clock the counter reads (time_counter)')
    enc = FrameEncoderV2(key, counter)
    parts: list[bytes] = []
    frames: dict[int, tuple[FrameKind, tuple[int, ...]]] = {}
    spans: list[tuple[int, int]] = []
    times: list[np.ndarray] = []
    t_us, pos, steps, i, k = float(t0_us), 0, 0, 0, 0
    period_us = 1e6 / step_rate
    while k < n_frames and i < len(codes):
        t_us += (pauses or {}).get(k, 0)
        clock.t_us = max(clock.t_us, int(t_us))
        long = k % sync_every == 0
        if stop_every and k % stop_every == stop_every - 1:
            n_runs = int(rng.integers(0, 4))
            stop = [int(c) for c in rng.integers(0, 81, size=n_runs) for _ in range(3)]
            kind, carried, slot = FrameKind.STOP, tuple(stop), 0.0
        elif codes[i] == HEARTBEAT_CODE:
            kind, carried, slot = FrameKind.STEPS, (), period_us
            i += 1
        else:
            chunk = []
            while len(chunk) < batch and i < len(codes) and codes[i] != HEARTBEAT_CODE:
                chunk.append(int(codes[i]))
                i += 1
            kind, carried, slot = FrameKind.STEPS, tuple(chunk), period_us * len(chunk)
        data = enc.encode(kind, carried, long)
        frames[enc.last_counter] = (kind, carried)
        spans.append((pos, pos + len(data)))
        times.append(t_us + np.arange(len(data)) * (1e6 / BYTES_PER_S))
        parts.append(data)
        pos += len(data)
        steps += len(carried) if kind == FrameKind.STEPS else 0
        t_us += max(slot, len(data) * 1e6 / BYTES_PER_S)
        k += 1
    return Transmission(b''.join(parts), np.concatenate(times), frames, spans, steps)


def through_channel(
    tx: Transmission, channel: NoisyChannel, seed: int, block: int = 124, max_chunk: int = 24
) -> list[tuple[int, bytes]]:
    """The transmission damaged by ``channel``, cut into received chunks with receive times.

    The channel is applied per ``block`` of sent bytes, so that a received byte's time (its
    block's send times, interpolated) never drifts far from the truth.
    """
    rng = np.random.default_rng(seed)
    out = []
    for start in range(0, len(tx.wire), block):
        rx = channel.apply(tx.wire[start : start + block])
        times = tx.byte_us[start : start + block]
        scale = (len(times) - 1) / max(len(rx) - 1, 1)
        a = 0
        while a < len(rx):
            b = min(len(rx), a + int(rng.integers(1, max_chunk)))
            j = min(int(round((b - 1) * scale)), len(times) - 1)
            out.append((int(times[j]) + 2000, rx[a:b]))
            a = b
    return out


@dataclass
class Receiver:
    """Decoder + McuV2 driven by (time [us], bytes) chunks; collects what executes."""

    key: LinkKey
    options: McuV2Options = field(default_factory=McuV2Options)
    store: EepromCounterStore = field(default_factory=EepromCounterStore)
    now_us: int = 0

    def __post_init__(self) -> None:
        self.decoder = StreamDecoderV2()
        self.mcu = McuV2(self.key, self.options, self.store, self.now_us)
        self.applied: list[AppliedV2] = []

    def run(self, chunks: Iterable[tuple[int, bytes]]) -> list[AppliedV2]:
        start = len(self.applied)
        for t_us, data in chunks:
            for frame in self.decoder.feed(data):
                self.mcu.on_frame(frame, t_us)
            self.applied += self.mcu.tick(t_us)
        return self.applied[start:]

    def idle(self, until_us: int, step_us: int = 5000) -> list[AppliedV2]:
        """Tick without input up to ``until_us`` (lets the playout and the watchdog act)."""
        start = len(self.applied)
        t = self.mcu.next_event_us()
        while t <= until_us:
            self.applied += self.mcu.tick(t)
            t = min(t + step_us, max(self.mcu.next_event_us(), t + 1))
        self.applied += self.mcu.tick(until_us)
        return self.applied[start:]


@dataclass
class Verdict:
    executed: int = 0
    exact: int = 0
    reversal_holds: int = 0
    stop_steps: int = 0
    watchdog_holds: int = 0
    wrong: int = 0
    first_wrong: AppliedV2 | None = None


def judge(
    applied: Iterable[AppliedV2], frames: dict[int, tuple[FrameKind, tuple[int, ...]]]
) -> Verdict:
    """Match every executed step to the transmitted frames (see the module docstring)."""
    v = Verdict()
    last = (-1, -1)
    seen_stop: set[tuple[int, int]] = set()
    for a in applied:
        v.executed += 1
        if a.reason == Reason.WATCHDOG:
            v.watchdog_holds += a.directions == (0, 0, 0, 0)
            v.wrong += a.directions != (0, 0, 0, 0)
            continue
        sent = frames.get(a.counter)
        ok = sent is not None and 0 <= a.index < len(sent[1])
        if ok:
            kind, codes = sent
            ok = not (
                (a.reason == Reason.STOP and kind != FrameKind.STOP)
                or (a.reason == Reason.STEP and kind != FrameKind.STEPS)
            )
        if ok and kind == FrameKind.STEPS:
            ok = (a.counter, a.index) > last  # in order, never twice
            last = max(last, (a.counter, a.index))
        elif ok:
            ok = (a.counter, a.index) not in seen_stop
            seen_stop.add((a.counter, a.index))
        if ok and a.reason == Reason.REVERSAL:
            ok = a.directions == (0, 0, 0, 0)
            if kind == FrameKind.STEPS:
                v.reversal_holds += ok
            else:
                v.stop_steps += ok
        elif ok:
            ok = a.directions == DIRECTIONS_OF_CODE[codes[a.index]]
            v.exact += ok and a.reason == Reason.STEP
            v.stop_steps += ok and a.reason == Reason.STOP
        if not ok:
            v.wrong += 1
            v.first_wrong = v.first_wrong or a
    return v


def noisy_run(
    key: LinkKey, n_frames: int, channel: ChannelOptions, seed: int = 0
) -> tuple[Transmission, Receiver, Verdict, dict[str, int]]:
    """The error-injection experiment: transmit, damage, receive, judge."""
    tx = transmit(key, n_frames, seed=seed)
    noisy = NoisyChannel(channel)
    rx = Receiver(key)
    rx.run(through_channel(tx, noisy, seed + 1))
    rx.idle(int(tx.byte_us[-1]) + 2_000_000)
    return tx, rx, judge(rx.applied, tx.frames), dict(noisy.stats.__dict__)


def random_frames(n: int, seed: int) -> list[bytes]:
    """``n`` frames of random content: half random payload bytes of every valid length (COBS
    framed), half well-formed frames (random head, counter, fseq, steps or a stop body: age
    and runs) with a random tag, which reach the freshness and MAC checks."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        if k % 2:
            payload = rng.bytes(int(rng.integers(MIN_PAYLOAD, MAX_PAYLOAD + 1)))
        else:
            head = int(rng.integers(0, 256))
            ctr = int(rng.integers(0, 1 << 26)) << 6 | (head & 63)
            if head & 0x40:
                runs = int(rng.integers(0, 9))
                body = bytes(b for _ in range(runs) for b in (rng.integers(0, 81), 1))
                body = bytes([int(rng.integers(0, 256))]) + body if runs else b''  # the age
            else:
                body = pack_steps(rng.integers(0, 81, size=int(rng.integers(0, 11))).tolist())
            long = ctr.to_bytes(5, 'big') + rng.bytes(2) if head & 0x80 else b''
            payload = bytes([head]) + long + body + rng.bytes(4)
        out.append(cobs.encode(payload) + b'\0')
    return out


def frames_of(tx) -> list[bytes]:
    return [tx.wire[a:b] for a, b in tx.frame_spans]


def on_time(tx: Transmission, delay_us: int = 2000) -> list[tuple[int, bytes]]:
    """Each frame of ``tx`` received ``delay_us`` after its last byte left the transmitter."""
    return [(int(tx.byte_us[b - 1]) + delay_us, tx.wire[a:b]) for a, b in tx.frame_spans]


def end_us(tx: Transmission) -> int:
    """When the last byte of ``tx`` left the transmitter [us]."""
    return int(tx.byte_us[-1])


def deliver(rx: Receiver, frames: list[bytes], t0_us: int, dt_us: int = 30_000) -> int:
    rx.run((t0_us + k * dt_us, f) for k, f in enumerate(frames))
    return t0_us + len(frames) * dt_us
