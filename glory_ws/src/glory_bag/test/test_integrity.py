"""Bags that say when they are damaged (no processes; issue 27 section 5).

The recorder writes every chunk with its CRC and rosbag2's ``ros_distro``; a bag with 4 KB
zeroed inside one chunk is reported by ``info`` (exit 2, the damaged chunk's time range and the
messages lost, counted from its index), refused by ``play`` before anything is published and
by a CRC-validating reader, while the other chunks' messages stay readable and ``reindex``
keeps exactly them; a file cut after its metadata.yaml was written is reindexed (the old
metadata kept), and ``info``/``play`` say how to recover it.
"""

import argparse

from glory_bag import BagReader, BagRecorder, RecordOptions, make_typestore, reindex_bag
from glory_bag.info import DamagedBagError, info, summarize, verify_bag
from glory_bag.integrity import check_mcap
from glory_bag.play import play
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import CRCValidationError, breakup_chunk
import numpy as np
import pytest
import yaml

TOPIC = '/glory/motor_cmd'
MSGTYPE = 'glory_msgs/msg/MotorCommand'
T0 = 1_700_000_000 * 10**9


def _write(path, n=3000, storage='mcap', compression='zstd'):
    """``n`` commands 1 ms apart, ~1.1 kB each (random frame ids): about one MiB chunk per
    900. Returns {log time: serialized bytes}."""
    store = make_typestore()
    T = store.types
    rec = BagRecorder(path, RecordOptions(storage=storage, compression=compression), store)
    rec.add_topic(TOPIC, MSGTYPE)
    rng = np.random.default_rng(7)
    sent = {}
    for i in range(n):
        msg = T[MSGTYPE](
            header=T['std_msgs/msg/Header'](
                stamp=T['builtin_interfaces/msg/Time'](sec=1, nanosec=i),
                frame_id=rng.bytes(500).hex(),
            ),
            seq=i,
            direction=np.array([1, 0, -1, i % 2], dtype=np.int8),
        )
        data = bytes(store.serialize_cdr(msg, MSGTYPE))
        rec.write(TOPIC, T0 + i * 10**6, data)
        sent[T0 + i * 10**6] = data
    rec.close()
    assert rec.error is None
    return sent


def _chunks(mcap):
    with open(mcap, 'rb') as f:
        return make_reader(f).get_summary().chunk_indexes


def _args(bag, **kw):
    return argparse.Namespace(bag_path=str(bag), tool='ros2 bag', **kw)


@pytest.fixture(params=['zstd', 'none'])
def damaged(request, tmp_path):
    """A 4-chunk bag with 4 KB zeroed inside the second chunk's data."""
    bag = tmp_path / 'bag'
    sent = _write(bag, compression=request.param)
    mcap = bag / 'bag.mcap'
    chunks = _chunks(mcap)
    assert len(chunks) >= 3
    hit = chunks[1]
    data = bytearray(mcap.read_bytes())
    at = hit.chunk_start_offset + hit.chunk_length // 2
    data[at : at + 4096] = bytes(4096)
    mcap.write_bytes(bytes(data))
    inside = {t: d for t, d in sent.items() if hit.message_start_time <= t <= hit.message_end_time}
    return bag, sent, hit, inside


def test_every_chunk_has_its_crc_and_the_bag_its_distro(tmp_path):
    bag = tmp_path / 'bag'
    sent = _write(bag)
    mcap = bag / 'bag.mcap'
    check = check_mcap(mcap)
    assert check.chunks >= 3 and check.with_crc == check.chunks and not check.damaged
    with open(mcap, 'rb') as f:
        for index in _chunks(mcap):
            f.seek(index.chunk_start_offset + 9)
            assert Chunk.read(ReadDataStream(f)).uncompressed_crc != 0
        f.seek(0)
        reader = make_reader(f, validate_crcs=True)
        assert [bytes(m.data) for _, _, m in reader.iter_messages()] == list(sent.values())
        f.seek(0)
        records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert records['rosbag2']['ROS_DISTRO'] == 'jazzy'
    assert 'ros_distro: jazzy' in records['rosbag2']['serialized_metadata']
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['ros_distro'] == 'jazzy' and meta['message_count'] == len(sent)
    s = summarize(bag)
    assert s.ros_distro == 'jazzy' and s.chunks_with_crc == s.chunks == check.chunks


def test_sqlite3_bags_record_the_distro_too(tmp_path):
    _write(tmp_path / 'db', n=50, storage='sqlite3')
    meta = yaml.safe_load((tmp_path / 'db' / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['ros_distro'] == 'jazzy'
    assert summarize(tmp_path / 'db').message_count == 50


def test_a_damaged_chunk_is_found_with_its_time_range_and_messages(damaged):
    bag, sent, hit, inside = damaged
    check = check_mcap(bag / 'bag.mcap')
    assert len(check.damaged) == 1
    d = check.damaged[0]
    assert d.offset == hit.chunk_start_offset
    assert d.reason == 'CRC mismatch' or d.reason.startswith('unreadable'), d.reason
    assert (d.start_ns, d.end_ns) == (min(inside), max(inside))
    assert d.messages == {TOPIC: len(inside)}
    with pytest.raises(DamagedBagError) as err:
        verify_bag(bag)
    text = str(err.value)
    lo, hi = (min(inside) - T0) * 1e-9, (max(inside) - T0) * 1e-9
    assert f'messages logged {lo:.3f} .. {hi:.3f} s into the bag' in text
    assert f'{len(inside)} messages lost ({TOPIC} {len(inside)})' in text
    assert f'keep the other {len(sent) - len(inside)} messages' in text
    assert 'ros2 bag reindex' in text


def test_info_reports_the_damage_and_exits_2(damaged, capsys):
    bag, _sent, hit, inside = damaged
    assert info(_args(bag)) == 2
    out, err = capsys.readouterr()
    assert 'Topic information: Topic: /glory/motor_cmd' in out  # the summary from the index
    assert f'Damaged:           bag.mcap chunk at byte {hit.chunk_start_offset}: ' in out
    assert f'{len(inside)} messages lost' in out
    assert err.startswith('ros2 bag info: ') and err.count('\n') == 1
    assert 'Traceback' not in err


def test_play_refuses_a_damaged_bag_before_publishing(damaged, capsys):
    bag = damaged[0]
    args = _args(bag, rate=1.0, clock=0.0, loop=False, topics=None)
    assert play(args) == 2  # the check comes before rclpy is even started
    err = capsys.readouterr().err
    assert err.startswith('ros2 bag play: ') and 'damaged, 1 of' in err


def test_a_crc_validating_reader_refuses_the_chunk_the_others_stay_readable(damaged):
    bag, sent, hit, inside = damaged
    kept = []
    with open(bag / 'bag.mcap', 'rb') as f:
        with pytest.raises(Exception) as err:  # noqa: PT011 - which one depends on the bytes
            for _ in make_reader(f, validate_crcs=True).iter_messages():
                pass
        assert err.type is CRCValidationError or 'zstd' in repr(err.value).lower()
        for index in _chunks(bag / 'bag.mcap'):
            if index.chunk_start_offset == hit.chunk_start_offset:
                continue
            f.seek(index.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
            kept += [r for r in breakup_chunk(chunk, validate_crc=True) if isinstance(r, Message)]
    assert {m.log_time: bytes(m.data) for m in kept} == {
        t: d for t, d in sent.items() if t not in inside
    }


def test_reindex_keeps_exactly_the_undamaged_messages(damaged):
    bag, sent, _hit, inside = damaged
    result = reindex_bag(bag)
    assert result.messages == {TOPIC: len(sent) - len(inside)}
    assert [d.lost for d in result.damaged] == [len(inside)]
    lines = '\n'.join(result.report_lines())
    assert f'its {len(inside)} messages, logged' in lines and 'are dropped' in lines
    assert (bag / 'bag.mcap.unindexed').is_file() and (bag / 'metadata.yaml.unindexed').is_file()
    verify_bag(bag)
    with BagReader(bag) as reader:
        got = {t: bytes(d) for _, t, d in reader.messages()}
    assert got == {t: d for t, d in sent.items() if t not in inside}
    assert check_mcap(bag / 'bag.mcap').with_crc == check_mcap(bag / 'bag.mcap').chunks


def test_a_file_cut_after_its_metadata_is_reindexed_and_readers_say_how(tmp_path, capsys):
    bag = tmp_path / 'cut'
    sent = _write(bag)
    mcap = bag / 'cut.mcap'
    old_meta = (bag / 'metadata.yaml').read_text()
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.6)])  # a partial copy: metadata.yaml is whole
    assert info(_args(bag)) == 2
    err = capsys.readouterr().err
    assert 'truncated or corrupt bag' in err and f'ros2 bag reindex {bag}' in err
    assert 'cut.mcap.unindexed' in err and err.count('\n') == 1
    args = _args(bag, rate=1.0, clock=0.0, loop=False, topics=None)
    assert play(args) == 2 and 'reindex' in capsys.readouterr().err
    result = reindex_bag(bag)
    assert (bag / 'metadata.yaml.unindexed').read_text() == old_meta
    n = sum(result.messages.values())
    assert 0 < n < len(sent)
    with BagReader(bag) as reader:
        got = {t: bytes(d) for _, t, d in reader.messages()}
    assert all(sent[t] == d for t, d in got.items()) and len(got) == n
    assert summarize(bag).message_count == n
    assert info(_args(bag)) == 0
    assert 'Checked:' in capsys.readouterr().out


def test_a_complete_bag_reindexed_loses_nothing(tmp_path):
    bag = tmp_path / 'whole'
    sent = _write(bag, n=400)
    result = reindex_bag(bag)
    assert result.messages == {TOPIC: 400} and not result.damaged
    assert 'nothing lost' in '\n'.join(result.report_lines())
    with BagReader(bag) as reader:
        assert {t: bytes(d) for _, t, d in reader.messages()} == sent


def test_the_check_refuses_a_file_without_summary(tmp_path):
    from glory_bag import BagError

    p = tmp_path / 'x.mcap'
    p.write_bytes(b'\x89MCAP0\r\n' + bytes(100))
    with pytest.raises(BagError, match='no readable MCAP summary'):
        check_mcap(p)
