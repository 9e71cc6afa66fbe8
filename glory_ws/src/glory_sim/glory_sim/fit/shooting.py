"""The fit's problem: multiple shooting of the model's path against the track.

The mission is cut into segments of `segment_s` seconds. Each segment starts from its own
centre position and velocity (nuisance parameters, initialised from the track), its own start
orientation (a correction of the chained reference) and start spin (a correction of the chained
spin), tied to the previous segment's end state by continuity residuals, so that an error of
the open loop cannot grow for longer than one segment and the fit stays near-linear; the global
parameters (COM offset, rolling resistance, spin damping, camera latency, floor slope) are
shared by all segments. Residuals: tracked minus model centre at each pose stamp, in mm; the
joins' continuity; a weak prior around the robot file's values (see identify.py).

The Jacobian is block-exact: forward differences (one rollout per dynamic global parameter,
six per segment for its velocity, orientation and spin), analytic for the position and latency
columns. The solver that iterates on this problem is `solver.fit_plan`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math

from glory_common.rotations import (
    quat_wxyz_from_axis_angle,
    quat_wxyz_from_rotvec,
    quat_wxyz_multiply,
)
import numpy as np

from glory_sim.model import RobotParams

from .identify import N_G, PRIOR_STD
from .replay import (
    FitParams,
    ReplayPlan,
    Rollout,
    RolloutStart,
    rollout,
    rollout_batch,
    sample,
    track_velocity,
)

FD_STEP = np.array([0.3, 0.3, 0.3, 0.03, 0.1, 0.0, 0.3, 0.3])
LAT = 5  # index of the latency (analytic column)
POSE_OFFSET = 0.15  # s: a segment's poses start this long after its start (latency room)


# unmodelled acceleration (white, m/s^2/sqrt(Hz)) the continuity of position and velocity
# between segments allows: 0.1 mm/s^2/sqrt(Hz) is a floor level to ~0.01 deg between the
# fitted constant slope and the track (over a 2.5 s segment: 0.16 mm/s, 0.23 mm)
PROCESS_NOISE = 1e-4


def join_tolerances(process_noise: float, segment_s: float) -> tuple[float, float]:
    """Position (mm) and velocity (mm/s) std of a join: a velocity random walk of
    `process_noise` m/s^2/sqrt(Hz) integrated over one segment."""
    q = process_noise * 1e3
    return q * segment_s**1.5 / math.sqrt(3.0), q * math.sqrt(segment_s)


def to_vector(fp: FitParams, nominal: FitParams) -> np.ndarray:
    """FitParams -> scaled global vector (see GLOBAL_NAMES)."""
    return np.array(
        [
            fp.com_offset[0] * 1e3,
            fp.com_offset[1] * 1e3,
            fp.com_offset[2] * 1e3,
            fp.rolling_resistance / nominal.rolling_resistance,
            fp.spin_damping / nominal.spin_damping,
            fp.camera_latency * 100.0,
            fp.floor_slope[0] * 1e3,
            fp.floor_slope[1] * 1e3,
        ]
    )


def from_vector(g: np.ndarray, nominal: FitParams, missed: float = 0.0) -> FitParams:
    """Scaled global vector -> FitParams."""
    return FitParams(
        com_offset=(g[0] * 1e-3, g[1] * 1e-3, g[2] * 1e-3),
        rolling_resistance=max(g[3], 1e-3) * nominal.rolling_resistance,
        spin_damping=max(g[4], 1e-3) * nominal.spin_damping,
        missed_step_prob=missed,
        camera_latency=g[5] * 0.01,
        floor_slope=(g[6] * 1e-3, g[7] * 1e-3),
    )


@dataclass
class Segment:
    k0: int
    k1: int  # rollout end (includes the latency room)
    poses: np.ndarray  # indices into the plan's poses


# per segment: x, y [mm], vx, vy [mm/s], orientation correction [mrad] (3), spin correction
# [mrad/s] (to the chained start spin)
N_S = 8
S_PRIOR = np.array([20.0, 20.0, 100.0, 100.0])  # weak prior of x, y, vx, vy around the track
Q0_PRIOR = 20.0  # mrad: the initial orientation (a preset or the stripes) is known to this
Q_JOIN = 3.0  # mrad: orientation continuity between segments (rolling by the join's gap)
# spin (yaw rate) continuity between segments, and the first segment's start spin (from
# rest), mrad/s: the spin is a shooting variable like the orientation (carried unfitted, its
# dependence on the globals through the chain was missing from the Jacobian: a biased
# fixed point in the directions a lean turns the ball, bench_fit's Sec. 6.2 combinations)
W_JOIN = 0.3
W0_PRIOR = 5.0
N_J = 8  # continuity residuals per join: orientation (3), position (2), velocity (2), spin


FD_S = np.array([0.0, 0.0, 2.0, 2.0, 2.0, 2.0, 2.0, 1.0])


def _small_angle(q) -> np.ndarray:
    """Rotation vector (mrad) of a quaternion close to identity (2 x its vector part)."""
    sgn = 1.0 if q[0] >= 0.0 else -1.0
    return np.array([q[1], q[2], q[3]]) * (2000.0 * sgn)


class ShootingProblem:
    """Segments, parameters x = [globals (N_G), segments (n_seg x N_S)] and residuals.

    Every segment is rolled out independently from its own start state (its centre position
    and velocity, its start orientation = exp(theta) * q_ref, its start spin = the chained
    spin + a correction), so the Jacobian is block-exact; orientation and spin are tied across
    the joins by the continuity residuals (the predecessor's end orientation, rolled by the
    positional gap of the join, against the start orientation, weighted by Q_JOIN; the end
    spin against the start spin, by W_JOIN).
    """

    def __init__(
        self,
        plan: ReplayPlan,
        robot: RobotParams,
        nominal: FitParams,
        segment_s: float,
        pos_noise_mm: float,
        level: str,
        process_noise: float = PROCESS_NOISE,
    ) -> None:
        self.plan, self.robot, self.nominal, self.level = plan, robot, nominal, level
        self.sigma = pos_noise_mm
        n = plan.n_steps
        seg_n = max(int(round(segment_s / plan.dt)), 50)
        self.join_mm, self.join_mmps = join_tolerances(process_noise, seg_n * plan.dt)
        room = int(math.ceil(POSE_OFFSET / plan.dt)) + 2
        starts = list(range(0, n, seg_n))
        if len(starts) > 1 and n - starts[-1] < seg_n // 2:
            starts.pop()  # a short tail joins the previous segment
        self.segments: list[Segment] = []
        t = plan.pose_t
        for i, k0 in enumerate(starts):
            k_next = starts[i + 1] if i + 1 < len(starts) else n
            a = plan.t0 + k0 * plan.dt + POSE_OFFSET
            b = plan.t0 + k_next * plan.dt + POSE_OFFSET
            idx = np.nonzero((t >= a) & (t < b))[0]
            self.segments.append(Segment(k0, min(k_next + room, n), idx))
        self.n_seg = len(self.segments)
        self.marks = [
            (self.segments[i + 1].k0 - s.k0) if i + 1 < self.n_seg else None
            for i, s in enumerate(self.segments)
        ]
        self.rollouts = 0.0
        s0 = []
        for seg in self.segments:
            p, v = track_velocity(t, plan.pose_xy, plan.t0 + seg.k0 * plan.dt)
            s0.append([p[0] * 1e3, p[1] * 1e3, v[0] * 1e3, v[1] * 1e3, 0.0, 0.0, 0.0, 0.0])
        self.s_init = np.array(s0)
        self.m = sum(len(s.poses) for s in self.segments)
        self.q_ref = [tuple(plan.quat0)] * self.n_seg
        self.spin0 = [0.0] * self.n_seg
        self.steps: dict[tuple[int, int], np.ndarray] = {}  # weights per span, for batches
        self.props: dict[tuple[int, int], np.ndarray] = {}  # and their mass properties
        self.g_prior = np.zeros(N_G)

    def chain_references(self, g: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Set each segment's reference orientation by rolling out the chain (predecessor's
        end orientation) with x = (g, s); returns s with the orientation corrections zeroed."""
        fp = from_vector(g, self.nominal)
        s = s.copy()
        q = tuple(self.plan.quat0)
        spin = 0.0
        for i in range(self.n_seg):
            if i == 0:
                self.q_ref[0] = tuple(self.plan.quat0)
                q = self.start_quat(0, s[0])
            else:
                self.q_ref[i] = q
                s[i, 4:] = 0.0
            self.spin0[i] = spin
            ro = self._roll(fp, i, s[i], q)
            if ro.mark is not None:
                gap = (
                    s[i + 1, :2] * 1e-3 - np.asarray(ro.mark.position)
                    if i + 1 < self.n_seg
                    else np.zeros(2)
                )
                q = roll_onto(ro.mark.quat, gap, self.robot.shell_radius)
                spin = ro.mark.omega[2]
        return s

    def start_quat(self, i: int, si) -> tuple:
        return quat_wxyz_multiply(
            quat_wxyz_from_rotvec(tuple(float(c) * 1e-3 for c in si[4:7])), self.q_ref[i]
        )

    def _start(self, fp: FitParams, i: int, si, quat=None) -> RolloutStart:
        seg = self.segments[i]
        return RolloutStart(
            seg.k0,
            seg.k1,
            (float(si[0]) * 1e-3, float(si[1]) * 1e-3),
            (float(si[2]) * 1e-3, float(si[3]) * 1e-3),
            self.start_quat(i, si) if quat is None else tuple(quat),
            self.spin0[i] + float(si[7]) * 1e-3,
            fp,
            self.marks[i],
        )

    def _roll(self, fp: FitParams, i: int, si, quat=None) -> Rollout:
        return self._roll_start(self._start(fp, i, si, quat))

    def _roll_start(self, st: RolloutStart) -> Rollout:
        """One rollout with the model itself (`Model.step`); keeps its weights' step counts
        for the batches."""
        self.rollouts += (st.k1 - st.k0) / max(self.plan.n_steps, 1)
        ro = rollout(
            self.plan,
            self.robot,
            st.fp,
            st.k0,
            st.k1,
            st.position,
            st.velocity,
            st.quat,
            st.spin,
            self.level,
            mark=st.mark,
        )
        self.steps[(st.k0, st.k1)] = ro.steps
        return ro

    def batch(self, starts: list[RolloutStart]) -> list[Rollout]:
        """Roll out `starts` together (`rollout_batch`, static level; the complete level one
        by one with the model)."""
        if self.level != 'static' or any((st.k0, st.k1) not in self.steps for st in starts):
            return [self._roll_start(st) for st in starts]
        self.rollouts += sum(st.k1 - st.k0 for st in starts) / max(self.plan.n_steps, 1)
        return rollout_batch(self.plan, self.robot, starts, self.steps, self.props)

    def run(self, g: np.ndarray, s: np.ndarray, only: int | None = None) -> list:
        """Roll out every segment (or only segment `only`; the others are None)."""
        fp = from_vector(g, self.nominal)
        idx = list(range(self.n_seg)) if only is None else [only]
        out: list = [None] * self.n_seg
        for i, ro in zip(idx, self.batch([self._start(fp, i, s[i]) for i in idx]), strict=True):
            out[i] = ro
        return out

    def seg_residual(self, g: np.ndarray, i: int, ro: Rollout) -> tuple[np.ndarray, np.ndarray]:
        """Data residuals (mm / sigma, pose-major x, y) of segment i and model velocities."""
        seg = self.segments[i]
        if not len(seg.poses):
            return np.zeros(0), np.zeros((0, 2))
        xy, v = sample(ro, self.plan.pose_t[seg.poses], g[LAT] * 0.01)
        return ((self.plan.pose_xy[seg.poses] - xy) * 1e3 / self.sigma).reshape(-1), v

    def join_residual(self, i: int, mark, s: np.ndarray) -> np.ndarray:
        """Continuity at the join of segments i and i+1: orientation (mrad / Q_JOIN), start
        position and velocity of i+1 against i's end state (mm / join_mm, mm/s / join_mmps)."""
        gap = s[i + 1, :2] * 1e-3 - np.asarray(mark.position)
        expect = roll_onto(mark.quat, gap, self.robot.shell_radius)
        q = self.start_quat(i + 1, s[i + 1])
        w, x, y, z = expect
        rel = quat_wxyz_multiply(q, (w, -x, -y, -z))
        R = self.robot.shell_radius
        v_end = np.array([mark.omega[1] * R, -mark.omega[0] * R]) * 1e3  # rolling, mm/s
        return np.concatenate(
            [
                _small_angle(rel) / Q_JOIN,
                gap * 1e3 / self.join_mm,
                (s[i + 1, 2:4] - v_end) / self.join_mmps,
                [(self.spin0[i + 1] + s[i + 1, 7] * 1e-3 - mark.omega[2]) * 1e3 / W_JOIN],
            ]
        )

    def residuals(self, g: np.ndarray, s: np.ndarray, ros: list):
        """(data residuals per segment, velocities per segment, join residuals per join)."""
        res, vel = [], []
        for i, ro in enumerate(ros):
            r, v = self.seg_residual(g, i, ro)
            res.append(r)
            vel.append(v)
        joins = [self.join_residual(i, ros[i].mark, s) for i in range(self.n_seg - 1)]
        return res, vel, joins

    def full(self, g: np.ndarray, s: np.ndarray, res: list, joins: list) -> np.ndarray:
        data = np.concatenate(res) if res else np.zeros(0)
        prior = (g - self.g_prior) / PRIOR_STD
        sp = ((s[:, :4] - self.s_init[:, :4]) / S_PRIOR).reshape(-1)
        q0 = np.append(s[0, 4:7] / Q0_PRIOR, s[0, 7] / W0_PRIOR)
        jn = np.concatenate(joins) if joins else np.zeros(0)
        return np.concatenate([data, jn, prior, sp, q0])

    def n_params(self) -> int:
        return N_G + N_S * self.n_seg

    def jacobian(self, g, s, ros, res, vel, joins) -> np.ndarray:
        """Forward differences (analytic for positions and latency), block-exact: the data
        and join rows, then the prior rows."""
        cols = _Columns(self, ros, res, joins)
        done = self._perturbed_rollouts(g, s)
        for k in range(N_G):
            if k == LAT:
                # r = obs - x(s - L): dr/dL = v(s - L); L = 0.01 g
                cols.J[: cols.m_d, k] = (
                    np.concatenate([v.reshape(-1) for v in vel]) * 10.0 / self.sigma
                )
                continue
            gk = g.copy()
            gk[k] += FD_STEP[k]
            ros_k = [done[(k, i)] for i in range(self.n_seg)]
            rk = np.concatenate([self.seg_residual(gk, i, ro)[0] for i, ro in enumerate(ros_k)])
            cols.J[: cols.m_d, k] = (rk - np.concatenate(res)) / FD_STEP[k]
            cols.put_joins(k, ros_k, s, None)
            cols.J[cols.m_d :, k] /= FD_STEP[k]
        for i in range(self.n_seg):
            self._segment_columns(cols, i, g, s, done)
        return np.vstack([cols.J, self._prior_rows()])

    def _perturbed_rollouts(self, g: np.ndarray, s: np.ndarray) -> dict[tuple[int, int], Rollout]:
        """Every perturbed rollout in one batch: each dynamic global over all segments (key
        (k, i)), each segment's velocity, orientation and spin over that segment (key
        (N_G + c, i))."""
        starts, keys = [], []
        for k in range(N_G):
            if k == LAT:
                continue
            gk = g.copy()
            gk[k] += FD_STEP[k]
            fpk = from_vector(gk, self.nominal)
            for i in range(self.n_seg):
                starts.append(self._start(fpk, i, s[i]))
                keys.append((k, i))
        fp = from_vector(g, self.nominal)
        for i in range(self.n_seg):
            for c in range(2, N_S):
                si = s[i].copy()
                si[c] += FD_S[c]
                starts.append(self._start(fp, i, si))
                keys.append((N_G + c, i))
        return dict(zip(keys, self.batch(starts), strict=True))

    def _segment_columns(
        self, cols: _Columns, i: int, g: np.ndarray, s: np.ndarray, done: dict
    ) -> None:
        """The N_S columns of segment i: position analytic, the rest from `done`."""
        ros, res = cols.ros, cols.res
        a, b = cols.offs[i], cols.offs[i + 1]
        base_col = N_G + N_S * i
        # position: the model is translation invariant (constant slope): dr/dp = -1
        cols.J[a:b:2, base_col] = -1.0 / self.sigma
        cols.J[a + 1 : b : 2, base_col + 1] = -1.0 / self.sigma
        for c in (0, 1):  # the joins move with the start position (mark and gap)
            sc = s.copy()
            sc[i, c] += 1.0
            moved = [None] * self.n_seg
            if ros[i].mark is not None:
                mk = ros[i].mark
                pos = list(mk.position)
                pos[c] += 1e-3
                moved[i] = Rollout(
                    ros[i].t,
                    ros[i].xy,
                    ros[i].spin,
                    ros[i].end,
                    replace(mk, position=tuple(pos)),
                )
            cols.put_joins(base_col + c, moved, sc, i)
        for c in range(2, N_S):
            sc = s.copy()
            sc[i, c] += FD_S[c]
            ros_c = [None] * self.n_seg
            ros_c[i] = done[(N_G + c, i)]
            rc, _ = self.seg_residual(g, i, ros_c[i])
            cols.J[a:b, base_col + c] = (rc - res[i]) / FD_S[c]
            cols.put_joins(base_col + c, ros_c, sc, i)
            cols.J[cols.m_d :, base_col + c] /= FD_S[c]

    def _prior_rows(self) -> np.ndarray:
        """The rows of the (linear) prior residuals of `full`."""
        P = np.zeros((N_G + 4 * self.n_seg + 4, self.n_params()))
        P[:N_G, :N_G] = np.diag(1.0 / PRIOR_STD)
        for i in range(self.n_seg):
            for c in range(4):
                P[N_G + 4 * i + c, N_G + N_S * i + c] = 1.0 / S_PRIOR[c]
        for c in range(3):
            P[N_G + 4 * self.n_seg + c, N_G + 4 + c] = 1.0 / Q0_PRIOR
        P[N_G + 4 * self.n_seg + 3, N_G + 7] = 1.0 / W0_PRIOR
        return P


class _Columns:
    """The data and join rows of a Jacobian being filled, with what each column is taken
    against (the unperturbed rollouts, data residuals and joins)."""

    def __init__(self, pb: ShootingProblem, ros: list, res: list, joins: list) -> None:
        self.pb, self.ros, self.res = pb, ros, res
        self.offs = np.cumsum([0] + [len(r) for r in res])
        self.m_d = int(self.offs[-1])
        self.J = np.zeros((self.m_d + N_J * (pb.n_seg - 1), pb.n_params()))
        self.base_j = np.concatenate(joins) if joins else np.zeros(0)

    def put_joins(self, col: int, ros_k: list, s_k: np.ndarray, seg_only: int | None) -> None:
        """Join rows of column `col`: the joins with rollouts `ros_k` (None: unperturbed) and
        segment states `s_k`, minus the base (only the joins of `seg_only` when given)."""
        for i in range(self.pb.n_seg - 1):
            if seg_only is not None and i not in (seg_only - 1, seg_only):
                continue
            ro = ros_k[i] if ros_k[i] is not None else self.ros[i]
            a, b = self.m_d + N_J * i, self.m_d + N_J * (i + 1)
            self.J[a:b, col] = (
                self.pb.join_residual(i, ro.mark, s_k) - self.base_j[N_J * i : N_J * (i + 1)]
            )


def roll_onto(quat, displacement, radius: float):
    """Orientation after rolling (no slip) by `displacement` (x, y) m on the floor."""
    dx, dy = float(displacement[0]), float(displacement[1])
    dist = math.hypot(dx, dy)
    if dist < 1e-12:
        return tuple(quat)
    axis = (-dy / dist, dx / dist, 0.0)
    return quat_wxyz_multiply(quat_wxyz_from_axis_angle(axis, dist / radius), quat)
