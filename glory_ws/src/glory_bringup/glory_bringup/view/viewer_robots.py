"""The viewer's rclpy side per robot: goal publishers and gate, stop services, passthroughs.

A one-robot view has one unnamed robot ('': ``goal_pose`` in the node's namespace, the
planner's ``/glory_planner/stop``, the passthrough topics relative); an arena's view one per
robot of ``arena_robots`` (``/robotK/goal_pose``, ``/robotK/glory_planner/stop``,
``/robotK/glory/pose``: glory_common.arena_names). :class:`RobotControls` builds what a
client may do to the robots; :func:`robot_passthroughs` the channels it may watch.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import threading
from typing import Any

import foxglove
from geometry_msgs.msg import PoseStamped
from glory_common.arena_names import robot_topic
from glory_common.qos import RELIABLE, reliable
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_srvs.srv import Trigger

from .arena_goals import ArenaGoalGate, goal_topic
from .client_goal import ClientGoalGate, GoalGateIO, goal_from_pose, to_pose_stamped
from .foxglove_server import STOP_SERVICE, relay_trigger, stop_service
from .passthrough import Passthrough
from .scene_ros import RAW_TOPICS


class RobotControls:
    """What a client may do to the robots: publish goals (``gate``), stop a planner
    (:meth:`services`). ``tell_clients(text, status_id)``: a warning status to the clients;
    ``now_ns``: the node's clock [ns]; ``stop_answer_wait``: how long a relayed stop waits for
    the planner's answer [s]."""

    def __init__(
        self,
        node: Node,
        robots: Sequence[str],
        tell_clients: Callable[[str, str], None],
        now_ns: Callable[[], int],
        stop_answer_wait: float,
    ) -> None:
        self.node = node
        self.stop_answer_wait = stop_answer_wait
        self._tell, self._now_ns = tell_clients, now_ns
        self.goal_topics = {r: goal_topic(r) if r else 'goal_pose' for r in robots}
        self.goal_pubs = {
            r: node.create_publisher(PoseStamped, t, RELIABLE) for r, t in self.goal_topics.items()
        }
        self.stop_names = {r: robot_topic(r, STOP_SERVICE) if r else STOP_SERVICE for r in robots}
        self.stop_clients = {r: node.create_client(Trigger, n) for r, n in self.stop_names.items()}
        gates = {
            r: ClientGoalGate(node.resolve_topic_name(t), self._gate_io(r))
            for r, t in self.goal_topics.items()
        }
        one = tuple(robots) == ('',)
        self.gate = gates[''] if one else ArenaGoalGate(gates, self._gate_io(robots[0]))
        self._lock = threading.Lock()
        self._stop_calls = 0

    @property
    def stop_calls(self) -> int:
        """Stop calls relayed so far (every robot's)."""
        with self._lock:
            return self._stop_calls

    def _gate_io(self, robot: str) -> GoalGateIO:
        log, pub = self.node.get_logger(), self.goal_pubs[robot]
        return GoalGateIO(
            decode_cdr=lambda data: goal_from_pose(deserialize_message(bytes(data), PoseStamped)),
            # the viewer's own scene subscription is matched too: another one is needed
            subscribers=lambda: pub.get_subscription_count() - 1,
            publish=lambda goal: pub.publish(to_pose_stamped(goal)),
            now_ns=self._now_ns,
            tell_clients=self._tell,
            info=log.info,
            warn=log.warning,
            warn_throttled=lambda text: log.warning(text, throttle_duration_sec=2.0),
        )

    def services(self) -> list[foxglove.Service]:
        """Every robot's planner stop (std_srvs/Trigger) as a Foxglove service."""
        return [stop_service(self._stop_handler(r), n) for r, n in self.stop_names.items()]

    def _stop_handler(self, robot: str) -> Callable[[Any], bytes]:
        client, name = self.stop_clients[robot], self.stop_names[robot]
        suffix = f' ({name})' if robot else ''

        def call(request: Any) -> bytes:
            with self._lock:
                self._stop_calls += 1
            self.node.get_logger().info(f'client {request.client_id}: stop the planner{suffix}')
            return relay_trigger(
                lambda timeout: client.wait_for_service(timeout_sec=timeout),
                lambda: client.call_async(Trigger.Request()),
                name,
                self.stop_answer_wait,
            )

        return call


def robot_passthroughs(
    node: Node, context: foxglove.Context, robots: Sequence[str], now_ns: Callable[[], int]
) -> dict[str, Passthrough]:
    """Each robot's passed-through channels (:mod:`.passthrough`), subscribed on ``node``."""

    def subscribe(topic: str, cls: type, depth: int, cb: Callable[[bytes], None]) -> Any:
        return node.create_subscription(cls, topic, cb, reliable(depth), raw=True)

    def resolve(robot: str) -> Callable[[str], str]:
        if not robot:
            return node.resolve_topic_name
        return lambda topic: robot_topic(robot, topic)

    return {
        r: Passthrough(
            context,
            resolve(r),
            now_ns,
            eager=RAW_TOPICS.values(),
            subscribe=subscribe,
            unsubscribe=node.destroy_subscription,
        )
        for r in robots
    }
