"""``mission.py goal X Y``: one goal pose that the planner received, and the planner's verdict.

1. :func:`send_goal` waits until the planner's own subscription on ``/goal_pose`` is in the
   graph (node ``--planner``, default ``glory_planner``) and every compatible subscription on
   the topic has matched the publisher, publishes once RELIABLE + VOLATILE (depth 10, what
   ``ros2 topic pub --once`` does) and waits until every matched subscriber acknowledged it.
2. :func:`wait_verdict` reads ``/glory/planner/status`` (subscribed, and matched to the
   planner's publisher, before the goal is sent) and asks
   :class:`~glory_bringup.goal_verdict.VerdictJudge`: the first status whose
   ``request_stamp`` is this goal's header stamp is the verdict: rejected when it says so
   (REJECTED, or a text starting ``goal rejected``), with the planner's text, else accepted.
   (A planner that leaves ``request_stamp`` zero: a new ``goal_stamp`` with this goal.)
3. ``--wait`` then follows the statuses until REACHED for this goal
   (:class:`~glory_bringup.goal_verdict.ReachedJudge`).

Exit codes: 0 accepted (``--wait``: reached); 1 rejected (the planner's reason on stderr), no
planner, no verdict, superseded by another goal, or the wait timed out; 130 interrupted.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import math
import queue
import sys
import threading
import time
from typing import Any

from glory_common.rotations import yaw_to_quat_xyzw
from glory_common.session import StopFlag, init_ros, ns_topic

from ..goal_verdict import (
    EXIT_FAIL,
    EXIT_OK,
    GoalOutcome,
    GoalVerdict,
    ReachedJudge,
    VerdictJudge,
    stamp_ns,
)

# How long the subscriptions on the goal topic must stay unchanged before the goal goes out [s].
GRAPH_SETTLE_S = 0.3


def _full_ns(ns: str) -> str:
    return '/' + ns.strip('/') if ns.strip('/') else '/'


def _endpoints_ready(
    infos: list, matched: int, wanted: int, node_name: str | None, node_ns: str
) -> tuple[bool, bool]:
    """(the named node's endpoint is in the graph, every compatible endpoint has matched).

    A VOLATILE endpoint of the other side is compatible with ours (RELIABLE matches both
    reliabilities); TRANSIENT_LOCAL subscriptions never match a VOLATILE publisher.
    """
    from rclpy.qos import DurabilityPolicy

    named = node_name is None or any(
        i.node_name == node_name and i.node_namespace == node_ns for i in infos
    )
    compatible = [i for i in infos if i.qos_profile.durability == DurabilityPolicy.VOLATILE]
    return named, matched >= max(wanted, len(compatible))


def _wait(
    predicate: Callable[[], bool], timeout: float, stop: threading.Event | None
) -> bool | None:
    """True when ``predicate`` held within ``timeout`` s, False on timeout, None on stop."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if stop is not None and stop.is_set():
            return None
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


class GoalTopicReadiness:
    """Whether a goal published now reaches the planner (a predicate, polled until true).

    True once the subscription of node ``planner`` (None: any) is in the graph, at least
    ``wanted`` and every compatible subscription matched ``pub``, and the set of
    subscriptions has stayed the same for GRAPH_SETTLE_S: a fresh process discovers the
    graph's participants one by one, and a recorder discovered a moment after the planner
    must get the goal too.
    """

    def __init__(
        self, node: Any, pub: Any, topic: str, wanted: int, planner: str | None, planner_ns: str
    ) -> None:
        self.node, self.pub, self.topic = node, pub, topic
        self.wanted, self.planner, self.planner_ns = wanted, planner, planner_ns
        self.named = False  # the planner's subscription was seen
        self._seen: tuple[int, int] | None = None
        self._since = 0.0

    def __call__(self) -> bool:
        infos = self.node.get_subscriptions_info_by_topic(self.topic)
        matched = self.pub.get_subscription_count()
        self.named, all_matched = _endpoints_ready(
            infos, matched, self.wanted, self.planner, self.planner_ns
        )
        if not (self.named and all_matched):
            self._seen = None
            return False
        seen = (len(infos), matched)
        now = time.monotonic()
        if seen != self._seen:
            self._seen, self._since = seen, now
        return now - self._since >= GRAPH_SETTLE_S

    def failure(self, timeout: float) -> str:
        """Why the goal was not sent after ``timeout`` s."""
        if self.planner is not None and not self.named:
            return (
                f'no planner: node {self.planner!r} has no subscription on {self.topic} after '
                f'{timeout:g} s; is the planner running (and on the same ROS_DOMAIN_ID)? '
                'Goal NOT sent.'
            )
        return (
            f'{self.pub.get_subscription_count()} of {self.wanted} matching subscriber(s) on '
            f'{self.topic} within {timeout:g} s; is the planner running (and on the same '
            'ROS_DOMAIN_ID)? Goal NOT sent.'
        )


def goal_pose(stamp: Any, x: float, y: float, z: float, yaw: float, frame: str) -> Any:
    """The geometry_msgs/PoseStamped of a goal at (x, y, z) [m] with ``yaw`` [rad] about z."""
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp = stamp
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = float(x), float(y), z
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = yaw_to_quat_xyzw(yaw)
    return msg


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
    planner: str | None = None,
    planner_ns: str = '/',
    before_publish: Callable[[], None] | None = None,
    stamp: Any = None,
) -> tuple[bool, str]:
    """Publish one PoseStamped once it can reach the planner, and make sure it arrived.

    Waits (up to ``timeout`` s) until the subscription of node ``planner`` (None: any) is in
    the graph and at least ``subscribers`` and every compatible subscription matched
    (:class:`GoalTopicReadiness`); calls ``before_publish`` (if given), publishes once, and
    waits until every matched subscriber acknowledged it. Returns (ok, text). Needs no
    spinning. ``stamp``: the goal's header stamp (None: the node clock's now).
    """
    from geometry_msgs.msg import PoseStamped
    from glory_common.qos import RELIABLE
    from rclpy.duration import Duration

    pub = node.create_publisher(PoseStamped, topic, RELIABLE)
    try:
        deadline = time.monotonic() + timeout
        ready = GoalTopicReadiness(node, pub, topic, subscribers, planner, planner_ns)
        ok = _wait(ready, timeout, stop)
        if ok is None:
            return False, 'interrupted; goal NOT sent'
        if not ok:
            return False, ready.failure(timeout)
        stamp = node.get_clock().now().to_msg() if stamp is None else stamp
        msg = goal_pose(stamp, x, y, z, yaw, frame)
        if before_publish is not None:
            before_publish()
        pub.publish(msg)
        left = max(0.5, deadline - time.monotonic())
        acked = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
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


class StatusWatch:
    """Statuses of the planner, queued by a subscription spun in its own thread."""

    def __init__(self, node: Any, topic: str) -> None:
        from glory_common.qos import reliable
        from glory_msgs.msg import PlannerStatus
        from rclpy.executors import SingleThreadedExecutor

        qos = reliable(100)
        self.topic = topic
        self.node = node
        self.queue: queue.Queue = queue.Queue()
        self.sub = node.create_subscription(PlannerStatus, topic, self.queue.put, qos)
        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy._rclpy_pybind11 import InvalidHandle
        from rclpy.executors import ExternalShutdownException

        while not self._stop.is_set() and self.node.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except InvalidHandle:
                # send_goal destroys its publisher while this thread waits on the node's
                # entities; the executor rebuilds its wait set on the next turn.
                continue
            except ExternalShutdownException:
                return

    def matched(self, planner: str, planner_ns: str) -> bool:
        """The planner's status publisher is in the graph and every publisher has matched."""
        infos = self.node.get_publishers_info_by_topic(self.topic)
        named, all_matched = _endpoints_ready(
            infos, self.sub.get_publisher_count(), 1, planner, planner_ns
        )
        return named and all_matched

    def drain(self) -> list:
        items = []
        while True:
            try:
                items.append(self.queue.get_nowait())
            except queue.Empty:
                return items

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.executor.shutdown(timeout_sec=1.0)


def wait_verdict(
    watch: StatusWatch,
    x: float,
    y: float,
    before: list,
    timeout: float,
    stop: threading.Event | None,
    request_ns: int = 0,
) -> GoalOutcome:
    """The planner's verdict on goal (x, y) sent with header stamp ``request_ns`` [ns]
    (:class:`VerdictJudge`; ``goal_stamp_ns`` of an accepted goal). ``before``: the statuses
    received before the goal was sent."""
    judge = VerdictJudge(x, y, before, request_ns)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if stop is not None and stop.is_set():
            return GoalOutcome(GoalVerdict.INTERRUPTED, 'interrupted')
        try:
            outcome = judge.judge(watch.queue.get(timeout=0.05))
        except queue.Empty:
            continue
        if outcome is not None:
            return outcome
    return GoalOutcome(
        GoalVerdict.NO_VERDICT,
        f'the planner acknowledged the goal but published no verdict on {watch.topic} '
        f'within {timeout:g} s',
    )


def wait_reached(
    watch: StatusWatch,
    x: float,
    y: float,
    goal_stamp: int,
    timeout: float,
    stop: threading.Event | None,
    report: Callable[[str], None] = print,
) -> GoalOutcome:
    """Follow the statuses until this goal is REACHED (``timeout`` <= 0: no limit)."""
    judge = ReachedJudge(x, y, goal_stamp)
    deadline = time.monotonic() + timeout if timeout > 0 else math.inf
    while time.monotonic() < deadline:
        if stop is not None and stop.is_set():
            return GoalOutcome(GoalVerdict.INTERRUPTED, 'interrupted')
        try:
            outcome, line = judge.follow(watch.queue.get(timeout=0.05))
        except queue.Empty:
            continue
        if line is not None:
            report(line)
        if outcome is not None:
            return outcome
    return GoalOutcome(GoalVerdict.NO_VERDICT, f'not reached within {timeout:g} s')


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    g = subparsers.add_parser(
        'goal', help="send one goal pose to the planner and print the planner's verdict"
    )
    g.add_argument('x', type=float, help='goal x [m] in the frame (negative and 1e3 forms work)')
    g.add_argument('y', type=float, help='goal y [m] in the frame')
    g.add_argument('--yaw', type=float, default=0.0, help='goal yaw [rad] (default 0)')
    g.add_argument('--z', type=float, default=0.0, help='goal z [m] (default 0)')
    g.add_argument('--frame', default='map', help='frame_id (default map)')
    g.add_argument('--topic', default='/goal_pose', help='topic (default /goal_pose)')
    g.add_argument(
        '--status-topic',
        default='/glory/planner/status',
        help='where the planner says what it did (default /glory/planner/status)',
    )
    g.add_argument(
        '--planner',
        default='glory_planner',
        help="the planner's node name (default glory_planner; '' = any subscriber, no verdict)",
    )
    g.add_argument(
        '--timeout',
        type=float,
        default=10.0,
        help='seconds to wait for the planner, the acknowledgement and the verdict',
    )
    g.add_argument(
        '--subscribers',
        type=int,
        default=1,
        help='wait for at least this many matching subscribers (default 1)',
    )
    g.add_argument('--wait', action='store_true', help='then wait until the goal is REACHED')
    g.add_argument(
        '--wait-timeout',
        type=float,
        default=0.0,
        help='give up waiting for REACHED after S s (default 0 = never)',
    )
    g.add_argument('--ns', default='', help='robot namespace prefixed to the topics and node')
    g.set_defaults(func=run)


def _say(text: str, ok: bool = True) -> None:
    print(f'mission goal: {text}', file=sys.stdout if ok else sys.stderr, flush=True)


def _send(args: argparse.Namespace, node: Any, stop: threading.Event, **kwargs: Any):
    """send_goal with the verb's arguments (``kwargs``: timeout, planner, ... overrides)."""
    options = dict(subscribers=args.subscribers, timeout=args.timeout, z=args.z, stop=stop)
    options.update(kwargs)
    topic = ns_topic(args.ns, args.topic)
    return send_goal(node, args.x, args.y, args.yaw, args.frame, topic, **options)


def _goal_and_verdict(
    args: argparse.Namespace, node: Any, watch: StatusWatch, stop: threading.Event, planner: str
) -> GoalOutcome:
    """Wait for the planner, send the goal, read its verdict (``--wait``: until REACHED)."""
    planner_ns = _full_ns(args.ns)
    t0 = time.monotonic()
    heard = _wait(lambda: watch.matched(planner, planner_ns), args.timeout, stop)
    if heard is None:
        return GoalOutcome(GoalVerdict.INTERRUPTED, 'interrupted; goal NOT sent')
    if not heard:
        return GoalOutcome(
            GoalVerdict.NO_VERDICT,
            f'no planner: node {planner!r} publishes no {watch.topic} after {args.timeout:g} s; '
            'is it running (and on the same ROS_DOMAIN_ID)? Goal NOT sent.',
        )
    # A ticking planner publishes a status every 0.1 s: take one (up to 1 s), so that the
    # statuses from before the goal are known and not read as its verdict.
    _wait(lambda: not watch.queue.empty(), min(1.0, args.timeout), stop)
    left = max(1.0, args.timeout - (time.monotonic() - t0))
    before: list = []
    stamp = node.get_clock().now().to_msg()  # the goal's header stamp: what names its verdict
    ok, text = _send(
        args,
        node,
        stop,
        timeout=left,
        planner=planner,
        planner_ns=planner_ns,
        before_publish=lambda: before.extend(watch.drain()),
        stamp=stamp,
    )
    if not ok:
        verdict = GoalVerdict.INTERRUPTED if stop.is_set() else GoalVerdict.NO_VERDICT
        return GoalOutcome(verdict, text)
    _say(f'sent {text}')
    request_ns = stamp_ns(stamp)
    outcome = wait_verdict(watch, args.x, args.y, before, args.timeout, stop, request_ns)
    if outcome.verdict is GoalVerdict.ACCEPTED and args.wait:
        _say(f'accepted by {planner}: {outcome.text}; waiting until REACHED')
        stamp = outcome.goal_stamp_ns
        outcome = wait_reached(watch, args.x, args.y, stamp, args.wait_timeout, stop, _say)
    return outcome


def run(args: argparse.Namespace, ros_argv: list[str]) -> int:
    rclpy = init_ros(ros_argv)
    stop = StopFlag()
    node = rclpy.create_node('glory_mission_goal')
    planner = args.planner or None
    watch = None
    try:
        if planner is None:  # plain delivery, like `ros2 topic pub --once`
            ok, text = _send(args, node, stop.event)
            _say(text, ok)
            return EXIT_OK if ok else EXIT_FAIL
        watch = StatusWatch(node, ns_topic(args.ns, args.status_topic))
        outcome = _goal_and_verdict(args, node, watch, stop.event, planner)
        if outcome.verdict is GoalVerdict.REJECTED:
            _say(f'rejected by {planner}: {outcome.text}', False)
        elif outcome.verdict is GoalVerdict.ACCEPTED:
            _say(f'accepted by {planner}: {outcome.text}')
        else:
            _say(outcome.text, outcome.exit_code == EXIT_OK)
        return outcome.exit_code
    finally:
        if watch is not None:
            watch.close()
        node.destroy_node()
        rclpy.try_shutdown()
