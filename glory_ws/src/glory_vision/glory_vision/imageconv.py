"""sensor_msgs/Image <-> numpy without cv_bridge, the one image conversion (no ROS imports).

It works on the message's fields, so an rclpy message, a rosbags one or plain values do.
:data:`ENCODINGS` is the one table of encodings a frame is turned into BGR from: bgr8 (a
zero-copy view), rgb8, bgra8, rgba8 (converted) and mono8 (grey, only where a caller says
``allow_mono``: the tracker needs colour and refuses it, the live view and the mission video
show it). Everything else is refused with :class:`EncodingError`.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

__all__ = [
    'ENCODINGS',
    'MONO_ENCODINGS',
    'SUPPORTED_ENCODINGS',
    'EncodingError',
    'bgr_to_fields',
    'fields_to_bgr',
    'image_to_bgr',
]

#: Channels per pixel of each encoding turned into BGR, and the OpenCV conversion (None: bgr8).
ENCODINGS: dict[str, tuple[int, int | None]] = {
    'bgr8': (3, None),
    'rgb8': (3, cv2.COLOR_RGB2BGR),
    'bgra8': (4, cv2.COLOR_BGRA2BGR),
    'rgba8': (4, cv2.COLOR_RGBA2BGR),
    'mono8': (1, cv2.COLOR_GRAY2BGR),
}
MONO_ENCODINGS = ('mono8',)
#: The colour encodings (what the tracker accepts).
SUPPORTED_ENCODINGS = tuple(e for e in ENCODINGS if e not in MONO_ENCODINGS)


class EncodingError(ValueError):
    """An image that cannot be converted to BGR (encoding, size or data length)."""


def _check_encoding(encoding: str, allow_mono: bool) -> str:
    enc = str(encoding).strip().lower()
    accepted = tuple(ENCODINGS) if allow_mono else SUPPORTED_ENCODINGS
    if enc not in accepted:
        hint = ' (a mono image has no colour to find the blue ball in)' if 'mono' in enc else ''
        raise EncodingError(
            f'image encoding {encoding!r} is not supported{hint}; publish one of '
            f'{", ".join(accepted)}'
        )
    return enc


def _as_bytes(data: Any) -> np.ndarray:
    try:
        if isinstance(data, np.ndarray):
            return data.reshape(-1).view(np.uint8)
        if isinstance(data, (list, tuple)):
            return np.asarray(data, dtype=np.uint8)
        return np.frombuffer(memoryview(data).cast('B'), dtype=np.uint8)
    except (TypeError, ValueError) as exc:
        raise EncodingError(
            f'image data of type {type(data).__name__} is not bytes: {exc}'
        ) from exc


def fields_to_bgr(
    encoding: str,
    height: int,
    width: int,
    step: int,
    data: Any,
    *,
    allow_mono: bool = False,
    writable: bool = False,
) -> np.ndarray:
    """BGR uint8 (height, width, 3) image from sensor_msgs/Image fields.

    ``data`` may be bytes, a bytearray, an array.array or a numpy uint8 array (as rclpy gives
    it). Rows may be padded (step > width * channels). ``allow_mono``: mono8 becomes grey BGR
    instead of an error. ``writable``: a C-contiguous array of its own to draw on (bgr8 is
    otherwise a view of ``data``). Raises EncodingError.
    """
    enc = _check_encoding(encoding, allow_mono)
    ch, conversion = ENCODINGS[enc]
    height, width, step = int(height), int(width), int(step)
    if height <= 0 or width <= 0:
        raise EncodingError(f'empty image: {width}x{height}')
    if step < width * ch:
        raise EncodingError(f'step {step} < width * channels = {width * ch}')
    buf = _as_bytes(data)
    if buf.size < step * height:
        raise EncodingError(
            f'image data has {buf.size} bytes, expected step * height = {step * height}'
        )
    img = buf[: step * height].reshape(height, step)[:, : width * ch].reshape(height, width, ch)
    if conversion is not None:
        return cv2.cvtColor(img, conversion)  # a new array
    return np.array(img, order='C') if writable else img


def image_to_bgr(msg: Any, *, allow_mono: bool = False, writable: bool = False) -> np.ndarray:
    """:func:`fields_to_bgr` of a message with sensor_msgs/Image's fields (rclpy or rosbags)."""
    return fields_to_bgr(
        msg.encoding,
        msg.height,
        msg.width,
        msg.step,
        msg.data,
        allow_mono=allow_mono,
        writable=writable,
    )


def bgr_to_fields(img: np.ndarray) -> dict[str, Any]:
    """sensor_msgs/Image fields (bgr8) of a BGR uint8 image: height, width, encoding, step,
    is_bigendian, data."""
    img = np.ascontiguousarray(img, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise EncodingError(f'expected (H, W, 3) BGR, got shape {img.shape}')
    h, w = img.shape[:2]
    return {
        'height': h,
        'width': w,
        'encoding': 'bgr8',
        'is_bigendian': 0,
        'step': w * 3,
        'data': img.tobytes(),
    }
