"""Planner core: bad input, holding on a silent pose stream, preemption, stop, and the
property that every command obeys the no-reversal rule and the travel limits."""

import math

from glory_common.params import ParamError
from glory_planner.motor import is_valid_command
from glory_planner.outcomes import Phase
from glory_planner.planner import Planner, PlannerConfig, PlannerConfigError
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest


def ready(strategy='closed_loop'):
    pl = Planner(PlannerConfig(strategy=strategy))
    pl.on_pose(0.0, 0.0, 0.0, None, 0.0, 0.0)
    return pl


def run(pl, t0, n, pose=True):
    cmds = []
    for k in range(n):
        t = t0 + k * 0.01
        if pose and k % 3 == 0:
            p = pl.est.position
            pl.on_pose(t, float(p[0]), float(p[1]), None, 0.0, t)
        cmds.append(pl.step(t))
    return np.array(cmds)


@pytest.mark.parametrize(
    'x, y, frame, words',
    [
        (math.nan, 1.0, 'map', 'not finite'),
        (1.0, math.inf, 'map', 'not finite'),
        (-math.inf, 0.0, 'map', 'not finite'),
        (5.0, 1.0, 'map', 'outside the arena'),
        (1.0, -3.0, 'map', 'outside the arena'),
        (1.0, 1.0, 'odom', "frame 'odom' is unknown"),
        (1.0, 1.0, 'camera_optical_frame', 'unknown'),
    ],
)
def test_bad_goals_are_rejected_and_the_robot_keeps_holding(x, y, frame, words):
    for strategy in ('closed_loop', 'paper'):
        pl = ready(strategy)
        res = pl.set_goal(x, y, frame, 0.0)
        assert not res.accepted and words in res.reason
        assert pl.phase == Phase.REJECTED
        assert words in pl.status(0.0).text
        cmds = run(pl, 0.0, 50)
        assert not cmds.any()
        assert pl.goals.goal is None


def test_bad_goal_during_a_mission_does_not_disturb_it():
    pl = ready()
    assert pl.set_goal(1.0, 1.0, 'map', 0.0).accepted
    run(pl, 0.0, 100)
    assert not pl.set_goal(math.nan, 0.0, 'map', 1.0).accepted
    assert pl.goals.goal.tolist() == [1.0, 1.0]
    assert pl.phase != Phase.REJECTED


def test_empty_frame_is_map_by_default_and_can_be_refused():
    assert ready().set_goal(1.0, 1.0, '', 0.0).accepted
    pl = Planner(PlannerConfig(accept_empty_frame=False))
    assert not pl.set_goal(1.0, 1.0, '', 0.0).accepted


def test_silent_pose_stream_brakes_holds_and_resumes():
    pl = ready()
    assert pl.set_goal(1.6, 2.4, 'map', 0.0).accepted
    cmds = run(pl, 0.0, 100)
    assert cmds.any()
    # poses stop: after pose_timeout (0.5 s) HOLDING, braking on dead reckoning (issue 13),
    # and after dead_reckoning_time every command is all-zero
    run(pl, 1.0, 120, pose=False)
    assert pl.phase == Phase.HOLDING and 'silent' in pl.status(2.2).text
    t_end = 1.0 + pl.cfg.pose_timeout + pl.cfg.dead_reckoning_time
    cmds = run(pl, 2.2, int((t_end - 2.2) / 0.01) + 50, pose=False)
    assert not cmds[-40:].any()
    assert pl.phase == Phase.HOLDING
    # poses return: moving again
    t = 2.2 + 0.01 * len(cmds)
    cmds = run(pl, t, 100)
    assert pl.phase != Phase.HOLDING
    assert cmds.any()


def test_a_camera_loss_without_a_goal_never_moves_the_weights():
    """A planner without a goal (e.g. a respawned one) holds on a camera loss: the loss brake
    (which also lowers the COM) is for a route being driven."""
    pl = ready()
    run(pl, 0.0, 100)
    cmds = run(pl, 1.0, 300, pose=False)
    assert pl.phase == Phase.HOLDING
    assert not cmds.any()


def test_a_lost_tracker_status_brakes_at_once_and_poses_wait_for_their_status():
    pl = ready()
    assert pl.set_goal(1.6, 2.4, 'map', 0.0).accepted
    run(pl, 0.0, 100)
    assert pl.phase != Phase.HOLDING
    # a LOST status: camera loss at once (no pose timeout to wait for)
    pl.on_tracker_status(1.0, True, 0.0, 0.0, 1.0)
    pl.step(1.0)
    assert pl.phase == Phase.HOLDING and 'tracker reports LOST' in pl.text
    # a pose, then its status (the tracker's order): used when the status is here
    q = (1.0, 0.0, 0.0, 0.0)
    p = pl.est.position.copy()
    assert not pl.on_pose_message(1.01, float(p[0]), float(p[1]), q, 1.01)
    assert pl.on_tracker_status(1.01, False, 1.0, 0.0, 1.01)
    pl.step(1.02)
    assert pl.phase != Phase.HOLDING and 'resuming' in pl.text
    # the status first, then the pose; a low-confidence pair is counted, not used
    assert not pl.on_tracker_status(1.04, False, 0.1, 0.0, 1.04)
    assert not pl.on_pose_message(1.04, 5.0, 5.0, q, 1.04)
    assert pl.inputs.poses_low_confidence == 1
    # poses whose status never comes are dropped (counted), never used
    for k in range(15):
        assert not pl.on_pose_message(1.1 + 0.03 * k, 5.0, 5.0, q, 1.1 + 0.03 * k)
    assert pl.inputs.pairing.unpaired_poses == 5
    assert math.hypot(*(pl.est.position - p)) < 0.05


def test_without_a_status_publisher_poses_are_used_at_once():
    pl = Planner(PlannerConfig())
    assert pl.on_pose_message(0.0, 0.3, 0.2, (1.0, 0.0, 0.0, 0.0), 0.0)
    assert pl.est.position.tolist() == [0.3, 0.2]
    pl2 = Planner(PlannerConfig())
    pl2.inputs.tracker_status_expected = True  # the node saw a publisher on glory/tracker/status
    assert not pl2.on_pose_message(0.0, 0.3, 0.2, (1.0, 0.0, 0.0, 0.0), 0.0)
    assert not pl2.est.initialised


def test_the_loss_brake_starts_from_the_track_velocity():
    """The velocity state is noisy from fix to fix; the track over 0.5 s is not."""
    rng = np.random.default_rng(3)
    pl = Planner(PlannerConfig())
    v_true = np.zeros(2)  # at rest with the weights in the middle: the model is exact
    pl.on_pose(0.0, 0.0, 0.0, None, 0.0, 0.0)
    errs_state, errs_track = [], []
    for k in range(1, 300):
        t = 0.01 * k
        pl.est.predict(0.01, pl.robot.com_body(pl.steps))
        if k % 3 == 0:
            # the tracker's fixes (2 mm noise)
            z = v_true * t + rng.normal(0.0, 0.002, 2)
            pl.est.update_position(t, z)
            if k > 150:
                errs_state.append(math.hypot(*(pl.est.velocity - v_true)))
                tv = pl.est.track_velocity(t, 0.5)
                errs_track.append(math.hypot(*(tv - v_true)))
    assert np.median(errs_track) < 0.5 * np.median(errs_state), (errs_track, errs_state)
    assert pl.est.track_velocity(0.1, 5.0) is None  # the history does not reach back


def test_no_pose_yet_holds():
    pl = Planner(PlannerConfig())
    assert pl.set_goal(1.0, 1.0, 'map', 0.0).accepted
    assert not np.array([pl.step(k * 0.01) for k in range(20)]).any()
    assert pl.phase == Phase.HOLDING


def test_goal_before_the_first_pose_starts_the_line_there():
    for strategy in ('closed_loop', 'paper'):
        pl = Planner(PlannerConfig(strategy=strategy))
        assert pl.set_goal(1.0, 1.0, 'map', 0.0).accepted
        pl.on_pose(0.0, 0.5, -0.2, None, 0.0, 0.1)
        assert pl.goals.start.tolist() == [0.5, -0.2]
        cmds = run(pl, 0.1, 100)
        assert cmds.any()


def test_weight_feedback_adds_the_commands_not_yet_applied():
    pl = ready()
    pl.set_goal(1.6, 2.4, 'map', 0.0)
    run(pl, 0.0, 50)
    sent = np.array([d for _, d in pl.weights.commands])
    # feedback stamped at step 40 (commands stamped >= 0.40 s not applied yet), one missed step
    truth = np.array(pl.steps) - sent[40:].sum(axis=0) - np.array([1, 0, 0, 0])
    assert pl.on_weights(0.40, truth)
    assert np.array_equal(pl.steps, truth + sent[40:].sum(axis=0))
    before = pl.steps.copy()
    assert not pl.on_weights(1.0e9, truth)  # another clock: ignored
    assert not pl.on_weights(0.4, [1, 2, 3])  # wrong size
    assert not pl.on_weights(0.4, [0, 433, 433, 433])  # outside the travel
    assert np.array_equal(pl.steps, before)


def test_weight_feedback_after_the_clock_went_back_counts_only_the_new_time():
    """A simulator restarted (its clock back to 0): the commands of the old time are forgotten,
    the feedback adds only the new ones not yet applied (they are read newest first)."""
    pl = ready()
    pl.set_goal(1.6, 2.4, 'map', 0.0)
    run(pl, 5.0, 60)  # the old time: 5.0 .. 5.59 s
    run(pl, 0.0, 30)  # the clock went back: 0.0 .. 0.29 s
    stamps = [t for t, _ in pl.weights.commands]
    assert stamps[0] == pytest.approx(0.0) and len(stamps) == 30
    sent = np.array([d for _, d in pl.weights.commands])
    truth = np.array(pl.steps) - sent[20:].sum(axis=0)
    assert pl.on_weights(0.20, truth)
    assert np.array_equal(pl.steps, truth + sent[20:].sum(axis=0))


def test_new_goal_preempts():
    pl = ready()
    pl.set_goal(1.6, 2.4, 'map', 0.0)
    run(pl, 0.0, 200)
    pl.set_goal(-0.2, 0.5, 'map', 2.0)
    assert pl.goals.goal.tolist() == [-0.2, 0.5]
    assert pl.phase == Phase.ACCELERATING
    assert np.allclose(pl.goals.start, pl.est.position)


def test_stop_when_idle_holds():
    pl = ready()
    pl.stop(0.0)
    assert pl.phase == Phase.HOLDING
    assert not run(pl, 0.0, 30).any()
    assert pl.phase in (Phase.HOLDING, Phase.IDLE)


def test_bad_config_is_named():
    with pytest.raises(ParamError, match='strategy'):
        Planner(PlannerConfig(strategy='fast'))
    with pytest.raises(ParamError, match='arena'):
        Planner(PlannerConfig(arena=(1.0, 0.0, 0.0, 1.0)))
    with pytest.raises(PlannerConfigError, match='initial_steps'):
        Planner(PlannerConfig(initial_steps=(0, 400, 400, 400)))


situations = st.fixed_dictionaries(
    {
        'strategy': st.sampled_from(['closed_loop', 'paper']),
        'steps': st.lists(st.integers(167, 700), min_size=4, max_size=4),
        'prev': st.lists(st.sampled_from([-1, 0, 1]), min_size=4, max_size=4),
        'goal': st.tuples(st.floats(-0.4, 2.0), st.floats(-0.4, 2.8)),
        'start': st.tuples(st.floats(-0.4, 2.0), st.floats(-0.4, 2.8)),
        'vel': st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
        'quat': st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
            lambda q: sum(c * c for c in q) > 0.01
        ),
        'bias': st.lists(st.floats(-0.01, 0.01), min_size=3, max_size=3),
        'noise': st.floats(0.0, 0.05),
        'seed': st.integers(0, 2**16),
        # events during the run: (step, kind) with kind 0 = new goal, 1 = stop,
        # 2 = weight feedback, 3 = 0.6 s without poses
        'events': st.lists(st.tuples(st.integers(0, 59), st.integers(0, 3)), max_size=4),
    }
)


@settings(max_examples=150, deadline=None, database=None)
@given(situations)
def test_every_command_obeys_no_reversal_and_travel(s):
    pl = Planner(
        PlannerConfig(
            strategy=s['strategy'], initial_steps=tuple(s['steps']), initial_quat=tuple(s['quat'])
        )
    )
    pl.previous = np.array(s['prev'], dtype=np.int8)
    pl.on_pose(0.0, *s['start'], None, 0.0, 0.0)
    pl.est.x[2:4] = s['vel']
    pl.est.x[4:7] = s['bias']
    pl.set_goal(*s['goal'], 'map', 0.0)
    rng = np.random.default_rng(s['seed'])
    events = dict(s['events'])
    silent_until = -1.0
    for k in range(60):
        t = k * 0.01
        kind = events.get(k)
        if kind == 0:
            pl.set_goal(float(rng.uniform(-0.4, 2.0)), float(rng.uniform(-0.4, 2.8)), 'map', t)
        elif kind == 1:
            pl.stop(t)
        elif kind == 2:
            pl.on_weights(t - 0.02, pl.steps + rng.integers(-2, 3, 4))
        elif kind == 3:
            silent_until = t + 0.6
        if k % 3 == 0 and t >= silent_until:
            p = pl.est.position + rng.normal(0, s['noise'] + 1e-9, 2)
            pl.on_pose(t, float(p[0]), float(p[1]), None, 0.0, t)
        prev, steps = pl.previous.copy(), pl.steps.copy()
        cmd = pl.step(t)
        assert cmd.dtype == np.int8 and cmd.shape == (4,)
        assert is_valid_command(prev, cmd, steps, 167, 700), (prev, cmd, steps)
        assert np.all((pl.steps >= 167) & (pl.steps <= 700))


def test_travel_margin_keeps_commands_off_the_ends():
    """Missed steps make the real weight lag the count: the planner keeps travel_margin
    steps free at each end, and a weight inside the margin only moves back out of it."""
    pl = Planner(PlannerConfig(initial_steps=(699, 168, 433, 433), travel_margin=20))
    pl.on_pose(0.0, 0.0, 0.0, None, 0.0, 0.0)
    pl.set_goal(1.6, 2.4, 'map', 0.0)
    for k in range(600):
        t = k * 0.01
        if k % 3 == 0:
            p = pl.est.position
            pl.on_pose(t, float(p[0]), float(p[1]), None, 0.0, t)
        before = pl.steps.copy()
        cmd = pl.step(t)
        for i in range(4):
            if before[i] >= 680:
                assert cmd[i] <= 0, (before, cmd)
            if before[i] <= 187:
                assert cmd[i] >= 0, (before, cmd)
    assert np.all((pl.steps >= 167) & (pl.steps <= 700))
    with pytest.raises(PlannerConfigError, match='travel_margin'):
        Planner(PlannerConfig(travel_margin=400))
