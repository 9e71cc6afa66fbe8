"""``ros2 topic echo TOPIC [TYPE]``: a topic's messages as YAML or CSV, QoS adapted."""

from __future__ import annotations

import argparse
import time
from typing import Any

from ...argtypes import nonnegative_int, positive_float
from ...cli import CliError
from ...render import is_message, to_csv, to_yaml
from ...rosnode import CliNode, add_qos_arguments, add_spin_time, qos_from_args, qos_overridden
from .api import expand_topic, message_class, wait_topic_class

DEFAULT_TRUNCATE_LENGTH = 128


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``echo`` and its options (ros2topic's names, choices and defaults)."""
    e = verbs.add_parser('echo', help='Output messages from a topic')
    e.add_argument('topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    e.add_argument(
        'message_type', nargs='?', help="Type of the ROS message (e.g. 'std_msgs/msg/String')"
    )
    add_qos_arguments(e, 'subscribe', 'sensor_data')
    e.add_argument(
        '--csv',
        action='store_true',
        help='Output all recursive fields separated by commas (e.g. for plotting)',
    )
    e.add_argument(
        '--field',
        type=str,
        default=None,
        help='Echo a selected field of a message. '
        "Use '.' to select sub-fields (e.g. 'pose.position')",
    )
    e.add_argument(
        '--full-length',
        '-f',
        action='store_true',
        help='Output all elements for '
        "arrays, bytes, and string with a length > '--truncate-length'",
    )
    e.add_argument(
        '--truncate-length',
        '-l',
        type=nonnegative_int,
        default=DEFAULT_TRUNCATE_LENGTH,
        help=f'The length to truncate arrays, bytes, and string to '
        f'(default: {DEFAULT_TRUNCATE_LENGTH})',
    )
    e.add_argument('--no-arr', action='store_true', help="Don't print array fields of messages")
    e.add_argument('--no-str', action='store_true', help="Don't print string fields of messages")
    e.add_argument(
        '--flow-style',
        action='store_true',
        help='Print collections in the flow style (not available with csv format)',
    )
    e.add_argument(
        '--no-lost-messages', action='store_true', help="Don't report when a message is lost"
    )
    e.add_argument('--raw', action='store_true', help='Echo the raw binary representation')
    e.add_argument(
        '--once', action='store_true', help='Print the first message received and then exit.'
    )
    e.add_argument(
        '--timeout',
        metavar='N',
        type=positive_float,
        default=None,
        help='Set a timeout in seconds for waiting',
    )
    add_spin_time(e)
    e.set_defaults(_main=main)


def choose_qos(node: Any, args: argparse.Namespace) -> Any:
    """ros2cli's echo QoS: the profile's, adapted to what every publisher offers."""
    from rclpy.qos import DurabilityPolicy, QoSPresetProfiles, ReliabilityPolicy

    if qos_overridden(args):
        return qos_from_args(args)
    profile = QoSPresetProfiles.get_from_short_key(args.qos_profile)
    infos = node.get_publishers_info_by_topic(args.topic_name)
    if not infos:
        return profile
    reliable = sum(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = sum(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    if reliable == len(infos):
        profile.reliability = ReliabilityPolicy.RELIABLE
    else:
        if reliable:
            print(
                'Some, but not all, publishers are offering QoSReliabilityPolicy.RELIABLE. '
                'Falling back to QoSReliabilityPolicy.BEST_EFFORT as it will connect to all '
                'publishers'
            )
        profile.reliability = ReliabilityPolicy.BEST_EFFORT
    if latched == len(infos):
        profile.durability = DurabilityPolicy.TRANSIENT_LOCAL
    else:
        if latched:
            print(
                'Some, but not all, publishers are offering '
                'QoSDurabilityPolicy.TRANSIENT_LOCAL. Falling back to '
                'QoSDurabilityPolicy.VOLATILE as it will connect to all publishers'
            )
        profile.durability = DurabilityPolicy.VOLATILE
    return profile


def main(args: argparse.Namespace) -> int | str | None:
    """Print the messages of a topic as ``ros2 topic echo`` does."""
    field = None
    if args.field is not None:
        field = [f for f in args.field.split('.') if f]
        if not field:
            return f"Invalid field value '{args.field}'"
    truncate = None if args.full_length else args.truncate_length
    with CliNode(args) as cli:
        topic = expand_topic(cli.node, args.topic_name)
        args.topic_name = topic
        deadline = None if args.timeout is None else time.monotonic() + args.timeout
        if args.message_type is None:
            cls = wait_topic_class(cli, topic, args.timeout)
            if cls is None:
                return None  # --timeout while waiting for the topic: ros2cli exits quietly
        else:
            cls = message_class(args.message_type)
        if field is not None:
            _check_field(cls, field, args.field)
        state = {'done': False, 'error': None}

        def on_message(msg: Any) -> None:
            if state['done']:
                return
            if args.raw:
                print(msg, end='\n---\n')
            else:
                try:
                    print_message(msg, field, args, truncate)
                except CliError as exc:
                    state['error'] = str(exc)
                    state['done'] = True
                    return
            if args.once:
                state['done'] = True

        qos = choose_qos(cli.node, args)
        events = None
        if not args.no_lost_messages:
            from rclpy.event_handler import SubscriptionEventCallbacks

            events = SubscriptionEventCallbacks(message_lost=_message_lost)
        try:
            cli.node.create_subscription(
                cls, topic, on_message, qos, event_callbacks=events, raw=args.raw
            )
        except Exception:  # an rmw without the message-lost event
            cli.node.create_subscription(cls, topic, on_message, qos, raw=args.raw)
        left = None if deadline is None else max(0.0, deadline - time.monotonic())
        cli.spin_until(lambda: state['done'], left)
        return state['error']


def _check_field(cls: type, field: list[str], text: str) -> None:
    value: Any = cls()
    for name in field:
        if not is_message(value) or name not in value.get_fields_and_field_types():
            have = ', '.join(value.get_fields_and_field_types()) if is_message(value) else ''
            raise CliError(
                f"Invalid field '{text}': '{name}' is not a field"
                + (f' (fields: {have})' if have else ' (not a message)')
            )
        value = getattr(value, name)


def print_message(msg: Any, field: list[str] | None, args: Any, truncate: int | None) -> None:
    sub = msg
    for name in field or []:
        try:
            sub = getattr(sub, name)
        except AttributeError as exc:
            raise CliError(f"Invalid field '{'.'.join(field)}': {exc}") from None
    if not is_message(sub):
        print(sub, end='\n---\n')
        return
    if args.csv:
        print(to_csv(sub, truncate_length=truncate, no_arr=args.no_arr, no_str=args.no_str))
        return
    text = to_yaml(
        sub,
        truncate_length=truncate,
        no_arr=args.no_arr,
        no_str=args.no_str,
        flow_style=args.flow_style,
    )
    print(text, end='---\n')


def _message_lost(status: Any) -> None:
    print(
        'A message was lost!!!\n\ttotal count change:'
        f'{status.total_count_change}\n\ttotal count: {status.total_count}',
        end='---\n',
    )
