"""Glory radio protocol, version 1: framing of per-step motor commands over a one-way link.

Pure Python (no rclpy), written so that the receiving side ports to C line by line. The byte
layout, the reasoning behind every field and the byte budget are in
``docs/radio_protocol.md``; the summary:

- A *status* is the four motor directions (paper Sec. 5.4: -1, 0, 1 for spokes 1..4) packed
  as base-3 trits into one byte: ``code = sum((d_i + 1) * 3**i)``, 0..80 (all hold = 40).
  ``HEARTBEAT_CODE`` (0xFF) is the link-alive frame: no step, motors held.
- A *payload* is ``seq`` (1 byte, mod 256), the status code, with ``history = 1`` the
  previous frame's code, then the CRC (CRC-16/CCITT-FALSE or CRC-32, big-endian) over the
  protocol version byte followed by those bytes. The version byte is not transmitted
  (an implicit "data ID", as in AUTOSAR E2E): a decoder of another version rejects every
  frame as a CRC error and the microcontroller's watchdog holds the motors.
- On the wire each payload is COBS-encoded and terminated by one 0x00 delimiter, so a
  receiver resynchronises at the next 0x00 after any error.
"""

from __future__ import annotations

import binascii
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from cobs import cobs

PROTOCOL_VERSION = 1
DELIMITER = b'\x00'
HEARTBEAT_CODE = 0xFF
MAX_STATUS_CODE = 80
HOLD_CODE = 40  # all four motors 0
SEQ_MODULO = 256
CRC_BYTES = {'crc16': 2, 'crc32': 4}
DIRECTIONS = (-1, 0, 1)
# Start + 8 data + stop bits per byte on an 8N1 asynchronous link.
BITS_PER_BYTE_8N1 = 10

_CRC16_INIT = binascii.crc_hqx(bytes([PROTOCOL_VERSION]), 0xFFFF)
_CRC32_INIT = binascii.crc32(bytes([PROTOCOL_VERSION]))
_POW3 = (1, 3, 9, 27)
DIRECTIONS_OF_CODE = tuple(
    tuple((code // p) % 3 - 1 for p in _POW3) for code in range(MAX_STATUS_CODE + 1)
)
CODE_OF = {dirs: code for code, dirs in enumerate(DIRECTIONS_OF_CODE)}  # directions tuple -> code
_VALID_CODE = tuple(c <= MAX_STATUS_CODE or c == HEARTBEAT_CODE for c in range(256))


class FrameError(ValueError):
    """A received byte segment that is not a valid frame; ``reason`` names the check."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f'{reason}: {detail}')
        self.reason = reason


def pack_status(directions: Sequence[int]) -> int:
    """Pack four motor directions (each -1, 0 or 1; spoke 1 first) into a code 0..80.

    Raises ValueError naming the offending spoke when a direction is not -1, 0 or 1.
    """
    if len(directions) != 4:
        raise ValueError(f'a status has 4 motor directions, got {len(directions)}')
    code = 0
    for i, d in enumerate(directions):
        if d not in DIRECTIONS:
            raise ValueError(f'direction of spoke {i + 1} is {d!r}; allowed: -1, 0, 1')
        code += (int(d) + 1) * _POW3[i]
    return code


def unpack_status(code: int) -> tuple[int, int, int, int]:
    """Directions (spoke 1..4) of a status code 0..80; ValueError for any other value."""
    if not 0 <= code <= MAX_STATUS_CODE:
        raise ValueError(f'status code {code} outside 0..{MAX_STATUS_CODE}')
    return DIRECTIONS_OF_CODE[code]


@dataclass(frozen=True)
class LinkProfile:
    """Options of the frame format; both ends of a link must use the same ``crc``/``history``.

    crc: 'crc16' (CRC-16/CCITT-FALSE, 2 bytes) or 'crc32' (CRC-32/ISO-HDLC, 4 bytes).
    history: 0, or 1 to repeat the previous frame's status code in each frame (one lost frame
        is recovered by the next one).
    repeat: how many times the transmitter sends each frame (1..3); the receiver drops the
        copies as duplicates. Transmit side only.
    """

    crc: str = 'crc16'
    history: int = 0
    repeat: int = 1

    def __post_init__(self) -> None:
        if self.crc not in CRC_BYTES:
            raise ValueError(f"crc must be one of {sorted(CRC_BYTES)}, got '{self.crc}'")
        if self.history not in (0, 1):
            raise ValueError(f'history must be 0 or 1, got {self.history}')
        if self.repeat not in (1, 2, 3):
            raise ValueError(f'repeat must be 1, 2 or 3, got {self.repeat}')

    @property
    def payload_len(self) -> int:
        """Bytes of a decoded frame: seq, status code(s), CRC."""
        return 2 + self.history + CRC_BYTES[self.crc]

    @property
    def encoded_len(self) -> int:
        """Bytes between two delimiters: COBS adds one byte to payloads under 254 bytes."""
        return self.payload_len + 1

    @property
    def wire_len(self) -> int:
        """Bytes on the wire per frame, delimiter included."""
        return self.encoded_len + 1

    @property
    def bytes_per_step(self) -> int:
        """Bytes on the wire per commanded step, repetitions included."""
        return self.wire_len * self.repeat

    def max_rate(self, link_bitrate: float = 6200.0, bits_per_byte: int = 10) -> float:
        """Highest sustainable command rate [steps/s] at ``link_bitrate`` [bit/s]."""
        return link_bitrate / bits_per_byte / self.bytes_per_step


@dataclass(frozen=True)
class Frame:
    """One decoded frame: link sequence number and status codes (this frame's first)."""

    seq: int
    codes: tuple[int, ...]

    @property
    def heartbeat(self) -> bool:
        return self.codes[0] == HEARTBEAT_CODE

    @property
    def directions(self) -> tuple[int, int, int, int] | None:
        """Directions of this frame's step, or None for a heartbeat."""
        return None if self.heartbeat else DIRECTIONS_OF_CODE[self.codes[0]]


def crc_bytes(profile: LinkProfile, data: bytes) -> bytes:
    """CRC of ``data`` (seeded with the protocol version byte), big-endian."""
    if profile.crc == 'crc16':
        return binascii.crc_hqx(data, _CRC16_INIT).to_bytes(2, 'big')
    return binascii.crc32(data, _CRC32_INIT).to_bytes(4, 'big')


def build_payload(frame: Frame, profile: LinkProfile) -> bytes:
    """The decoded (pre-COBS) bytes of ``frame``."""
    if len(frame.codes) != 1 + profile.history:
        raise ValueError(f'profile history={profile.history} needs {1 + profile.history} codes')
    for c in frame.codes:
        if not (0 <= c < 256 and _VALID_CODE[c]):
            raise ValueError(f'status code {c} is neither 0..80 nor HEARTBEAT_CODE')
    body = bytes((frame.seq % SEQ_MODULO, *frame.codes))
    return body + crc_bytes(profile, body)


def encode_frame(frame: Frame, profile: LinkProfile) -> bytes:
    """Wire bytes of one frame: COBS(payload) + 0x00 (not repeated)."""
    return cobs.encode(build_payload(frame, profile)) + DELIMITER


def parse_payload(payload: bytes, profile: LinkProfile) -> Frame:
    """Check and parse a decoded payload; raises FrameError('length'|'crc'|'code')."""
    n = profile.payload_len
    if len(payload) != n:
        raise FrameError('length', f'{len(payload)} bytes, expected {n}')
    body = payload[: n - CRC_BYTES[profile.crc]]
    if crc_bytes(profile, body) != payload[len(body) :]:
        raise FrameError('crc', 'checksum mismatch')
    codes = tuple(body[1:])
    for c in codes:
        if not _VALID_CODE[c]:
            raise FrameError('code', f'status code {c} invalid')
    return Frame(body[0], codes)


@dataclass
class DecoderStats:
    """Counters of a StreamDecoder (bytes, good frames, rejected segments by reason)."""

    bytes_in: int = 0
    frames_ok: int = 0
    length: int = 0
    cobs: int = 0
    crc: int = 0
    code: int = 0

    @property
    def rejected(self) -> int:
        return self.length + self.cobs + self.crc + self.code

    def as_dict(self) -> dict[str, int]:
        return {
            'bytes_in': self.bytes_in,
            'frames_ok': self.frames_ok,
            'rejected_length': self.length,
            'rejected_cobs': self.cobs,
            'rejected_crc': self.crc,
            'rejected_code': self.code,
        }


class Segmenter:
    """Splits a byte stream at 0x00 delimiters (both protocol versions).

    ``feed`` yields ``(length, segment)`` for every non-empty segment completed by a delimiter
    in the data; a segment longer than ``limit`` is counted but not stored (its bytes are
    truncated), so the buffer never exceeds ``limit`` bytes, as on the microcontroller.
    """

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self._buf = bytearray()
        self._seg_len = 0

    def feed(self, data: bytes):
        start = 0
        while True:
            end = data.find(0, start)
            if end < 0:
                chunk = data[start:]
                self._seg_len += len(chunk)
                if self._seg_len <= self.limit:
                    self._buf += chunk
                return
            chunk = data[start:end]
            seg_len = self._seg_len + len(chunk)
            if seg_len:
                yield seg_len, (bytes(self._buf) + chunk if self._buf else chunk)
            self._buf.clear()
            self._seg_len = 0
            start = end + 1


@dataclass
class StreamDecoder:
    """Receiver: feed it arbitrary byte chunks, get back the valid frames.

    State machine (as on the microcontroller): collect bytes into a buffer of
    ``profile.encoded_len`` bytes; a byte that does not fit marks the segment as too long;
    at each 0x00 the segment is checked (length, COBS structure, CRC, status codes) and
    the buffer is reset. Empty segments (consecutive delimiters) are ignored. Nothing
    that fails a check is ever returned.
    """

    profile: LinkProfile = field(default_factory=LinkProfile)
    stats: DecoderStats = field(default_factory=DecoderStats)

    def __post_init__(self) -> None:
        self._segments = Segmenter(self.profile.encoded_len)

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        """Consume ``data``; return the frames completed by delimiters in it, in order."""
        data = bytes(data)
        self.stats.bytes_in += len(data)
        frames: list[Frame] = []
        limit = self.profile.encoded_len
        for seg_len, segment in self._segments.feed(data):
            if seg_len != limit:
                self.stats.length += 1
            elif (frame := self._check(segment)) is not None:
                frames.append(frame)
        return frames

    def _check(self, segment: bytes) -> Frame | None:
        try:
            payload = cobs.decode(segment)
        except cobs.DecodeError:
            self.stats.cobs += 1
            return None
        try:
            frame = parse_payload(payload, self.profile)
        except FrameError as err:
            setattr(self.stats, err.reason, getattr(self.stats, err.reason) + 1)
            return None
        self.stats.frames_ok += 1
        return frame


class FrameEncoder:
    """Transmitter: turns steps and heartbeats into wire bytes, numbering frames mod 256."""

    def __init__(self, profile: LinkProfile | None = None, start_seq: int = 0) -> None:
        self.profile = profile or LinkProfile()
        self.seq = start_seq % SEQ_MODULO
        self._last_code = HEARTBEAT_CODE  # nothing sent before: "no step"

    def code(self, code: int) -> bytes:
        """Wire bytes for a frame carrying status ``code`` (0..80 or HEARTBEAT_CODE)."""
        if not (0 <= code < 256 and _VALID_CODE[code]):
            raise ValueError(f'status code {code} is neither 0..80 nor HEARTBEAT_CODE')
        return self._emit(code)

    def _emit(self, code: int) -> bytes:
        codes = (code, self._last_code) if self.profile.history else (code,)
        wire = encode_frame(Frame(self.seq, codes), self.profile)
        self.seq = (self.seq + 1) % SEQ_MODULO
        self._last_code = code
        return wire * self.profile.repeat

    def step(self, directions: Sequence[int]) -> bytes:
        """Wire bytes for one step; ValueError (nothing consumed) on a bad direction."""
        return self._emit(pack_status(directions))

    def heartbeat(self) -> bytes:
        """Wire bytes for a heartbeat (link alive, no step, motors held)."""
        return self._emit(HEARTBEAT_CODE)


def encode_steps(steps: Iterable[Sequence[int]], profile: LinkProfile | None = None) -> bytes:
    """Wire bytes for a sequence of steps from a fresh encoder (for tools and tests)."""
    enc = FrameEncoder(profile)
    return b''.join(enc.step(s) for s in steps)
