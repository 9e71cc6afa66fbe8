"""``ros2 node``: list, info (the graph as seen by the CLI's own node)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..cli import add_verbs
from ..rosnode import CliNode, add_spin_time, is_hidden_name, node_names, split_node_name

DESCRIPTION = 'Various node related sub-commands'


def register(parser: argparse.ArgumentParser) -> None:
    verbs = add_verbs(parser, 'node')
    ls = verbs.add_parser('list', help='Output a list of available nodes')
    ls.add_argument('-a', '--all', action='store_true', help='Display all nodes even hidden ones')
    ls.add_argument(
        '-c',
        '--count-nodes',
        action='store_true',
        help='Only display the number of nodes discovered',
    )
    add_spin_time(ls)
    ls.set_defaults(_main=list_main)
    info = verbs.add_parser('info', help='Output information about a node')
    info.add_argument('node_name', help='Node name to request information')
    info.add_argument(
        '--include-hidden',
        action='store_true',
        help='Display hidden topics, services, and actions as well',
    )
    add_spin_time(info)
    info.set_defaults(_main=info_main)


def list_main(args: argparse.Namespace) -> None:
    with CliNode(args) as cli:
        names = node_names(cli.node, args.all)
    if args.count_nodes:
        print(len(names))
        return
    if names:
        names = sorted(names)
        if len(set(names)) < len(names):
            print(
                'WARNING: Be aware that there are nodes in the graph that share an exact '
                'name, which can have unintended side effects.',
                file=sys.stderr,
            )
        print(*names, sep='\n')


def _section(title: str, items: Any, hidden: bool) -> None:
    print(f'  {title}:')
    rows = [f'    {n}: {", ".join(t)}' for n, t in items if hidden or not is_hidden_name(n)]
    print(*rows, sep='\n')


def info_main(args: argparse.Namespace) -> str | None:
    from rclpy.action import graph

    target = args.node_name if args.node_name.startswith('/') else '/' + args.node_name
    with CliNode(args) as cli:
        node = cli.node
        names = node_names(node, args.include_hidden)
        count = names.count(target)
        if count == 0:
            return f"Unable to find node '{args.node_name}'"
        if count > 1:
            print(
                f'There are {count} nodes in the graph with the exact name "{args.node_name}". '
                'You are seeing information about only one of them.',
                file=sys.stderr,
            )
        base, ns = split_node_name(target)
        hidden = args.include_hidden
        print(args.node_name)
        _section('Subscribers', node.get_subscriber_names_and_types_by_node(base, ns), hidden)
        _section('Publishers', node.get_publisher_names_and_types_by_node(base, ns), hidden)
        _section('Service Servers', node.get_service_names_and_types_by_node(base, ns), hidden)
        _section('Service Clients', node.get_client_names_and_types_by_node(base, ns), hidden)
        _section(
            'Action Servers',
            graph.get_action_server_names_and_types_by_node(node, base, ns),
            hidden,
        )
        _section(
            'Action Clients',
            graph.get_action_client_names_and_types_by_node(node, base, ns),
            hidden,
        )
    return None
