"""Glory radio protocol, version 2: authenticated, fresh, replay-proof frames of several steps.

Pure Python (no rclpy), written so that the receiving side ports to C line by line
(``firmware/glory_rx2.c``). The specification and the reasoning are in
``docs/radio_protocol.md`` (part I); the summary:

- A frame is ``COBS(payload) 0x00``, as in version 1. The payload is
  ``head | [counter, 5 bytes | fseq, 2 bytes: long frames only] | body | MAC (4 bytes)``.
- The **counter is the base station's time**: 40 bits of ``COUNTER_TICK_US`` (10 ms) since
  1970-01-01 UTC, and above the previous frame's (``max(last + 1, now)``), so every frame is
  bound to the time it was sent (as AUTOSAR SecOC's freshness values) and the receiver refuses
  one that lags its own clock (``glory_radio.robot_clock``).
- ``head``: bit 7 = long (the full counter follows), bit 6 = stop-sequence frame, bits 5..0 =
  the counter's low 6 bits. A short frame's counter is reconstructed by the receiver as the
  smallest value above the last accepted one with those low bits. ``fseq`` (long frames) is
  the number of frames sent, mod 2^16: the receiver counts the frames it lost between two
  long frames (the loss-rate watchdog, ``glory_radio.loss``).
- A steps body packs 1..10 status codes (0..80, paper Sec. 5.4) in base 82 (digit 81 pads the
  last group), 5 steps per 4 bytes; an empty body is a heartbeat.
- A stop body is the sequence's age when the frame was sent (1 byte, 10 ms ticks from its
  computation to the frame's counter, at most 2.55 s) and up to 8 runs ``(status code,
  count 1..255)``; an empty one clears the stop sequence. The robot judges the sequence's
  age from ``counter - age``: when it was computed, not when it was sent.
- MAC = keyed BLAKE2s with a 4-byte digest (RFC 7693; ``hashlib.blake2s``) under the
  128-bit link key, over ``version (2) | counter (5 bytes, big-endian) | head | [fseq] | body``:
  the full counter is authenticated even when only its low bits are sent.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
import enum
import hashlib
import hmac

from cobs import cobs
from glory_msgs.msg import StopSequence

from glory_radio.keys import LinkKey
from glory_radio.protocol import (
    CODE_OF,
    DELIMITER,
    MAX_STATUS_CODE,
    LinkProfile,
    Segmenter,
    parse_payload,
)

PROTOCOL_VERSION_V2 = 2
MAC_BYTES = 4
COUNTER_BYTES = 5
COUNTER_MAX = (1 << 40) - 1
COUNTER_TICK_US = 10_000  # one counter step: 10 ms of the base station's clock
# A counter this close to the top is exhausted: the receiver refuses everything ("rekey"),
# the bridge stops before it (2^16 ticks = 11 minutes; the 40-bit clock ends in 2318).
COUNTER_TOP_WINDOW = 1 << 16
FSEQ_BYTES = 2
FSEQ_MOD = 1 << 16
LOW_BITS = 6
LOW_MASK = (1 << LOW_BITS) - 1
HEAD_LONG = 0x80
HEAD_STOP = 0x40
PAD_DIGIT = 81  # base-82 digit for "no step" (padding of the last group only)
BASE = 82
GROUP_STEPS = 5  # 82^5 < 2^32
GROUP_BYTES = 4
MAX_BATCH = 10  # steps per frame: two groups, 8 bytes
# the shared contract (glory_msgs/StopSequence, also the firmware's GRX2_ defines)
MAX_STOP_RUNS = StopSequence.MAX_RUNS
MAX_STOP_STEPS = StopSequence.MAX_STEPS
MAX_STOP_RUN_LENGTH = StopSequence.MAX_RUN_LENGTH
LONG_FIELDS = COUNTER_BYTES + FSEQ_BYTES  # what a long frame adds: 7 bytes
STOP_AGE_BYTES = 1  # a stop body's first byte: the sequence's age at sending, in ticks
STOP_AGE_MAX = 255  # ticks (2.55 s: a sequence that old is stale for any robot setting)
MIN_PAYLOAD = 1 + MAC_BYTES
MAX_PAYLOAD = 1 + LONG_FIELDS + STOP_AGE_BYTES + 2 * MAX_STOP_RUNS + MAC_BYTES  # 29
# Bytes of the last group for 1..5 steps, and steps a last group of 1..4 bytes can carry.
_LAST_GROUP_BYTES = (0, 1, 2, 3, 4, 4)
_LAST_GROUP_CAP = (0, 1, 2, 3, 5)
# Every v1 profile (crc16/crc32, history 0/1) has its own segment length (5..8 bytes): a
# segment of one of those lengths that is a valid v1 frame of that profile is counted as v1.
V1_PROFILE_OF_LENGTH = {
    p.encoded_len: p
    for p in (LinkProfile(crc=c, history=h) for c in ('crc16', 'crc32') for h in (0, 1))
}


class FrameKind(enum.IntEnum):
    """What a v2 frame carries."""

    STEPS = 0  # 1..10 steps, or none (heartbeat)
    STOP = 1  # the stop sequence (runs), or none (clear it)


class FrameV2Error(ValueError):
    """A segment that is not a well-formed v2 frame; ``reason`` names the check."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f'{reason}: {detail}')
        self.reason = reason


def mac(key: LinkKey, counter: int, head: int, body: bytes, fseq: int | None = None) -> bytes:
    """The 4-byte MAC of a frame: keyed BLAKE2s-32 over version, full counter (0..2^40-1),
    head, the frame sequence (long frames) and the body."""
    ctr = counter.to_bytes(COUNTER_BYTES, 'big')
    seq = b'' if fseq is None else fseq.to_bytes(FSEQ_BYTES, 'big')
    msg = bytes((PROTOCOL_VERSION_V2,)) + ctr + bytes((head,)) + seq + body
    return hashlib.blake2s(msg, digest_size=MAC_BYTES, key=key.secret).digest()


def tag_ok(key: LinkKey, frame: FrameV2, counter: int) -> bool:
    """True when ``frame``'s tag is the MAC for ``counter`` (compared in constant time)."""
    return hmac.compare_digest(mac(key, counter, frame.head, frame.body, frame.fseq), frame.tag)


def counter_time_us(counter: int) -> int:
    """The base station's time a counter stands for [us since 1970-01-01 UTC]."""
    return counter * COUNTER_TICK_US


# --------------------------------------------------------------------------- step packing


def steps_field_len(n: int) -> int:
    """Bytes of the packed field of ``n`` steps (0..10)."""
    if not 0 <= n <= MAX_BATCH:
        raise ValueError(f'a frame carries 0..{MAX_BATCH} steps, got {n}')
    full, rest = divmod(n, GROUP_STEPS)
    if rest == 0 and full:
        full, rest = full - 1, GROUP_STEPS
    return GROUP_BYTES * full + _LAST_GROUP_BYTES[rest]


def pack_steps(codes: Sequence[int]) -> bytes:
    """Pack status codes (0..80) in base 82, 5 per 4 bytes, little-endian groups."""
    n = len(codes)
    steps_field_len(n)
    out = bytearray()
    for start in range(0, n, GROUP_STEPS):
        group = list(codes[start : start + GROUP_STEPS])
        for c in group:
            if not 0 <= c <= MAX_STATUS_CODE:
                raise ValueError(f'status code {c} outside 0..{MAX_STATUS_CODE}')
        nbytes = _LAST_GROUP_BYTES[len(group)]
        cap = _LAST_GROUP_CAP[nbytes]
        group += [PAD_DIGIT] * (cap - len(group))
        value = 0
        for c in reversed(group):
            value = value * BASE + c
        out += value.to_bytes(nbytes, 'little')
    return bytes(out)


def unpack_steps(data: bytes) -> tuple[int, ...]:
    """Status codes of a packed steps field; FrameV2Error('code') when not canonical."""
    length = len(data)
    if length == 0:
        return ()
    if length > 2 * GROUP_BYTES:
        raise FrameV2Error('length', f'steps field of {length} bytes (at most 8)')
    codes: list[int] = []
    pos = 0
    while pos < length:
        nbytes = min(GROUP_BYTES, length - pos)
        last = pos + nbytes == length
        if not last and nbytes != GROUP_BYTES:
            raise FrameV2Error('length', 'short group before the last')
        value = int.from_bytes(data[pos : pos + nbytes], 'little')
        cap = _LAST_GROUP_CAP[nbytes] if last else GROUP_STEPS
        digits = []
        for _ in range(cap):
            value, d = divmod(value, BASE)
            digits.append(d)
        if value:
            raise FrameV2Error('code', 'packed value out of range')
        while digits and digits[-1] == PAD_DIGIT:
            digits.pop()
        # Only a last group of 4 bytes carries padding, and exactly one (4 steps).
        if len(digits) != cap and not (last and nbytes == GROUP_BYTES and len(digits) == 4):
            raise FrameV2Error('code', 'padding where a step belongs')
        if PAD_DIGIT in digits:
            raise FrameV2Error('code', 'padding inside a group')
        codes += digits
        pos += nbytes
    return tuple(codes)


def pack_stop(codes: Sequence[int], age: int = 0) -> bytes:
    """Stop body: the age (ticks from the sequence's computation to the frame's counter,
    0..255) and the run-length (code, count) pairs, at most 8 runs, 500 steps; no codes:
    the empty body (clear)."""
    if len(codes) > MAX_STOP_STEPS:
        raise ValueError(f'a stop sequence has at most {MAX_STOP_STEPS} steps, got {len(codes)}')
    if not 0 <= age <= STOP_AGE_MAX:
        raise ValueError(f'stop sequence age {age} ticks outside 0..{STOP_AGE_MAX}')
    runs: list[list[int]] = []
    for c in codes:
        if not 0 <= c <= MAX_STATUS_CODE:
            raise ValueError(f'status code {c} outside 0..{MAX_STATUS_CODE}')
        if runs and runs[-1][0] == c and runs[-1][1] < MAX_STOP_RUN_LENGTH:
            runs[-1][1] += 1
        else:
            runs.append([c, 1])
    if len(runs) > MAX_STOP_RUNS:
        raise ValueError(
            f'a stop sequence has at most {MAX_STOP_RUNS} runs of equal statuses, got {len(runs)}'
        )
    if not runs:
        return b''
    return bytes((age, *(b for run in runs for b in run)))


def unpack_stop(body: bytes) -> tuple[int, ...]:
    """The expanded status codes of a stop body (`stop_age` has its age); FrameV2Error when
    malformed."""
    if body and (len(body) % 2 == 0 or len(body) > STOP_AGE_BYTES + 2 * MAX_STOP_RUNS):
        raise FrameV2Error('length', f'stop body of {len(body)} bytes')
    codes: list[int] = []
    for i in range(STOP_AGE_BYTES, len(body), 2):
        code, count = body[i], body[i + 1]
        if code > MAX_STATUS_CODE or count == 0:
            raise FrameV2Error('code', f'stop run ({code}, {count}) invalid')
        codes += [code] * count
    if len(codes) > MAX_STOP_STEPS:
        raise FrameV2Error('code', f'stop sequence of {len(codes)} steps')
    return tuple(codes)


def stop_age(body: bytes) -> int:
    """The age (ticks) a well-formed stop body carries: from the sequence's computation to
    the frame's counter (0 for a clear)."""
    return body[0] if body else 0


# --------------------------------------------------------------------------- frames


@dataclass(frozen=True)
class FrameV2:
    """A well-formed (not yet authenticated) v2 frame.

    ``counter`` is the full counter of a long frame, None for a short one (the receiver
    reconstructs it from ``head``'s low bits); ``fseq`` the frame sequence of a long frame.
    ``codes``: the steps, or the expanded stop sequence; ``age``: a stop sequence's age when
    the frame was sent, ticks (its computation is at ``counter - age``).
    """

    head: int
    counter: int | None
    fseq: int | None
    body: bytes
    tag: bytes
    codes: tuple[int, ...]
    age: int = 0

    @property
    def long(self) -> bool:
        return bool(self.head & HEAD_LONG)

    @property
    def kind(self) -> FrameKind:
        return FrameKind.STOP if self.head & HEAD_STOP else FrameKind.STEPS

    @property
    def low(self) -> int:
        return self.head & LOW_MASK


def build_payload(
    key: LinkKey, counter: int, kind: FrameKind, long: bool, body: bytes, fseq: int = 0
) -> bytes:
    """Decoded (pre-COBS) bytes of one frame (``fseq``: sent in long frames only)."""
    if not 0 <= counter <= COUNTER_MAX:
        raise ValueError(f'counter {counter} outside 0..2^40-1')
    head = (HEAD_LONG if long else 0) | (HEAD_STOP if kind == FrameKind.STOP else 0)
    head |= counter & LOW_MASK
    seq = fseq % FSEQ_MOD if long else None
    fields = (
        counter.to_bytes(COUNTER_BYTES, 'big') + seq.to_bytes(FSEQ_BYTES, 'big') if long else b''
    )
    return bytes((head,)) + fields + body + mac(key, counter, head, body, seq)


def parse_payload_v2(payload: bytes) -> FrameV2:
    """Check the structure of a decoded payload (not its MAC); FrameV2Error names the check."""
    n = len(payload)
    if not MIN_PAYLOAD <= n <= MAX_PAYLOAD:
        raise FrameV2Error('length', f'{n} bytes, expected {MIN_PAYLOAD}..{MAX_PAYLOAD}')
    head = payload[0]
    pos = 1
    counter = fseq = None
    if head & HEAD_LONG:
        if n < MIN_PAYLOAD + LONG_FIELDS:
            raise FrameV2Error('length', f'long frame of {n} bytes')
        counter = int.from_bytes(payload[1 : 1 + COUNTER_BYTES], 'big')
        if counter & LOW_MASK != head & LOW_MASK:
            raise FrameV2Error('format', 'counter low bits differ from the head')
        pos = 1 + LONG_FIELDS
        fseq = int.from_bytes(payload[1 + COUNTER_BYTES : pos], 'big')
    body = payload[pos : n - MAC_BYTES]
    stop = bool(head & HEAD_STOP)
    codes = unpack_stop(body) if stop else unpack_steps(body)
    age = stop_age(body) if stop else 0
    return FrameV2(head, counter, fseq, bytes(body), payload[n - MAC_BYTES :], codes, age)


@dataclass
class DecoderStatsV2:
    """Counters of a StreamDecoderV2 (bytes, well-formed frames, rejected segments by reason)."""

    bytes_in: int = 0
    frames_wellformed: int = 0
    length: int = 0
    cobs: int = 0
    format: int = 0
    code: int = 0
    v1_frames: int = 0  # segments that are valid protocol v1 frames (a v1 transmitter)

    @property
    def rejected(self) -> int:
        return self.length + self.cobs + self.format + self.code

    def as_dict(self) -> dict[str, int]:
        return {
            'bytes_in': self.bytes_in,
            'frames_wellformed': self.frames_wellformed,
            'rejected_length': self.length,
            'rejected_cobs': self.cobs,
            'rejected_format': self.format,
            'rejected_code': self.code,
            'v1_frames_seen': self.v1_frames,
        }


@dataclass
class StreamDecoderV2:
    """Receiver framing: feed arbitrary byte chunks, get the well-formed v2 frames.

    As the v1 decoder: a buffer of at most ``MAX_PAYLOAD + 1`` encoded bytes, checked at each
    0x00 (length, COBS, structure). Authentication is the microcontroller's
    (``glory_radio.mcu_v2``), because a short frame's counter depends on its state.
    """

    stats: DecoderStatsV2 = field(default_factory=DecoderStatsV2)

    def __post_init__(self) -> None:
        self._segments = Segmenter(MAX_PAYLOAD + 1)

    def feed(self, data: bytes | bytearray | memoryview) -> list[FrameV2]:
        data = bytes(data)
        self.stats.bytes_in += len(data)
        frames: list[FrameV2] = []
        for seg_len, segment in self._segments.feed(data):
            if seg_len in V1_PROFILE_OF_LENGTH:
                self._count_v1(segment, V1_PROFILE_OF_LENGTH[seg_len])
            if MIN_PAYLOAD + 1 <= seg_len <= MAX_PAYLOAD + 1:
                if (frame := self._check(segment)) is not None:
                    frames.append(frame)
            else:
                self.stats.length += 1
        return frames

    def _count_v1(self, segment: bytes, profile: LinkProfile) -> None:
        """Count a segment that is a valid v1 frame (any profile): a v1 transmitter."""
        try:
            parse_payload(cobs.decode(segment), profile)
        except (cobs.DecodeError, ValueError):
            return
        self.stats.v1_frames += 1

    def _check(self, segment: bytes) -> FrameV2 | None:
        try:
            payload = cobs.decode(segment)
        except cobs.DecodeError:
            self.stats.cobs += 1
            return None
        try:
            frame = parse_payload_v2(payload)
        except FrameV2Error as err:
            setattr(self.stats, err.reason, getattr(self.stats, err.reason) + 1)
            return None
        self.stats.frames_wellformed += 1
        return frame


class FrameEncoderV2:
    """Transmitter: numbers frames with ``next_counter`` (a callable returning the next counter,
    the base station's time: ``nvstore.TxCounter``) and counts them (``fseq``, mod 2^16).

    ``last_counter`` is the counter of the last frame; ``long_needed(c)`` tells whether a short
    frame with counter ``c`` could be reconstructed by the receiver (at most 63 ticks after the
    previous frame), so the framer sends a long one otherwise.
    """

    def __init__(self, key: LinkKey, next_counter: Callable[[], int]) -> None:
        self.key = key
        self._next = next_counter
        self.fseq = 0
        self.last_counter: int | None = None
        self.last_long = False

    def encode(self, kind: FrameKind, codes: Sequence[int], long: bool, age: int = 0) -> bytes:
        """Wire bytes of one frame of ``kind`` carrying ``codes`` (steps or stop sequence;
        ``age``: a stop sequence's age now, ticks)."""
        body = pack_stop(codes, age) if kind == FrameKind.STOP else pack_steps(codes)
        counter = self._next()
        long = long or self.long_needed(counter)
        self.fseq = (self.fseq + 1) % FSEQ_MOD
        self.last_counter, self.last_long = counter, long
        payload = build_payload(self.key, counter, kind, long, body, self.fseq)
        return cobs.encode(payload) + DELIMITER

    def long_needed(self, counter: int) -> bool:
        """A short frame would be ambiguous: more than 63 ticks since the previous frame."""
        return self.last_counter is None or counter - self.last_counter > LOW_MASK

    def steps(self, steps: Sequence[Sequence[int]], long: bool = False) -> bytes:
        """Wire bytes of a frame of 0..10 steps (each four directions; none = heartbeat)."""
        return self.encode(FrameKind.STEPS, [code_of(s) for s in steps], long)

    def stop(self, steps: Sequence[Sequence[int]], long: bool = False, age: int = 0) -> bytes:
        """Wire bytes of a stop-sequence frame (no steps: clear the stop sequence), the
        sequence ``age`` ticks old (since its computation)."""
        return self.encode(FrameKind.STOP, [code_of(s) for s in steps], long, age)


def code_of(directions: Sequence[int]) -> int:
    """Status code of four directions; ValueError naming the problem."""
    key = tuple(int(d) for d in directions)
    if len(key) != 4 or key not in CODE_OF:
        raise ValueError(f'directions {list(directions)} are not four values in {{-1, 0, 1}}')
    return CODE_OF[key]


def wire_len(kind: FrameKind, n_codes: int, long: bool, stop_runs: int = 0) -> int:
    """Bytes on the wire of a frame (COBS adds one byte below 254, plus the delimiter)."""
    stop = STOP_AGE_BYTES + 2 * stop_runs if stop_runs else 0
    body = stop if kind == FrameKind.STOP else steps_field_len(n_codes)
    return 1 + (LONG_FIELDS if long else 0) + body + MAC_BYTES + 2
