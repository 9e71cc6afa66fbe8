"""The prediction of a stop sequence on glory_sim's model (no ROS): the trigger state and the
planner's ideal brake (stop_sequence.py, steps 1 and 2).

`StopPredictor` puts glory_sim's `Model` in the planner's estimated state (`model_at`: the
estimated rolling resistance, COM bias and floor disturbance as a constant gradient), lets
the planner live on for ``cruise_s`` steering to its reference velocity and then the
robot's watchdog roll ``lead_time`` with the weights frozen (`trigger_state`), in the
estimate's world and in the worlds of 1 -+ ``stop_friction_margin`` times its rolling
resistance (`worlds`); and simulates the planner's own closed-loop brake from there until at
rest (`ideal`, a decision every ``IDEAL_HOLD`` steps: the weight steps the candidates are
built from). `StopSequencer` (the
candidates and the search) derives from it.
"""

from __future__ import annotations

from dataclasses import replace
import math
from typing import TYPE_CHECKING

from glory_common.rotations import matrix_to_quat_wxyz
from glory_sim.model import Disturbances, Model, RobotParams, make_params
import numpy as np

from .closed_loop import ClosedLoopConfig, ClosedLoopStrategy
from .motor import MOTOR_MOVEMENT, allowed_mask
from .robot import RobotConstants
from .slices import Sliced, finish
from .stop_ideal import SLICE_DECISIONS, CompiledStepper, StateView, ideal_brake
from .stop_runs import MAX_STEPS
from .stop_state import StopState

if TYPE_CHECKING:  # stop_sequence.py holds the settings and derives from this module
    from .stop_sequence import StopSequenceConfig

# the rolling resistances the candidates are judged on, as 1 + margin x u (with the estimate):
# symmetric (the graph's estimate is right early in the mission, the in-process one 25 % high)
FRICTION_FACTORS = (-1.0, 1.0)
EQUILIBRIUM_STEP = 0.01  # m: rest positions moved by multiples of this (candidates)
FALLBACK_DEPTH = 2.0 / 3.0  # of stop_com_depth, when no candidate fits the travel
IDEAL_HOLD = 3  # steps each decision of the ideal brake is held (stop_ideal.ideal_brake)


class StopPredictor:
    """The prediction of a stop on glory_sim's model (module docstring)."""

    def __init__(
        self,
        config: StopSequenceConfig,
        params: RobotParams,
        robot: RobotConstants,
        step_rate: float,
        step_lo: int,
        step_hi: int,
        friction_nominal: float,
        closed_loop: ClosedLoopConfig | None = None,
    ) -> None:
        self.cfg, self.params, self.robot = config, params, robot
        self.step_rate = float(step_rate)
        self.dt = 1.0 / self.step_rate
        self.lo, self.hi = int(step_lo), int(step_hi)
        self.friction_nominal = float(friction_nominal)
        base = closed_loop or ClosedLoopConfig()
        # the ideal brakes: the COM stop_com_depth below the centre at the end, or, when no
        # candidate of that one fits the travel, FALLBACK_DEPTH of it
        self.strategies = [
            ClosedLoopStrategy(
                robot,
                replace(base, com_z_target=-f * config.stop_com_depth, cruise_com_depth=0.0),
                step_rate,
                friction_nominal,
            )
            for f in (1.0, FALLBACK_DEPTH)
        ]
        self.strategy = self.strategies[0]
        self.cruise = ClosedLoopStrategy(robot, base, step_rate, friction_nominal)

    # ------------------------------------------------------------------ model
    def model_at(self, st: StopState) -> Model:
        """glory_sim's Model in the estimated state (no-slip spin about z taken as 0)."""
        rb = self.robot
        c = min(max(st.friction, 0.3 * self.friction_nominal), 2.0 * self.friction_nominal)
        p = make_params({'rolling_resistance': c}, base=self.params)
        R = rb.R
        v = st.velocity
        return Model(
            p,
            position=(float(st.position[0]), float(st.position[1])),
            quat=matrix_to_quat_wxyz(st.R),
            omega=(-float(v[1]) / R, float(v[0]) / R, 0.0),
            steps=tuple(int(s) for s in st.steps),
            disturbances=Disturbances(
                com_offset=tuple(float(b) for b in st.bias), floor_slope=self._gradient(st)
            ),
            dt=self.dt,
        )

    def _gradient(self, st: StopState) -> tuple[float, float]:
        """The constant floor gradient (dh/dx, dh/dy) that gives the estimated floor
        disturbance d (m/s^2): a = g_h M R^2 / I_P for the tilted gravity's horizontal part
        g_h (capped below the model's 0.3 limit: an estimate, not a wall)."""
        rb = self.robot
        k = rb.inertia_contact / (rb.mass * rb.R * rb.R * rb.gravity)
        gx, gy = (-k * float(c) for c in np.asarray(st.disturbance, dtype=float))
        scale = min(1.0, 0.25 / max(math.hypot(gx, gy), 1e-12))
        return gx * scale, gy * scale

    def ideal(
        self, st: StopState, start: Model, strategy: ClosedLoopStrategy
    ) -> Sliced[tuple[np.ndarray, np.ndarray]]:
        """The weight steps (n + 1, 4) of the planner's own closed-loop brake (desired
        velocity 0, the final COM ``depth`` below the centre) simulated on the model from the
        trigger state, one row per step, until at rest with the weights settled; and the
        orientation at its end (3, 3), body -> map (`stop_ideal.ideal_brake`: a decision
        every ``IDEAL_HOLD`` steps; sliced)."""
        estimate = (np.asarray(st.bias), float(st.friction), np.asarray(st.disturbance))
        return (
            yield from ideal_brake(
                start, strategy, estimate, (self.lo, self.hi), MAX_STEPS, hold=IDEAL_HOLD
            )
        )

    def trigger_state(
        self, st: StopState, cruise_s: float | None = None, replay: list | None = None
    ) -> Sliced[tuple[Model, list]]:
        """The model at the trigger: ``cruise_s`` (default ``stop_cruise_time``) of the planner
        living on (its closed loop on the model, or the statuses ``replay``), then
        ``lead_time`` rolled with frozen weights; and the statuses of the cruise part.
        Sliced: it yields every ``SLICE_DECISIONS`` decisions of the closed loop."""
        m = self.model_at(st)
        extra = self.cfg.stop_cruise_time if cruise_s is None else cruise_s
        ball = CompiledStepper(m)
        sent: list = []
        if replay is not None:  # the same commands on another world
            for s in replay:
                ball.step(np.asarray(s, dtype=np.int64), jump=True)
            sent = replay
        elif extra > 0:  # the planner lives on for a while, steering to its reference
            view = StateView(st.bias, st.friction, st.disturbance)
            prev = np.asarray(st.previous, dtype=np.int8)
            v_keep = np.asarray(st.velocity if st.desired is None else st.desired, dtype=float)
            for k in range(int(round(extra * self.step_rate))):
                if k and k % SLICE_DECISIONS == 0:
                    yield
                view.look(ball.x[0], ball.R)
                allowed = allowed_mask(prev, ball.steps, self.lo, self.hi)
                s = MOTOR_MOVEMENT[self.cruise.decide(view, v_keep, ball.steps, allowed)]
                ball.step(s.astype(np.int64), jump=True)
                sent.append(tuple(int(d) for d in s))
                prev = s
        t = self.dt * len(sent)
        if self.cfg.stop_lead_time > 0:  # the weights frozen: one RK4 step is exact to a um
            ball.step(np.zeros(4, dtype=np.int64), jump=True, h=self.cfg.stop_lead_time)
            t += self.cfg.stop_lead_time
        m = ball.model(t)
        return m, sent

    def shift_steps(self, st: StopState, R_end: np.ndarray, com_z: float) -> np.ndarray:
        """Weight steps (4,) that move the rest position ``EQUILIBRIUM_STEP`` (m) further along
        the motion: the final COM shifted forward by that times depth / R in the map frame at
        the ideal's final orientation (the ball rests where its COM hangs straight below the
        centre: a COM h ahead rolls on by R h / depth). Least-norm, rounded."""
        v = np.asarray(st.velocity, dtype=float)
        u = np.array([v[0], v[1], 0.0]) / max(float(np.hypot(v[0], v[1])), 1e-9)
        h = EQUILIBRIUM_STEP * max(-com_z, 1e-3) / self.robot.R
        return np.linalg.pinv(self.robot.com_per_step) @ (R_end.T @ (h * u))

    def worlds(self, st: StopState, cruise_s: float | None = None) -> list[tuple[Model, float]]:
        """The trigger state on the estimated model and on the models with the rolling
        resistance scaled by each of ``FRICTION_FACTORS`` (``stop_friction_margin`` wide),
        with their (clamped) rolling resistance, N m s/rad: the estimate's first."""
        return finish(self.worlds_sliced(st, cruise_s))

    def worlds_sliced(
        self, st: StopState, cruise_s: float | None = None
    ) -> Sliced[list[tuple[Model, float]]]:
        """`worlds`, yielding between (and within) the trigger states."""
        model, sent = yield from self.trigger_state(st, cruise_s)
        out = [(model, model.params.rolling_resistance)]
        m = self.cfg.stop_friction_margin
        for f in (1.0 + m * u for u in FRICTION_FACTORS) if m > 0 else ():
            yield
            # the planner's commands of the estimate's world, replayed (cheaper than its
            # closed loop per world; its own would differ a few steps)
            st_f = replace(st, friction=f * st.friction)
            model, _ = yield from self.trigger_state(st_f, cruise_s, sent)
            out.append((model, model.params.rolling_resistance))
        return out
