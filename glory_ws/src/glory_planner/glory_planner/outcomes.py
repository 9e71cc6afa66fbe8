"""The planner's phases and outcomes as enums (one home; the message constants agree, tested).

`Phase` is glory_msgs/PlannerStatus.phase; `ProfilePhase` the part of the paper's omega
profile (Fig. 5) a time falls in; `GoalError` the error code of a refused or ended goal, the
same numbers as the `error_code` constants of the glory_msgs navigation actions.
"""

from __future__ import annotations

import enum


class Phase(enum.IntEnum):
    """Planner phase, equal to the glory_msgs/PlannerStatus constants."""

    IDLE = 0
    ACCELERATING = 1
    CRUISING = 2
    DECELERATING = 3
    REACHED = 4
    HOLDING = 5
    REJECTED = 6


class ProfilePhase(enum.Enum):
    """Where a time falls in the paper's omega profile (Fig. 5)."""

    ACCELERATE = 'accelerate'
    CRUISE = 'cruise'
    DECELERATE = 'decelerate'
    DONE = 'done'


class GoalError(enum.IntEnum):
    """Why a goal was refused or did not end at its target (the actions' error_code)."""

    NONE = 0
    UNKNOWN_FRAME = 1
    NOT_FINITE = 2
    OUTSIDE_ARENA = 3
    EMPTY = 4
    TOO_MANY_POINTS = 5
    DEGENERATE_PATH = 6
    INVALID_SPEED = 7
    INVALID_TOLERANCE = 8
    UNSUPPORTED = 9
    PREEMPTED = 10
    CANCELED = 11
    STOPPED = 12
    # several robots (arena_plan): the goal is another robot's reserved goal; no route
    # without contact was found within the delay allowed
    GOAL_TAKEN = 13
    NO_CONTACT_FREE_ROUTE = 14
