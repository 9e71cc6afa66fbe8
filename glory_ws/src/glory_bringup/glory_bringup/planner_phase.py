"""The planner's phases as glory_bringup reads them: glory_msgs/PlannerStatus's constants, named.

The one phase table of this package (the demo's live lines, ``mission.py goal``'s verdicts,
the report's shading, the video's header): every value is the message's constant, so the
contract stays the ``.msg`` file's.
"""

from __future__ import annotations

import enum

from glory_msgs.msg import PlannerStatus


class PlannerPhase(enum.IntEnum):
    """``PlannerStatus.phase``, by the message's constants."""

    IDLE = PlannerStatus.IDLE
    ACCELERATING = PlannerStatus.ACCELERATING
    CRUISING = PlannerStatus.CRUISING
    DECELERATING = PlannerStatus.DECELERATING
    REACHED = PlannerStatus.REACHED
    HOLDING = PlannerStatus.HOLDING
    REJECTED = PlannerStatus.REJECTED


def phase_name(phase: int) -> str:
    """'CRUISING' for 2; the number as text for a value the message does not define."""
    try:
        return PlannerPhase(int(phase)).name
    except ValueError:
        return str(int(phase))
