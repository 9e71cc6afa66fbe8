"""A bag's summary and its check, ``ros2 bag info``'s text, and the ``info`` verb (no rclpy).

- :func:`summarize`: topics, types, counts, duration, storage, compressed camera topics;
  :func:`verify_bag`: the same after checking every MCAP chunk (structure and CRC, with the
  independent ``mcap`` library: :mod:`glory_bag.integrity`) and decoding every message (the
  check ``play``, ``info`` and ``report`` make before anything else);
- :func:`format_info`: ros2bag's layout of a :class:`BagSummary`;
- :func:`info`: the verb (``ros2 bag info BAG``, ``mission.py info BAG [--fast]``).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path
import time

from .cli import fail
from .errors import BagError
from .integrity import DamagedChunk, McapCheck, check_mcap
from .reader import BagReader, storage_files


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag: name, type, message count, offered QoS, serialization."""

    topic: str
    msgtype: str
    count: int
    qos: tuple = ()
    serialization_format: str = 'cdr'


@dataclass(frozen=True)
class BagSummary:
    """What ``info`` prints (``ros2 bag info``, ``mission.py info``). Times in ns (log time)."""

    path: Path
    storage: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: tuple[TopicSummary, ...]
    compressed_images: dict = field(default_factory=dict)  # stored -> (original, codec)
    size_bytes: int = 0
    files: tuple[str, ...] = ()
    ros_distro: str = ''
    verified: bool = False
    chunks: int = 0  # MCAP chunks checked (verified only)
    chunks_with_crc: int = 0  # of them, those carrying a CRC

    @property
    def duration(self) -> float:
        """Seconds between the first and the last message."""
        return max(0, self.end_ns - self.start_ns) * 1e-9


class DamagedBagError(BagError):
    """A bag with damaged chunks; ``checks`` says which, when and what was lost."""

    def __init__(self, text: str, checks: tuple[McapCheck, ...]) -> None:
        super().__init__(text)
        self.checks = checks


def verify_bag(path: str | Path, store: object | None = None) -> BagSummary:
    """Check a whole bag before using it; BagError naming the file and what is wrong.

    MCAP files are checked chunk by chunk with the independent ``mcap`` library (structure,
    and each chunk's CRC: :func:`glory_bag.integrity.check_mcap`; damaged chunks raise
    :class:`DamagedBagError` naming their time range and the messages lost), then every
    message is decoded with rosbags.
    """
    return summarize(path, store, verify=True)


def _check_files(bag: Path, files: list[Path]) -> tuple[McapCheck, ...]:
    """The chunk check of every MCAP file; DamagedBagError when a chunk is damaged."""
    checks = tuple(check_mcap(f) for f in files if f.suffix == '.mcap')
    damaged = [c for c in checks if c.damaged]
    if damaged:
        raise DamagedBagError(' | '.join(c.describe(bag) for c in damaged), checks)
    return checks


def summarize(path: str | Path, store: object | None = None, verify: bool = True) -> BagSummary:
    """Topics, types, counts, duration; ``verify`` reads and decodes every message."""
    with BagReader(path, store) as reader:
        files = storage_files(reader.path)
        checks = _check_files(reader.path, files) if verify else ()
        counts: dict[str, int] = {}
        start, end = None, None
        if verify:
            for topic, stamp, _ in reader.decoded():
                counts[topic] = counts.get(topic, 0) + 1
                start = stamp if start is None else min(start, stamp)
                end = stamp if end is None else max(end, stamp)
        topics = []
        for conn in reader.connections:
            n = counts.get(conn.topic, 0) if verify else conn.msgcount
            ext = conn.ext
            qos = tuple(getattr(ext, 'offered_qos_profiles', ()) or ())
            fmt = getattr(ext, 'serialization_format', 'cdr') or 'cdr'
            topics.append(TopicSummary(conn.topic, conn.msgtype, n, qos, fmt))
        if not verify or start is None:
            start = reader.start_ns
            end = reader.end_ns
            if not any(t.count for t in topics):
                start = end = 0
        storage = ','.join(sorted({p.suffix.lstrip('.') for p in files}))
        meta = reader.metadata
        return BagSummary(
            path=reader.path,
            storage=meta.get('storage_identifier') or storage,
            start_ns=int(start or 0),
            end_ns=int(end or 0),
            message_count=sum(t.count for t in topics),
            topics=tuple(sorted(topics, key=lambda t: t.topic)),
            compressed_images=reader.compressed_images(),
            size_bytes=sum(p.stat().st_size for p in files),
            files=tuple(p.name for p in files),
            ros_distro=str(meta.get('ros_distro') or ''),
            verified=verify,
            chunks=sum(c.chunks for c in checks),
            chunks_with_crc=sum(c.with_crc for c in checks),
        )


def _size(n: int) -> str:
    """ros2bag's file size: B, KiB, MiB, GiB, TiB with one decimal."""
    value = float(n)
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if value < 1024 or unit == 'GiB':
            break
        value /= 1024
    return f'{int(value)} B' if unit == 'B' else f'{value:.1f} {unit}'


def _when(ns: int) -> str:
    """ros2bag's time: 'Dec 15 2026 09:34:23.123456789 (1765791263.123456789)', local time."""
    sec, frac = divmod(int(ns), 1_000_000_000)
    wall = time.strftime('%b %e %Y %H:%M:%S', time.localtime(sec))
    return f'{wall}.{frac:09d} ({sec}.{frac:09d})'


def format_info(summary: BagSummary) -> str:
    """``ros2 bag info``'s layout; then the compressed camera topics and what was checked."""
    label = 18  # ros2bag pads every label to 19 columns
    lines = [
        f'{"Files:":<{label}} ' + f'\n{"":<{label}} '.join(summary.files or ('',)),
        f'{"Bag size:":<{label}} {_size(summary.size_bytes)}',
        f'{"Storage id:":<{label}} {summary.storage}',
        f'{"ROS Distro:":<{label}} {summary.ros_distro}',
        f'{"Duration:":<{label}} {summary.duration:.9f}s',
        f'{"Start:":<{label}} {_when(summary.start_ns)}',
        f'{"End:":<{label}} {_when(summary.end_ns)}',
        f'{"Messages:":<{label}} {summary.message_count}',
    ]
    rows = [
        f'Topic: {t.topic} | Type: {t.msgtype} | Count: {t.count} | '
        f'Serialization Format: {t.serialization_format}'
        for t in summary.topics
    ]
    first = 'Topic information: '
    lines.append(first + f'\n{"":<{len(first)}}'.join(rows or ['']))
    lines.append(f'{"Services:":<{label}} 0')
    lines.append('Service information: ')
    for stored, (original, codec) in sorted(summary.compressed_images.items()):
        kind = 'lossless PNG' if codec == 'png' else 'JPEG'
        lines.append(
            f'{"Images:":<{label}} {stored} = {kind} frames of {original} '
            '(play publishes them as sensor_msgs/msg/Image)'
        )
    if summary.verified:
        crc = ''
        if summary.chunks:
            crc = f'; {summary.chunks_with_crc} of {summary.chunks} chunks CRC-checked'
            if summary.chunks_with_crc < summary.chunks:
                crc += ' (chunks without a CRC: damage that still decodes cannot be seen)'
        lines.append(f'{"Checked:":<{label}} every message read and decoded{crc}')
    return '\n'.join(lines)


def add_info_arguments(p: argparse.ArgumentParser) -> None:
    """``ros2 bag info BAG [--fast]``."""
    p.add_argument('bag_path', metavar='BAG', help='bag directory (or storage file)')
    p.add_argument('--fast', action='store_true', help='metadata only, do not read messages')


def info(args: argparse.Namespace, _ros_argv: list[str] | None = None) -> int:
    """Print the bag's summary in ros2bag's layout (every message read unless ``fast``).

    A bag with damaged chunks: its summary from the index, a ``Damaged:`` line per damaged
    chunk, the one-line error (how to recover) on stderr, exit 2.
    """
    try:
        summary = summarize(args.bag_path, verify=not getattr(args, 'fast', False))
    except DamagedBagError as exc:
        try:
            print(format_info(summarize(args.bag_path, verify=False)), flush=True)
        except BagError:
            pass
        for check in exc.checks:
            for d in check.damaged:
                print(f'{"Damaged:":<18} {_damage_line(check, d)}', flush=True)
        return fail(args, 'info', str(exc))
    except BagError as exc:
        return fail(args, 'info', str(exc))
    print(format_info(summary), flush=True)
    return 0


def _damage_line(check: McapCheck, d: DamagedChunk) -> str:
    """'chunk at byte N: CRC mismatch; 1.200 .. 2.400 s into the bag; 412 messages lost'."""
    lost = f'{d.lost} messages lost' if d.messages else 'message count unknown'
    return (
        f'{check.path.name} chunk at byte {d.offset}: {d.reason}; '
        f'{(d.start_ns - check.start_ns) * 1e-9:.3f} .. {(d.end_ns - check.start_ns) * 1e-9:.3f}'
        f' s into the bag; {lost}'
    )
