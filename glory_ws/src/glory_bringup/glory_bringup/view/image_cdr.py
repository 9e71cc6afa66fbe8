"""A serialized sensor_msgs/Image read in place: the pixels as a view of the CDR bytes (no rclpy).

The viewer sends a camera frame as JPEG; ``rclpy.serialization.deserialize_message`` first
copies the 1.44 MB of an 800x600 frame into a Python array, which was a quarter of the
viewer's CPU on its camera channel. :func:`read_image` reads the CDR (XCDR1, either byte
order) field by field and leaves ``data`` a ``memoryview`` into the received bytes, with the
fields image conversion needs (``glory_vision.imageconv.image_to_bgr``). A message it cannot
read is an :class:`ImageCdrError` (the caller falls back to rclpy or refuses the frame).
"""

from __future__ import annotations

from dataclasses import dataclass
import struct


class ImageCdrError(ValueError):
    """Bytes that are not a serialized sensor_msgs/Image (says where it stopped)."""


@dataclass(frozen=True)
class Stamp:
    sec: int
    nanosec: int


@dataclass(frozen=True)
class Header:
    stamp: Stamp
    frame_id: str


@dataclass(frozen=True)
class ImageView:
    """sensor_msgs/Image's fields; ``data`` a view of the serialized bytes (not a copy)."""

    header: Header
    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: memoryview


class _Reader:
    def __init__(self, raw: bytes | memoryview) -> None:
        self.buf = memoryview(raw)
        if len(self.buf) < 4 or self.buf[0] != 0 or self.buf[1] not in (0, 1):
            raise ImageCdrError('not a CDR message (encapsulation header)')
        self.end = '<' if self.buf[1] == 1 else '>'
        self.pos = 4  # alignment counts from here

    def _align(self, n: int) -> None:
        self.pos += (-(self.pos - 4)) % n

    def u32(self, what: str) -> int:
        self._align(4)
        if self.pos + 4 > len(self.buf):
            raise ImageCdrError(f'cut short at {what}')
        (value,) = struct.unpack_from(self.end + 'I', self.buf, self.pos)
        self.pos += 4
        return value

    def u8(self, what: str) -> int:
        if self.pos >= len(self.buf):
            raise ImageCdrError(f'cut short at {what}')
        self.pos += 1
        return self.buf[self.pos - 1]

    def octets(self, what: str) -> memoryview:
        n = self.u32(what)
        if self.pos + n > len(self.buf):
            raise ImageCdrError(f'{what}: {n} bytes announced, {len(self.buf) - self.pos} left')
        view = self.buf[self.pos : self.pos + n]
        self.pos += n
        return view

    def string(self, what: str) -> str:
        text = bytes(self.octets(what))
        if not text.endswith(b'\0'):
            raise ImageCdrError(f'{what}: string without its terminating NUL')
        return text[:-1].decode('utf-8', errors='replace')


def read_image(raw: bytes | memoryview) -> ImageView:
    """The fields of a serialized sensor_msgs/Image (``data`` a view into ``raw``)."""
    r = _Reader(raw)
    sec = r.u32('header.stamp.sec')
    sec = sec - (1 << 32) if sec >= 1 << 31 else sec  # int32
    nanosec = r.u32('header.stamp.nanosec')
    frame_id = r.string('header.frame_id')
    height, width = r.u32('height'), r.u32('width')
    encoding = r.string('encoding')
    is_bigendian = r.u8('is_bigendian')
    step = r.u32('step')
    data = r.octets('data')
    return ImageView(
        Header(Stamp(sec, nanosec), frame_id), height, width, encoding, is_bigendian, step, data
    )
