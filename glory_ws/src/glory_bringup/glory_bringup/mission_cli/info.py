"""``mission.py info BAG [--fast]``: ros2bag's summary, every message read and decoded.

:func:`glory_bag.info.info` (the same as ``ros2 bag info``).
"""

from __future__ import annotations

import argparse

from glory_bag.info import add_info_arguments, info


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser('info', help='files, duration, start, end, topics with counts')
    add_info_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace, ros_argv: list[str]) -> int:
    return info(args, ros_argv)
