"""The closed-loop strategy: re-planned from the tracked state at every step.

Outer loop (world frame): along the active route (the straight start-goal line, or a
smoothed path, `path.Route`) a desired speed v_along = min(v_cruise, v_max, v_curve(s + v
tau), sqrt(2 a_brake s), k_stop s) (s = remaining distance to the next stop, v_curve the
curvature limit looked ahead by tau), plus a cross-track velocity -k_ct e_ct that pulls the
ball back onto the route and, on a curve, the centripetal feed-forward v^2 kappa. A moving
goal adds its estimated velocity and pursues its predicted position. The arena guard then
limits the speed toward every edge to what can still brake before it (and pushes a ball that
is outside back in). The velocity error sets a desired acceleration, and the planar rolling
model turns it into the desired horizontal offset of the centre of mass (Eqs. (8)-(10) in the
moving frame):

    M g R h = I_P (a - d) + c v          (moment about the contact point)

with the estimated rolling resistance c and floor disturbance d. Inner loop (one step):
of the 81 statuses of motor_movement allowed now (no reversal, inside the travel), take the
one whose predicted COM after the step (weights + estimated bias, rotated by the orientation
predicted for the end of the step) is closest to the desired one; the vertical COM is held
near a target and the null direction (equal motion of all four weights, which leaves the COM
where it is) keeps the weights near the middle of their travel.
Pure numpy, no ROS.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING, NamedTuple

from glory_common.params import setting, validate_fields
from glory_common.rotations import rolling_rotation
from glory_sim.model import RobotParams
import numpy as np

from .arena import Arena
from .estimator import Estimator
from .motor import movement_float
from .outcomes import ProfilePhase
from .path import PathConfig, Route, build_route
from .robot import RobotConstants
from .strategy import Decision, StepContext

if TYPE_CHECKING:  # config.py imports this module's settings
    from .config import PlannerConfig

_MM = movement_float()
_MM_MEAN = _MM.mean(axis=1)
_MM_ACTIVE = np.abs(_MM).sum(axis=1)


class ComBounds(NamedTuple):
    """Bounds of one decision: desired acceleration (m/s^2), horizontal COM offset (m), the
    vertical COM target (m, world; below the centre < 0) and the cost weight of its error."""

    accel_max: float
    com_max: float
    com_z_target: float
    weight_vertical: float


@dataclass(frozen=True)
class ClosedLoopConfig:
    """Gains and limits of the closed-loop strategy (SI units); ranges enforced here."""

    cruise_fraction: float = setting(
        0.95,
        'closed loop: cruise speed / sustainable top speed',
        min=0.0,
        min_open=True,
        max=1.0,
    )
    # derive the cruise from the ESTIMATED rolling resistance (clipped to [0.5, 2] x the
    # configured one) instead of the configured value
    adaptive_cruise: bool = setting(
        True, 'closed loop: cruise from the estimated rolling resistance'
    )
    cruise_speed_max: float = setting(
        0.25, 'hard cap on the cruise speed', unit='m/s', min=0.0, min_open=True
    )
    accel_max: float = setting(
        0.25, 'bound of the desired acceleration', unit='m/s^2', min=0.0, min_open=True
    )
    brake_decel: float = setting(
        0.07, 'closed loop: planned deceleration', unit='m/s^2', min=0.0, min_open=True
    )
    k_stop: float = setting(
        1.0,
        'speed per metre of remaining distance near the goal',
        unit='1/s',
        min=0.0,
        min_open=True,
    )
    k_velocity: float = setting(
        2.5, 'velocity error -> desired acceleration', unit='1/s', min=0.0, min_open=True
    )
    k_cross: float = setting(1.2, 'cross-track error -> lateral speed', unit='1/s', min=0.0)
    cross_speed_max: float = setting(0.06, 'bound of the lateral speed', unit='m/s', min=0.0)
    # the gains above are for this step rate; at another rate they scale with
    # sqrt(rate / gain_reference_rate), like the COM slew rate's effect on the top speed
    gain_reference_rate: float = setting(
        100.0, 'step rate the gains are set for', unit='steps/s', min=0.0, min_open=True
    )
    com_max: float = setting(
        0.012, 'bound of the desired horizontal COM offset', unit='m', min=0.0, min_open=True
    )
    com_z_target: float = setting(
        0.0, 'desired vertical COM offset (world)', unit='m', min=-0.05, max=0.05
    )
    # the camera-loss brake starts sooner from a lower COM (rolling forward turns a lowered
    # COM backward, docs/planner.md Faults); holding it lowered costs slew, so only as far as
    # the steppers leave room at the current speed: none at the sustainable top speed
    cruise_com_depth: float = setting(
        0.003,
        'COM lowered this far below com_z_target while driving, as far as the slew allows',
        unit='m',
        min=0.0,
        max=0.01,
    )
    weight_vertical: float = setting(0.3, 'cost weight of the vertical COM error', min=0.0)
    weight_null: float = setting(
        2e-3, 'cost weight of the mean weight position off the middle', min=0.0
    )
    edge_brake_decel: float = setting(
        0.05, 'deceleration planned toward an arena edge', unit='m/s^2', min=0.0, min_open=True
    )
    lookahead_time: float = setting(
        0.25, 'the route direction and curvature are taken this far ahead', unit='s', min=0.0
    )
    weight_motion: float = setting(
        1e-12, 'cost per moving motor (prefer holding on a tie)', unit='m^2', min=0.0
    )

    def __post_init__(self) -> None:
        validate_fields(self)


class ClosedLoopStrategy:
    """Per-step decision of the closed loop (see module docstring)."""

    def __init__(
        self, robot: RobotConstants, config: ClosedLoopConfig, step_rate: float, friction: float
    ) -> None:
        self.robot = robot
        self.cfg = config
        self.dt = 1.0 / step_rate
        self.cruise_speed = nominal_cruise(robot, config, step_rate, friction)
        self.step_rate = step_rate
        self.friction_nominal = friction
        g = math.sqrt(step_rate / config.gain_reference_rate)
        self.k_stop = config.k_stop * g
        self.k_velocity = config.k_velocity * g
        self.k_cross = config.k_cross * g
        self._D = robot.com_per_step @ _MM.T  # (3, 81) body COM change per status
        # m/s, the body-frame COM slew the steppers give in every direction (sustainable_speed)
        self.slew = robot.rho * robot.weight_mass * robot.step * step_rate / robot.mass
        self.h_target = np.zeros(2)
        self.v_target = np.zeros(2)

    @classmethod
    def from_planner(
        cls, cfg: PlannerConfig, robot: RobotConstants, params: RobotParams, friction: float
    ) -> ClosedLoopStrategy:
        """The strategy of a planner configuration (registry.py)."""
        return cls(robot, cfg.closed_loop, cfg.step_rate, friction)

    def reconfigure(self, cfg: PlannerConfig) -> None:
        """A changed configuration for the next goal: its gains and limits, the cruise re-derived
        for the nominal rolling resistance (``adaptive_cruise`` adjusts it each step)."""
        self.cfg = cfg.closed_loop
        self.set_cruise_for_friction(self.step_rate, self.friction_nominal)

    def set_cruise_for_friction(self, step_rate: float, friction: float) -> None:
        """Re-derive the cruise speed for an estimated rolling resistance."""
        self.cruise_speed = nominal_cruise(self.robot, self.cfg, step_rate, friction)

    # ------------------------------------------------------------------ strategy interface
    name = 'closed_loop'
    follows_routes = True
    open_loop = False

    def cruise_speed_cap(self) -> float:
        """The fastest a goal may ask for, m/s: the cruise (a fraction of the sustainable
        top speed for the estimated friction, capped)."""
        return self.cruise_speed

    def loss_brake(self) -> ClosedLoopStrategy:
        """A camera loss brakes to rest on dead reckoning with this loop (brake.py)."""
        return self

    def begin(self, now: float, route: Route, est: Estimator, steps: np.ndarray) -> None:
        """Nothing to plan ahead: the loop re-plans from the estimate at every step."""

    def brake(self, now: float, est: Estimator, paths: PathConfig) -> Route:
        """The route to the braking point ahead, v^2 / (2 brake_decel) along the estimated
        velocity (3 mm at rest): the loop brakes and holds there."""
        v = est.velocity
        sp = math.hypot(v[0], v[1])
        d = sp * sp / (2.0 * self.cfg.brake_decel)
        p = est.position
        target = p + (v / sp * max(d, 0.003) if sp > 1e-6 else np.array([0.003, 0.0]))
        return build_route(
            np.array([p, target]),
            paths,
            self.cfg.brake_decel,
            self.cfg.cruise_speed_max,
            allow_point=True,
        )

    def after_step(self, direction: np.ndarray) -> None:
        pass

    def decide_step(self, ctx: StepContext) -> Decision:
        """Strategy interface: the status for this step (module docstring)."""
        est = ctx.est
        if self.cfg.adaptive_cruise:
            c = min(max(est.friction, 0.5 * self.friction_nominal), 2.0 * self.friction_nominal)
            self.set_cruise_for_friction(self.step_rate, c)
        v_des, a_ff = self.route_velocity(ctx)
        v_des = self.arena_guard(ctx.arena, est.position, v_des)
        idx = self.decide(est, v_des, ctx.steps, ctx.allowed, a_ff)
        speed = math.hypot(*est.velocity)
        vd = math.hypot(*v_des)
        cruise = min(self.cruise_speed, ctx.speed_limit)
        if ctx.stopping or vd < speed - 0.01 or vd < 0.95 * cruise:
            motion = (
                ProfilePhase.DECELERATE if speed > vd or ctx.stopping else ProfilePhase.ACCELERATE
            )
        else:
            motion = ProfilePhase.CRUISE if speed >= 0.9 * cruise else ProfilePhase.ACCELERATE
        return Decision(idx, motion, vd)

    def route_velocity(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray]:
        """Desired world velocity (m/s) and acceleration feed-forward (m/s^2) on the route,
        or toward a moving goal's predicted position."""
        cfg = self.cfg
        est = ctx.est
        p = est.position
        cruise = min(self.cruise_speed, ctx.speed_limit)
        if ctx.target_point is not None:
            d = ctx.target_point - p
            dist = math.hypot(d[0], d[1])
            mag = min(cruise, math.sqrt(2.0 * cfg.brake_decel * dist), self.k_stop * dist)
            v = ctx.target_velocity + (mag / dist * d if dist > 1e-9 else 0.0)
            nv = math.hypot(v[0], v[1])
            if nv > cfg.cruise_speed_max:
                v = v * (cfg.cruise_speed_max / nv)
            return v, np.zeros(2)
        pr = ctx.progress
        route = pr.route
        if pr.stop_index < len(route.stops) - 1:
            # near an intermediate stop (a sharp corner, a waypoint to stop at): straight at
            # it, as at a single goal (past a sharp tip the route's tangent points away)
            stop_xy = route.xy[route.index_at(pr.next_stop())]
            d = stop_xy - p
            dist = math.hypot(d[0], d[1])
            if (
                dist < ctx.off_path_distance
                and pr.next_stop() - pr.s < 2.0 * ctx.off_path_distance
            ):
                mag = min(cruise, math.sqrt(2.0 * cfg.brake_decel * dist), self.k_stop * dist)
                return (mag / dist * d if dist > 1e-9 else np.zeros(2)), np.zeros(2)
        s_rem = pr.next_stop() - pr.s_free
        speed = math.hypot(*est.velocity)
        # at least two samples ahead: at a stop made, the direction after it
        j = route.index_at(pr.s + max(speed * cfg.lookahead_time, 2.0 * ctx.spacing))
        t_la = route.tangent[j]
        mag = min(
            cruise,
            float(route.v_curve[j]),
            math.sqrt(2.0 * cfg.brake_decel * abs(s_rem)),
            self.k_stop * abs(s_rem),
        )
        e_ct = pr.cross_track
        if ctx.off_path_distance > 0 and abs(e_ct) > 0.25 * ctx.off_path_distance:
            # far off the route (pushed, or overshot a corner): return to it first
            f = (abs(e_ct) - 0.25 * ctx.off_path_distance) / (0.75 * ctx.off_path_distance)
            mag *= max(0.0, 1.0 - f)
        # back toward the nearest route point, across the route (along it, the speed law
        # above already acts): on a straight part -k_ct e_ct along the normal
        t = route.tangent[pr.index]
        back = self.k_cross * (pr.foot - p)
        back -= float(back @ t) * t
        nb = math.hypot(back[0], back[1])
        if nb > cfg.cross_speed_max:
            back *= cfg.cross_speed_max / nb
        along = math.copysign(mag, s_rem)
        if ctx.schedule is not None and not ctx.stopping and s_rem >= 0.0:
            # a space-time reservation: no farther along than its time law allows (it may
            # hold the ball, or back it up to where the reservation is)
            along = min(along, ctx.schedule.along_speed(ctx.now, pr.s))
        v_des = along * t_la + back
        k = float(route.kappa[j])
        a_ff = (mag * mag * k) * np.array([-t_la[1], t_la[0]]) if k != 0.0 else np.zeros(2)
        return v_des, a_ff

    def arena_guard(self, arena: Arena, p: np.ndarray, v_des: np.ndarray) -> np.ndarray:
        """v_des with its component toward each edge limited to what still brakes before it
        (min(sqrt(2 a_e c), k_stop c), c the clearance); outside an edge, at least k_stop c
        back in."""
        a = self.cfg.edge_brake_decel
        v = np.array(v_des, dtype=float)
        for c, n in zip(arena.edge_clearances(p), arena.normals, strict=True):
            if c >= 0.0:
                floor = -min(math.sqrt(2.0 * a * c), self.k_stop * c)
            else:
                floor = self.k_stop * -c
            vn = float(n @ v)
            if vn < floor:
                v += (floor - vn) * n
        return v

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
        """Index into MOTOR_MOVEMENT of the status to command now (desired velocity v_des
        m/s, acceleration feed-forward a_ff m/s^2; ``bounds``: other acceleration and COM
        bounds than the configured ones, e.g. the camera-loss brake's; ``a_des``: a desired
        acceleration m/s^2 given directly instead of the velocity loop's)."""
        cfg = self.cfg
        rb = self.robot
        lower = bounds is None and cfg.cruise_com_depth > 0.0
        if bounds is None:
            bounds = ComBounds(cfg.accel_max, cfg.com_max, cfg.com_z_target, cfg.weight_vertical)
        v = est.velocity
        a_cmd = self.k_velocity * (v_des - v) if a_des is None else np.array(a_des, dtype=float)
        if a_ff is not None:
            a_cmd = a_cmd + a_ff
        na = math.hypot(a_cmd[0], a_cmd[1])
        if na > bounds.accel_max:
            a_cmd *= bounds.accel_max / na
        c = est.friction
        h = (rb.inertia_contact * (a_cmd - est.disturbance) + c * v) / (
            rb.mass * rb.gravity * rb.R
        )
        nh = math.hypot(h[0], h[1])
        if nh > bounds.com_max:
            h *= bounds.com_max / nh
        self.h_target = h
        self.v_target = v_des
        z_target = bounds.com_z_target
        if lower:
            # holding a COM offset c fixed in the world while rolling at v needs the slew
            # (v / R) |c|: the depth may use what the horizontal offset leaves of it
            speed = math.hypot(v[0], v[1])
            nh = math.hypot(h[0], h[1])
            room = (self.slew * rb.R / speed) ** 2 - nh * nh if speed > 1e-6 else math.inf
            z_target -= min(cfg.cruise_com_depth, math.sqrt(max(room, 0.0)))
        # orientation at the end of this step (rolling on with the estimated velocity)
        R_next = rolling_rotation(v * self.dt, rb.R) @ est.R
        cb = rb.com_body(steps) + est.bias
        w0 = R_next @ cb  # (3,)
        W = R_next @ self._D  # (3, 81)
        ex = w0[0] + W[0] - h[0]
        ey = w0[1] + W[1] - h[1]
        ez = w0[2] + W[2] - z_target
        mean_off = (float(np.mean(steps)) - rb.step_mid + _MM_MEAN) * rb.step
        cost = (
            ex * ex
            + ey * ey
            + bounds.weight_vertical * ez * ez
            + cfg.weight_null * mean_off * mean_off
            + cfg.weight_motion * _MM_ACTIVE
        )
        cost = np.where(allowed, cost, np.inf)
        return int(np.argmin(cost))


def nominal_cruise(
    robot: RobotConstants, config: ClosedLoopConfig, step_rate: float, friction: float
) -> float:
    """The cruise speed, m/s: ``cruise_fraction`` of the sustainable top speed for the rolling
    resistance ``friction`` (N m s/rad), at most ``cruise_speed_max``."""
    v_sus = robot.sustainable_speed(step_rate, friction)
    return min(config.cruise_fraction * v_sus, config.cruise_speed_max)
