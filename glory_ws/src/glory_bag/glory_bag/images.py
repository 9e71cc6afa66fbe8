"""Camera frames in bags: ``sensor_msgs/Image`` <-> ``sensor_msgs/CompressedImage`` (no rclpy).

Messages travel serialized (CDR bytes). A compressed frame is stored on ``<topic>/compressed``
with image_transport's format string ``'<encoding>; <codec> compressed <encoding>'`` and the
original header, so viewers show it directly; :func:`decode_to_image` turns it back into an
``Image`` with the original header, size and encoding:

- ``png``: lossless, the decoded Image is pixel for pixel the original (CDR padding bytes zero);
  mono8/bgr8/rgb8/bgra8/rgba8/mono16 (and the 8UC*/16UC1 aliases), little-endian, no row padding;
- ``jpeg``: lossy, ``quality`` 1..100 (OpenCV's libjpeg, 4:4:4 chroma); mono8, bgr8, rgb8 only
  (rgb8 is converted so that the JPEG's colours are right in any viewer).

A frame a codec cannot carry (padded rows, big-endian, other encodings) is stored raw instead
(``encode`` returns None). A bag lists its compressed topics in its metadata's ``custom_data``
under :data:`IMAGES_KEY` (older bags: :data:`PNG_KEY`).
"""

from __future__ import annotations

import cv2
import numpy as np

IMAGE = 'sensor_msgs/msg/Image'
COMPRESSED = 'sensor_msgs/msg/CompressedImage'
COMPRESSED_SUFFIX = '/compressed'
# custom_data key listing '<stored topic>=<original topic>=<codec>' of compressed frames
IMAGES_KEY = 'glory.compressed_images'
PNG_KEY = 'glory.png_images'  # older bags: '<stored topic>=<original topic>' of PNG frames
CODECS = ('png', 'jpeg')
# encoding -> (channels, numpy dtype); little-endian data only
PNG_ENCODINGS = {
    'mono8': (1, np.uint8),
    '8UC1': (1, np.uint8),
    'bgr8': (3, np.uint8),
    'rgb8': (3, np.uint8),
    '8UC3': (3, np.uint8),
    'bgra8': (4, np.uint8),
    'rgba8': (4, np.uint8),
    '8UC4': (4, np.uint8),
    'mono16': (1, np.uint16),
    '16UC1': (1, np.uint16),
}
JPEG_ENCODINGS = {'mono8': (1, np.uint8), 'bgr8': (3, np.uint8), 'rgb8': (3, np.uint8)}
JPEG_444 = (
    [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444]
    if hasattr(cv2, 'IMWRITE_JPEG_SAMPLING_FACTOR')
    else []
)


class ImageCodecError(ValueError):
    """A CompressedImage that is not a frame this module wrote (names the format)."""


def compressed_topic(topic: str) -> str:
    """Where the compressed frames of ``topic`` are stored (image_transport's name)."""
    return topic.rstrip('/') + COMPRESSED_SUFFIX


def _pixels(img: object, encodings: dict) -> np.ndarray | None:
    spec = encodings.get(img.encoding)
    if spec is None or img.is_bigendian or img.height == 0 or img.width == 0:
        return None
    channels, dtype = spec
    if img.step != img.width * channels * np.dtype(dtype).itemsize:
        return None
    if len(img.data) != img.step * img.height:
        return None
    shape = (img.height, img.width) if channels == 1 else (img.height, img.width, channels)
    return np.frombuffer(img.data.tobytes(), dtype=dtype).reshape(shape)


def encode(
    data: bytes, store: object, codec: str, png_level: int = 1, jpeg_quality: int = 90
) -> bytes | None:
    """Serialized Image -> serialized CompressedImage, or None when the codec cannot carry it."""
    img = store.deserialize_cdr(data, IMAGE)
    if codec == 'png':
        pixels = _pixels(img, PNG_ENCODINGS)
        params = [cv2.IMWRITE_PNG_COMPRESSION, int(png_level)]
    elif codec == 'jpeg':
        pixels = _pixels(img, JPEG_ENCODINGS)
        if pixels is not None and img.encoding == 'rgb8':
            pixels = cv2.cvtColor(pixels, cv2.COLOR_RGB2BGR)
        # full-resolution chroma (4:4:4): the stripes' red edges are colour detail; with
        # OpenCV's default 4:2:0 the tracked centre moved twice as far (bench_bag_images.py)
        params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] + JPEG_444
    else:
        raise ValueError(f'codec {codec!r}: use one of {CODECS}')
    if pixels is None:
        return None
    ok, buf = cv2.imencode('.png' if codec == 'png' else '.jpg', pixels, params)
    if not ok:
        return None
    msg = store.types[COMPRESSED](
        header=img.header,
        format=f'{img.encoding}; {codec} compressed {img.encoding}',
        data=buf.reshape(-1),
    )
    return bytes(store.serialize_cdr(msg, COMPRESSED))


def codec_of(fmt: str) -> tuple[str, str] | None:
    """'bgr8; jpeg compressed bgr8' -> ('bgr8', 'jpeg'); None for other formats."""
    encoding, _, rest = fmt.partition(';')
    words = rest.split()
    if len(words) >= 2 and words[1] == 'compressed' and words[0] in CODECS:
        return encoding.strip(), words[0]
    return None


def decode_to_image(data: bytes, store: object) -> bytes:
    """Serialized CompressedImage written by :func:`encode` -> serialized Image."""
    comp = store.deserialize_cdr(bytes(data), COMPRESSED)
    found = codec_of(comp.format)
    if found is None:
        raise ImageCodecError(f'compressed image format {comp.format!r} is not a Glory frame')
    encoding, codec = found
    spec = (PNG_ENCODINGS if codec == 'png' else JPEG_ENCODINGS).get(encoding)
    if spec is None:
        raise ImageCodecError(f'{codec} frame of encoding {encoding!r} is not supported')
    channels, dtype = spec
    flag = (
        cv2.IMREAD_UNCHANGED
        if codec == 'png'
        else (cv2.IMREAD_GRAYSCALE if channels == 1 else cv2.IMREAD_COLOR)
    )
    pixels = cv2.imdecode(np.asarray(comp.data, dtype=np.uint8), flag)
    if pixels is None or pixels.dtype != dtype:
        raise ImageCodecError(f'{codec} frame does not decode to {encoding}')
    if codec == 'jpeg' and encoding == 'rgb8':
        pixels = cv2.cvtColor(pixels, cv2.COLOR_BGR2RGB)
    height, width = pixels.shape[:2]
    msg = store.types[IMAGE](
        header=comp.header,
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=0,
        step=width * channels * np.dtype(dtype).itemsize,
        data=np.ascontiguousarray(pixels).view(np.uint8).reshape(-1),
    )
    return bytes(store.serialize_cdr(msg, IMAGE))


def image_to_png(data: bytes, store: object, level: int = 1) -> bytes | None:
    """Serialized Image -> serialized PNG CompressedImage, or None when not bit-exact."""
    return encode(data, store, 'png', png_level=level)


def png_to_image(data: bytes, store: object) -> bytes:
    """Serialized PNG CompressedImage (from :func:`image_to_png`) -> the original Image."""
    return decode_to_image(data, store)
