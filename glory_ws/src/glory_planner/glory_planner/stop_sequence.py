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
The interface is `StopSequencer.compute(StopState, cruise_s) -> StopPlan | None`; steps 1-2
(the predictor) are stop_predict.py, the run builders stop_runs.py, the batched rollouts
stop_batch.py, the snapshot stop_state.py and when to compute stop_schedule.py.
"""

from __future__ import annotations

from dataclasses import dataclass
import time

from glory_common.params import setting, validate_fields
from glory_sim.model import Model, jit
import numpy as np

from .slices import Sliced, T, finish
from .stop_batch import Rollouts, costs, rollouts
from .stop_predict import StopPredictor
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
from .stop_state import StopState

HORIZON_S = 8.0  # s simulated from the trigger (a 6-10 s pendulum swings back in it)
STRIDE = 25  # statuses per integrator step of the batched rollouts (stop_batch.rollouts)
SETTLE_DT = 1.0  # s, the integrator step once the weights are frozen (stop_batch.rollouts)
EQUILIBRIUM_SHIFTS = (-3, -2, -1, 1, 2)
REFINE_STEPS = (-8, -3, 3, 8)  # a run made this many steps longer (local search)
REST_BY_S = 4.0  # s after the loss: a later first rest is penalised (the target: 5 s)
SLICE_CANDIDATES = 4  # candidates built per slice of the computation (slices.py)


@dataclass(frozen=True)
class StopSequenceConfig:
    """Settings of the stop sequence (SI units); ranges enforced here."""

    stop_sequence_period: float = setting(
        0.2,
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
        0.1,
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


@dataclass(frozen=True)
class Candidate:
    """One run structure (module docstring, 3.): 0 < f < 1: through the ideal brake's steps
    at the fraction f of its duration; 0: through each weight's turning point; 1 + s: each
    weight on the ideal's timing, back at s times its end (``timed_runs``); -1: a hold."""

    first: float


@dataclass(frozen=True)
class PredictedStop:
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
    outcome: PredictedStop
    candidate: Candidate
    rollouts: int
    compute_s: float  # wall time
    cpu_s: float = 0.0  # CPU time of the computing thread (the cost without other load)

    @property
    def n_steps(self) -> int:
        return len(self.direction) // 4


class _SliceClock:
    """The CPU time (the thread's) of a sliced computation's own slices, s: counted while it
    runs, not while it waits at a yield."""

    def __init__(self) -> None:
        self.spent = 0.0
        self.since = time.thread_time()

    def pause(self) -> Sliced[None]:
        """A yield that does not count the time it waits."""
        self.spent += time.thread_time() - self.since
        yield
        self.since = time.thread_time()

    def around(self, gen: Sliced[T]) -> Sliced[T]:
        """``gen``'s result, its yields not counted."""
        while True:
            try:
                next(gen)
            except StopIteration as stop:
                return stop.value
            yield from self.pause()

    def total(self) -> float:
        return self.spent + time.thread_time() - self.since


class StopSequencer(StopPredictor):
    """Computes the stop sequence for the planner's current state (module docstring)."""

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
    @staticmethod
    def warm() -> float:
        """Compile glory_sim's integrator (or load it from numba's cache) before a control
        loop needs it (`glory_sim.model.jit.warm`); returns its check's difference."""
        return jit.warm()

    def candidates(
        self, st: StopState, ideal: np.ndarray, prev: Status, shift: np.ndarray | None = None
    ) -> list[tuple[Candidate, list[Run], bool]]:
        """`candidates_sliced` at once."""
        return finish(self.candidates_sliced(st, ideal, prev, shift))

    def candidates_sliced(
        self, st: StopState, ideal: np.ndarray, prev: Status, shift: np.ndarray | None = None
    ) -> Sliced[list[tuple[Candidate, list[Run], bool]]]:
        """The first ``stop_candidates`` run structures from the ideal brake that obey the
        link's limits and the travel from the predicted steps, each with whether it stays
        inside the hard limits from today's steps too (module docstring, 3.); then the best
        two with the rest position moved by each of ``EQUILIBRIUM_SHIFTS`` steps of
        ``shift`` (the final steps moved: the ball is predicted to stop beyond or short of
        the ideal's rest in some of the worlds). Sliced: a yield every ``SLICE_CANDIDATES``."""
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
        for i, (cand, make) in enumerate(order):
            if i and i % SLICE_CANDIDATES == 0:
                yield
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

    def compute(self, st: StopState, cruise_s: float | None = None) -> StopPlan | None:
        """The best stop sequence found within the budget, or None (state not finite).
        ``cruise_s``: how long the planner is assumed to live on after ``st`` (default
        ``stop_cruise_time``; the node adds the time the computation itself takes)."""
        return finish(self.compute_sliced(st, cruise_s))

    def compute_sliced(
        self, st: StopState, cruise_s: float | None = None
    ) -> Sliced[StopPlan | None]:
        """`compute` as slices of at most a few ms (slices.py: the node runs one per step
        period); ``cpu_s`` of the plan counts only the slices' own CPU time."""
        if not st.finite():
            return None
        t0, cpu = time.perf_counter(), _SliceClock()
        worlds = yield from cpu.around(self.worlds_sliced(st, cruise_s))
        start = worlds[0][0]  # the estimate's world
        prev: Status = tuple(int(d) for d in st.previous)  # type: ignore[assignment]
        cands: list[tuple[Candidate, list[Run], bool]] = []
        for strategy in self.strategies:
            rows, R_end = yield from cpu.around(self.ideal(st, start, strategy))
            shift = self.shift_steps(st, R_end, strategy.cfg.com_z_target)
            yield from cpu.pause()
            cands = yield from cpu.around(self.candidates_sliced(st, rows, prev, shift))
            if cands:
                break
        if not cands:
            return None
        yield from cpu.pause()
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
            yield from cpu.pause()
            rv, cv = self.judge(worlds, variants)
            n_roll += cv.size
            agg = self.aggregate(cv)
            k = int(np.argmin(agg))
            if agg[k] >= worst[j] - 1e-4:
                break  # no variant is better: a local minimum
            runs, r, cost, worst, j = variants[k], rv, cv, agg, k
        w = int(np.argmax(cost[j]))
        out = PredictedStop(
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
            cpu_s=cpu.total(),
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
