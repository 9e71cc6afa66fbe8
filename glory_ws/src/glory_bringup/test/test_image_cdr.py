"""The viewer reads a serialized sensor_msgs/Image in place (view/image_cdr.py)."""

from glory_bringup.view.image_cdr import ImageCdrError, read_image
from glory_vision.imageconv import image_to_bgr
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image


def _raw(img, frame_id='camera_optical_frame', sec=12, nanosec=345):
    m = Image(height=img.shape[0], width=img.shape[1], encoding='bgr8', step=img.shape[1] * 3)
    m.data = img.tobytes()
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = sec, nanosec, frame_id
    return serialize_message(m)


@pytest.mark.parametrize('frame_id', ['', 'c', 'camera_optical_frame'])
def test_fields_and_pixels_as_rclpy_writes_them(frame_id):
    img = np.random.default_rng(1).integers(0, 255, (7, 5, 3), dtype=np.uint8)
    view = read_image(_raw(img, frame_id, sec=-3, nanosec=999_999_999))
    assert (view.height, view.width, view.encoding, view.step) == (7, 5, 'bgr8', 15)
    assert view.header.frame_id == frame_id
    assert (view.header.stamp.sec, view.header.stamp.nanosec) == (-3, 999_999_999)
    assert isinstance(view.data, memoryview) and np.array_equal(image_to_bgr(view), img)


def test_cut_or_foreign_bytes_are_refused():
    raw = _raw(np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(ImageCdrError, match='data'):
        read_image(raw[:-5])
    with pytest.raises(ImageCdrError):
        read_image(b'\x07\x07')
    with pytest.raises(ImageCdrError, match='cut short'):
        read_image(raw[:10])
