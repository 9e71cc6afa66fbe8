"""Goals a Foxglove client publishes in an arena: one per robot, on its own topic (no rclpy).

In an arena (issue 26 phase B) a client may publish ``/robotK/goal_pose`` for each robot K of
``arena_robots``; :class:`ArenaGoalGate` routes each channel to that robot's
:class:`~.client_goal.ClientGoalGate` (the one-robot checks: schema and encoding, JSON or CDR,
finite, frame and stamp filled, waits for that robot's planner, the same refusals and
counters), which republishes on ``/robotK/goal_pose``. A channel on any other topic (a robot
that is not in the arena, ``/goal_pose``, which names no robot) is refused at its
advertisement with one line naming the arena's goal topics, counted (``publish_refused``) and
never forwarded. Same interface as ClientGoalGate (the viewer node wires either).
"""

from __future__ import annotations

from collections.abc import Mapping
import threading

from glory_common.arena_names import robot_topic

from .client_goal import GOAL_SCHEMA, ClientGoalGate, GoalGateIO

COUNTS = ('goals_published', 'goals_refused', 'publish_refused')


def goal_topic(robot: str) -> str:
    """A robot's goal topic: ``/robot2/goal_pose``."""
    return robot_topic(robot, 'goal_pose')


class ArenaGoalGate:
    """The client-publish policy of an arena's view: goals only on ``/robotK/goal_pose``.

    ``gates``: each robot's ClientGoalGate by robot name (its ``goal_topic`` that robot's);
    ``io``: where refusals are said (its ``warn``, ``warn_throttled`` and ``tell_clients``).
    Called from the Foxglove server's threads.
    """

    def __init__(self, gates: Mapping[str, ClientGoalGate], io: GoalGateIO) -> None:
        self.robots = tuple(gates)
        self._by_topic = {g.goal_topic: g for g in gates.values()}
        self.io = io
        self._routes: dict[tuple[int, int], ClientGoalGate] = {}
        self._refused = 0
        self._lock = threading.Lock()

    def _count_refused(self) -> None:
        with self._lock:
            self._refused += 1

    def snapshot(self) -> dict[str, int]:
        """The counts so far, every robot's summed (as one ClientGoalGate's)."""
        total = dict.fromkeys(COUNTS, 0)
        for gate in self._by_topic.values():
            for key, n in gate.snapshot().items():
                total[key] += n
        with self._lock:
            total['publish_refused'] += self._refused
        return total

    def advertise(
        self, client_id: int, channel_id: int, topic: str, schema: str, encoding: str
    ) -> bool:
        """A client announced a channel: True when it may publish a robot's goals on it."""
        gate = self._by_topic.get(topic)
        if gate is None:
            self._count_refused()
            why = 'names no robot in an arena' if topic == '/goal_pose' else 'is no robot of it'
            text = (
                f'refused: client {client_id} may not publish {topic} ({schema}, {encoding}): '
                f'{topic} {why}; the arena is {", ".join(self.robots)}: publish a goal on '
                f'{" or ".join(self._by_topic)} ({GOAL_SCHEMA}, json or cdr)'
            )
            self.io.warn(text)
            self.io.tell_clients(text, f'refused-{(client_id, channel_id)}')
            return False
        if not gate.advertise(client_id, channel_id, topic, schema, encoding):
            return False
        with self._lock:
            self._routes[(client_id, channel_id)] = gate
        return True

    def unadvertise(self, client_id: int, channel_id: int) -> None:
        with self._lock:
            gate = self._routes.pop((client_id, channel_id), None)
        if gate is not None:
            gate.unadvertise(client_id, channel_id)

    def message(self, client_id: int, channel_id: int, data: bytes):
        """A client's message: the goal passed on to its robot, or None (refused, counted)."""
        with self._lock:
            gate = self._routes.get((client_id, channel_id))
        if gate is None:
            self._count_refused()
            self.io.warn_throttled(
                f'refused a message from client {client_id} on channel {channel_id}: not an '
                "allowed goal channel (a robot's /robotK/goal_pose)"
            )
            return None
        return gate.message(client_id, channel_id, data)
