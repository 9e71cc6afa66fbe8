"""The stop sequence's ideal brake, a decision every few steps (pure numpy + glory_sim).

The ideal brake is the planner's own closed-loop brake (``ClosedLoopStrategy.decide``,
desired velocity 0, the COM a depth straight below the centre at the end) simulated from the
trigger state until the ball is at rest with the weights settled; the candidates of the stop
sequence are built from its weight trajectory (stop_runs.py). Simulated one status at a time
it cost about 150-250 ``decide`` and ``Model.step`` calls, a quarter of a refresh.

Here the same decision is taken every ``hold`` steps and the status it picks is held for
them (during a brake the steppers run at full rate toward a target millimetres away, so the
choice is the same for several steps; near the end the closed loop corrects at the next
decision); the model advances one glory_sim RKMK4 step per decision (the static level;
compiled, `glory_sim.model.jit.rkmk4_batch` of one rollout: 2 us instead of 50), its stages
taking the mass properties of the weights' path at the start, middle and end (a held status
moves each weight at a constant rate; `stop_batch.props_basis`). The rows
are per step, as before: the candidates do not see the difference but through the times.
"""

from __future__ import annotations

import math

from glory_common.rotations import quat_wxyz_rotate, quat_wxyz_to_matrix
from glory_sim.model import Model, State, jit
import numpy as np

from .closed_loop import ClosedLoopStrategy
from .motor import MOTOR_MOVEMENT, allowed_mask
from .slices import Sliced
from .stop_batch import props_basis

STILL_SPEED = 0.002  # m/s: at rest (with the weights held) for the ideal's end
STILL_S = 0.1  # s at rest and held that end the ideal
SLICE_DECISIONS = 16  # closed-loop decisions (about 60 us each) per slice of a computation


class StateView:
    """What ClosedLoopStrategy.decide reads (the estimator's attribute names), set from an
    integrator state (`look`); the bias, friction and floor disturbance are the estimate's."""

    def __init__(self, bias: np.ndarray, friction: float, disturbance: np.ndarray) -> None:
        self.bias = np.asarray(bias, dtype=float)
        self.friction = float(friction)
        self.disturbance = np.asarray(disturbance, dtype=float)
        self.velocity = np.zeros(2)
        self.R = np.eye(3)

    def look(self, x: np.ndarray, radius: float) -> None:
        """The velocity (no slip, m/s) and orientation of the state ``x`` (9,) of a ball of
        ``radius`` m (dynamics' layout: position, quaternion, body angular velocity)."""
        self.R = quat_wxyz_to_matrix(x[2:6])
        w = self.R @ x[6:9]
        self.velocity = np.array([radius * w[1], -radius * w[0]])


class CompiledStepper:
    """One model's static-level steps on glory_sim's compiled integrator (`jit.rkmk4_batch`
    of one rollout, about 2 us a step), from the model ``start`` (not changed): ``x`` the
    state (1, 9), ``steps`` the weights. `step` advances with a status held for ``n`` steps
    (the RK4 stages at the weights' path's start, middle and end; n = 1 with ``jump``: the
    weights moved first, as `Model.step` at the static level); `model` writes it back."""

    def __init__(self, start: Model) -> None:
        p = start.params
        self.start = start
        self.x = np.array([[*start.position, *start.quat, *start.omega_body]])
        self.g = np.array([start.gravity_at(*start.position)])
        self.R, self.cs, self.step_len = p.shell_radius, p.spin_damping, p.step_length
        self.cr = np.array([p.rolling_resistance])
        self.basis = props_basis(start)
        self.steps = np.array(start.steps, dtype=np.int64)
        self.dt = start.dt

    def step(self, s: np.ndarray, n: int = 1, jump: bool = False, h: float | None = None) -> None:
        """Status ``s`` (4,) held for ``n`` steps (one RK4 step of n dt, or ``h`` s)."""
        stage = np.array([1.0, 1.0, 1.0]) * n if jump else np.array([0.5, 0.5 * n + 0.5, n + 0.5])
        d = self.step_len * (self.steps + stage[:, None] * s)  # the stages' weights (3, 4), m
        P0, A, B = self.basis
        P = P0 + (d @ A) + ((d * d) @ B)  # the stages' props (3, 10)
        hh = np.array([n * self.dt if h is None else h])
        self.x = jit.rkmk4_batch(
            self.x, hh, P[None, :, None, :], self.g, self.R, self.cr, self.cs
        )[1]
        self.steps = self.steps + n * s

    def model(self, t: float) -> Model:
        """A clone of ``start`` in this state at time ``t`` (s)."""
        m = self.start.clone()
        x = self.x[0]
        q = tuple(float(v) for v in x[2:6])
        m.set_state(
            State(
                t=float(t),
                position=(float(x[0]), float(x[1])),
                quat=q,  # type: ignore[arg-type]
                omega=quat_wxyz_rotate(q, tuple(float(v) for v in x[6:9])),
                steps=tuple(int(v) for v in self.steps),  # type: ignore[arg-type]
            )
        )
        return m


def ideal_brake(
    start: Model,
    strategy: ClosedLoopStrategy,
    estimate: tuple[np.ndarray, float, np.ndarray],
    limits: tuple[int, int],
    max_steps: int,
    hold: int = 3,
) -> Sliced[tuple[np.ndarray, np.ndarray]]:
    """The weight steps (n + 1, 4), one row per step, of ``strategy``'s brake to rest from
    the model ``start`` (not changed) deciding every ``hold`` steps, until at rest with the
    weights held (or ``max_steps``); and the orientation at its end (3, 3), body -> map.
    ``estimate``: the (bias m, friction N m s/rad, floor disturbance m/s^2) the strategy
    decides with; ``limits``: the travel (lo, hi) in steps the weights stay inside. Sliced
    (slices.py): it yields every ``SLICE_DECISIONS`` decisions (about 1 ms)."""
    dt = start.dt
    lo, hi = limits
    view = StateView(*estimate)
    ball = CompiledStepper(start)
    prev = np.zeros(4, dtype=np.int64)
    rows = [ball.steps.copy()]
    still = 0
    zero = np.zeros(2)
    n = 0
    while len(rows) <= max_steps:
        n += 1
        if n % SLICE_DECISIONS == 0:
            yield
        view.look(ball.x[0], ball.R)
        # room for ``hold`` steps inside the travel
        allowed = allowed_mask(prev, ball.steps, lo + hold - 1, hi - hold + 1)
        s = MOTOR_MOVEMENT[strategy.decide(view, zero, ball.steps, allowed)].astype(np.int64)
        rows += [ball.steps + (k + 1) * s for k in range(hold)]
        ball.step(s, hold)
        prev = s
        speed = math.hypot(view.velocity[0], view.velocity[1])
        still = still + hold if (not s.any() and speed < STILL_SPEED) else 0
        if still * dt >= STILL_S - 1e-9:
            break
    return np.array(rows[: max_steps + 1]), quat_wxyz_to_matrix(ball.x[0, 2:6])
