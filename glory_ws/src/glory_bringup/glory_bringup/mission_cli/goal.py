"""``mission.py goal X Y``: one goal pose that the planner received, and the planner's verdict.

1. :func:`send_goal` waits until the planner's own subscription on ``/goal_pose`` is in the
   graph (node ``--planner``, default ``glory_planner``) and every compatible subscription on
   the topic has matched the publisher, publishes once RELIABLE + VOLATILE (depth 10, what
   ``ros2 topic pub --once`` does) and waits until every matched subscriber acknowledged it.
2. :func:`wait_verdict` reads ``/glory/planner/status`` (subscribed, and matched to the
   planner's publisher, before the goal is sent): the first status that carries this goal
   with a new ``goal_stamp`` (the planner's acceptance time) means accepted; a REJECTED
   status (or one whose text says ``goal rejected``) means rejected, with the planner's text.
3. ``--wait`` then follows the statuses until REACHED for this goal.

Exit codes: 0 accepted (``--wait``: reached); 1 rejected (the planner's reason on stderr), no
planner, no verdict, superseded by another goal, or the wait timed out; 130 interrupted.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
import enum
import math
import queue
import sys
import threading
import time
from typing import Any

from glory_common.rotations import yaw_to_quat_xyzw
from glory_common.session import StopFlag, init_ros, ns_topic

EXIT_OK = 0
EXIT_FAIL = 1
EXIT_INTERRUPTED = 130
# How long the subscriptions on the goal topic must stay unchanged before the goal goes out [s].
GRAPH_SETTLE_S = 0.3
PHASES = ('IDLE', 'ACCELERATING', 'CRUISING', 'DECELERATING', 'REACHED', 'HOLDING', 'REJECTED')


class Verdict(enum.Enum):
    """What the planner did with the goal (or why nothing is known)."""

    ACCEPTED = 'accepted'
    REJECTED = 'rejected'
    REACHED = 'reached'
    SUPERSEDED = 'superseded'
    NO_VERDICT = 'no verdict'
    INTERRUPTED = 'interrupted'


@dataclass(frozen=True)
class Outcome:
    verdict: Verdict
    text: str

    @property
    def exit_code(self) -> int:
        if self.verdict in (Verdict.ACCEPTED, Verdict.REACHED):
            return EXIT_OK
        return EXIT_INTERRUPTED if self.verdict is Verdict.INTERRUPTED else EXIT_FAIL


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
) -> tuple[bool, str]:
    """Publish one PoseStamped once it can reach the planner, and make sure it arrived.

    Waits (up to ``timeout`` s) until the subscription of node ``planner`` (None: any) is in
    the graph and at least ``subscribers`` and every compatible subscription matched;
    calls ``before_publish`` (if given), publishes once, and waits until every matched
    subscriber acknowledged it. Returns (ok, text). Needs no spinning.
    """
    from geometry_msgs.msg import PoseStamped
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    qos = QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )
    pub = node.create_publisher(PoseStamped, topic, qos)
    state: dict[str, Any] = {'named': False, 'seen': None, 'since': 0.0}

    def ready() -> bool:
        infos = node.get_subscriptions_info_by_topic(topic)
        named, matched = _endpoints_ready(
            infos, pub.get_subscription_count(), subscribers, planner, planner_ns
        )
        state['named'] = named
        if not (named and matched):
            state['seen'] = None
            return False
        # A fresh process discovers the graph's participants one by one: publish only once
        # the set of subscriptions has stayed the same for GRAPH_SETTLE_S, so that a recorder
        # discovered a moment after the planner gets the goal too.
        seen = (len(infos), pub.get_subscription_count())
        now = time.monotonic()
        if seen != state['seen']:
            state['seen'], state['since'] = seen, now
        return now - state['since'] >= GRAPH_SETTLE_S

    try:
        deadline = time.monotonic() + timeout
        ok = _wait(ready, timeout, stop)
        if ok is None:
            return False, 'interrupted; goal NOT sent'
        if not ok:
            if planner is not None and not state['named']:
                return False, (
                    f'no planner: node {planner!r} has no subscription on {topic} after '
                    f'{timeout:g} s; is the planner running (and on the same ROS_DOMAIN_ID)? '
                    'Goal NOT sent.'
                )
            return False, (
                f'{pub.get_subscription_count()} of {subscribers} matching subscriber(s) on '
                f'{topic} within {timeout:g} s; is the planner running (and on the same '
                'ROS_DOMAIN_ID)? Goal NOT sent.'
            )
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = float(x), float(y), z
        qx, qy, qz, qw = yaw_to_quat_xyzw(yaw)
        msg.pose.orientation.x, msg.pose.orientation.y = qx, qy
        msg.pose.orientation.z, msg.pose.orientation.w = qz, qw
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


def _stamp_ns(t: Any) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b or abs(a - b) <= 1e-9 * max(1.0, abs(b))


def _is_rejection(status: Any) -> bool:
    return status.phase == PHASES.index('REJECTED') or status.text.startswith('goal rejected')


class StatusWatch:
    """Statuses of the planner, queued by a subscription spun in its own thread."""

    def __init__(self, node: Any, topic: str) -> None:
        from glory_msgs.msg import PlannerStatus
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        qos = QoSProfile(
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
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
) -> tuple[Outcome, int]:
    """The planner's verdict on goal (x, y): (outcome, the accepted goal's goal_stamp in ns).

    ``before``: the statuses received before the goal was sent (their goal stamps and texts
    are not this goal's verdict).
    """
    old_stamps = {_stamp_ns(s.goal_stamp) for s in before}
    old_texts = {s.text for s in before if _is_rejection(s)}
    was_mine = any(_same(s.goal.x, x) and _same(s.goal.y, y) for s in before)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if stop is not None and stop.is_set():
            return Outcome(Verdict.INTERRUPTED, 'interrupted'), 0
        try:
            s = watch.queue.get(timeout=0.05)
        except queue.Empty:
            continue
        stamp = _stamp_ns(s.goal_stamp)
        mine = _same(s.goal.x, x) and _same(s.goal.y, y)
        if mine and s.phase != PHASES.index('REJECTED'):
            # a new acceptance stamp; a planner that leaves goal_stamp at zero: its text, or
            # the first status with this goal when none before had it
            if stamp and stamp not in old_stamps:
                return Outcome(Verdict.ACCEPTED, s.text or 'accepted'), stamp
            if not stamp and (s.text.endswith('accepted') or not was_mine):
                return Outcome(Verdict.ACCEPTED, s.text or 'accepted'), 0
        if _is_rejection(s) and s.text not in old_texts:
            return Outcome(Verdict.REJECTED, s.text or 'rejected (no reason given)'), 0
    return Outcome(
        Verdict.NO_VERDICT,
        f'the planner acknowledged the goal but published no verdict on {watch.topic} '
        f'within {timeout:g} s',
    ), 0


def wait_reached(
    watch: StatusWatch,
    x: float,
    y: float,
    goal_stamp: int,
    timeout: float,
    stop: threading.Event | None,
    report: Callable[[str], None] = print,
) -> Outcome:
    """Follow the statuses until this goal is REACHED (``timeout`` <= 0: no limit)."""
    deadline = time.monotonic() + timeout if timeout > 0 else math.inf
    phase = None
    while time.monotonic() < deadline:
        if stop is not None and stop.is_set():
            return Outcome(Verdict.INTERRUPTED, 'interrupted')
        try:
            s = watch.queue.get(timeout=0.05)
        except queue.Empty:
            continue
        stamp = _stamp_ns(s.goal_stamp)
        mine = _same(s.goal.x, x) and _same(s.goal.y, y) and (stamp == goal_stamp or not stamp)
        if not mine and not _is_rejection(s):
            return Outcome(
                Verdict.SUPERSEDED, f'superseded by goal ({s.goal.x:g}, {s.goal.y:g}) m'
            )
        if not mine:
            continue  # another goal's rejection; ours runs on
        if s.phase != phase:
            phase = s.phase
            name = PHASES[phase] if 0 <= phase < len(PHASES) else str(phase)
            report(f'{name.lower()}: {s.distance_remaining:.3f} m to go {s.text}'.rstrip())
        if s.phase == PHASES.index('REACHED'):
            return Outcome(Verdict.REACHED, f'reached, {s.distance_remaining:.3f} m from the goal')
    return Outcome(Verdict.NO_VERDICT, f'not reached within {timeout:g} s')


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


def run(args: argparse.Namespace, ros_argv: list[str]) -> int:
    def say(text: str, ok: bool = True) -> None:
        print(f'mission goal: {text}', file=sys.stdout if ok else sys.stderr, flush=True)

    rclpy = init_ros(ros_argv)
    stop = StopFlag()
    node = rclpy.create_node('glory_mission_goal')
    planner = args.planner or None
    planner_ns = _full_ns(args.ns)
    watch = None
    try:
        if planner is None:  # plain delivery, like `ros2 topic pub --once`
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
            say(text, ok)
            return EXIT_OK if ok else EXIT_FAIL
        watch = StatusWatch(node, ns_topic(args.ns, args.status_topic))
        t0 = time.monotonic()
        heard = _wait(lambda: watch.matched(planner, planner_ns), args.timeout, stop.event)
        if heard is None:
            say('interrupted; goal NOT sent', False)
            return EXIT_INTERRUPTED
        if not heard:
            say(
                f'no planner: node {planner!r} publishes no {watch.topic} after '
                f'{args.timeout:g} s; is it running (and on the same ROS_DOMAIN_ID)? '
                'Goal NOT sent.',
                False,
            )
            return EXIT_FAIL
        # A ticking planner publishes a status every 0.1 s: take one (up to 1 s), so that the
        # statuses from before the goal are known and not read as its verdict.
        _wait(lambda: not watch.queue.empty(), min(1.0, args.timeout), stop.event)
        left = max(1.0, args.timeout - (time.monotonic() - t0))
        before: list = []
        ok, text = send_goal(
            node,
            args.x,
            args.y,
            args.yaw,
            args.frame,
            ns_topic(args.ns, args.topic),
            args.subscribers,
            left,
            args.z,
            stop.event,
            planner,
            planner_ns,
            lambda: before.extend(watch.drain()),
        )
        if not ok:
            say(text, False)
            return EXIT_INTERRUPTED if stop.event.is_set() else EXIT_FAIL
        say(f'sent {text}')
        outcome, stamp = wait_verdict(watch, args.x, args.y, before, args.timeout, stop.event)
        if outcome.verdict is Verdict.ACCEPTED and args.wait:
            say(f'accepted by {planner}: {outcome.text}; waiting until REACHED')
            outcome = wait_reached(
                watch,
                args.x,
                args.y,
                stamp,
                args.wait_timeout,
                stop.event,
                lambda line: say(line),
            )
        if outcome.verdict is Verdict.REJECTED:
            say(f'rejected by {planner}: {outcome.text}', False)
        elif outcome.verdict is Verdict.ACCEPTED:
            say(f'accepted by {planner}: {outcome.text}')
        else:
            say(outcome.text, outcome.exit_code == EXIT_OK)
        return outcome.exit_code
    finally:
        if watch is not None:
            watch.close()
        node.destroy_node()
        rclpy.try_shutdown()
