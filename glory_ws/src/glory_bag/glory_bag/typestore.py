"""The rosbags typestore of Glory's bags: Jazzy's standard types plus glory_msgs (no rclpy).

Types that the standard store lacks are registered from their installed definitions
(``share/<pkg>/msg/<Name>.msg`` of the ament prefixes, found by
:func:`glory_common.resources.interface_dir`); glory_msgs' from the installed share directory,
else the source tree.
"""

from __future__ import annotations

import re

from glory_common.resources import MissingResourceError, interface_dir
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from .errors import BagError


def make_typestore() -> object:
    """Jazzy's standard types plus every glory_msgs message (BagError when not installed)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    try:
        msg_dir = interface_dir('glory_msgs', 'msg')
    except MissingResourceError as exc:
        raise BagError(str(exc)) from None
    types: dict = {}
    for path in sorted(msg_dir.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'glory_msgs/msg/{path.stem}'))
    store.register(types)
    return store


def register_type(store: object, msgtype: str, depth: int = 0) -> bool:
    """Register ``pkg/msg/Name`` (and what it uses) from its installed .msg file.

    For topics of packages other than glory_msgs that the standard typestore lacks: the
    definition comes from ``share/<pkg>/msg/<Name>.msg`` of the ament prefixes
    (:func:`glory_common.resources.interface_dir`). Returns False when the definition is
    nowhere to be found.
    """
    if msgtype in store.fielddefs:
        return True
    if depth > 20:
        return False
    try:
        pkg, kind, name = msgtype.split('/')
    except ValueError:
        return False
    try:
        path = interface_dir(pkg, kind) / f'{name}.{kind}'
    except MissingResourceError:
        return False
    if not path.is_file():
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
