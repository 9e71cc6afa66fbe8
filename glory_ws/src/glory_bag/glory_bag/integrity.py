"""Is an MCAP file intact? Every chunk against its CRC, and what a damaged chunk held (no rclpy).

:func:`check_mcap` reads a complete MCAP file (with its summary) through the ``mcap``
library: each chunk the summary indexes is read, decompressed, its records parsed and, when
it carries a CRC (Glory's recorder writes them, :mod:`glory_bag.storage`), compared with the
CRC-32 of its records. A chunk that does not decompress or whose CRC differs is a
:class:`DamagedChunk`: the log-time range of its messages and how many it held per topic,
from the summary's chunk index and the chunk's message index records (which sit outside the
chunk). Nothing of a damaged chunk is decoded. A file without a summary (cut off) is not
checked here: the readers refuse it and ``reindex`` recovers it (:mod:`glory_bag.reindex`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import io
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.stream_reader import breakup_chunk

from .errors import BagError

CHUNK_HEADER = 1 + 8  # opcode and record length before a record's body


@dataclass(frozen=True)
class DamagedChunk:
    """A chunk whose records cannot be trusted: where, when, what it held, why.

    offset: the chunk record's file offset [bytes]; start_ns, end_ns: log times of its first
    and last message [ns]; messages: topic -> messages it held (empty when its message index
    is unreadable too); reason: what failed.
    """

    offset: int
    start_ns: int
    end_ns: int
    messages: dict[str, int] = field(default_factory=dict)
    reason: str = ''

    @property
    def lost(self) -> int:
        """Messages in the chunk (0 when its message index is unreadable)."""
        return sum(self.messages.values())


@dataclass(frozen=True)
class McapCheck:
    """What :func:`check_mcap` found in one file. Times in ns (log time)."""

    path: Path
    chunks: int
    with_crc: int  # chunks carrying a CRC
    message_count: int  # messages the summary counts (damaged chunks included)
    start_ns: int
    end_ns: int
    damaged: tuple[DamagedChunk, ...] = ()

    @property
    def lost(self) -> int:
        return sum(d.lost for d in self.damaged)

    def describe(self, bag: Path) -> str:
        """One line: which chunks are damaged, when, what was lost and how to recover."""
        parts = []
        for d in self.damaged:
            what = (
                f'{d.lost} messages lost ('
                + ', '.join(f'{t} {n}' for t, n in sorted(d.messages.items()))
                + ')'
                if d.messages
                else 'its messages lost (count unknown: its index is damaged too)'
            )
            parts.append(
                f'chunk at byte {d.offset} ({d.reason}): messages logged '
                f'{(d.start_ns - self.start_ns) * 1e-9:.3f} .. '
                f'{(d.end_ns - self.start_ns) * 1e-9:.3f} s into the bag '
                f'({d.start_ns * 1e-9:.3f} .. {d.end_ns * 1e-9:.3f} s since the epoch), {what}'
            )
        kept = self.message_count - self.lost
        return (
            f'{self.path}: damaged, {len(self.damaged)} of {self.chunks} chunks: '
            + '; '.join(parts)
            + f'; run `ros2 bag reindex {bag}` (or `mission.py reindex {bag}`) to keep the other '
            f'{kept} messages (the damaged file is kept as {self.path.name}.unindexed)'
        )


def _message_counts(
    stream: io.BufferedReader, index: ChunkIndex, topics: dict[int, str]
) -> dict[str, int]:
    """Topic -> messages of a chunk, from its message index records ({} when unreadable)."""
    counts: dict[str, int] = {}
    try:
        for channel_id, offset in index.message_index_offsets.items():
            stream.seek(offset + CHUNK_HEADER)
            records = MessageIndex.read(ReadDataStream(stream)).records
            topic = topics.get(channel_id, f'channel {channel_id}')
            counts[topic] = counts.get(topic, 0) + len(records)
    except Exception:  # noqa: BLE001 - a damaged index: the count is unknown
        return {}
    return counts


def _chunk_fault(stream: io.BufferedReader, index: ChunkIndex) -> tuple[str, bool]:
    """(why the chunk at ``index`` is damaged or '', whether it carries a CRC)."""
    try:
        stream.seek(index.chunk_start_offset)
        head = stream.read(CHUNK_HEADER)
        if len(head) < CHUNK_HEADER or head[0] != 0x06:
            return 'no chunk record where the index points', False
        chunk = Chunk.read(ReadDataStream(stream))
    except Exception as exc:  # noqa: BLE001 - an unreadable chunk header
        return f'unreadable chunk record: {type(exc).__name__}', False
    has_crc = chunk.uncompressed_crc != 0
    try:
        breakup_chunk(chunk, validate_crc=True)
    except Exception as exc:  # noqa: BLE001 - CRCValidationError, a zstd error, bad records
        name = type(exc).__name__
        if name == 'CRCValidationError':
            return 'CRC mismatch', has_crc
        return f'unreadable ({name}: {exc})', has_crc
    return '', has_crc


def check_mcap(path: str | Path) -> McapCheck:
    """Check every chunk of a complete MCAP file (see the module doc).

    BagError when the file has no readable summary (cut off, not MCAP): the caller's reader
    says how to recover it.
    """
    path = Path(path)
    with open(path, 'rb') as stream:
        try:
            summary = make_reader(stream).get_summary()
        except Exception as exc:  # noqa: BLE001 - bad magic, cut-off footer, ...
            raise BagError(f'{path}: no readable MCAP summary ({type(exc).__name__})') from None
        if summary is None:
            raise BagError(f'{path}: no MCAP summary')
        topics = {cid: ch.topic for cid, ch in summary.channels.items()}
        damaged: list[DamagedChunk] = []
        with_crc = 0
        for index in summary.chunk_indexes:
            reason, has_crc = _chunk_fault(stream, index)
            with_crc += has_crc
            if reason:
                damaged.append(
                    DamagedChunk(
                        index.chunk_start_offset,
                        index.message_start_time,
                        index.message_end_time,
                        _message_counts(stream, index, topics),
                        reason,
                    )
                )
    stats = summary.statistics
    return McapCheck(
        path=path,
        chunks=len(summary.chunk_indexes),
        with_crc=with_crc,
        message_count=stats.message_count if stats else 0,
        start_ns=stats.message_start_time if stats else 0,
        end_ns=stats.message_end_time if stats else 0,
        damaged=tuple(damaged),
    )
