"""One publisher per input: a topic taken from one publisher, the others refused (no rclpy).

Issue 24 Sec. 4: a second graph on the same domain, or a stray ``ros2 topic pub``, joined the
first graph's topics and moved its ball. The robot obeys one commander: the simulator and the
radio bridge take ``/glory/motor_cmd`` from one publisher, the planner fuses the poses of one
tracker. rclpy (Jazzy) does not say which publisher sent a message, so
:class:`SinglePublisherGate` judges each message by the topic's publishers in the graph and by
the message's DDS publication sequence number (each writer numbers its samples 1, 2, 3, ...):

- the source is the publisher named ``wanted`` (a node name, fully qualified or relative to
  the subscriber's namespace), or, with ``wanted`` empty, the first publisher matched while it
  was the only one;
- a message is taken only while the source is the topic's only publisher and its sequence
  number follows the last one taken (a smaller one comes from another writer that the graph
  does not list yet);
- any other publisher refuses every message (they cannot be told apart: the robot holds, which
  is safe) and is reported by name; when the source leaves the graph it is released, and the
  next source is chosen by the same rule (a respawned planner commands again).

Publishers are :class:`Publisher` values (the node's fully qualified name and the endpoint's
GID); the rclpy side that lists them is ``glory_common.graph.publishers_of``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Publisher:
    """A publisher of a topic: its node's fully qualified name and its endpoint GID (hex)."""

    node: str
    gid: str


@dataclass(frozen=True)
class GateVerdict:
    """What became of one message: taken or refused, and why (``reason``: '' when taken)."""

    taken: bool
    source: str  # the source's node name ('' while there is none)
    others: tuple[str, ...]  # the other publishers' node names
    reason: str = ''


def qualify(name: str, namespace: str) -> str:
    """A node name as fully qualified: 'glory_planner' in '/robot1' -> '/robot1/glory_planner'."""
    if not name or name.startswith('/'):
        return name
    ns = namespace.rstrip('/')
    return f'{ns}/{name}'


class SinglePublisherGate:
    """Takes ``topic`` from one publisher (module docstring).

    ``wanted``: the source's fully qualified node name ('' = the first one matched alone).
    Counters: ``taken``, ``refused``; ``last_refusal`` the reason of the newest refusal.
    """

    def __init__(self, topic: str, wanted: str = '') -> None:
        self.topic = topic
        self.wanted = wanted
        self.source: Publisher | None = None
        self.last_sequence = 0
        self.taken = 0
        self.refused = 0
        self.last_refusal = ''

    def offer(self, publishers: Sequence[Publisher], sequence: int) -> GateVerdict:
        """Judge one message: ``publishers`` of the topic now, the message's publication
        sequence number (0 = unknown: not checked)."""
        if self.source is not None and self.source not in publishers:
            self.source = None  # it left the graph: the next source by the same rule
            self.last_sequence = 0
        if self.source is None:
            self.source = self._choose(publishers)
        source = self.source
        if source is None:
            return self._refuse('', _names(publishers), self._no_source(publishers))
        others = tuple(sorted({p.node for p in publishers if p != source}))
        if others:
            return self._refuse(
                source.node,
                others,
                f'{", ".join(others)} also publish{"es" if len(others) == 1 else ""} on '
                f'{self.topic} (the source is {source.node}): every message refused',
            )
        if sequence and sequence <= self.last_sequence:
            return self._refuse(
                source.node,
                (),
                f"a message on {self.topic} out of {source.node}'s sequence ({sequence} after "
                f'{self.last_sequence}): another publisher, not in the graph yet; refused',
            )
        if sequence:
            self.last_sequence = sequence
        self.taken += 1
        return GateVerdict(True, source.node, ())

    def _choose(self, publishers: Sequence[Publisher]) -> Publisher | None:
        if self.wanted:
            named = [p for p in publishers if p.node == self.wanted]
            return named[0] if len(named) == 1 else None
        return publishers[0] if len(publishers) == 1 else None

    def _no_source(self, publishers: Sequence[Publisher]) -> str:
        names = _names(publishers)
        if self.wanted:
            if sum(1 for p in publishers if p.node == self.wanted) > 1:
                return (
                    f'two publishers of node {self.wanted} on {self.topic} (two graphs on one '
                    'domain?): every message refused'
                )
            found = ', '.join(names) or 'none in the graph yet'
            return f'{self.topic} taken only from {self.wanted}; publishers: {found}: refused'
        if not publishers:
            return f'a message on {self.topic} from a publisher not in the graph yet: refused'
        return (
            f'{len(publishers)} publishers on {self.topic} ({", ".join(names)}) and none '
            'chosen yet: every message refused until one is left'
        )

    def _refuse(self, source: str, others: tuple[str, ...], reason: str) -> GateVerdict:
        self.refused += 1
        self.last_refusal = reason
        return GateVerdict(False, source, others, reason)


def _names(publishers: Sequence[Publisher]) -> tuple[str, ...]:
    return tuple(sorted({p.node for p in publishers}))
