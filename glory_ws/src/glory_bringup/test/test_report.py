"""Report and info from a synthetic Sec. 6.2 bag; lossless image codec (pure, no ROS)."""

from pathlib import Path
import sys

from glory_bringup.bag import (
    BagError,
    BagReader,
    BagRecorder,
    RecordOptions,
    make_typestore,
    register_type,
    summarize,
)
from glory_bringup.bag_images import image_to_png, png_to_image
from glory_bringup.bag_info import format_info
from glory_bringup.report import load_mission, mission_metrics, plot_mission
from glory_testing.synthetic_bag import GOAL, write_mission_bag  # noqa: E402
import matplotlib.image
import numpy as np
import pytest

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


def test_bagtool_parsers_use_ros2bag_option_names():
    import argparse

    from glory_bringup import bagtool

    rec = argparse.ArgumentParser()
    bagtool.add_record_arguments(rec)
    a = rec.parse_args(['-o', 'out', '/a', '/b', '-s', 'sqlite3', '--images', 'jpeg'])
    assert (a.output, a.topics, a.storage, a.images, a.all_topics) == (
        'out',
        ['/a', '/b'],
        'sqlite3',
        'jpeg',
        False,
    )
    assert rec.parse_args(['-a']).all_topics is True
    play = argparse.ArgumentParser()
    bagtool.add_play_arguments(play)
    a = play.parse_args(['bag', '-r', '2', '--clock', '-l', '--topics', '/x'])
    assert (a.bag_path, a.rate, a.clock, a.loop, a.topics) == ('bag', 2.0, 40.0, True, ['/x'])
    assert play.parse_args(['bag', '--clock', '100']).clock == 100.0
    assert play.parse_args(['bag']).clock == 0.0
    with pytest.raises(SystemExit):
        play.parse_args(['bag', '-r', '0'])  # a rate must be > 0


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
    from glory_bringup.bag_images import decode_to_image, encode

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


def test_options_refuse_a_bad_jpeg_quality():
    for q in (0, 101):
        with pytest.raises(BagError, match='jpeg_quality'):
            RecordOptions(images='jpeg', jpeg_quality=q)


def test_a_bag_with_several_goals_reports_each_goal(tmp_path):
    from glory_testing.synthetic_bag import write_multi_goal_bag

    m = mission_metrics(load_mission(write_multi_goal_bag(tmp_path / 'multi')))
    first, rejected, second = m['goals']
    assert first['verdict'] == 'accepted' and first['goal_m'] == [0.5, 0.5]
    assert first['start_m'] == [0.0, 0.0] and first['reached'] is True
    assert 2.0 < first['mission_time_s'] <= 3.1  # the cosine leg takes 3 s
    assert rejected['verdict'] == 'rejected' and rejected['goal_m'] == [5.0, 5.0]
    assert 'mission_time_s' not in rejected
    assert second['verdict'] == 'accepted' and second['at_s'] == pytest.approx(4.5)
    assert second['start_m'] == [0.5, 0.5] and second['reached'] is True
    assert 2.0 < second['mission_time_s'] <= 3.1  # from its own arrival, not from the first
    assert second['final_error_m'] < 1e-3
    assert second['path_length_m'] == pytest.approx(float(np.hypot(0.5, 0.3)), abs=1e-3)
    # the top level describes the last accepted goal
    assert m['goal_m'] == [1.0, 0.2] and m['mission_time_s'] == second['mission_time_s']


@pytest.mark.slow
def test_report_cli_prints_each_goal(tmp_path):
    import subprocess

    from glory_testing.synthetic_bag import write_multi_goal_bag

    bag = write_multi_goal_bag(tmp_path / 'multi')
    script = Path(__file__).parents[1] / 'scripts' / 'mission.py'
    cmd = [sys.executable, str(script), 'report', str(bag), '--out', str(tmp_path / 'r.png')]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stdout.splitlines() if ln.strip().startswith('goal ')]
    assert len(lines) == 3
    assert 'verdict rejected' in lines[1] and 'goal_m [5.0, 5.0]' in lines[1]
    assert (tmp_path / 'r.png').stat().st_size > 10_000
