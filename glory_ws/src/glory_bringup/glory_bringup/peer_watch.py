"""Which nodes of the other host are on the graph (issue 24 Sec. 3: a base station of two hosts).

A host's profile runs its own nodes; the other host's are expected. :class:`PeerWatch` takes
the node names seen on the graph every period and says, by name, which expected node is
missing (not seen within ``grace`` of the start), which joined, and which left (not seen for
``grace`` after it was there). Events are frozen dataclasses; the node
(glory_bringup.peer_watch_node) logs them. No rclpy.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
import enum


class PeerChange(enum.Enum):
    """What happened to an expected node of the other host."""

    MISSING = 'missing'  # not seen since the start, for ``grace``
    JOINED = 'joined'
    LEFT = 'left'  # was there, not seen for ``grace``


@dataclass(frozen=True)
class PeerEvent:
    change: PeerChange
    nodes: tuple[str, ...]
    host: str
    silent_for: float  # s since the node was last seen (or since the start)

    def text(self) -> str:
        names = ', '.join(self.nodes)
        if self.change is PeerChange.JOINED:
            return f'{self.host} host: {names} on the graph'
        if self.change is PeerChange.LEFT:
            return (
                f'{self.host} host: {names} left the graph (not seen for {self.silent_for:.1f} s)'
            )
        return (
            f'expected on the {self.host} host and not on the graph for '
            f'{self.silent_for:.1f} s: {names}'
        )


class PeerWatch:
    """Expected node names in, events out (see the module doc); times in s."""

    def __init__(
        self, expected: Sequence[str], host: str, grace: float, remind: float, start: float
    ) -> None:
        self.expected = tuple(expected)
        self.host = host
        self.grace = grace
        self.remind = remind
        self.start = start
        self._last_seen: dict[str, float] = {}
        self._present: set[str] = set()
        self._told_missing = -float('inf')

    @property
    def missing(self) -> tuple[str, ...]:
        """Expected nodes not on the graph now."""
        return tuple(n for n in self.expected if n not in self._present)

    def update(self, seen: Iterable[str], now: float) -> list[PeerEvent]:
        """The node names on the graph at ``now``; the events this look gives."""
        names = set(seen)
        events = []
        joined = [n for n in self.expected if n in names and n not in self._present]
        for n in self.expected:
            if n in names:
                self._last_seen[n] = now
        if joined:
            self._present.update(joined)
            events.append(PeerEvent(PeerChange.JOINED, tuple(joined), self.host, 0.0))
        left = [
            n
            for n in self.expected
            if n in self._present and n not in names and now - self._last_seen[n] >= self.grace
        ]
        if left:
            self._present.difference_update(left)
            silent = min(now - self._last_seen[n] for n in left)
            events.append(PeerEvent(PeerChange.LEFT, tuple(left), self.host, silent))
        never = [n for n in self.expected if n not in self._last_seen]
        if never and now - self.start >= self.grace and now - self._told_missing >= self.remind:
            self._told_missing = now
            events.append(PeerEvent(PeerChange.MISSING, tuple(never), self.host, now - self.start))
        return events
