"""``ros2 topic hz TOPIC``: the average publishing rate over a window, printed once a second."""

from __future__ import annotations

import argparse
import math

from ...argtypes import positive_int
from ...rosnode import CliNode, add_spin_time
from .api import expand_topic, wait_topic_class


def add_parser(verbs: argparse._SubParsersAction) -> None:
    """``hz`` and its options."""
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
    h.set_defaults(_main=main)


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


def main(args: argparse.Namespace) -> int | str | None:
    """Print a topic's publishing rate once a second, as ``ros2 topic hz``."""
    from rclpy.clock import Clock, ClockType
    from rclpy.qos import qos_profile_sensor_data

    with CliNode(args) as cli:
        topic = expand_topic(cli.node, args.topic_name)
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
