"""The house pattern's parameter table, without ROS.

A node's parameters are one table of :class:`Param` (name, default, description, unit, range).
Where a parameter belongs to a library's config dataclass, the dataclass field *is* the table
entry: declare it with :func:`setting` and call :func:`validate_fields` in ``__post_init__``,
so the range holds for every user of the core, not only for the node. :func:`params_of` turns
those fields into ``Param`` rows; the node adds its own (topics, periods) and hands the whole
table to ``glory_common.node.declare``.

A bad value is a :class:`ParamError` whose text is one line: the parameter, the value, what is
allowed and how to set it, in the syntax the user started the node with (:func:`set_hint`:
``-p name:=VALUE`` for a node started alone, ``--param NODE.name:=VALUE`` under the graph
runner, which names the node in :data:`RUNNER_NODE_ENV`).

Dynamic parameters: a row with ``dynamic=True`` may be changed while the node runs
(``ros2 param set``), validated by the same row; ``applies`` says when the node takes the new
value (``'at the next goal'``, ``'at the next frame'``). The node table marks its dynamic rows
with :func:`make_dynamic`, each with why it is safe to change; every other row is read-only and
its refusal says how to restart with another value (:func:`read_only_reason`).
"""

from __future__ import annotations

import array
from collections.abc import Mapping, Sequence
import dataclasses
import math
import os
from pathlib import Path
from typing import Any

import yaml

#: Scalar kinds a parameter can have; a list parameter has ``kind`` 'list' and an item kind.
KINDS = ('bool', 'int', 'float', 'str')

#: What a node's ``on_change`` gets (glory_common.node.declare): the changed dynamic rows'
#: validated values by name.
Changes = Mapping[str, Any]

#: Set by the graph runner (bringup.py) for each node it starts: the node's name in the
#: profile, the NODE of ``--param NODE.KEY:=VALUE``. Unset: the node was started alone.
RUNNER_NODE_ENV = 'GLORY_RUNNER_NODE'


def set_hint(name: str, value: str = 'VALUE') -> str:
    """How the user sets parameter ``name`` at start, in the syntax they started the node
    with: ``--param NODE.name:=VALUE`` under bringup.py, else ``-p name:=VALUE``."""
    node = os.environ.get(RUNNER_NODE_ENV, '').strip()
    return f'--param {node}.{name}:={value}' if node else f'-p {name}:={value}'


class ParamError(ValueError):
    """A parameter value that a node or a config refuses (the text is one line)."""


@dataclasses.dataclass(frozen=True)
class Param:
    """One row of a node's parameter table.

    ``min``/``max`` bound a number or every item of a number list (``min_open``/``max_open``
    make the bound exclusive); ``choices`` lists the allowed strings; ``lengths`` the allowed
    lengths of a list; ``item`` the item kind of a list whose default is empty. ``dynamic``
    parameters may be changed at run time (validated the same way) and take effect
    ``applies`` (e.g. 'at the next goal'); the others are read-only.
    """

    name: str
    default: Any
    description: str
    unit: str = ''
    min: float | None = None
    max: float | None = None
    min_open: bool = False
    max_open: bool = False
    choices: tuple[str, ...] | None = None
    lengths: tuple[int, ...] | None = None
    item: str | None = None
    dynamic: bool = False
    applies: str = ''

    def __post_init__(self) -> None:
        if self.dynamic and not self.applies:
            raise TypeError(f'parameter {self.name!r}: dynamic without the point it applies at')
        if isinstance(self.default, tuple):
            object.__setattr__(self, 'default', list(self.default))
        if self.kind == 'list' and self.item_kind not in KINDS:
            raise TypeError(f'parameter {self.name!r}: list item kind {self.item_kind!r} unknown')
        # The default must satisfy the table itself.
        validate(self, self.default)

    @property
    def kind(self) -> str:
        d = self.default
        if isinstance(d, bool):
            return 'bool'
        if isinstance(d, int):
            return 'int'
        if isinstance(d, float):
            return 'float'
        if isinstance(d, str):
            return 'str'
        if isinstance(d, (list, tuple)):
            return 'list'
        raise TypeError(f'parameter {self.name!r}: unsupported default {d!r}')

    @property
    def item_kind(self) -> str | None:
        if self.kind != 'list':
            return None
        if self.item is not None:
            return self.item
        if not self.default:
            return None
        return Param(self.name, self.default[0], '').kind

    def allowed(self) -> str:
        """What the parameter accepts, as text (for errors, --help and descriptors)."""
        kind = self.kind if self.kind != 'list' else f'list of {self.item_kind}'
        parts = [kind]
        if self.min is not None or self.max is not None:
            lo = '-inf' if self.min is None else f'{self.min:g}'
            hi = 'inf' if self.max is None else f'{self.max:g}'
            lb = '(' if self.min_open or self.min is None else '['
            rb = ')' if self.max_open or self.max is None else ']'
            parts.append(f'in {lb}{lo}, {hi}{rb}')
        if self.choices:
            parts.append('one of ' + ', '.join(repr(c) for c in self.choices))
        if self.lengths:
            parts.append('of length ' + ' or '.join(str(n) for n in self.lengths))
        return ' '.join(parts) + (f' [{self.unit}]' if self.unit else '')

    def help_line(self) -> str:
        unit = f' [{self.unit}]' if self.unit else ''
        live = f'; dynamic, {self.applies}' if self.dynamic else ''
        return (
            f'{self.name} (default {self.default!r}; {self.allowed()}{live}): '
            f'{self.description}{unit}'
        )

    def change_note(self) -> str:
        """What ``ros2 param describe`` adds to the description: when a change takes effect,
        or that the value is fixed at start and how to restart with another."""
        if self.dynamic:
            return f'dynamic: ros2 param set takes effect {self.applies}'
        return f'read-only while the node runs: restart it with {set_hint(self.name)}'


def read_only_reason(p: Param) -> str:
    """The one-line refusal of ``ros2 param set`` on a read-only row (with the restart hint)."""
    return (
        f'parameter {p.name!r} is read-only while the node runs (fixed at start); '
        f'restart it with {set_hint(p.name)}'
    )


def make_dynamic(table: Sequence[Param], applies: str, why: Mapping[str, str]) -> list[Param]:
    """``table`` with the rows named in ``why`` made dynamic: they take effect ``applies``,
    and their description gains the reason a change while running is safe (``why[name]``).
    A name that is no row of the table is a TypeError (a typo is not a read-only row)."""
    names = {p.name for p in table}
    unknown = sorted(set(why) - names)
    if unknown:
        raise TypeError(f'make_dynamic: no rows {unknown} in the table')
    return [
        dataclasses.replace(
            p, dynamic=True, applies=applies, description=f'{p.description} ({why[p.name]})'
        )
        if p.name in why
        else p
        for p in table
    ]


def _fail(p: Param, value: Any, why: str) -> ParamError:
    return ParamError(
        f'parameter {p.name!r}: {value!r} {why}; allowed: {p.allowed()} '
        f'({p.description}); set it with {set_hint(p.name)}'
    )


def _scalar(p: Param, kind: str, value: Any, whole: Any) -> Any:
    if kind == 'bool':
        if not isinstance(value, bool):
            raise _fail(p, whole, 'is not a bool (true or false)')
        return value
    if kind == 'str':
        if not isinstance(value, str):
            raise _fail(p, whole, 'is not a string')
        if p.choices and value not in p.choices:
            raise _fail(p, whole, 'is not an allowed value')
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(p, whole, f'is not a{"n integer" if kind == "int" else " number"}')
    if kind == 'int':
        if isinstance(value, float):
            if not value.is_integer():
                raise _fail(p, whole, 'is not an integer')
            value = int(value)
    else:
        value = float(
            value
        )  # an integer where a float is declared is accepted, as ROS users type it
        if not math.isfinite(value):
            raise _fail(p, whole, 'is not finite')
    if p.min is not None and (value < p.min or (p.min_open and value == p.min)):
        raise _fail(p, whole, 'is out of range')
    if p.max is not None and (value > p.max or (p.max_open and value == p.max)):
        raise _fail(p, whole, 'is out of range')
    return value


def validate(p: Param, value: Any) -> Any:
    """``value`` checked against the row and converted (int -> float, tuple -> list)."""
    if p.kind != 'list':
        return _scalar(p, p.kind, value, value)
    if isinstance(value, array.array):  # rclpy's value of a number array set at run time
        value = list(value)
    if not isinstance(value, (list, tuple)):
        raise _fail(p, value, 'is not a list')
    if p.lengths is not None and len(value) not in p.lengths:
        raise _fail(p, value, f'has length {len(value)}')
    kind = p.item_kind
    return [_scalar(p, kind, v, value) for v in value] if kind else list(value)


# ------------------------------------------------------------------ config dataclass fields


def setting(default: Any, description: str, **range_: Any) -> Any:
    """A config dataclass field that carries its parameter row (description, unit, range)."""
    meta = {'param': (description, range_)}
    if isinstance(default, list):
        default = tuple(default)
    return dataclasses.field(default=default, metadata=meta)


def params_of(cls: Any, *, exclude: Sequence[str] = ()) -> list[Param]:
    """The ``Param`` rows of a config dataclass's :func:`setting` fields, in field order."""
    rows = []
    for f in dataclasses.fields(cls):
        if 'param' not in f.metadata or f.name in exclude:
            continue
        description, range_ = f.metadata['param']
        rows.append(Param(f.name, f.default, description, **range_))
    return rows


def validate_fields(obj: Any) -> None:
    """Validate (and normalise) every :func:`setting` field of a dataclass instance.

    Call it from ``__post_init__``. Lists are stored as tuples, ints declared as floats as
    floats. Raises ParamError naming the field.
    """
    for p in params_of(type(obj)):
        value = validate(p, getattr(obj, p.name))
        if isinstance(value, list):
            value = tuple(value)
        object.__setattr__(obj, p.name, value)


def config_kwargs(cls: Any, values: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of ``values`` that are :func:`setting` fields of ``cls`` (for ``cls(**…)``)."""
    names = {p.name for p in params_of(cls)}
    return {k: v for k, v in values.items() if k in names}


def fill_defaults(
    table: Sequence[Param], values: dict[str, Any], block: Mapping[str, Any], source: str
) -> list[str]:
    """Take the entries of ``block`` (e.g. a robot file's block for this node, written by
    ``mission.py fit``) for the parameters still at their table default in ``values``; a
    value set to anything else wins. Returns the names taken; a name that is no row or a
    value out of range is a ParamError naming ``source``."""
    rows = {p.name: p for p in table}
    taken = []
    for name, value in block.items():
        p = rows.get(name)
        if p is None:
            raise ParamError(
                f'{source}: {name!r} is no parameter of this node; known: '
                f'{", ".join(sorted(rows))}'
            )
        try:
            checked = validate(p, value)
        except ParamError as exc:
            raise ParamError(f'{source}: {exc}') from None
        default = validate(p, p.default)
        if values.get(name, default) == default:
            values[name] = checked
            taken.append(name)
    return taken


# ------------------------------------------------------------------------ params files


def node_key(node_name: str) -> str:
    """The key of a node's section in a shipped ROS params file: ``/**/<name>``.

    rcl matches ``/**/glory_planner`` to the node of that name in any namespace (``/robot2``,
    ``bringup.py --ns``); a bare ``glory_planner`` key matches ``/glory_planner`` only, so a
    namespaced node would silently run on its built-in defaults.
    """
    return f'/**/{node_name}'


def params_section(data: Any, node_name: str) -> Mapping[str, Any] | None:
    """The ``ros__parameters`` of ``node_name`` in a loaded params file, or None.

    Keys tried in rcl's sense for a node without a namespace: ``/**/<name>``, ``<name>``,
    ``/<name>``. None also when the section is not a mapping.
    """
    if not isinstance(data, Mapping):
        return None
    for key in (node_key(node_name), node_name, f'/{node_name}'):
        section = data.get(key)
        if isinstance(section, Mapping) and isinstance(section.get('ros__parameters'), Mapping):
            return section['ros__parameters']
    return None


# ------------------------------------------------------------------------ agreement checks


def table_disagreements(
    table: Sequence[Param], params_file: str | Path, node_name: str
) -> list[str]:
    """Where a node's table and its shipped params YAML disagree (empty list: they agree).

    The YAML must list every row, with the row's default, and nothing else.
    """
    data = yaml.safe_load(Path(params_file).read_text()) or {}
    values = params_section(data, node_name)
    if values is None:
        return [f'{params_file}: no {node_key(node_name)}.ros__parameters section']
    problems = []
    if node_key(node_name) not in data:
        problems.append(
            f'{params_file}: the section is not keyed {node_key(node_name)!r}: the node would '
            'not take it under a namespace (/robot2, bringup.py --ns)'
        )
    names = [p.name for p in table]
    if len(set(names)) != len(names):
        problems.append(f'duplicate names in the table: {sorted(names)}')
    for p in table:
        if not p.description:
            problems.append(f'{p.name}: no description')
        if p.name not in values:
            problems.append(f'{p.name}: missing from {params_file}')
            continue
        try:
            got = validate(p, values[p.name])
        except ParamError as exc:
            problems.append(f'{params_file}: {exc}')
            continue
        want = validate(p, p.default)
        if got != want:
            problems.append(f'{p.name}: {params_file} has {got!r}, the table {want!r}')
    for name in sorted(set(values) - set(names)):
        problems.append(f'{name}: in {params_file} but not declared by {node_name}')
    return problems


def dataclass_disagreements(table: Sequence[Param], cls: Any) -> list[str]:
    """Rows of ``table`` named like a field of ``cls`` whose default differs from the field's."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    problems = []
    for p in table:
        f = fields.get(p.name)
        if f is None or f.default is dataclasses.MISSING:
            continue
        want = f.default
        want = list(want) if isinstance(want, tuple) else want
        if validate(p, want) != validate(p, p.default):
            problems.append(f'{p.name}: table default {p.default!r}, {cls.__name__} {want!r}')
    return problems
