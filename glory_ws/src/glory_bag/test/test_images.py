"""Camera frames in bags: the PNG codec bit-exact, JPEG close, frames a codec cannot carry kept
raw, raw frames through zstd chunks and sqlite3, JPEG topics listed by info (pure, no ROS)."""

from glory_bag import BagRecorder, RecordOptions, make_typestore, summarize
from glory_bag.images import decode_to_image, encode, image_to_png, png_to_image
from glory_bag.info import format_info
from glory_bag.reader import BagReader
import numpy as np
import pytest

STORE = make_typestore()


def _image(encoding, h, w, ch, dtype, step=None, big=0):
    rng = np.random.default_rng(3)
    px = rng.integers(0, np.iinfo(dtype).max, (h, w * ch), dtype=dtype)
    data = px.view(np.uint8).reshape(-1)
    step = step or w * ch * np.dtype(dtype).itemsize
    if step > w * ch * np.dtype(dtype).itemsize:
        data = np.zeros(step * h, np.uint8)
    T = STORE.types
    msg = T['sensor_msgs/msg/Image'](
        header=T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=3, nanosec=4), frame_id='cam'
        ),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=big,
        step=step,
        data=data,
    )
    return bytes(STORE.serialize_cdr(msg, 'sensor_msgs/msg/Image'))


@pytest.mark.parametrize(
    'encoding,ch,dtype',
    [
        ('bgr8', 3, np.uint8),
        ('rgb8', 3, np.uint8),
        ('mono8', 1, np.uint8),
        ('bgra8', 4, np.uint8),
        ('mono16', 1, np.uint16),
        ('16UC1', 1, np.uint16),
    ],
)
def test_png_round_trip_is_bit_exact(encoding, ch, dtype):
    raw = _image(encoding, 37, 53, ch, dtype)
    png = image_to_png(raw, STORE)
    assert png is not None and len(png) < len(raw) + 2000
    assert png_to_image(png, STORE) == raw


def test_frames_png_cannot_carry_exactly_stay_raw():
    assert image_to_png(_image('bgr8', 10, 10, 3, np.uint8, step=32), STORE) is None  # padded
    assert image_to_png(_image('mono16', 10, 10, 1, np.uint16, big=1), STORE) is None
    assert image_to_png(_image('yuv422', 10, 10, 2, np.uint8), STORE) is None


def _frame(h=600, w=800):
    """A rendered-looking frame: smooth floor, a blue disc with a red band."""
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.dstack([90 + 20 * np.sin(xx / 50.0), 120 + 0 * xx, 60 + 10 * np.cos(yy / 40.0)])
    disc = (xx - 420) ** 2 + (yy - 310) ** 2 < 60**2
    img[disc] = (200, 60, 30)
    img[disc & (abs(yy - 310) < 8)] = (30, 30, 210)
    return img.astype(np.uint8)


@pytest.mark.parametrize('encoding', ['bgr8', 'rgb8', 'mono8'])
def test_jpeg_round_trip_keeps_header_size_and_pixels_close(encoding):
    px = _frame()
    if encoding == 'rgb8':
        px = px[..., ::-1].copy()
    if encoding == 'mono8':
        px = px[..., 1].copy()
    ch = 1 if px.ndim == 2 else 3
    T = STORE.types
    msg = T['sensor_msgs/msg/Image'](
        header=T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=3, nanosec=4), frame_id='cam'
        ),
        height=600,
        width=800,
        encoding=encoding,
        is_bigendian=0,
        step=800 * ch,
        data=px.reshape(-1),
    )
    raw = bytes(STORE.serialize_cdr(msg, 'sensor_msgs/msg/Image'))
    jpeg = encode(raw, STORE, 'jpeg', jpeg_quality=90)
    assert jpeg is not None and len(jpeg) < len(raw) / 10
    comp = STORE.deserialize_cdr(jpeg, 'sensor_msgs/msg/CompressedImage')
    assert comp.format == f'{encoding}; jpeg compressed {encoding}'
    back = STORE.deserialize_cdr(decode_to_image(jpeg, STORE), 'sensor_msgs/msg/Image')
    assert (back.header.stamp.sec, back.header.stamp.nanosec, back.header.frame_id) == (
        3,
        4,
        'cam',
    )
    assert (back.height, back.width, back.encoding, back.step) == (600, 800, encoding, 800 * ch)
    err = np.abs(back.data.astype(int) - px.reshape(-1).astype(int))
    assert err.mean() < 2.0
    if encoding == 'rgb8':  # the JPEG itself has the right colours for any viewer
        import cv2

        bgr = cv2.imdecode(np.asarray(comp.data, np.uint8), cv2.IMREAD_COLOR)
        assert np.abs(bgr.astype(int) - _frame().astype(int)).mean() < 2.0


def test_raw_frames_with_zstd_chunks_and_sqlite3(tmp_path):
    for storage in ('mcap', 'sqlite3'):
        bag = tmp_path / storage
        rec = BagRecorder(bag, RecordOptions(storage=storage, image_every=3), STORE)
        rec.add_topic('/camera/image_raw', 'sensor_msgs/msg/Image')
        frames = [_image('bgr8', 60, 80, 3, np.uint8) for _ in range(9)]
        for i, f in enumerate(frames):
            rec.write('/camera/image_raw', 1000 + i, f)
        rec.close()
        with BagReader(bag, STORE) as reader:
            got = [bytes(d) for _c, _t, d in reader.messages()]
        assert got == frames[::3]  # every 3rd frame, byte for byte


def test_jpeg_bag_is_listed_by_info(tmp_path):
    rec = BagRecorder(tmp_path / 'j', RecordOptions(images='jpeg', jpeg_quality=80), STORE)
    rec.add_topic('/camera/image_raw', 'sensor_msgs/msg/Image')
    for i in range(3):
        rec.write('/camera/image_raw', 1000 + i, _image('bgr8', 60, 80, 3, np.uint8))
    rec.write('/camera/image_raw', 2000, _image('bgra8', 6, 8, 4, np.uint8))  # no JPEG: raw
    rec.close()
    s = summarize(tmp_path / 'j')
    counts = {t.topic: t.count for t in s.topics}
    assert counts == {'/camera/image_raw/compressed': 3, '/camera/image_raw': 1}
    assert s.compressed_images == {'/camera/image_raw/compressed': ('/camera/image_raw', 'jpeg')}
    assert 'JPEG frames of /camera/image_raw' in format_info(s)
