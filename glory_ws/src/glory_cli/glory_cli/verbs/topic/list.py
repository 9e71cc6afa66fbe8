"""``ros2 topic list``: the topics of the graph, with types, counts or endpoints."""

from __future__ import annotations

import argparse
from typing import Any

from ...rosnode import CliNode, add_spin_time, is_hidden_name


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``list`` and its options."""
    ls = verbs.add_parser('list', help='Output a list of available topics')
    ls.add_argument(
        '-t', '--show-types', action='store_true', help='Additionally show the topic type'
    )
    ls.add_argument(
        '-c',
        '--count-topics',
        action='store_true',
        help='Only display the number of topics discovered',
    )
    ls.add_argument(
        '-v', '--verbose', action='store_true', help='List full details about each topic'
    )
    ls.add_argument(
        '--include-hidden-topics', action='store_true', help='Consider hidden topics as well'
    )
    add_spin_time(ls)
    ls.set_defaults(_main=main)


def _names_and_types(node: Any, hidden: bool) -> list[tuple[str, list[str]]]:
    return [
        (n, list(t))
        for n, t in node.get_topic_names_and_types()
        if hidden or not is_hidden_name(n)
    ]


def main(args: argparse.Namespace) -> int | str | None:
    """Print the topics (``-t`` types, ``-c`` count, ``-v`` publishers and subscribers)."""
    with CliNode(args) as cli:
        topics = _names_and_types(cli.node, args.include_hidden_topics)
        counts = {
            n: (cli.node.count_publishers(n), cli.node.count_subscribers(n)) for n, _ in topics
        }
    if args.count_topics:
        print(len(topics))
        return None
    if args.verbose:
        for index, title in ((0, 'Published'), (1, 'Subscribed')):
            word = 'publisher' if index == 0 else 'subscriber'
            lines = [f'{title} topics:']
            for name, types in topics:
                count = counts[name][index]
                if count:
                    lines.append(
                        f' * {name} [{", ".join(types)}] {count} {word}{"s" if count > 1 else ""}'
                    )
            print('\n'.join(lines) + '\n')
        return None
    for name, types in topics:
        print(f'{name} [{", ".join(types)}]' if args.show_types else name)
    return None
