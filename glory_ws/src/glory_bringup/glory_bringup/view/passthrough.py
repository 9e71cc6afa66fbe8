"""ROS topics users plot, passed through to Foxglove unchanged: CDR with ``ros2msg`` schemas.

One Foxglove channel per topic of :data:`PASSTHROUGH`, carrying the serialized messages as
received. Topics the scene subscribes anyway (:data:`~glory_bringup.view.scene_ros.RAW_TOPICS`)
are forwarded from there; the others are subscribed only while a client subscribes their
channel (:meth:`Passthrough.sync`): every subscription costs the executor a wake-up per
message (100 Hz motor commands). No rclpy: subscribing is injected.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import foxglove
from geometry_msgs.msg import PoseStamped
from glory_msgs.msg import MotorCommand, PlannerStatus, TrackerStatus, WeightState
from nav_msgs.msg import Odometry

from .foxglove_scene import ros2msg_schema

#: ROS topics passed through (relative name, type, ROS type name, QoS depth; all reliable).
PASSTHROUGH = (
    ('glory/planner/status', PlannerStatus, 'glory_msgs/msg/PlannerStatus', 10),
    ('glory/tracker/status', TrackerStatus, 'glory_msgs/msg/TrackerStatus', 10),
    ('glory/weights', WeightState, 'glory_msgs/msg/WeightState', 10),
    ('glory/motor_cmd', MotorCommand, 'glory_msgs/msg/MotorCommand', 100),
    ('glory/pose', PoseStamped, 'geometry_msgs/msg/PoseStamped', 10),
    ('glory/sim/odom', Odometry, 'nav_msgs/msg/Odometry', 10),
)

#: subscribe(topic, type, depth, callback of the serialized message) -> a handle.
Subscribe = Callable[[str, type, int, Callable[[bytes], None]], Any]


class Passthrough:
    """The passed-through channels, fed from the scene's subscriptions or subscribed lazily.

    ``resolve``: relative topic -> the full name subscribed and the channel's topic (the node's
    namespace, or an arena robot's: glory_common.arena_names.robot_topic); ``now_ns``: the
    node's clock [ns] (the log time); ``eager``: topics forwarded by someone else
    (:meth:`forward`); ``subscribe`` / ``unsubscribe``: the node's raw subscriptions.
    """

    def __init__(
        self,
        context: foxglove.Context,
        resolve: Callable[[str], str],
        now_ns: Callable[[], int],
        eager: Iterable[str],
        subscribe: Subscribe,
        unsubscribe: Callable[[Any], None],
    ) -> None:
        self._now_ns = now_ns
        self._subscribe = subscribe
        self._unsubscribe = unsubscribe
        self._channels: dict[str, foxglove.Channel] = {}
        self._names: dict[str, str] = {}  # relative topic -> the full name subscribed
        self._lazy: dict[str, tuple[type, int]] = {}
        self._subs: dict[str, Any] = {}
        eager = set(eager)
        for topic, cls, typename, depth in PASSTHROUGH:
            schema = foxglove.Schema(
                name=typename, encoding='ros2msg', data=ros2msg_schema(typename)
            )
            self._names[topic] = resolve(topic)
            self._channels[topic] = foxglove.Channel(
                self._names[topic], schema=schema, message_encoding='cdr', context=context
            )
            if topic not in eager:
                self._lazy[topic] = (cls, depth)

    def forward(self, topic: str, raw: bytes) -> None:
        """Send one serialized message of ``topic`` to the clients that subscribe it."""
        ch = self._channels[topic]
        if ch.has_sinks():
            ch.log(bytes(raw), log_time=self._now_ns())

    def sync(self) -> None:
        """Subscribe the lazy topics a client listens to; drop the others' subscriptions."""
        for topic, (cls, depth) in self._lazy.items():
            wanted = self._channels[topic].has_sinks()
            if wanted and topic not in self._subs:
                self._subs[topic] = self._subscribe(
                    self._names[topic], cls, depth, lambda raw, t=topic: self.forward(t, raw)
                )
            elif not wanted and topic in self._subs:
                self._unsubscribe(self._subs.pop(topic))
