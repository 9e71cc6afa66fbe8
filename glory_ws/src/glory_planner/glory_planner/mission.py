"""In-process closed loop: glory_sim's dynamic model + a tracker model + the planner (no ROS).

The "camera" samples the simulated centre at the camera rate, adds Gaussian noise and
delivers each fix `latency_frames` frames later, stamped with its capture time (what the
tracker does). Optionally the stripe orientation is delivered too, with noise and a
confidence. The planner never sees the model's state otherwise.

Used by the tests (Sec. 6.2 mission, seeded disturbed goals) and bench/eval_missions.py.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

from glory_common.rotations import (
    matrix_to_quat_wxyz,
    quat_wxyz_from_axis_angle,
    quat_wxyz_multiply,
    quat_wxyz_to_matrix,
    rotvec_to_matrix,
)
from glory_sim.model import (
    Disturbances,
    Model,
    RobotParams,
    make_params,
    preset_quaternion,
)
from glory_sim.onboard_stop import OnboardStop
import numpy as np

from .goals import GoalRequest
from .motor import is_valid_command
from .planner import Planner, PlannerConfig
from .stop_sequence import renewal_periods


@dataclass(frozen=True)
class MissionSpec:
    """One mission of the in-process closed loop (SI units, angles in rad unless named)."""

    goal: tuple[float, float] = (1.6, 2.4)
    start: tuple[float, float] = (0.0, 0.0)
    duration: float = 25.0  # s simulated
    step_rate: float = 100.0
    quat0: tuple[float, float, float, float] = preset_quaternion('paper_6_1')
    steps0: tuple[int, int, int, int] | None = None
    heading_error: float = 0.0  # rad, planner's initial yaw error
    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, body frame (sim only)
    floor_max_slope: float = 0.0  # rad
    missed_step_prob: float = 0.0
    friction_factor: float = 1.0  # planner friction = factor * the simulator's
    pos_noise: float = 0.002  # m
    camera_rate: float = 30.0  # Hz
    latency_frames: int = 1
    orientation: bool = False  # deliver the stripe orientation
    orientation_noise: float = math.radians(2.0)  # rad
    level: str = 'static'
    tracker: str = 'model'  # 'model' (noise model) or 'render' (glory_sim renderer + glory_vision)
    strategy: str = 'closed_loop'
    seed: int = 0
    stop_when_settled: float = 3.0  # s after entering 1 cm and slow, stop early (0: never)
    # the goal as a request (waypoints, a path) instead of ``goal``; sent at the first pose
    request: GoalRequest | None = None
    # a moving goal: ('circle', cx, cy, radius m, speed m/s) sent as /goal_pose at
    # target_rate Hz from the first pose on
    target: tuple | None = None
    target_rate: float = 10.0
    # a uniform floor tilt (slope rad, downhill direction rad in map), glory_sim's constant
    # floor gradient (Disturbances.floor_slope): the arena-edge test's "1 deg toward the edge"
    floor_tilt: tuple[float, float] | None = None
    # scripted events (t s, action, *args): ('goal', x, y) preempts, ('stop',) calls stop,
    # ('blackout', seconds) drops every camera fix for that long, ('decoy', seconds, x, y,
    # confidence) replaces every fix for that long by one at (x, y) m of that confidence
    # (the tracker's stripeless disc), the orientation unknown, ('planner_dies',) stops the
    # planner for good: the robot then does what the microcontroller does (glory_sim's
    # OnboardStop: the last stop sequence, refreshed every stop_sequence_period while the
    # planner lived, runs after watchdog_timeout without commands, then a hold)
    events: tuple = ()
    watchdog_timeout: float = 0.3  # s, the microcontroller's (planner_dies)
    stop_max_age: float = 1.0  # s, the microcontroller's (planner_dies)
    stop_sequences: bool = True  # False: none is kept (planner_dies then only holds, as v1)
    # s: each stop sequence reaches the robot this long after its snapshot, predicted for it
    # (the node's computation time in a worker process; 0: at once)
    stop_compute_delay: float = 0.0


@dataclass
class MissionResult:
    t: np.ndarray
    true_xy: np.ndarray
    est_xy: np.ndarray
    phase: np.ndarray
    final_error: float
    max_cross_track: float
    time_to_2cm: float  # first time within 2 cm and staying within for the rest (s); inf
    first_2cm: float
    reached: bool
    invalid_commands: int
    refused: int
    top_speed: float
    extra: dict = field(default_factory=dict)


def disturbed_spec(seed: int, strategy: str = 'closed_loop', **over) -> MissionSpec:
    """A seeded random goal in the arena with all disturbances of issue 5 on."""
    rng = np.random.default_rng(seed)
    while True:
        goal = (float(rng.uniform(-0.3, 1.9)), float(rng.uniform(-0.3, 2.7)))
        if math.hypot(*goal) > 0.3:
            break
    az = rng.uniform(0.0, 2.0 * math.pi)
    el = rng.uniform(-1.0, 1.0)
    off = 0.003 * np.array(
        [math.cos(az) * math.sqrt(1 - el * el), math.sin(az) * math.sqrt(1 - el * el), el]
    )
    spec = MissionSpec(
        goal=goal,
        com_offset=tuple(float(v) for v in off),
        floor_max_slope=math.radians(0.5),
        missed_step_prob=0.01,
        heading_error=math.radians(float(rng.choice([-5.0, 5.0]))),
        friction_factor=float(rng.choice([0.5, 1.5])),
        seed=seed,
        strategy=strategy,
        duration=40.0,
    )
    return replace(spec, **over)


def run_mission(
    spec: MissionSpec,
    planner_config: PlannerConfig | None = None,
    params: RobotParams | None = None,
) -> MissionResult:
    """Run one mission closed loop through the tracker model; return the metrics."""
    p = params if params is not None else make_params()
    rng = np.random.default_rng(spec.seed + 1000)
    gradient = (0.0, 0.0)
    if spec.floor_tilt is not None:
        slope, downhill = spec.floor_tilt  # a plane falling toward the map direction downhill
        g = -math.tan(slope)
        gradient = (g * math.cos(downhill), g * math.sin(downhill))
    dist = Disturbances(
        com_offset=spec.com_offset,
        floor_max_slope=spec.floor_max_slope,
        missed_step_prob=spec.missed_step_prob,
        floor_slope=gradient,
    )
    model = Model(
        p,
        level=spec.level,
        position=spec.start,
        quat=spec.quat0,
        steps=spec.steps0,
        disturbances=dist,
        seed=spec.seed,
        dt=1.0 / spec.step_rate,
    )
    q_plan = quat_wxyz_multiply(
        quat_wxyz_from_axis_angle((0.0, 0.0, 1.0), spec.heading_error), spec.quat0
    )
    cfg = planner_config if planner_config is not None else PlannerConfig()
    cfg = replace(
        cfg,
        strategy=spec.strategy,
        step_rate=spec.step_rate,
        friction=spec.friction_factor * p.rolling_resistance,
        initial_steps=tuple(model.steps),
        initial_quat=tuple(q_plan),
    )
    planner = Planner(cfg, p)
    dt = 1.0 / spec.step_rate
    n = int(round(spec.duration * spec.step_rate))
    frame_dt = 1.0 / spec.camera_rate
    next_frame = 0.0
    queue: list[tuple[float, float, float, tuple | None]] = []
    latency = spec.latency_frames * frame_dt
    goal = np.asarray(spec.goal, dtype=float)
    start = np.asarray(spec.start, dtype=float)
    line = goal - start
    L = float(np.hypot(*line))
    nrm = np.array([-line[1], line[0]]) / L if L > 1e-9 else np.zeros(2)
    ts, true_xy, est_xy, phases = [], [], [], []
    invalid = 0
    refusals: list[str] = []
    ori_err_max = 0.0  # rad, largest angle between estimated and true orientation
    settled_since = None
    goal_sent = False
    routes: list[np.ndarray] = []  # the planner's route when the goal was sent
    targets: list[np.ndarray] = []  # a moving goal's true position per step
    t_target0 = next_target = 0.0
    t_goal = math.nan
    top_speed = 0.0
    vision = _Vision(model) if spec.tracker == 'render' else None
    events = sorted(spec.events, key=lambda e: e[0])
    blackout_until = -1.0
    decoy: tuple[float, float, float, float] | None = None  # (until, x, y, confidence)
    dies = any(e[1] == 'planner_dies' for e in events)
    onboard = OnboardStop(spec.watchdog_timeout, spec.stop_max_age) if dies else None
    next_stop = 0.0
    dead_at: float | None = None
    speeds: list[float] = []
    stop_plans: list = []  # (t, StopPlan | None) published while the planner lived
    pending: list = []  # (t, StopPlan | None) computed, not yet on the robot
    for k in range(n):
        t = k * dt
        while events and events[0][0] <= t + 1e-9:
            ev = events.pop(0)
            if ev[1] == 'goal':
                goal = np.array([ev[2], ev[3]], dtype=float)
                planner.set_goal(goal[0], goal[1], 'map', t)
                start = planner.start.copy()
                line = goal - start
                L = float(np.hypot(*line))
                nrm = np.array([-line[1], line[0]]) / L if L > 1e-9 else np.zeros(2)
            elif ev[1] == 'stop':
                planner.stop(t)
            elif ev[1] == 'blackout':
                blackout_until = t + float(ev[2])
            elif ev[1] == 'decoy':
                decoy = (t + float(ev[2]), float(ev[3]), float(ev[4]), float(ev[5]))
            elif ev[1] == 'planner_dies':
                dead_at = t
            else:
                raise ValueError(f'unknown mission event {ev!r}')
        # camera frame captured now, delivered `latency` later
        if t >= next_frame - 1e-9 and vision is not None:
            fix = vision.frame(model, t, planner)
            if fix is not None:
                queue.append((t + latency, t, *fix))
            next_frame += frame_dt
        elif t >= next_frame - 1e-9:
            x, y = model.position
            zx = x + rng.normal(0.0, spec.pos_noise)
            zy = y + rng.normal(0.0, spec.pos_noise)
            q = None
            if spec.orientation:
                noise = rng.normal(0.0, spec.orientation_noise, 3)
                q = matrix_to_quat_wxyz(rotvec_to_matrix(noise) @ quat_wxyz_to_matrix(model.quat))
            queue.append((t + latency, t, zx, zy, q))
            next_frame += frame_dt
        while queue and queue[0][0] <= t + 1e-9:
            _, stamp, zx, zy, q = queue.pop(0)
            if stamp < blackout_until and t < blackout_until + latency:
                continue
            if vision is not None:
                q, conf = q
            else:
                conf = 0.9 if q is not None else 0.0
            fix_conf = 1.0
            if decoy is not None and stamp < decoy[0]:
                zx, zy, q, conf, fix_conf = decoy[1], decoy[2], None, 0.0, decoy[3]
            planner.on_pose(stamp, zx, zy, q, conf, t, confidence=fix_conf)
        if not goal_sent and planner.pose_ever:
            if spec.request is not None:
                res = planner.start_goal(spec.request, t)
                goal = np.asarray(spec.request.points[-1], dtype=float)
            elif spec.target is not None:
                goal = _target(spec.target, 0.0)
                res = planner.set_goal(goal[0], goal[1], 'map', t)
                t_target0, next_target = t, t + 1.0 / spec.target_rate
            else:
                res = planner.set_goal(goal[0], goal[1], 'map', t)
            assert res.accepted, res.reason
            goal_sent = True
            routes.append(planner.route.xy.copy())
        elif spec.target is not None and goal_sent and t >= next_target - 1e-9:
            goal = _target(spec.target, t - t_target0)
            planner.set_goal(goal[0], goal[1], 'map', t)
            next_target += 1.0 / spec.target_rate
        if spec.target is not None and goal_sent:
            targets.append(_target(spec.target, t + dt - t_target0))
        if goal_sent and math.isnan(t_goal):
            t_goal = t
        if dead_at is not None:  # the robot on its own (the microcontroller's rule)
            status = onboard.next_status(t)
            if status is not None:
                model.apply_command(status)
        else:
            prev = planner.previous.copy()
            steps_before = planner.steps.copy()
            cmd = planner.step(t)
            if not is_valid_command(prev, cmd, steps_before, p.step_min, p.step_max):
                invalid += 1
            res_cmd = model.apply_command(tuple(int(c) for c in cmd))
            if not res_cmd.applied and not refusals:
                refusals.append(f't={t:.2f}: {res_cmd.reason}')
            if onboard is not None:
                onboard.on_command(t)
                if t >= next_stop - 1e-9:  # what the node publishes (and the robot stores)
                    delay = spec.stop_compute_delay
                    plan = planner.stop_sequence(delay) if spec.stop_sequences else None
                    pending.append((t + delay, plan))
                    stop_plans.append((t, plan))
                    sc = cfg.stop_sequence  # the node's timer skips while busy
                    next_stop = t + sc.stop_sequence_period * renewal_periods(sc, delay)
                while pending and pending[0][0] <= t + 1e-9:
                    _, plan = pending.pop(0)
                    onboard.store(plan.direction if plan is not None else (), t)
        model.step()
        pos = model.position
        ts.append(t + dt)
        true_xy.append(pos)
        est_xy.append(tuple(planner.est.position))
        phases.append(planner.phase)
        if k % 10 == 0 and planner.est.initialised:
            E = planner.est.R @ quat_wxyz_to_matrix(model.quat).T
            ang = math.acos(max(-1.0, min(1.0, 0.5 * (float(np.trace(E)) - 1.0))))
            ori_err_max = max(ori_err_max, ang)
        v = model.velocity
        speeds.append(math.hypot(v[0], v[1]))
        top_speed = max(top_speed, math.hypot(v[0], v[1]))
        d = math.hypot(pos[0] - goal[0], pos[1] - goal[1])
        if spec.stop_when_settled > 0 and dead_at is None:
            if d < 0.01 and math.hypot(v[0], v[1]) < 0.005:
                settled_since = t if settled_since is None else settled_since
                if t - settled_since >= spec.stop_when_settled:
                    break
            else:
                settled_since = None
    t_arr = np.asarray(ts)
    xy = np.asarray(true_xy)
    dists = np.hypot(xy[:, 0] - goal[0], xy[:, 1] - goal[1])
    outside = np.nonzero(dists > 0.02)[0]
    if len(outside) == 0:
        t2 = 0.0
    elif outside[-1] + 1 < len(dists):
        t2 = float(t_arr[outside[-1] + 1])
    else:
        t2 = math.inf
    inside = np.nonzero(dists <= 0.02)[0]
    first = float(t_arr[inside[0]]) if len(inside) else math.inf
    ct = np.abs((xy - start) @ nrm) if L > 1e-9 else np.zeros(len(xy))
    return MissionResult(
        t=t_arr,
        true_xy=xy,
        est_xy=np.asarray(est_xy),
        phase=np.asarray(phases),
        final_error=float(dists[-1]),
        max_cross_track=float(ct.max()),
        time_to_2cm=t2,
        first_2cm=first,
        reached=bool(dists[-1] <= 0.02),
        invalid_commands=invalid,
        refused=model.refused,
        top_speed=top_speed,
        extra={
            'bias_est': planner.est.bias.copy(),
            'friction_est': planner.est.friction,
            'disturbance_est': planner.est.disturbance.copy(),
            'orientation_error_max': ori_err_max,
            'orientation_used': planner.est.orientation_used,
            'orientation_rejected': planner.est.orientation_rejected,
            'frames_lost': vision.lost if vision is not None else 0,
            'first_refusal': refusals[0] if refusals else '',
            'route': routes[0] if routes else None,
            't_goal': t_goal,
            'targets': np.asarray(targets),
            'reached_time': planner.reached_time,
            'planner': planner,
            'model': model,
            'stop': _stop_figures(dead_at, t_arr, xy, np.asarray(speeds), onboard, stop_plans),
        },
    )


@dataclass(frozen=True)
class StopFigures:
    """How the ball came to rest after an event (ground truth; SI units)."""

    speed_at_event: float  # m/s
    time_to_rest: float  # s from the event to the first speed below rest_speed (inf: never)
    distance_to_rest: float  # m, largest displacement from the position at the event until rest
    drift_after_rest: float  # m, largest displacement from the rest point afterwards
    rest_speed: float = 0.01  # m/s


def stop_figures(r: MissionResult, t_event: float, rest_speed: float = 0.01) -> StopFigures:
    """Speed at ``t_event`` (s), time and distance to rest (speed < ``rest_speed`` m/s) and
    the drift after rest, from the mission's true track (issue 13's targets)."""
    v = np.hypot(*np.diff(r.true_xy, axis=0).T) / np.diff(r.t)
    t = r.t[1:]
    k = min(int(np.searchsorted(t, t_event)), len(t) - 1)
    rest = np.nonzero((t > t_event) & (v < rest_speed))[0]
    if not len(rest):
        return StopFigures(float(v[k]), math.inf, math.inf, math.inf, rest_speed)
    j = rest[0] + 1
    after = r.true_xy[j:] - r.true_xy[j]
    before = r.true_xy[k + 1 : j + 1] - r.true_xy[k + 1]
    return StopFigures(
        speed_at_event=float(v[k]),
        time_to_rest=float(t[rest[0]] - t_event),
        distance_to_rest=float(np.max(np.hypot(before[:, 0], before[:, 1]))),
        drift_after_rest=float(np.max(np.hypot(after[:, 0], after[:, 1]))),
        rest_speed=rest_speed,
    )


def _stop_figures(dead_at, t, xy, speed, onboard, plans) -> dict | None:
    """After 'planner_dies' (ground truth): the speed at death, the time (s after death) and
    distance (m from the death point) of the first rest (speed < 1 cm/s), the largest
    displacement after it (m), the onboard rule's counters and the stop plans' compute
    times (s)."""
    if dead_at is None:
        return None
    k0 = int(np.searchsorted(t, dead_at + 1e-9))
    p0 = xy[max(k0 - 1, 0)]
    rest = np.nonzero(speed[k0:] < 0.01)[0]
    out = {
        't_dead': dead_at,
        'speed_dead': float(speed[max(k0 - 1, 0)]),
        'counters': onboard.counters.as_dict(),
        'compute_s': [pl.compute_s for _, pl in plans if pl is not None],
        'cpu_s': [pl.cpu_s for _, pl in plans if pl is not None],
        'last_plan': plans[-1][1] if plans else None,
        'rest_time': math.inf,
        'rest_distance': math.inf,
        'after_rest': math.inf,
        'max_distance': float(np.max(np.hypot(*(xy[k0:] - p0).T))) if k0 < len(xy) else 0.0,
    }
    if len(rest):
        kr = k0 + int(rest[0])
        out['rest_time'] = float(t[kr] - dead_at)
        out['rest_distance'] = float(np.hypot(*(xy[kr] - p0)))
        out['after_rest'] = float(np.max(np.hypot(*(xy[kr:] - xy[kr]).T)))
    return out


def _target(spec: tuple, t: float) -> np.ndarray:
    """Position (m) of a scripted moving goal at t s after its start."""
    kind, cx, cy, r, v = spec
    if kind != 'circle':
        raise ValueError(f'unknown moving target {spec!r}')
    a = v * t / r
    return np.array([cx + r * math.cos(a), cy + r * math.sin(a)])


def route_deviation(xy: np.ndarray, route: np.ndarray) -> np.ndarray:
    """Distance (m) of each point of xy (N, 2) to the polyline ``route`` (M, 2)."""
    a, b = route[:-1], route[1:]
    ab = b - a
    L2 = np.maximum(np.einsum('ij,ij->i', ab, ab), 1e-18)
    out = np.empty(len(xy))
    for k in range(0, len(xy), 256):
        p = xy[k : k + 256, None, :]
        f = np.clip(np.einsum('nmj,mj->nm', p - a[None], ab) / L2[None], 0.0, 1.0)
        d = p - (a[None] + f[..., None] * ab[None])
        out[k : k + 256] = np.sqrt(np.min(np.einsum('nmj,nmj->nm', d, d), axis=1))
    return out


class _Vision:
    """The real camera path in-process: glory_sim's renderer draws the frame from the true
    state, glory_vision's tracker finds the ball and its stripes (both libraries, no ROS)."""

    def __init__(self, model: Model) -> None:
        from glory_sim.render import OverheadRenderer, RenderOptions
        from glory_vision.ball import load_ball
        from glory_vision.camera import load_camera
        from glory_vision.tracker import Tracker, load_tracker_options

        cam = load_camera()
        ball = load_ball()
        self.renderer = OverheadRenderer(cam, ball, RenderOptions())
        self.tracker = Tracker(cam, ball, load_tracker_options())
        self.R = model.params.shell_radius
        self.lost = 0
        self.frames = 0

    def frame(self, model: Model, t: float, planner: Planner):
        x, y = model.position
        img = self.renderer.render((x, y, self.R), quat_wxyz_to_matrix(model.quat))
        if self.frames % 30 == 0 and planner.est.initialised:
            # the planner's orientation resolves the stripes' symmetry (tracker prior topic)
            self.tracker.set_orientation_prior(planner.est.R)
        elif self.frames == 0:
            self.tracker.set_orientation_prior(planner.R0)
        self.frames += 1
        res = self.tracker.process(img, t)
        if res.position is None:
            self.lost += 1
            return None
        q = None
        conf = 0.0
        if res.orientation is not None and res.orientation_resolved:
            q = matrix_to_quat_wxyz(res.orientation)
            conf = float(res.orientation_confidence)
        return float(res.position[0]), float(res.position[1]), (q, conf)
