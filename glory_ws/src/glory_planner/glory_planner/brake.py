"""Brake to rest on the estimate alone: the camera-loss brake's policy (no ROS).

Without fixes the planner still knows the ball's state from its estimator (dead reckoning
from the commands it sends, with the learnt COM bias, rolling resistance and floor
disturbance). `brake_to_rest` is one step of the policy that brings it to rest there: the
closed loop's inner loop with desired velocity zero and the loss brake's own bounds, harder
than the nominal brake (an acceleration bound `decel`, a horizontal COM bound `com_max`)
and with the COM lowered below the centre (`com_z`), so that the ball at rest with its
weights frozen is a pendulum that returns to its rest point instead of rolling on an offset
it cannot see (with the COM at the centre a residual offset rolls the ball until the ball
has turned it under the centre, up to R pi / 2).

Reusable for simulating the brake elsewhere: it needs only a `BrakeController` (the closed
loop's inner loop), an `Estimator`, the commanded steps and the allowed statuses. What the
planner does with it when the fixes stop is `camera_loss.CameraLossPolicy`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Protocol

import numpy as np

from .closed_loop import ComBounds
from .estimator import Estimator
from .robot import RobotConstants


class BrakeController(Protocol):
    """What the brake to rest needs of a controller: the robot, the step rate and one
    decision of the closed loop's inner loop (`ClosedLoopStrategy.decide`)."""

    robot: RobotConstants
    step_rate: float

    def decide(
        self,
        est: Estimator,
        v_des: np.ndarray,
        steps: np.ndarray,
        allowed: np.ndarray,
        a_ff: np.ndarray | None = None,
        bounds: ComBounds | None = None,
        a_des: np.ndarray | None = None,
    ) -> int:
        """Index into MOTOR_MOVEMENT of the status to command now."""


@dataclass(frozen=True)
class BrakePolicy:
    """Bounds of the brake to rest (SI units)."""

    decel: float  # m/s^2, bound of the desired (braking) acceleration
    com_max: float  # m, bound of the desired horizontal COM offset
    com_z: float  # m, vertical COM target in the world (< 0: below the centre)
    weight_vertical: float = 1.0  # cost weight of the vertical COM error
    # the unwinding plans with this multiple of `brake_jerk` (the inradius slew: the worst
    # direction); with the COM lowered the rolling itself moves it back, and 2 x is what the
    # brake reaches in the in-process cases (bench/bench_faults.py; docs/planner.md)
    jerk_factor: float = 2.0
    # s of the estimated track the brake takes its start velocity from (Estimator.
    # track_velocity; the velocity state's fix-to-fix noise would end the brake still rolling)
    track_window: float = 0.5

    def bounds(self) -> ComBounds:
        return ComBounds(self.decel, self.com_max, self.com_z, self.weight_vertical)


def brake_jerk(robot: RobotConstants, step_rate: float) -> float:
    """Rate (m/s^3) at which the weights can change the ball's acceleration: G times the
    steppers' COM slew rho m_w step step_rate / M in any direction (robot.sustainable_speed)."""
    slew = robot.rho * robot.weight_mass * robot.step * step_rate / robot.mass  # m/s
    return robot.accel_gain() * slew


def braking_acceleration(velocity: np.ndarray, decel: float, jerk: float) -> np.ndarray:
    """Desired acceleration (m/s^2) of a brake to rest: against the velocity, of magnitude
    min(decel, sqrt(2 jerk |v|)), so that the COM offset that decelerates can be unwound at
    ``jerk`` (m/s^3) exactly as the speed reaches zero (no roll-back, no overshoot)."""
    v = np.asarray(velocity, dtype=float)
    speed = math.hypot(v[0], v[1])
    if speed < 1e-9:
        return np.zeros(2)
    return -min(decel, math.sqrt(2.0 * jerk * speed)) / speed * v


def brake_to_rest(
    strategy: BrakeController,
    est: Estimator,
    steps: np.ndarray,
    allowed: np.ndarray,
    policy: BrakePolicy,
) -> int:
    """Index into MOTOR_MOVEMENT of this step's status braking the estimated ball to rest
    within the policy's bounds (`braking_acceleration`); at rest it keeps the estimated COM
    over the contact point (horizontal offset balancing the learnt bias and floor)."""
    jerk = policy.jerk_factor * brake_jerk(strategy.robot, strategy.step_rate)
    a = braking_acceleration(est.velocity, policy.decel, jerk)
    return strategy.decide(est, np.zeros(2), steps, allowed, bounds=policy.bounds(), a_des=a)
