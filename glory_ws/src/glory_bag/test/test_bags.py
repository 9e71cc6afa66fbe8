"""The bag library without ROS: a synthetic Sec. 6.2 bag summarised in ros2bag's layout, record
options validated, types registered from their installed definitions, ros2bag's option names."""

from glory_bag import BagError, RecordOptions, format_info, register_type, summarize
from glory_testing.synthetic_bag import write_mission_bag
import pytest


@pytest.fixture(scope='module')
def mission_bag(tmp_path_factory):
    return write_mission_bag(
        tmp_path_factory.mktemp('r') / 'bag', duration=6.0, images=12, images_mode='png'
    )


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


def test_options_refuse_a_bad_jpeg_quality():
    for q in (0, 101):
        with pytest.raises(BagError, match='jpeg_quality'):
            RecordOptions(images='jpeg', jpeg_quality=q)


def test_bagtool_parsers_use_ros2bag_option_names():
    import argparse

    from glory_bag.play import add_play_arguments
    from glory_bag.record import add_record_arguments

    rec = argparse.ArgumentParser()
    add_record_arguments(rec)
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
    add_play_arguments(play)
    a = play.parse_args(['bag', '-r', '2', '--clock', '-l', '--topics', '/x'])
    assert (a.bag_path, a.rate, a.clock, a.loop, a.topics) == ('bag', 2.0, 40.0, True, ['/x'])
    assert play.parse_args(['bag', '--clock', '100']).clock == 100.0
    assert play.parse_args(['bag']).clock == 0.0
    with pytest.raises(SystemExit):
        play.parse_args(['bag', '-r', '0'])  # a rate must be > 0


def test_record_robots_takes_every_robot_s_mission_topics_and_the_shared_ones_once():
    import argparse

    from glory_bag.cli import load_config
    from glory_bag.record import wanted_topics

    cfg = load_config()['record']
    one = wanted_topics(argparse.Namespace(topics=[], all_topics=True, ns='', robots=0), cfg)
    three = wanted_topics(argparse.Namespace(topics=[], all_topics=True, ns='', robots=3), cfg)
    shared = {'/camera/image_raw', '/camera/camera_info', '/diagnostics'} & set(one)
    assert shared and shared <= set(three)
    for topic, kind in one.items():
        if topic in shared:
            continue
        assert topic not in three, topic
        for k in (1, 2, 3):
            assert three[f'/robot{k}{topic}'] == kind
    assert len(three) == len(shared) + 3 * (len(one) - len(shared))
    named = wanted_topics(
        argparse.Namespace(topics=['/glory/pose', '/clock'], ns='', robots=2), cfg
    )
    assert set(named) == {'/clock', '/robot1/glory/pose', '/robot2/glory/pose'}
