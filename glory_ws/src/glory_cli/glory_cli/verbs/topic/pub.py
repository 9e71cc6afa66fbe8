"""``ros2 topic pub TOPIC TYPE [VALUES]``: fill a message from YAML, publish it, wait for acks."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from ...argtypes import nonnegative_int, positive_float
from ...fill import fill_message, parse_values
from ...rosnode import SPIN_PERIOD, CliNode, add_qos_arguments, add_spin_time, qos_from_args
from .api import message_class

WAIT_POLL_S = 0.01  # how often pub checks for matching subscriptions (ros2cli: 0.1 s)
ACK_TIMEOUT_S = 5.0  # longest wait for every matched subscriber's acknowledgement
# Once the wanted subscriptions matched, pub waits until their number stayed the same this
# long [s]: a fresh process discovers the graph's participants one by one, and a VOLATILE
# message published when the recorder had matched but not yet the planner is lost for the
# planner (ros2cli publishes at once; this only adds the settle time, never waits for more)
GRAPH_SETTLE_S = 0.3


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``pub`` and its options (ros2topic's names, choices and defaults)."""
    p = verbs.add_parser('pub', help='Publish a message to a topic')
    p.add_argument('topic_name', help="Name of the ROS topic to publish to (e.g. '/chatter')")
    p.add_argument('message_type', help="Type of the ROS message (e.g. 'std_msgs/String')")
    group = p.add_mutually_exclusive_group()
    group.add_argument(
        'values',
        nargs='?',
        default='{}',
        help="Values to fill the message with in YAML format (e.g. 'data: Hello World'), "
        'otherwise the message will be published with default values',
    )
    group.add_argument('--stdin', action='store_true', help='Read values from standard input')
    p.add_argument(
        '-r',
        '--rate',
        metavar='N',
        type=positive_float,
        default=1.0,
        help='Publishing rate in Hz (default: 1)',
    )
    p.add_argument(
        '-p',
        '--print',
        metavar='N',
        type=int,
        default=1,
        help='Only print every N-th published message (default: 1)',
    )
    once = p.add_mutually_exclusive_group()
    once.add_argument('-1', '--once', action='store_true', help='Publish one message and exit')
    once.add_argument(
        '-t',
        '--times',
        type=nonnegative_int,
        default=0,
        help='Publish this number of times and then exit',
    )
    p.add_argument(
        '-w',
        '--wait-matching-subscriptions',
        type=nonnegative_int,
        default=None,
        help='Wait until finding the specified number of matching subscriptions. Defaults to 1 '
        'when using "-1"/"--once"/"--times", otherwise defaults to 0.',
    )
    p.add_argument(
        '--max-wait-time-secs',
        type=positive_float,
        default=None,
        help='The maximum wait time in seconds if --wait-matching-subscriptions is set '
        '(default: wait endlessly)',
    )
    p.add_argument(
        '--keep-alive',
        metavar='N',
        type=positive_float,
        default=0.1,
        help='Keep publishing node alive for N seconds after the last msg (default: 0.1)',
    )
    p.add_argument('-n', '--node-name', help='Name of the created publishing node')
    add_qos_arguments(p, 'publish', 'default')
    add_spin_time(p)
    p.set_defaults(_main=main)


def main(args: argparse.Namespace) -> int | str | None:
    """Publish VALUES as ``ros2 topic pub`` does; waits for the acknowledgements."""
    cls = message_class(args.message_type)
    text = sys.stdin.read() if args.stdin else args.values
    values = parse_values(text)
    msg = cls()
    setters = fill_message(msg, values, expand_stamps=True)  # refused before any DDS traffic
    times = 1 if args.once else args.times
    wait = args.wait_matching_subscriptions
    if wait is None:
        wait = int(times != 0)
    if wait == 0 and args.max_wait_time_secs is not None:
        return (
            '--max-wait-time-secs option is only effective with --wait-matching-subscriptions, '
            '--once or --times'
        )
    qos = qos_from_args(args)
    with CliNode(args, node_name=args.node_name, discover=False) as cli:
        node = cli.node
        pub = node.create_publisher(cls, args.topic_name, qos)
        start = time.monotonic()
        next_log = start
        while pub.get_subscription_count() < wait:
            now = time.monotonic()
            if now >= next_log:
                print(f'Waiting for at least {wait} matching subscription(s)...')
                next_log = now + 1.0
            if args.max_wait_time_secs is not None and now - start >= args.max_wait_time_secs:
                return (
                    f'Timed out waiting for subscribers: Expected {wait} subscribers but only '
                    f'got {pub.get_subscription_count()} subscribers'
                )
            time.sleep(WAIT_POLL_S)
        if wait > 0:
            seen, since = pub.get_subscription_count(), time.monotonic()
            settle_end = since + 10 * GRAPH_SETTLE_S  # a graph that never settles: go on
            while time.monotonic() - since < GRAPH_SETTLE_S and time.monotonic() < settle_end:
                time.sleep(WAIT_POLL_S)
                if pub.get_subscription_count() != seen:
                    seen, since = pub.get_subscription_count(), time.monotonic()
        print('publisher: beginning loop')
        count = 0

        def publish_one() -> None:
            nonlocal count
            stamp = node.get_clock().now().to_msg()
            for setter in setters:
                setter(stamp)
            count += 1
            if args.print and count % args.print == 0:
                print(f'publishing #{count}: {msg!r}\n')
            pub.publish(msg)

        period = 1.0 / args.rate
        next_due = time.monotonic()
        while times == 0 or count < times:
            now = time.monotonic()
            if now < next_due:
                cli.spin_for(min(SPIN_PERIOD, next_due - now))
                continue
            publish_one()
            next_due += period
        if not _wait_acked(pub):
            return (
                f'not every matched subscription ({pub.get_subscription_count()}) acknowledged '
                f'the message(s) within {ACK_TIMEOUT_S:g} s'
            )
        time.sleep(args.keep_alive)  # as ros2cli: some time for the wire before exiting
    return None


def _wait_acked(pub: Any) -> bool:
    """Wait for the acknowledgements of every subscriber matched now (RELIABLE only)."""
    from rclpy.duration import Duration

    end = time.monotonic() + ACK_TIMEOUT_S
    while True:  # short slices so that Ctrl-C is seen
        if pub.wait_for_all_acked(Duration(nanoseconds=int(SPIN_PERIOD * 1e9))):
            return True
        if time.monotonic() >= end:
            return False
