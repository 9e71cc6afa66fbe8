"""Writing a rosbag2 directory as rosbag2 writes it: :class:`Rosbag2Writer` (no rclpy).

rosbags' ``Writer`` composes ``metadata.yaml`` and the connections (offered QoS, type hashes);
two things of it differ from rosbag2 and are changed here:

- the MCAP file goes through the ``mcap`` library's writer (:class:`McapStorage`), which
  computes every chunk's CRC-32 (rosbags 0.11 writes 0, "not computed", so a damaged chunk
  decodes without a word) and the summary CRC, and writes rosbag2's ``rosbag2`` metadata
  record with ``ROS_DISTRO``. (rosbag2's own MCAP plugin leaves chunk CRCs off unless its
  storage configuration sets ``noChunkCRC: false``; the ``mcap`` library's writer has them on
  by default, and that is what Glory's bags use: ``info``, ``play``, ``report`` and ``reindex``
  check them, :mod:`glory_bag.integrity`.)
- ``ros_distro``: rosbags writes ``rosbags``; rosbag2 writes the distribution (``jazzy``),
  which ``ros2 bag info`` prints as ``ROS Distro``. Here: ``$ROS_DISTRO``, else ``jazzy`` (the
  distribution of the pinned wheels and of the typestore).

Types rosbags cannot describe (those rosidl derives from an action or a service) get their
schema from :func:`glory_bag.typestore.message_definition`.
"""

from __future__ import annotations

from importlib.metadata import version
import os
from pathlib import Path

from mcap.writer import CompressionType
from mcap.writer import Writer as McapFileWriter
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
import yaml

from .derived_types import parse_derived
from .typestore import message_definition

DEFAULT_DISTRO = 'jazzy'
CHUNK_SIZE = 1 << 20  # bytes of records per chunk before compression, as rosbags writes them


def ros_distro() -> str:
    """The distribution a bag records: ``$ROS_DISTRO`` (as rosbag2), else ``jazzy``."""
    return os.environ.get('ROS_DISTRO', '').strip() or DEFAULT_DISTRO


def with_distro(metadata: str) -> str:
    """rosbags' serialized ``rosbag2_bagfile_information`` with rosbag2's ``ros_distro``."""
    info = yaml.safe_load(metadata) or {}
    info['ros_distro'] = ros_distro()
    return yaml.safe_dump(info, sort_keys=False).strip()


class McapStorage:
    """rosbags' storage-writer protocol on the ``mcap`` library's writer (chunk CRCs on)."""

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        self.path = path / f'{path.name}.mcap'
        self._file = self.path.open('xb')
        kind = CompressionType.ZSTD if compression == CompressionMode.STORAGE else None
        self._mcap = McapFileWriter(
            self._file,
            chunk_size=CHUNK_SIZE,
            compression=kind or CompressionType.NONE,
            enable_crcs=True,
        )
        self._mcap.start(profile='ros2', library=f'glory_bag (mcap {version("mcap")})')
        self._schemas: dict[str, int] = {}  # msgtype -> schema id
        self._channels: dict[int, int] = {}  # rosbags connection id -> channel id

    def add_msgtype(self, connection: object) -> None:
        """Register the connection's type as an MCAP schema (its message definition)."""
        msgdef = connection.msgdef
        encoding = 'ros2msg' if msgdef.format.name == 'MSG' else 'ros2idl'
        self._schemas[connection.msgtype] = self._mcap.register_schema(
            connection.msgtype, encoding, msgdef.data.encode()
        )

    def add_connection(self, connection: object, offered_qos_profiles: str) -> None:
        """A channel per connection, with rosbag2's channel metadata."""
        self._channels[connection.id] = self._mcap.register_channel(
            connection.topic,
            connection.ext.serialization_format,
            self._schemas[connection.msgtype],
            {'offered_qos_profiles': offered_qos_profiles, 'topic_type_hash': connection.digest},
        )

    def write(self, connection: object, timestamp: int, data: bytes | memoryview) -> None:
        """One message at log (and publish) time ``timestamp`` [ns]."""
        self._mcap.add_message(
            self._channels[connection.id], timestamp, bytes(data), timestamp, sequence=0
        )

    def close(self, _version: int, metadata: str) -> None:
        """rosbag2's metadata record (``ROS_DISTRO``; rosbags' ``serialized_metadata`` too),
        then the summary and footer."""
        self._mcap.add_metadata(
            'rosbag2', {'ROS_DISTRO': ros_distro(), 'serialized_metadata': with_distro(metadata)}
        )
        self._mcap.finish()
        self._file.close()

    def abort(self) -> None:
        """Close the file as it is (no summary: ``reindex`` recovers it)."""
        self._file.close()


class Sqlite3Storage(Sqlite3Writer):
    """rosbags' sqlite3 storage, storing rosbag2's ``ros_distro`` in the bag's metadata table."""

    def close(self, version: int, metadata: str) -> None:
        super().close(version, with_distro(metadata))


class Rosbag2Writer(Writer):
    """rosbags' ``Writer`` writing what rosbag2 writes (see the module doc)."""

    STORAGE_PLUGINS = {StoragePlugin.MCAP: McapStorage, StoragePlugin.SQLITE3: Sqlite3Storage}

    def add_typed_connection(
        self, topic: str, msgtype: str, store: object, **kwargs: object
    ) -> object:
        """``add_connection`` for any registered type, including the action- and
        service-derived ones whose schema rosbags cannot generate."""
        if parse_derived(msgtype) is not None:
            return self.add_connection(
                topic,
                msgtype,
                msgdef=message_definition(store, msgtype),
                rihs01=store.hash_rihs01(msgtype),
                **kwargs,
            )
        return self.add_connection(topic, msgtype, typestore=store, **kwargs)

    def close(self) -> None:
        """Close as rosbags does, then give metadata.yaml rosbag2's ``ros_distro``."""
        super().close()
        meta = yaml.safe_load(self.metapath.read_text())
        meta['rosbag2_bagfile_information']['ros_distro'] = ros_distro()
        tmp = self.metapath.with_suffix('.yaml.tmp')
        tmp.write_text(yaml.safe_dump(meta, sort_keys=False))
        tmp.replace(self.metapath)
