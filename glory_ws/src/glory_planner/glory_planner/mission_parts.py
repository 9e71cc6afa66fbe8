"""The parts of the in-process mission (mission.py), each ticked once per step (no ROS).

- `SimulatedCamera`: captures a fix at the camera rate (the tracker model: Gaussian noise, the
  stripe orientation with noise; or `RenderTracker`: glory_sim's renderer and glory_vision's
  tracker), delivers it ``latency_frames`` frames later stamped with its capture time, and
  plays the scripted blackouts and decoys;
- `GoalSender`: sends the goal at the first fix (a pose, a request, or a moving target
  streamed as /goal_pose), and keeps the mission's current goal and start line;
- `OnboardRobot`: the robot's side of the link: the planner's commands into glory_sim's
  model, and after the planner's death the microcontroller's rule (glory_sim's
  `OnboardStop`: the last stop sequence, then a hold), fed by the stop schedule;
- `TrackRecorder`: the ground truth and the estimate per step, for the result.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import math

from glory_common.rotations import matrix_to_quat_wxyz, quat_wxyz_to_matrix, rotvec_to_matrix
from glory_sim.model import Model
from glory_sim.onboard_stop import OnboardStop
import numpy as np

from .goals import GoalRequest
from .motor import is_valid_command
from .planner import Planner
from .stop_schedule import DelayedStopWorker

Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class CameraSpec:
    """The in-process camera (SI units, angles in rad)."""

    pos_noise: float = 0.002  # m, per axis (tracker model)
    rate: float = 30.0  # Hz
    latency_frames: int = 1
    orientation: bool = False  # deliver the stripe orientation (tracker model)
    orientation_noise: float = math.radians(2.0)  # rad
    tracker: str = 'model'  # 'model' (noise model) or 'render' (glory_sim renderer + glory_vision)


@dataclass(frozen=True)
class CircleTarget:
    """A moving goal on a circle (centre m, radius m, speed m/s), sent as /goal_pose at
    ``rate`` Hz from the first fix on."""

    cx: float
    cy: float
    radius: float
    speed: float
    rate: float = 10.0

    def at(self, t: float) -> np.ndarray:
        """Position (m) ``t`` s after the start."""
        a = self.speed * t / self.radius
        return np.array([self.cx + self.radius * math.cos(a), self.cy + self.radius * math.sin(a)])


class RenderTracker:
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

    def frame(
        self, model: Model, t: float, planner: Planner
    ) -> tuple[float, float, Quat | None, float] | None:
        """The fix of the frame at ``t``: (x m, y m, orientation or None, its confidence),
        None when the tracker found no ball."""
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
        return float(res.position[0]), float(res.position[1]), q, conf


@dataclass(frozen=True)
class Fix:
    """A camera fix in flight: delivered at ``t_deliver`` (s), stamped with its capture time,
    the centre (m), the stripe orientation (or None) and its confidence."""

    t_deliver: float
    stamp: float
    x: float
    y: float
    quat: Quat | None
    orientation_confidence: float


class SimulatedCamera:
    """Fixes of the true centre into the planner (module docstring)."""

    def __init__(self, spec: CameraSpec, model: Model, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self.frame_dt = 1.0 / spec.rate
        self.latency = spec.latency_frames * self.frame_dt
        self.next_frame = 0.0
        self.queue: deque[Fix] = deque()
        self.render = RenderTracker(model) if spec.tracker == 'render' else None
        self.blackout_until = -1.0
        self.decoy: tuple[float, float, float, float] | None = None  # (until, x, y, confidence)

    @property
    def frames_lost(self) -> int:
        """Rendered frames in which the tracker found no ball."""
        return self.render.lost if self.render is not None else 0

    def blackout(self, t: float, seconds: float) -> None:
        """Every fix captured in [t, t + seconds) is dropped."""
        self.blackout_until = t + seconds

    def start_decoy(self, t: float, seconds: float, x: float, y: float, confidence: float) -> None:
        """Every fix captured before t + seconds is replaced by one at (x, y) m of that
        position confidence, the orientation unknown (the tracker's stripeless disc)."""
        self.decoy = (t + seconds, x, y, confidence)

    def tick(self, t: float, model: Model, planner: Planner) -> None:
        """Capture a frame when one is due; deliver the fixes whose latency has passed."""
        if t >= self.next_frame - 1e-9:
            self._capture(t, model, planner)
            self.next_frame += self.frame_dt
        while self.queue and self.queue[0].t_deliver <= t + 1e-9:
            f = self.queue.popleft()
            if f.stamp < self.blackout_until and t < self.blackout_until + self.latency:
                continue
            zx, zy, q, conf, fix_conf = f.x, f.y, f.quat, f.orientation_confidence, 1.0
            if self.decoy is not None and f.stamp < self.decoy[0]:
                zx, zy, q, conf, fix_conf = self.decoy[1], self.decoy[2], None, 0.0, self.decoy[3]
            planner.on_pose(f.stamp, zx, zy, q, conf, t, confidence=fix_conf)

    def _capture(self, t: float, model: Model, planner: Planner) -> None:
        if self.render is not None:
            fix = self.render.frame(model, t, planner)
            if fix is not None:
                self.queue.append(Fix(t + self.latency, t, *fix))
            return
        spec, rng = self.spec, self.rng
        x, y = model.position
        zx = x + rng.normal(0.0, spec.pos_noise)
        zy = y + rng.normal(0.0, spec.pos_noise)
        q = None
        if spec.orientation:
            noise = rng.normal(0.0, spec.orientation_noise, 3)
            q = matrix_to_quat_wxyz(rotvec_to_matrix(noise) @ quat_wxyz_to_matrix(model.quat))
        self.queue.append(Fix(t + self.latency, t, zx, zy, q, 0.9 if q is not None else 0.0))


class GoalSender:
    """The mission's goal: sent at the first fix, streamed for a moving target, replaced by
    a scripted new goal; the start and the normal of the line it is judged against."""

    def __init__(
        self,
        goal: tuple[float, float],
        start: tuple[float, float],
        request: GoalRequest | None,
        target: CircleTarget | None,
    ) -> None:
        self.request = request
        self.target = target
        self.sent = False
        self.t_goal = math.nan  # s, when the goal was sent
        self.t_target0 = self.next_target = 0.0
        self.route: np.ndarray | None = None  # the planner's route when the goal was sent
        self.targets: list[np.ndarray] = []  # a moving goal's true position per step
        self.goal = np.asarray(goal, dtype=float)
        self.line(np.asarray(start, dtype=float))

    def line(self, start: np.ndarray) -> None:
        """Judge the cross-track against the line from ``start`` to the goal."""
        self.start = start
        line = self.goal - start
        self.length = float(np.hypot(*line))
        self.normal = (
            np.array([-line[1], line[0]]) / self.length if self.length > 1e-9 else np.zeros(2)
        )

    def new_goal(self, t: float, x: float, y: float, planner: Planner) -> None:
        """A scripted new goal preempts (judged from where its route starts)."""
        self.goal = np.array([x, y], dtype=float)
        planner.set_goal(self.goal[0], self.goal[1], 'map', t)
        self.line(planner.goals.start.copy())

    def tick(self, t: float, dt: float, planner: Planner) -> None:
        """Send the goal at the first fix; stream the moving target."""
        if not self.sent and planner.inputs.pose_ever:
            if self.request is not None:
                res = planner.start_goal(self.request, t)
                self.goal = np.asarray(self.request.points[-1], dtype=float)
            elif self.target is not None:
                self.goal = self.target.at(0.0)
                res = planner.set_goal(self.goal[0], self.goal[1], 'map', t)
                self.t_target0, self.next_target = t, t + 1.0 / self.target.rate
            else:
                res = planner.set_goal(self.goal[0], self.goal[1], 'map', t)
            assert res.accepted, res.reason
            self.sent = True
            self.route = planner.goals.route.xy.copy()
        elif self.target is not None and self.sent and t >= self.next_target - 1e-9:
            self.goal = self.target.at(t - self.t_target0)
            planner.set_goal(self.goal[0], self.goal[1], 'map', t)
            self.next_target += 1.0 / self.target.rate
        if self.target is not None and self.sent:
            self.targets.append(self.target.at(t + dt - self.t_target0))
        if self.sent and math.isnan(self.t_goal):
            self.t_goal = t


class OnboardRobot:
    """The planner's commands into the model (counted when they break a rule); after the
    planner's death the microcontroller's rule (module docstring). ``worker``: the stop
    schedule's stand-in, None without a death scripted (no sequence is kept)."""

    def __init__(
        self, model: Model, onboard: OnboardStop | None, worker: DelayedStopWorker | None
    ) -> None:
        self.model = model
        self.onboard = onboard
        self.worker = worker
        self.dead_at: float | None = None
        self.invalid = 0  # commands breaking no-reversal or the travel
        self.refusals: list[str] = []  # the model's first refusal

    def planner_dies(self, t: float) -> None:
        self.dead_at = t

    def tick(self, t: float, planner: Planner) -> None:
        """This step's status into the model: the planner's, or the onboard rule's."""
        model = self.model
        if self.dead_at is not None:
            status = self.onboard.next_status(t)
            if status is not None:
                model.apply_command(status)
            return
        p = model.params
        prev = planner.previous.copy()
        steps_before = planner.steps.copy()
        cmd = planner.step(t)
        if not is_valid_command(prev, cmd, steps_before, p.step_min, p.step_max):
            self.invalid += 1
        res = model.apply_command(tuple(int(c) for c in cmd))
        if not res.applied and not self.refusals:
            self.refusals.append(f't={t:.2f}: {res.reason}')
        if self.onboard is not None:
            self.onboard.on_command(t)
            self.worker.tick(t)

    def store(self, plan, t: float, computed: float) -> None:
        """A stop sequence reaches the robot at ``t`` s (None: cleared), computed from the
        snapshot at ``computed`` s (its age counts from then)."""
        self.onboard.store(plan.direction if plan is not None else (), t, computed)


@dataclass
class TrackRecorder:
    """Per step: the time, the true and the estimated centre, the phase, the speed; the
    largest orientation error (every 10 steps) and when the ball settled at the goal."""

    t: list[float] = field(default_factory=list)
    true_xy: list[tuple[float, float]] = field(default_factory=list)
    est_xy: list[tuple[float, float]] = field(default_factory=list)
    phase: list[int] = field(default_factory=list)
    speed: list[float] = field(default_factory=list)
    orientation_error_max: float = 0.0  # rad, between the estimated and the true orientation
    settled_since: float | None = None

    def tick(self, k: int, t: float, dt: float, model: Model, planner: Planner) -> None:
        pos = model.position
        self.t.append(t + dt)
        self.true_xy.append(pos)
        self.est_xy.append(tuple(planner.est.position))
        self.phase.append(planner.phase)
        if k % 10 == 0 and planner.est.initialised:
            E = planner.est.R @ quat_wxyz_to_matrix(model.quat).T
            ang = math.acos(max(-1.0, min(1.0, 0.5 * (float(np.trace(E)) - 1.0))))
            self.orientation_error_max = max(self.orientation_error_max, ang)
        v = model.velocity
        self.speed.append(math.hypot(v[0], v[1]))

    def settled(self, t: float, goal: np.ndarray, model: Model, hold_s: float) -> bool:
        """Within 1 cm of ``goal`` below 5 mm/s for ``hold_s`` s (the mission may end)."""
        pos, v = model.position, model.velocity
        d = math.hypot(pos[0] - goal[0], pos[1] - goal[1])
        if d < 0.01 and math.hypot(v[0], v[1]) < 0.005:
            self.settled_since = t if self.settled_since is None else self.settled_since
            return t - self.settled_since >= hold_s
        self.settled_since = None
        return False
