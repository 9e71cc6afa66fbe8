"""``ros2 action``: list [-t], send_goal ACTION TYPE [GOAL] [--feedback]."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..cli import CliError, add_verbs
from ..fill import fill_message, parse_values
from ..interfaces import get_action
from ..render import to_yaml
from ..rosnode import NODE_NAME_PREFIX, CliNode, add_spin_time, is_hidden_name

DESCRIPTION = 'Various action related sub-commands'
STATUS_NAMES = {
    1: 'ACCEPTED',
    2: 'EXECUTING',
    3: 'CANCELING',
    4: 'SUCCEEDED',
    5: 'CANCELED',
    6: 'ABORTED',
}


def register(parser: argparse.ArgumentParser) -> None:
    verbs = add_verbs(parser, 'action')
    ls = verbs.add_parser('list', help='Output a list of action names')
    ls.add_argument(
        '-t', '--show-types', action='store_true', help='Additionally show the action type'
    )
    ls.add_argument(
        '-c',
        '--count-actions',
        action='store_true',
        help='Only display the number of actions discovered',
    )
    add_spin_time(ls)
    ls.set_defaults(_main=list_main)

    sg = verbs.add_parser('send_goal', help='Send an action goal')
    sg.add_argument('action_name', help="Name of the ROS action (e.g. '/fibonacci')")
    sg.add_argument(
        'action_type', help="Type of the ROS action (e.g. 'example_interfaces/action/Fibonacci')"
    )
    group = sg.add_mutually_exclusive_group()
    group.add_argument(
        'goal',
        nargs='?',
        default='{}',
        help="Goal request values in YAML format (e.g. '{order: 10}')",
    )
    group.add_argument('--stdin', action='store_true', help='Read goal from standard input')
    sg.add_argument(
        '-f', '--feedback', action='store_true', help='Echo feedback messages for the goal'
    )
    sg.set_defaults(_main=send_goal_main)


def list_main(args: argparse.Namespace) -> None:
    from rclpy.action import get_action_names_and_types

    with CliNode(args) as cli:
        actions = [
            (n, t) for n, t in get_action_names_and_types(cli.node) if not is_hidden_name(n)
        ]
    if args.count_actions:
        print(len(actions))
        return
    for name, types in sorted(actions):
        print(f'{name} [{", ".join(types)}]' if args.show_types else name)


def _feedback(message: Any) -> None:
    print(f'Feedback:\n    {to_yaml(message.feedback)}')


def send_goal_main(args: argparse.Namespace) -> str | None:
    from rclpy.action import ActionClient

    try:
        action = get_action(args.action_type)
    except LookupError as exc:
        raise CliError(f'The passed action type is invalid: {exc}') from None
    goal = action.Goal()
    fill_message(goal, parse_values(sys.stdin.read() if args.stdin else args.goal))
    name = f'{NODE_NAME_PREFIX}_send_goal_{args.action_type.replace("/", "_")}'
    with CliNode(node_name=name, discover=False) as cli:
        client = ActionClient(cli.node, action, args.action_name)
        handle = None
        try:
            print('Waiting for an action server to become available...')
            cli.spin_until(client.server_is_ready)
            print(f'Sending goal:\n     {to_yaml(goal)}')
            future = client.send_goal_async(goal, _feedback if args.feedback else None)
            cli.spin_future(future)
            handle = future.result()
            if handle is None:
                raise CliError(f'Exception while sending goal: {future.exception()!r}')
            if not handle.accepted:
                print('Goal was rejected.')
                handle = None
                return None
            print(f'Goal accepted with ID: {bytes(handle.goal_id.uuid).hex()}\n')
            result_future = handle.get_result_async()
            cli.spin_future(result_future)
            result = result_future.result()
            if result is None:
                raise CliError(f'Exception while getting result: {result_future.exception()!r}')
            handle = None
            print(f'Result:\n    {to_yaml(result.result)}')
            print(f'Goal finished with status: {STATUS_NAMES.get(result.status, "UNKNOWN")}')
        finally:
            if handle is not None and handle.status in (1, 2):  # Ctrl-C: cancel our goal
                print('Canceling goal...')
                cancel = handle.cancel_goal_async()
                cli.spin_future(cancel, 5.0)
                print('Goal canceled.' if cancel.done() else 'Goal cancel not confirmed.')
            client.destroy()
    return None
