"""The planner's phase machine: the phase, its text and the goal's end (no ROS).

`PhaseMachine` is the one place the phase (`outcomes.Phase`, = PlannerStatus) and its text
change: a goal accepted or refused (goal_intake.py), a stop, the motor commands lost and
delivered again (the node's output monitor), a camera loss and its end (camera_loss.py),
and after each decision of the strategy, where the ball is (`after_decision`: intermediate
stops made, REACHED inside the tolerance below the reached speed, the end of a stop).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from .estimator import Estimator
from .goals import Progress
from .outcomes import Phase, ProfilePhase
from .strategy import Decision

_PROFILE_PHASE = {
    ProfilePhase.ACCELERATE: Phase.ACCELERATING,
    ProfilePhase.CRUISE: Phase.CRUISING,
    ProfilePhase.DECELERATE: Phase.DECELERATING,
    ProfilePhase.DONE: Phase.REACHED,
}


@dataclass
class PhaseMachine:
    """Phase, text and the goal's end state of one planner (module docstring).

    stopping: braking to a stop point (stop or cancel); stopped: that stop ended (HOLDING);
    reached_time: s (node clock) the goal was first REACHED, None before; held: the phase
    before the motor commands were lost (restored when they are delivered again)."""

    phase: Phase = Phase.IDLE
    text: str = 'no goal yet'
    stopping: bool = False
    stopped: bool = False
    reached_time: float | None = None
    held: Phase | None = None

    def accept(self, text: str) -> None:
        """A new goal is driven to."""
        self.stopping = False
        self.stopped = False
        self.reached_time = None
        self.phase = Phase.ACCELERATING
        self.text = text

    def refuse(self, reason: str, running: bool) -> None:
        """A goal refused: the planner's state only when nothing runs (a running goal keeps
        its phase and text; the caller reports the refusal once)."""
        if not running:
            self.phase = Phase.REJECTED
            self.text = f'goal rejected: {reason}'

    def stop_at_rest(self) -> None:
        """Stop requested with nothing to brake: hold."""
        self.phase = Phase.HOLDING
        self.text = 'stop requested: holding'
        self.stopped = True

    def stop_braking(self) -> None:
        """Stop requested while driving: decelerate, then hold (`after_decision`)."""
        self.stopping = True
        self.phase = Phase.DECELERATING
        self.text = 'stop requested: decelerating'

    def hold(self, text: str) -> None:
        """HOLDING with the reason (a camera loss)."""
        self.phase = Phase.HOLDING
        self.text = text

    def output_lost(self, reason: str) -> None:
        """The motor commands go nowhere: HOLDING with the reason, the phase kept for later."""
        if self.phase != Phase.HOLDING or self.text != reason:
            self.held = self.phase
        self.phase = Phase.HOLDING
        self.text = reason

    def output_back(self) -> None:
        """The commands reach the robot again: the phase from before the loss."""
        if self.held is not None:
            self.phase, self.held = self.held, None
            self.text = 'motor commands delivered again: resuming'

    def after_decision(
        self,
        now: float,
        d: Decision,
        *,
        open_loop: bool,
        progress: Progress,
        est: Estimator,
        goal: np.ndarray,
        reached_speed: float,
        moving: bool,
    ) -> None:
        """Phase and stops from the decision and where the ball is (``open_loop``: the
        decision's motion is the phase; ``moving``: a moving goal, never REACHED)."""
        if d.motion is ProfilePhase.DONE or open_loop:
            done = d.motion is ProfilePhase.DONE
            if self.stopping:
                self.phase = Phase.HOLDING if done else Phase.DECELERATING
                if done:
                    self.stopped = True
                    self.text = 'stopped'
            else:
                self.phase = _PROFILE_PHASE[d.motion]
                if done:
                    self.text = 'profile complete (open loop): at the goal by the model'
            return
        pr = progress
        p = est.position
        speed = math.hypot(*est.velocity)
        tol = pr.tolerance
        stops = pr.route.stops
        # an intermediate stop made: go on to the next
        if pr.stop_index < len(stops) - 1:
            stop_xy = pr.route.xy[pr.route.index_at(stops[pr.stop_index])]
            if math.hypot(*(stop_xy - p)) <= tol and speed <= reached_speed:
                pr.stop_made()
        at_end = pr.stop_index >= len(stops) - 1 and pr.s >= pr.route.length - max(3.0 * tol, 0.05)
        dist = math.hypot(goal[0] - p[0], goal[1] - p[1])
        if not moving and at_end and dist <= tol and speed <= reached_speed:
            if self.stopping:
                self.phase = Phase.HOLDING
                self.text = 'stopped: holding position'
                self.stopped = True
            else:
                if self.phase != Phase.REACHED:
                    self.reached_time = now
                self.phase = Phase.REACHED
                self.text = 'goal reached: holding position'
        elif self.phase == Phase.REACHED and dist <= 3.0 * tol:
            pass
        elif not self.stopped:
            self.phase = _PROFILE_PHASE[d.motion]
