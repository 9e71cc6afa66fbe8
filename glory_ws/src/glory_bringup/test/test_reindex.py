"""``mission.py reindex``: a recorder killed with SIGKILL mid-recording, then recovered.

Proves (issue 13 §5): a real ``mission.py record`` process killed with SIGKILL while a test
publisher sends motor commands and camera frames leaves an MCAP without summary and no
metadata.yaml; ``info`` and ``play`` on it exit 2 saying to run reindex; ``reindex`` recovers
every complete message (every message the independent ``mcap`` stream reader gets from the
damaged file, byte for byte, and the complete ones of a cut-off chunk), writes an MCAP with a
summary that the ``mcap`` reader indexes and a metadata.yaml with the offered QoS, says what
was lost, keeps the damaged original; the recovered bag then passes ``info`` and plays, and a
second reindex, which would overwrite the kept original, is refused.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys

from glory_bag import BagReader
from glory_msgs.msg import MotorCommand
from glory_testing import wait_for
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Image

pytestmark = pytest.mark.slow

MISSION = Path(__file__).parents[1] / 'scripts' / 'mission.py'
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def run(env, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(MISSION), *args], env=env, capture_output=True, text=True, timeout=120
    )


def streamed(path: Path) -> list[bytes]:
    """Message payloads the mcap package's stream reader gets from a damaged file, in order."""
    out = []
    with open(path, 'rb') as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if type(record).__name__ == 'Message':
                    out.append(bytes(record.data))
        except Exception:  # noqa: BLE001, S110 - the cut-off end
            pass
    return out


def test_a_recorder_killed_with_sigkill_is_recovered_by_reindex(
    start_node, ros_node, ros_env, tmp_path
):
    node = ros_node.node
    cmd_pub = node.create_publisher(MotorCommand, '/glory/motor_cmd', RELIABLE)
    img_pub = node.create_publisher(Image, '/camera/image_raw', qos_profile_sensor_data)
    bag = tmp_path / 'killed'
    rec = start_node(
        MISSION,
        'record',
        str(bag),
        '--topics',
        '/glory/motor_cmd',
        '/camera/image_raw',
        '--image-every',
        '1',
        '--images',
        'raw',
    )
    rec.wait_log('mission record: ready', 60)
    wait_for(lambda: cmd_pub.get_subscription_count() >= 1, 30)
    storage = bag / f'{bag.name}.mcap'
    rng = np.random.default_rng(5)
    img = Image(height=150, width=200, encoding='bgr8', step=600)
    seq = 0

    def publish_some() -> bool:
        nonlocal seq
        for _ in range(10):
            cmd_pub.publish(MotorCommand(seq=seq, direction=[1, 0, -1, seq % 2]))
            seq += 1
        img.header.stamp.sec = seq
        img.data = rng.integers(0, 256, 150 * 200 * 3, dtype=np.uint8).tobytes()
        img_pub.publish(img)
        # several 1 MiB chunks on disk, the recorder in the middle of the next one
        return storage.exists() and storage.stat().st_size > 3_000_000 and seq % 70 == 30

    wait_for(publish_some, 120, period=0.01)
    os.killpg(rec.popen.pid, signal.SIGKILL)
    assert rec.popen.wait(10) == -signal.SIGKILL
    assert not (bag / 'metadata.yaml').exists()
    damaged = streamed(storage)
    assert damaged

    for verb in ('info', 'play'):
        res = run(ros_env, verb, str(bag))
        assert res.returncode == 2, (verb, res.stdout, res.stderr)
        assert f'mission.py reindex {bag}' in res.stderr and 'Traceback' not in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1

    res = run(ros_env, 'reindex', str(bag))
    assert res.returncode == 0, (res.stdout, res.stderr)
    print(res.stdout)
    assert 'recovered' in res.stdout and 'lost: ' in res.stdout
    assert (bag / 'metadata.yaml').exists()
    assert (bag / f'{bag.name}.mcap.unindexed').exists()  # the original, untouched

    with BagReader(bag) as reader:
        seqs = [m.seq for _t, _s, m in reader.decoded(['/glory/motor_cmd'])]
        frames = sum(1 for _ in reader.messages(['/camera/image_raw']))
        recovered = [bytes(d) for _c, _t, d in reader.messages()]
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
    # every message the independent stream reader gets, byte for byte and in order (then the
    # complete ones of a cut-off chunk, if any); under load DDS itself may skip commands
    # (KEEP_LAST), so the sequence numbers only have to be increasing
    assert recovered[: len(damaged)] == damaged
    assert seqs == sorted(set(seqs)) and max(seqs) < seq
    assert qos['/glory/motor_cmd'].reliability.name == 'RELIABLE'
    assert qos['/camera/image_raw'].reliability.name == 'BEST_EFFORT'
    with open(storage, 'rb') as f:  # the independent reader: a summary, all messages
        reader = make_reader(f)
        assert reader.get_summary() is not None
        assert sum(1 for _ in reader.iter_messages()) == len(seqs) + frames
    info = run(ros_env, 'info', str(bag))
    assert info.returncode == 0, info.stderr
    assert (
        f'Topic: /glory/motor_cmd | Type: glory_msgs/msg/MotorCommand | Count: {len(seqs)} |'
        in info.stdout
    )

    # The whole recording fits the reader's history: a test process starved by a loaded
    # machine must not lose a command to its own queue.
    deep = QoSProfile(depth=max(1000, 2 * len(seqs)), reliability=ReliabilityPolicy.RELIABLE)
    col = ros_node.collect(MotorCommand, '/glory/motor_cmd', deep)
    player = start_node(
        MISSION,
        'play',
        str(bag),
        '--topics',
        '/glory/motor_cmd',
        '--rate',
        '1',
        '--wait-subscribers',
        '15',
    )
    assert player.popen.wait(120) == 0, player.log()
    got = col.wait(len(seqs), 30)
    assert [m.seq for m in got[: len(seqs)]] == seqs

    # a second reindex would overwrite the kept original: refused, nothing touched
    before = sorted(p.name for p in bag.iterdir())
    again = run(ros_env, 'reindex', str(bag))
    assert again.returncode == 2 and 'exists from an earlier reindex' in again.stderr
    assert sorted(p.name for p in bag.iterdir()) == before


def test_reindex_refuses_what_it_cannot_recover(ros_env, tmp_path):
    empty = tmp_path / 'empty'
    empty.mkdir()
    (empty / 'notes.txt').write_text('x')
    garbage = tmp_path / 'garbage'
    garbage.mkdir()
    (garbage / 'garbage.mcap').write_bytes(b'not an mcap file at all')
    for bag, text in (
        (empty, 'no .mcap file'),
        (garbage, 'not an MCAP file'),
        (tmp_path / 'missing', 'no such bag'),
    ):
        res = run(ros_env, 'reindex', str(bag))
        assert res.returncode == 2 and text in res.stderr, (bag, res.stderr)
        assert 'Traceback' not in res.stderr
    assert (garbage / 'garbage.mcap').read_bytes() == b'not an mcap file at all'


def test_a_file_cut_inside_a_chunk_keeps_the_complete_messages_of_that_chunk(ros_env, tmp_path):
    """A power cut: the MCAP file ends in the middle of a chunk's compressed data."""
    from glory_bag import BagRecorder, RecordOptions, make_typestore

    store = make_typestore()
    T = store.types
    good = tmp_path / 'cut'
    rec = BagRecorder(good, RecordOptions(images='raw'), store)
    rec.add_topic('/glory/motor_cmd', 'glory_msgs/msg/MotorCommand')
    rng = np.random.default_rng(2)
    for i in range(3000):  # ~3 MB of incompressible payload: three 1 MiB chunks and a bit
        msg = T['glory_msgs/msg/MotorCommand'](
            header=T['std_msgs/msg/Header'](
                stamp=T['builtin_interfaces/msg/Time'](sec=0, nanosec=i),
                frame_id=rng.bytes(500).hex()[:1000],
            ),
            seq=i,
            direction=np.array([1, 0, -1, 0], dtype=np.int8),
        )
        data = bytes(store.serialize_cdr(msg, 'glory_msgs/msg/MotorCommand'))
        rec.write('/glory/motor_cmd', 10**9 + i * 10**6, data)
    rec.close()
    (good / 'metadata.yaml').unlink()
    storage = good / 'cut.mcap'
    data = storage.read_bytes()
    storage.write_bytes(data[: int(len(data) * 0.55)])  # inside the second chunk
    by_stream = len(streamed(storage))
    res = run(ros_env, 'reindex', str(good))
    assert res.returncode == 0, res.stderr
    print(res.stdout)
    assert 'the cut-off chunk held messages' in res.stdout
    with BagReader(good) as reader:
        seqs = [m.seq for _t, _s, m in reader.decoded()]
    assert seqs == list(range(len(seqs)))
    assert len(seqs) > by_stream  # the complete messages of the cut-off chunk are kept too
    assert len(seqs) < 3000
