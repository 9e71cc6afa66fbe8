"""What a message field is, from its ``SLOT_TYPES`` entry (rosidl_parser definitions).

The generated message classes carry rosidl_parser objects; matching them by class name along
the MRO (``is_a(slot, 'AbstractNestedType')``) needs no import of rosidl_parser here.
"""

from __future__ import annotations

from typing import Any


def is_a(slot: Any, name: str) -> bool:
    """``isinstance(slot, rosidl_parser.definition.<name>)`` without importing rosidl_parser."""
    return any(cls.__name__ == name for cls in type(slot).__mro__)


def namespaced_name(slot: Any) -> str:
    """'pkg/msg/Name' of a NamespacedType."""
    return '/'.join(slot.namespaced_name())


def type_name(value_type: Any) -> str:
    """The element type's name as ros2cli prints it in ``--no-arr`` abbreviations."""
    if is_a(value_type, 'BasicType'):
        return value_type.typename
    if is_a(value_type, 'AbstractString'):
        return 'string'
    if is_a(value_type, 'AbstractWString'):
        return 'wstring'
    if is_a(value_type, 'NamespacedType'):
        return namespaced_name(value_type)
    if is_a(value_type, 'NamedType'):
        return value_type.name
    return 'unknown'
