"""`Model`: the stateful simulator of one Glory robot (steppers + rolling dynamics).

Typical use (simulator node, planner prediction)::

    m = Model(load_params(), level='static', quat=preset_quaternion('paper_6_1'),
              weight_positions=(0.16, 0.21, 0.14, 0.08), seed=1)
    r = m.apply_command((1, 0, -1, 0))   # CommandResult(applied=True, reason='', ...)
    s = m.step()                          # advance dt (0.01 s): executes the command
    twin = m.clone()                      # cheap independent copy to predict forward

A command is executed during the next `step()`: each accepted +1/-1 moves that weight one
step (pitch/200) outward/inward along its spoke. `static` level: the weights jump at the
start of the step and stay frozen during it (Eq. (2)). `complete` level: the weight moves
with a smooth profile d(t) = d0 + delta * (3 x^2 - 2 x^3), x = t/dt, over the step, and the
reaction terms of Eq. (1) are integrated. No command before a step: the motors hold.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math
import operator
import random

from glory_common.rotations import (
    Vec3,
    quat_wxyz_normalize,
    quat_wxyz_rotate,
    quat_wxyz_rotate_inverse,
)

from . import dynamics
from .disturbances import Disturbances, FloorField
from .geometry import SPOKES, MassProperties, Quat, mass_properties, static_inertia
from .params import RobotParamError, RobotParams, make_params

LEVELS = ('static', 'complete')


@dataclass(frozen=True)
class CommandResult:
    """Outcome of `Model.apply_command`.

    applied: True if the command was accepted for the next step. reason: '' or why it was
    refused (nothing of it is applied then). directions: the accepted directions (all 0 when
    refused). missed: per motor, True if an accepted step will be missed (ground truth only).
    """

    applied: bool
    reason: str
    directions: tuple[int, int, int, int] = (0, 0, 0, 0)
    missed: tuple[bool, bool, bool, bool] = (False, False, False, False)


@dataclass(frozen=True)
class State:
    """Snapshot of the robot. t: s; position: centre (x, y), m (z = R); quat: (w, x, y, z)
    body -> map; omega: angular velocity in the map frame, rad/s; steps: step counts
    (weight_position = steps * step_length)."""

    t: float
    position: tuple[float, float]
    quat: Quat
    omega: Vec3
    steps: tuple[int, int, int, int]
    weight_positions: tuple[float, float, float, float] = field(default=(0.0, 0.0, 0.0, 0.0))


def _smooth(x: float):
    """Step profile sigma(x) = 3x^2 - 2x^3 and its first two derivatives."""
    return x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x), 6.0 - 12.0 * x


class Model:
    """Glory robot simulator: state, steppers, disturbances, fixed-step integration.

    params: RobotParams (None: Table 1 defaults). level: 'static' (Eq. 2) or 'complete'
    (Eq. 1). position: centre (x, y), m. quat: initial orientation (w, x, y, z). omega:
    initial angular velocity, map frame, rad/s. steps or weight_positions (m, rounded to the
    step grid): initial weights (default: all at the middle of the travel). disturbances:
    Disturbances. seed: seeds missed steps and the floor field. dt: default step, s.
    substeps: integrator steps per `step()` call.
    """

    def __init__(
        self,
        params: RobotParams | None = None,
        *,
        level: str = 'static',
        position: Sequence[float] = (0.0, 0.0),
        quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
        omega: Sequence[float] = (0.0, 0.0, 0.0),
        steps: Sequence[int] | None = None,
        weight_positions: Sequence[float] | None = None,
        disturbances: Disturbances | None = None,
        seed: int | None = None,
        dt: float = 0.01,
        substeps: int = 1,
    ) -> None:
        self.params = params if params is not None else make_params()
        if level not in LEVELS:
            raise RobotParamError(f'model level {level!r}: must be one of {LEVELS}')
        if not (math.isfinite(dt) and dt > 0.0):
            raise RobotParamError(f'time step dt = {dt!r}: must be > 0 s')
        if not (isinstance(substeps, int) and substeps >= 1):
            raise RobotParamError(f'substeps = {substeps!r}: must be an integer >= 1')
        self.level = level
        self.dt = float(dt)
        self.substeps = substeps
        self.disturbances = disturbances if disturbances is not None else Disturbances()
        self.seed = seed
        self._rng = random.Random(seed)
        dist = self.disturbances
        self.floor = FloorField(
            dist.floor_max_slope,
            dist.floor_wavelength,
            dist.floor_components,
            seed,
            dist.floor_slope,
        )
        p = self.params
        self._dstep = p.step_length
        self._M = p.total_mass
        self._ist = static_inertia(p)
        self._off = tuple(self._M * c for c in dist.com_offset)
        self._ss = [
            (
                1.0 - s[0] * s[0],
                1.0 - s[1] * s[1],
                1.0 - s[2] * s[2],
                -s[0] * s[1],
                -s[0] * s[2],
                -s[1] * s[2],
            )
            for s in SPOKES
        ]
        if steps is not None and weight_positions is not None:
            raise RobotParamError('give either steps or weight_positions, not both')
        if steps is None:
            if weight_positions is None:
                mid = 0.5 * (p.travel_min + p.travel_max)
                weight_positions = (mid, mid, mid, mid)
            steps = self.steps_for_positions(weight_positions)
        self._steps = list(self._check_steps(steps))
        self.t = 0.0
        for name, v, n in (('position', position, 2), ('omega', omega, 3), ('quat', quat, 4)):
            if len(v) != n or not all(math.isfinite(float(c)) for c in v):
                raise RobotParamError(f'initial {name} = {tuple(v)!r}: need {n} finite numbers')
        q = quat_wxyz_normalize(quat)
        wb = quat_wxyz_rotate_inverse(q, [float(c) for c in omega])
        self._x = (float(position[0]), float(position[1]), *q, *wb)
        self._pending: tuple[int, int, int, int] | None = None
        self._pending_cmd = (0, 0, 0, 0)
        self._last_dir = [0, 0, 0, 0]
        self._last_step_t = [-math.inf] * 4
        self.refused = 0

    # ----- steppers -------------------------------------------------------------------
    def steps_for_positions(self, weight_positions: Sequence[float]) -> tuple[int, ...]:
        """Step counts nearest to weight_positions (m); RobotParamError outside the travel."""
        if len(weight_positions) != 4:
            raise RobotParamError(
                f'weight positions {tuple(weight_positions)!r}: need 4 values in m'
            )
        p = self.params
        out = []
        for i, d in enumerate(weight_positions):
            d = float(d)
            if not math.isfinite(d) or d < p.travel_min - 1e-9 or d > p.travel_max + 1e-9:
                raise RobotParamError(
                    f'weight {i + 1} position {d!r} m outside the travel '
                    f'[{p.travel_min}, {p.travel_max}] m'
                )
            out.append(min(max(round(d / self._dstep), p.step_min), p.step_max))
        return tuple(out)

    def _check_steps(self, steps: Sequence[int]) -> tuple[int, ...]:
        p = self.params
        if len(steps) != 4:
            raise RobotParamError(f'steps {tuple(steps)!r}: need 4 integers')
        out = []
        for i, n in enumerate(steps):
            try:
                n = operator.index(n)
            except TypeError:
                raise RobotParamError(f'weight {i + 1} steps {n!r}: must be an integer') from None
            if not p.step_min <= n <= p.step_max:
                raise RobotParamError(
                    f'weight {i + 1} steps {n} outside the travel [{p.step_min}, {p.step_max}]'
                )
            out.append(n)
        return tuple(out)

    def apply_command(self, direction: Sequence[int]) -> CommandResult:
        """Queue one motor status (four of -1, 0, 1) for the next `step()`.

        Refused (nothing applied, `refused` counter incremented) when: not four integers in
        {-1, 0, 1}; a command is already queued for this step; a motor would reverse 1 <-> -1
        relative to the previous step; a step would leave the travel; or a motor would exceed
        max_step_rate. Missed steps (Disturbances.missed_step_prob) are drawn here.
        """
        try:
            dirs = tuple(direction)
        except TypeError:
            return self._refuse(f'direction {direction!r} is not a sequence of 4 integers')
        if len(dirs) != 4:
            return self._refuse(f'direction {dirs!r}: need 4 values, got {len(dirs)}')
        clean = []
        for i, d in enumerate(dirs):
            if isinstance(d, bool):
                return self._refuse(f'motor {i + 1}: direction {d!r} is not an integer')
            try:
                d = operator.index(d)
            except TypeError:
                return self._refuse(f'motor {i + 1}: direction {d!r} is not an integer')
            if d not in (-1, 0, 1):
                return self._refuse(f'motor {i + 1}: direction {d} outside {{-1, 0, 1}}')
            clean.append(d)
        if self._pending is not None:
            return self._refuse('a command is already queued for this step')
        p = self.params
        min_gap = 1.0 / p.max_step_rate
        for i, d in enumerate(clean):
            if d == 0:
                continue
            if d == -self._last_dir[i]:
                return self._refuse(
                    f'motor {i + 1}: reversal {self._last_dir[i]} -> {d} in one step not allowed'
                )
            n = self._steps[i] + d
            if not p.step_min <= n <= p.step_max:
                return self._refuse(
                    f'motor {i + 1}: step to {n * self._dstep:.4f} m beyond the travel '
                    f'[{p.travel_min}, {p.travel_max}] m'
                )
            if self.t - self._last_step_t[i] < min_gap - 1e-6:
                return self._refuse(
                    f'motor {i + 1}: exceeds max_step_rate {p.max_step_rate} steps/s'
                )
        prob = self.disturbances.missed_step_prob
        missed = tuple(d != 0 and prob > 0.0 and self._rng.random() < prob for d in clean)
        cmd = tuple(clean)
        self._pending_cmd = cmd  # type: ignore[assignment]
        self._pending = tuple(0 if m else d for d, m in zip(cmd, missed, strict=True))  # type: ignore[assignment]
        return CommandResult(True, '', cmd, missed)  # type: ignore[arg-type]

    def _refuse(self, reason: str) -> CommandResult:
        self.refused += 1
        return CommandResult(False, reason)

    # ----- mass properties --------------------------------------------------------------
    def props(self, weight_positions: Sequence[float]) -> tuple[float, ...]:
        """Mass properties in the dynamics' `props` layout (M, m1 (3), I_O (6); body frame,
        COM offset included) for the weights at `weight_positions` (m): what a step uses."""
        return self._props(weight_positions)

    def _props(self, ds: Sequence[float]):
        """props tuple (see dynamics) for weight positions ds (m)."""
        m = self.params.weight_mass
        ox, oy, oz = self._off
        ixx, iyy, izz, ixy, ixz, iyz = self._ist
        for d, s, e in zip(ds, SPOKES, self._ss, strict=True):
            md = m * d
            ox += md * s[0]
            oy += md * s[1]
            oz += md * s[2]
            md *= d
            ixx += md * e[0]
            iyy += md * e[1]
            izz += md * e[2]
            ixy += md * e[3]
            ixz += md * e[4]
            iyz += md * e[5]
        return (self._M, ox, oy, oz, ixx, iyy, izz, ixy, ixz, iyz)

    def _props_moving(self, d0, delta, x, T):
        """props and rates for the complete level at fraction x of a step of length T."""
        sg, sg1, sg2 = _smooth(x)
        m = self.params.weight_mass
        ds = [a + b * sg for a, b in zip(d0, delta, strict=True)]
        P = self._props(ds)
        u = [0.0, 0.0, 0.0]
        a = [0.0, 0.0, 0.0]
        j = [0.0] * 6
        for d, dl, s, e in zip(ds, delta, SPOKES, self._ss, strict=True):
            if dl == 0.0:
                continue
            v = m * dl * sg1 / T
            acc = m * dl * sg2 / (T * T)
            for k in range(3):
                u[k] += v * s[k]
                a[k] += acc * s[k]
            for k in range(6):
                j[k] += 2.0 * d * v * e[k]
        return P, (*u, *a, *j)

    @property
    def steps(self) -> tuple[int, int, int, int]:
        """Current step counts of the four motors."""
        return tuple(self._steps)  # type: ignore[return-value]

    @property
    def weight_positions(self) -> tuple[float, float, float, float]:
        """Current weight positions along spokes 1..4, m."""
        return tuple(n * self._dstep for n in self._steps)  # type: ignore[return-value]

    def mass_properties(self) -> MassProperties:
        """Mass properties for the current weights (includes the com_offset disturbance)."""
        return mass_properties(self.params, self.weight_positions, self.disturbances.com_offset)

    def gravity_at(self, x: float, y: float) -> Vec3:
        """World gravity vector at floor point (x, y), m/s^2 (tilted by the floor field)."""
        g = self.params.gravity
        if not self.floor.waves and self.floor.gradient == (0.0, 0.0):
            return (0.0, 0.0, -g)  # a level floor
        hx, hy = self.floor.slope(x, y)
        n = g / math.sqrt(1.0 + hx * hx + hy * hy)
        return (-hx * n, -hy * n, -n)

    # ----- integration ------------------------------------------------------------------
    def step(self, dt: float | None = None) -> State:
        """Advance by dt (default self.dt) s, executing the queued command; return the state."""
        self.advance(dt)
        return self.state

    def advance(self, dt: float | None = None) -> None:
        """`step` without building the returned State (the fit's rollouts: ~15 % faster)."""
        h = self.dt if dt is None else float(dt)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f'step dt = {h!r}: must be > 0 s')
        cmd = self._pending_cmd if self._pending is not None else (0, 0, 0, 0)
        eff = self._pending if self._pending is not None else (0, 0, 0, 0)
        self._pending = None
        self._pending_cmd = (0, 0, 0, 0)
        p = self.params
        for i, d in enumerate(cmd):
            if d != 0:
                self._last_step_t[i] = self.t
        self._last_dir = list(cmd)
        d0 = [n * self._dstep for n in self._steps]
        for i, d in enumerate(eff):
            self._steps[i] += d
        x = self._x
        g = self.gravity_at(x[0], x[1])
        R, cr, cs = p.shell_radius, p.rolling_resistance, p.spin_damping
        ns = self.substeps
        hs = h / ns
        moving = any(eff)
        if self.level == 'static' or not moving:
            P = self._props(self.weight_positions)
            for _ in range(ns):
                x = dynamics.rkmk4(x, hs, P, P, P, None, None, None, g, R, cr, cs)
        else:
            delta = [d * self._dstep for d in eff]
            for k in range(ns):
                P0, D0 = self._props_moving(d0, delta, k / ns, h)
                Pm, Dm = self._props_moving(d0, delta, (k + 0.5) / ns, h)
                P1, D1 = self._props_moving(d0, delta, (k + 1.0) / ns, h)
                x = dynamics.rkmk4(x, hs, P0, Pm, P1, D0, Dm, D1, g, R, cr, cs)
        self._x = x
        self.t += h

    # ----- state access -----------------------------------------------------------------
    @property
    def quat(self) -> Quat:
        """Orientation (w, x, y, z), body -> map."""
        return self._x[2:6]  # type: ignore[return-value]

    @property
    def omega_body(self) -> Vec3:
        """Angular velocity in the body frame (base_link), rad/s."""
        return self._x[6:9]  # type: ignore[return-value]

    @property
    def omega(self) -> Vec3:
        """Angular velocity in the map frame, rad/s."""
        return quat_wxyz_rotate(self.quat, self.omega_body)

    @property
    def position(self) -> tuple[float, float]:
        """Centre (x, y) in the map frame, m (z = shell_radius)."""
        return (self._x[0], self._x[1])

    @property
    def velocity(self) -> Vec3:
        """Centre velocity in the map frame from no slip, m/s."""
        wx, wy, _ = self.omega
        R = self.params.shell_radius
        return (R * wy, -R * wx, 0.0)

    @property
    def state(self) -> State:
        """Snapshot `State` of the robot now."""
        return State(
            t=self.t,
            position=self.position,
            quat=self.quat,
            omega=self.omega,
            steps=self.steps,
            weight_positions=self.weight_positions,
        )

    def set_state(self, state: State) -> None:
        """Overwrite the dynamic state (pose, angular velocity, steps, time) from `state`."""
        q = quat_wxyz_normalize(state.quat)
        wb = quat_wxyz_rotate_inverse(q, state.omega)
        self._steps = list(self._check_steps(state.steps))
        self._x = (float(state.position[0]), float(state.position[1]), *q, *wb)
        self.t = float(state.t)

    def com_world(self) -> Vec3:
        """Centre of mass relative to the centre, map frame, m."""
        P = self._props(self.weight_positions)
        M = P[0]
        return quat_wxyz_rotate(self.quat, (P[1] / M, P[2] / M, P[3] / M))

    def energy(self) -> float:
        """Total energy, J: kinetic (rolling) + potential M g (R + c_z + h(x, y)).

        Exact invariant with frozen weights, no friction and a flat floor; with the floor
        field the potential uses the floor height under the centre (small-slope form).
        """
        P = self._props(self.weight_positions)
        R = self.params.shell_radius
        T = dynamics.kinetic_energy(self.quat, self.omega_body, P, R)
        cz = self.com_world()[2]
        hfl = self.floor.height(self._x[0], self._x[1])
        return T + self._M * self.params.gravity * (R + cz + hfl)

    def rollout(self, commands: Sequence[Sequence[int]], dt: float | None = None) -> list[State]:
        """Predict: states after each of `commands` (one status per step) on a clone; self is
        unchanged. Refused statuses hold, as on the robot."""
        twin = self.clone()
        out = []
        for c in commands:
            if any(c):
                twin.apply_command(c)
            out.append(twin.step(dt))
        return out

    def clone(self) -> Model:
        """Independent copy (same parameters, state, queued command, rng state)."""
        twin = Model.__new__(Model)
        twin.__dict__.update(self.__dict__)
        twin._steps = list(self._steps)
        twin._last_dir = list(self._last_dir)
        twin._last_step_t = list(self._last_step_t)
        twin._rng = random.Random()
        twin._rng.setstate(self._rng.getstate())
        return twin
