"""One graph per robot: the runner's check that its nodes' names are not on the domain yet.

Issue 24 Sec. 4: a second ``bringup.py sim`` on the same domain started without a word and
its simulator and planner joined the first graph's topics. Before it starts anything the
runner now looks, for ``GLORY_NAME_CHECK_S`` s (glory_common.graph), for the profile's ROS
node names (the ``node:`` key of each node, in the ``--ns`` namespace) on its ROS_DOMAIN_ID
and refuses in one line when any is there. Its children then skip their own check
(``GLORY_NAMES_CHECKED=1``). rclpy is imported only here, only when a profile names nodes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from glory_common.graph import CHECKED_ENV, name_check_window, nodes_found, taken_message

from .command_lines import Command


def names_taken(commands: Sequence[Command], env: Mapping[str, str]) -> str:
    """The refusal line when a node name of ``commands`` is on the domain ('' = free)."""
    wanted = sorted({c.node for c in commands if c.node})
    window = name_check_window(dict(env))
    if not wanted or window <= 0.0:
        return ''
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()  # the runner's own signal handlers stay
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        probe = rclpy.create_node(
            '_glory_bringup_check',
            context=context,
            start_parameter_services=False,
            enable_rosout=False,
        )
        found = nodes_found(probe, wanted, window)
        probe.destroy_node()
    finally:
        context.try_shutdown()
    if not found:
        return ''
    return taken_message(found, 'nothing', dict(env), fix='bringup.py --ns NAME')


def mark_checked(env: dict[str, str]) -> None:
    """The children need not check again (the runner did, for the whole graph)."""
    env[CHECKED_ENV] = '1'
