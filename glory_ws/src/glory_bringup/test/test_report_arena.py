"""Reports per robot of an arena bag (issue 26 phase B): a real rosbag2 file (glory_bag's
writer) with each robot's topics under ``/robotK`` and the shared camera; ``--robot robotK``
reads that robot's, none on an arena bag is one line listing the robots (pure, no ROS)."""

from pathlib import Path
import subprocess
import sys

from glory_bag import BagError
from glory_bringup.report import load_mission, mission_metrics
from glory_testing.synthetic_bag import write_arena_bag
import numpy as np
import pytest

MISSION = Path(__file__).parents[1] / 'scripts' / 'mission.py'
# each robot from its start to its goal (m): robot 2 crosses robot 1's line
LEGS = {
    'robot1': ((0.6, 0.6), (1.8, 1.4)),
    'robot2': ((1.8, 0.6), (0.6, 1.8)),
    'robot3': ((1.2, 2.4), (1.2, 1.0)),
}


@pytest.fixture(scope='module')
def arena_bag(tmp_path_factory) -> Path:
    return write_arena_bag(tmp_path_factory.mktemp('arena') / 'bag', LEGS, images=6)


@pytest.mark.parametrize('robot', ['robot1', 'robot2', 'robot3'])
def test_each_robot_is_reported_from_its_own_topics(arena_bag, robot):
    data = load_mission(arena_bag, robot)
    start, goal = LEGS[robot]
    m = mission_metrics(data)
    assert data.robot == robot
    assert m['start_m'] == pytest.approx(list(start), abs=1e-9)
    assert m['goal_m'] == pytest.approx(list(goal), abs=1e-9)
    assert m['final_error_m'] < 1e-6 and m['reached'] is True
    length = float(np.hypot(*np.subtract(goal, start)))
    assert m['path_length_m'] == pytest.approx(length, abs=1e-3)
    assert m['max_cross_track_m'] < 1e-6  # no other robot's sample mixed in
    assert [(g.x, g.y) for g in data.goals] == [pytest.approx(goal)]  # its own goal only
    assert 4.5 < m['mission_time_s'] < m['planner_reached_s'] <= 5.0
    assert len(data.weights) == 600 and len(data.motor) == 600 and len(data.status) == 60


def test_an_arena_bag_without_a_robot_or_with_a_missing_one_is_one_line(arena_bag, tmp_path):
    with pytest.raises(BagError) as err:
        load_mission(arena_bag)
    text = str(err.value)
    assert 'an arena bag of 3 robots (robot1, robot2, robot3): choose one with --robot' in text
    with pytest.raises(BagError, match=r'--robot robot4: no topics under /robot4 \(robots found'):
        load_mission(arena_bag, 'robot4')
    with pytest.raises(BagError, match='a robot is named robot1 .. robot9'):
        load_mission(arena_bag, 'robot')
    one = write_arena_bag(tmp_path / 'one', {'': ((0.0, 0.0), (1.0, 0.5))}, duration=4.0)
    assert mission_metrics(load_mission(one))['goal_m'] == [1.0, 0.5]  # one robot: as today
    with pytest.raises(BagError, match='robots found: none: a one-robot bag, leave out --robot'):
        load_mission(one, 'robot1')


@pytest.mark.slow
def test_mission_report_robot_cli(arena_bag, tmp_path):
    """``mission.py report BAG --robot robot2 --video``: robot 2's figures, PNG and video;
    without --robot: exit 2, one line naming the robots."""
    out = tmp_path / 'r2.png'
    cmd = [sys.executable, str(MISSION), 'report', str(arena_bag), '--out', str(out)]
    res = subprocess.run(
        [*cmd, '--robot', 'robot2', '--video', str(tmp_path / 'r2.mp4')],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert res.returncode == 0, res.stderr
    assert '  goal_m: [0.6, 1.8]' in res.stdout and '  start_m: [1.8, 0.6]' in res.stdout
    assert out.stat().st_size > 10_000 and (tmp_path / 'r2.mp4').stat().st_size > 1_000
    assert '6 frames' in res.stdout
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and 'robot1, robot2, robot3' in lines[0], res.stderr
    assert 'Traceback' not in res.stderr


@pytest.mark.parametrize(
    ('robot', 'robot_file', 'expected'),
    [
        (None, None, ('', None)),
        ('robot2', None, ('robot2', None)),
        ('robot2', 'f.yaml', ('robot2', 'f.yaml')),
        ('f.yaml', None, ('', 'f.yaml')),  # a robot YAML, as before the arena
        (None, 'f.yaml', ('', 'f.yaml')),
    ],
)
def test_fit_robot_is_a_name_or_the_robot_yaml(robot, robot_file, expected):
    from argparse import Namespace

    from glory_bringup.mission_cli.fit import split_robot

    assert split_robot(Namespace(robot=robot, robot_file=robot_file)) == expected


def test_fit_robot_refusals(tmp_path, monkeypatch):
    from argparse import Namespace

    from glory_bringup.mission_cli.fit import split_robot
    from glory_common.params import ParamError

    with pytest.raises(ParamError, match='give one robot YAML'):
        split_robot(Namespace(robot='a.yaml', robot_file='b.yaml'))
    monkeypatch.chdir(tmp_path)
    (tmp_path / 'robot2').write_text('robot: {}\n')
    with pytest.raises(ParamError, match=r'give the file as --robot-file ./robot2'):
        split_robot(Namespace(robot='robot2', robot_file=None))
