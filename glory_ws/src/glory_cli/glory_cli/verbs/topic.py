"""``ros2 topic``: pub, echo, list, info, hz, type (Jazzy ros2topic's options and output).

Over 500 lines: six sub-commands of one verb, as ros2topic keeps them together; filling and
rendering messages are their own modules (``fill``, ``render``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

from ..cli import CliError, add_verbs
from ..fill import fill_message, parse_values
from ..interfaces import get_message
from ..render import is_message, to_csv, to_yaml
from ..rosnode import (
    SPIN_PERIOD,
    CliNode,
    add_qos_arguments,
    add_spin_time,
    is_hidden_name,
    qos_from_args,
    qos_overridden,
)

DESCRIPTION = 'Various topic related sub-commands'
DEFAULT_TRUNCATE_LENGTH = 128
WAIT_POLL_S = 0.01  # how often pub checks for matching subscriptions (ros2cli: 0.1 s)
ACK_TIMEOUT_S = 5.0  # longest wait for every matched subscriber's acknowledgement
# Once the wanted subscriptions matched, pub waits until their number stayed the same this
# long [s]: a fresh process discovers the graph's participants one by one, and a VOLATILE
# message published when the recorder had matched but not yet the planner is lost for the
# planner (ros2cli publishes at once; this only adds the settle time, never waits for more)
GRAPH_SETTLE_S = 0.3


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError('Expects a floating point number') from None
    if not value > 0.0 or math.isinf(value):
        raise argparse.ArgumentTypeError('Value must be positive')
    return value


def nonnegative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: '{text}'") from None
    if value < 0:
        raise argparse.ArgumentTypeError('Value must be positive or zero')
    return value


def positive_int(text: str) -> int:
    value = nonnegative_int(text)
    if value == 0:
        raise argparse.ArgumentTypeError('value must be a positive integer')
    return value


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--include-hidden-topics', action='store_true', help='Consider hidden topics as well'
    )
    verbs = add_verbs(parser, 'topic')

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
    p.set_defaults(_main=pub_main)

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
    e.set_defaults(_main=echo_main)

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
    ls.set_defaults(_main=list_main)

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
    i.set_defaults(_main=info_main)

    h = verbs.add_parser('hz', help='Print the average publishing rate to screen')
    h.add_argument('topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    h.add_argument(
        '--window',
        '-w',
        dest='window_size',
        type=positive_int,
        default=10000,
        metavar='WINDOW',
        help='window size, in # of messages, for calculating rate (default: 10000)',
    )
    h.add_argument(
        '--wall-time',
        dest='use_wtime',
        action='store_true',
        help='calculates rate using wall time',
    )
    add_spin_time(h)
    h.set_defaults(_main=hz_main)

    t = verbs.add_parser('type', help="Print a topic's type")
    t.add_argument('topic_name', help="Name of the ROS topic to get type (e.g. '/chatter')")
    add_spin_time(t)
    t.set_defaults(_main=type_main)


# --------------------------------------------------------------------------- pub


def pub_main(args: argparse.Namespace) -> int | str | None:
    cls = _message_class(args.message_type)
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


def _message_class(name: str) -> type:
    try:
        return get_message(name)
    except LookupError as exc:
        raise CliError(f'The passed message type is invalid: {exc}') from None


# --------------------------------------------------------------------------- echo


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


def topic_types(node: Any, topic: str) -> list[str] | None:
    for name, types in node.get_topic_names_and_types():
        if name == topic:
            return list(types)
    return None


def _expand(node: Any, topic: str) -> str:
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        name = expand_topic_name(topic, node.get_name(), node.get_namespace())
        validate_full_topic_name(name)
    except Exception as exc:  # rclpy raises ValueError / InvalidTopicNameException
        raise CliError(f"Invalid topic name '{topic}': {exc}") from None
    return name


def wait_topic_class(cli: CliNode, topic: str, timeout: float | None = None) -> type | None:
    """The message class of a published topic; waits (with ros2cli's warning) until it is."""
    types = topic_types(cli.node, topic)
    if types is None:
        print(f'WARNING: topic [{topic}] does not appear to be published yet')
        if not cli.spin_until(lambda: topic_types(cli.node, topic) is not None, timeout):
            return None
        types = topic_types(cli.node, topic) or []
    if len(types) > 1:
        raise CliError(
            f"Cannot echo topic '{topic}', as it contains more than one type: [{', '.join(types)}]"
        )
    try:
        return get_message(types[0])
    except LookupError:
        raise CliError(f"The message type '{types[0]}' is invalid") from None


def echo_main(args: argparse.Namespace) -> int | str | None:
    field = None
    if args.field is not None:
        field = [f for f in args.field.split('.') if f]
        if not field:
            return f"Invalid field value '{args.field}'"
    truncate = None if args.full_length else args.truncate_length
    with CliNode(args) as cli:
        topic = _expand(cli.node, args.topic_name)
        args.topic_name = topic
        deadline = None if args.timeout is None else time.monotonic() + args.timeout
        if args.message_type is None:
            cls = wait_topic_class(cli, topic, args.timeout)
            if cls is None:
                return None  # --timeout while waiting for the topic: ros2cli exits quietly
        else:
            cls = _message_class(args.message_type)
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


# --------------------------------------------------------------------------- list / info / type


def _names_and_types(node: Any, hidden: bool) -> list[tuple[str, list[str]]]:
    return [
        (n, list(t))
        for n, t in node.get_topic_names_and_types()
        if hidden or not is_hidden_name(n)
    ]


def list_main(args: argparse.Namespace) -> int | str | None:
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


def info_main(args: argparse.Namespace) -> int | str | None:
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


def type_main(args: argparse.Namespace) -> int | str | None:
    with CliNode(args) as cli:
        types = topic_types(cli.node, args.topic_name)
    if types is None:
        return 1
    for t in types:
        print(t)
    return None


# --------------------------------------------------------------------------- hz


class RateMeter:
    """ros2cli's ROSTopicHz for one topic: inter-arrival times over a window, printed at 1 Hz."""

    def __init__(self, window_size: int) -> None:
        self.window_size = window_size
        self.t0 = -1
        self.tn = 0
        self.times: list[int] = []
        self.last_printed = 0

    def add(self, now_ns: int) -> None:
        if now_ns == 0:
            if self.times:
                print('time has reset, resetting counters')
                self.times = []
            return
        if self.t0 < 0 or self.t0 > now_ns:
            self.t0 = self.tn = now_ns
            self.times = []
        else:
            self.times.append(now_ns - self.tn)
            self.tn = now_ns
        if len(self.times) > self.window_size:
            self.times.pop(0)

    def stats(self) -> tuple[float, float, float, float, int] | None:
        """(rate [Hz], min [s], max [s], std dev [s], window) once a second, else None."""
        if not self.times:
            return None
        if self.last_printed == 0:
            self.last_printed = self.tn
            return None
        if self.tn < self.last_printed + 1e9:
            return None
        n = len(self.times)
        mean = sum(self.times) / n
        rate = 1.0 / mean if mean > 0 else 0.0
        std = math.sqrt(sum((x - mean) ** 2 for x in self.times) / n)
        self.last_printed = self.tn
        return rate * 1e9, min(self.times) * 1e-9, max(self.times) * 1e-9, std * 1e-9, n


def format_hz(stats: tuple[float, float, float, float, int]) -> str:
    rate, lo, hi, std, window = stats
    return f'average rate: {rate:.3f}\n\tmin: {lo:.3f}s max: {hi:.3f}s std dev: {std:.5f}s window: {window}'  # noqa: E501


def hz_main(args: argparse.Namespace) -> int | str | None:
    from rclpy.clock import Clock, ClockType
    from rclpy.qos import qos_profile_sensor_data

    with CliNode(args) as cli:
        topic = _expand(cli.node, args.topic_name)
        cls = wait_topic_class(cli, topic)
        meter = RateMeter(args.window_size)
        clock = Clock(clock_type=ClockType.SYSTEM_TIME) if args.use_wtime else cli.node.get_clock()
        cli.node.create_subscription(
            cls,
            topic,
            lambda _m: meter.add(clock.now().nanoseconds),
            qos_profile_sensor_data,
            raw=True,
        )

        def tick() -> bool:
            stats = meter.stats()
            if stats is not None:
                print(format_hz(stats))
            return False

        cli.spin_until(tick)
    return None
