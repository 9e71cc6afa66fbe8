"""Interface types by name, from the installed interface packages (the ament index).

``std_msgs/msg/String`` (or ros2cli's short ``std_msgs/String``) -> the rosidl-generated Python
class, found through the ament index's ``rosidl_interfaces`` resource and imported from the
package's generated module: no hand-kept list. Also lists every installed interface and finds
an interface's definition file (``share/<pkg>/msg/<Name>.msg``), for ``ros2 interface``.
ROS-free apart from the generated modules themselves (no rclpy).
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
import sys

KINDS = ('msg', 'srv', 'action')


class InterfaceError(LookupError):
    """An interface name that is malformed or not installed (message says which and why)."""


def ensure_ament_prefix() -> None:
    """Put this Python's prefix (the venv) on AMENT_PREFIX_PATH when it holds an ament index.

    The pip wheels install the ROS prefix into the venv but set no AMENT_PREFIX_PATH; on a
    sourced ROS install the variable is already set and this adds the venv only if it has an
    index of its own.
    """
    prefix = sys.prefix
    if not (Path(prefix) / 'share' / 'ament_index').is_dir():
        return
    paths = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if prefix not in paths:
        os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join([*paths, prefix])


def split_name(identifier: str, kind: str) -> tuple[str, str, str]:
    """'pkg/msg/Name' or 'pkg/Name' -> (pkg, kind, Name); InterfaceError when malformed."""
    parts = identifier.split('/')
    if len(parts) == 2:
        parts = [parts[0], kind, parts[1]]
    if len(parts) != 3 or not all(parts) or any(not p.isidentifier() for p in parts):
        raise InterfaceError(
            f"Invalid name '{identifier}'. Expected 'package/{kind}/Name' "
            f"(e.g. 'std_msgs/{kind}/String')"
        )
    if parts[1] != kind:
        raise InterfaceError(
            f"'{identifier}' is not a {_KIND_WORD[kind]} name: expected "
            f"'{parts[0]}/{kind}/{parts[2]}'"
        )
    return parts[0], parts[1], parts[2]


_KIND_WORD = {'msg': 'message', 'srv': 'service', 'action': 'action'}


def interface_packages() -> dict[str, str]:
    """Every package that installs interfaces -> its prefix."""
    ensure_ament_prefix()
    from ament_index_python import get_resources

    return dict(get_resources('rosidl_interfaces'))


def package_interfaces(package: str) -> list[str]:
    """'msg/Name', 'srv/Name', 'action/Name' entries of one package (hidden ones dropped)."""
    ensure_ament_prefix()
    from ament_index_python import get_resource

    content, _ = get_resource('rosidl_interfaces', package)
    names = set()
    for line in content.splitlines():
        stem, _, ext = line.rpartition('.')
        kind = stem.split('/', 1)[0]
        if kind in KINDS and ext in ('idl', kind) and '_' not in line:
            names.add(stem)
    return sorted(names)


def all_interfaces(kind: str) -> dict[str, list[str]]:
    """package -> ['msg/Name', ...] of one kind, for ``ros2 interface list``."""
    out: dict[str, list[str]] = {}
    for package in sorted(interface_packages()):
        names = [n for n in package_interfaces(package) if n.startswith(kind + '/')]
        if names:
            out[package] = names
    return out


def _import(identifier: str, kind: str) -> type:
    pkg, kind, name = split_name(identifier, kind)
    packages = interface_packages()
    if pkg not in packages:
        raise InterfaceError(
            f"Unknown package '{pkg}' in '{identifier}': no installed interface package of that "
            'name (`ros2 interface packages` lists them)'
        )
    if f'{kind}/{name}' not in package_interfaces(pkg):
        raise InterfaceError(
            f"Unknown {_KIND_WORD[kind]} '{name}' in package '{pkg}' "
            f'(`ros2 interface package {pkg}` lists its interfaces)'
        )
    try:
        module = importlib.import_module(f'{pkg}.{kind}')
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise InterfaceError(
            f"'{identifier}' is in the ament index but its Python module does not import: {exc}"
        ) from None


def get_message(identifier: str) -> type:
    """The generated message class of 'pkg/msg/Name' (InterfaceError when not installed), or of
    a type rosidl derives from an action or a service, as ros2cli takes them on action topics:
    'pkg/action/Name_FeedbackMessage', 'pkg/action/Name_GetResult_Response', 'pkg/srv/Name_Event'.
    """
    parts = identifier.split('/')
    if len(parts) == 3 and parts[1] in ('action', 'srv') and '_' in parts[2]:
        from glory_common.session import MessageTypeError, message_class

        try:
            cls = message_class(identifier)
        except MessageTypeError as exc:
            raise InterfaceError(str(exc)) from None
        if not hasattr(cls, 'SLOT_TYPES'):
            raise InterfaceError(f"Expected the full name of a message, got '{identifier}'")
        return cls
    cls = _import(identifier, 'msg')
    if not hasattr(cls, 'SLOT_TYPES'):
        raise InterfaceError(f"Expected the full name of a message, got '{identifier}'")
    return cls


def get_service(identifier: str) -> type:
    """The generated service class of 'pkg/srv/Name'."""
    cls = _import(identifier, 'srv')
    if not (hasattr(cls, 'Request') and hasattr(cls, 'Response')):
        raise InterfaceError(f"Expected the full name of a service, got '{identifier}'")
    return cls


def get_action(identifier: str) -> type:
    """The generated action class of 'pkg/action/Name'."""
    cls = _import(identifier, 'action')
    if not all(hasattr(cls, a) for a in ('Goal', 'Result', 'Feedback')):
        raise InterfaceError(f"Expected the full name of an action, got '{identifier}'")
    return cls


def interface_path(identifier: str) -> Path:
    """The definition file (.msg/.srv/.action, else .idl) of 'pkg/kind/Name'."""
    parts = identifier.split('/')
    if len(parts) != 3 or not all(parts):
        raise InterfaceError(f"Invalid name '{identifier}'. Expected three parts separated by '/'")
    pkg, kind, name = parts
    if kind not in KINDS:
        raise InterfaceError(f"Invalid name '{identifier}': the middle part is one of {KINDS}")
    packages = interface_packages()
    if pkg not in packages:
        raise InterfaceError(f"Unknown package '{pkg}'")
    share = Path(packages[pkg]) / 'share' / pkg / kind
    for ext in (kind, 'idl'):
        path = share / f'{name}.{ext}'
        if path.is_file():
            return path
    raise InterfaceError(f"Could not find the interface '{identifier}'")


def type_name(cls: type) -> str:
    """'pkg/msg/Name' of a generated message class (from its module path)."""
    module = cls.__module__.split('.')
    return f'{module[0]}/{module[1]}/{cls.__name__}'
