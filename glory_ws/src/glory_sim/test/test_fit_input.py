"""glory_sim.fit bad input: every unusable bag named in issue 17 is refused with a clear reason.

Bags are written with rosbags (glory_sim.fit.bagio.BagWriter), the same topics and types as
a recording: without commands, without poses, too short, with a goal change mid-way, of the
paper strategy; and a bag without /glory/weights that is usable (missed steps unobservable).
"""

from __future__ import annotations

from glory_sim.fit.api import LoadOptions, load_plan
from glory_sim.fit.bagio import MOTOR, POSE, BagWriter, FitInputError
from glory_sim.fit.replay import FitParams
from glory_sim.fit.synth import OpenLoop, record_mission
from glory_sim.model import load_params, preset_quaternion
import numpy as np
import pytest

QUAT0 = preset_quaternion('paper_6_1')


@pytest.fixture(scope='module')
def robot():
    return load_params()


def _commands(n: int) -> np.ndarray:
    """A push along spoke 2 and back: enough motion to be a mission."""
    c = np.zeros((max(n, 700), 4), dtype=int)
    c[100:400, 1] = 1
    c[401:700, 1] = -1  # (a hold between: no reversal in one step)
    return c[:n]


def _mission(path, robot, duration=12.0, **kw):
    n = int(duration * 100)
    truth = FitParams.nominal(robot)
    return record_mission(
        path, robot, truth, OpenLoop(_commands(n)), duration, quat0=QUAT0, seed=1, **kw
    )


def _raw_bag(path, poses=True, commands=True, duration=12.0):
    w = BagWriter(path)
    for k in range(int(duration * 100)):
        t = 100.0 + k * 0.01
        if commands:
            w.motor(MOTOR, t, k, (0, 0, 0, 0))
        if poses and k % 3 == 0:
            w.pose(POSE, t, 0.001 * k, 0.0, 0.29, (1.0, 0.0, 0.0, 0.0))
    w.close()
    return path


def test_bag_without_poses_is_refused(tmp_path, robot):
    bag = _raw_bag(tmp_path / 'no_poses', poses=False)
    with pytest.raises(FitInputError, match=r'no /glory/pose messages.*record /glory/pose'):
        load_plan(str(bag), robot)


def test_bag_without_commands_is_refused(tmp_path, robot):
    bag = _raw_bag(tmp_path / 'no_commands', commands=False)
    with pytest.raises(FitInputError, match=r'no /glory/motor_cmd.*replays the commands'):
        load_plan(str(bag), robot)


def test_bag_whose_commands_move_nothing_is_refused(tmp_path, robot):
    bag = _raw_bag(tmp_path / 'holds')
    with pytest.raises(FitInputError, match='none moves a motor'):
        load_plan(str(bag), robot)


def test_missing_and_corrupt_bags_are_refused(tmp_path, robot):
    with pytest.raises(FitInputError, match='no such bag'):
        load_plan(str(tmp_path / 'nothing_here'), robot)
    bad = tmp_path / 'corrupt'
    bad.mkdir()
    (bad / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 9}\n')
    with pytest.raises(FitInputError, match='cannot read the bag'):
        load_plan(str(bad), robot)


def test_too_short_a_mission_is_refused(tmp_path, robot):
    _mission(tmp_path / 'short', robot, duration=4.0)
    with pytest.raises(FitInputError, match=r'too short to identify anything.*excite'):
        load_plan(str(tmp_path / 'short'), robot)


def test_goal_change_mid_way_is_refused_and_can_be_cut(tmp_path, robot):
    bag = tmp_path / 'goal_change'
    _mission(bag, robot, duration=20.0, goal=(1.0, 1.0), events=((9.0, 'goal', 0.5, -0.5),))
    with pytest.raises(FitInputError, match=r'goal changed mid-way.*--until 9\.0'):
        load_plan(str(bag), robot)
    plan, _, _ = load_plan(str(bag), robot, LoadOptions(until=9.0))
    assert plan.pose_t[-1] - plan.pose_t[0] <= 9.0 + 1e-6
    plan, warnings, _ = load_plan(str(bag), robot, LoadOptions(allow_goal_change=True))
    assert any('goal change' in w for w in warnings)


def test_paper_strategy_bag_is_refused_unless_allowed(tmp_path, robot):
    bag = tmp_path / 'paper'
    _mission(bag, robot, goal=(1.6, 2.4), strategy='paper')
    with pytest.raises(FitInputError, match=r'paper strategy.*--allow-paper'):
        load_plan(str(bag), robot)
    plan, _, _ = load_plan(str(bag), robot, LoadOptions(allow_paper=True))
    assert plan.n_steps > 1000


def test_bag_without_weights_replays_the_commands(tmp_path, robot):
    bag = tmp_path / 'no_weights'
    _mission(bag, robot, with_weights=False)
    plan, warnings, rec = load_plan(str(bag), robot)
    assert not rec.has_weights and not plan.exact_moves
    assert any('no /glory/weights' in w for w in warnings)
    assert np.array_equal(plan.moves, plan.commanded)
    mid = round(0.13 / robot.step_length)
    assert plan.steps0 == (mid,) * 4


def _arena_bag(path, robots=('robot1', 'robot2'), duration=12.0):
    """Each robot's poses and commands under /robotK (an arena bag, issue 26): robot K at
    y = K m, rolling along x at K mm per step."""
    w = BagWriter(path)
    for k in range(int(duration * 100)):
        t = 100.0 + k * 0.01
        for robot in robots:
            n = int(robot[5:])
            w.motor(f'/{robot}{MOTOR}', t, k, (0, n % 2, 0, 0))
            if k % 3 == 0:
                w.pose(f'/{robot}{POSE}', t, 0.001 * n * k, n, 0.29, (1.0, 0.0, 0.0, 0.0))
    w.close()
    return path


def test_an_arena_bag_is_read_for_the_robot_asked_and_refused_without_one(tmp_path, robot):
    from glory_sim.fit.bagio import read_mission

    bag = _arena_bag(tmp_path / 'arena')
    rec = read_mission(bag, 'robot2')
    assert np.all(rec.pose_xy[:, 1] == 2.0) and len(rec.pose_t) == 400
    assert rec.pose_xy[-1, 0] == pytest.approx(0.002 * 1197)
    assert np.all(rec.cmd[:, 1] == 0) and len(rec.cmd) == 1200  # robot 2's commands
    assert np.all(read_mission(bag, 'robot1').cmd[:, 1] == 1)
    with pytest.raises(FitInputError, match=r'an arena bag of 2 robots \(robot1, robot2\)'):
        load_plan(str(bag), robot)
    with pytest.raises(FitInputError, match=r'--robot robot3: no topics under /robot3'):
        load_plan(str(bag), robot, LoadOptions(robot='robot3'))
    one = read_mission(_arena_bag(tmp_path / 'one', ('robot3',)))  # one robot: its own
    assert np.all(one.pose_xy[:, 1] == 3.0)
