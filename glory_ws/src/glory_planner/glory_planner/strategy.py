"""The strategy interface: what the planner asks of a strategy (no ROS).

`Planner` owns the goal, the estimate, the weights and the motor constraints; a strategy
turns them into one of the 81 statuses, and answers for itself every question whose answer
depends on the strategy (so that `Planner` never names one): which goals it drives
(`follows_routes`), the fastest a goal may ask for (`cruise_speed_cap`), how it brakes on a
stop (`brake`: a braking route to follow, or its own profile), whether its decision ends the
goal (`open_loop`), and what a camera loss does (`loss_brake`: brake on dead reckoning, or
hold). Both strategies implement it: the paper's open loop (`paper.PaperStrategy`, straight
goals only) and the closed loop (`closed_loop`, straight lines, waypoints, paths, moving
targets); `registry.py` maps the configured name to the class. A walk through one step:

    Planner.step -> Estimator.predict -> strategy.decide_step(StepContext) -> Decision
                 -> the no-reversal / travel check -> strategy.after_step(direction)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from .arena import Arena
from .estimator import Estimator
from .goals import Progress
from .outcomes import ProfilePhase
from .path import PathConfig, Route

if TYPE_CHECKING:  # brake.py uses the closed loop's bounds, which use this module
    from .brake import BrakeController
    from .config import PlannerConfig


class SpeedSchedule(Protocol):
    """A time law along the active route (a space-time reservation, arena_plan.schedule):
    the speed along the route to drive now, given where the ball is on it."""

    def along_speed(self, now: float, s: float) -> float:
        """m/s along the route at ``now`` (s, node clock) for the ball at arc length ``s``
        (m): the reservation's speed plus the correction toward its arc length, bounded."""


@dataclass
class StepContext:
    """What a strategy may use to decide one step (SI units, map frame)."""

    now: float  # s, node clock
    est: Estimator
    steps: np.ndarray  # (4,) commanded step counts
    previous: np.ndarray  # (4,) the status sent last step
    allowed: np.ndarray  # (81,) statuses allowed now (no reversal, inside the travel)
    progress: Progress  # where the ball is on the active route
    stopping: bool  # braking to a stop point (stop or cancel)
    arena: Arena
    speed_limit: float  # m/s, the goal's max_speed after clipping
    target_velocity: np.ndarray  # (2,) m/s of a moving goal (zero for a fixed goal)
    target_point: np.ndarray | None  # predicted position of a moving goal, m
    off_path_distance: float = 0.0  # m: the speed along the route falls to 0 this far off
    spacing: float = 0.005  # m, the route's sample spacing
    # several robots (arena_plan): the reservation's time law caps the speed along the route
    schedule: SpeedSchedule | None = None


@dataclass(frozen=True)
class Decision:
    """The status to send (index into MOTOR_MOVEMENT) and the motion it belongs to
    (ProfilePhase.DONE: the strategy considers the goal done, e.g. the paper's profile ended);
    v_ref: the reference speed, m/s."""

    index: int
    motion: ProfilePhase
    v_ref: float


class Strategy(Protocol):
    """One strategy of the planner (module docstring)."""

    name: str
    #: drives waypoints, paths and moving goals (else single straight goals only)
    follows_routes: bool
    #: open loop: the decision's motion is the phase and ends the goal (nothing is judged on
    #: the estimate), and after a stop the strategy holds
    open_loop: bool

    def cruise_speed_cap(self) -> float:
        """The fastest a goal may ask for, m/s (its max_speed is clipped to it)."""

    def loss_brake(self) -> BrakeController | None:
        """What a camera loss does: the controller that brakes the ball to rest on dead
        reckoning (`brake.brake_to_rest`), or None: hold the weights."""

    def begin(self, now: float, route: Route, est: Estimator, steps: np.ndarray) -> None:
        """A new goal: plan for ``route`` from the current estimate and weights."""

    def brake(self, now: float, est: Estimator, paths: PathConfig) -> Route | None:
        """Stop requested: the route to follow instead (the braking point ahead), or None
        when the strategy decelerates by itself from its current motion."""

    def decide_step(self, ctx: StepContext) -> Decision:
        """The status for this step."""

    def after_step(self, direction: np.ndarray) -> None:
        """The status actually sent (after the planner's final check)."""

    def reconfigure(self, cfg: PlannerConfig) -> None:
        """Take a changed configuration (only `Planner.NEXT_GOAL` settings differ) before the
        next goal begins; ``cfg`` is the planner's."""
