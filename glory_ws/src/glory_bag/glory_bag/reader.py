"""Reading a mission bag with rosbags: :class:`BagReader`, :func:`bag_dir` (no rclpy).

rosbags' rosbag2 ``Reader`` reads the files; the messages decode with Glory's typestore, each
bag type registered from its installed definition, else from the definition the bag carries
(:func:`glory_bag.typestore.register_definition`; rosbags' ``AnyReader`` cannot read a bag with
a service event topic, ``pkg/srv/Name_Event``, whatever else it holds). Every failure is a
:class:`~glory_bag.errors.BagError` naming the file: a path that is not a bag, an unclosed
recording (the hint says to reindex it), a truncated or corrupt file (a cut-off MCAP file: the
same hint). Camera frames stored compressed are listed by :meth:`BagReader.compressed_images`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path

from rosbags.rosbag2 import Reader
import yaml

from .errors import BagError
from .images import COMPRESSED, IMAGES_KEY, PNG_KEY
from .typestore import make_typestore, register_definition


def _encoding(conn: object) -> str:
    """'ros2msg' or 'ros2idl': the format of the definition a connection carries."""
    fmt = getattr(getattr(conn, 'msgdef', None), 'format', None)
    return 'ros2idl' if getattr(fmt, 'name', '') == 'IDL' else 'ros2msg'


def storage_files(path: Path) -> list[Path]:
    """The .mcap / .db3 files of a bag directory (a file: itself)."""
    if not path.is_dir():
        return [path]
    return sorted(p for p in path.iterdir() if p.suffix in ('.mcap', '.db3'))


def error_text(exc: BaseException) -> str:
    """An exception as one line: its text, and its type unless it is a BagError."""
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
        files = storage_files(path)
        if not files:
            raise BagError(f'{path}: not a bag (no metadata.yaml, no .mcap or .db3 file)')
        names = ', '.join(p.name for p in files)
        raise BagError(
            f'{path}: metadata.yaml is missing ({names}); the recording was not closed '
            '(killed?); ' + REINDEX_HINT.format(bag=path)
        )
    return path


class BagReader:
    """Opens a rosbag2 (dir) with rosbags' rosbag2 Reader; every failure becomes a BagError."""

    def __init__(self, path: str | Path, store: object | None = None) -> None:
        self.path = bag_dir(path)
        self.store = store if store is not None else make_typestore()
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except Exception as exc:  # noqa: BLE001 - any parse failure is a bad bag
            hint = ''
            mcaps = [f for f in storage_files(self.path) if f.suffix == '.mcap']
            if mcaps:
                hint = (
                    '; the file was cut off or damaged after its metadata.yaml was written (a '
                    'partial copy, a full disk?); '
                    + REINDEX_HINT.format(bag=self.path)
                    + f' (the file as it is is kept as {mcaps[0].name}.unindexed)'
                )
            raise BagError(
                f'{self._where()}: truncated or corrupt bag, cannot open it: '
                f'{error_text(exc)}{hint}'
            ) from None
        self.connections = list(self._reader.connections)
        for conn in self.connections:
            if conn.msgtype not in self.store.fielddefs:
                try:
                    register_definition(
                        self.store, conn.msgtype, _encoding(conn), conn.msgdef.data or ''
                    )
                except Exception as exc:  # noqa: BLE001 - a definition rosbags cannot parse
                    self.close()
                    raise BagError(
                        f'{self._where()}: topic {conn.topic}: type {conn.msgtype} cannot be '
                        f'read: {error_text(exc)}'
                    ) from None

    def _where(self) -> str:
        files = storage_files(self.path)
        return str(files[0]) if len(files) == 1 else str(self.path)

    @property
    def start_ns(self) -> int:
        """Log time of the first message [ns], from the bag's index."""
        return int(self._reader.start_time)

    @property
    def end_ns(self) -> int:
        """Log time of the last message [ns], from the bag's index."""
        return int(self._reader.end_time)

    def deserialize(self, data: bytes, msgtype: str) -> object:
        """One serialized message as a rosbags message object (rosbags' errors as they are)."""
        return self.store.deserialize_cdr(data, msgtype)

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
                raise BagError(
                    f'{self._where()}: corrupt or truncated: {error_text(exc)}'
                ) from None
            yield conn, stamp, data

    def decoded(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, object]]:
        """(topic, log time ns, deserialized message)."""
        for conn, stamp, data in self.messages(topics):
            try:
                msg = self.deserialize(data, conn.msgtype)
            except Exception as exc:  # noqa: BLE001
                raise BagError(
                    f'{self._where()}: message on {conn.topic} at {stamp} ns does not decode as '
                    f'{conn.msgtype}: {error_text(exc)}'
                ) from None
            yield conn.topic, stamp, msg
