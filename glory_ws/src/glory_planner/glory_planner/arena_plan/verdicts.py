"""What becomes of a goal in an arena, with the reason (events), and the roster check (pure).

`ArenaEvent` is one verdict (`ArenaVerdict`) of one robot's goal at a time with its text and,
for a rejection, the action error code; the member keeps them in order (its status text is
the newest). `resolve_robot` refuses a goal for a robot that is not in the arena, naming the
robots that are.
"""

from __future__ import annotations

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
