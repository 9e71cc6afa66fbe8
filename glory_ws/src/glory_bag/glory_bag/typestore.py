"""The rosbags typestore of Glory's bags: Jazzy's standard types plus glory_msgs (no rclpy).

Types that the standard store lacks are registered from their installed definitions
(``share/<pkg>/msg/<Name>.msg`` of the ament prefixes, found by
:func:`glory_common.resources.interface_dir`); glory_msgs' from the installed share directory,
else the source tree. The types rosidl derives from a ``.action`` or ``.srv`` file (the action
topics' ``pkg/action/Name_FeedbackMessage``, a service event's ``pkg/srv/Name_Event``, ...)
come from that file (:mod:`glory_bag.derived_types`), and :func:`message_definition` gives
their MCAP schema text, which rosbags cannot generate for them.
"""

from __future__ import annotations

from pathlib import Path
import re

from glory_common.resources import MissingResourceError, interface_dir
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from .derived_types import derived_texts, parse_derived
from .errors import BagError

SEPARATOR = '=' * 80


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


def _definition_file(pkg: str, kind: str, name: str) -> Path | None:
    """``share/<pkg>/<kind>/<name>.<kind>`` of the ament prefixes (or the source tree)."""
    try:
        path = interface_dir(pkg, kind) / f'{name}.{kind}'
    except MissingResourceError:
        return None
    return path if path.is_file() else None


def derived_definitions(msgtype: str) -> dict[str, str] | None:
    """For a type derived from a ``.action``/``.srv``: every type of that interface -> its
    ``.msg`` text, from the installed file; None when ``msgtype`` is not one or the file is not
    installed."""
    derived = parse_derived(msgtype)
    if derived is None:
        return None
    path = _definition_file(derived.package, derived.kind, derived.name)
    if path is None:
        return None
    try:
        texts = derived_texts(derived.interface, path.read_text())
    except ValueError:
        return None
    return texts if msgtype in texts else None


def _parse(text: str, name: str) -> dict:
    """rosbags' parse of one ``.msg`` text, with rosidl's names: ``pkg/srv/Name_Event`` stays
    so (rosbags makes it ``pkg/srv/msg/Name_Event``), and a type named without its package in a
    ``.srv`` or ``.action`` file is the package's message (``GoalInfo`` in
    ``action_msgs/srv/CancelGoal.srv`` is ``action_msgs/msg/GoalInfo``)."""

    def fix_name(value: str) -> str:
        parts = value.split('/')
        if len(parts) == 3 and parts[1] in ('srv', 'action') and parse_derived(value) is None:
            return f'{parts[0]}/msg/{parts[2]}'
        return value

    def fix(value: object) -> object:
        if isinstance(value, str):
            value = value.replace('/srv/msg/', '/srv/')
            return fix_name(value) if value.count('/') == 2 else value
        if isinstance(value, (tuple, list)):
            return type(value)(fix(v) for v in value)
        return value

    return {fix(k): fix(v) for k, v in get_types_from_msg(text, name).items()}


def _register_text(store: object, msgtype: str) -> bool:
    """Register ``msgtype``'s own definition (not what it refers to); False: not found."""
    texts = derived_definitions(msgtype)
    if texts is not None:
        types: dict = {}
        for name, text in texts.items():
            types.update(_parse(text, name))
        store.register(types)
        return True
    try:
        pkg, kind, name = msgtype.split('/')
    except ValueError:
        return False
    path = _definition_file(pkg, kind, name)
    if path is None:
        return False
    store.register(_parse(path.read_text(), msgtype))
    return True


def register_type(store: object, msgtype: str, depth: int = 0) -> bool:
    """Register ``pkg/msg/Name`` (and what it uses) from its installed definition.

    For topics of packages other than glory_msgs that the standard typestore lacks: the
    definition comes from ``share/<pkg>/msg/<Name>.msg`` of the ament prefixes
    (:func:`glory_common.resources.interface_dir`); a type derived from an action or a service
    (``pkg/action/Name_FeedbackMessage``, ``pkg/srv/Name_Event``) from the ``.action`` or
    ``.srv`` file. Returns False when the definition is nowhere to be found.
    """
    if msgtype in store.fielddefs:
        return True
    if depth > 20 or not _register_text(store, msgtype):
        return False
    for _ in range(50):  # register the types it refers to, until its definition is complete
        try:
            store.hash_rihs01(msgtype)
            return True
        except Exception as exc:  # noqa: BLE001 - rosbags names the missing type
            found = re.search(r"'([A-Za-z0-9_]+/[A-Za-z0-9_]+/[A-Za-z0-9_]+)'", str(exc))
            missing = found.group(1) if found else None
            if not missing or missing == msgtype or not register_type(store, missing, depth + 1):
                return False
    return False


def _referenced(store: object, msgtype: str) -> list[str]:
    """The complex types the fields of ``msgtype`` refer to, in field order."""
    out: list[str] = []
    for _name, desc in store.fielddefs[msgtype][1]:
        node, rest = desc
        if node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            node, rest = rest[0]
        if node == Nodetype.NAME and rest not in out:
            out.append(rest)
    return out


def _header_name(msgtype: str) -> str:
    """The name a schema's ``MSG:`` line gives a type: ``pkg/Name`` for messages (as rosbags
    and the ``.msg`` files write them), the full name for the action- and service-derived
    types, as rosbag2's message definition source writes them (and as their fields name them:
    rosbags and rosbag2 read ``pkg/action/Name_Feedback``; the ``mcap`` library's ROS 2
    decoder 0.6 refuses such a field, rosbag2's own output included)."""
    pkg, kind, name = msgtype.split('/')
    return f'{pkg}/{name}' if kind == 'msg' else msgtype


def message_definition(store: object, msgtype: str) -> str:
    """The ``ros2msg`` schema text of ``msgtype`` (registered in ``store``): its definition,
    then each type it refers to after a ``MSG: name`` separator, as rosbag2 writes it.

    A regular message's text is rosbags' own; a type derived from an action or a service is
    rosidl's derived text (:mod:`glory_bag.derived_types`), with its dependencies in the same
    layout (:func:`_header_name`).
    """
    texts = derived_definitions(msgtype) or {}
    if not texts:
        return store.generate_msgdef(msgtype, ros_version=2)[0]

    def own_text(name: str) -> str:
        if name in texts:
            return texts[name]
        return store.generate_msgdef(name, ros_version=2)[0].split(SEPARATOR)[0]

    parts = [own_text(msgtype)]
    seen = {msgtype}
    todo = list(_referenced(store, msgtype))
    while todo:
        name = todo.pop(0)
        if name in seen:
            continue
        seen.add(name)
        parts.append(f'{SEPARATOR}\nMSG: {_header_name(name)}\n{own_text(name)}')
        todo.extend(_referenced(store, name))
    return ''.join(p if p.endswith('\n') else p + '\n' for p in parts)


def register_definition(store: object, msgtype: str, encoding: str, text: str) -> None:
    """Make ``msgtype`` known to ``store``: its installed definition, else the definition a bag
    carries for it (``ros2idl``; ``ros2msg``: the type's text, then ``MSG: name`` sections), with
    rosidl's names kept (rosbags' own parse turns ``pkg/srv/Name_Event`` into
    ``pkg/srv/msg/...``, so it cannot read a service event topic). BagError when neither
    describes it."""
    if register_type(store, msgtype):
        return
    if encoding == 'ros2idl' and text:  # as rosbags' AnyReader reads it
        parts = text.split(SEPARATOR + '\n')[1:] if text.startswith(SEPARATOR) else [text]
        for part in parts:
            store.register(
                get_types_from_idl(part.split('\n', 1)[1] if part.startswith('IDL: ') else part)
            )
        return
    if encoding != 'ros2msg' or not text:
        raise BagError(f'type {msgtype}: not installed and no definition in the bag')
    sections = text.split(SEPARATOR + '\n')
    types = dict(_parse(sections[0], msgtype))
    for section in sections[1:]:
        header, _, body = section.partition('\n')
        sub = header.removeprefix('MSG: ').strip()
        if sub.count('/') == 1:
            sub = sub.replace('/', '/msg/', 1)
        types.update(_parse(body, sub))
    store.register(types)
