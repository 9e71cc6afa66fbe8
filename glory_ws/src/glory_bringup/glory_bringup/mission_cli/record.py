"""``mission.py record [OUT | -o OUT] [--topics T ...] [-a] [-s mcap|sqlite3] [--images ...]``.

Without topics: the mission topics of glory_bag's config/record.yaml. The recording itself is
:func:`glory_bag.record.record` (the same as ``ros2 bag record``).
"""

from __future__ import annotations

import argparse

from glory_bag.cli import fail
from glory_bag.record import add_record_options, record


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser('record', help='record the mission topics into a new rosbag2')
    p.add_argument('out', nargs='?', help='bag directory to create (must not exist)')
    p.add_argument('-o', '--output', help='the same as OUT (ros2 bag record syntax)')
    p.add_argument('--topics', nargs='+', help='topics (default: glory_bag config/record.yaml)')
    add_record_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace, ros_argv: list[str]) -> int:
    if args.out and args.output and args.out != args.output:
        return fail(args, 'record', f'two outputs given: {args.out} and {args.output}')
    args.output = args.output or args.out
    if not args.output:
        return fail(args, 'record', 'no output: give OUT (or -o OUT)')
    args.config_topics = True
    return record(args, ros_argv)
