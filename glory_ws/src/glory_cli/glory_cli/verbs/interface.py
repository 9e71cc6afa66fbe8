"""``ros2 interface``: list, packages, package, show (from the installed definition files).

ROS-free: the definition files are read as text (fields, constants, comments, nested types).
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path
import re
import sys
import textwrap

from ..cli import CliError, add_verbs
from ..interfaces import (
    InterfaceError,
    all_interfaces,
    interface_packages,
    interface_path,
    package_interfaces,
)

DESCRIPTION = 'Show information about ROS interfaces'
SEPARATORS = ('---',)


def register(parser: argparse.ArgumentParser) -> None:
    verbs = add_verbs(parser, 'interface')
    ls = verbs.add_parser('list', help='List all interface types available')
    ls.add_argument(
        '-m', '--only-msgs', action='store_true', help='Print out only the message types'
    )
    ls.add_argument(
        '-s', '--only-srvs', action='store_true', help='Print out only the service types'
    )
    ls.add_argument(
        '-a', '--only-actions', action='store_true', help='Print out only the action types'
    )
    ls.set_defaults(_main=list_main)

    pk = verbs.add_parser('packages', help='Output a list of packages that provide interfaces')
    pk.add_argument(
        '-m', '--only-msgs', action='store_true', help='Only list packages that generate messages'
    )
    pk.add_argument(
        '-s', '--only-srvs', action='store_true', help='Only list packages that generate services'
    )
    pk.add_argument(
        '-a',
        '--only-actions',
        action='store_true',
        help='Only list packages that generate actions',
    )
    pk.set_defaults(_main=packages_main)

    one = verbs.add_parser(
        'package', help='Output a list of available interface types within one package'
    )
    one.add_argument('package_name', help="Name of the ROS package (e.g. 'example_interfaces')")
    one.set_defaults(_main=package_main)

    show = verbs.add_parser('show', help='Output the interface definition')
    comments = show.add_mutually_exclusive_group()
    comments.add_argument(
        '--all-comments',
        action='store_true',
        help='Show all comments, including for nested interface definitions',
    )
    comments.add_argument(
        '--no-comments', action='store_true', help='Show no comments or whitespace'
    )
    show.add_argument(
        'type',
        help='Show an interface definition (e.g. '
        "'example_interfaces/msg/String'). Passing '-' reads the argument from "
        'stdin',
    )
    show.set_defaults(_main=show_main)


def _print_kind(title: str, kind: str) -> None:
    print(f'{title}:')
    for package, names in all_interfaces(kind).items():
        for name in names:
            print(f'    {package}/{name}')


def list_main(args: argparse.Namespace) -> None:
    chosen = [
        (flag, title, kind)
        for flag, title, kind in (
            (args.only_msgs, 'Messages', 'msg'),
            (args.only_srvs, 'Services', 'srv'),
            (args.only_actions, 'Actions', 'action'),
        )
    ]
    wanted = [c for c in chosen if c[0]] or chosen
    for _, title, kind in wanted:
        _print_kind(title, kind)


def packages_main(args: argparse.Namespace) -> None:
    kinds = [
        k
        for f, k in (
            (args.only_msgs, 'msg'),
            (args.only_srvs, 'srv'),
            (args.only_actions, 'action'),
        )
        if f
    ]
    for package in sorted(interface_packages()):
        names = package_interfaces(package)
        if not kinds or any(n.split('/')[0] in kinds for n in names):
            print(package)


def package_main(args: argparse.Namespace) -> str | None:
    if args.package_name not in interface_packages():
        return f"Unknown package '{args.package_name}'"
    for name in package_interfaces(args.package_name):
        print(f'{args.package_name}/{name}')
    return None


# --------------------------------------------------------------------------- show


PRIMITIVES = {
    'bool',
    'byte',
    'char',
    'float32',
    'float64',
    'int8',
    'uint8',
    'int16',
    'uint16',
    'int32',
    'uint32',
    'int64',
    'uint64',
    'string',
    'wstring',
}
ALIASES = {  # the ROS 1 names rosidl still accepts
    'Header': 'std_msgs/msg/Header',
    'time': 'builtin_interfaces/msg/Time',
    'duration': 'builtin_interfaces/msg/Duration',
}


UNIT = re.compile(r'(\s*\[([^,\]]+)\])')


def _comment_text(raw: str) -> str | None:
    """A comment as rosidl_adapter keeps it (one '[unit]' taken out, dedented); None when
    nothing is left of it."""
    units = UNIT.findall(raw)
    if len(units) == 1:
        raw = raw.replace(units[0][0], '')
    return textwrap.dedent(raw) if raw else None


class Line:
    """One line of a .msg/.srv/.action file, classified the way ros2cli (rosidl_adapter) does.

    ``plain`` is the line as ``show`` prints it without comments (ros2cli's cut, quirks
    included, so that the output is the same byte for byte); ``comment_only`` lines are left
    out then; ``nested_type`` is the 'pkg/msg/Name' a field line expands into.
    """

    def __init__(self, package: str, text: str) -> None:
        self.text = self.plain = text
        self.comment_only = False
        self.nested_type: str | None = None
        if text.startswith('#'):  # a comment line, unless nothing is left of its comment
            self.comment_only = _comment_text(text.lstrip('#')) is not None
            return
        work = text.replace('\t', ' ')
        hash_at = work.find('#')
        comment = None
        if hash_at >= 0:
            comment, work = work[hash_at:].lstrip('#'), work[:hash_at]
            if not work.strip():
                return  # an indented comment line: printed as it is
        work = work.strip()
        if not work or work in SEPARATORS:
            return
        type_string, _, rest = work.partition(' ')
        if '=' not in rest:
            self.nested_type = _nested(package, type_string)
        trailing = _comment_text(comment) if comment is not None else None
        if trailing is not None:
            self.plain = text[: text.find(trailing) - 1].strip()


def _nested(package: str, type_string: str) -> str | None:
    base = type_string.split('[', 1)[0].split('<=', 1)[0]
    if base in PRIMITIVES:
        return None
    if base in ALIASES:
        return ALIASES[base]
    if '/' in base:
        pkg, _, name = base.partition('/')
        return f'{pkg}/msg/{name.rpartition("/")[2]}'
    return f'{package}/msg/{base}'


def _lines(identifier: str) -> Iterator[Line]:
    path: Path = interface_path(identifier)
    package, _, name = identifier.split('/')
    if path.suffix == '.idl':
        raise CliError(f'{identifier}: only an .idl definition is installed ({path})')
    for text in path.read_text().splitlines():
        yield Line(package, text.rstrip())


def show_interface(identifier: str, comments: bool, nested_comments: bool, level: int = 0) -> None:
    for line in _lines(identifier):
        text = line.text
        if not comments:
            if not text or line.comment_only:
                continue
            text = line.plain
        indent = '\t' * level
        print(f'{indent}{text}' if text else '')
        if line.nested_type:
            show_interface(line.nested_type, nested_comments, nested_comments, level + 1)


def show_main(args: argparse.Namespace) -> str | None:
    identifier = args.type
    if identifier == '-':
        identifier = sys.stdin.readline().strip()
    if not identifier:
        return 'the passed value is empty'
    try:
        show_interface(identifier, not args.no_comments, args.all_comments)
    except InterfaceError as exc:
        return str(exc)
    return None
