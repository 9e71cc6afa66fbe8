"""Report and info from a synthetic Sec. 6.2 bag; lossless image codec (pure, no ROS)."""

from pathlib import Path
import sys

from glory_bringup.bag import (
    BagError,
    BagReader,
    BagRecorder,
    RecordOptions,
    format_info,
    make_typestore,
    register_type,
    summarize,
)
from glory_bringup.bag_images import image_to_png, png_to_image
from glory_bringup.report import load_mission, mission_metrics, plot_mission
import matplotlib.image
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_bag import GOAL, write_mission_bag  # noqa: E402

STORE = make_typestore()


@pytest.fixture(scope='module')
def mission_bag(tmp_path_factory):
    return write_mission_bag(
        tmp_path_factory.mktemp('r') / 'bag', duration=6.0, images=12, images_mode='png'
    )


def test_metrics_of_a_known_track(mission_bag):
    data = load_mission(mission_bag)
    m = mission_metrics(data)
    assert m['goal_m'] == [1.6, 2.4]
    assert m['start_m'] == [0.0, 0.0]
    assert m['final_error_m'] < 1e-6
    assert m['reached'] is True
    # cosine profile reaches the goal at t = duration - 1 = 5 s; planner says REACHED at the
    # first 0.1 s status with < 1 cm left
    assert 4.5 < m['mission_time_s'] <= 5.0
    assert m['path_length_m'] == pytest.approx(float(np.linalg.norm(GOAL)), abs=1e-3)
    assert m['max_cross_track_m'] < 1e-6


def test_report_png_is_written(mission_bag, tmp_path):
    out = tmp_path / 'report.png'
    plot_mission(load_mission(mission_bag), out, title='synthetic')
    img = matplotlib.image.imread(out)
    assert img.shape[:2] == (1000, 1400)
    assert img[..., :3].std() > 0.05  # not blank


def test_info_counts_every_message(mission_bag):
    s = summarize(mission_bag)
    counts = {t.topic: t.count for t in s.topics}
    assert counts['/glory/sim/odom'] == 600 and counts['/goal_pose'] == 1
    assert counts['/camera/image_raw/compressed'] == 12
    assert s.compressed_images == {'/camera/image_raw/compressed': ('/camera/image_raw', 'png')}
    assert 5.9 < s.duration < 6.0
    text = format_info(s)
    assert 'lossless PNG frames of /camera/image_raw' in text
    assert 'Topic: /glory/sim/odom | Type: nav_msgs/msg/Odometry | Count: 600 | ' in text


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
            stamp=T['builtin_interfaces/msg/Time'](sec=3, nanosec=4), frame_id='cam'),
        height=h, width=w, encoding=encoding, is_bigendian=big, step=step, data=data,
    )  # fmt: skip
    return bytes(STORE.serialize_cdr(msg, 'sensor_msgs/msg/Image'))


@pytest.mark.parametrize(
    'encoding,ch,dtype',
    [('bgr8', 3, np.uint8), ('rgb8', 3, np.uint8), ('mono8', 1, np.uint8),
     ('bgra8', 4, np.uint8), ('mono16', 1, np.uint16), ('16UC1', 1, np.uint16)],
)  # fmt: skip
def test_png_round_trip_is_bit_exact(encoding, ch, dtype):
    raw = _image(encoding, 37, 53, ch, dtype)
    png = image_to_png(raw, STORE)
    assert png is not None and len(png) < len(raw) + 2000
    assert png_to_image(png, STORE) == raw


def test_frames_png_cannot_carry_exactly_stay_raw():
    assert image_to_png(_image('bgr8', 10, 10, 3, np.uint8, step=32), STORE) is None  # padded
    assert image_to_png(_image('mono16', 10, 10, 1, np.uint16, big=1), STORE) is None
    assert image_to_png(_image('yuv422', 10, 10, 2, np.uint8), STORE) is None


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


def test_types_are_registered_from_installed_msg_files():
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.EMPTY)  # nothing but builtin_interfaces
    assert register_type(store, 'glory_msgs/msg/MotorCommand')  # + std_msgs/Header
    assert 'std_msgs/msg/Header' in store.fielddefs
    assert not register_type(store, 'no_such_pkg/msg/Nothing')


def test_options_are_validated():
    with pytest.raises(BagError):
        RecordOptions(storage='rosbag1')
    with pytest.raises(BagError):
        RecordOptions(images='gif')
    with pytest.raises(BagError):
        RecordOptions(image_every=0)
    with pytest.raises(BagError):
        RecordOptions(compression='lz4')
