"""``ros2 bag``: record, play, info, reindex: ros2bag's options, Glory's implementation.

Parsing only; each verb calls :mod:`glory_cli.bag_backend` (glory_bag does the work).
"""

from __future__ import annotations

import argparse
from datetime import datetime
import os

from .. import bag_backend
from ..argtypes import positive_float
from ..cli import add_verbs

DESCRIPTION = 'Various rosbag related sub-commands'
STORAGES = ('mcap', 'sqlite3')
DEFAULT_CLOCK_HZ = 40.0  # ros2bag's --clock without a value


def register(parser: argparse.ArgumentParser) -> None:
    """The verbs of ``ros2 bag`` on its parser."""
    verbs = add_verbs(parser, 'bag')
    _add_record(verbs)
    _add_play(verbs)
    info = verbs.add_parser('info', help='Print information about a bag to the screen')
    info.add_argument('bag_path', help='Bag to open')
    info.set_defaults(_main=info_main, tool='ros2 bag')
    rx = verbs.add_parser('reindex', help='Reconstruct metadata file for a bag')
    rx.add_argument('bag_path', help='Bag to reindex')
    rx.add_argument(
        '-s',
        '--storage',
        choices=STORAGES,
        default=None,
        help='Storage identifier to be used, defaults to mcap.',
    )
    rx.set_defaults(_main=reindex_main, tool='ros2 bag')


def _add_record(verbs: argparse._SubParsersAction) -> None:
    rec = verbs.add_parser('record', help='Record ROS data to a bag')
    rec.add_argument('topics', nargs='*', default=[], help='List of topics to record.')
    rec.add_argument(
        '-a',
        '--all',
        dest='all_topics',  # glory_bag.record's name for it
        action='store_true',
        help='Record all topics. Required if no explicit topic list is given.',
    )
    rec.add_argument(
        '-o',
        '--output',
        help='Destination of the bagfile to create, defaults to '
        'a timestamped folder in the current directory.',
    )
    rec.add_argument(
        '-s',
        '--storage',
        choices=STORAGES,
        default=None,
        help='Storage identifier to be used, defaults to mcap.',
    )
    rec.add_argument(
        '--images',
        choices=('raw', 'jpeg'),
        default=None,
        help='Glory: how camera frames are stored (raw = bit-exact; jpeg = '
        "sensor_msgs/CompressedImage). Default: the recorder's configuration.",
    )
    rec.set_defaults(_main=record_main, tool='ros2 bag')


def _add_play(verbs: argparse._SubParsersAction) -> None:
    play = verbs.add_parser('play', help='Play back ROS data from a bag')
    play.add_argument('bag_path', help='Bag to open')
    play.add_argument(
        '-r',
        '--rate',
        type=positive_float,
        default=1.0,
        help='rate at which to play back messages. Valid range > 0.0.',
    )
    play.add_argument(
        '--topics',
        nargs='+',
        default=None,
        help='topics to replay, separated by space. If none specified, all topics '
        'will be replayed.',
    )
    play.add_argument(
        '-l',
        '--loop',
        action='store_true',
        help='enables loop playback when playing a bagfile: it starts back at the '
        'beginning on reaching the end and plays indefinitely.',
    )
    play.add_argument(
        '-d',
        '--delay',
        type=positive_float,
        default=0.0,
        help='Sleep duration before play (each loop), in seconds. Negative durations invalid.',
    )
    play.add_argument(
        '--clock',
        type=positive_float,
        nargs='?',
        const=DEFAULT_CLOCK_HZ,
        default=0.0,
        help='Publish to /clock at a specific frequency in Hz, to act '
        'as a ROS Time Source. Value must be positive. Defaults to not '
        'publishing.',
    )
    play.set_defaults(_main=play_main, tool='ros2 bag')


def record_main(args: argparse.Namespace) -> int | str:
    if not args.all_topics and not args.topics:
        return 'Invalid choice: Must specify topic(s), --all, --regex or --services'
    if args.all_topics and args.topics:
        return 'Invalid choice: Can not specify topics and --all at the same time.'
    if args.output is None:
        args.output = datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    if os.path.exists(args.output):
        return f"[ERROR] [ros2bag]: Output folder '{args.output}' already exists."
    return bag_backend.record(args)


def _check_bag(path: str) -> str | None:
    if not os.path.exists(path):
        return f"[ERROR] [ros2bag]: bag path '{path}' does not exist"
    return None


def play_main(args: argparse.Namespace) -> int | str:
    return _check_bag(args.bag_path) or bag_backend.play(args)


def info_main(args: argparse.Namespace) -> int | str:
    return _check_bag(args.bag_path) or bag_backend.info(args)


def reindex_main(args: argparse.Namespace) -> int | str:
    return _check_bag(args.bag_path) or bag_backend.reindex(args)
