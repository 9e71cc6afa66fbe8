"""Goals a Foxglove client publishes: parsed, checked, passed on or refused (no rclpy).

A client may publish only ``/goal_pose`` as ``geometry_msgs/msg/PoseStamped`` in ``json`` or
``cdr``. :class:`ClientGoalGate` is that policy: it answers a client's channel advertisement,
turns each message on an allowed channel into a :class:`ClientGoal` (or refuses it with the
reason), fills what ``ros2 topic pub`` would (frame ``map``, the node's time for a zero stamp),
waits like ``ros2 topic pub --once`` for a subscriber, and passes it on. Its I/O is injected
(:class:`GoalGateIO`): the viewer node wires rclpy and the Foxglove server to it; tests call
it directly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
import json
import math
import threading
import time
from typing import Any

GOAL_SCHEMA = 'geometry_msgs/msg/PoseStamped'
GOAL_ENCODINGS = ('json', 'cdr')
GOAL_MATCH_TIMEOUT_S = 3.0  # wait this long for a subscriber of goal_pose, as ros2 topic pub
GOAL_FRAME = 'map'  # the frame of a goal that names none


class GoalRefusedError(ValueError):
    """A client's goal message that is not a usable PoseStamped (the text says why)."""


@dataclass(frozen=True)
class ClientGoal:
    """A PoseStamped from a client: frame, stamp [ns], position [m], orientation (x y z w)."""

    frame_id: str
    stamp_ns: int
    position: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


def _number(obj: dict, key: str, default: float) -> float:
    v = obj.get(key, default)
    if v is None or isinstance(v, bool) or not isinstance(v, (int, float)):
        raise GoalRefusedError(f'{key} = {v!r} is not a number')
    return float(v)


def goal_from_json(data: bytes) -> ClientGoal:
    """The ClientGoal of the JSON a Foxglove client publishes; GoalRefusedError if unusable."""
    try:
        obj = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GoalRefusedError(f'not JSON ({exc})') from None
    if not isinstance(obj, dict) or not isinstance(obj.get('pose'), dict):
        raise GoalRefusedError(f'no "pose" object (expected a {GOAL_SCHEMA})')
    try:
        header = obj.get('header') or {}
        stamp = header.get('stamp') or {}
        sec = int(stamp.get('sec', 0))
        nanosec = int(stamp.get('nanosec', stamp.get('nsec', 0)))
        if not (-(2**31) <= sec < 2**31 and 0 <= nanosec < 2**32):
            raise ValueError(f'stamp {sec} s {nanosec} ns does not fit builtin_interfaces/Time')
        pos = obj['pose'].get('position') or {}
        ori = obj['pose'].get('orientation') or {}
        return ClientGoal(
            frame_id=str(header.get('frame_id', '')),
            stamp_ns=sec * 1_000_000_000 + nanosec,
            position=tuple(_number(pos, k, 0.0) for k in 'xyz'),
            orientation_xyzw=tuple(_number(ori, k, 1.0 if k == 'w' else 0.0) for k in 'xyzw'),
        )
    except (TypeError, ValueError, AttributeError, OverflowError) as exc:
        raise GoalRefusedError(f'malformed PoseStamped ({exc})') from None


def goal_from_pose(msg: Any) -> ClientGoal:
    """The ClientGoal of a geometry_msgs/PoseStamped (any object with its fields)."""
    p, o, s = msg.pose.position, msg.pose.orientation, msg.header.stamp
    return ClientGoal(
        frame_id=str(msg.header.frame_id),
        stamp_ns=int(s.sec) * 1_000_000_000 + int(s.nanosec),
        position=(float(p.x), float(p.y), float(p.z)),
        orientation_xyzw=(float(o.x), float(o.y), float(o.z), float(o.w)),
    )


def to_pose_stamped(goal: ClientGoal) -> Any:
    """The geometry_msgs/PoseStamped that carries ``goal`` on the ROS side."""
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.frame_id = goal.frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(goal.stamp_ns, 1_000_000_000)
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = goal.position
    o.x, o.y, o.z, o.w = goal.orientation_xyzw
    return msg


def check_goal(goal: ClientGoal) -> None:
    """GoalRefusedError for a goal the viewer must not pass on (non-finite position)."""
    if not all(math.isfinite(v) for v in goal.position):
        x, y, z = goal.position
        raise GoalRefusedError(f'goal position ({x}, {y}, {z}) is not finite')


@dataclass(frozen=True)
class GoalGateIO:
    """What the gate does to the world (the viewer node's rclpy and Foxglove server).

    ``decode_cdr``: a CDR PoseStamped -> ClientGoal (may raise anything: bad CDR);
    ``subscribers``: subscriptions on the goal topic besides the viewer's own; ``publish``: send
    the goal; ``now_ns``: the node's clock [ns]; ``tell_clients(text, status_id)``: a warning
    status to the clients; ``info`` / ``warn``: the node's log (``warn_throttled`` for what a
    client may repeat many times a second).
    """

    decode_cdr: Callable[[bytes], ClientGoal]
    subscribers: Callable[[], int]
    publish: Callable[[ClientGoal], None]
    now_ns: Callable[[], int]
    tell_clients: Callable[[str, str], None]
    info: Callable[[str], None]
    warn: Callable[[str], None]
    warn_throttled: Callable[[str], None]
    monotonic: Callable[[], float] = time.monotonic
    sleep: Callable[[float], None] = time.sleep


class ClientGoalGate:
    """The client-publish policy of the live view: only goals on ``goal_topic`` get through.

    Called from the Foxglove server's threads; ``counts`` (goals_published, goals_refused,
    publish_refused) are read with :meth:`snapshot`.
    """

    def __init__(self, goal_topic: str, io: GoalGateIO) -> None:
        self.goal_topic = goal_topic
        self.io = io
        self._channels: dict[tuple[int, int], str] = {}  # (client, channel) -> encoding
        self._counts = dict.fromkeys(('goals_published', 'goals_refused', 'publish_refused'), 0)
        self._lock = threading.Lock()

    def _count(self, key: str) -> None:
        with self._lock:
            self._counts[key] += 1

    def snapshot(self) -> dict[str, int]:
        """The counts so far."""
        with self._lock:
            return dict(self._counts)

    def advertise(
        self, client_id: int, channel_id: int, topic: str, schema: str, encoding: str
    ) -> bool:
        """A client announced a channel: True when it may publish goals on it."""
        if topic != self.goal_topic or schema != GOAL_SCHEMA or encoding not in GOAL_ENCODINGS:
            self._count('publish_refused')
            text = (
                f'refused: client {client_id} may not publish {topic} ({schema}, {encoding}); '
                f'only {self.goal_topic} ({GOAL_SCHEMA}, json or cdr) and the planner stop '
                'service are allowed'
            )
            self.io.warn(text)
            self.io.tell_clients(text, f'refused-{(client_id, channel_id)}')
            return False
        self._channels[(client_id, channel_id)] = encoding
        self.io.info(f'client {client_id} may publish goals on {topic}')
        return True

    def unadvertise(self, client_id: int, channel_id: int) -> None:
        self._channels.pop((client_id, channel_id), None)

    def _refuse(self, client_id: int, reason: str) -> None:
        self._count('goals_refused')
        text = f'goal from client {client_id} refused: {reason}'
        self.io.warn(text)
        self.io.tell_clients(text, 'goal')

    def _decode(self, encoding: str, data: bytes) -> ClientGoal:
        if encoding == 'json':
            goal = goal_from_json(data)
        else:
            try:
                goal = self.io.decode_cdr(data)
            except Exception as exc:  # rclpy raises plain errors for bad CDR
                raise GoalRefusedError(f'bad CDR ({exc})') from None
        check_goal(goal)
        if not goal.frame_id:
            goal = replace(goal, frame_id=GOAL_FRAME)
        if goal.stamp_ns == 0:
            goal = replace(goal, stamp_ns=self.io.now_ns())
        return goal

    def _subscribed(self) -> bool:
        deadline = self.io.monotonic() + GOAL_MATCH_TIMEOUT_S
        while self.io.subscribers() < 1 and self.io.monotonic() < deadline:
            self.io.sleep(0.02)
        return self.io.subscribers() >= 1

    def message(self, client_id: int, channel_id: int, data: bytes) -> ClientGoal | None:
        """A client's message: the goal passed on, or None (refused, counted, said why)."""
        encoding = self._channels.get((client_id, channel_id))
        if encoding is None:
            self._count('publish_refused')
            self.io.warn_throttled(
                f'refused a message from client {client_id} on channel {channel_id}: not an '
                'allowed goal channel'
            )
            return None
        try:
            goal = self._decode(encoding, data)
        except GoalRefusedError as exc:
            self._refuse(client_id, str(exc))
            return None
        # Like `ros2 topic pub --once`: wait for a matched subscriber (the planner), then send.
        if not self._subscribed():
            self._refuse(
                client_id, f'nothing subscribes {self.goal_topic} (is the planner running?)'
            )
            return None
        self.io.publish(goal)
        self._count('goals_published')
        x, y, _ = goal.position
        self.io.info(f'goal from client {client_id}: ({x:.3f}, {y:.3f}) m in {goal.frame_id}')
        return goal
