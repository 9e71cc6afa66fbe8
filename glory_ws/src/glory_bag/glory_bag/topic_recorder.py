"""The ROS side of recording: raw subscriptions that feed a :class:`glory_bag.writer.BagRecorder`.

Configured topics are subscribed at once with the contract's QoS (so a goal sent right after
the recorder starts is kept); every 0.5 s the graph is looked at and each subscription adapts
to what its publishers offer (:func:`glory_bag.qos.adapted`), like ``ros2 bag record``.
Messages arrive serialized (``raw=True``) and are stored as received, with the receive time.
"""

from __future__ import annotations

import time
from typing import Any

from glory_common.session import MessageTypeError, message_class

from . import qos as qos_mod
from .typestore import register_type
from .writer import BagRecorder

DISCOVERY_PERIOD_S = 0.5


class TopicRecorder:
    """Raw subscriptions to the mission topics (or all, ``record_all``) feeding a BagRecorder."""

    def __init__(
        self,
        node: Any,
        recorder: BagRecorder,
        topics: dict[str, tuple[str, str]],
        record_all: bool,
    ) -> None:
        self.node = node
        self.recorder = recorder
        self.wanted = topics  # topic -> (type or '', qos name or '')
        self.record_all = record_all
        self.subs: dict[str, tuple[Any, str, Any]] = {}  # topic -> (sub, type, qos)
        self.skipped: set[str] = set()
        self.received = 0  # messages taken from DDS so far
        for topic, (msgtype, qos_name) in topics.items():
            if msgtype:
                self._subscribe(topic, msgtype, qos_mod.named(qos_name or 'reliable'))
        self.discover()
        node.create_timer(DISCOVERY_PERIOD_S, self.discover)

    def _skip(self, topic: str, why: str) -> None:
        if topic not in self.skipped:
            self.node.get_logger().warning(f'{topic}: {why}; skipped')
            self.skipped.add(topic)

    def _subscribe(self, topic: str, msgtype: str, qos: Any) -> None:
        try:
            cls = message_class(msgtype)
        except MessageTypeError:
            self._skip(topic, f'type {msgtype} not installed')
            return
        if not register_type(self.recorder.store, msgtype):
            self._skip(topic, f'type {msgtype} unknown to rosbags')
            return
        old = self.subs.pop(topic, None)
        if old is not None:
            self.node.destroy_subscription(old[0])

        def callback(data: bytes, topic: str = topic, msgtype: str = msgtype) -> None:
            self._on_message(topic, msgtype, data)

        sub = self.node.create_subscription(cls, topic, callback, qos, raw=True)
        self.subs[topic] = (sub, msgtype, qos)
        self.node.get_logger().info(
            f'{"re" if old is not None else ""}subscribed to {topic} [{msgtype}, '
            f'{qos_mod.describe(qos)}]'
        )

    def _on_message(self, topic: str, msgtype: str, data: bytes) -> None:
        stamp = time.time_ns()
        self.received += 1
        if topic not in self.recorder.topics:
            self.node.get_logger().info(f'first message on {topic}: recording it')
            offered = [
                qos_mod.to_rosbags(info.qos_profile)
                for info in self.node.get_publishers_info_by_topic(topic)
            ]
            self.recorder.add_topic(topic, msgtype, offered)
        self.recorder.write(topic, stamp, data)

    def discover(self) -> None:
        """Subscribe to topics that appeared; adapt QoS to what the publishers offer."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic not in self.wanted and not self.record_all:
                continue
            if topic in self.skipped:
                continue
            offered = [i.qos_profile for i in self.node.get_publishers_info_by_topic(topic)]
            if not offered:
                continue
            msgtype = self.wanted.get(topic, ('', ''))[0] or types[0]
            if msgtype not in types:
                msgtype = types[0]
            current = self.subs.get(topic)
            if current is not None and current[1] == msgtype:
                latched = all(qos_mod.is_latched(p) for p in offered)
                upgrade = (
                    latched
                    and not qos_mod.is_latched(current[2])
                    and topic not in self.recorder.topics
                )
                if qos_mod.compatible(current[2], offered) and not upgrade:
                    continue
            self._subscribe(topic, msgtype, qos_mod.adapted(offered))
