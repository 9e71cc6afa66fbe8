"""Mission bags with the rosbags library: typestore, writer, reader, summary (no rclpy).

Messages travel as serialized CDR bytes, exactly as rclpy's ``raw=True`` subscriptions deliver
them and as rclpy publishers accept them.

Camera frames (a raw 800x600 bgr8 frame is 1.44 MB, 43 MB/s at 30 Hz; codecs in
:mod:`glory_bringup.bag_images`): ``images='jpeg'`` stores each kept frame as a JPEG
``sensor_msgs/msg/CompressedImage`` on ``<topic>/compressed`` (``jpeg_quality``), which the
player decodes back to an ``Image``; ``images='raw'`` keeps each ``sensor_msgs/msg/Image`` byte
for byte (bit-exact replay; ``compression='zstd'`` compresses the MCAP chunks losslessly);
``images='png'`` is lossless PNG on ``<topic>/compressed`` (20-40 ms of CPU per frame);
``images='skip'`` drops frames. ``image_every`` keeps every Nth frame. The defaults and the
figures they were chosen from are in config/mission.yaml and docs/missions.md. A recorder that
falls behind drops frames (never other messages) once ``max_pending_images`` are waiting, and
counts them. The compressed topics are listed in the metadata's ``custom_data``.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
import queue
import threading

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
import yaml

from .bag_images import COMPRESSED, IMAGE, compressed_topic, encode
from .bag_types import BagError, make_typestore, register_type

__all__ = ['BagError', 'make_typestore', 'register_type']  # the bag API in one import

# custom_data key listing '<stored topic>=<original topic>=<codec>' of compressed frames
IMAGES_KEY = 'glory.compressed_images'
PNG_KEY = 'glory.png_images'  # older bags: '<stored topic>=<original topic>' of PNG frames
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


# --------------------------------------------------------------------------- writing


@dataclass(frozen=True)
class RecordOptions:
    """How a bag is written. images: jpeg | png | raw | skip; image_every: keep every Nth frame."""

    storage: str = 'mcap'
    images: str = 'raw'
    image_every: int = 1
    jpeg_quality: int = 90  # 1..100, images='jpeg'
    png_level: int = 1  # zlib level 0..9, images='png'
    compression: str = 'zstd'  # zstd | none (MCAP: chunk compression; sqlite3: per message)
    max_pending_images: int = 32

    def __post_init__(self) -> None:
        if self.storage not in STORAGES:
            raise BagError(f'storage {self.storage!r}: use one of {sorted(STORAGES)}')
        if self.images not in ('jpeg', 'png', 'raw', 'skip'):
            raise BagError(f'images {self.images!r}: use jpeg, png, raw or skip')
        if not 1 <= self.jpeg_quality <= 100:
            raise BagError(f'jpeg_quality {self.jpeg_quality}: use 1..100')
        if not 0 <= self.png_level <= 9:
            raise BagError(f'png_level {self.png_level}: use 0..9')
        if self.image_every < 1:
            raise BagError('image_every must be >= 1')
        if self.compression not in ('zstd', 'none'):
            raise BagError(f'compression {self.compression!r}: use zstd or none')
        if self.max_pending_images < 1:
            raise BagError('max_pending_images must be >= 1')


@dataclass
class _Topic:
    msgtype: str
    qos: list
    conn: object | None = None
    coded_conn: object | None = None
    received: int = 0
    written: int = 0
    dropped: int = 0  # frames dropped because the writer fell behind


class BagRecorder:
    """Writes serialized messages to a new rosbag2 (version 9) from any thread.

    ``write`` only enqueues; one writer thread keeps arrival order, compresses images and
    writes. ``close`` drains the queue and closes the bag (metadata.yaml), so the bag is
    complete whatever stops the recording.
    """

    def __init__(self, path: str | Path, options: RecordOptions, store: object) -> None:
        self.path = Path(path)
        if self.path.exists() or self.path.is_symlink():
            raise BagError(f'{self.path} exists already; not touching it (choose a new path)')
        self.options = options
        self.store = store
        self.topics: dict[str, _Topic] = {}
        self._coded_pairs: list[str] = []
        self._queue: queue.Queue = queue.Queue()
        self._writer = Writer(self.path, version=9, storage_plugin=STORAGES[options.storage])
        if options.compression == 'zstd':
            mode = (
                CompressionMode.STORAGE if options.storage == 'mcap' else CompressionMode.MESSAGE
            )
            self._writer.set_compression(mode, CompressionFormat.ZSTD)
        self._pending_images = 0
        self._pending_lock = threading.Lock()
        self._error: str | None = None
        self._errors = 0
        self._closed = False
        # The writer thread owns the storage (sqlite3 objects are bound to their thread).
        self._opened = threading.Event()
        self._open_error: str | None = None
        self._thread = threading.Thread(target=self._run, name='bag-writer', daemon=True)
        self._thread.start()
        self._opened.wait()
        if self._open_error is not None:
            self._closed = True
            raise BagError(f'cannot create bag {self.path}: {self._open_error}')

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Declare a topic (before its first ``write``); offered QoS goes into the metadata."""
        if topic in self.topics:
            return
        if msgtype not in self.store.fielddefs:
            raise BagError(f'topic {topic}: message type {msgtype} unknown to the typestore')
        self.topics[topic] = _Topic(msgtype, list(qos))
        self._queue.put(('add', topic, msgtype, list(qos)))

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Enqueue one serialized message received at ``timestamp_ns`` (log time, ns)."""
        info = self.topics[topic]
        info.received += 1
        if info.msgtype == IMAGE:
            if self.options.images == 'skip':
                return
            if (info.received - 1) % self.options.image_every:
                return
            with self._pending_lock:
                if self._pending_images >= self.options.max_pending_images:
                    info.dropped += 1
                    return
                self._pending_images += 1
        self._queue.put(('msg', topic, timestamp_ns, data))

    def _run(self) -> None:
        try:
            self._writer.open()
        except Exception as exc:  # noqa: BLE001 - reported by the constructor
            self._open_error = str(exc)
            self._opened.set()
            return
        self._opened.set()
        while True:
            item = self._queue.get()
            if item is None:
                break
            try:
                if item[0] == 'add':
                    self._add(*item[1:])
                else:
                    self._write(*item[1:])
            except Exception as exc:  # noqa: BLE001 - keep recording the other topics
                self._errors += 1
                if self._error is None:  # keep the first: later ones are usually its echo
                    self._error = f'{type(exc).__name__}: {exc}'
            finally:
                if item[0] == 'msg' and self.topics[item[1]].msgtype == IMAGE:
                    with self._pending_lock:
                        self._pending_images -= 1
        if self._coded_pairs:
            self._writer.set_custom_data(IMAGES_KEY, ';'.join(self._coded_pairs))
        self._writer.close()

    def _coded(self, msgtype: str) -> bool:
        return msgtype == IMAGE and self.options.images in ('jpeg', 'png')

    def _add(self, topic: str, msgtype: str, qos: list) -> None:
        info = self.topics[topic]
        if not self._coded(msgtype):
            info.conn = self._writer.add_connection(
                topic, msgtype, typestore=self.store, offered_qos_profiles=qos
            )

    def _write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        info = self.topics[topic]
        if self._coded(info.msgtype):
            opts = self.options
            coded = encode(data, self.store, opts.images, opts.png_level, opts.jpeg_quality)
            if coded is not None:
                if info.coded_conn is None:
                    stored = compressed_topic(topic)
                    info.coded_conn = self._writer.add_connection(
                        stored, COMPRESSED, typestore=self.store, offered_qos_profiles=info.qos
                    )
                    self._coded_pairs.append(f'{stored}={topic}={opts.images}')
                self._writer.write(info.coded_conn, timestamp_ns, coded)
                info.written += 1
                return
            if info.conn is None:  # not representable by the codec: keep it raw
                info.conn = self._writer.add_connection(
                    topic, msgtype=IMAGE, typestore=self.store, offered_qos_profiles=info.qos
                )
        self._writer.write(info.conn, timestamp_ns, data)
        info.written += 1

    @property
    def error(self) -> str | None:
        """The first write error and how many there were (the recording continues), or None."""
        if self._error is None:
            return None
        return f'{self._error} ({self._errors} write error(s) in all)'

    def pending(self) -> int:
        return self._queue.qsize()

    def close(self) -> None:
        """Drain, write metadata.yaml and close. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(None)
        self._thread.join()


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class TopicSummary:
    topic: str
    msgtype: str
    count: int
    qos: tuple = ()
    serialization_format: str = 'cdr'


@dataclass(frozen=True)
class BagSummary:
    """What ``mission.py info`` prints. Times in ns (log time)."""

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

    @property
    def duration(self) -> float:
        """Seconds between the first and the last message."""
        return max(0, self.end_ns - self.start_ns) * 1e-9


def _storage_files(path: Path) -> list[Path]:
    if not path.is_dir():
        return [path]
    return sorted(p for p in path.iterdir() if p.suffix in ('.mcap', '.db3'))


def _what(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text if isinstance(exc, BagError) else f'{text} ({type(exc).__name__})'


REINDEX_HINT = 'run `mission.py reindex {bag}` (or `ros2 bag reindex {bag}`) to recover it'


def bag_dir(path: str | Path) -> Path:
    """The bag directory of ``path`` (a storage file inside a bag names its directory).

    BagError when it does not exist, is not a bag, or is an unclosed recording (no
    metadata.yaml: the hint says to reindex it).
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if path.is_file():
        if path.suffix in ('.mcap', '.db3') and (path.parent / 'metadata.yaml').is_file():
            return path.parent
        if path.suffix == '.mcap':
            raise BagError(
                f'{path}: an MCAP file without the metadata.yaml of a rosbag2 directory; '
                + REINDEX_HINT.format(bag=path.parent)
            )
        raise BagError(f'{path}: not a bag (a rosbag2 bag is a directory with metadata.yaml)')
    if not (path / 'metadata.yaml').exists():
        files = _storage_files(path)
        if not files:
            raise BagError(f'{path}: not a bag (no metadata.yaml, no .mcap or .db3 file)')
        names = ', '.join(p.name for p in files)
        raise BagError(
            f'{path}: metadata.yaml is missing ({names}); the recording was not closed '
            '(killed?); ' + REINDEX_HINT.format(bag=path)
        )
    return path


class BagReader:
    """Opens a rosbag2 (dir) with rosbags' AnyReader; every failure becomes a BagError."""

    def __init__(self, path: str | Path, store: object | None = None) -> None:
        self.path = bag_dir(path)
        self.store = store if store is not None else make_typestore()
        try:
            self._reader = AnyReader([self.path], default_typestore=self.store)
            self._reader.open()
        except Exception as exc:  # noqa: BLE001 - any parse failure is a bad bag
            raise BagError(
                f'{self._where()}: truncated or corrupt bag, cannot open it: {_what(exc)}'
            ) from None
        self.connections = list(self._reader.connections)

    def _where(self) -> str:
        files = _storage_files(self.path)
        return str(files[0]) if len(files) == 1 else str(self.path)

    def close(self) -> None:
        try:
            self._reader.close()
        except Exception:  # noqa: BLE001, S110 - closing a broken bag
            pass

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def metadata(self) -> dict:
        """metadata.yaml's ``rosbag2_bagfile_information`` mapping ({} when unreadable)."""
        try:
            meta = yaml.safe_load((self.path / 'metadata.yaml').read_text()) or {}
            info = meta.get('rosbag2_bagfile_information', {})
        except (OSError, yaml.YAMLError, AttributeError):
            return {}
        return info if isinstance(info, dict) else {}

    @property
    def custom_data(self) -> dict:
        """The metadata's custom_data mapping ({} when absent)."""
        data = self.metadata.get('custom_data') or {}
        return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}

    def compressed_images(self) -> dict[str, tuple[str, str]]:
        """Stored compressed topic -> (original Image topic, codec 'jpeg' or 'png')."""
        data = self.custom_data
        pairs = {}
        for item in filter(None, data.get(PNG_KEY, '').split(';')):
            stored, _, original = item.partition('=')
            pairs[stored] = (original, 'png')
        for item in filter(None, data.get(IMAGES_KEY, '').split(';')):
            stored, original, codec = (item.split('=') + ['', ''])[:3]
            pairs[stored] = (original, codec or 'png')
        present = {c.topic for c in self.connections if c.msgtype == COMPRESSED}
        return {k: v for k, v in pairs.items() if k in present}

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[object, int, bytes]]:
        """(connection, log time ns, serialized bytes) in log-time order."""
        conns = self.connections
        if topics is not None:
            wanted = set(topics)
            conns = [c for c in conns if c.topic in wanted]
        if not conns:
            return
        it = self._reader.messages(connections=conns)
        while True:
            try:
                conn, stamp, data = next(it)
            except StopIteration:
                return
            except Exception as exc:  # noqa: BLE001 - truncated chunk, bad index, ...
                raise BagError(f'{self._where()}: corrupt or truncated: {_what(exc)}') from None
            yield conn, stamp, data

    def decoded(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, object]]:
        """(topic, log time ns, deserialized message)."""
        for conn, stamp, data in self.messages(topics):
            try:
                msg = self._reader.deserialize(data, conn.msgtype)
            except Exception as exc:  # noqa: BLE001
                raise BagError(
                    f'{self._where()}: message on {conn.topic} at {stamp} ns does not decode as '
                    f'{conn.msgtype}: {_what(exc)}'
                ) from None
            yield conn.topic, stamp, msg


def verify_bag(path: str | Path, store: object | None = None) -> BagSummary:
    """Check a whole bag before using it; BagError naming the file and what is wrong.

    MCAP files are read with the independent mcap reader (record structure, and chunk CRCs
    where the writer stored them; rosbags 0.11 writes none), then every message is decoded
    with rosbags.
    """
    return summarize(path, store, verify=True)


def _verify_mcap(path: Path) -> None:
    """Read every record of an MCAP file with the independent mcap reader, checking CRCs."""
    from mcap.reader import make_reader

    try:
        with open(path, 'rb') as f:
            for _ in make_reader(f, validate_crcs=True).iter_messages():
                pass
    except Exception as exc:  # noqa: BLE001 - any failure is a bad file
        raise BagError(f'{path}: corrupt or truncated (mcap check): {_what(exc)}') from None


def summarize(path: str | Path, store: object | None = None, verify: bool = True) -> BagSummary:
    """Topics, types, counts, duration; ``verify`` reads and decodes every message."""
    with BagReader(path, store) as reader:
        files = _storage_files(reader.path)
        if verify:
            for f in files:
                if f.suffix == '.mcap':
                    _verify_mcap(f)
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
            start = reader._reader.start_time
            end = reader._reader.end_time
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
        )
