"""Rebuild a rosbag2 MCAP bag from its file: a recording never closed (recorder killed, power
cut), a file cut off after its metadata.yaml was written (a partial copy, a full disk), a file
with damaged chunks. No rclpy.

The ``reindex`` verb (:func:`reindex`, ``ros2 bag reindex BAG``, ``mission.py reindex BAG``) and
the recovery itself (:func:`reindex_bag`).

A recorder killed with SIGKILL leaves ``<bag>/<name>.mcap`` without its summary and footer and
no ``metadata.yaml``; the MCAP's last chunk is usually cut off. A copy cut short leaves the
same file next to the metadata.yaml of the whole bag. :func:`reindex_bag` reads the file
record by record (its own small MCAP parser: the readers need the summary, and the ``mcap``
stream reader gives up on the whole cut-off chunk), keeps every schema, channel and complete
message, including the complete messages at the start of the cut-off chunk (zstd frames
decompress as a stream), drops every chunk whose CRC does not match (or that does not
decompress, or holds a broken record) whole, and writes the rest with rosbags into a complete
MCAP with summary, chunk CRCs and ``metadata.yaml`` (offered QoS kept), whatever metadata the
bag had. The originals are kept next to it as ``<name>.mcap.unindexed`` and
``metadata.yaml.unindexed``. What was lost is reported: the damaged tail (offset, bytes), the
cut-off chunk's time range and how many of its messages were recovered, each damaged chunk's
time range and messages (counted from its message index records); messages the recorder still
held in memory never reached the disk and cannot be counted.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import io
from pathlib import Path
import shutil
import struct
import zlib

from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.metadata import parse_qos

from .cli import fail, prefix
from .errors import BagError
from .images import COMPRESSED, IMAGES_KEY, codec_of
from .integrity import DamagedChunk
from .storage import Rosbag2Writer
from .typestore import make_typestore, register_definition

MAGIC = b'\x89MCAP0\r\n'
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_DATA_END, OP_FOOTER = (
    0x03,
    0x04,
    0x05,
    0x06,
    0x07,
    0x0F,
    0x02,
)
UNINDEXED = '.unindexed'
METADATA = 'metadata.yaml'


class _ChunkDamageError(Exception):
    """A complete chunk record whose content cannot be trusted (CRC, compression, records)."""


@dataclass
class Recovery:
    """What :func:`reindex_bag` found, kept and lost."""

    bag: Path
    storage_file: Path
    kept_as: Path | None = None
    messages: dict[str, int] = field(default_factory=dict)  # topic -> messages recovered
    start_ns: int = 0
    end_ns: int = 0
    file_bytes: int = 0
    damaged_offset: int | None = None  # where the unreadable tail starts
    cut_chunk: tuple[int, int] | None = None  # (start, end) log time of a cut-off chunk
    cut_chunk_recovered: int = 0
    complete: bool = False  # the file had its footer (only metadata.yaml was missing)
    damaged: list[DamagedChunk] = field(default_factory=list)  # chunks dropped, whole
    metadata_kept_as: Path | None = None  # the metadata.yaml the bag had before

    def report_lines(self) -> list[str]:
        total = sum(self.messages.values())
        lines = [
            f'{self.bag}: recovered {total} messages on {len(self.messages)} topics, '
            f'{(self.end_ns - self.start_ns) * 1e-9:.3f} s of recording; wrote '
            f'{self.storage_file.name} with its summary and metadata.yaml'
        ]
        for topic, n in sorted(self.messages.items()):
            lines.append(f'  {topic}: {n}')
        for d in self.damaged:
            what = ', '.join(f'{t} {n}' for t, n in sorted(d.messages.items())) or 'none indexed'
            lines.append(
                f'lost: the chunk at byte {d.offset} is damaged ({d.reason}): its {d.lost} '
                f'messages, logged {(d.start_ns - self.start_ns) * 1e-9:.3f} .. '
                f'{(d.end_ns - self.start_ns) * 1e-9:.3f} s into the recording, are dropped '
                f'({what})'
            )
        if self.complete and not self.damaged:
            had = (
                'its metadata.yaml was rewritten'
                if self.metadata_kept_as
                else ('only metadata.yaml was missing')
            )
            lines.append(f'nothing lost: the MCAP file was complete, {had}')
        elif not self.complete:
            memory = 'messages the recorder still held in memory when it stopped never reached '
            if self.damaged_offset is None:
                lines.append(
                    f'lost: no partial record on disk (the file ends after a complete '
                    f'record); {memory}the disk'
                )
            else:
                lost = self.file_bytes - self.damaged_offset
                lines.append(
                    f'lost: the last {lost} bytes of the file (from offset '
                    f'{self.damaged_offset}) were an incomplete record; {memory}'
                    'the disk'
                )
            if self.cut_chunk is not None:
                a, b = self.cut_chunk
                lines.append(
                    f'  the cut-off chunk held messages logged {(a - self.start_ns) * 1e-9:.3f}'
                    f' .. {(b - self.start_ns) * 1e-9:.3f} s into the recording; '
                    f'{self.cut_chunk_recovered} of them were complete and are kept'
                )
        if self.kept_as is not None:
            lines.append(f'the original file is kept as {self.kept_as} (delete it when done)')
        if self.metadata_kept_as is not None:
            lines.append(f'the former metadata.yaml is kept as {self.metadata_kept_as}')
        return lines


@dataclass
class _Parsed:
    schemas: dict[int, tuple[str, str, bytes]] = field(
        default_factory=dict
    )  # id -> name, enc, data
    channels: dict[int, tuple[str, int, str, dict]] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)  # channel, log time, data
    damaged_offset: int | None = None
    cut_chunk: tuple[int, int] | None = None
    cut_chunk_recovered: int = 0
    complete: bool = False
    damaged: list[tuple[int, int, int, str, dict[int, int]]] = field(default_factory=list)
    last_chunk_damaged: bool = False  # the message index records that follow count its loss


def _string(buf: memoryview, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from('<I', buf, pos)
    return bytes(buf[pos + 4 : pos + 4 + n]).decode(), pos + 4 + n


def _map(buf: memoryview, pos: int) -> tuple[dict, int]:
    (n,) = struct.unpack_from('<I', buf, pos)
    end, pos, out = pos + 4 + n, pos + 4, {}
    while pos < end:
        k, pos = _string(buf, pos)
        v, pos = _string(buf, pos)
        out[k] = v
    return out, end


def _records(buf: memoryview, parsed: _Parsed, base: int = 0) -> int:
    """Parse the records in ``buf``; returns the offset of the first incomplete one."""
    pos = 0
    while pos + 9 <= len(buf):
        op = buf[pos]
        (length,) = struct.unpack_from('<Q', buf, pos + 1)
        body = pos + 9
        if body + length > len(buf):
            return pos
        rec = buf[body : body + length]
        try:
            _record(op, rec, parsed, base + body)
        except _ChunkDamageError as exc:  # a whole chunk record, damaged inside: skip it
            start, end = struct.unpack_from('<QQ', rec, 0)
            parsed.damaged.append((base + pos, start, end, str(exc), {}))
            parsed.last_chunk_damaged = True
        except (struct.error, UnicodeDecodeError, ValueError):
            return pos  # garbage where a record should be: the damage starts here
        if op in (OP_DATA_END, OP_FOOTER):
            parsed.complete = True
        pos = body + length
    return pos


def _record(op: int, rec: memoryview, parsed: _Parsed, offset: int) -> None:
    if op == OP_SCHEMA:
        (sid,) = struct.unpack_from('<H', rec, 0)
        name, p = _string(rec, 2)
        enc, p = _string(rec, p)
        (n,) = struct.unpack_from('<I', rec, p)
        parsed.schemas[sid] = (name, enc, bytes(rec[p + 4 : p + 4 + n]))
    elif op == OP_CHANNEL:
        cid, sid = struct.unpack_from('<HH', rec, 0)
        topic, p = _string(rec, 4)
        enc, p = _string(rec, p)
        meta, p = _map(rec, p)
        parsed.channels[cid] = (topic, sid, enc, meta)
    elif op == OP_MESSAGE:
        cid, _seq, log_time, _pub = struct.unpack_from('<HIQQ', rec, 0)
        if cid not in parsed.channels:
            raise ValueError(f'message on unknown channel {cid} at offset {offset}')
        parsed.messages.append((cid, log_time, bytes(rec[22:])))
    elif op == OP_CHUNK:
        _chunk(rec, parsed, offset, complete=True)
        parsed.last_chunk_damaged = False
    elif op == OP_MESSAGE_INDEX and parsed.last_chunk_damaged:
        cid, n = struct.unpack_from('<HI', rec, 0)
        counts = parsed.damaged[-1][4]
        counts[cid] = counts.get(cid, 0) + n // 16


def _chunk(rec: memoryview, parsed: _Parsed, offset: int, complete: bool) -> None:
    """A chunk record (or the readable start of a cut-off one)."""
    start, end, size, crc = struct.unpack_from('<QQQI', rec, 0)
    comp, p = _string(rec, 28)
    (n,) = struct.unpack_from('<Q', rec, p)
    data = bytes(rec[p + 8 : p + 8 + n])
    if comp == 'zstd':
        import zstandard

        out = io.BytesIO()
        try:  # a stream decompressor yields what a cut-off frame holds so far
            out.write(zstandard.ZstdDecompressor().decompressobj().decompress(data))
        except zstandard.ZstdError as exc:
            if complete:
                raise _ChunkDamageError(f'does not decompress: {exc}') from None
        inner = out.getvalue()
    elif comp == '':
        inner = data
    else:
        raise ValueError(f'chunk compression {comp!r} at offset {offset} is not supported')
    if complete and crc and zlib.crc32(inner) != crc:
        raise _ChunkDamageError('CRC mismatch')
    before = len(parsed.messages)
    if complete:  # parse into a copy: a chunk damaged inside keeps nothing of it
        trial = _Parsed(dict(parsed.schemas), dict(parsed.channels))
        stop = _records(memoryview(inner), trial, offset)
        if stop != len(inner):
            raise _ChunkDamageError('holds an incomplete record')
        parsed.schemas, parsed.channels = trial.schemas, trial.channels
        parsed.messages.extend(trial.messages)
        del size
        return
    stop = _records(memoryview(inner), parsed, offset)
    if not complete:
        parsed.cut_chunk = (start, end)
        parsed.cut_chunk_recovered = len(parsed.messages) - before
    del size


def _seed_from_summary(path: Path, parsed: _Parsed) -> None:
    """The schemas and channels of a complete file's summary (where a writer repeats them),
    so that the chunks after a damaged one, which defined them, stay readable."""
    from mcap.reader import make_reader

    try:
        with open(path, 'rb') as stream:
            summary = make_reader(stream).get_summary()
    except Exception:  # noqa: BLE001, S110 - cut off: the chunks alone define them
        return
    if summary is None:
        return
    for sid, sch in summary.schemas.items():
        parsed.schemas[sid] = (sch.name, sch.encoding, bytes(sch.data))
    for cid, ch in summary.channels.items():
        parsed.channels[cid] = (ch.topic, ch.schema_id, ch.message_encoding, dict(ch.metadata))


def parse_mcap(path: Path) -> _Parsed:
    """Every schema, channel and complete message of a (possibly cut-off) MCAP file."""
    data = path.read_bytes()
    if not data.startswith(MAGIC):
        raise BagError(f'{path}: not an MCAP file (no MCAP magic at the start)')
    parsed = _Parsed()
    _seed_from_summary(path, parsed)
    buf = memoryview(data)[len(MAGIC) :]
    stop = _records(buf, parsed, len(MAGIC))
    if stop < len(buf) and not parsed.complete:
        parsed.damaged_offset = len(MAGIC) + stop
        rest = buf[stop:]
        if len(rest) > 9 + 28 + 4 and rest[0] == OP_CHUNK:
            try:
                _chunk(rest[9:], parsed, len(MAGIC) + stop + 9, complete=False)
            except (struct.error, UnicodeDecodeError, ValueError):
                pass  # the chunk's header itself is cut off: nothing of it is readable
    return parsed


def _source_file(bag: Path) -> Path:
    """The one MCAP file of a bag (whatever metadata it has); BagError saying why reindex
    cannot help."""
    if not bag.is_dir():
        raise BagError(f'{bag}: no such bag directory')
    files = sorted(bag.glob('*.mcap'))
    if not files and any(bag.glob('*.db3')):
        raise BagError(f'{bag}: a sqlite3 bag; reindex recovers MCAP recordings only')
    if not files:
        other = ', '.join(p.name for p in sorted(bag.iterdir())) or 'empty'
        raise BagError(f'{bag}: no .mcap file to reindex ({other})')
    if len(files) > 1:
        raise BagError(f'{bag}: {len(files)} .mcap files; reindex handles one (split bags: no)')
    return files[0]


def _write_recovered(parsed: _Parsed, source: Path, out: Path, result: Recovery) -> None:
    """Every channel and message of ``parsed`` into a new bag ``out``; counts into ``result``."""
    store = make_typestore()
    writer = Rosbag2Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    conns = {}
    images = []
    for cid, (topic, sid, enc, meta) in sorted(parsed.channels.items()):
        schema = parsed.schemas.get(sid)
        if schema is None:
            raise BagError(f'{source}: channel {topic} refers to a missing schema {sid}')
        msgtype = schema[0]
        register_definition(store, msgtype, schema[1], schema[2].decode())
        qos = parse_qos(meta['offered_qos_profiles']) if meta.get('offered_qos_profiles') else []
        conns[cid] = writer.add_typed_connection(
            topic,
            msgtype,
            store,
            serialization_format=enc or 'cdr',
            offered_qos_profiles=qos,
        )
        if msgtype == COMPRESSED and topic.endswith('/compressed'):
            images.append(cid)
    image_pairs = {}
    for cid, log_time, data in sorted(parsed.messages, key=lambda m: m[1]):
        writer.write(conns[cid], log_time, data)
        topic = parsed.channels[cid][0]
        result.messages[topic] = result.messages.get(topic, 0) + 1
        if cid in images and topic not in image_pairs:
            fmt = store.deserialize_cdr(data, COMPRESSED).format
            found = codec_of(fmt)
            if found is not None:
                image_pairs[topic] = f'{topic}={topic.removesuffix("/compressed")}={found[1]}'
    if image_pairs:
        writer.set_custom_data(IMAGES_KEY, ';'.join(image_pairs.values()))
    writer.close()


def reindex_bag(path: str | Path) -> Recovery:
    """Recover the bag directory ``path`` (see the module doc); BagError when it cannot."""
    bag = Path(path)
    if bag.is_file() and bag.suffix == '.mcap':
        bag = bag.parent
    source = _source_file(bag)
    kept = source.with_name(source.name + UNINDEXED)
    meta, meta_kept = bag / METADATA, bag / (METADATA + UNINDEXED)
    for old in (kept, meta_kept):
        if old.exists():
            raise BagError(f'{bag}: {old.name} exists from an earlier reindex; move it away first')
    parsed = parse_mcap(source)
    if not parsed.messages and not parsed.channels:
        raise BagError(f'{source}: no complete record in the file: nothing to recover')
    work = bag.parent / f'.{bag.name}.reindex'
    if work.exists():
        shutil.rmtree(work)
    out = work / bag.name
    result = Recovery(
        bag=bag, storage_file=bag / f'{bag.name}.mcap', file_bytes=source.stat().st_size
    )
    try:
        _write_recovered(parsed, source, out, result)
    except BagError:
        shutil.rmtree(work, ignore_errors=True)
        raise
    except Exception as exc:  # noqa: BLE001 - a write failure leaves the original untouched
        shutil.rmtree(work, ignore_errors=True)
        raise BagError(f'{bag}: reindex failed, original untouched: {exc}') from None
    times = [m[1] for m in parsed.messages] + [t for d in parsed.damaged for t in d[1:3]]
    result.start_ns, result.end_ns = (min(times), max(times)) if times else (0, 0)
    topics = {cid: ch[0] for cid, ch in parsed.channels.items()}
    result.damaged = [
        DamagedChunk(off, a, b, {topics.get(c, f'channel {c}'): n for c, n in counts.items()}, why)
        for off, a, b, why, counts in parsed.damaged
    ]
    result.damaged_offset = parsed.damaged_offset
    result.cut_chunk = parsed.cut_chunk
    result.cut_chunk_recovered = parsed.cut_chunk_recovered
    result.complete = parsed.complete
    source.rename(kept)
    result.kept_as = kept
    if meta.exists():
        meta.rename(meta_kept)
        result.metadata_kept_as = meta_kept
    for f in out.iterdir():
        f.rename(bag / f.name)
    shutil.rmtree(work, ignore_errors=True)
    return result


def add_reindex_arguments(p: argparse.ArgumentParser) -> None:
    """``ros2 bag reindex BAG``."""
    p.add_argument(
        'bag_path', metavar='BAG', help='bag directory (unclosed, cut off or with damaged chunks)'
    )


def reindex(args: argparse.Namespace, _ros_argv: list[str] | None = None) -> int:
    """The verb: rebuild a bag from its MCAP file, print what was kept and lost."""
    try:
        result = reindex_bag(args.bag_path)
    except BagError as exc:
        return fail(args, 'reindex', str(exc))
    for line in result.report_lines():
        print(f'{prefix(args, "reindex")}: {line}', flush=True)
    return 0
