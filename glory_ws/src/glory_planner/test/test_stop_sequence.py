"""The stop sequence (issue 13 §1, planner or link loss): the limits of protocol v2 and the
no-reversal rule, never from an uninitialised or non-finite estimate, and in the closed loop
(mission runner, PlannerDies): the robot runs it and stops nearer than with a plain hold.
Figures: bench/bench_stop_sequence.py."""

from dataclasses import replace
import math

from glory_planner.mission import Mission, MissionSpec, PlannerDies, run_mission
from glory_planner.planner import Planner, PlannerConfig
from glory_planner.slices import OVERDUE, SliceRunner
from glory_planner.stop_batch import rollouts
from glory_planner.stop_runs import (
    MAX_RUNS,
    MAX_STEPS,
    check_runs,
    expand,
    fit_runs,
    matched_runs,
    move_runs,
)
from glory_planner.stop_schedule import cruise_for, renewal_periods
from glory_planner.stop_sequence import SETTLE_DT, STRIDE, StopSequenceConfig
from glory_sim.model import Disturbances, Model, make_params
import numpy as np
import pytest


def test_move_runs_is_monotone_and_waits_instead_of_reversing():
    start = np.array([400, 400, 400, 400])
    target = np.array([430, 390, 400, 500])
    runs = move_runs(start, target, (0, 1, 0, 0))  # motor 2 ran +1: must not go -1 at once
    assert runs[0][0][1] == 0
    assert check_runs(runs, (0, 1, 0, 0), start, 167, 700) == ''
    end = start + sum(np.array(s) * c for s, c in runs)
    assert end.tolist() == target.tolist()
    assert len(runs) <= 4 + 1


@pytest.mark.parametrize(
    'runs, why',
    [
        ([((1, 0, 0, 0), 1)] * 9, 'at most 8'),
        ([((1, 0, 0, 0), 255), ((0, 1, 0, 0), 255)], 'at most 500'),
        ([((-1, 0, 0, 0), 3)], 'reverses'),
        ([((0, 0, 0, 1), 200)], 'leaves the travel'),
        ([((0, 0, 0, 0), 0)], 'count 0'),
        ([((2, 0, 0, 0), 1)], 'four of -1, 0, 1'),
    ],
)
def test_check_runs_refuses_what_the_link_or_the_robot_refuses(runs, why):
    assert why in check_runs(runs, (1, 0, 0, 0), (400, 400, 400, 600), 167, 700)


def test_fit_runs_merges_the_shortest_run_without_a_reversal():
    runs = [
        ((1, 0, 0, 0), 3),
        ((1, 1, 0, 0), 1),
        ((0, 1, 0, 0), 4),
        ((0, 1, -1, 0), 2),
        ((0, 0, -1, 0), 5),
        ((0, 0, -1, 1), 1),
        ((0, 0, 0, 1), 6),
        ((-1, 0, 0, 1), 2),
        ((-1, 0, 0, 0), 3),
    ]
    out = fit_runs(runs, (0, 0, 0, 0))
    assert out is not None and len(out) <= MAX_RUNS
    assert sum(c for _, c in out) == sum(c for _, c in runs)
    assert check_runs(out, (0, 0, 0, 0), (400, 400, 400, 400), 167, 700) == ''


def test_matched_runs_keep_each_moves_length_and_mean_time():
    # an ideal brake: weight 1 out 40 steps at half rate from step 10, back 30 from step 150
    rows = [np.array([400, 420, 380, 400])]
    for k in range(300):
        d = np.zeros(4, dtype=int)
        if 10 <= k < 90 and k % 2 == 0:
            d[0] = 1
        if 150 <= k < 210 and k % 2 == 0:
            d[0] = -1
        if k < 20:
            d[1] = -1
        rows.append(rows[-1] + d)
    ideal = np.array(rows)
    runs = matched_runs(ideal, (0, 0, 0, 0))
    status = np.array(expand(runs)).reshape(-1, 4)
    assert (ideal[0] + status.sum(axis=0)).tolist() == ideal[-1].tolist()
    out = np.nonzero(status[:, 0] == 1)[0]
    back = np.nonzero(status[:, 0] == -1)[0]
    assert len(out) == 40 and len(back) == 30  # full rate, the same lengths
    assert abs(out.mean() - 49.0) <= 1.0 and abs(back.mean() - 179.0) <= 1.0  # mean times
    later = np.array(expand(matched_runs(ideal, (0, 0, 0, 0), 10))).reshape(-1, 4)
    assert np.nonzero(later[:, 0] == -1)[0].mean() == pytest.approx(back.mean() + 10, abs=1)
    # motor 2 moved -1 last: its first move (-1) is allowed, a +1 would have to wait
    assert check_runs(fit_runs(runs, (0, -1, 0, 0)), (0, -1, 0, 0), ideal[0], 167, 700) == ''


def test_batched_rollouts_equal_the_model_stepped_one_by_one():
    dist = Disturbances(com_offset=(0.001, -0.002, 0.003), floor_slope=(0.01, -0.02))
    m = Model(omega=(0.5, 0.3, 0.0), disturbances=dist)
    runs = [((1, 1, -1, -1), 29), ((1, 1, -1, 0), 83), ((0, 0, 0, 0), 20), ((-1, -1, 1, 1), 46)]
    r = rollouts([(m, 0.77)], [runs, [((0, 0, 0, 0), 1)]], 178 * 0.01, settle_dt=0.01)
    a = m.clone()
    p0 = np.array(a.position)
    far = 0.0
    for s, c in runs:
        for _ in range(c):
            a.apply_command(s)
            a.step()
            far = max(far, float(np.hypot(*(np.array(a.position) - p0))))
    a.step()  # the batch settles at least one step
    far = max(far, float(np.hypot(*(np.array(a.position) - p0))))
    assert a.refused == 0
    assert r.distance[0, 0] == pytest.approx(far, abs=1e-9)
    assert r.speed_end[0, 0] == pytest.approx(math.hypot(*a.velocity[:2]), abs=1e-3)
    c = a.com_world()
    assert r.com_h[0, 0] == pytest.approx(math.hypot(c[0], c[1]), abs=1e-9)
    assert r.com_depth[0, 0] == pytest.approx(-c[2], abs=1e-9)
    # what the sequencer uses (STRIDE statuses per integrator step): within a millimetre
    runs = [*runs[:-1], ((-1, -1, 1, 1), 50)]  # 200 statuses: the same horizon for both
    coarse = rollouts([(m, 0.77)], [runs], 6.0, stride=STRIDE, settle_dt=SETTLE_DT)
    fine = rollouts([(m, 0.77)], [runs], 6.0, settle_dt=0.01)
    assert coarse.horizon_s == pytest.approx(fine.horizon_s)
    assert abs(coarse.distance - fine.distance).max() < 1e-3
    assert abs(coarse.post - fine.post).max() < 1e-3


def test_coarse_rollouts_of_a_real_stop_find_its_rest_between_the_samples():
    # the sequencer's choice from a cruise, judged at its step sizes and status by status:
    # the first rest (a turning point of the pendulum, between two samples 0.5 s apart) and
    # the roll after it within a few millimetres, so the cost is the fine one's
    pl, _ = _cruising()
    st = pl.stop_state()
    seq = pl.stop_sequencer
    plan = seq.compute(st)
    worlds = seq.worlds(st)
    coarse = rollouts(worlds, [list(plan.runs)], 8.0, stride=STRIDE, settle_dt=SETTLE_DT)
    fine = rollouts(worlds, [list(plan.runs)], 8.0, settle_dt=0.01)
    assert np.all(fine.rest_s < 6.0)  # it comes to rest in every world
    assert abs(coarse.rest_s - fine.rest_s).max() < 0.05
    for name in ('distance', 'after_rest', 'post'):
        assert abs(getattr(coarse, name) - getattr(fine, name)).max() < 2e-3, name


def test_the_loss_is_predicted_half_a_renewal_after_the_sequence_is_on_the_robot():
    cfg = StopSequenceConfig(stop_sequence_period=0.5, stop_cruise_time=0.25)
    assert renewal_periods(cfg, 0.2) == 1 and renewal_periods(cfg, 0.5) == 1
    assert renewal_periods(cfg, 0.7) == 2  # the timer skipped the tick while busy
    assert cruise_for(cfg, 0.0) == pytest.approx(0.25)
    assert cruise_for(cfg, 0.2) == pytest.approx(0.45)
    assert cruise_for(cfg, 0.7) == pytest.approx(0.7 + 0.5)
    assert cruise_for(cfg, 9.0) == pytest.approx(1.0 + 0.5)  # at most 1 s of computation


def _cruising(t: float = 6.0):
    m = Mission(MissionSpec(duration=t, stop_when_settled=0.0))
    m.run()
    return m.planner, m.model


def test_a_sequence_at_cruise_obeys_the_protocol_and_the_rules():
    pl, _model = _cruising()
    plan = pl.stop_sequence()
    assert plan is not None
    assert len(plan.runs) <= MAX_RUNS and plan.n_steps <= MAX_STEPS
    assert len(plan.direction) == 4 * plan.n_steps == len(expand(plan.runs))
    assert check_runs(plan.runs, pl.previous, pl.steps, pl.lim_lo, pl.lim_hi) == ''
    assert plan.outcome.distance < 0.5


def test_no_sequence_before_a_pose_or_at_rest_without_a_goal():
    p = make_params()
    pl = Planner(PlannerConfig(), p)
    assert pl.stop_state() is None and pl.stop_sequence() is None  # never initialised
    pl.on_pose(0.0, 0.0, 0.0, None, 0.0, 0.0)
    for k in range(10):
        pl.step(0.01 * k)
    assert pl.stop_sequence() is None  # at rest, no goal: the robot's hold is right


@pytest.mark.parametrize('field', ['velocity', 'bias', 'position'])
def test_no_sequence_from_a_non_finite_estimate(field):
    pl, _ = _cruising(3.0)
    st = pl.stop_state()
    assert st is not None and pl.stop_sequencer.compute(st) is not None
    bad = replace(st, **{field: np.full_like(getattr(st, field), math.nan)})
    assert not bad.finite()
    assert pl.stop_sequencer.compute(bad) is None
    # and through the planner: a NaN in its estimate gives no sequence
    pl.est.x[2] = math.nan
    assert pl.stop_sequence() is None


def test_friction_or_steps_not_finite_is_refused():
    pl, _ = _cruising(3.0)
    st = pl.stop_state()
    assert pl.stop_sequencer.compute(replace(st, friction=math.nan)) is None
    assert pl.stop_sequencer.compute(replace(st, friction=-1.0)) is None


def test_config_ranges_are_enforced():
    with pytest.raises(ValueError, match='stop_sequence_period'):
        StopSequenceConfig(stop_sequence_period=0.0)


def test_planner_dies_at_cruise_the_robot_runs_the_sequence_and_stops():
    spec = MissionSpec(duration=14.0, stop_when_settled=0.0, events=(PlannerDies(6.0),))
    f = run_mission(spec).death
    hold_spec = replace(spec, onboard=replace(spec.onboard, stop_sequences=False))
    hold = run_mission(hold_spec).death
    print('stop sequence', f.rest_time, f.rest_distance, f.after_rest)
    print('plain hold', hold.rest_time, hold.rest_distance, hold.after_rest)
    assert f.speed_dead > 0.18  # cruising
    assert f.counters['runs'] == 1 and f.counters['steps'] > 0
    assert hold.counters['runs'] == 0
    # bounds measured (bench/bench_stop_sequence.py) with margin; the plain hold as baseline
    # measured 7.1 s (a slow creep below 2 cm/s at the end), 0.24 m, 0.8 cm after rest;
    # plain hold: 3.8 s, 0.48 m, then 12 cm back
    assert f.rest_time < 8.0
    assert f.rest_distance < 0.42
    assert f.max_distance < hold.max_distance - 0.05
    assert f.after_rest < hold.after_rest


def test_the_sliced_computation_is_the_same_plan_in_many_short_slices():
    # the node runs the stop sequence one slice after each step's command (slices.py): the
    # same plan as computed at once, spread over many slices, its CPU counted in the slices
    pl, _ = _cruising()
    st = pl.stop_state()
    whole = pl.stop_sequencer.compute(st, 0.15)
    runner = SliceRunner()
    fut = runner.submit(pl.stop_sequencer.compute_sliced, st, 0.15)
    slices = 0
    while not fut.done():
        runner.step()
        slices += 1
    plan = fut.result()
    assert plan.runs == whole.runs and plan.outcome == whole.outcome
    assert slices > 10 and not runner.busy
    assert 0 < plan.cpu_s <= plan.compute_s + 1e-3


def test_the_slice_runner_reports_failures_and_cancels_on_shutdown():
    def job(n, fail=False):
        for _ in range(n):
            yield
        if fail:
            raise ValueError('broken')
        return n

    runner = SliceRunner()
    a, b, c = runner.submit(job, 2), runner.submit(job, 1, True), runner.submit(job, 5)
    for _ in range(3):
        runner.step()
    assert a.result() == 2 and not b.done()
    for _ in range(2):
        runner.step()
    assert isinstance(b.exception(), ValueError) and not c.done()
    runner.shutdown()
    assert c.cancelled() and not runner.busy
    with pytest.raises(RuntimeError):
        runner.submit(job, 1)
    # ticks: slices while they fit in the budget (each slice here takes 1.5 ms of the clock:
    # two fit in 4 ms), none on a tick that came late (the node behind)
    now = [0.0]

    def slow(n):
        for _ in range(n):
            now[0] += 0.0015
            yield
        return n

    runner = SliceRunner(clock=lambda: now[0])
    d = runner.submit(slow, 5)
    for t in (0.0, 0.01, 0.05, 0.06, 0.07):
        now[0] = t
        runner.tick(0.01)
        if t == 0.01:
            assert not d.done() and runner.max_slice_s == pytest.approx(0.0015)
    assert d.result() == 5 and runner.skipped == 2  # the first tick and the one at 0.05 s
    assert runner.overdue_slices == 0
    # a starved caller (every tick late): nothing until the computation is OVERDUE, then
    # one slice per tick, so it ends however late the ticks come
    e = runner.submit(slow, 3)
    t0 = now[0]
    ticks = [t0 + 0.02 * k for k in range(1, 40)]
    for t in ticks:
        now[0] = t
        runner.tick(0.01)
        if e.done():
            break
    assert e.result() == 3 and runner.overdue_slices == 4  # 3 yields and the return
    assert now[0] - t0 == pytest.approx(OVERDUE + 0.06, abs=0.021)  # from 0.2 s, 4 ticks
