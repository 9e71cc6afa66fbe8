"""``mission.py reindex BAG``: recover a recording that was killed before it was closed.

:func:`glory_bag.reindex.reindex` (the same as ``ros2 bag reindex``).
"""

from __future__ import annotations

import argparse

from glory_bag.reindex import add_reindex_arguments, reindex


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        'reindex', help='recover every complete message of an unclosed MCAP recording'
    )
    add_reindex_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace, ros_argv: list[str]) -> int:
    return reindex(args, ros_argv)
