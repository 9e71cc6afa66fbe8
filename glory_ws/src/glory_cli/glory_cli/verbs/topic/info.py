"""``ros2 topic info TOPIC [-v]``: type, publishers and subscribers of one topic."""

from __future__ import annotations

import argparse

from ...rosnode import CliNode, add_spin_time
from .api import topic_types


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``info`` and its options."""
    i = verbs.add_parser('info', help='Print information about a topic')
    i.add_argument('topic_name', help="Name of the ROS topic to get info (e.g. '/chatter')")
    i.add_argument(
        '--verbose',
        '-v',
        action='store_true',
        help='Prints detailed information '
        'like the node name, node namespace, topic type, topic type hash, GUID, and '
        'QoS Profile of the publishers and subscribers to this topic',
    )
    add_spin_time(i)
    i.set_defaults(_main=main)


def main(args: argparse.Namespace) -> int | str | None:
    """Print a topic's type and endpoint counts (``-v``: every endpoint and its QoS)."""
    with CliNode(args) as cli:
        node = cli.node
        types = topic_types(node, args.topic_name)
        if types is None:
            return f"Unknown topic '{args.topic_name}'"
        end = '\n\n' if args.verbose else '\n'
        print(f'Type: {types[0] if len(types) == 1 else types}', end=end)
        print(f'Publisher count: {node.count_publishers(args.topic_name)}', end=end)
        if args.verbose:
            for info in node.get_publishers_info_by_topic(args.topic_name):
                print(info, end=end)
        print(f'Subscription count: {node.count_subscribers(args.topic_name)}', end=end)
        if args.verbose:
            for info in node.get_subscriptions_info_by_topic(args.topic_name):
                print(info, end=end)
    return None
