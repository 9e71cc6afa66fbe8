"""The rosbags typestore of Glory's bags: Jazzy's standard types plus glory_msgs (no rclpy).

Types that the standard store lacks are registered from their installed ``.msg`` files
(``<prefix>/share/<pkg>/msg/<Name>.msg`` of the ament prefixes), glory_msgs' from the ament
share dirs or the source tree.
"""

from __future__ import annotations

from collections.abc import Sequence
import os
from pathlib import Path
import re
import sys

from rosbags.typesys import Stores, get_types_from_msg, get_typestore


class BagError(Exception):
    """A bag that cannot be read or written; the message names the file and what is wrong."""


def msg_dirs() -> list[Path]:
    """Where glory_msgs' .msg files are: the ament share dirs, then the source tree."""
    dirs = []
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / 'share' / 'glory_msgs' / 'msg')
    venv = os.environ.get('VIRTUAL_ENV')
    if venv:
        dirs.append(Path(venv) / 'share' / 'glory_msgs' / 'msg')
    dirs.append(Path(sys.prefix) / 'share' / 'glory_msgs' / 'msg')
    dirs.append(Path(__file__).resolve().parents[2] / 'glory_msgs' / 'msg')
    return [d for d in dirs if d.is_dir()]


def make_typestore(extra_dirs: Sequence[Path] = ()) -> object:
    """Jazzy's standard types plus glory_msgs (registered from their .msg files)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    found = list(extra_dirs) + msg_dirs()
    if not found:
        raise BagError(
            'glory_msgs .msg files not found (looked in AMENT_PREFIX_PATH share dirs, the '
            'venv and glory_ws/src/glory_msgs/msg); run `make setup`'
        )
    types: dict = {}
    for d in found[:1] + list(extra_dirs):
        for path in sorted(Path(d).glob('*.msg')):
            types.update(get_types_from_msg(path.read_text(), f'glory_msgs/msg/{path.stem}'))
    store.register(types)
    return store


def _share_prefixes() -> list[Path]:
    prefixes = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    return prefixes


def register_type(store: object, msgtype: str, depth: int = 0) -> bool:
    """Register ``pkg/msg/Name`` (and what it uses) from its installed .msg file.

    For topics of packages other than glory_msgs that the standard typestore lacks: the
    definition comes from ``<prefix>/share/<pkg>/msg/<Name>.msg`` of the ament prefixes.
    Returns False when the definition is nowhere to be found.
    """
    if msgtype in store.fielddefs:
        return True
    if depth > 20:
        return False
    try:
        pkg, kind, name = msgtype.split('/')
    except ValueError:
        return False
    for prefix in _share_prefixes():
        path = prefix / 'share' / pkg / kind / f'{name}.{kind}'
        if path.is_file():
            break
    else:
        return False
    store.register(get_types_from_msg(path.read_text(), msgtype))
    for _ in range(50):  # register the types it refers to, until its definition is complete
        try:
            store.generate_msgdef(msgtype, ros_version=2)
            return True
        except Exception as exc:  # noqa: BLE001 - rosbags names the missing type
            found = re.search(r"'([A-Za-z0-9_]+/[A-Za-z0-9_]+/[A-Za-z0-9_]+)'", str(exc))
            missing = found.group(1) if found else None
            if not missing or missing == msgtype or not register_type(store, missing, depth + 1):
                return False
    return False
