"""``mission.py play BAG [-r RATE] [--clock [HZ]] [-l] [--topics T ...] ...``.

:func:`glory_bag.play.play` (the same as ``ros2 bag play``).
"""

from __future__ import annotations

import argparse

from glory_bag.play import add_play_arguments, play


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser('play', help='publish a bag with its timing and QoS')
    add_play_arguments(p)
    p.add_argument('--clock-hz', type=float, help=argparse.SUPPRESS)  # older spelling
    p.set_defaults(func=run)


def run(args: argparse.Namespace, ros_argv: list[str]) -> int:
    if args.clock and args.clock_hz:
        args.clock = args.clock_hz
    return play(args, ros_argv)
