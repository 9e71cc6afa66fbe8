"""What becomes of a goal in an arena, with the reason (events), and the roster check (pure).

`ArenaEvent` is one verdict (`ArenaVerdict`) of one robot's goal at a time with its text and,
for a rejection, the action error code; the member keeps them in order (its status text is
the newest). `resolve_robot` refuses a goal for a robot that is not in the arena, naming the
robots that are.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
import enum

from ..outcomes import GoalError


class ArenaVerdict(enum.Enum):
    """What became of a goal (events)."""

    PENDING = 'pending'
    PLANNED = 'planned'
    DELAYED = 'delayed'
    REJECTED = 'rejected'
    REACHED = 'reached'
    BRAKED = 'braked'
    REPLANNED = 'replanned'
    PEER_FAILED = 'peer failed'  # a peer is an obstacle: braking, then at rest
    CANCELED = 'canceled'  # the goal dropped (~/stop, an action's cancel): holding at rest


@dataclass(frozen=True)
class ArenaEvent:
    """A goal's verdict at ``t`` (s) with its reason; ``error``: the action error code of
    a rejection."""

    t: float
    robot: str
    verdict: ArenaVerdict
    text: str
    error: GoalError = GoalError.NONE


class EventLog:
    """A member's verdicts, the newest ``keep`` of them (a base station left running for days
    does not grow); ``total`` counts every one appended, so a reader keeps its place by it
    (``since``) whatever was dropped."""

    def __init__(self, keep: int = 256) -> None:
        self._kept: deque[ArenaEvent] = deque(maxlen=keep)
        self.total = 0

    def append(self, ev: ArenaEvent) -> None:
        self._kept.append(ev)
        self.total += 1

    def since(self, index: int) -> list[ArenaEvent]:
        """The events appended from the ``index``-th on (0 = the first ever) still kept."""
        first_kept = self.total - len(self._kept)  # the index of the oldest one kept
        return list(self._kept)[max(index - first_kept, 0) :]

    @property
    def last(self) -> ArenaEvent | None:
        return self._kept[-1] if self._kept else None

    def __iter__(self) -> Iterator[ArenaEvent]:
        return iter(tuple(self._kept))

    def __len__(self) -> int:
        """How many are kept (at most ``keep``; ``total``: how many ever)."""
        return len(self._kept)

    def __getitem__(self, k: int) -> ArenaEvent:
        return self._kept[k]


class UnknownRobotError(ValueError):
    """A goal for a robot that is not in the arena (the text says which exist)."""


def resolve_robot(name: str, roster: tuple[str, ...]) -> str:
    """``name`` if it is in ``roster``, else UnknownRobotError with the robots there are."""
    if name not in roster:
        raise UnknownRobotError(
            f'no robot {name!r} in this arena (robots: {", ".join(roster)}); send the goal '
            'to one of them'
        )
    return name
