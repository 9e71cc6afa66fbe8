"""The stop sequence's ideal brake, a decision every few steps (pure numpy + glory_sim).

The ideal brake is the planner's own closed-loop brake (``ClosedLoopStrategy.decide``,
desired velocity 0, the COM a depth straight below the centre at the end) simulated from the
trigger state until the ball is at rest with the weights settled; the candidates of the stop
sequence are built from its weight trajectory (stop_runs.py). Simulated one status at a time
it cost about 150-250 ``decide`` and ``Model.step`` calls, a quarter of a refresh.

Here the same decision is taken every ``hold`` steps and the status it picks is held for
them (during a brake the steppers run at full rate toward a target millimetres away, so the
choice is the same for several steps; near the end the closed loop corrects at the next
decision); the model advances one glory_sim RKMK4 step (`dynamics.rkmk4`, plain floats, the
static level) per decision, its stages taking the mass properties of the weights' path at
the start, middle and end (a held status moves each weight at a constant rate). The rows
are per step, as before: the candidates do not see the difference but through the times.
"""

from __future__ import annotations

import math

from glory_common.rotations import quat_wxyz_to_matrix
from glory_sim.model import Model, dynamics
import numpy as np

from .closed_loop import ClosedLoopStrategy
from .motor import MOTOR_MOVEMENT, allowed_mask

STILL_SPEED = 0.002  # m/s: at rest (with the weights held) for the ideal's end
STILL_S = 0.1  # s at rest and held that end the ideal


class _View:
    """What ClosedLoopStrategy.decide reads (the estimator's attribute names), set from a
    model state; the bias, friction and floor disturbance are the estimate's."""

    def __init__(self, bias: np.ndarray, friction: float, disturbance: np.ndarray) -> None:
        self.bias = np.asarray(bias, dtype=float)
        self.friction = float(friction)
        self.disturbance = np.asarray(disturbance, dtype=float)
        self.velocity = np.zeros(2)
        self.R = np.eye(3)


def ideal_brake(
    start: Model,
    strategy: ClosedLoopStrategy,
    estimate: tuple[np.ndarray, float, np.ndarray],
    limits: tuple[int, int],
    max_steps: int,
    hold: int = 3,
) -> tuple[np.ndarray, np.ndarray]:
    """The weight steps (n + 1, 4), one row per step, of ``strategy``'s brake to rest from
    the model ``start`` (not changed) deciding every ``hold`` steps, until at rest with the
    weights held (or ``max_steps``); and the orientation at its end (3, 3), body -> map.
    ``estimate``: the (bias m, friction N m s/rad, floor disturbance m/s^2) the strategy
    decides with; ``limits``: the travel (lo, hi) in steps the weights stay inside."""
    p = start.params
    dt = start.dt
    lo, hi = limits
    h = hold * dt
    view = _View(*estimate)
    x = (*start.position, *start.quat, *start.omega_body)
    g = start.gravity_at(*start.position)
    R, cr, cs, step_len = p.shell_radius, p.rolling_resistance, p.spin_damping, p.step_length
    steps = np.array(start.steps, dtype=np.int64)
    prev = np.zeros(4, dtype=np.int64)
    rows = [steps.copy()]
    still = 0
    zero = np.zeros(2)
    while len(rows) <= max_steps:
        rot = quat_wxyz_to_matrix(x[2:6])
        w = rot @ np.asarray(x[6:9])
        view.velocity = np.array([R * w[1], -R * w[0]])
        view.R = rot
        # room for ``hold`` steps inside the travel
        allowed = allowed_mask(prev, steps, lo + hold - 1, hi - hold + 1)
        s = MOTOR_MOVEMENT[strategy.decide(view, zero, steps, allowed)].astype(np.int64)
        d0 = (steps * step_len).tolist()
        delta = (s * step_len).tolist()
        P0, Pm, P1 = (
            start.props([a + f * b for a, b in zip(d0, delta, strict=True)])
            for f in (0.5, 0.5 * hold + 0.5, hold + 0.5)
        )
        if not s.any():
            P0 = Pm = P1 = start.props(d0)
        x = dynamics.rkmk4(x, h, P0, Pm, P1, None, None, None, g, R, cr, cs)
        rows += [steps + (k + 1) * s for k in range(hold)]
        steps = steps + hold * s
        prev = s
        speed = math.hypot(view.velocity[0], view.velocity[1])
        still = still + hold if (not s.any() and speed < STILL_SPEED) else 0
        if still * dt >= STILL_S - 1e-9:
            break
    return np.array(rows[: max_steps + 1]), quat_wxyz_to_matrix(x[2:6])
