"""The rclpy side shared by the verbs: the CLI's own hidden node, QoS options, graph names.

``CliNode`` is ros2cli's ``DirectNode`` (there is no daemon here): a hidden node
``_ros2cli_<pid>`` that spins ``--spin-time`` seconds (default 0.5) for discovery before a graph
query, and on while the graph is still changing (up to three times as long in all). rclpy's
signal handlers are off; every loop spins with a short timeout, so Ctrl-C arrives as
KeyboardInterrupt within 0.1 s and the command exits with ros2cli's code for it. rclpy starts
through :func:`glory_common.session.init_ros`, as every Glory command-line tool does.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import os
import time
from typing import Any

from glory_common.session import init_ros

DEFAULT_SPIN_TIME = 0.5
NODE_NAME_PREFIX = '_ros2cli'
SPIN_PERIOD = 0.1
GRAPH_SETTLE_S = 0.2  # discovery is over when the graph did not change for this long


def add_spin_time(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--spin-time',
        type=float,
        default=DEFAULT_SPIN_TIME,
        help='Spin time in seconds to wait for discovery (only applies when not using an '
        'already running daemon)',
    )
    parser.add_argument(
        '-s', '--use-sim-time', action='store_true', help='Enable ROS simulation time'
    )
    parser.add_argument(
        '--no-daemon',
        action='store_true',
        help='Do not spawn nor use an already running daemon (there is none here; accepted '
        'for compatibility)',
    )


class CliNode:
    """Context manager: rclpy up, one hidden node, discovery spin; down again on exit."""

    def __init__(
        self,
        args: argparse.Namespace | None = None,
        *,
        node_name: str | None = None,
        discover: bool = True,
    ) -> None:
        rclpy = init_ros()  # the Glory DDS profile, signal handlers off
        from rclpy.parameter import Parameter

        use_sim_time = bool(getattr(args, 'use_sim_time', False))
        self.node = rclpy.create_node(
            node_name or f'{NODE_NAME_PREFIX}_{os.getpid()}',
            start_parameter_services=False,
            parameter_overrides=[Parameter('use_sim_time', value=use_sim_time)],
            automatically_declare_parameters_from_overrides=True,
        )
        if discover:
            self.discover(float(getattr(args, 'spin_time', DEFAULT_SPIN_TIME)))

    def _graph(self) -> tuple:
        names = self.node.get_node_names_and_namespaces()
        topics = self.node.get_topic_names_and_types()
        return tuple(sorted(names)), tuple(sorted(n for n, _ in topics))

    def discover(self, seconds: float) -> None:
        """Spin ``seconds`` for discovery, then on while the graph still changes (at most
        twice as long again): without a daemon a busy machine needs longer than 0.5 s."""
        self.spin_for(seconds)
        end = time.monotonic() + 2 * seconds
        last = self._graph()
        while time.monotonic() < end:
            self.spin_for(GRAPH_SETTLE_S)
            now = self._graph()
            if now == last:
                return
            last = now

    def spin_for(self, seconds: float) -> None:
        import rclpy

        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            rclpy.spin_once(self.node, timeout_sec=min(SPIN_PERIOD, left))

    def spin_until(self, done: Callable[[], bool], timeout: float | None = None) -> bool:
        """Spin until ``done()``; False on timeout (None = wait forever)."""
        import rclpy

        end = None if timeout is None else time.monotonic() + timeout
        while not done():
            if end is not None and time.monotonic() >= end:
                return False
            rclpy.spin_once(self.node, timeout_sec=SPIN_PERIOD)
        return True

    def spin_future(self, future: Any, timeout: float | None = None) -> bool:
        return self.spin_until(future.done, timeout)

    def __enter__(self) -> CliNode:
        return self

    def __exit__(self, *exc: Any) -> None:
        import rclpy

        try:
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown()


# --------------------------------------------------------------------------- QoS options


def add_qos_arguments(parser: argparse.ArgumentParser, verb: str, default_profile: str) -> None:
    """ros2topic's --qos-* options (same names, choices and defaults)."""
    from rclpy import qos

    parser.add_argument(
        '--qos-profile',
        choices=qos.QoSPresetProfiles.short_keys(),
        default=default_profile,
        help=f'Quality of service preset profile to {verb} with (default: {default_profile})',
    )
    parser.add_argument(
        '--qos-depth',
        metavar='N',
        type=int,
        help=f'Queue size setting to {verb} with (overrides depth value of --qos-profile option)',
    )
    parser.add_argument(
        '--qos-history',
        choices=qos.QoSHistoryPolicy.short_keys(),
        help=f'History of samples setting to {verb} with (overrides history value of '
        '--qos-profile option)',
    )
    parser.add_argument(
        '--qos-reliability',
        choices=qos.QoSReliabilityPolicy.short_keys(),
        help=f'Quality of service reliability setting to {verb} with (overrides reliability '
        'value of --qos-profile option)',
    )
    parser.add_argument(
        '--qos-durability',
        choices=qos.QoSDurabilityPolicy.short_keys(),
        help=f'Quality of service durability setting to {verb} with (overrides durability value '
        'of --qos-profile option)',
    )
    parser.add_argument(
        '--qos-liveliness',
        choices=qos.QoSLivelinessPolicy.short_keys(),
        help=f'Quality of service liveliness setting to {verb} with (overrides liveliness value '
        'of --qos-profile option)',
    )
    parser.add_argument(
        '--qos-liveliness-lease-duration-seconds',
        type=float,
        help=f'Quality of service liveliness lease duration setting to {verb} with',
    )


def qos_overridden(args: argparse.Namespace) -> bool:
    return any(
        getattr(args, name) is not None
        for name in (
            'qos_depth',
            'qos_history',
            'qos_reliability',
            'qos_durability',
            'qos_liveliness',
            'qos_liveliness_lease_duration_seconds',
        )
    )


def qos_from_args(args: argparse.Namespace) -> Any:
    """The preset profile of --qos-profile with the --qos-* overrides applied (as ros2cli)."""
    from rclpy import qos
    from rclpy.duration import Duration

    profile = qos.QoSPresetProfiles.get_from_short_key(args.qos_profile)
    if args.qos_history:
        profile.history = qos.QoSHistoryPolicy.get_from_short_key(args.qos_history)
    if args.qos_durability:
        profile.durability = qos.QoSDurabilityPolicy.get_from_short_key(args.qos_durability)
    if args.qos_reliability:
        profile.reliability = qos.QoSReliabilityPolicy.get_from_short_key(args.qos_reliability)
    if args.qos_liveliness:
        profile.liveliness = qos.QoSLivelinessPolicy.get_from_short_key(args.qos_liveliness)
    lease = args.qos_liveliness_lease_duration_seconds
    if lease and lease >= 0:
        profile.liveliness_lease_duration = Duration(seconds=lease)
    if args.qos_depth and args.qos_depth >= 0:
        profile.depth = args.qos_depth
    elif profile.durability == qos.QoSDurabilityPolicy.TRANSIENT_LOCAL and profile.depth == 0:
        profile.depth = 1
    return profile


def is_hidden_name(name: str) -> bool:
    return any(part.startswith('_') for part in name.split('/'))


def full_name(name: str, namespace: str) -> str:
    """'/ns/name' of a node name and its namespace."""
    return namespace + ('' if namespace.endswith('/') else '/') + name


def node_names(node: Any, hidden: bool = False) -> list[str]:
    """Full names of the nodes in the graph (hidden ones, ``_name``, only with ``hidden``)."""
    return [
        full_name(n, ns)
        for n, ns in node.get_node_names_and_namespaces()
        if hidden or (n and not n.startswith('_'))
    ]


def split_node_name(name: str) -> tuple[str, str]:
    """'/ns/name' or 'name' -> (name, namespace)."""
    full = name if name.startswith('/') else '/' + name
    namespace, base = full.rsplit('/', 1)
    return base, namespace or '/'
