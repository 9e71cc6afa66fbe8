"""A message as ros2cli prints it: YAML (block or flow style) or CSV, truncated or abbreviated.

The output is what ``ros2 topic echo`` prints on a real install (rosidl_runtime_py's
``message_to_yaml`` / ``message_to_csv``: fields in definition order, arrays and strings cut at
``truncate_length`` with ``'...'``, ``--no-arr`` / ``--no-str`` abbreviations, PyYAML with
unlimited width). ROS-free.
"""

from __future__ import annotations

import array
from collections import OrderedDict
import sys
from typing import Any

import yaml

from .slots import is_a, type_name

SEQUENCE_TYPES = (list, tuple, array.array)  # and numpy arrays (numpy is imported lazily)


def _is_sequence(value: Any) -> bool:
    return isinstance(value, SEQUENCE_TYPES) or type(value).__name__ == 'ndarray'


def _is_numpy_scalar(value: Any) -> bool:
    return type(value).__module__ == 'numpy' and hasattr(value, 'item')


class _Dumper(yaml.SafeDumper):
    """SafeDumper that keeps the field order of an OrderedDict."""


def _represent_ordered(dumper: yaml.SafeDumper, data: OrderedDict) -> yaml.MappingNode:
    items = [(dumper.represent_data(k), dumper.represent_data(v)) for k, v in data.items()]
    return yaml.MappingNode('tag:yaml.org,2002:map', items)


_Dumper.add_representer(OrderedDict, _represent_ordered)


def _abbreviate(value: Any, field_type: Any) -> str:
    name = type_name(field_type.value_type)
    if is_a(field_type, 'Array'):
        return f'<array type: {name}[{field_type.size}]>'
    if is_a(field_type, 'BoundedSequence'):
        return f'<sequence type: {name}[{field_type.maximum_size}], length: {len(value)}>'
    if is_a(field_type, 'UnboundedSequence'):
        return f'<sequence type: {name}, length: {len(value)}>'
    return 'unknown'


def is_message(value: Any) -> bool:
    return hasattr(value, 'get_fields_and_field_types') and hasattr(value, 'SLOT_TYPES')


def to_ordered(
    msg: Any, *, truncate_length: int | None = None, no_arr: bool = False, no_str: bool = False
) -> OrderedDict:
    """Message -> OrderedDict of plain Python values, in the definition's field order."""
    out: OrderedDict = OrderedDict()
    for name, field_type in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES, strict=True):
        out[name] = _value(
            getattr(msg, name),
            field_type=field_type,
            truncate_length=truncate_length,
            no_arr=no_arr,
            no_str=no_str,
        )
    return out


def _value(
    value: Any,
    *,
    field_type: Any = None,
    truncate_length: int | None = None,
    no_arr: bool = False,
    no_str: bool = False,
) -> Any:
    opts = dict(truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
    if isinstance(value, bytes):
        cut = truncate_length is not None and len(value) > truncate_length
        text = ''.join(chr(c) for c in (value[:truncate_length] if cut else value))
        return text + '...' if cut else text
    if isinstance(value, str):
        if no_str:
            return f'<string length: <{len(value)}>>'
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + '...'
        return value
    if _is_sequence(value):
        kind = tuple if isinstance(value, tuple) else list
        if no_arr and field_type is not None:
            return _abbreviate(value, field_type)
        if truncate_length is not None and len(value) > truncate_length:
            return kind([_value(v, **opts) for v in value[:truncate_length]] + ['...'])
        return kind([_value(v, **opts) for v in value])
    if isinstance(value, dict):
        return {_value(k): _value(v, **opts) for k, v in value.items()}
    if _is_numpy_scalar(value):
        return value.item()
    if isinstance(value, (bool, float, int)):
        return value
    return to_ordered(value, **opts)


def to_yaml(
    msg: Any,
    *,
    truncate_length: int | None = None,
    no_arr: bool = False,
    no_str: bool = False,
    flow_style: bool = False,
) -> str:
    """Message -> YAML text as ``ros2 topic echo`` prints it (without the ``---``)."""
    data = to_ordered(msg, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
    return yaml.dump(
        data, Dumper=_Dumper, allow_unicode=True, width=sys.maxsize, default_flow_style=flow_style
    )


def to_csv(
    msg: Any, *, truncate_length: int | None = None, no_arr: bool = False, no_str: bool = False
) -> str:
    """Message -> one CSV line of every leaf value, as ``ros2 topic echo --csv``."""
    opts = dict(truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)

    def text(value: Any, field_type: Any = None) -> str:
        if _is_sequence(value):
            if no_arr and field_type is not None:
                return _abbreviate(value, field_type)
            parts = []
            for i, v in enumerate(value):
                if truncate_length is not None and i >= truncate_length:
                    parts.append('...')
                    break
                parts.append(text(v))
            return ','.join(parts)
        if isinstance(value, (bool, bytes, float, int, str)) or _is_numpy_scalar(value):
            if no_str and isinstance(value, str):
                value = f'<string length: <{len(value)}>>'
            elif isinstance(value, (bytes, str)):
                if truncate_length is not None and len(value) > truncate_length:
                    value = value[:truncate_length]
                    value += b'...' if isinstance(value, bytes) else '...'
            return str(value)
        return to_csv(value, **opts)

    fields = zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES, strict=True)
    return ','.join(text(getattr(msg, name), ft) for name, ft in fields)
