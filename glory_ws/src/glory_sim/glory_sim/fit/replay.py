"""Re-simulate a recorded mission with glory_sim's model: the replay plan and the rollouts.

`ReplayPlan.from_record(record, robot)` puts the recorded mission on the simulator's step grid
(dt = 1 / step rate): the moves each step executed (from ``/glory/weights`` when recorded:
exact, missed steps included; else the commands), the initial step counts and orientation,
and the tracked poses. `rollout(plan, params, start, ...)` integrates the model over a span
of steps from a given start state and returns the centre path on the step grid.

`FitParams` are the quantities the fit estimates. Two of them are not robot.yaml keys:

* camera latency L (s): a pose stamped s shows the robot at s - L (a camera stamped on
  arrival; the simulated tracker stamps the capture, L = 0);
* a constant floor slope (gradient dh/dx, dh/dy): the model's `Disturbances.floor_slope`
  (sim.yaml `floor_slope`; the model's `floor_max_slope` is a seeded sinusoidal field, which
  no fit can reproduce point by point).

Over 500 lines on purpose: the plan, the single rollout and the batched one are one
concern (the replay on the step grid: the same moves, start states and props); split, the
batch would import the plan's step-grid conventions back.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

from glory_common.rotations import (
    quat_wxyz_normalize,
    quat_wxyz_rotate,
    quat_wxyz_rotate_inverse,
)
import numpy as np

from glory_sim.model import Disturbances, Model, RobotParams, State, dynamics, preset_quaternion

from .bagio import FitInputError, MissionRecord


@dataclass(frozen=True)
class FitParams:
    """Robot and set-up parameters the fit estimates (SI units).

    com_offset: static COM offset, body frame, m (Disturbances.com_offset). rolling_resistance,
    spin_damping: N m s/rad (robot.yaml). missed_step_prob: fraction of accepted steps not
    executed. camera_latency: s (pose stamp - capture instant). floor_slope: constant floor
    gradient (dh/dx, dh/dy), dimensionless (= the slope angle in rad for small slopes).
    """

    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rolling_resistance: float = 0.77
    spin_damping: float = 0.1
    missed_step_prob: float = 0.0
    camera_latency: float = 0.0
    floor_slope: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def nominal(cls, robot: RobotParams) -> FitParams:
        """The robot file's values, no disturbance."""
        return cls(rolling_resistance=robot.rolling_resistance, spin_damping=robot.spin_damping)

    def robot(self, base: RobotParams) -> RobotParams:
        """`base` with this rolling resistance and spin damping."""
        return replace(
            base,
            rolling_resistance=max(self.rolling_resistance, 0.0),
            spin_damping=max(self.spin_damping, 0.0),
        )


def make_model(
    robot: RobotParams,
    fp: FitParams,
    *,
    position,
    quat,
    omega=(0.0, 0.0, 0.0),
    steps,
    level: str = 'static',
    dt: float = 0.01,
    seed: int | None = None,
    missed: bool = False,
) -> Model:
    """glory_sim's Model with `fp` applied (missed steps drawn only when `missed`)."""
    dist = Disturbances(
        com_offset=tuple(float(c) for c in fp.com_offset),
        missed_step_prob=float(fp.missed_step_prob) if missed else 0.0,
        floor_slope=(float(fp.floor_slope[0]), float(fp.floor_slope[1])),
    )
    return Model(
        fp.robot(robot),
        level=level,
        position=tuple(position),
        quat=tuple(quat),
        omega=tuple(omega),
        steps=tuple(int(s) for s in steps),
        disturbances=dist,
        seed=seed,
        dt=dt,
    )


@dataclass
class ReplayPlan:
    """A mission on the step grid: step k covers [t0 + k dt, t0 + (k+1) dt].

    moves: (N x 4) executed moves per step; commanded: (N x 4) the commands on the same grid;
    steps0: step counts at t0; quat0: orientation at t0 (w, x, y, z); pose_t, pose_xy: the
    track (s, m); exact_moves: True when the moves come from /glory/weights; dropped: the
    commands the simulator did not execute by kind (MissionRecord.dropped; None: not known).
    """

    t0: float
    dt: float
    moves: np.ndarray
    commanded: np.ndarray
    steps0: tuple[int, int, int, int]
    quat0: tuple[float, float, float, float]
    pose_t: np.ndarray
    pose_xy: np.ndarray
    exact_moves: bool
    notes: list[str] = field(default_factory=list)
    dropped: dict[str, int] | None = None

    @property
    def n_steps(self) -> int:
        return len(self.moves)

    def steps_at(self, k: int) -> tuple[int, int, int, int]:
        """Step counts at the start of step k."""
        if k <= 0:
            return self.steps0
        return tuple(int(v) for v in np.asarray(self.steps0) + self._cum[k - 1])  # type: ignore[return-value]

    def __post_init__(self) -> None:
        self._cum = np.cumsum(self.moves, axis=0)

    @classmethod
    def from_record(
        cls,
        rec: MissionRecord,
        robot: RobotParams,
        *,
        dt: float = 0.01,
        initial_orientation: str | tuple = 'paper_6_1',
        initial_steps: tuple[int, int, int, int] | None = None,
        until: float | None = None,
    ) -> ReplayPlan:
        """Put `rec` on the step grid from its first tracked pose (see the class docstring)."""
        notes: list[str] = []
        t_first = float(rec.pose_t[0])
        t_last = float(rec.pose_t[-1]) if until is None else min(float(rec.pose_t[-1]), until)
        # grid phase: the simulator steps on multiples of dt of its clock; commands carry them
        phase = float(np.median(np.mod(rec.cmd_t, dt))) if len(rec.cmd_t) else 0.0
        t0 = math.floor((t_first - phase) / dt + 1e-6) * dt + phase
        n = int(math.ceil((t_last - t0) / dt - 1e-6)) + 1
        if n < 2:
            raise FitInputError(f'{rec.path}: the track is shorter than one step')
        commanded = np.zeros((n, 4), dtype=int)
        k_cmd = np.round((rec.cmd_t - t0) / dt).astype(int)
        before = np.zeros(4, dtype=int)
        for k, c in zip(k_cmd, rec.cmd, strict=True):
            if k < 0:
                before += c
            elif k < n:
                commanded[k] = c
        if rec.has_weights:
            moves, steps0 = _executed_moves(rec, t0, dt, n, notes)
            exact = True
        else:
            moves = commanded.copy()
            if initial_steps is None:
                mid = 0.5 * (robot.travel_min + robot.travel_max)
                s_mid = round(mid / robot.step_length)
                initial_steps = (s_mid,) * 4
                notes.append(
                    'no /glory/weights: weights assumed at mid travel at the start, '
                    'missed steps not observable'
                )
            steps0 = tuple(int(a + b) for a, b in zip(initial_steps, before, strict=True))
            exact = False
        quat0 = _start_orientation(rec, initial_orientation)
        keep = (rec.pose_t >= t0) & (rec.pose_t <= t_last + 1e-9)
        return cls(
            t0=t0,
            dt=dt,
            moves=moves,
            commanded=commanded,
            steps0=steps0,  # type: ignore[arg-type]
            quat0=quat0,  # type: ignore[arg-type]
            pose_t=rec.pose_t[keep],
            pose_xy=rec.pose_xy[keep],
            exact_moves=exact,
            notes=notes,
            dropped=rec.dropped,
        )


def _executed_moves(
    rec: MissionRecord, t0: float, dt: float, n: int, notes: list[str]
) -> tuple[np.ndarray, tuple[int, ...]]:
    """The moves (n, 4) the steppers executed, from the weight states of `rec` on the step
    grid from `t0` (s, step `dt`), and the step counts at t0 (a note when there is no state
    before it)."""
    moves = np.zeros((n, 4), dtype=int)
    wt, ws = rec.weights_t, rec.weights_steps
    i0 = int(np.searchsorted(wt, t0 + 1e-6, side='right')) - 1
    if i0 < 0:
        i0 = 0
        notes.append('no weight state before the first pose: started from the first one')
    steps0 = tuple(int(v) for v in ws[i0])
    for i in range(i0 + 1, len(wt)):
        diff = ws[i] - ws[i - 1]
        if not diff.any():
            continue
        k_end = int(round((wt[i] - t0) / dt)) - 1  # the step that ended at wt[i]
        for m in range(4):
            d = int(diff[m])
            for j in range(abs(d)):
                k = k_end - j
                if 0 <= k < n:
                    moves[k, m] += int(math.copysign(1, d))
    return moves, steps0


def _start_orientation(rec: MissionRecord, initial_orientation: str | tuple) -> tuple:
    """The start quaternion (w, x, y, z): a preset name, the first tracked pose's ('track')
    or the quaternion given."""
    if initial_orientation == 'track':
        if rec.pose_quat is None:
            raise FitInputError(
                f'{rec.path}: --initial-orientation track, but the poses carry no full '
                'orientation (the tracker gave yaw only or none); give a preset'
            )
        return tuple(float(v) for v in rec.pose_quat[0])
    if isinstance(initial_orientation, str):
        return preset_quaternion(initial_orientation)
    return tuple(float(v) for v in initial_orientation)


@dataclass
class Rollout:
    """Model path on the step grid: t (n+1) s, xy (n+1 x 2) m, spin (n+1) rad/s (world z),
    and the state at the end (for chaining); steps: (n x 4) step counts after each step."""

    t: np.ndarray
    xy: np.ndarray
    spin: np.ndarray
    end: State
    mark: State | None = None
    steps: np.ndarray | None = None


def rollout(
    plan: ReplayPlan,
    robot: RobotParams,
    fp: FitParams,
    k0: int,
    k1: int,
    position,
    velocity,
    quat,
    spin: float = 0.0,
    level: str = 'static',
    missed_seed: int | None = None,
    mark: int | None = None,
) -> Rollout:
    """Integrate steps k0..k1-1 from the state at step k0 (centre `position` m, `velocity`
    m/s, orientation `quat`, spin rad/s about world z) with the plan's executed moves (or the
    commands thinned by fp.missed_step_prob when `missed_seed` is given). `mark`: also keep
    the state after that many steps (Rollout.mark)."""
    R = robot.shell_radius
    omega = (-velocity[1] / R, velocity[0] / R, spin)
    m = make_model(
        robot,
        fp,
        position=position,
        quat=quat,
        omega=omega,
        steps=plan.steps_at(k0),
        level=level,
        dt=plan.dt,
        seed=missed_seed,
        missed=missed_seed is not None,
    )
    n = k1 - k0
    xy = np.empty((n + 1, 2))
    wz = np.empty(n + 1)
    xy[0] = m.position
    wz[0] = spin
    src = plan.moves if missed_seed is None else plan.commanded
    rows = src[k0:k1].tolist()
    marked = m.state if mark == 0 else None
    steps = np.empty((n, 4), dtype=int)
    for i, c in enumerate(rows):
        if c[0] or c[1] or c[2] or c[3]:
            m.apply_command(c)
        m.advance()
        steps[i] = m.steps
        x, y = m.position
        xy[i + 1, 0] = x
        xy[i + 1, 1] = y
        if i % 10 == 9:
            wz[i - 9 : i + 1] = m.omega[2]
        if mark is not None and i + 1 == mark:
            marked = m.state
    wz[n - n % 10 :] = m.omega[2]
    t = plan.t0 + plan.dt * np.arange(k0, k1 + 1)
    return Rollout(t, xy, wz, m.state, marked, steps)


@dataclass(frozen=True)
class RolloutStart:
    """One rollout of a batch: steps k0..k1-1 from centre `position` (m), `velocity` (m/s),
    orientation `quat`, `spin` (rad/s, world z), with the parameters `fp`; `mark`: also keep
    the state after that many steps (see `rollout`)."""

    k0: int
    k1: int
    position: tuple[float, float]
    velocity: tuple[float, float]
    quat: tuple[float, float, float, float]
    spin: float
    fp: FitParams
    mark: int | None = None


def rollout_batch(
    plan: ReplayPlan,
    robot: RobotParams,
    starts: list[RolloutStart],
    steps: dict[tuple[int, int], np.ndarray],
    props: dict[tuple[int, int], np.ndarray] | None = None,
) -> list[Rollout]:
    """`rollout` (static level, the plan's executed moves) of every start at once: the model's
    `dynamics.rkmk4_array` steps all of them together, elementwise over numpy arrays (the
    same equations and tableau; equal to `rollout` to round-off).

    steps[(k0, k1)]: the step counts after each step of that span (`Rollout.steps` of a
    `rollout` over it: the weights follow the moves the stepper accepted, whatever the
    dynamic parameters), so the weights need no re-simulation here. props: a cache of each
    span's mass properties (filled here; pass the same dict again with the same `steps`)."""
    if not starts:
        return []
    R = robot.shell_radius
    dt = plan.dt
    P, g, x0, cr, cs, n = _batch_inputs(plan, robot, starts, steps, {} if props is None else props)
    L = int(n.max())
    X = np.empty((L + 1, 9, len(starts)))
    X[0] = x0
    x = tuple(x0)
    gt = tuple(g)
    for j in range(L):
        x = dynamics.rkmk4_array(x, dt, tuple(P[j]), gt, R, cr, cs)
        X[j + 1] = x
    return _batch_rollouts(plan, robot, starts, steps, X, n)


def _batch_inputs(
    plan: ReplayPlan,
    robot: RobotParams,
    starts: list[RolloutStart],
    steps: dict[tuple[int, int], np.ndarray],
    props: dict[tuple[int, int], np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The batch's arrays: mass properties per step P (L, 10, B) (the span's, with the
    start's COM offset; held after its end), gravity g (3, B), start states x0 (9, B),
    rolling resistance and spin damping (B,) each, and the span lengths n (B,)."""
    R = robot.shell_radius
    ref = Model(robot, level='static', dt=plan.dt)  # no disturbance: the weights' props only
    for st in starts:
        key = (st.k0, st.k1)
        if key not in props:
            ds = steps[key] * robot.step_length
            props[key] = np.array([ref.props(d) for d in ds.tolist()])
    n = np.array([st.k1 - st.k0 for st in starts])
    L, B = int(n.max()), len(starts)
    P = np.empty((L, 10, B))
    gravity: dict[tuple[float, float], tuple[float, float, float]] = {}
    g = np.empty((3, B))
    x0 = np.empty((9, B))
    cr, cs = np.empty(B), np.empty(B)
    for b, st in enumerate(starts):
        pr = props[(st.k0, st.k1)]
        P[: n[b], :, b] = pr
        P[n[b] :, :, b] = pr[-1]
        P[:, 1:4, b] += np.asarray(st.fp.com_offset) * ref.params.total_mass
        slope = (float(st.fp.floor_slope[0]), float(st.fp.floor_slope[1]))
        if slope not in gravity:
            gravity[slope] = make_model(
                robot,
                replace(st.fp, com_offset=(0.0, 0.0, 0.0)),
                position=st.position,
                quat=st.quat,
                steps=plan.steps_at(st.k0),
                dt=plan.dt,
            ).gravity_at(*st.position)
        g[:, b] = gravity[slope]
        rb = st.fp.robot(robot)
        cr[b], cs[b] = rb.rolling_resistance, rb.spin_damping
        q = quat_wxyz_normalize(st.quat)
        omega = (-st.velocity[1] / R, st.velocity[0] / R, st.spin)
        x0[:, b] = (st.position[0], st.position[1], *q, *quat_wxyz_rotate_inverse(q, omega))
    return P, g, x0, cr, cs, n


def _batch_rollouts(
    plan: ReplayPlan,
    robot: RobotParams,
    starts: list[RolloutStart],
    steps: dict[tuple[int, int], np.ndarray],
    X: np.ndarray,
    n: np.ndarray,
) -> list[Rollout]:
    """The `Rollout` of each start from the batch's states X (L + 1, 9, B)."""
    dt = plan.dt
    qw, qx, qy, qz = X[:, 2], X[:, 3], X[:, 4], X[:, 5]
    wz = (
        2.0 * (qx * qz - qw * qy) * X[:, 6]
        + 2.0 * (qy * qz + qw * qx) * X[:, 7]
        + (1.0 - 2.0 * (qx * qx + qy * qy)) * X[:, 8]
    )

    def state(b: int, j: int) -> State:
        st = steps[(starts[b].k0, starts[b].k1)]
        counts = plan.steps_at(starts[b].k0) if j == 0 else tuple(int(c) for c in st[j - 1])
        xs = X[j, :, b].tolist()
        q = tuple(xs[2:6])
        return State(
            t=j * dt,
            position=(xs[0], xs[1]),
            quat=q,
            omega=quat_wxyz_rotate(q, xs[6:9]),
            steps=counts,
            weight_positions=tuple(c * robot.step_length for c in counts),
        )

    out = []
    for b, st in enumerate(starts):
        nb = int(n[b])
        t = plan.t0 + dt * np.arange(st.k0, st.k1 + 1)
        mark = state(b, st.mark) if st.mark is not None and st.mark <= nb else None
        out.append(
            Rollout(
                t,
                X[: nb + 1, :2, b].copy(),
                wz[: nb + 1, b].copy(),
                state(b, nb),
                mark,
                steps[(st.k0, st.k1)],
            )
        )
    return out


def sample(ro: Rollout, stamps: np.ndarray, latency: float) -> tuple[np.ndarray, np.ndarray]:
    """Model centre (x, y) at each pose stamp (the instant stamp - latency) and its velocity."""
    tau = stamps - latency
    x = np.interp(tau, ro.t, ro.xy[:, 0])
    y = np.interp(tau, ro.t, ro.xy[:, 1])
    vx = np.gradient(ro.xy[:, 0], ro.t)
    vy = np.gradient(ro.xy[:, 1], ro.t)
    v = np.column_stack([np.interp(tau, ro.t, vx), np.interp(tau, ro.t, vy)])
    return np.column_stack([x, y]), v


def track_velocity(t: np.ndarray, xy: np.ndarray, t_at: float, window: float = 0.3):
    """Position and velocity of the track at t_at from a local line fit over `window` s."""
    sel = (t >= t_at - 1e-9) & (t <= t_at + window)
    if sel.sum() < 3:
        i = int(np.argmin(np.abs(t - t_at)))
        return xy[i].copy(), np.zeros(2)
    tt = t[sel] - t_at
    A = np.column_stack([np.ones_like(tt), tt])
    coef, *_ = np.linalg.lstsq(A, xy[sel], rcond=None)
    return coef[0], coef[1]


def initial_state(
    plan: ReplayPlan,
    robot: RobotParams,
    fp: FitParams,
    window: float = 1.0,
    level: str = 'static',
) -> tuple[np.ndarray, np.ndarray]:
    """Centre position and velocity at the plan's start that make the model (with `fp`) follow
    the track's first `window` s best: a 4-parameter least squares (two Gauss-Newton steps,
    the velocity columns by forward differences), at rest unless the track insists on a
    velocity. A velocity guessed from the noisy track would drift a whole open-loop
    prediction (a mm/s becomes centimetres in 10 s)."""
    sel = plan.pose_t <= plan.t0 + window
    if sel.sum() < 4:
        return track_velocity(plan.pose_t, plan.pose_xy, plan.t0)
    k1 = min(int(math.ceil((window + 0.2) / plan.dt)), plan.n_steps)
    t, obs = plan.pose_t[sel], plan.pose_xy[sel]
    x = np.array([*obs[:3].mean(axis=0), 0.0, 0.0])

    def resid(x: np.ndarray) -> np.ndarray:
        ro = rollout(plan, robot, fp, 0, k1, x[:2], x[2:], plan.quat0, 0.0, level)
        return (obs - sample(ro, t, fp.camera_latency)[0]).reshape(-1)

    for _ in range(2):
        r = resid(x)
        J = np.zeros((len(r), 4))
        J[0::2, 0] = -1.0
        J[1::2, 1] = -1.0
        for c in (2, 3):
            xc = x.copy()
            xc[c] += 1e-3
            J[:, c] = (resid(xc) - r) / 1e-3
        x = x + np.linalg.lstsq(J, -r, rcond=None)[0]
    # at rest unless the data insist: the velocity must lower the cost by more than the 99 %
    # point of chi-square with 2 degrees of freedom (a guessed velocity drifts a prediction)
    r1 = resid(x)
    s2 = float(r1 @ r1) / max(len(r1) - 4, 1)
    rest = np.array([*x[:2], 0.0, 0.0])
    r0 = resid(rest)
    rest[:2] += r0.reshape(-1, 2).mean(axis=0)
    r0 = resid(rest)
    if (float(r0 @ r0) - float(r1 @ r1)) / max(s2, 1e-12) < 9.21:
        return rest[:2], rest[2:]
    return x[:2], x[2:]
