"""The paper's strategy (Sec. 5), open loop, as faithful as the text allows.

1. Velocity-time diagram (Fig. 5, Sec. 5.3), `OmegaProfile`: accelerate with a percentage of
   the maximum moment the weights can make, cruise at an optimum angular velocity,
   decelerate; the area under omega(t) equals the distance over R (rolling without slip).
2. Moments (Eqs. (8)-(10)): the weights must supply M_w = I_P alpha + c omega, the inertial
   moment of the profile plus the velocity-dependent friction moment (total moment = weights
   + friction, Eq. (9); zero in the cruise, Eq. (10)). I_P: inertia about the contact point
   (Eq. (6) transfer of axis of the centre inertia from glory_sim's mass properties).
3. The gravity moment of the weights is Eq. (4), M = m_w g (-sum y_i, sum x_i, 0), so the
   weights' horizontal first moment must be (sum x_i, sum y_i) = k (x, y) with
   k = |M_w| / (m_w g |(x, y)|) signed by the profile (k < 0 brakes).
4. Decision (Sec. 5.4): motor_movement (81x4) with the reversing statuses changed to zeros
   (and, ours, those leaving the travel); next weight positions by Eqs. (12)-(14)
   (d_w = l_s / 200 along the weight's radius); the ratios A = (sum x_i) / x and
   B = (sum y_i) / y for the 81 candidates; Eq. (11) as printed, -(sum y)/y = (sum x)/x,
   points the offset to (x, -y), a sign slip: we use (sum y)/y = (sum x)/x, the offset along
   the direction to the target. The sort-and-select: the candidates sorted by the ratio
   (merge sort, n log n), the crossing of the desired ratio k located in the sorted list
   (the pseudocode's B(i) < A(j) < B(i+1) test), and of the neighbours of that crossing the
   status with the smallest mismatch |A - B| is chosen (the pseudocode compares A and B of
   different statuses; we read it for intent, field notes). Where x or y of the target is
   near zero the ratios are undefined; the same test is then made on the equivalent
   along/across components (A - B = across * |t|^2 / (x y)).
5. The robot's state comes from the analytical model, not from the camera: the planner steps
   its own copy of glory_sim's dynamic model (nominal parameters) with the commands it sends
   (Sec. 5.4: "by the use of analytical model, where we can define robot, weight positions,
   and angular velocity"). Open loop, like the paper.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

from glory_common.params import setting, validate_fields
from glory_common.rotations import matrix_to_quat_wxyz, quat_wxyz_to_matrix
from glory_sim.model import Model, RobotParams, make_params
from glory_sim.model.sim import LEVELS
import numpy as np

from .closed_loop import nominal_cruise
from .estimator import Estimator
from .motor import MOTOR_MOVEMENT, motor_movement_for, status_index
from .outcomes import ProfilePhase
from .path import PathConfig, Route
from .robot import RobotConstants
from .strategy import Decision, StepContext

if TYPE_CHECKING:  # config.py imports this module's settings
    from .config import PlannerConfig


@dataclass(frozen=True)
class PaperConfig:
    """Settings of the paper strategy; ranges enforced here."""

    moment_fraction: float = setting(
        0.3,
        'paper: fraction of the maximum moment used to accelerate (Sec. 5.3)',
        min=0.0,
        min_open=True,
        max=1.0,
    )
    optimum_speed: float = setting(
        0.15,
        'paper: cruise speed ("optimum velocity")',
        unit='m/s',
        min=0.0,
        min_open=True,
        max=1.0,
    )
    window: int = setting(
        6, 'paper: neighbours of the crossing examined by the selection', min=1, max=81
    )
    # Ours (the paper is silent on the travel): among equally good candidates prefer the one
    # that keeps the weights nearest the middle of their travel (0 disables).
    travel_tiebreak: float = setting(0.2, 'paper: weight of the mid-travel tie-break', min=0.0)
    model_level: str = setting(
        'static', 'paper: level of the internal analytical model', choices=LEVELS
    )

    def __post_init__(self) -> None:
        validate_fields(self)


class OmegaProfile:
    """Trapezoidal (or triangular) angular velocity-time diagram of Fig. 5.

    theta: total rolling angle, rad (= distance / R); alpha_acc, alpha_dec: rad/s^2;
    omega_opt: cruise angular velocity, rad/s. Times in s from the start of the mission.
    """

    def __init__(self, theta: float, alpha_acc: float, alpha_dec: float, omega_opt: float):
        if not (theta >= 0 and alpha_acc > 0 and alpha_dec > 0 and omega_opt > 0):
            raise ValueError(
                f'omega profile needs theta >= 0 and positive rates, got theta={theta}, '
                f'alpha_acc={alpha_acc}, alpha_dec={alpha_dec}, omega_opt={omega_opt}'
            )
        self.theta = theta
        self.alpha_acc = alpha_acc
        self.alpha_dec = alpha_dec
        ramp = omega_opt**2 / (2.0 * alpha_acc) + omega_opt**2 / (2.0 * alpha_dec)
        if ramp > theta:  # triangular: the cruise is never reached
            omega_opt = math.sqrt(2.0 * theta * alpha_acc * alpha_dec / (alpha_acc + alpha_dec))
            ramp = theta
        self.omega_peak = omega_opt
        self.t_acc = omega_opt / alpha_acc
        self.t_cruise = (theta - ramp) / omega_opt if omega_opt > 0 else 0.0
        self.t_dec = omega_opt / alpha_dec
        self.t0 = 0.0  # start offset (used by `stop_at`)
        self.omega0 = 0.0

    @property
    def duration(self) -> float:
        return self.t0 + self.t_acc + self.t_cruise + self.t_dec

    def omega(self, t: float) -> float:
        """Angular velocity (rad/s) at time t."""
        if t <= self.t0:
            return self.omega0 if self.t0 > 0 else 0.0
        t = t - self.t0
        if t < self.t_acc:
            return self.omega0 + self.alpha_acc * t
        t -= self.t_acc
        if t < self.t_cruise:
            return self.omega_peak
        t -= self.t_cruise
        if t < self.t_dec:
            return self.omega_peak - self.alpha_dec * t
        return 0.0

    def alpha(self, t: float) -> float:
        """Angular acceleration (rad/s^2) at time t."""
        if t <= self.t0:
            return 0.0
        t = t - self.t0
        if t < self.t_acc:
            return self.alpha_acc
        t -= self.t_acc + self.t_cruise
        if -self.t_cruise <= t < 0:
            return 0.0
        if 0 <= t < self.t_dec:
            return -self.alpha_dec
        return 0.0

    def phase(self, t: float) -> ProfilePhase:
        """The part of the profile time t (s) falls in."""
        if t < self.t0:
            return ProfilePhase.ACCELERATE
        r = t - self.t0
        if r < self.t_acc:
            return ProfilePhase.ACCELERATE
        if r < self.t_acc + self.t_cruise:
            return ProfilePhase.CRUISE
        if r < self.t_acc + self.t_cruise + self.t_dec:
            return ProfilePhase.DECELERATE
        return ProfilePhase.DONE

    def area(self, n: int = 20000) -> float:
        """Numerical area under omega(t) (rad), for checks: equals theta."""
        ts = np.linspace(0.0, self.duration, n)
        w = np.array([self.omega(t) for t in ts])
        # np.trapezoid is numpy >= 2.0; Ubuntu 24.04 ships 1.26 with np.trapz.
        trapezoid = getattr(np, 'trapezoid', None) or np.trapz
        return float(trapezoid(w, ts))

    def stop_at(self, t: float) -> None:
        """Replace the rest of the profile by a deceleration from omega(t) at alpha_dec."""
        w = self.omega(t)
        self.t0 = t
        self.omega0 = 0.0
        self.omega_peak = w
        self.t_acc = 0.0
        self.t_cruise = 0.0
        self.t_dec = w / self.alpha_dec


def max_weight_moment(robot: RobotConstants, R: np.ndarray, direction: np.ndarray) -> float:
    """Largest moment (N m) the weights can make toward the floor direction (unit 2-vector)
    with orientation R: Eq. (4) with each weight at the travel end that helps most."""
    a = (R[:2, :] @ robot.spokes.T).T @ direction  # along-target component of each spoke
    lo, hi = robot.step_min * robot.step, robot.step_max * robot.step
    r = np.where(a > 0, hi, lo)
    return robot.weight_mass * robot.gravity * float(r @ a)


class PaperStrategy:
    """Open-loop planner of Sec. 5 (see module docstring)."""

    def __init__(
        self,
        robot: RobotConstants,
        config: PaperConfig,
        step_rate: float,
        friction: float,
        params: RobotParams | None = None,
        speed_cap: float = math.inf,
    ) -> None:
        self.robot = robot
        self.cfg = config
        self.dt = 1.0 / step_rate
        self.speed_cap = float(speed_cap)
        self.friction = float(friction)
        base = params if params is not None else robot.params
        self.model_params = make_params({'rolling_resistance': self.friction}, base=base)
        self.model: Model | None = None
        self.profile: OmegaProfile | None = None
        self.t_start = 0.0
        self.start = np.zeros(2)
        self.target = np.zeros(2)
        self.k_desired = 0.0
        self.last_A = np.zeros(len(MOTOR_MOVEMENT))
        self.last_B = np.zeros(len(MOTOR_MOVEMENT))

    @classmethod
    def from_planner(
        cls, cfg: PlannerConfig, robot: RobotConstants, params: RobotParams, friction: float
    ) -> PaperStrategy:
        """The strategy of a planner configuration (registry.py); goals are checked against
        the closed loop's nominal cruise (the paper's profile plans at ``optimum_speed``)."""
        cap = nominal_cruise(robot, cfg.closed_loop, cfg.step_rate, friction)
        return cls(robot, cfg.paper, cfg.step_rate, friction, params, speed_cap=cap)

    def reconfigure(self, cfg: PlannerConfig) -> None:
        """A changed configuration for the next goal: the profile's settings, and the cap
        goals are checked against (the closed loop's nominal cruise)."""
        self.cfg = cfg.paper
        self.speed_cap = nominal_cruise(self.robot, cfg.closed_loop, cfg.step_rate, self.friction)

    # ------------------------------------------------------------------ mission set-up
    def start_mission(
        self,
        t: float,
        start: np.ndarray,
        goal: np.ndarray,
        R0: np.ndarray,
        steps: np.ndarray,
        omega0: np.ndarray | None = None,
    ) -> None:
        """Plan the omega profile from ``start`` to ``goal`` (m) and start the internal model."""
        rb = self.robot
        self.t_start = float(t)
        self.start = np.asarray(start, dtype=float).copy()
        self.target = np.asarray(goal, dtype=float) - self.start
        dist = float(np.hypot(*self.target))
        u = self.target / dist if dist > 1e-9 else np.array([1.0, 0.0])
        m_max = max(max_weight_moment(rb, R0, u), 1e-6)
        alpha = self.cfg.moment_fraction * m_max / rb.inertia_contact
        self.profile = OmegaProfile(dist / rb.R, alpha, alpha, self.cfg.optimum_speed / rb.R)
        self.model = Model(
            self.model_params,
            level=self.cfg.model_level,
            position=tuple(self.start),
            quat=matrix_to_quat_wxyz(R0),
            omega=tuple(omega0) if omega0 is not None else (0.0, 0.0, 0.0),
            steps=tuple(int(s) for s in steps),
            dt=self.dt,
        )

    # ------------------------------------------------------------------ strategy interface
    name = 'paper'
    follows_routes = False  # one straight line per goal
    open_loop = True  # the profile's end is the goal's end ("at the goal by the model")

    def cruise_speed_cap(self) -> float:
        return self.speed_cap

    def loss_brake(self) -> None:
        """Open loop: a camera loss holds the weights (the model knows no camera anyway)."""
        return None

    def begin(self, now: float, route: Route, est: Estimator, steps: np.ndarray) -> None:
        """Plan the straight line from the route's start to its end (straight goals only)."""
        self.start_mission(now, route.xy[0], route.end, est.R, steps)

    def brake(self, now: float, est: Estimator, paths: PathConfig) -> None:
        """Decelerate along the profile from its current angular velocity (no route)."""
        self.stop(now)

    def decide_step(self, ctx: StepContext) -> Decision:
        ph = self.phase(ctx.now)
        idx = self.decide(ctx.now, ctx.steps, ctx.previous, ctx.allowed)
        if not ctx.allowed[idx]:
            idx = 0
        return Decision(idx, ph, self.believed_speed())

    def after_step(self, direction: np.ndarray) -> None:
        if self.active:
            self.advance(direction)

    def stop(self, t: float) -> None:
        """Decelerate from the profile's current angular velocity."""
        if self.profile is not None:
            self.profile.stop_at(t - self.t_start)

    @property
    def active(self) -> bool:
        return self.profile is not None

    def phase(self, t: float) -> ProfilePhase:
        return self.profile.phase(t - self.t_start) if self.profile else ProfilePhase.DONE

    def believed_speed(self) -> float:
        if self.model is None:
            return 0.0
        v = self.model.velocity
        return math.hypot(v[0], v[1])

    # ------------------------------------------------------------------ per step
    def required_ratio(self, t: float) -> float:
        """k of step 3: the weights' first moment (m) per metre of target, signed."""
        rb = self.robot
        r = t - self.t_start
        w = self.profile.omega(r)
        a = self.profile.alpha(r)
        # Eqs. (8)-(10): moment of the weights = I alpha - (friction moment), friction = -c w
        m_w = rb.inertia_contact * a + self.friction * w
        dist = float(np.hypot(*self.target))
        return m_w / (rb.weight_mass * rb.gravity * max(dist, 1e-9))

    def decide(
        self,
        t: float,
        steps: np.ndarray,
        previous: np.ndarray,
        allowed: np.ndarray | None = None,
    ) -> int:
        """Index into MOTOR_MOVEMENT of the status to command (open loop).

        allowed: (81,) mask of the permitted statuses (the planner's, with its travel margin);
        None: reversal and the hard travel limits. Forbidden rows are changed to zeros.
        """
        rb = self.robot
        R = quat_wxyz_to_matrix(self.model.quat)
        if allowed is None:
            movement = motor_movement_for(previous, steps, rb.step_min, rb.step_max)
        else:
            movement = MOTOR_MOVEMENT.copy()
            movement[~allowed] = 0
        positions = np.asarray(steps, dtype=float) * rb.step
        wp = weight_positions_world(movement, positions, R, rb.spokes, rb.step)
        sx = wp[:, :, 0].sum(axis=1)
        sy = wp[:, :, 1].sum(axis=1)
        k_des = self.required_ratio(t)
        self.k_desired = k_des
        spread = None
        if self.cfg.travel_tiebreak > 0:
            nxt = positions[None, :] + rb.step * movement.astype(float)
            mid = 0.5 * (rb.step_min + rb.step_max) * rb.step
            spread = self.cfg.travel_tiebreak * np.mean((nxt - mid) ** 2, axis=1)
        idx = select_status(sx, sy, self.target, k_des, self.cfg.window, spread)
        # the chosen row of the constrained matrix (a forbidden row is all zeros = hold)
        chosen = movement[idx]
        self.last_A, self.last_B = ratios(sx, sy, self.target)
        return int(_row_index(chosen))

    def advance(self, direction: np.ndarray) -> None:
        """Step the internal analytical model with the command just sent."""
        if self.model is None:
            return
        self.model.apply_command(tuple(int(d) for d in direction))
        self.model.step()


def _row_index(direction: np.ndarray) -> int:
    return status_index(direction)


def weight_positions_world(
    movement: np.ndarray, positions: np.ndarray, R: np.ndarray, spokes: np.ndarray, d_w: float
) -> np.ndarray:
    """The paper's weight_position (81 x 4 x 2): world (x, y) of the weights after each status.

    Eqs. (13)-(14): the next position is the present one plus d_w (Eq. (12)) along the unit
    radius of the weight, times the motor status (the weight is on its spoke, so the unit
    radius is the spoke direction in the world). positions: (4,) m; R: body -> map.
    """
    spokes_w = (R @ spokes.T).T  # (4, 3) world directions of the spokes
    xy = positions[:, None] * spokes_w[:, :2]  # present (x_n-0, y_n-0), (4, 2)
    unit = spokes_w[:, :2]  # x / sqrt(x^2 + y^2 + z^2) etc. (spoke unit vector)
    return xy[None, :, :] + d_w * movement[:, :, None].astype(float) * unit[None, :, :]


def ratios(sx: np.ndarray, sy: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A = (sum x)/x and B = (sum y)/y (Eq. (11) with its sign slip corrected); inf where a
    target component is zero."""
    with np.errstate(divide='ignore', invalid='ignore'):
        A = sx / target[0] if target[0] != 0 else np.full_like(sx, np.inf)
        B = sy / target[1] if target[1] != 0 else np.full_like(sy, np.inf)
    return A, B


def select_status(
    sx: np.ndarray,
    sy: np.ndarray,
    target: np.ndarray,
    k_des: float,
    window: int,
    tiebreak: np.ndarray | None = None,
) -> int:
    """Sort-and-select of Sec. 5.4 (read for intent): index of the chosen candidate.

    k = along-target ratio (equal to A = B for a candidate pointing at the target) is sorted
    (merge sort); the crossing of k_des in the sorted list is found; of the `window`
    candidates on each side the one with the smallest direction mismatch wins (|A - B|, or
    its normalised equivalent |across| where a target component is ~0); ties go to the one
    whose k is nearest k_des, then (``tiebreak``, per candidate, same units as the ratios)
    to the one keeping the weights nearest mid-travel.
    """
    L2 = float(target @ target)
    if L2 < 1e-18:
        return 0
    along = (sx * target[0] + sy * target[1]) / L2
    across = (sy * target[0] - sx * target[1]) / L2
    order = np.argsort(along, kind='mergesort')
    j = int(np.searchsorted(along[order], k_des))
    lo, hi = max(0, j - window), min(len(order), j + window)
    cand = order[lo:hi]
    tx, ty = target
    if abs(tx) > 1e-6 * math.sqrt(L2) and abs(ty) > 1e-6 * math.sqrt(L2):
        A = sx[cand] / tx
        B = sy[cand] / ty
        mismatch = np.abs(A - B) * abs(tx * ty) / L2  # = |across|, scale-free
    else:
        mismatch = np.abs(across[cand])
    key = mismatch + 1e-3 * np.abs(along[cand] - k_des)
    if tiebreak is not None:
        key = key + tiebreak[cand]
    return int(cand[int(np.argmin(key))])


def select_status_literal(A: np.ndarray, B: np.ndarray) -> int | None:
    """The selection pseudocode of Sec. 5.4 transcribed literally (0-based), for reference.

    A and B are sorted separately; for each B(i) the next A(j) with B(i) < A(j) < B(i+1)
    is paired with it (C(j) = i); of the pairs the smallest A(j) - B(C(j)) wins. The winner
    indexes the SORTED A, i.e. a status whose own B was never compared with its A: the
    reason this module reads the pseudocode for intent (`select_status`). Returns the
    motor_movement row of the winning A, or None when no pair forms.
    """
    ia = np.argsort(A, kind='mergesort')
    As = np.asarray(A)[ia]
    Bs = np.sort(np.asarray(B), kind='mergesort')
    C: list[int] = []
    j = 0
    for i in range(len(Bs) - 1):
        if j < len(As) and Bs[i] < As[j] and Bs[i + 1] > As[j]:
            C.append(i)
            j += 1
    if not C:
        return None
    best = 0
    for i in range(len(C)):
        if As[i] - Bs[C[i]] < As[best] - Bs[C[best]]:
            best = i
    return int(ia[best])
