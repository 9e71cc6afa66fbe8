"""mission.py with real processes: record -> bag -> play, goal, bad bags.

Proves: a bag recorded raw from a test publisher (glory_msgs + standard messages, a latched
topic, camera frames) holds the exact bytes sent, opens with the independent ``mcap`` reader
and with rosbags' AnyReader with every message decodable, records the offered QoS; played
back it delivers the same bytes in the same order, never earlier than their recorded offsets;
the recorder refuses an existing path; truncated/corrupt bags give exit 2 naming the file.
(``goal``: test_goal.py.)
"""

from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import PoseStamped
from glory_bag import BagReader, BagRecorder, RecordOptions, make_typestore
from glory_bag.images import png_to_image
from glory_msgs.msg import MotorCommand, PlannerStatus, WeightState
from glory_testing import wait_for
from mcap.reader import make_reader
import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Image
from std_msgs.msg import String

pytestmark = pytest.mark.slow

MISSION = Path(__file__).parents[1] / 'scripts' / 'mission.py'
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
TOPICS = ['/glory/motor_cmd', '/glory/weights', '/glory/pose', '/camera/image_raw', '/latched']


def make_image(i: int) -> Image:
    rng = np.random.default_rng(i)
    img = Image(height=48, width=64, encoding='bgr8', step=64 * 3)
    img.header.frame_id = 'camera_optical_frame'
    img.header.stamp.sec = i
    img.data = rng.integers(0, 256, 48 * 64 * 3, dtype=np.uint8).tobytes()
    return img


def messages(i: int) -> dict:
    cmd = MotorCommand(seq=i, direction=[1, 0, -1, i % 2])
    cmd.header.stamp.nanosec = i * 1000
    w = WeightState(position=[0.1 + i * 1e-4, 0.2, 0.05, 0.21], steps=[i, -i, 0, 7])
    pose = PoseStamped()
    pose.header.frame_id = 'map'
    pose.pose.position.x = 0.01 * i
    pose.pose.position.z = 0.29
    return {
        '/glory/motor_cmd': cmd,
        '/glory/weights': w,
        '/glory/pose': pose,
        '/camera/image_raw': make_image(i),
    }


TYPES = {
    '/glory/motor_cmd': MotorCommand,
    '/glory/weights': WeightState,
    '/glory/pose': PoseStamped,
    '/camera/image_raw': Image,
    '/latched': String,
}
QOS = {'/camera/image_raw': qos_profile_sensor_data, '/latched': LATCHED}


@pytest.fixture
def recorded_bag(start_node, ros_node, tmp_path):
    """Record ~1.5 s of five topics from a test publisher.

    Returns (bag, messages sent per topic, serialized bytes as they came over the wire to a
    raw subscriber of the test, per topic). Wire bytes differ from ``serialize_message`` in
    CDR padding (uninitialised on the wire), so "exact" is checked against the wire.
    """
    n = ros_node.node
    pubs = {t: n.create_publisher(TYPES[t], t, QOS.get(t, RELIABLE)) for t in TOPICS}
    wire = {t: ros_node.collect(TYPES[t], t, QOS.get(t, RELIABLE), raw=True) for t in TOPICS}
    latched = String(data='map loaded')
    pubs['/latched'].publish(latched)  # before the recorder exists: needs TRANSIENT_LOCAL
    bag = tmp_path / 'mission_bag'
    rec = start_node(
        MISSION, 'record', str(bag), '--topics', *TOPICS, '--image-every', '1', '--images', 'raw'
    )
    rec.wait_log('mission record: ready', 30)
    wait_for(lambda: all(p.get_subscription_count() >= 2 for p in pubs.values()), 20)
    sent: dict[str, list] = {t: [] for t in TOPICS}
    sent['/latched'].append(latched)

    def probe() -> bool:  # best-effort frames until the recorder's reader has matched
        msg = make_image(1000 + len(sent['/camera/image_raw']))
        pubs['/camera/image_raw'].publish(msg)
        sent['/camera/image_raw'].append(msg)
        return 'first message on /camera/image_raw' in rec.log()

    wait_for(probe, 30, period=0.05)
    for i in range(40):
        for topic, msg in messages(i).items():
            pubs[topic].publish(msg)
            sent[topic].append(msg)
        time.sleep(0.02 + 0.01 * (i % 3))
    for topic in ('/glory/motor_cmd', '/glory/weights', '/glory/pose'):
        wire[topic].wait(40, 10)
        assert pubs[topic].wait_for_all_acked(Duration(seconds=10)), topic  # recorder has them
    rec.signal(signal.SIGINT)  # it records what was acknowledged before it closes
    assert rec.popen.wait(20) == 0, rec.log()
    assert 'closed' in rec.log()
    for pub in pubs.values():  # the latched one would answer the play test's subscriber
        n.destroy_publisher(pub)
    return bag, sent, {t: [bytes(m) for m in c.messages] for t, c in wire.items()}


def same(a, b) -> bool:
    """Field-by-field equality of two rclpy messages (numpy array fields included)."""
    fields = a.get_fields_and_field_types()
    for name in fields:
        x, y = getattr(a, name), getattr(b, name)
        if hasattr(x, 'get_fields_and_field_types'):
            if not same(x, y):
                return False
        elif not np.array_equal(np.asarray(x), np.asarray(y)):
            return False
    return True


def read_bag(bag):
    store = make_typestore()
    got: dict[str, list[bytes]] = {}
    with BagReader(bag, store) as reader:
        for conn, _stamp, data in reader.messages():
            reader.deserialize(data, conn.msgtype)  # every message decodable
            if conn.topic == '/camera/image_raw/compressed':
                data = png_to_image(data, store)
                topic = '/camera/image_raw'
            else:
                topic = conn.topic
            got.setdefault(topic, []).append(bytes(data))
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
    return got, qos


def test_recorded_bag_is_exact_readable_by_mcap_and_rosbags(recorded_bag):
    bag, sent, wire = recorded_bag
    # Independent reader: the mcap package.
    (mcap_file,) = bag.glob('*.mcap')
    counts: dict[str, int] = {}
    schemas = {}
    with open(mcap_file, 'rb') as f:
        for schema, channel, _message in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            schemas[channel.topic] = schema.name
    assert schemas['/glory/motor_cmd'] == 'glory_msgs/msg/MotorCommand'
    assert schemas['/glory/weights'] == 'glory_msgs/msg/WeightState'
    assert schemas['/camera/image_raw'] == 'sensor_msgs/msg/Image'
    assert counts['/glory/motor_cmd'] == 40 and counts['/latched'] == 1
    # rosbags AnyReader: every message decodes; bytes are the wire bytes; values as sent.
    got, qos = read_bag(bag)
    for topic in ('/glory/motor_cmd', '/glory/weights', '/glory/pose'):
        assert got[topic] == wire[topic], topic
    assert set(got['/camera/image_raw']) <= set(wire['/camera/image_raw'])  # raw: byte exact
    for topic in TOPICS:
        decoded = [deserialize_message(b, TYPES[topic]) for b in got[topic]]
        if topic == '/camera/image_raw':  # best effort: may lose a frame, never alter one
            assert len(decoded) >= 30 + 1
            assert all(any(same(d, s) for s in sent[topic]) for d in decoded)
        else:
            assert len(decoded) == len(sent[topic]), topic
            assert all(same(d, s) for d, s in zip(decoded, sent[topic], strict=True)), topic
    assert qos['/glory/motor_cmd'].reliability.name == 'RELIABLE'
    # (history/depth are not announced by DDS discovery: ros2 bag records them unknown too)
    assert qos['/camera/image_raw'].reliability.name == 'BEST_EFFORT'
    assert qos['/latched'].durability.name == 'TRANSIENT_LOCAL'


@pytest.mark.realtime
def test_play_delivers_the_same_bytes_with_qos_and_timing(recorded_bag, start_node, ros_node):
    bag, sent, _wire = recorded_bag
    got, _ = read_bag(bag)
    with BagReader(bag) as reader:
        recorded = [t for _c, t, _d in reader.messages(['/glory/motor_cmd'])]
    span = (recorded[-1] - recorded[0]) * 1e-9
    topics = ['/glory/motor_cmd', '/glory/weights', '/latched', '/camera/image_raw']
    cols = {t: ros_node.collect(TYPES[t], t, QOS.get(t, RELIABLE), raw=True) for t in topics}
    # A RELIABLE subscriber does not match the recorded BEST_EFFORT image offer: QoS kept.
    strict = ros_node.collect(Image, '/camera/image_raw', RELIABLE)
    player = start_node(MISSION, 'play', str(bag), '--wait-subscribers', '15', '--topics', *topics)
    assert player.popen.wait(60) == 0, player.log()
    cols['/glory/motor_cmd'].wait(40, 10)
    for topic in ('/glory/motor_cmd', '/glory/weights', '/latched'):
        assert [bytes(m) for m in cols[topic].messages] == got[topic], topic
    images = [deserialize_message(bytes(m), Image) for m in cols['/camera/image_raw'].messages]
    assert len(images) >= 20  # best effort
    assert all(any(same(i, s) for s in sent['/camera/image_raw']) for i in images)
    assert len(strict) == 0
    # the player's own schedule: when it wrote each message (the sample's source timestamp),
    # not when this loaded test process got to read it
    stamps = cols['/glory/motor_cmd'].source_stamps
    played = stamps[-1] - stamps[0]
    assert played >= span - 0.005, (played, span)  # never published ahead of its offset
    assert played < span + 5.0


def test_png_frames_play_back_as_the_original_images(start_node, ros_node, tmp_path):
    from glory_testing.synthetic_bag import write_mission_bag

    bag = write_mission_bag(tmp_path / 'png', duration=2.0, images=10, images_mode='png')
    store = make_typestore()
    with BagReader(bag, store) as reader:
        assert '/camera/image_raw/compressed' in {c.topic for c in reader.connections}
        stored = reader.messages(['/camera/image_raw/compressed'])
        originals = [png_to_image(bytes(d), store) for _c, _t, d in stored]
    col = ros_node.collect(Image, '/camera/image_raw', qos_profile_sensor_data, raw=True)
    player = start_node(
        MISSION,
        'play',
        str(bag),
        '--wait-subscribers',
        '15',
        '--rate',
        '2',
        '--topics',
        '/camera/image_raw',
    )
    assert player.popen.wait(60) == 0, player.log()
    got = col.wait(8, 10)
    originals = [deserialize_message(b, Image) for b in originals]
    for msg in got:
        assert any(same(deserialize_message(bytes(msg), Image), o) for o in originals)


def test_play_loop_and_clock(start_node, ros_node, tmp_path):
    from glory_testing.synthetic_bag import write_mission_bag
    from rosgraph_msgs.msg import Clock

    bag = write_mission_bag(tmp_path / 'short', duration=1.5)
    with BagReader(bag) as reader:
        stamps = [t for _c, t, _d in reader.messages(['/glory/planner/status'])]
    clock = ros_node.collect(Clock, '/clock', 10)
    status = ros_node.collect(PlannerStatus, '/glory/planner/status', RELIABLE)
    args = ['--loop', '--clock', '--rate', '3', '--wait-subscribers', '15']
    player = start_node(MISSION, 'play', str(bag), *args, '--topics', '/glory/planner/status')
    status.wait(3 * len(stamps), 30)  # played at least three times over
    player.signal(signal.SIGINT)
    assert player.popen.wait(20) == 0, player.log()
    times = [c.clock.sec * 10**9 + c.clock.nanosec for c in clock.messages]
    assert len(times) > 10
    assert min(times) >= stamps[0] and max(times) <= stamps[-1] + 10**9  # bag time


def test_record_refuses_an_existing_path(start_node, tmp_path):
    bag = tmp_path / 'taken'
    bag.mkdir()
    (bag / 'precious.txt').write_text('keep me')
    before = (bag / 'precious.txt').stat().st_mtime_ns
    rec = start_node(MISSION, 'record', str(bag), '--duration', '1')
    assert rec.popen.wait(20) == 2
    assert 'exists already; not touching it' in rec.log()
    assert sorted(p.name for p in bag.iterdir()) == ['precious.txt']
    assert (bag / 'precious.txt').stat().st_mtime_ns == before


def small_bag(path: Path) -> Path:
    store = make_typestore()
    rec = BagRecorder(path, RecordOptions(), store)
    rec.add_topic('/glory/motor_cmd', 'glory_msgs/msg/MotorCommand')
    for i in range(2000):
        msg = store.types['glory_msgs/msg/MotorCommand'](
            header=store.types['std_msgs/msg/Header'](
                stamp=store.types['builtin_interfaces/msg/Time'](sec=0, nanosec=i), frame_id=''
            ),
            seq=i,
            direction=np.array([1, 0, -1, 0], dtype=np.int8),
        )
        rec.write(
            '/glory/motor_cmd',
            1_000_000_000 + i * 10_000_000,
            bytes(store.serialize_cdr(msg, 'glory_msgs/msg/MotorCommand')),
        )
    rec.close()
    return path


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(MISSION), *args], capture_output=True, text=True, timeout=60
    )


def test_bad_bags_exit_2_with_the_file_named_and_no_traceback(tmp_path):
    good = small_bag(tmp_path / 'good')
    ok = run('info', str(good))
    assert ok.returncode == 0 and 'Count: 2000 |' in ok.stdout, ok.stderr
    (storage,) = good.glob('*.mcap')
    truncated = tmp_path / 'truncated'
    shutil.copytree(good, truncated)
    data = storage.read_bytes()
    (truncated / storage.name).write_bytes(data[: len(data) // 2])
    corrupt = tmp_path / 'corrupt'
    shutil.copytree(good, corrupt)
    garbled = bytearray(data)
    garbled[1000:1200] = b'\xff' * 200  # inside the first (compressed) chunk
    (corrupt / storage.name).write_bytes(bytes(garbled))
    unclosed = tmp_path / 'unclosed'
    shutil.copytree(good, unclosed)
    (unclosed / 'metadata.yaml').unlink()
    notabag = tmp_path / 'notes.txt'  # an existing file that is not a bag
    notabag.write_text('mission notes\n')
    emptydir = tmp_path / 'emptydir'
    emptydir.mkdir()
    cases = {
        truncated: storage.name,
        corrupt: storage.name,
        unclosed: 'reindex',
        notabag: 'not a bag',
        emptydir: 'not a bag',
    }
    for bag, named in cases.items():
        for cmd in (
            ['info', str(bag)],
            ['report', str(bag), '--out', str(tmp_path / 'r.png')],
            ['play', str(bag)],
        ):
            res = run(*cmd)
            assert res.returncode == 2, (cmd, res.stdout, res.stderr)
            assert str(bag) in res.stderr and named in res.stderr, res.stderr
            assert 'Traceback' not in res.stderr + res.stdout
            assert len(res.stderr.strip().splitlines()) == 1, res.stderr


def test_record_with_ros2bag_options_sqlite3_and_jpeg_frames(start_node, ros_node, tmp_path):
    """``record -o OUT -s sqlite3 --images jpeg``: ros2bag's option names through mission.py."""
    # a topic that is not in glory_bag's config/record.yaml: subscribed on discovery, reliable
    # like its publisher, so the acknowledgements say the recorder has every frame
    pub = ros_node.node.create_publisher(Image, '/test/image_raw', RELIABLE)
    bag = tmp_path / 'sq'
    rec = start_node(
        MISSION,
        'record',
        '-o',
        str(bag),
        '-s',
        'sqlite3',
        '--images',
        'jpeg',
        '--jpeg-quality',
        '80',
        '--image-every',
        '1',
        '--topics',
        '/test/image_raw',
    )
    rec.wait_log('images jpeg quality 80 every 1', 30)
    rec.wait_log('subscribed to /test/image_raw [sensor_msgs/msg/Image, reliable', 30)
    wait_for(lambda: pub.get_subscription_count() >= 1, 30)
    frame = np.zeros((48, 64, 3), np.uint8)
    frame[10:30, 20:40] = (200, 60, 30)
    for i in range(5):
        img = Image(height=48, width=64, encoding='bgr8', step=192, data=frame.tobytes())
        img.header.stamp.sec = i
        pub.publish(img)
    assert pub.wait_for_all_acked(Duration(seconds=10))
    rec.signal(signal.SIGINT)
    assert rec.popen.wait(30) == 0, rec.log()
    info = run('info', str(bag))
    assert info.returncode == 0, info.stderr
    assert 'Storage id:        sqlite3' in info.stdout
    assert (
        'Topic: /test/image_raw/compressed | Type: sensor_msgs/msg/CompressedImage | '
        'Count: 5 |' in info.stdout
    )
    assert 'JPEG frames of /test/image_raw' in info.stdout
