"""Writing a mission bag with the rosbags library: :class:`BagRecorder` (no rclpy).

Messages travel as serialized CDR bytes, exactly as rclpy's ``raw=True`` subscriptions deliver
them and as rclpy publishers accept them.

Camera frames (a raw 800x600 bgr8 frame is 1.44 MB, 43 MB/s at 30 Hz; codecs in
:mod:`glory_bag.images`): ``images='jpeg'`` stores each kept frame as a JPEG
``sensor_msgs/msg/CompressedImage`` on ``<topic>/compressed`` (``jpeg_quality``), which the
player decodes back to an ``Image``; ``images='raw'`` keeps each ``sensor_msgs/msg/Image`` byte
for byte (bit-exact replay; ``compression='zstd'`` compresses the MCAP chunks losslessly);
``images='png'`` is lossless PNG on ``<topic>/compressed`` (20-40 ms of CPU per frame);
``images='skip'`` drops frames. ``image_every`` keeps every Nth frame. The defaults and the
figures they were chosen from are in config/record.yaml and docs/missions.md. A recorder that
falls behind drops frames (never other messages) once ``max_pending_images`` are waiting, and
counts them. The compressed topics are listed in the metadata's ``custom_data``. The files
are written as rosbag2 writes them, with chunk CRCs (:class:`glory_bag.storage.Rosbag2Writer`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
import queue
import threading

from rosbags.interfaces import Qos
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

from .errors import BagError
from .images import COMPRESSED, IMAGE, IMAGES_KEY, compressed_topic, encode
from .storage import Rosbag2Writer

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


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
class RecordedTopic:
    """One topic of a recording: its type, offered QoS, connections and counts."""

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
        self.topics: dict[str, RecordedTopic] = {}
        self._coded_pairs: list[str] = []
        self._queue: queue.Queue = queue.Queue()
        self._writer = Rosbag2Writer(
            self.path, version=9, storage_plugin=STORAGES[options.storage]
        )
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
        self.topics[topic] = RecordedTopic(msgtype, list(qos))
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
            info.conn = self._writer.add_typed_connection(
                topic, msgtype, self.store, offered_qos_profiles=qos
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
