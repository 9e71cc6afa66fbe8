"""The stop sequence the robot runs on its own when the planner or the link dies (issue 13).

The microcontroller (glory_radio's McuV2, docs/radio_protocol.md section 7) stores the last
stop sequence it received and runs it when no step came for ``watchdog_timeout``: one status
per step period, once, then all motors hold. This module computes that sequence from what the
planner knows now, with glory_sim's `Model` (the one dynamic model) as the predictor
(docs/planner.md, "Stop sequence", has the figures):

1. **Trigger state.** The planner's estimate (position, velocity, orientation, COM bias,
   rolling resistance, floor disturbance) and its weight steps; the planner is assumed to
   live on ``cruise_s`` (its closed loop steering to its reference velocity: while it
   accelerates, the cruise), then the model rolls ``lead_time`` with the weights frozen (the
   robot's watchdog). The same for "worlds" with the rolling resistance 1 - margin and
   1 + margin times the estimate.
2. **The ideal brake.** The planner's own closed-loop brake (``ClosedLoopStrategy.decide``,
   desired velocity 0, the COM ``stop_com_depth`` straight below the centre at the end) is
   simulated from the trigger state until at rest (``stop_ideal.ideal_brake``, a decision
   every ``IDEAL_HOLD`` steps); it dithers (about 150 runs): too many for the link. When no
   candidate of it fits the travel, the same with 2/3 of the depth.
3. **Candidates** (at most 8 runs of equal statuses, 255 steps each, 500 steps;
   ``stop_runs.py``): each weight's two moves of the ideal (out to its farthest excursion,
   back to its final steps) at the full step rate with the ideal's mean step times
   (``matched_runs``), the return 0.1 s earlier or later; the waypoint and timed structures;
   then the best ones with the rest position moved 1-3 cm along the motion (other final
   steps). No reversal, inside the travel (``check_runs``).
4. **Choice** (``stop_batch.py``: every candidate from every world in one numpy batch of
   glory_sim's integrator, ``STRIDE`` statuses per step, ``SETTLE_DT`` once frozen): the
   cost is the largest distance, three times the roll after the first rest (a pendulum's
   turning point counts as rest, its swing back counts) or after the last step, the coast
   and the roll to equilibrium still to come, and lateness of the first rest; the mean over
   the worlds decides.
5. **Refinement.** ``stop_refine_rounds`` rounds of local search: every run 3 and 8 steps
   longer and shorter, one batch each; the best variant is kept while it lowers the cost.

Pure numpy + glory_sim, no ROS. A state that is not finite or not initialised gives no
sequence (``None``): the node then publishes an empty one (clear: the robot holds on a loss).
Over 500 lines: the predictor, the candidates and the search are one computation on one state
(the run builders and the batched rollouts are separate modules).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
import time

from glory_common.params import setting, validate_fields
from glory_common.rotations import matrix_to_quat_wxyz, quat_wxyz_to_matrix
from glory_sim.model import Disturbances, Model, RobotParams, make_params
import numpy as np

from .closed_loop import ClosedLoopConfig, ClosedLoopStrategy
from .motor import MOTOR_MOVEMENT, allowed_mask
from .robot import RobotConstants
from .stop_batch import Rollouts, costs, rollouts
from .stop_ideal import ideal_brake
from .stop_runs import (
    FRACTIONS,
    HOLD,
    MAX_RUN_LENGTH,
    MAX_STEPS,
    Run,
    Status,
    check_runs,
    expand,
    extremes,
    fit_runs,
    matched_runs,
    move_runs,
    split_long,
    timed_runs,
    truncate,
)

# the rolling resistances the candidates are judged on, as 1 + margin x u (with the estimate):
# symmetric (the graph's estimate is right early in the mission, the in-process one 25 % high)
FRICTION_FACTORS = (-1.0, 1.0)
HORIZON_S = 8.0  # s simulated from the trigger (a 6-10 s pendulum swings back in it)
STRIDE = 25  # statuses per integrator step of the batched rollouts (stop_batch.rollouts)
IDEAL_HOLD = 3  # steps each decision of the ideal brake is held (stop_ideal.ideal_brake)
SETTLE_DT = 1.0  # s, the integrator step once the weights are frozen (stop_batch.rollouts)
EQUILIBRIUM_STEP = 0.01  # m: rest positions moved by multiples of this (candidates)
EQUILIBRIUM_SHIFTS = (-3, -2, -1, 1, 2)
REFINE_STEPS = (-8, -3, 3, 8)  # a run made this many steps longer (local search)
FALLBACK_DEPTH = 2.0 / 3.0  # of stop_com_depth, when no candidate fits the travel
REST_BY_S = 4.0  # s after the loss: a later first rest is penalised (the target: 5 s)


@dataclass(frozen=True)
class StopSequenceConfig:
    """Settings of the stop sequence (SI units); ranges enforced here."""

    stop_sequence_period: float = setting(
        0.5,
        'refresh period of the stop sequence on glory/stop_sequence (the radio bridge sends '
        'the newest every stop_period)',
        unit='s',
        min=0.05,
        max=5.0,
    )
    stop_lead_time: float = setting(
        0.3,
        'the robot starts the stop sequence this long after the last step (its '
        'watchdog_timeout); the prediction rolls that long with frozen weights first',
        unit='s',
        min=0.0,
        max=2.0,
    )
    stop_cruise_time: float = setting(
        0.25,
        'the prediction assumes the planner lives on this long after the snapshot, steering '
        'to its reference speed (half the period splits the age of the sequence at the loss)',
        unit='s',
        min=0.0,
        max=5.0,
    )
    stop_candidates: int = setting(
        6,
        'candidate run structures simulated per refresh, best first (the compute budget: '
        'one batched rollout per candidate and friction, plus the ideal brake)',
        min=1,
        max=40,
    )
    stop_com_depth: float = setting(
        0.006,
        'at the end the COM is this far straight below the centre (a stable rest that a COM '
        'bias error tilts by about R error / depth)',
        unit='m',
        min=0.0,
        max=0.012,
    )
    stop_friction_margin: float = setting(
        0.2,
        'candidates are also simulated with this fraction less and more rolling resistance '
        'than estimated and judged by the mean outcome (0: the estimate only)',
        min=0.0,
        max=0.8,
    )
    stop_refine_rounds: int = setting(
        2,
        'rounds of local search on the chosen sequence (each: every run 3 and 8 steps longer '
        'and shorter, one batch of rollouts; 0: none)',
        min=0,
        max=10,
    )
    stop_settle_time: float = setting(
        1.0,
        'each candidate is simulated this long after its last step (and 6 s in all at least)',
        unit='s',
        min=0.05,
        max=5.0,
    )

    def __post_init__(self) -> None:
        validate_fields(self)


def renewal_periods(config: StopSequenceConfig, compute_s: float) -> int:
    """Periods between two renewals when a computation takes ``compute_s`` (s): the node's
    timer skips its ticks while the worker is busy."""
    return max(1, math.ceil(compute_s / config.stop_sequence_period - 1e-9))


def cruise_for(config: StopSequenceConfig, compute_s: float) -> float:
    """How long (s) after its snapshot the loss is expected, for a sequence on the robot
    ``compute_s`` after it (the computation, at most 1 s counted): half a renewal later."""
    wall = min(max(compute_s, 0.0), 1.0)
    return wall + config.stop_cruise_time * renewal_periods(config, wall)


@dataclass(frozen=True)
class StopState:
    """What the planner knows now (map frame, SI): the estimate, the weight steps and the last
    status it commanded."""

    position: np.ndarray  # (2,) m
    velocity: np.ndarray  # (2,) m/s
    R: np.ndarray  # (3, 3) body -> map
    bias: np.ndarray  # (3,) body-frame COM bias, m
    friction: float  # rolling resistance, N m s/rad
    disturbance: np.ndarray  # (2,) floor acceleration, m/s^2
    steps: np.ndarray  # (4,) weight steps
    previous: np.ndarray  # (4,) last commanded status
    # (2,) m/s: the velocity the planner steers toward (its reference speed along the
    # motion: while it accelerates, the cruise); None: keep the velocity
    desired: np.ndarray | None = None

    def finite(self) -> bool:
        """Every number finite (a NaN anywhere: no sequence is computed from it)."""
        arrays = (
            self.position,
            self.velocity,
            self.R,
            self.bias,
            self.disturbance,
            self.steps,
            self.previous,
            np.zeros(2) if self.desired is None else self.desired,
        )
        ok = all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays)
        return bool(ok and math.isfinite(self.friction) and self.friction > 0.0)


@dataclass(frozen=True)
class Candidate:
    """One run structure (module docstring, 3.): 0 < f < 1: through the ideal brake's steps
    at the fraction f of its duration; 0: through each weight's turning point; 1 + s: each
    weight on the ideal's timing, back at s times its end (``timed_runs``); -1: a hold."""

    first: float


@dataclass(frozen=True)
class Outcome:
    """Predicted result of a sequence (from its start): cost m, largest distance from the
    start m, speed at the end m/s, the horizontal COM offset at the end m, steps simulated."""

    cost: float
    distance: float
    speed_end: float
    com_end: float
    steps: int


@dataclass(frozen=True)
class StopPlan:
    """A stop sequence: its runs, the flattened directions (4 per step), the predicted
    outcome, the candidate it came from, the rollouts made and the compute time, s."""

    runs: tuple[Run, ...]
    direction: tuple[int, ...]
    outcome: Outcome
    candidate: Candidate
    rollouts: int
    compute_s: float  # wall time
    cpu_s: float = 0.0  # CPU time of the computing thread (the cost without other load)

    @property
    def n_steps(self) -> int:
        return len(self.direction) // 4


class StopSequencer:
    """Computes the stop sequence for the planner's current state (module docstring)."""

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

    # ------------------------------------------------------------------ candidates
    def ideal(
        self, st: StopState, start: Model, strategy: ClosedLoopStrategy
    ) -> tuple[np.ndarray, np.ndarray]:
        """The weight steps (n + 1, 4) of the planner's own closed-loop brake (desired
        velocity 0, the final COM ``depth`` below the centre) simulated on the model from the
        trigger state, one row per step, until at rest with the weights settled; and the
        orientation at its end (3, 3), body -> map (`stop_ideal.ideal_brake`: a decision
        every ``IDEAL_HOLD`` steps)."""
        estimate = (np.asarray(st.bias), float(st.friction), np.asarray(st.disturbance))
        return ideal_brake(
            start,
            strategy,
            estimate,
            (self.lo, self.hi),
            MAX_STEPS,
            hold=IDEAL_HOLD,
        )

    def from_waypoints(
        self, start_steps: np.ndarray, points: list[np.ndarray], previous: Status = HOLD
    ) -> list[Run]:
        """Monotone moves through the waypoint steps (module docstring, 3.)."""
        runs: list[Run] = []
        pos = np.asarray(start_steps, dtype=np.int64)
        prev: Status = previous
        for w in points:
            mv = move_runs(pos, np.asarray(w, dtype=np.int64), prev)
            if mv:
                runs += mv
                prev = mv[-1][0]
                pos = pos + np.sum([np.array(s) * c for s, c in mv], axis=0)
        return split_long(runs)

    # ------------------------------------------------------------------ public
    def trigger_state(
        self, st: StopState, cruise_s: float | None = None, replay: list | None = None
    ) -> tuple[Model, list]:
        """The model at the trigger: ``cruise_s`` (default ``stop_cruise_time``) of the planner
        living on (its closed loop on the model, or the statuses ``replay``), then
        ``lead_time`` rolled with frozen weights; and the statuses of the cruise part."""
        m = self.model_at(st)
        extra = self.cfg.stop_cruise_time if cruise_s is None else cruise_s
        sent: list = []
        if replay is not None:  # the same commands on another world
            for s in replay:
                if any(s):
                    m.apply_command(s)
                m.step()
            sent = replay
        elif extra > 0:  # the planner lives on for a while, steering to its reference
            view = _ModelView(st)
            prev = np.asarray(st.previous, dtype=np.int8)
            steps = np.array(m.steps, dtype=np.int64)
            v_keep = np.asarray(st.velocity if st.desired is None else st.desired, dtype=float)
            for _ in range(int(round(extra * self.step_rate))):
                view.look(m)
                allowed = allowed_mask(prev, steps, self.lo, self.hi)
                s = MOTOR_MOVEMENT[self.cruise.decide(view, v_keep, steps, allowed)]
                cmd = tuple(int(d) for d in s)
                if s.any():
                    m.apply_command(cmd)
                m.step()
                sent.append(cmd)
                steps = steps + s
                prev = s
        if self.cfg.stop_lead_time > 0:  # the weights frozen: one RK4 step is exact to a um
            m.step(self.cfg.stop_lead_time)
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

    def candidates(
        self, st: StopState, ideal: np.ndarray, prev: Status, shift: np.ndarray | None = None
    ) -> list[tuple[Candidate, list[Run], bool]]:
        """The first ``stop_candidates`` run structures from the ideal brake that obey the
        link's limits and the travel from the predicted steps, each with whether it stays
        inside the hard limits from today's steps too (module docstring, 3.); then the best
        two with the rest position moved by each of ``EQUILIBRIUM_SHIFTS`` steps of
        ``shift`` (the final steps moved: the ball is predicted to stop beyond or short of
        the ideal's rest in some of the worlds)."""
        n = len(ideal) - 1
        s0 = ideal[0]
        end = ideal[-1]
        way = lambda pts: self.from_waypoints(s0, pts, prev)  # noqa: E731
        k = int(round(0.1 * self.step_rate))  # steps per 0.1 s of shift
        # in order of merit (measured, bench_stop_sequence.py); the first stop_candidates
        order = [
            (Candidate(0.0), lambda: way([extremes(ideal), end])),
            (Candidate(3.0), lambda: matched_runs(ideal, prev, 0)),
            (Candidate(2.9), lambda: matched_runs(ideal, prev, -k)),
            (Candidate(3.1), lambda: matched_runs(ideal, prev, k)),
            (Candidate(2.0), lambda: timed_runs(ideal, 1.0, prev)),
            (Candidate(1.8), lambda: timed_runs(ideal, 0.8, prev)),
            (Candidate(2.8), lambda: matched_runs(ideal, prev, -2 * k)),
            (Candidate(3.2), lambda: matched_runs(ideal, prev, 2 * k)),
            (Candidate(0.5), lambda: way([ideal[n // 2], end])),
            (Candidate(2.25), lambda: timed_runs(ideal, 1.25, prev)),
            (Candidate(-1.0), lambda: [(HOLD, 1)]),  # a plain hold
        ]
        order += [(Candidate(f), lambda f=f: way([ideal[int(f * n)], end])) for f in FRACTIONS]
        order = order[: self.cfg.stop_candidates]
        if shift is not None:
            for j in EQUILIBRIUM_SHIFTS:
                fin = end + np.round(j * shift).astype(np.int64)
                order += [
                    (Candidate(3.0 + 0.01 * j), lambda f=fin: matched_runs(ideal, prev, 0, f)),
                    (Candidate(0.0 + 0.01 * j), lambda f=fin: way([extremes(ideal), f])),
                ]
        cands: list[tuple[Candidate, list[Run], bool]] = []
        for cand, make in order:
            runs = fit_runs(truncate(make() or [(HOLD, 1)], MAX_STEPS), prev)
            if runs is None:
                continue
            if check_runs(runs, prev, s0, self.lo, self.hi):  # from the predicted steps
                continue
            # preferred: inside the hard limits from today's steps too (the planner moves the
            # weights until the loss; the robot refuses a step beyond the travel anyway)
            hard = not check_runs(runs, prev, st.steps, self.robot.step_min, self.robot.step_max)
            cands.append((cand, runs, hard))
        return cands

    def worlds(self, st: StopState, cruise_s: float | None = None) -> list[tuple[Model, float]]:
        """The trigger state on the estimated model and on the models with the rolling
        resistance scaled by each of ``FRICTION_FACTORS`` (``stop_friction_margin`` wide),
        with their (clamped) rolling resistance, N m s/rad: the estimate's first."""
        model, sent = self.trigger_state(st, cruise_s)
        out = [(model, model.params.rolling_resistance)]
        m = self.cfg.stop_friction_margin
        for f in (1.0 + m * u for u in FRICTION_FACTORS) if m > 0 else ():
            # the planner's commands of the estimate's world, replayed (cheaper than its
            # closed loop per world; its own would differ a few steps)
            model, _ = self.trigger_state(replace(st, friction=f * st.friction), cruise_s, sent)
            out.append((model, model.params.rolling_resistance))
        return out

    def compute(self, st: StopState, cruise_s: float | None = None) -> StopPlan | None:
        """The best stop sequence found within the budget, or None (state not finite).
        ``cruise_s``: how long the planner is assumed to live on after ``st`` (default
        ``stop_cruise_time``; the node adds the time the computation itself takes)."""
        if not st.finite():
            return None
        t0, c0 = time.perf_counter(), time.thread_time()
        worlds = self.worlds(st, cruise_s)
        start = worlds[0][0]  # the estimate's world
        prev: Status = tuple(int(d) for d in st.previous)  # type: ignore[assignment]
        cands: list[tuple[Candidate, list[Run], bool]] = []
        for strategy in self.strategies:
            rows, R_end = self.ideal(st, start, strategy)
            shift = self.shift_steps(st, R_end, strategy.cfg.com_z_target)
            cands = self.candidates(st, rows, prev, shift)
            if cands:
                break
        if not cands:
            return None
        r, cost = self.judge(worlds, [c[1] for c in cands])
        worst = self.aggregate(cost)
        j = min(range(len(cands)), key=lambda i: (not cands[i][2], float(worst[i])))
        cand, runs, hard = cands[j]
        n_roll = cost.size
        s0 = np.array(start.steps, dtype=np.int64)
        for _ in range(self.cfg.stop_refine_rounds):
            variants = self.variants(runs, prev, s0, st.steps if hard else None)
            if not variants:
                break
            rv, cv = self.judge(worlds, variants)
            n_roll += cv.size
            agg = self.aggregate(cv)
            k = int(np.argmin(agg))
            if agg[k] >= worst[j] - 1e-4:
                break  # no variant is better: a local minimum
            runs, r, cost, worst, j = variants[k], rv, cv, agg, k
        w = int(np.argmax(cost[j]))
        out = Outcome(
            float(cost[j, w]),
            float(r.distance[j, w]),
            float(r.speed_end[j, w]),
            float(r.com_h[j, w]),
            int(round(r.horizon_s * self.step_rate)),
        )
        return StopPlan(
            runs=tuple(runs),
            direction=expand(runs),
            outcome=out,
            candidate=cand,
            rollouts=int(n_roll),
            compute_s=time.perf_counter() - t0,
            cpu_s=time.thread_time() - c0,
        )

    @staticmethod
    def aggregate(cost: np.ndarray) -> np.ndarray:
        """A candidate's cost over the worlds, (N, W) -> (N,): the mean (judged by the worst
        world, the likely ones swung back more: 7 against 8 of 24 in the bench)."""
        return cost.mean(axis=1)

    def judge(
        self, worlds: list[tuple[Model, float]], candidates: list[list[Run]]
    ) -> tuple[Rollouts, np.ndarray]:
        """Every candidate simulated from every world in one batch (stop_batch.py): the
        figures and the cost per (candidate, world), m."""
        longest = max(sum(c for _, c in runs) for runs in candidates) * self.dt
        horizon = max(longest + self.cfg.stop_settle_time, HORIZON_S)
        r = rollouts(worlds, candidates, horizon, settle_dt=SETTLE_DT, stride=STRIDE)
        fr = np.array([c for _, c in worlds])[None, :]
        rest_by = REST_BY_S - self.cfg.stop_lead_time
        return r, costs(r, self.robot.inertia_contact, fr, self.robot.R, rest_by)

    def variants(
        self, runs: list[Run], prev: Status, s0: np.ndarray, hard_from: np.ndarray | None
    ) -> list[list[Run]]:
        """``runs`` with one run made ``REFINE_STEPS`` longer or shorter, each that obeys the
        link's limits and the travel from the predicted steps (and the hard limits from
        ``hard_from``, today's steps, if given)."""
        out = []
        for k, (status, count) in enumerate(runs):
            for d in REFINE_STEPS:
                c = count + d
                if not 1 <= c <= MAX_RUN_LENGTH:
                    continue
                v = [*runs[:k], (status, c), *runs[k + 1 :]]
                if check_runs(v, prev, s0, self.lo, self.hi):
                    continue
                rb = self.robot
                if hard_from is not None and check_runs(
                    v, prev, hard_from, rb.step_min, rb.step_max
                ):
                    continue
                out.append(v)
        return out


class _ModelView:
    """The model's state in the estimator's attribute names (what ClosedLoopStrategy.decide
    reads), with the estimated bias, friction and floor disturbance."""

    def __init__(self, st: StopState) -> None:
        self.bias = np.asarray(st.bias, dtype=float)
        self.friction = float(st.friction)
        self.disturbance = np.asarray(st.disturbance, dtype=float)
        self.velocity = np.zeros(2)
        self.R = np.eye(3)

    def look(self, model: Model) -> None:
        vx, vy, _ = model.velocity
        self.velocity = np.array([vx, vy])
        self.R = quat_wxyz_to_matrix(model.quat)
