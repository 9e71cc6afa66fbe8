"""``mission.py goal X Y [--yaw RAD] ...``: one goal pose, sent so that it arrives.

:func:`send_goal` publishes the way ``ros2 topic pub --once`` does (RELIABLE + VOLATILE,
depth 10) after the wanted subscriptions matched, and waits for their acknowledgements.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from typing import Any

from glory_common.rotations import yaw_to_quat_xyzw

from ..ros_session import Stop, init_ros, ns_topic

EXIT_FAIL = 1


def send_goal(
    node: Any,
    x: float,
    y: float,
    yaw: float = 0.0,
    frame: str = 'map',
    topic: str = '/goal_pose',
    subscribers: int = 1,
    timeout: float = 10.0,
    z: float = 0.0,
    stop: threading.Event | None = None,
) -> tuple[bool, str]:
    """Publish one PoseStamped the way ``ros2 topic pub --once`` does, and make sure it arrived.

    RELIABLE + VOLATILE, depth 10; waits (up to ``timeout`` s) for ``subscribers`` matching
    subscriptions, publishes once, then waits for every matched subscriber to acknowledge
    it. Returns (ok, human-readable text). Needs no spinning.
    """
    from geometry_msgs.msg import PoseStamped
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    qos = QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )
    pub = node.create_publisher(PoseStamped, topic, qos)
    try:
        deadline = time.monotonic() + timeout
        while pub.get_subscription_count() < subscribers:
            if stop is not None and stop.is_set():
                return False, 'interrupted; goal NOT sent'
            if time.monotonic() > deadline:
                return False, (
                    f'{pub.get_subscription_count()} of {subscribers} matching subscriber(s) on '
                    f'{topic} within {timeout:g} s; is the planner running (and on the same '
                    'ROS_DOMAIN_ID)? Goal NOT sent.'
                )
            time.sleep(0.02)
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = float(x), float(y), z
        qx, qy, qz, qw = yaw_to_quat_xyzw(yaw)
        msg.pose.orientation.x, msg.pose.orientation.y = qx, qy
        msg.pose.orientation.z, msg.pose.orientation.w = qz, qw
        pub.publish(msg)
        left = max(0.5, deadline - time.monotonic())
        acked = pub.wait_for_all_acked(Duration(seconds=left))
        n = pub.get_subscription_count()
        if not acked:
            return (
                False,
                f'sent, but not acknowledged by all {n} subscriber(s) within {left:.1f} s',
            )
        return True, (
            f'({x:g}, {y:g}) m yaw {yaw:g} rad in {frame!r} on {topic}, acknowledged by '
            f'{n} subscriber(s)'
        )
    finally:
        node.destroy_publisher(pub)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    g = subparsers.add_parser('goal', help='publish one goal pose like `ros2 topic pub --once`')
    g.add_argument('x', type=float, help='goal x [m] in the frame')
    g.add_argument('y', type=float, help='goal y [m] in the frame')
    g.add_argument('--yaw', type=float, default=0.0, help='goal yaw [rad] (default 0)')
    g.add_argument('--z', type=float, default=0.0, help='goal z [m] (default 0)')
    g.add_argument('--frame', default='map', help='frame_id (default map)')
    g.add_argument('--topic', default='/goal_pose', help='topic (default /goal_pose)')
    g.add_argument(
        '--timeout',
        type=float,
        default=10.0,
        help='seconds to wait for subscribers and their acknowledgement',
    )
    g.add_argument(
        '--subscribers',
        type=int,
        default=1,
        help='wait for this many matching subscribers (default 1)',
    )
    g.add_argument('--ns', default='', help='robot namespace prefixed to the topic')
    g.set_defaults(func=run)


def run(args: argparse.Namespace, ros_argv: list[str]) -> int:
    rclpy = init_ros(ros_argv)
    stop = Stop()
    node = rclpy.create_node('glory_mission_goal')
    try:
        ok, text = send_goal(
            node,
            args.x,
            args.y,
            args.yaw,
            args.frame,
            ns_topic(args.ns, args.topic),
            args.subscribers,
            args.timeout,
            args.z,
            stop.event,
        )
        print(f'mission goal: {text}', file=sys.stderr if not ok else sys.stdout, flush=True)
        return 0 if ok else EXIT_FAIL
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
