"""ros2cli's VALUES: fill a message from YAML (``"{header: {frame_id: map}, pose: ...}"``).

Same semantics as ros2cli's ``set_message_fields`` (nested mappings, lists for arrays and
sequences, omitted fields keep their defaults, ``auto`` for a ``std_msgs/Header`` and ``now`` for
a ``builtin_interfaces/Time`` give setters that stamp the current time at each publish), with
errors that name the field path, what it expects and what it got, checked before anything is
sent. Walks the message's ``SLOT_TYPES`` (:mod:`glory_cli.slots`); no rclpy.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
import importlib
import math
from typing import Any

import yaml

from .slots import is_a, namespaced_name

HEADER = 'std_msgs/msg/Header'
TIME = 'builtin_interfaces/msg/Time'
INT_RANGES = {
    'int8': (-(2**7), 2**7 - 1),
    'uint8': (0, 2**8 - 1),
    'char': (0, 2**8 - 1),
    'int16': (-(2**15), 2**15 - 1),
    'uint16': (0, 2**16 - 1),
    'int32': (-(2**31), 2**31 - 1),
    'uint32': (0, 2**32 - 1),
    'int64': (-(2**63), 2**63 - 1),
    'uint64': (0, 2**64 - 1),
}
FLOAT_TYPES = {'float', 'double', 'long double'}
FLOAT32_MAX = 3.4028234663852886e38

StampSetter = Callable[[Any], None]


class FieldError(ValueError):
    """A VALUES entry that does not fit the message type (names the field)."""


def parse_values(text: str) -> dict:
    """YAML text -> dict; FieldError with the parser's position when it does not parse."""
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        where = ''
        mark = getattr(exc, 'problem_mark', None)
        if mark is not None:
            where = f' at line {mark.line + 1}, column {mark.column + 1}'
        problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise FieldError(
            f'the values are not valid YAML{where}: {problem} '
            '(write them as a YAML mapping, e.g. "{data: \'hello\'}")'
        ) from None
    if values is None:
        return {}
    if not isinstance(values, dict):
        raise FieldError('The passed value needs to be a dictionary in YAML format')
    return values


def message_type_name(msg: Any) -> str:
    module = type(msg).__module__.split('.')
    return f'{module[0]}/{module[1]}/{type(msg).__name__}'


def _nested_class(slot: Any) -> type:
    *namespaces, name = slot.namespaced_name()
    return getattr(importlib.import_module('.'.join(namespaces)), name)


def fill_message(msg: Any, values: dict, *, expand_stamps: bool = False) -> list[StampSetter]:
    """Set the fields of ``msg`` from ``values``; returns the stamp setters (``auto``/``now``).

    Raises FieldError naming the field when a key is not a field of the type, or a value has
    the wrong type, length or range.
    """
    setters: list[StampSetter] = []
    _fill(msg, values, '', setters, expand_stamps)
    return setters


def _fill(msg: Any, values: Any, path: str, setters: list, expand: bool) -> None:
    if not isinstance(values, dict):
        where = f"field '{path[:-1]}'" if path else 'the values'
        raise FieldError(
            f'{where}: expected a mapping of the fields of {message_type_name(msg)} '
            f'(e.g. {{field: value}}), got {_describe(values)}'
        )
    fields = list(msg.get_fields_and_field_types())
    slots = dict(zip(fields, msg.SLOT_TYPES, strict=True))
    for key, value in values.items():
        name = f'{path}{key}'
        if key not in slots:
            raise FieldError(
                f"'{message_type_name(msg)}' has no field '{key}'"
                + (f" (in '{name}')" if path else '')
                + f'; its fields are: {", ".join(fields) or "(none)"}'
            )
        slot = slots[key]
        if _is_namespaced(slot):
            full = namespaced_name(slot)
            if expand and full == HEADER and value == 'auto':
                setters.append(partial(setattr, getattr(msg, key), 'stamp'))
                continue
            if expand and full == TIME and value == 'now':
                setters.append(partial(setattr, msg, key))
                continue
            _fill(getattr(msg, key), value, name + '.', setters, expand)
            continue
        converted = _convert(slot, value, name, setters, expand)
        try:
            setattr(msg, key, converted)
        except (AssertionError, TypeError, ValueError) as exc:
            raise FieldError(f"field '{name}': {exc} (got {_describe(value)})") from None


def _is_namespaced(slot: Any) -> bool:
    return is_a(slot, 'NamespacedType')


def _describe(value: Any) -> str:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + '...'
    return f'{type(value).__name__} {text}'


def _convert(slot: Any, value: Any, name: str, setters: list, expand: bool) -> Any:
    if is_a(slot, 'AbstractNestedType'):
        if isinstance(value, (str, bytes)) and _is_byte_like(slot.value_type):
            value = list(value.encode('latin-1') if isinstance(value, str) else value)
        if not isinstance(value, (list, tuple)):
            raise FieldError(
                f"field '{name}': expected a list (YAML '[a, b, ...]'), got {_describe(value)}"
            )
        if is_a(slot, 'Array') and len(value) != slot.size:
            raise FieldError(
                f"field '{name}': expected exactly {slot.size} values, got {len(value)}"
            )
        if is_a(slot, 'BoundedSequence') and len(value) > slot.maximum_size:
            raise FieldError(
                f"field '{name}': expected at most {slot.maximum_size} values, got {len(value)}"
            )
        out = []
        for i, item in enumerate(value):
            item_name = f'{name}[{i}]'
            if _is_namespaced(slot.value_type):
                sub = _nested_class(slot.value_type)()
                full = namespaced_name(slot.value_type)
                if expand and full == HEADER and item == 'auto':
                    setters.append(partial(setattr, sub, 'stamp'))
                elif expand and full == TIME and item == 'now':
                    setters.append(partial(_set_item, out, i))
                else:
                    _fill(sub, item, item_name + '.', setters, expand)
                out.append(sub)
            else:
                out.append(_convert(slot.value_type, item, item_name, setters, expand))
        return out
    if is_a(slot, 'AbstractGenericString'):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = str(value)  # ros2cli converts a YAML number given for a string field
        if not isinstance(value, str):
            raise FieldError(f"field '{name}': expected a string, got {_describe(value)}")
        bound = getattr(slot, 'maximum_size', None)
        if isinstance(bound, int) and len(value) > bound:
            raise FieldError(
                f"field '{name}': a string of at most {bound} characters, got {len(value)}"
            )
        return value
    if is_a(slot, 'BasicType'):
        return _basic(slot.typename, value, name)
    raise FieldError(f"field '{name}': type {slot!r} is not supported")


def _set_item(items: list, index: int, stamp: Any) -> None:
    items[index].sec, items[index].nanosec = stamp.sec, stamp.nanosec


def _is_byte_like(slot: Any) -> bool:
    return is_a(slot, 'BasicType') and slot.typename in ('octet', 'byte', 'uint8', 'char')


def _basic(typename: str, value: Any, name: str) -> Any:
    if typename == 'boolean':
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        raise FieldError(f"field '{name}': expected true or false, got {_describe(value)}")
    if typename in ('octet', 'byte'):
        if isinstance(value, bytes) and len(value) == 1:
            return value
        if isinstance(value, str) and len(value) == 1 and ord(value) < 256:
            return value.encode('latin-1')
        if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 256:
            return bytes([value])
        raise FieldError(
            f"field '{name}': expected a byte (an integer in [0, 255]), got {_describe(value)}"
        )
    if typename in INT_RANGES:
        number = _integer(value, name)
        lo, hi = INT_RANGES[typename]
        if not lo <= number <= hi:
            raise FieldError(
                f"field '{name}': {number} is out of range for {typename} [{lo}, {hi}]"
            )
        return number
    if typename in FLOAT_TYPES:
        number = _float(value, name)
        if typename == 'float' and math.isfinite(number) and abs(number) > FLOAT32_MAX:
            raise FieldError(
                f"field '{name}': {number!r} is out of range for float32 "
                f'[-{FLOAT32_MAX!r}, {FLOAT32_MAX!r}]'
            )
        return number
    raise FieldError(f"field '{name}': basic type {typename} is not supported")


def _float(value: Any, name: str) -> float:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        try:
            return float(value)
        except OverflowError:
            pass
    elif isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
    raise FieldError(f"field '{name}': expected a number, got {_describe(value)}")


def _integer(value: Any, name: str) -> int:
    if isinstance(value, bool):
        raise FieldError(f"field '{name}': expected an integer, got {_describe(value)}")
    if isinstance(value, int):
        return value
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        return int(value)
    if isinstance(value, str):
        try:
            return int(value, 0)
        except ValueError:
            pass
    raise FieldError(f"field '{name}': expected an integer, got {_describe(value)}")
