"""The camera-loss policy: what the planner does while no usable fix comes (no ROS).

When the fixes stop (silent, only low-confidence fixes, or the tracker reports LOST) the
planner is HOLDING (issue 13). While it drives a goal and the strategy has a dead-reckoning
brake (`Strategy.loss_brake`: the closed loop's), it brakes the ball to rest on the
estimator's prediction from the commands it sends (brake.py: from the track's velocity, not
the noisy velocity state), then keeps the COM over the contact point, lowered, for
``dead_reckoning_time``; after that, or without such a brake, the weights hold. When fixes
return the goal resumes (ACCELERATING; IDLE without one).
"""

from __future__ import annotations

import math

import numpy as np

from .brake import BrakeController, BrakePolicy, brake_to_rest
from .estimator import Estimator
from .inputs import PoseIntake
from .motor import HOLD, MOTOR_MOVEMENT, allowed_mask
from .outcomes import Phase
from .phases import PhaseMachine


class CameraLossPolicy:
    """One planner's camera-loss state and its per-step answer (module docstring)."""

    def __init__(
        self, brake: BrakePolicy, pose_timeout: float, dead_reckoning_time: float, rest: float
    ) -> None:
        self.brake = brake
        self.pose_timeout = pose_timeout  # s without a usable fix: the camera is lost
        self.dead_reckoning_time = dead_reckoning_time  # s of braking on the prediction
        self.rest_speed = rest  # m/s: below it the ball is at rest by dead reckoning
        self.holding = False  # HOLDING because of the camera (resumes when fixes return)
        self.paused = False  # the last step had no usable fix

    def step(
        self,
        now: float,
        inputs: PoseIntake,
        phases: PhaseMachine,
        est: Estimator,
        controller: BrakeController | None,
        driving: bool,
        motion: tuple[np.ndarray, np.ndarray, int, int],
    ) -> np.ndarray:
        """The status (int8[4]) for a step without a usable fix; ``driving``: a route is
        driven or braked (a planner without a goal, e.g. a respawned one, holds);
        ``motion``: (previous status, commanded steps, lower and upper step limit)."""
        entering = not self.holding
        if inputs.pose_ever or phases.phase not in (Phase.IDLE, Phase.REJECTED):
            phases.hold(f'{inputs.loss_reason()}: holding')
            self.holding = True
        self.paused = True
        silent_for = now - inputs.last_pose_time - self.pose_timeout
        if not (
            inputs.pose_ever
            and controller is not None
            and est.initialised
            and driving
            and silent_for <= self.dead_reckoning_time
        ):
            return HOLD.copy()
        if entering:
            # brake from the track's velocity, not the noisy velocity state
            v = est.track_velocity(inputs.last_pose_time, self.brake.track_window)
            if v is not None:
                est.set_velocity(v)
        moving = math.hypot(*est.velocity) > self.rest_speed
        phases.text = f'{inputs.loss_reason()}: ' + (
            'braking on dead reckoning'
            if moving
            else 'at rest by dead reckoning, weights rebalanced: holding'
        )
        previous, steps, lo, hi = motion
        allowed = allowed_mask(previous, steps, lo, hi)
        idx = brake_to_rest(controller, est, steps, allowed, self.brake)
        return MOTOR_MOVEMENT[idx].copy()

    def resume(self, phases: PhaseMachine, has_goal: bool) -> None:
        """A usable fix this step: after a loss the goal resumes (IDLE without one)."""
        if not self.paused:
            return
        self.paused = False
        if phases.phase == Phase.HOLDING and self.holding:
            phases.phase = Phase.ACCELERATING if has_goal and not phases.stopped else Phase.IDLE
            phases.text = 'poses back: resuming' if has_goal else 'no goal yet'
        self.holding = False
