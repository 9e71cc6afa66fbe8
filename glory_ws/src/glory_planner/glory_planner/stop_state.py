"""The stop-state snapshot: what a stop sequence is computed from (no ROS).

`StopState` is a frozen copy of the planner's estimate, weights and last status;
`snapshot` takes it (or None: nothing to stop). The stop sequencer (stop_sequence.py) turns
it into the sequence the robot runs on its own; the schedule (stop_schedule.py) decides
when.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from .estimator import Estimator


@dataclass(frozen=True)
class StopState:
    """What the planner knows now (map frame, SI): the estimate, the weight steps and the last
    status it commanded."""

    position: np.ndarray  # (2,) m
    velocity: np.ndarray  # (2,) m/s
    R: np.ndarray  # (3, 3) body -> map
    bias: np.ndarray  # (3,) body-frame COM bias, m
    friction: float  # rolling resistance, N m s/rad
    disturbance: np.ndarray  # (2,) floor acceleration, m/s^2
    steps: np.ndarray  # (4,) weight steps
    previous: np.ndarray  # (4,) last commanded status
    # (2,) m/s: the velocity the planner steers toward (its reference speed along the
    # motion: while it accelerates, the cruise); None: keep the velocity
    desired: np.ndarray | None = None

    def finite(self) -> bool:
        """Every number finite (a NaN anywhere: no sequence is computed from it)."""
        arrays = (
            self.position,
            self.velocity,
            self.R,
            self.bias,
            self.disturbance,
            self.steps,
            self.previous,
            np.zeros(2) if self.desired is None else self.desired,
        )
        ok = all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays)
        return bool(ok and math.isfinite(self.friction) and self.friction > 0.0)


def snapshot(
    est: Estimator,
    steps: np.ndarray,
    previous: np.ndarray,
    running: bool,
    v_ref: float,
    rest_speed: float,
) -> StopState | None:
    """A copy of the estimate for the stop sequence, or None when there is nothing to stop:
    no estimate yet, or at rest (below ``rest_speed`` m/s) and not ``running`` a goal (the
    robot's plain hold is then right). ``v_ref``: the strategy's reference speed (m/s) at
    the last step. A non-finite state is returned as is: the sequencer refuses it
    (`StopState.finite`)."""
    if not est.initialised:
        return None
    v = est.velocity
    if not running and math.hypot(v[0], v[1]) <= rest_speed:
        return None
    # the planner would go on toward its reference speed (accelerating to the cruise, or
    # braking for the goal), along the motion
    speed = math.hypot(v[0], v[1])
    desired = v.copy()
    if running and speed > 0.05 and math.isfinite(v_ref):
        desired = v * (v_ref / speed)
    return StopState(
        position=est.position.copy(),
        velocity=v.copy(),
        R=est.R.copy(),
        bias=est.bias.copy(),
        friction=est.friction,
        disturbance=est.disturbance.copy(),
        steps=steps.copy(),
        previous=previous.copy(),
        desired=desired,
    )
