"""``ros2 topic type TOPIC``: the type(s) of one topic."""

from __future__ import annotations

import argparse

from ...rosnode import CliNode, add_spin_time
from .api import topic_types


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``type`` and its options."""
    t = verbs.add_parser('type', help="Print a topic's type")
    t.add_argument('topic_name', help="Name of the ROS topic to get type (e.g. '/chatter')")
    add_spin_time(t)
    t.set_defaults(_main=main)


def main(args: argparse.Namespace) -> int | str | None:
    """Print the types published on a topic (exit 1: not in the graph)."""
    with CliNode(args) as cli:
        types = topic_types(cli.node, args.topic_name)
    if types is None:
        return 1
    for t in types:
        print(t)
    return None
